"""The image normalisation the Kruppa solvers work in: pixel coordinates shifted to the image centre and scaled by
the image size (or, without one, by the focal-length scale the entries of ``F`` suggest), so that the entries of
``F_n`` and of the normalised calibration matrix are of order one.

Examples
--------
>>> from selfcal.kruppa.normalization import normalization
>>> n = normalization([], (640, 480))
>>> n.scale, n.cx, n.cy
(640.0, 319.5, 239.5)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_image_size
from ..camera import Intrinsics

__all__ = ["Normalization", "normalization"]


@dataclass(frozen=True)
class Normalization:
    """Pixel -> normalised coordinates ``x_n = T x``, ``T = [[1/s, 0, -cx/s], [0, 1/s, -cy/s], [0, 0, 1]]``.

    The solvers work on ``F_n = T^-T F T^-1`` and ``A_n = T A``, whose entries are of order one.
    """

    scale: float
    cx: float = 0.0
    cy: float = 0.0

    @property
    def T(self) -> np.ndarray:
        s = self.scale
        return np.array([[1 / s, 0, -self.cx / s], [0, 1 / s, -self.cy / s], [0, 0, 1.0]])

    def fundamental(self, F: np.ndarray) -> np.ndarray:
        Ti = np.linalg.inv(self.T)
        Fn = Ti.T @ F @ Ti
        return Fn / np.linalg.norm(Fn)

    def to_normalized(self, cam: Intrinsics) -> Intrinsics:
        return Intrinsics.from_K(self.T @ cam.K)

    def to_pixels(self, cam: Intrinsics) -> Intrinsics:
        return Intrinsics.from_K(np.linalg.inv(self.T) @ cam.K)

    def kruppa_to_pixels(self, Kn: np.ndarray) -> np.ndarray:
        Ti = np.linalg.inv(self.T)
        K = Ti @ Kn @ Ti.T
        return K / K[2, 2]

    def parameter_jacobian(self, n_params: int) -> np.ndarray:
        """d(pixel parameters) / d(normalised parameters), diagonal: ``s`` for lengths, 1 for theta."""
        return np.diag([self.scale] * min(n_params, 4) + [1.0] * max(0, n_params - 4))


def normalization(Fs: list[np.ndarray], image_size=None) -> Normalization:
    """The image centre and size when ``image_size = (w, h)`` is known; otherwise no shift and the focal-length
    scale suggested by the entries of ``F = A^-T E A^-1`` (its last row and column are ``~1/f``, its upper-left
    block ``~1/f^2``)."""
    if image_size is not None:
        w, h = as_image_size(image_size)
        return Normalization(float(max(w, h)), (w - 1) / 2.0, (h - 1) / 2.0)
    est = []
    for F in Fs:
        block = np.linalg.norm(F[:2, :2])
        edge = np.sqrt(np.linalg.norm(F[:2, 2]) * np.linalg.norm(F[2, :2]))
        if block > 0 and edge > 0:
            est.append(edge / block)
    s = float(np.median(est)) if est else 1.0
    return Normalization(s if np.isfinite(s) and s > 0 else 1.0)
