"""``report.html``: one self-contained page (inline CSS, SVG and base64 images; no script, no external resource)
that shows a calibration so a person can judge it at a glance — the estimate with its uncertainty and
determinacy, each warning in words with its code, why the method was chosen, the matches and epipolar lines, the
Kruppa candidates, the residual histogram, the distortion function and a rectified image, the moving camera's
radial lens (its displacement curve, the model chosen and why, a rectified thumbnail), a zoom's per-frame focal
length with error bars and its lens against the focal length, a mosaic and the scene.

It reads the typed records of :mod:`selfcal.records` only: the fields of a ``CalibrationResult`` and of its
``Diagnostics`` (``names``, ``pairs`` of ``PairGeometry``, ``thumbnails``, ``kruppa_candidates``,
``kruppa_residuals``, ``residuals``, ``rms_per_view``, ``frame_stddev``, ``seconds``, ``truth``,
``truth_frames``). A figure whose data the path did not record is not drawn, and the page says so in one line
(section "Not shown"); nothing is made up.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from .._version import VERSION
from ..camera import Intrinsics
from ..determinacy import Determinacy
from ..distortion.sampling import OPENCV_NAMES, best_opencv, radial_model, sample_radial
from ..errors import SelfCalError
from ..lens import FISHEYE, LensModel, undistort_pixels
from ..reasons import Note, Reason
from ..records import PARAMETER_NAMES, CalibrationResult, Configuration
from ..rotating.mosaic import mosaic
from .images import img_tag, pair_figure
from .svg import esc, histogram, interval_rows, line_chart
from .views import posed_views, radial_lens

__all__ = ["render_html", "HISTOGRAM_BINS"]

#: Bins of the residual histogram.
HISTOGRAM_BINS = 30

_CSS = """
:root { --ink:#1f2933; --muted:#616e7c; --line:#e4e7eb; --bg:#f5f7fa; --card:#fff; --accent:#2563eb;
  --good:#15803d; --warn:#b45309; --bad:#b91c1c; }
* { box-sizing: border-box; }
body { margin:0; background:var(--bg); color:var(--ink);
  font:15px/1.55 -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
main { max-width:1120px; margin:0 auto; padding:28px 24px 60px; }
header.top { display:flex; justify-content:space-between; align-items:flex-end; gap:16px; flex-wrap:wrap;
  margin-bottom:18px; }
h1 { font-size:28px; margin:0; letter-spacing:-0.01em; }
h2 { font-size:19px; margin:0 0 4px; }
.sub { color:var(--muted); margin:2px 0 0; }
.badge { display:inline-block; padding:5px 12px; border-radius:999px; font-weight:600; font-size:13px; }
.badge.ok { background:#dcfce7; color:var(--good); } .badge.warn { background:#fef3c7; color:var(--warn); }
.cards { display:grid; grid-template-columns:repeat(auto-fit, minmax(150px, 1fr)); gap:12px; margin:8px 0 22px; }
.card { background:var(--card); border:1px solid var(--line); border-radius:12px; padding:14px 16px;
  box-shadow:0 1px 2px rgba(16,24,40,.04); }
.card .k { color:var(--muted); font-size:13px; text-transform:uppercase; letter-spacing:.06em; }
.card .v { font-size:26px; font-weight:650; font-variant-numeric:tabular-nums; }
.card .s { color:var(--muted); font-size:13px; font-variant-numeric:tabular-nums; }
.card .t { color:var(--good); font-size:13px; }
section { background:var(--card); border:1px solid var(--line); border-radius:14px; padding:20px 22px;
  margin:0 0 18px; box-shadow:0 1px 2px rgba(16,24,40,.04); }
section > p.lead { color:var(--muted); margin:0 0 14px; max-width:78ch; }
.warnings { list-style:none; padding:0; margin:0; }
.warnings li { border-left:4px solid #f59e0b; background:#fffbeb; padding:10px 14px; margin:8px 0;
  border-radius:0 8px 8px 0; }
.reasons li { margin:4px 0; }
.warnings .code { font-family: ui-monospace, Menlo, Consolas, monospace; font-size:12px; color:var(--warn);
  margin-right:8px; }
.absent li { color:var(--muted); margin:3px 0; }
.row { display:flex; flex-wrap:wrap; gap:18px 28px; align-items:flex-start; }
.row > figure { flex:1 1 440px; min-width:0; } .row > * { min-width:0; max-width:100%; }
figure { margin:0; } figcaption { color:var(--muted); font-size:13px; margin-top:6px; max-width:70ch; }
svg.chart, svg.pair, img.photo { max-width:100%; height:auto; display:block; }
img.photo { border-radius:8px; border:1px solid var(--line); }
svg.pair { border-radius:8px; }
table { border-collapse:collapse; font-variant-numeric:tabular-nums; font-size:14px; }
td, th { padding:4px 12px 4px 0; text-align:right; overflow-wrap:anywhere; } th { color:var(--muted); font-weight:600; }
td:first-child, th:first-child { text-align:left; }
details { margin-top:8px; } summary { cursor:pointer; color:var(--accent); }
code, .mono { font-family: ui-monospace, SFMono-Regular, Menlo, Consolas, monospace; font-size:13px; }
.note { color:var(--muted); font-style:italic; }
footer { color:var(--muted); font-size:13px; text-align:center; margin-top:26px; }
.chart .grid { stroke:#eef0f3; } .chart .frame { fill:none; stroke:#cbd2d9; }
.chart .tick { fill:#7b8794; font-size:11px; } .chart .label { fill:#52606d; font-size:12px; }
.chart .legend { fill:#3e4c59; font-size:12px; }
.chart .line { fill:none; stroke-width:2.2; stroke-linejoin:round; }
.chart .err { stroke-width:1.6; } .chart .dash { stroke-dasharray:6 4; }
.s0 { stroke:#2563eb; fill:#2563eb; } .s1 { stroke:#db2777; fill:#db2777; }
.s2 { stroke:#059669; fill:#059669; } .s3 { stroke:#9aa5b1; fill:#9aa5b1; }
.chart .dot { stroke:#fff; stroke-width:1; } .chart .dot.hi { stroke:#111827; stroke-width:2; }
.chart .bar { stroke:none; opacity:.85; }
.chart .ref { stroke:#9aa5b1; stroke-dasharray:4 4; } .chart .reflabel { fill:#616e7c; font-size:11px; }
.chart .zero { stroke:#3e4c59; stroke-width:1; }
.chart .band2 { fill:#bfdbfe; } .chart .band1 { fill:#60a5fa; }
.chart .est { fill:#1e3a8a; } .chart .truth { fill:#f59e0b; stroke:#92400e; }
.chart .pname { fill:#1f2933; font-size:14px; font-weight:600; }
.chart .pval { fill:#3e4c59; font-size:13px; font-family: ui-monospace, Menlo, Consolas, monospace; }
.pair .mline { stroke:#3b82f6; stroke-width:1; opacity:.7; } .pair .mline.out { stroke:#ef4444; opacity:.45; }
.pair .mpt { fill:#1d4ed8; } .pair .mpt.out { fill:#ef4444; }
.pair .epi { stroke-width:1.6; opacity:.9; } .pair .epipt { stroke:#fff; stroke-width:1.2; }
.pair .noimg { fill:#e4e7eb; } .pair .noimgtext { fill:#7b8794; font-size:13px; }
.pair .paneltag { fill:#fff; font-size:12px; font-weight:600; }
.pair .tagbg { fill:#111827; opacity:.6; }
"""


def _section(sid: str, title: str, lead: str, body: str) -> str:
    lead_html = f'<p class="lead">{lead}</p>' if lead else ""
    return f'<section id="{sid}"><h2>{esc(title)}</h2>{lead_html}{body}</section>'


def _figure(content: str, caption: str) -> str:
    return f"<figure>{content}<figcaption>{caption}</figcaption></figure>"


def _code(w) -> Reason:
    """A warning's code: a ``Note``'s own, ``OTHER`` for bare words."""
    return w.code if isinstance(w, Note) else Reason.OTHER


def _level(result: CalibrationResult, name: str) -> str:
    lv = result.determinacy.get(name)
    return "" if lv is None else Determinacy(lv).name.lower()


# ------------------------------------------------------------------------------------------------ sections
def _hero(result: CalibrationResult) -> str:
    i, sd, d = result.intrinsics, result.stddev, result.diagnostics
    cards = []
    for name in PARAMETER_NAMES:
        v = getattr(i, name)
        s = (
            f"± {2 * sd[name]:.3g} px (2σ)"
            if name in sd
            else "held fixed"
            if result.covariance is not None
            else ""
        )
        level = _level(result, name)
        if level and level != "determined":
            s += f" · {level}"
        t = f'<div class="t">truth {getattr(d.truth, name):.2f}</div>' if d.truth is not None else ""
        cards.append(
            f'<div class="card"><div class="k">{name}</div><div class="v">{v:.2f}</div>'
            f'<div class="s">{esc(s)}</div>{t}</div>'
        )
    w, h = result.image_size
    fov = 2 * np.degrees(np.arctan2(w / 2, i.fx))
    extra = [("image", f"{w} × {h}"), ("horizontal view", f"{fov:.1f}°")]
    if result.rms is not None:
        extra.append(("rms error", f"{result.rms:.3g} px"))
    n = (
        len(result.poses)
        if result.poses is not None
        else len(result.frames)
        if result.frames is not None
        else None
    )
    if n is not None:
        extra.append(("views", str(n)))
    if d.seconds is not None:
        extra.append(("time", f"{d.seconds:.1f} s"))
    for k, v in extra:
        cards.append(f'<div class="card"><div class="k">{esc(k)}</div><div class="v">{esc(v)}</div></div>')
    return f'<div class="cards">{"".join(cards)}</div>'


def _warnings(result: CalibrationResult) -> str:
    if not result.warnings:
        return ""
    items = "".join(
        f'<li><span class="code">{esc(_code(w).value)}</span>{esc(w)}</li>' for w in result.warnings
    )
    n = len(result.warnings)
    return _section(
        "warnings",
        f"{n} warning{'s' if n > 1 else ''}",
        "Read these before trusting the numbers above.",
        f'<ul class="warnings">{items}</ul>',
    )


def _decision(result: CalibrationResult) -> str:
    reasons = "".join(f"<li>{esc(r)}</li>" for r in result.reasons) or "<li>no reason was recorded</li>"
    inp = result.input
    rows = [("method", result.method), ("configuration", str(result.configuration))]
    if inp.get("kind"):
        rows.append(("input", str(inp["kind"])))
    used = list(result.diagnostics.names or inp.get("used") or ())
    paths = list(inp.get("paths") or ())
    table = "".join(
        f"<tr><td>{esc(k)}</td><td class='mono' style='text-align:left'>{esc(v)}</td></tr>" for k, v in rows
    )
    files = ""
    if used or paths:
        lst = "".join(f"<li class='mono'>{esc(p)}</li>" for p in (used or paths)[:500])
        what = "frames" if used else "paths"
        files = f"<details><summary>{len(used or paths)} input {what}</summary><ul>{lst}</ul></details>"
    body = (
        f'<div class="row"><div><table>{table}</table></div><div><ul class="reasons">{reasons}</ul></div></div>'
        f"{files}"
    )
    return _section(
        "decision", "How it was decided", "The path selfcal took, and why the evidence pointed there.", body
    )


def _centre_stddev(result: CalibrationResult) -> dict:
    """The distortion centre's standard deviations (``cx``, ``cy``) of ``result.distortion`` when the result has
    none of its own (the distortion path: its intrinsics are the model's virtual pinhole, whose centre is the
    distortion centre), else ``{}``."""
    m = result.distortion
    if result.stddev or m is None:
        return {}
    return {k: float(v) for k, v in (getattr(m, "stddev", None) or {}).items() if k in ("cx", "cy")}


def _uncertainty(result: CalibrationResult) -> str:
    sd = result.stddev or _centre_stddev(result)
    if not sd:
        return ""
    lead = "Standard deviations from the covariance of the final estimate."
    if not result.stddev:
        lead = (
            "Standard deviations of the distortion centre, from the covariance of the lens fit (the virtual "
            "pinhole's centre); the distortion path gives its focal length f(0) none."
        )
    truth = result.diagnostics.truth
    rows = []
    for name in PARAMETER_NAMES:
        if name not in sd:
            continue
        v, s = getattr(result.intrinsics, name), float(sd[name])
        rel = f" ({200 * s / abs(v):.2g}%)" if name in ("fx", "fy") and v else ""
        level = _level(result, name)
        row = {
            "name": name,
            "value": v,
            "sigma": s,
            "text": f"{v:.2f} ± {2 * s:.3g}{rel}" + (f" {level}" if level else ""),
        }
        if truth is not None:
            row["truth"] = getattr(truth, name)
        rows.append(row)
    cap = (
        "Each bar spans the estimate ± 2σ (dark: ± 1σ), all on one pixel axis so they compare directly; the "
        "word after each value is the determinacy policy's verdict on it."
    )
    if truth is not None:
        cap += " The orange diamond is the true value."
    return _section(
        "uncertainty",
        "How sure is it?",
        lead,
        _figure(interval_rows(rows, width=820, title="uncertainty of each parameter"), cap),
    )


def _pairs(result: CalibrationResult) -> str:
    d = result.diagnostics
    pairs = [p for p in d.pairs if p.n_matches > 0]
    if not pairs:
        return ""
    order = sorted(range(len(pairs)), key=lambda k: -pairs[k].n_matches)
    figs = []
    for k in order[:2]:
        p = pairs[k]
        figs.append(
            _figure(
                pair_figure(p, result.image_size, d.thumbnails, kind="matches"),
                f"Views {p.i} and {p.j}: {p.n_matches} matches, {p.n_inliers} inliers, {esc(p.configuration)} "
                "(blue: inliers, red: rejected).",
            )
        )
    body = "".join(figs)
    epi = [p for p in pairs if p.F is not None and p.F_inliers is not None]
    if epi:
        p = max(epi, key=lambda q: (q.configuration is Configuration.GENERAL, q.n_matches))
        body += _figure(
            pair_figure(p, result.image_size, d.thumbnails, kind="epipolar"),
            f"Epipolar lines of views {p.i} and {p.j}: each point's line in the other view, one colour per "
            "correspondence. With a good fundamental matrix every line passes through its partner point.",
        )
    return _section(
        "matches", "Matches and epipolar geometry", "What the calibration was computed from.", body
    )


_BOLD = ' style="font-weight:700"'


def _kruppa(result: CalibrationResult) -> str:
    d = result.diagnostics
    cands = list(d.kruppa_candidates)
    if not cands:
        return ""
    cams = [c.intrinsics for c in cands]
    votes = [int(c.score) for c in cands]
    fx = np.array([c.fx for c in cams])
    fy = np.array([c.fy for c in cams])
    chosen = int(np.argmin([np.linalg.norm(c.params[:4] - result.intrinsics.params[:4]) for c in cams]))
    series = [
        {"x": fx, "y": fy, "markers": True, "line": False, "highlight": [chosen], "label": "candidates"}
    ]
    if d.truth is not None:
        series.append(
            {
                "x": [d.truth.fx],
                "y": [d.truth.fy],
                "markers": True,
                "line": False,
                "cls": "s2",
                "label": "truth",
            }
        )
    chart = line_chart(
        series, xlabel="fx (px)", ylabel="fy (px)", width=460, height=320, title="Kruppa candidates"
    )
    rank = sorted(range(len(cams)), key=lambda k: -votes[k])
    shown = [chosen] + [k for k in rank if k != chosen][:11]  # the best supported first
    rows = "".join(
        f"<tr{_BOLD if k == chosen else ''}><td>{k + 1}{' ✓' if k == chosen else ''}</td>"
        f"<td>{cams[k].fx:.1f}</td><td>{cams[k].fy:.1f}</td><td>{cams[k].cx:.1f}</td><td>{cams[k].cy:.1f}</td>"
        f"<td>{votes[k]}</td></tr>"
        for k in shown
    )
    more = f"<p class='note'>and {len(cams) - len(shown)} more</p>" if len(cams) > len(shown) else ""
    table = (
        "<table><tr><th>#</th><th>fx</th><th>fy</th><th>cx</th><th>cy</th><th>votes</th></tr>"
        f"{rows}</table>{more}"
    )
    cap = "Every admissible solution of the Kruppa equations; the ringed one is nearest the final estimate."
    body = f'<div class="row">{_figure(chart, cap)}<div>{table}</div></div>'
    if d.kruppa_residuals is not None and len(d.kruppa_residuals):
        r = np.asarray(d.kruppa_residuals, dtype=np.float64).ravel()
        res_chart = line_chart(
            [{"x": np.arange(len(r)), "y": r, "markers": True, "line": False, "label": "residual"}],
            xlabel="displacement",
            ylabel="Kruppa residual",
            ylim=(0.0, max(float(np.nanmax(r)) * 1.15, 1e-12)),
            title="Kruppa residual per displacement",
        )
        body += _figure(
            res_chart,
            f"The norm of each displacement's Kruppa proportionality error at the start ({len(r)} displacements, "
            f"median {float(np.nanmedian(r)):.3g}): one far above the others is a pair to doubt.",
        )
    return _section(
        "kruppa",
        f"Kruppa candidates ({len(cams)})",
        "The Kruppa equations have several solutions; the one most consistent with all views is kept.",
        body,
    )


def _per_view_rms(result: CalibrationResult) -> str:
    d = result.diagnostics
    if d.rms_per_view is None or len(d.rms_per_view) < 2:
        return ""
    v = np.asarray(d.rms_per_view, dtype=np.float64).ravel()
    if not np.any(np.isfinite(v)):
        return ""
    chart = line_chart(
        [{"x": np.arange(len(v)), "y": v, "markers": True, "line": False, "label": "rms per view"}],
        xlabel="view",
        ylabel="reprojection rms (px)",
        ylim=(0.0, max(float(np.nanmax(v)) * 1.15, 1e-6)),
        title="rms per view",
    )
    worst = int(np.nanargmax(v))
    who = f" ({esc(d.names[worst])})" if worst < len(d.names) else ""
    left = int(np.count_nonzero(~np.isfinite(v)))
    out = f"; {left} view{'s' if left > 1 else ''} left out" if left else ""
    return _figure(
        chart, f"Reprojection rms of each view; the worst is view {worst}{who}, {v[worst]:.3g} px{out}."
    )


def _residual_histogram(a: np.ndarray, unit: str, what: str, words: str) -> str:
    """The histogram figure of the finite residuals ``a`` (in ``unit``), its median and rms marked; the caption
    counts ``what`` and ends with ``words``."""
    rms, med = float(np.sqrt(np.mean(a**2))), float(np.median(np.abs(a)))
    marks = ((med, f"median {med:.3g}"), (rms, f"rms {rms:.3g}"))
    return _figure(
        histogram(a, bins=HISTOGRAM_BINS, xlabel=f"residual ({unit})", marks=marks, title="residuals"),
        f"{a.size} {what}, median {med:.3g} {unit}, rms {rms:.3g} {unit}, max {float(np.abs(a).max()):.3g} "
        f"{unit} ({words}).",
    )


def _residuals(result: CalibrationResult) -> str:
    figs = [_per_view_rms(result)]
    res = result.diagnostics.residuals
    if res is not None:
        a = np.asarray(res, dtype=np.float64).ravel()
        a = a[np.isfinite(a)]
        if a.size:
            figs.append(
                _residual_histogram(a, "px", "residuals", _RESIDUAL_WORDS.get(result.method, "pixels"))
            )
    figs.append(_line_residuals(result))
    if not any(figs):
        return ""
    return _section(
        "residuals",
        "Residuals",
        "How well the final model explains the measurements: a tight peak near zero, without a long tail.",
        f'<div class="row">{"".join(figs)}</div>',
    )


def _line_angles(result: CalibrationResult) -> np.ndarray | None:
    """The distortion fit's residuals when the path recorded no others: the angle (milliradians) between each
    ray of a line and its line's best plane through the optical centre (``RadialModel.line_residuals``)."""
    d, m = result.diagnostics, result.distortion
    if d.residuals is not None or m is None or not getattr(m, "line_residuals", ()):
        return None
    a = 1e3 * np.abs(np.concatenate([np.asarray(r, dtype=np.float64).ravel() for r in m.line_residuals]))
    a = a[np.isfinite(a)]
    return a if a.size else None


def _line_residuals(result: CalibrationResult) -> str:
    a = _line_angles(result)
    if a is None:
        return ""
    px = result.distortion.rms
    said = f"; {px:.3g} px rms as image distance to the lines' curves" if px is not None else ""
    words = f"the angle between each ray of a line and its line's best plane through the optical centre{said}"
    return _residual_histogram(a, "mrad", "rays of the lens fit's lines", words)


_RESIDUAL_WORDS = {
    "moving": "reprojection error of every inlier observation at the final estimate",
    "rotating": "transfer error of the inlier matches under the estimated rotations and intrinsics",
}


def _rectified_preview(result: CalibrationResult):
    """``(image as taken, rectified)``: the first thumbnail rectified by the model (``RadialModel.rectify_image``
    at the thumbnail's scale), or ``(None, None)`` without thumbnails."""
    thumbs, m = result.diagnostics.thumbnails, radial_model(result.distortion)
    if not thumbs:
        return None, None
    img = np.asarray(thumbs[0])
    s = img.shape[1] / result.image_size[0]
    _, values = m.samples(1.0)
    # The same lens at the thumbnail's scale: x -> (x + 0.5) s - 0.5, and f(r) -> s f(r / s).
    small = type(m).discrete((np.asarray(m.centre) + 0.5) * s - 0.5, values * s, step=s)
    return img, small.rectify_image(img)


def _distortion(result: CalibrationResult) -> str:
    if result.distortion is None:
        return ""
    m = radial_model(result.distortion)
    radii, values = sample_radial(m, result.image_size)
    fx = result.intrinsics.fx
    g = values / values[0]
    pc = np.flatnonzero(np.diff(np.sign(g)) != 0)
    vl = ((float(radii[pc[0]]), "principal circle (f = 0)"),) if pc.size else ()
    chart_f = line_chart(
        [{"x": radii, "y": g, "label": f"f(r) / f(0), {m.kind}"}],
        xlabel="distance from the distortion centre r (px)",
        ylabel="f(r) / f(0)",
        hlines=((1.0, "pinhole"),),
        vlines=vl,
        title="distortion function",
        legend="bl",
    )
    best = best_opencv(m, fx)
    g = values * (fx / values[0])
    theta = np.arctan2(radii, g)
    k = np.asarray(best.coeffs, dtype=np.float64)
    if best.kind == "fisheye":
        th = np.linspace(0, theta.max(), 200)
        r_fit = fx * th * (1 + k[0] * th**2 + k[1] * th**4 + k[2] * th**6 + k[3] * th**8)
    else:
        th = np.arctan(np.linspace(0, np.tan(min(theta.max(), np.radians(89.0))), 200))
        ru = np.tan(th)
        r_fit = fx * ru * (1 + k[0] * ru**2 + k[1] * ru**4 + k[4] * ru**6)
    keep = r_fit <= min(radii[-1], best.max_radius) * 1.02  # where the fit was made
    name = OPENCV_NAMES[best.kind]
    fit_label = f"OpenCV {name} fit"
    if theta.max() < np.radians(60):
        # A moderate lens: how far rectification moves a pixel says more than the view angle.
        series = [
            {"x": radii, "y": fx * radii / g - radii, "label": "selfcal model"},
            {
                "x": r_fit[keep],
                "y": fx * np.tan(th[keep]) - r_fit[keep],
                "cls": "s1 dash",
                "label": fit_label,
            },
        ]
        chart_a = line_chart(
            series,
            xlabel="r (px)",
            ylabel="rectified minus observed radius (px)",
            title="displacement",
            legend="tl",
        )
    else:
        series = [
            {"x": radii, "y": np.degrees(theta), "label": "selfcal model"},
            {"x": r_fit[keep], "y": np.degrees(th[keep]), "cls": "s1 dash", "label": fit_label},
            {"x": radii, "y": np.degrees(np.arctan2(radii, fx)), "cls": "s3", "label": "pinhole"},
        ]
        chart_a = line_chart(
            series, xlabel="r (px)", ylabel="angle from the optical axis (°)", title="view angle", legend="tl"
        )
    coeffs = ", ".join(f"{c:.4g}" for c in best.coeffs)
    body = '<div class="row">' + _figure(
        chart_f,
        f"The focal length as a function of the distance to the centre ({m.centre[0]:.1f}, {m.centre[1]:.1f}); "
        "a pinhole is the flat line.",
    )
    body += _figure(
        chart_a,
        f"The OpenCV {name} model written to opencv.yaml ({esc(coeffs)}) fits it to "
        f"{best.rms:.2g} px rms, {best.max_error:.2g} px worst, up to r = {best.max_radius:.0f} px.",
    )
    body += "</div>"
    orig, rect = _rectified_preview(result)
    if rect is not None:
        pics = "".join(
            _figure(img_tag(im, alt, max_width=900), cap)
            for im, alt, cap in (
                (orig, "original image", "As taken."),
                (rect, "rectified image", "Rectified: straight lines in the scene are straight again."),
            )
            if im is not None
        )
        body += f'<div class="row" style="margin-top:14px">{pics}</div>'
    return _section(
        "distortion", "Lens distortion", "The radially symmetric model estimated from the images.", body
    )


def _scaled(i: Intrinsics, s: float) -> Intrinsics:
    """The camera ``i`` on its images resized by ``s`` (pixel centres at integers: ``x -> (x + 0.5) s - 0.5``)."""
    return Intrinsics(i.fx * s, i.fy * s, (i.cx + 0.5) * s - 0.5, (i.cy + 0.5) * s - 0.5, i.skew * s)


def _lens_curve(i: Intrinsics, image_size, lens: LensModel) -> tuple[np.ndarray, np.ndarray]:
    """``(r, displacement)`` of the camera ``i`` with ``lens``: the radius of an observed pixel from the
    principal point (px, from 0 to the farthest image corner, along the diagonal to it) and how far
    rectification moves it radially (px; positive outward; NaN beyond the radius where the lens folds back)."""
    w, h = image_size
    c = np.array([i.cx, i.cy])
    corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])
    far = corners[np.argmax(np.hypot(*(corners - c).T))]
    observed = c + np.linspace(0.0, 1.0, 129)[:, None] * (far - c)
    rectified = undistort_pixels(observed, i.K, lens)  # either branch; a fisheye: NaN from 90 degrees
    r = np.hypot(*(observed - c).T)
    return r, np.hypot(*(rectified - c).T) - r


def _lens_rectified(result: CalibrationResult, lens: LensModel):
    """``(image as taken, rectified)``: the first thumbnail through ``cv2.undistort`` with the lens's OpenCV
    vector at the thumbnail's scale, or ``(None, None)`` without thumbnails."""
    thumbs = result.diagnostics.thumbnails
    if not thumbs:
        return None, None
    img = np.asarray(thumbs[0])
    s = img.shape[1] / result.image_size[0]
    K = _scaled(result.intrinsics, s).K  # the normalised coordinates, which the lens distorts, stay
    if lens.model == FISHEYE:
        return img, cv2.fisheye.undistortImage(img, K, np.asarray(lens.opencv), Knew=K)
    return img, cv2.undistort(img, K, np.asarray(lens.opencv), newCameraMatrix=K)


def _lens(result: CalibrationResult) -> str:
    lens = radial_lens(result)
    if lens is None:
        return ""
    r, disp = _lens_curve(result.intrinsics, result.image_size, lens)
    chart = line_chart(
        [{"x": r, "y": disp, "label": f"{lens.model} lens"}],
        xlabel="distance of the observed pixel from the principal point r (px)",
        ylabel="radial displacement (px)",
        hlines=((0.0, "pinhole"),),
        title="lens displacement",
        legend="tl" if np.nanmean(disp) > 0 else "bl",
    )
    ok = np.isfinite(disp)
    end = int(np.flatnonzero(ok)[-1]) if ok.any() else 0
    folds = "" if ok.all() else f" The lens folds back beyond r = {r[end]:.0f} px: no ray lands there."
    cap = (
        f"How far rectification moves an observed pixel along its radius (outward positive): {disp[end]:+.1f} px "
        f"at r = {r[end]:.0f} px, the farthest image corner.{folds}"
    )
    sd = lens.stddev
    params = "".join(
        f"<tr><td>{esc(n)}</td><td>{v:.5g}</td><td>{f'± {2 * sd[n]:.2g}' if n in sd else ''}</td></tr>"
        for n, v in zip(lens.names, lens.params, strict=True)
    )
    table = f"<table><tr><th>parameter</th><th>value</th><th>2σ</th></tr>{params}</table>"
    why = "".join(f"<li>{esc(x)}</li>" for x in lens.reasons) or "<li>no reason was recorded</li>"
    coeffs = ", ".join(f"{v:.5g}" for v in lens.opencv)
    body = (
        '<div class="row">'
        + _figure(chart, cap)
        + f"<div><p>Chosen: <b>{esc(lens.model)}</b> (COLMAP model {lens.colmap_id}), on the coordinates "
        "normalised about the principal point.</p>"
        f"{table}<p class='note'>opencv.yaml: distortion_coefficients ({esc(coeffs)}), exact; "
        "cameras.txt: the same lens (SIMPLE_RADIAL / RADIAL, OPENCV when fx ≠ fy, FULL_OPENCV with k3, "
        "OPENCV_FISHEYE for a fisheye: cv2.fisheye).</p></div></div>"
        f'<h3 style="font-size:15px;margin:14px 0 6px">Why this model</h3><ul class="reasons">{why}</ul>'
    )
    orig, rect = _lens_rectified(result, lens)
    if rect is not None:
        pics = "".join(
            _figure(img_tag(im, alt, max_width=900), c)
            for im, alt, c in (
                (orig, "lens: original image", "As taken."),
                (
                    rect,
                    "lens: rectified image",
                    "Rectified through the lens: straight lines are straight again.",
                ),
            )
        )
        body += f'<div class="row" style="margin-top:14px">{pics}</div>'
    return _section(
        "lens",
        "Lens",
        "The radial lens the bundle adjustment refined with the intrinsics, chosen by the evidence.",
        body,
    )


def _frame_stddev_fx(result: CalibrationResult) -> np.ndarray | None:
    """Each frame's ``fx`` standard deviation (``Diagnostics.frame_stddev``), ``None`` when not recorded."""
    sd = result.diagnostics.frame_stddev
    if sd is None or result.frames is None or len(sd) != len(result.frames):
        return None
    return np.array([float(s.get("fx", np.nan)) for s in sd])


def _zoom(result: CalibrationResult) -> str:
    frames = result.frames
    if frames is None or len(frames) < 2:
        return ""
    d = result.diagnostics
    fx = np.array([f.fx for f in frames])
    fy = np.array([f.fy for f in frames])
    v = np.arange(len(fx))
    sd = _frame_stddev_fx(result)
    err = 0.0 if sd is None else 2 * np.nan_to_num(sd)
    series = [{"x": v, "y": fx, "markers": True, "yerr": err, "label": "fx ± 2σ" if sd is not None else "fx"}]
    if not np.allclose(fx, fy):
        series.append({"x": v, "y": fy, "markers": True, "cls": "s1", "label": "fy"})
    if d.truth_frames is not None and len(d.truth_frames) == len(fx):
        series.append({"x": v, "y": [t.fx for t in d.truth_frames], "cls": "s2 dash", "label": "truth"})
    chart = line_chart(
        series, xlabel="frame", ylabel="focal length (px)", width=760, height=300, title="zoom", legend="tl"
    )
    ratio = fx.max() / fx.min()
    views = posed_views(result)
    names = [d.names[k] for k in views] if views is not None and d.names else []
    rows = "".join(
        f"<tr><td>{k}</td><td class='mono' style='text-align:left'>{esc(names[k]) if k < len(names) else ''}"
        f"</td><td>{f.fx:.1f}</td><td>{'' if sd is None else f'{sd[k]:.2g}'}</td><td>{f.fy:.1f}</td>"
        f"<td>{f.cx:.1f}</td><td>{f.cy:.1f}</td></tr>"
        for k, f in enumerate(frames)
    )
    table = (
        "<details><summary>every frame's intrinsics</summary><table><tr><th>frame</th><th>name</th>"
        f"<th>fx</th><th>σ fx</th><th>fy</th><th>cx</th><th>cy</th></tr>{rows}</table></details>"
    )
    cap = "Each frame's focal length; the first frame's is reported as the camera's intrinsics."
    if sd is not None:
        cap += " The bars are ± 2σ of each frame's fx."
    return _section(
        "zoom",
        "Focal length per frame",
        f"A zooming camera: the focal length varies by a factor {ratio:.2f} over {len(fx)} frames.",
        _figure(chart, cap) + table,
    )


def _zoom_lens(result: CalibrationResult) -> str:
    """The lens of each frame of a zoom against its focal length (issue 15): ``k1`` with its ``± 2σ`` (from each
    frame's lens covariance), and how far rectification moves the farthest image corner."""
    frames, lenses = result.frames, result.frame_lenses
    if frames is None or lenses is None or len(frames) < 2 or len(lenses) != len(frames):
        return ""
    if not any(x.params for x in lenses):
        return ""
    fx = np.array([f.fx for f in frames])
    k1 = np.array([x.params[0] if x.params else 0.0 for x in lenses])
    sd = np.array(
        [np.sqrt(x.covariance[0, 0]) if x.covariance is not None and x.params else np.nan for x in lenses]
    )
    corner = np.array(
        [_lens_curve(f, result.image_size, x)[1][-1] for f, x in zip(frames, lenses, strict=True)]
    )
    order = np.argsort(fx)
    has_sd = bool(np.isfinite(sd).all())
    chart = line_chart(
        [
            {
                "x": fx[order],
                "y": k1[order],
                "markers": True,
                "yerr": 2 * sd[order] if has_sd else 0.0,
                "label": "k1 ± 2σ" if has_sd else "k1",
            }
        ],
        xlabel="focal length fx (px)",
        ylabel="radial coefficient k1",
        width=760,
        height=300,
        title="lens against the focal length",
        hlines=((0.0, "no distortion"),),
        legend="br" if np.mean(k1) < 0 else "tr",
    )
    rows = "".join(
        f"<tr><td>{k}</td><td>{fx[k]:.1f}</td><td>{esc(x.model)}</td><td>{k1[k]:+.5f}</td>"
        f"<td>{'' if not np.isfinite(sd[k]) else f'{sd[k]:.2g}'}</td><td>{corner[k]:+.2f}</td></tr>"
        for k, x in enumerate(lenses)
    )
    table = (
        "<details><summary>every frame's lens</summary><table><tr><th>frame</th><th>fx</th><th>model</th>"
        f"<th>k1</th><th>σ k1</th><th>corner moves (px)</th></tr>{rows}</table></details>"
    )
    law = "shared by every frame" if np.allclose(k1, k1[0]) else "following the zoom"
    cap = (
        f"Each frame's k1 against its focal length ({law}). Rectification moves the farthest image corner by "
        f"{corner[np.argmin(fx)]:+.1f} px at the wide end (fx {fx.min():.0f}) and {corner[np.argmax(fx)]:+.1f} px "
        f"at the long end (fx {fx.max():.0f})."
    )
    return _section(
        "zoom-lens",
        "Lens along the zoom",
        "The radial lens of every frame, refined with its intrinsics; a zoom lens distorts most at its wide end.",
        _figure(chart, cap) + table,
    )


def _mosaic_images(result: CalibrationResult):
    """The thumbnails of the frames, in frame order, or ``None`` when they are not all known."""
    thumbs = result.diagnostics.thumbnails
    if not thumbs or result.frames is None or not result.poses or len(result.poses) != len(result.frames):
        return None
    views = posed_views(result)
    if views is None or len(thumbs) != len(result.diagnostics.names):
        return None
    return [thumbs[v] for v in views]


def _mosaic(result: CalibrationResult) -> str:
    images = _mosaic_images(result)
    if images is None:
        return ""
    s = np.asarray(images[0]).shape[1] / result.image_size[0]
    Ks = [_scaled(f, s) for f in result.frames]
    pano, _ = mosaic(images, Ks, [np.asarray(R, dtype=np.float64) for R, _ in result.poses], max_size=1600)
    tag = img_tag(pano, "mosaic", max_width=1100)
    if not tag:
        return ""
    return _section(
        "mosaic",
        "Mosaic",
        "The views warped into one panorama with the estimated rotations and intrinsics: seams that line up "
        "mean a consistent calibration.",
        tag,
    )


def _scene(result: CalibrationResult) -> str:
    if not result.poses:
        return ""
    C = np.array([-np.asarray(R, float).T @ np.asarray(t, float).ravel() for R, t in result.poses])
    if np.allclose(C, 0):
        return ""  # a rotating camera: every centre at the origin
    series = []
    if result.points is not None:
        P = np.asarray(result.points, dtype=np.float64).reshape(-1, 3)
        P = P[np.all(np.isfinite(P), axis=1)]
        if len(P) > 3000:
            P = P[np.random.default_rng(0).choice(len(P), 3000, replace=False)]
        if len(P):
            series.append(
                {"x": P[:, 0], "y": P[:, 2], "markers": True, "line": False, "cls": "s3", "label": "points"}
            )
    series.append({"x": C[:, 0], "y": C[:, 2], "markers": True, "label": "cameras", "highlight": [0]})
    x = np.concatenate([s["x"] for s in series])
    z = np.concatenate([s["y"] for s in series])
    # the view: the points but their farthest 1% (dropped), and every camera with its axis tick
    lo = np.array([min(np.percentile(x, 1), C[:, 0].min()), max(np.percentile(x, 99), C[:, 0].max())])
    hi = np.array([min(np.percentile(z, 1), C[:, 2].min()), max(np.percentile(z, 99), C[:, 2].max())])
    half = 0.62 * max(hi[1] - hi[0], lo[1] - lo[0], 1e-9)
    if len(series) > 1:
        inside = (series[0]["x"] >= lo[0]) & (series[0]["x"] <= lo[1])
        inside &= (series[0]["y"] >= hi[0]) & (series[0]["y"] <= hi[1])
        series[0] = {**series[0], "x": series[0]["x"][inside], "y": series[0]["y"][inside]}
    # each camera's viewing direction (its optical axis R^T e3, seen from above)
    for (R, _), c in zip(result.poses, C, strict=True):
        d = np.asarray(R, float)[2]
        d = d[[0, 2]] / (np.hypot(d[0], d[2]) or 1.0) * 0.12 * half
        series.append({"x": [c[0], c[0] + d[0]], "y": [c[2], c[2] + d[1]], "cls": "s1"})
    cx, cz = (lo[0] + lo[1]) / 2, (hi[0] + hi[1]) / 2
    chart = line_chart(
        series,
        xlabel="X",
        ylabel="Z",
        width=560,
        height=480,
        title="scene from above",
        xlim=(cx - half * 1.1, cx + half * 1.1),
        ylim=(cz - half, cz + half),
    )
    return _section(
        "scene",
        "Cameras and scene, from above",
        f"{len(C)} camera centres (the first ringed) and the reconstructed points, in the first camera's frame "
        "up to scale.",
        _figure(chart, "Top view (X to the right, Z forward)."),
    )


def _details(result: CalibrationResult) -> str:
    K = result.intrinsics.K
    krows = "".join("<tr>" + "".join(f"<td>{v:.4f}</td>" for v in row) + "</tr>" for row in K)
    body = f"<h3 style='font-size:15px;margin:0 0 6px'>K</h3><table>{krows}</table>"
    if result.covariance is not None:
        cov = np.asarray(result.covariance, dtype=np.float64)
        head = "<tr><th></th>" + "".join(f"<th>{n}</th>" for n in PARAMETER_NAMES) + "</tr>"
        rows = "".join(
            f"<tr><td>{n}</td>" + "".join(f"<td>{v:.3g}</td>" for v in cov[k]) + "</tr>"
            for k, n in enumerate(PARAMETER_NAMES)
        )
        body += f"<details><summary>covariance (px²)</summary><table>{head}{rows}</table></details>"
    body += (
        "<p class='note'>Pixel coordinates follow OpenCV (centre of the top-left pixel is (0, 0)); a camera maps a "
        "world point X to x ~ K (R X + t). Written alongside: calibration.json, opencv.yaml, colmap/.</p>"
    )
    return _section("details", "Numbers", "", body)


def _absent(result: CalibrationResult) -> str:
    """One line per figure the page would show that this result has no data for (never drawn from made-up data)."""
    d = result.diagnostics
    lines = []
    if not (result.stddev or _centre_stddev(result)):
        lines.append("uncertainty of each parameter: the path recorded no covariance")
    if not d.pairs:
        lines.append("matches and epipolar lines: no pairs were recorded")
    else:
        if not any(p.F is not None and p.F_inliers is not None for p in d.pairs):
            lines.append("epipolar lines: no pair has a fundamental matrix")
        if not d.thumbnails:
            lines.append("photographs under the matches: no thumbnails (correspondence input)")
    if not d.kruppa_candidates:
        lines.append(
            "Kruppa candidates: none recorded (only the moving-camera path solves the Kruppa equations)"
        )
    if d.residuals is None and _line_angles(result) is None:
        lines.append("residual histogram: the path recorded no residuals")
    if result.frames is not None and len(result.frames) > 1:
        if _frame_stddev_fx(result) is None:
            lines.append(
                "error bars of the per-frame focal length: no per-frame standard deviations recorded"
            )
        if _mosaic_images(result) is None:
            lines.append("mosaic: the thumbnails of the frames are not all known")
    if not lines:
        return ""
    items = "".join(f"<li>{esc(x)}</li>" for x in lines)
    return _section(
        "absent", "Not shown", "Figures this result has no data for.", f'<ul class="absent">{items}</ul>'
    )


_SECTIONS = (
    _warnings,
    _uncertainty,
    _decision,
    _pairs,
    _kruppa,
    _residuals,
    _distortion,
    _lens,
    _zoom,
    _zoom_lens,
    _mosaic,
    _scene,
    _absent,
)


def _badge(result: CalibrationResult) -> str:
    """The page's verdict at a glance, the first that applies: ``degenerate configuration`` (the two-view
    evidence determines nothing, whatever the numbers say), ``fallback: n warnings`` (another path answered
    after the first refused: code ``fallback``), ``n warnings``, ``weak: ...`` (the determinacy policy calls a
    parameter weak or worse), ``no uncertainty`` (no parameter has a standard deviation: nothing says how far
    to trust it); only then ``no warnings``."""
    n = len(result.warnings)
    many = f"{n} warning{'s' if n > 1 else ''}"
    weak = [k for k, lv in result.determinacy.items() if Determinacy(lv) >= Determinacy.WEAK]
    for cond, words in (
        (result.configuration is Configuration.DEGENERATE, "degenerate configuration"),
        (any(_code(w) is Reason.FALLBACK for w in result.warnings), f"fallback: {many}"),
        (n > 0, many),
        (bool(weak), f"weak: {', '.join(weak)}"),
        (not (result.stddev or _centre_stddev(result)), "no uncertainty"),
    ):
        if cond:
            return f'<span class="badge warn">{esc(words)}</span>'
    return '<span class="badge ok">no warnings</span>'


def render_html(result: CalibrationResult, *, title: str = "Camera calibration") -> str:
    """The report page of ``result`` as one HTML string (UTF-8, self-contained).

    A figure that cannot be computed from valid data (a ``SelfCalError``: e.g. a lens no OpenCV model holds) is
    replaced by a one-line note naming the problem; a figure whose data is absent is listed under "Not shown".

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> from selfcal.reasons import Note, Reason
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> w = Note(Reason.WEAK_PARAMETER, "the principal point is weakly constrained", parameters=("cx", "cy"))
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL,
    ...                       warnings=(w,))
    >>> page = render_html(r)
    >>> page.startswith("<!DOCTYPE html>"), "weakly constrained" in page, "weak-parameter" in page
    (True, True, True)
    >>> render_html({"fx": 800})
    Traceback (most recent call last):
    ...
    TypeError: render_html needs a CalibrationResult, got dict
    """
    if not isinstance(result, CalibrationResult):
        raise TypeError(f"render_html needs a CalibrationResult, got {type(result).__name__}")
    parts = []
    for build in _SECTIONS:
        try:
            parts.append(build(result))
        except SelfCalError as exc:
            name = build.__name__.strip("_")
            parts.append(
                f'<section><p class="note">The {name} figure could not be drawn: {esc(exc)}</p></section>'
            )
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    header = (
        f'<header class="top"><div><h1>{esc(title)}</h1><p class="sub">{esc(result.method)} · '
        f"{esc(result.configuration)} · {stamp}</p></div>{_badge(result)}</header>"
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)} — selfcal</title><style>{_CSS}</style></head><body><main>"
        + header
        + _hero(result)
        + "".join(parts)
        + _details(result)
        + f"<footer>selfcal {esc(VERSION)} · {esc(SCHEMA_NOTE)}</footer></main></body></html>\n"
    )


#: The footer's word on the files written beside the page.
SCHEMA_NOTE = "calibration.json schema selfcal.calibration/2"
