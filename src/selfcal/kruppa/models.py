"""The parameter models of section 3.3 of Luong & Faugeras (1997): which intrinsic parameters the Kruppa solvers
estimate — all five (``alpha_u, alpha_v, u0, v0, theta``, eq. 3), four with zero skew, or ``alpha_u, alpha_v``
with the principal point fixed — and the paper's default starting point.

Examples
--------
>>> from selfcal.kruppa.models import model_for
>>> model_for(True, None).names, model_for(True, None).min_displacements
(('alpha_u', 'alpha_v', 'u0', 'v0'), 2)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_image_size
from ..camera import Intrinsics
from ..errors import InputError
from .normalization import Normalization

__all__ = ["Model", "model_for", "default_guess"]


@dataclass(frozen=True)
class Model:
    """Which intrinsic parameters are free: all five (``alpha_u, alpha_v, u0, v0, theta``), four with zero skew
    (theta = pi/2), or ``alpha_u, alpha_v`` with the principal point fixed at ``principal_point``."""

    zero_skew: bool = False
    principal_point: tuple[float, float] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        if self.principal_point is not None:
            return ("alpha_u", "alpha_v")
        return ("alpha_u", "alpha_v", "u0", "v0") + (() if self.zero_skew else ("theta",))

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def min_displacements(self) -> int:
        """Two independent equations per displacement, plus eq. (15) when the skew is zero."""
        return {5: 3, 4: 2, 2: 1}[self.size]

    def params(self, cam: Intrinsics) -> np.ndarray:
        p = cam.to_paper()
        return np.array([p[name] for name in self.names])

    def intrinsics(self, p) -> Intrinsics:
        p = np.asarray(p, dtype=np.float64)
        if self.principal_point is not None:
            return Intrinsics(p[0], p[1], *self.principal_point)
        if self.zero_skew:
            return Intrinsics(*p[:4])  # exactly zero skew (from_paper would leave cos(pi/2) ~ 6e-17)
        return Intrinsics.from_paper(*p)

    def normalized(self, norm: Normalization) -> Model:
        if self.principal_point is None:
            return self
        x = norm.T @ np.array([*self.principal_point, 1.0])
        return Model(self.zero_skew, (float(x[0]), float(x[1])))


def default_guess(image_size=None) -> Intrinsics:
    """The paper's arbitrary starting point (section 3.3): alpha_u = alpha_v = 800, u0 = v0 = 255, theta = pi/2
    for its 512x512 images; for another ``image_size`` the same focal-to-size ratio and the image centre."""
    if image_size is None:
        return Intrinsics(800.0, 800.0, 255.0, 255.0)
    w, h = as_image_size(image_size)
    f = 800.0 / 512.0 * max(w, h)
    return Intrinsics(f, f, (w - 1) / 2.0, (h - 1) / 2.0)


def model_for(zero_skew: bool, principal_point) -> Model:
    """The model of a solver's options: ``principal_point`` (validated) fixes the principal point and the skew."""
    if principal_point is None:
        return Model(zero_skew=zero_skew)
    try:
        u0, v0 = (float(v) for v in principal_point)
    except (TypeError, ValueError):
        raise InputError(f"principal_point must be (u0, v0), got {principal_point!r}") from None
    if not (np.isfinite(u0) and np.isfinite(v0)):
        raise InputError(f"principal_point must be finite, got {principal_point!r}")
    return Model(zero_skew=True, principal_point=(u0, v0))
