"""Pictures for the report: images embedded as base64 data URIs (encoded by OpenCV), and SVG overlays drawn on
them — point matches between two views and epipolar lines (``l2 = F x1``, ``l1 = F^T x2``, with
``x2^T F x1 = 0``; pixel centres at integers as in OpenCV)."""

from __future__ import annotations

import base64

import cv2
import numpy as np

from .svg import esc

__all__ = ["to_uint8", "data_uri", "img_tag", "pair_figure", "clip_line"]

_PANEL_W = 440
_PALETTE = ("#2563eb", "#db2777", "#059669", "#d97706", "#7c3aed", "#0891b2", "#dc2626", "#65a30d")


def to_uint8(img) -> np.ndarray | None:
    """An 8-bit BGR or grey image from uint8/uint16/float arrays (floats in [0, 1] or [0, 255]); ``None`` if not
    an image."""
    if img is None:
        return None
    a = np.asarray(img)
    if a.ndim not in (2, 3) or a.size == 0 or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)):
        return None
    if a.dtype != np.uint8:
        a = a.astype(np.float64)
        a = np.nan_to_num(a)
        hi = a.max()
        a = a * (255.0 if hi <= 1.0 else 255.0 / 65535.0 if hi > 255 else 1.0)
        a = np.clip(a, 0, 255).astype(np.uint8)
    if a.ndim == 3 and a.shape[2] == 4:
        a = cv2.cvtColor(a, cv2.COLOR_BGRA2BGR)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    return a


def data_uri(img, *, max_width: int = 960) -> str | None:
    """``data:image/jpeg;base64,...`` of ``img`` downscaled to at most ``max_width`` px wide, or ``None``."""
    a = to_uint8(img)
    if a is None:
        return None
    if a.shape[1] > max_width:
        s = max_width / a.shape[1]
        a = cv2.resize(a, (max_width, max(1, round(a.shape[0] * s))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", a, [cv2.IMWRITE_JPEG_QUALITY, 88])
    if not ok:
        return None
    return "data:image/jpeg;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def img_tag(img, alt: str, *, max_width: int = 960) -> str:
    """An ``<img>`` with the image inline, or an empty string when there is none."""
    uri = data_uri(img, max_width=max_width)
    return "" if uri is None else f'<img class="photo" src="{uri}" alt="{esc(alt)}">'


def clip_line(l, w: float, h: float) -> tuple[float, float, float, float] | None:
    """Endpoints of the image line ``l = (a, b, c)`` (``a x + b y + c = 0``) inside ``[0, w] x [0, h]``."""
    a, b, c = (float(v) for v in l)
    pts = []
    if abs(b) > 1e-12:
        for x in (0.0, w):
            y = -(a * x + c) / b
            if -1e-9 <= y <= h + 1e-9:
                pts.append((x, y))
    if abs(a) > 1e-12:
        for y in (0.0, h):
            x = -(b * y + c) / a
            if -1e-9 <= x <= w + 1e-9:
                pts.append((x, y))
    if len(pts) < 2:
        return None
    pts = sorted(set(pts))
    return (*pts[0], *pts[-1])


def _panel(img, size, x0: float, scale: float, label: str) -> str:
    w, h = size
    uri = data_uri(img, max_width=2 * _PANEL_W)
    pw, ph = w * scale, h * scale
    if uri is None:
        return (
            f'<rect class="noimg" x="{x0:.1f}" y="0" width="{pw:.1f}" height="{ph:.1f}"/>'
            f'<text class="noimgtext" x="{x0 + pw / 2:.1f}" y="{ph / 2:.1f}" text-anchor="middle">{esc(label)}</text>'
        )
    return (
        f'<image x="{x0:.1f}" y="0" width="{pw:.1f}" height="{ph:.1f}" preserveAspectRatio="none" href="{uri}"/>'
        f'<rect class="tagbg" x="{x0 + 6:.1f}" y="6" width="{7 * len(label) + 12}" height="19" rx="4"/>'
        f'<text class="paneltag" x="{x0 + 12:.1f}" y="20">{esc(label)}</text>'
    )


def _inlier_mask(inliers, n: int) -> np.ndarray:
    """A pair's boolean inlier mask (``PairGeometry`` keeps masks), all true when the pair has none."""
    return np.ones(n, bool) if inliers is None else np.asarray(inliers, dtype=bool).reshape(n)


def pair_figure(pair, size, images=(), *, kind: str = "matches", max_lines: int = 60, rng=None) -> str:
    """Two views side by side in one SVG: ``kind="matches"`` joins matched points (inliers blue, outliers red);
    ``kind="epipolar"`` draws, for a few inliers of ``F``, the epipolar line of each point in the other view
    (one colour per correspondence), so a correct ``F`` makes every line pass through its point.

    ``pair`` is a :class:`selfcal.records.PairGeometry` (``i``, ``j``, ``x1``, ``x2``, ``inliers``, ``F``,
    ``F_inliers``); ``images`` the thumbnails of the views (any size, scaled to ``size``), ``()`` for none.
    """
    w, h = size
    x1 = np.asarray(pair.x1, float).reshape(-1, 2)
    x2 = np.asarray(pair.x2, float).reshape(-1, 2)
    inl = _inlier_mask(pair.F_inliers if kind == "epipolar" else pair.inliers, len(x1))
    i, j = pair.i, pair.j
    gap = 14
    scale = _PANEL_W / w
    pw, ph = w * scale, h * scale
    ims = list(images)
    im1 = ims[i] if 0 <= i < len(ims) else None
    im2 = ims[j] if 0 <= j < len(ims) else None
    body = [_panel(im1, size, 0.0, scale, f"view {i}"), _panel(im2, size, pw + gap, scale, f"view {j}")]
    rng = np.random.default_rng(0) if rng is None else rng
    if kind == "matches":
        idx = np.arange(len(x1))
        if len(idx) > max_lines:
            idx = np.sort(rng.choice(idx, max_lines, replace=False))
        for k in idx:
            cls = "mline" if inl[k] else "mline out"
            a, b = x1[k] * scale, x2[k] * scale
            body.append(
                f'<line class="{cls}" x1="{a[0]:.1f}" y1="{a[1]:.1f}" x2="{b[0] + pw + gap:.1f}" y2="{b[1]:.1f}"/>'
            )
            for px, py in ((a[0], a[1]), (b[0] + pw + gap, b[1])):
                body.append(
                    f'<circle class="{"mpt" if inl[k] else "mpt out"}" cx="{px:.1f}" cy="{py:.1f}" r="2"/>'
                )
    else:
        F = np.asarray(pair.F, float)
        good = np.flatnonzero(inl)
        if len(good) > 10:
            good = good[np.argsort(x1[good, 0])][np.linspace(0, len(good) - 1, 10).astype(int)]
        for n, k in enumerate(good):
            col = _PALETTE[n % len(_PALETTE)]
            for xa, xb, M, x0 in ((x1[k], x2[k], F, pw + gap), (x2[k], x1[k], F.T, 0.0)):
                seg = clip_line(M @ np.array([xa[0], xa[1], 1.0]), w - 1, h - 1)
                if seg is not None:
                    u0, v0, u1, v1 = (np.array(seg) * scale).tolist()
                    body.append(
                        f'<line class="epi" stroke="{col}" x1="{u0 + x0:.1f}" y1="{v0:.1f}" '
                        f'x2="{u1 + x0:.1f}" y2="{v1:.1f}"/>'
                    )
                body.append(
                    f'<circle class="epipt" fill="{col}" cx="{xb[0] * scale + x0:.1f}" cy="{xb[1] * scale:.1f}" r="4"/>'
                )
    W = 2 * pw + gap
    return (
        f'<svg class="pair" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {W:.0f} {ph:.0f}" '
        f'width="{W:.0f}" height="{ph:.0f}" role="img">{"".join(body)}</svg>'
    )
