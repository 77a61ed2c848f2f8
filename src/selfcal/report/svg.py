"""Small inline-SVG charts for the report (line and scatter plots, histograms, interval rows), drawn from numpy
arrays with no plotting library. Colours and fonts come from the page's CSS classes (``.ax``, ``.s0``..``.s3``),
so every figure matches the page and stays sharp at any zoom."""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np

__all__ = ["nice_ticks", "Frame", "line_chart", "histogram_bins", "histogram", "interval_rows", "esc"]


def esc(text) -> str:
    """HTML-escape any value's text."""
    return html.escape(str(text), quote=True)


def nice_ticks(lo: float, hi: float, n: int = 5) -> np.ndarray:
    """About ``n`` round tick values covering ``[lo, hi]`` (steps of 1, 2 or 5 times a power of ten)."""
    if not np.isfinite(lo) or not np.isfinite(hi):
        return np.array([0.0])
    if hi <= lo:
        hi = lo + (abs(lo) * 0.1 or 1.0)
    raw = (hi - lo) / max(n, 1)
    mag = 10.0 ** np.floor(np.log10(raw))
    step = mag * min((s for s in (1.0, 2.0, 5.0, 10.0) if s * mag >= raw), default=10.0)
    first = np.ceil(lo / step - 1e-9) * step
    ticks = np.arange(first, hi + 1e-9 * step, step)
    return np.where(np.abs(ticks) < 1e-12 * step, 0.0, ticks)


def _fmt(v: float) -> str:
    a = abs(v)
    if a != 0 and (a >= 1e5 or a < 1e-3):
        return f"{v:.2g}"
    return f"{v:.6g}" if a >= 100 else f"{v:.4g}"


def _pad(lo: float, hi: float, frac: float = 0.05) -> tuple[float, float]:
    if hi <= lo:
        d = abs(lo) * 0.05 or 1.0
        return lo - d, hi + d
    d = (hi - lo) * frac
    return lo - d, hi + d


@dataclass
class Frame:
    """A plot area ``width x height`` px with data ranges ``x = (lo, hi)``, ``y = (lo, hi)``; maps data to pixels."""

    width: int
    height: int
    x: tuple[float, float]
    y: tuple[float, float]
    left: int = 58
    right: int = 14
    top: int = 14
    bottom: int = 42

    def px(self, x) -> np.ndarray:
        x0, x1 = self.x
        return self.left + (np.asarray(x, dtype=np.float64) - x0) / (x1 - x0) * (
            self.width - self.left - self.right
        )

    def py(self, y) -> np.ndarray:
        y0, y1 = self.y
        h = self.height - self.top - self.bottom
        return self.top + h - (np.asarray(y, dtype=np.float64) - y0) / (y1 - y0) * h

    def axes(self, xlabel: str = "", ylabel: str = "", *, xticks=None, yticks=None) -> str:
        """Grid, tick labels and axis titles."""
        out = []
        xt = nice_ticks(*self.x) if xticks is None else np.asarray(xticks)
        yt = nice_ticks(*self.y) if yticks is None else np.asarray(yticks)
        x_l, x_r = self.left, self.width - self.right
        y_t, y_b = self.top, self.height - self.bottom
        for v in yt:
            if self.y[0] - 1e-9 <= v <= self.y[1] + 1e-9:
                p = float(self.py(v))
                out.append(f'<line class="grid" x1="{x_l}" y1="{p:.1f}" x2="{x_r}" y2="{p:.1f}"/>')
                out.append(
                    f'<text class="tick" x="{x_l - 6}" y="{p + 4:.1f}" text-anchor="end">{_fmt(v)}</text>'
                )
        for v in xt:
            if self.x[0] - 1e-9 <= v <= self.x[1] + 1e-9:
                p = float(self.px(v))
                out.append(f'<line class="grid" x1="{p:.1f}" y1="{y_t}" x2="{p:.1f}" y2="{y_b}"/>')
                out.append(
                    f'<text class="tick" x="{p:.1f}" y="{y_b + 16}" text-anchor="middle">{_fmt(v)}</text>'
                )
        out.append(f'<rect class="frame" x="{x_l}" y="{y_t}" width="{x_r - x_l}" height="{y_b - y_t}"/>')
        if xlabel:
            out.append(
                f'<text class="label" x="{(x_l + x_r) / 2:.1f}" y="{self.height - 6}" text-anchor="middle">'
                f"{esc(xlabel)}</text>"
            )
        if ylabel:
            cy = (y_t + y_b) / 2
            out.append(
                f'<text class="label" x="14" y="{cy:.1f}" text-anchor="middle" '
                f'transform="rotate(-90 14 {cy:.1f})">{esc(ylabel)}</text>'
            )
        return "".join(out)

    def svg(self, body: str, title: str = "") -> str:
        t = f"<title>{esc(title)}</title>" if title else ""
        return (
            f'<svg class="chart" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {self.width} {self.height}" '
            f'width="{self.width}" height="{self.height}" style="width:min(100%, {self.width}px); height:auto" role="img">{t}{body}</svg>'
        )


def _legend(items: list[tuple[str, str, bool]], frame: Frame, where: str = "tr") -> str:
    """Legend in a corner (``"tr"``, ``"tl"``, ``"br"``, ``"bl"``): ``(css class, label, is_marker)`` per series."""
    out = []
    right = where.endswith("r")
    n = len(items)
    for k, (cls, label, marker) in enumerate(items):
        if where.startswith("t"):
            y = frame.top + 14 + 16 * k
        else:
            y = frame.height - frame.bottom - 12 - 16 * (n - 1 - k)
        if right:
            x = frame.width - frame.right - 8
            gx0, gx1, tx, anchor = x - 16, x, x - 20, "end"
        else:
            x = frame.left + 10
            gx0, gx1, tx, anchor = x, x + 16, x + 20, "start"
        if marker:
            glyph = f'<circle class="{cls} dot" cx="{(gx0 + gx1) / 2:.1f}" cy="{y}" r="4"/>'
        else:
            glyph = f'<line class="{cls} line" x1="{gx0}" y1="{y}" x2="{gx1}" y2="{y}"/>'
        out.append(
            glyph + f'<text class="legend" x="{tx}" y="{y + 4}" text-anchor="{anchor}">{esc(label)}</text>'
        )
    return f'<g class="legendbox">{"".join(out)}</g>'


def line_chart(
    series: list[dict],
    *,
    xlabel: str = "",
    ylabel: str = "",
    width: int = 520,
    height: int = 300,
    title: str = "",
    hlines: tuple = (),
    vlines: tuple = (),
    xlim=None,
    ylim=None,
    legend: str = "tr",
) -> str:
    """Lines and/or markers of several series on shared axes.

    Each series is a dict: ``x``, ``y`` arrays; optional ``label``, ``cls`` (CSS class, default ``s<k>``),
    ``markers`` (bool), ``line`` (bool, default True), ``yerr`` (symmetric error bars), ``highlight``
    (indices drawn larger). ``hlines`` / ``vlines`` are ``(value, label)`` reference lines; ``legend`` the
    corner of the legend (``"tr"``, ``"tl"``, ``"br"``, ``"bl"``).
    """
    xs = np.concatenate(
        [np.asarray(s["x"], float).ravel() for s in series] + [np.array([v for v, _ in vlines])]
    )
    ys = [np.asarray(s["y"], float).ravel() for s in series]
    errs = [np.asarray(s.get("yerr", 0.0), float) * np.ones_like(y) for s, y in zip(series, ys, strict=True)]
    yall = np.concatenate(
        [y - e for y, e in zip(ys, errs, strict=True)] + [y + e for y, e in zip(ys, errs, strict=True)]
    )
    yall = np.concatenate([yall, [v for v, _ in hlines]])
    xs, yall = xs[np.isfinite(xs)], yall[np.isfinite(yall)]
    scatter = all(not s.get("line", True) for s in series)
    fr = Frame(
        width,
        height,
        xlim or _pad(float(xs.min()), float(xs.max()), 0.08 if scatter else 0.02),
        ylim or _pad(float(yall.min()), float(yall.max()), 0.08),
    )
    body = [fr.axes(xlabel, ylabel)]
    for v, label in hlines:
        p = float(fr.py(v))
        body.append(
            f'<line class="ref" x1="{fr.left}" y1="{p:.1f}" x2="{fr.width - fr.right}" y2="{p:.1f}"/>'
        )
        body.append(f'<text class="reflabel" x="{fr.left + 6}" y="{p - 5:.1f}">{esc(label)}</text>')
    for v, label in vlines:
        p = float(fr.px(v))
        body.append(
            f'<line class="ref" x1="{p:.1f}" y1="{fr.top}" x2="{p:.1f}" y2="{fr.height - fr.bottom}"/>'
        )
        body.append(f'<text class="reflabel" x="{p + 5:.1f}" y="{fr.top + 14}">{esc(label)}</text>')
    entries = []
    for k, (s, y, e) in enumerate(zip(series, ys, errs, strict=True)):
        cls = s.get("cls", f"s{k % 4}")
        x = np.asarray(s["x"], float).ravel()
        ok = np.isfinite(x) & np.isfinite(y)
        X, Y = fr.px(x[ok]), fr.py(y[ok])
        if s.get("line", True) and ok.sum() > 1:
            pts = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(X, Y, strict=True))
            body.append(f'<polyline class="{cls} line" points="{pts}"/>')
        if np.any(e[ok] > 0):
            for a, yy, ee in zip(X, y[ok], e[ok], strict=True):
                y0, y1 = float(fr.py(yy - ee)), float(fr.py(yy + ee))
                body.append(
                    f'<line class="{cls} err" x1="{a:.1f}" y1="{y0:.1f}" x2="{a:.1f}" y2="{y1:.1f}"/>'
                )
        if s.get("markers", False):
            big = set(np.atleast_1d(s.get("highlight", [])).tolist())
            idx = np.flatnonzero(ok)
            for i, a, b in zip(idx, X, Y, strict=True):
                r = 6.5 if i in big else 3.5
                extra = " hi" if i in big else ""
                body.append(f'<circle class="{cls} dot{extra}" cx="{a:.1f}" cy="{b:.1f}" r="{r}"/>')
        if s.get("label"):
            entries.append((cls, s["label"], not s.get("line", True)))
    if entries:
        body.append(_legend(entries, fr, legend))
    return fr.svg("".join(body), title)


def histogram_bins(values, bins: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """``(counts, edges)`` of the finite ``values`` over ``bins`` equal bins: from 0 when the values are
    non-negative and start below a quarter of their maximum (errors and distances), else from their minimum.

    Examples
    --------
    >>> counts, edges = histogram_bins([0.5, 1.0, 1.5, 4.0, float("nan")], bins=4)
    >>> counts.tolist(), edges.tolist()
    ([1, 2, 0, 1], [0.0, 1.0, 2.0, 3.0, 4.0])
    """
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        v = np.zeros(1)
    lo, hi = float(v.min()), float(v.max())
    if lo >= 0 and lo < 0.25 * hi:
        lo = 0.0
    if hi <= lo:
        hi = lo + 1.0
    return np.histogram(v, bins=bins, range=(lo, hi))


def histogram(
    values,
    *,
    bins: int = 30,
    xlabel: str = "",
    width: int = 520,
    height: int = 260,
    title: str = "",
    cls: str = "s0",
    marks: tuple = (),
) -> str:
    """Histogram of ``values`` (finite ones, binned by :func:`histogram_bins`: one bar per non-empty bin), with
    vertical ``marks`` ``(value, label)`` (e.g. median, RMS)."""
    counts, edges = histogram_bins(values, bins)
    lo, hi = float(edges[0]), float(edges[-1])
    fr = Frame(width, height, (lo, hi), (0.0, float(counts.max()) * 1.1 or 1.0))
    body = [fr.axes(xlabel, "count")]
    base = float(fr.py(0))
    for c, a, b in zip(counts, edges[:-1], edges[1:], strict=True):
        if c:
            x0, x1, y = float(fr.px(a)), float(fr.px(b)), float(fr.py(c))
            body.append(
                f'<rect class="{cls} bar" x="{x0 + 0.5:.1f}" y="{y:.1f}" width="{max(x1 - x0 - 1, 0.8):.1f}" '
                f'height="{base - y:.1f}"/>'
            )
    for k, (m, label) in enumerate(marks):
        if lo <= m <= hi:
            p = float(fr.px(m))
            body.append(f'<line class="ref" x1="{p:.1f}" y1="{fr.top}" x2="{p:.1f}" y2="{base:.1f}"/>')
            body.append(
                f'<text class="reflabel" x="{p + 4:.1f}" y="{fr.top + 14 + 14 * k}">{esc(label)}</text>'
            )
    return fr.svg("".join(body), title)


def interval_rows(rows: list[dict], *, width: int = 640, unit: str = "px", title: str = "") -> str:
    """One row per parameter: the estimate at 0 and its ``± 2 sigma`` bar on a shared axis of offsets.

    Each row: ``name``, ``value``, ``sigma``; optional ``truth`` (drawn as a diamond at ``truth - value``) and
    ``text`` (the right-hand label). Offsets are in ``unit`` so the rows compare directly.
    """
    span = max(
        [2 * r["sigma"] for r in rows] + [abs(r["truth"] - r["value"]) for r in rows if "truth" in r] + [1e-9]
    )
    row_h, top = 34, 12
    height = top + row_h * len(rows) + 42
    fr = Frame(width, height, (-1.15 * span, 1.15 * span), (0.0, 1.0), left=70, right=210, top=top, bottom=42)
    body = [fr.axes(f"offset from the estimate ({unit})", "", yticks=[])]
    zero = float(fr.px(0))
    body.append(
        f'<line class="zero" x1="{zero:.1f}" y1="{fr.top}" x2="{zero:.1f}" y2="{height - fr.bottom}"/>'
    )
    for k, r in enumerate(rows):
        y = top + row_h * k + row_h / 2
        a, b = float(fr.px(-2 * r["sigma"])), float(fr.px(2 * r["sigma"]))
        s1a, s1b = float(fr.px(-r["sigma"])), float(fr.px(r["sigma"]))
        body.append(
            f'<text class="pname" x="{fr.left - 10}" y="{y + 5:.1f}" text-anchor="end">{esc(r["name"])}</text>'
        )
        body.append(
            f'<rect class="band2" x="{a:.1f}" y="{y - 7:.1f}" width="{max(b - a, 1):.1f}" height="14" rx="3"/>'
        )
        body.append(
            f'<rect class="band1" x="{s1a:.1f}" y="{y - 7:.1f}" width="{max(s1b - s1a, 1):.1f}" height="14"/>'
        )
        body.append(f'<circle class="est" cx="{zero:.1f}" cy="{y:.1f}" r="4.5"/>')
        if "truth" in r:
            t = float(fr.px(r["truth"] - r["value"]))
            body.append(
                f'<path class="truth" d="M{t:.1f},{y - 7:.1f} L{t + 6:.1f},{y:.1f} L{t:.1f},{y + 7:.1f} '
                f'L{t - 6:.1f},{y:.1f} Z"/>'
            )
        body.append(
            f'<text class="pval" x="{width - fr.right + 10}" y="{y + 5:.1f}">{esc(r.get("text", ""))}</text>'
        )
    return fr.svg("".join(body), title)
