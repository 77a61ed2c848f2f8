"""A rotating and zooming camera through a radial lens whose distortion may change along the zoom (issue 15):
a Seo–Hong zoom (focal ``f_start * zoom ** (k / (V - 1))``, the principal point drifting, the camera panning
and tilting back and forth by up to ``rotation_deg`` about frame 0's direction so that every frame overlaps
frame 0, or sweeping by ``sweep_deg`` across the sequence as a broadcast camera does) seen through OpenCV's polynomial lens (:mod:`selfcal.lens`, ``k1, k2, k3`` on the normalised
coordinates about each frame's principal point).

``k1`` goes from ``k1`` at the wide end (frame 0) to ``k1_tele`` at the long end either linearly in ``1 / f``
(``law="inverse-focal"``, the default: a zoom lens's barrel fading as it zooms in) or linearly in ``f``
(``law="focal"``); ``k1_tele=None`` keeps one lens for every frame. Owns :class:`LensZoomScene` and
:func:`lens_zoom_sequence` (correspondences), and :class:`PhotoZoomSequence` and :func:`photo_zoom_sequence` (the
frames made from a real photo by exact homographies and the lens, for the pipeline on images).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from .._validate import as_rng
from ..camera import Intrinsics
from ..errors import InputError
from ..lens import distort_pixels, undistort_pixels
from .seo_hong import RotatingScene, _rotation

__all__ = ["LensZoomScene", "lens_zoom_sequence", "PhotoZoomSequence", "photo_zoom_sequence", "LENS_LAWS"]

#: How ``k1`` follows the focal length between the ends of the zoom.
LENS_LAWS = ("inverse-focal", "focal")


@dataclass(frozen=True)
class LensZoomScene(RotatingScene):
    """A :class:`~selfcal.simulate.seo_hong.RotatingScene` whose ``observations`` (and ``observations_true``)
    are distorted pixels; ``coefficients`` ``(V, 3)``: each frame's ``(k1, k2, k3)``; ``intrinsics`` are the
    pinhole cameras behind the lens."""

    coefficients: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def linked_matches(self, hops: int = 2, min_count: int = 8) -> dict:
        """``{(i, j): (x_i, x_j)}`` of the frames a sequence matcher links, ``j - hops <= i < j``, where they
        share ``min_count`` points or more (``selfcal.rotating.calibrate``'s ``matches``)."""
        out = {}
        for j in range(1, self.n_frames):
            for i in range(max(0, j - hops), j):
                a, b = self.matches(i, j)
                if len(a) >= min_count:
                    out[(i, j)] = (a, b)
        return out


def lens_zoom_sequence(
    rng=None,
    *,
    k1: float = -0.2,
    k1_tele: float | None = None,
    k2: float = 0.0,
    k3: float = 0.0,
    law: str = "inverse-focal",
    n_frames: int = 10,
    f_start: float = 900.0,
    zoom: float = 3.0,
    rotation_deg: float = 5.0,
    sweep_deg: float = 0.0,
    pp_drift: float = 3.0,
    image_size: tuple[int, int] = (1024, 768),
    n_points: int = 150,
    noise: float = 0.5,
) -> LensZoomScene:
    """A zoom of ``n_frames`` through a radial lens: ``n_points`` directions drawn over each frame's distorted
    image (kept where two frames see them), ``noise`` px of Gaussian noise added after the lens; points the lens pushes out of
    the image are unseen. ``sweep_deg``: a steady pan over the sequence (frame k at ``sweep_deg * k / (V - 1)``
    on top of the back-and-forth), the sweep of a broadcast or PTZ camera, whose late frames may no longer
    overlap frame 0 (link neighbours: :meth:`~selfcal.simulate.seo_hong.RotatingScene.matches` of ``k - 1, k``).

    Examples
    --------
    >>> from selfcal.simulate import lens_zoom_sequence
    >>> z = lens_zoom_sequence(0, k1=-0.2, k1_tele=0.0, n_frames=8, zoom=3.0)
    >>> z.coefficients[[0, -1], 0].round(6).tolist()
    [-0.2, 0.0]
    >>> lens_zoom_sequence(0, law="linear")
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: law must be one of ('inverse-focal', 'focal'), got 'linear'
    """
    _check_zoom(law, n_frames, f_start, zoom)
    rng = as_rng(rng)
    w, h = image_size
    pp = np.array([(w - 1) / 2, (h - 1) / 2])
    Ks, Rs = [], []
    for i in range(n_frames):
        if i:
            pp = pp + rng.normal(scale=pp_drift, size=2)
        fk = f_start * zoom ** (i / (n_frames - 1))
        Ks.append(Intrinsics(fk, fk, *pp))
        a = (
            sweep_deg * i / (n_frames - 1) + rotation_deg * np.sin(1.7 * i),
            rotation_deg * np.sin(1.1 * i + 1.0) - rotation_deg * np.sin(1.0),
        )
        Rs.append(_rotation(*a, 0.3 * rng.normal() if i else 0.0))
    C = _zoom_coefficients(np.array([K.fy for K in Ks]), k1, k1_tele, k2, k3, law)
    R = np.array(Rs)
    # directions drawn over each frame's distorted image (a barrel lens's corners see rays beyond the pinhole's
    # frame: drawn over the pinhole image, they would stay empty and the lens unobserved there)
    dirs = []
    for K, Rk, Ck in zip(Ks, R, C, strict=True):
        u = undistort_pixels(rng.uniform([0, 0], [w - 1, h - 1], size=(n_points, 2)), K, Ck)
        u = u[np.isfinite(u).all(axis=1)]
        dirs.append(np.column_stack([K.normalize(u), np.ones(len(u))]) @ Rk)  # R_k^T applied to each row
    d = np.vstack(dirs)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    obs_true = np.full((n_frames, len(d), 2), np.nan)
    for v, (K, Rk, Ck) in enumerate(zip(Ks, R, C, strict=True)):
        Xc = d @ Rk.T
        front = Xc[:, 2] > 1e-9
        x = distort_pixels(K.project(Xc[front]), K, Ck)
        inside = (x[:, 0] >= 0) & (x[:, 0] <= w - 1) & (x[:, 1] >= 0) & (x[:, 1] <= h - 1)
        obs_true[v, np.flatnonzero(front)[inside]] = x[inside]
    keep = np.isfinite(obs_true[..., 0]).sum(axis=0) >= 2
    d, obs_true = d[keep], obs_true[:, keep]
    obs = obs_true + (rng.normal(scale=noise, size=obs_true.shape) if noise > 0 else 0.0)
    return LensZoomScene(tuple(Ks), R, d, obs, obs_true, tuple(image_size), float(noise), coefficients=C)


def _check_zoom(law, n_frames, f_start, zoom) -> None:
    if law not in LENS_LAWS:
        raise InputError(f"law must be one of {LENS_LAWS}, got {law!r}")
    if n_frames < 2 or not (zoom > 0 and f_start > 0):
        raise InputError(
            f"need 2 or more frames and a positive focal and zoom, got {n_frames}, {f_start}, {zoom}"
        )


def _zoom_coefficients(f, k1, k1_tele, k2, k3, law) -> np.ndarray:
    """``(V, 3)`` ``(k1, k2, k3)`` per frame of focal ``f``: ``k1`` from ``k1`` (frame 0) to ``k1_tele`` (the
    last frame) by ``law``; ``k1_tele=None`` or a fixed focal keeps ``k1``."""
    if k1_tele is None or np.ptp(f) == 0:
        t = np.zeros(len(f))
    elif law == "inverse-focal":
        t = (1 / f[0] - 1 / f) / (1 / f[0] - 1 / f[-1])
    else:
        t = (f - f[0]) / (f[-1] - f[0])
    k1s = k1 + t * ((k1 if k1_tele is None else k1_tele) - k1)
    return np.column_stack([k1s, np.full(len(f), k2), np.full(len(f), k3)])


@dataclass(frozen=True)
class PhotoZoomSequence:
    """Frames of a rotating and zooming camera made from one photo by exact homographies and a radial lens.

    ``images``: the ``V`` frames (the photo's dtype and channels); ``intrinsics``: the pinhole camera behind the
    lens of each frame; ``rotations`` ``(V, 3, 3)``: ``R_k`` (``x_k ~ K_k R_k K_ref^-1 p`` before the lens, ``p`` a
    pixel of the photo); ``coefficients`` ``(V, 3)``: each frame's ``(k1, k2, k3)``; ``photo_intrinsics``:
    ``K_ref``, the virtual camera of the photo; ``image_size`` ``(w, h)`` of the frames."""

    images: tuple
    intrinsics: tuple
    rotations: np.ndarray
    coefficients: np.ndarray
    photo_intrinsics: Intrinsics
    image_size: tuple

    @property
    def n_frames(self) -> int:
        return len(self.images)


def _frame_pixels(w, h, step=1.0):
    """The pixel grid of a ``w x h`` frame ``(h, w, 2)`` (``step=1``) or its border ``(N, 2)`` (``step > 1``)."""
    if step == 1.0:
        return np.stack(np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)), -1)
    xs, ys = np.linspace(0, w - 1, int(w / step) + 2), np.linspace(0, h - 1, int(h / step) + 2)
    return np.vstack(
        [
            np.column_stack([xs, np.zeros_like(xs)]),
            np.column_stack([xs, np.full_like(xs, h - 1)]),
            np.column_stack([np.zeros_like(ys), ys]),
            np.column_stack([np.full_like(ys, w - 1), ys]),
        ]
    )


def _rays(pix, K, R, coefficients) -> np.ndarray:
    """The reference-frame directions ``R^T K^-1 undistort(pix)`` of a frame's distorted pixels ``(N, 2)``."""
    u = undistort_pixels(pix, K, coefficients)
    return np.column_stack([K.normalize(u), np.ones(len(u))]) @ R  # R^T applied to each row


def photo_zoom_sequence(
    photo,
    rng=None,
    *,
    n_frames: int = 8,
    f_start: float = 1400.0,
    zoom: float = 2.0,
    k1: float = -0.12,
    k1_tele: float | None = -0.02,
    k2: float = 0.0,
    k3: float = 0.0,
    law: str = "inverse-focal",
    sweep_deg: float = 35.0,
    tilt_deg: float = 3.0,
    pp_drift: float = 3.0,
    image_size: tuple[int, int] = (1024, 768),
    photo_focal: float | None = None,
) -> PhotoZoomSequence:
    """A broadcast-like zoom made from a real photo: the photo is the scene on the plane at infinity.

    Frame ``k`` (focal ``f_start * zoom ** (k / (V - 1))``, the principal point drifting by ``pp_drift`` px a
    frame, a steady pan of ``sweep_deg`` over the sequence with a tilt of up to ``tilt_deg`` back and forth)
    is the photo warped by ``K_k R_k K_ref^-1`` and then distorted by OpenCV's polynomial lens ``(k1, k2, k3)``
    (``k1`` following the zoom as in :func:`lens_zoom_sequence`): each distorted pixel is undistorted
    (:func:`selfcal.lens.undistort_pixels`) and sent through the homography into the photo, and the photo
    sampled there (``cv2.remap``, bicubic; the photo blurred first where a frame shrinks it, against aliasing).
    ``K_ref`` has its principal point at the photo's centre and the focal ``photo_focal``; by default the largest
    focal (the most detail at the long end) whose photo holds every frame, with the pan centred on the photo.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import photo_zoom_sequence
    >>> photo = np.random.default_rng(0).integers(0, 255, (480, 640), dtype=np.uint8)
    >>> s = photo_zoom_sequence(photo, 0, n_frames=3, f_start=300, image_size=(160, 120), sweep_deg=10)
    >>> s.images[0].shape, s.coefficients[:, 0].round(3).tolist()
    ((120, 160), [-0.12, -0.061, -0.02])
    >>> photo_zoom_sequence(photo, 0, n_frames=3, f_start=300, image_size=(160, 120), photo_focal=2000.0)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: frame 0 sees beyond the photo with photo_focal 2000: at most 581.5
    """
    photo = np.asarray(photo)
    if photo.ndim not in (2, 3) or min(photo.shape[:2]) < 2:
        raise InputError(f"photo must be an (H, W) or (H, W, C) image, got shape {photo.shape}")
    _check_zoom(law, n_frames, f_start, zoom)
    rng = as_rng(rng)
    w, h = image_size
    H, W = photo.shape[:2]
    pp = np.array([(w - 1) / 2, (h - 1) / 2])
    Ks, angles = [], []
    for i in range(n_frames):
        if i:
            pp = pp + rng.normal(scale=pp_drift, size=2)
        fk = f_start * zoom ** (i / (n_frames - 1))
        Ks.append(Intrinsics(fk, fk, *pp))
        t = i / (n_frames - 1)
        angles.append([sweep_deg * (t - 0.5), tilt_deg * np.sin(2.3 * i + 0.5), 0.3 * rng.normal()])
    angles = np.array(angles)
    C = _zoom_coefficients(np.array([K.fy for K in Ks]), k1, k1_tele, k2, k3, law)
    border = _frame_pixels(w, h, step=8.0)

    def border_rays():
        return [_rays(border, K, _rotation(*a), c) for K, a, c in zip(Ks, angles, C, strict=True)]

    # centre the pan's span on the photo (a pan by a shifts every ray's azimuth by -a)
    az = np.concatenate([np.arctan2(d[:, 0], d[:, 2]) for d in border_rays()])
    angles[:, 0] += np.degrees((az.min() + az.max()) / 2)
    rays = border_rays()
    limits = []
    for d in rays:
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = np.minimum((W - 1) / 2 / np.abs(d[:, 0] / d[:, 2]), (H - 1) / 2 / np.abs(d[:, 1] / d[:, 2]))
        limits.append(float(np.min(np.where(d[:, 2] > 0, lim, 0.0))))
    if photo_focal is None:
        photo_focal = 0.99 * min(limits)
    for k, lim in enumerate(limits):
        if photo_focal > lim:
            raise InputError(
                f"frame {k} sees beyond the photo with photo_focal {photo_focal:g}: at most {lim:.1f}"
            )
    K_ref = Intrinsics(photo_focal, photo_focal, (W - 1) / 2, (H - 1) / 2)
    grid = _frame_pixels(w, h).reshape(-1, 2)
    images = []
    for K, a, c in zip(Ks, angles, C, strict=True):
        d = _rays(grid, K, _rotation(*a), c)
        p = K_ref.project(d).reshape(h, w, 2).astype(np.float32)
        shrink = photo_focal / K.fy  # photo pixels per frame pixel
        src = photo if shrink <= 1 else cv2.GaussianBlur(photo, (0, 0), 0.5 * np.sqrt(shrink**2 - 1))
        images.append(cv2.remap(src, p[..., 0], p[..., 1], cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT))
    R = np.array([_rotation(*a) for a in angles])
    return PhotoZoomSequence(tuple(images), tuple(Ks), R, C, K_ref, (w, h))
