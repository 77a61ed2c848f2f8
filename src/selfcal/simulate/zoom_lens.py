"""A rotating and zooming camera through a radial lens whose distortion may change along the zoom (issue 15):
a Seo–Hong zoom (focal ``f_start * zoom ** (k / (V - 1))``, the principal point drifting, the camera panning
and tilting back and forth by up to ``rotation_deg`` about frame 0's direction so that every frame overlaps
frame 0) seen through OpenCV's polynomial lens (:mod:`selfcal.lens`, ``k1, k2, k3`` on the normalised
coordinates about each frame's principal point).

``k1`` goes from ``k1`` at the wide end (frame 0) to ``k1_tele`` at the long end either linearly in ``1 / f``
(``law="inverse-focal"``, the default: a zoom lens's barrel fading as it zooms in) or linearly in ``f``
(``law="focal"``); ``k1_tele=None`` keeps one lens for every frame. Owns :class:`LensZoomScene` and
:func:`lens_zoom_sequence`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_rng
from ..camera import Intrinsics
from ..errors import InputError
from ..lens import distort_pixels
from .seo_hong import RotatingScene, _rotation, rotating_scene

__all__ = ["LensZoomScene", "lens_zoom_sequence", "LENS_LAWS"]

#: How ``k1`` follows the focal length between the ends of the zoom.
LENS_LAWS = ("inverse-focal", "focal")


@dataclass(frozen=True)
class LensZoomScene(RotatingScene):
    """A :class:`~selfcal.simulate.seo_hong.RotatingScene` whose ``observations`` (and ``observations_true``)
    are distorted pixels; ``coefficients`` ``(V, 3)``: each frame's ``(k1, k2, k3)``; ``intrinsics`` are the
    pinhole cameras behind the lens."""

    coefficients: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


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
    pp_drift: float = 3.0,
    image_size: tuple[int, int] = (1024, 768),
    n_points: int = 150,
    noise: float = 0.5,
) -> LensZoomScene:
    """A zoom of ``n_frames`` through a radial lens: ``n_points`` directions drawn over each frame (kept where
    two frames see them), ``noise`` px of Gaussian noise added after the lens; points the lens pushes out of
    the image are unseen.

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
    if law not in LENS_LAWS:
        raise InputError(f"law must be one of {LENS_LAWS}, got {law!r}")
    if n_frames < 2 or not (zoom > 0 and f_start > 0):
        raise InputError(
            f"need 2 or more frames and a positive focal and zoom, got {n_frames}, {f_start}, {zoom}"
        )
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
            rotation_deg * np.sin(1.7 * i),
            rotation_deg * np.sin(1.1 * i + 1.0) - rotation_deg * np.sin(1.0),
        )
        Rs.append(_rotation(*a, 0.3 * rng.normal() if i else 0.0))
    z = rotating_scene(
        rng, intrinsics=Ks, rotations=Rs, n_points=n_points, image_size=image_size, visible_in="sequence"
    )
    f = np.array([K.fy for K in z.intrinsics])
    if k1_tele is None or np.ptp(f) == 0:
        t = np.zeros(len(f))
    elif law == "inverse-focal":
        t = (1 / f[0] - 1 / f) / (1 / f[0] - 1 / f[-1])
    else:
        t = (f - f[0]) / (f[-1] - f[0])
    k1s = k1 + t * ((k1 if k1_tele is None else k1_tele) - k1)
    C = np.column_stack([k1s, np.full(len(f), k2), np.full(len(f), k3)])
    obs_true = np.full_like(z.observations_true, np.nan)
    for v, K in enumerate(z.intrinsics):
        seen = np.isfinite(z.observations_true[v, :, 0])
        x = distort_pixels(z.observations_true[v, seen], K, C[v])
        inside = (x[:, 0] >= 0) & (x[:, 0] <= w - 1) & (x[:, 1] >= 0) & (x[:, 1] <= h - 1)
        rows = np.flatnonzero(seen)[inside]
        obs_true[v, rows] = x[inside]
    obs = obs_true + (rng.normal(scale=noise, size=obs_true.shape) if noise > 0 else 0.0)
    return LensZoomScene(
        z.intrinsics, z.rotations, z.directions, obs, obs_true, z.image_size, float(noise), coefficients=C
    )
