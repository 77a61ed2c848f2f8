"""``mosaic``: the frames of a rotating camera warped with OpenCV (``cv2.remap``) onto a common cylinder or plane
using their recovered intrinsics and rotations, averaged where they overlap — the visual check of a calibration.

Convention: ``R_k`` maps frame-0 camera coordinates to frame k (``x_k ~ K_k R_k d``); the mosaic is drawn in the
camera frame of ``reference`` with its focal length as the scale (pixels per radian on the cylinder).
"""

from __future__ import annotations

import cv2
import numpy as np

from .._validate import check_choice
from ..camera import Intrinsics
from ..errors import InputError

__all__ = ["mosaic"]

PROJECTIONS = ("cylindrical", "planar")


def _rays(projection, u, v, f):
    """Unit-free rays (reference camera frame) of canvas coordinates ``u, v`` (already offset, pixels / f)."""
    if projection == "cylindrical":
        return np.stack([np.sin(u), v, np.cos(u)], axis=-1)
    return np.stack([u, v, np.ones_like(u)], axis=-1)


def _canvas_coords(projection, d):
    """Inverse of :func:`_rays` for rays ``d`` (..., 3); NaN for rays the projection cannot show."""
    if projection == "cylindrical":
        r = np.hypot(d[..., 0], d[..., 2])
        return np.stack([np.arctan2(d[..., 0], d[..., 2]), d[..., 1] / r], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = d[..., :2] / d[..., 2:3]
    uv[d[..., 2] <= 1e-6] = np.nan
    return uv


def mosaic(
    images,
    intrinsics,
    rotations,
    *,
    projection: str = "cylindrical",
    reference: int = 0,
    max_size: int = 4000,
    layers: bool = False,
):
    """Warp ``images`` onto one cylinder or plane with their ``intrinsics`` and ``rotations``.

    Parameters
    ----------
    images : sequence of F images (grey ``(h, w)`` or colour ``(h, w, c)``, uint8 or float).
    intrinsics : F :class:`~selfcal.Intrinsics` (or 3x3 K arrays), e.g. ``RotatingResult.intrinsics``.
    rotations : (F, 3, 3) ``R_k`` frame 0 -> frame k, e.g. ``RotatingResult.rotations``.
    projection : ``"cylindrical"`` (default; vertical axis of the reference camera) or ``"planar"``
        (the reference image plane; needs every frame within 90 degrees of the reference).
    reference : frame whose camera defines the mosaic's axes and scale.
    max_size : the larger side of the canvas is at most this (the scale is reduced to fit).
    layers : also return every frame warped alone onto the canvas, ``(F, H, W[, C])`` float64, NaN where the
        frame does not reach (to inspect the overlaps; memory grows with F).

    Returns
    -------
    (canvas, coverage) or (canvas, coverage, stack) : the mosaic (same dtype and channels as the images), a
        ``(H, W)`` int array counting the frames that cover each pixel (0 outside every frame) and, with
        ``layers=True``, the warped frames.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal import Intrinsics
    >>> from selfcal.rotating import mosaic, rotation_from_pan_tilt_roll
    >>> K = Intrinsics(300, 300, 159.5, 119.5)
    >>> imgs = [np.full((240, 320), 100, np.uint8), np.full((240, 320), 200, np.uint8)]
    >>> pano, cover = mosaic(imgs, [K, K], [np.eye(3), rotation_from_pan_tilt_roll(20, 0)])
    >>> pano.shape[1] > 320, int(cover.max())
    (True, 2)
    """
    check_choice(projection, PROJECTIONS, "projection")
    imgs = [np.asarray(im) for im in images]
    Ks = [k.K if isinstance(k, Intrinsics) else np.asarray(k, dtype=np.float64) for k in intrinsics]
    R = np.asarray(rotations, dtype=np.float64)
    n = len(imgs)
    if n == 0 or len(Ks) != n or R.shape != (n, 3, 3):
        raise InputError(f"need as many intrinsics and rotations as images: {n}, {len(Ks)}, {R.shape}")
    if not 0 <= reference < n:
        raise InputError(f"reference must index a frame, got {reference}")
    if any(im.shape[:2] != imgs[0].shape[:2] or im.ndim != imgs[0].ndim for im in imgs):
        raise InputError("all images must have the same size and number of channels")
    if not np.isfinite(R).all():
        raise InputError("rotations contain NaN: mosaic only the reliable frames")
    h, w = imgs[0].shape[:2]
    f = float(Ks[reference][1, 1])
    Rref = R[reference]
    # Canvas bounds: every frame's border, as rays in the reference frame.
    t = np.linspace(0, 1, 33)
    border = np.concatenate(
        [
            np.stack([t * (w - 1), 0 * t], 1),
            np.stack([t * (w - 1), 0 * t + h - 1], 1),
            np.stack([0 * t, t * (h - 1)], 1),
            np.stack([0 * t + w - 1, t * (h - 1)], 1),
        ]
    )
    pts = []
    for K, Rk in zip(Ks, R, strict=True):
        d = np.hstack([border, np.ones((len(border), 1))]) @ np.linalg.inv(K).T @ Rk @ Rref.T
        pts.append(_canvas_coords(projection, d))
    pts = np.concatenate(pts)
    pts = pts[np.isfinite(pts).all(1)]
    lo, hi = pts.min(0), pts.max(0)
    scale = min(f, (max_size - 1) / max(float((hi - lo).max()), 1e-9))
    W, Hh = (np.ceil((hi - lo) * scale).astype(int) + 1).tolist()
    u, v = np.meshgrid(lo[0] + np.arange(W) / scale, lo[1] + np.arange(Hh) / scale)
    rays = _rays(projection, u, v, f) @ Rref  # reference frame -> frame 0
    acc = np.zeros((Hh, W) + imgs[0].shape[2:], dtype=np.float64)
    cover = np.zeros((Hh, W), dtype=int)
    stack = []
    for im, K, Rk in zip(imgs, Ks, R, strict=True):
        x = rays @ (K @ Rk).T
        front = x[..., 2] > 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            mx = np.where(front, x[..., 0] / x[..., 2], -1.0).astype(np.float32)
            my = np.where(front, x[..., 1] / x[..., 2], -1.0).astype(np.float32)
        inside = front & (mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1)
        warped = cv2.remap(im.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        acc[inside] += warped[inside]
        cover += inside
        if layers:
            stack.append(np.where(inside.reshape(inside.shape + (1,) * (acc.ndim - 2)), warped, np.nan))
    out = acc / np.maximum(cover, 1).reshape(cover.shape + (1,) * (acc.ndim - 2))
    if np.issubdtype(imgs[0].dtype, np.integer):
        out = np.clip(np.rint(out), np.iinfo(imgs[0].dtype).min, np.iinfo(imgs[0].dtype).max)
    if layers:
        return out.astype(imgs[0].dtype), cover, np.array(stack, dtype=np.float64)
    return out.astype(imgs[0].dtype), cover
