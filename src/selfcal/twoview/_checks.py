"""Input checks shared by the two-view estimators: validated point pairs, and the configurations of the
points themselves (coincident, collinear) that leave F and H undetermined."""

from __future__ import annotations

import numpy as np

from .._validate import as_point_pairs
from ..errors import DegenerateError
from ..reasons import Reason

# Relative size of the second principal axis of a point set below which it is taken as a line: above the
# rounding of the Gram-matrix route (sqrt(eps) ~ 1.5e-8) yet far below any real spread of matches.
_COLLINEAR_RTOL = 1e-7


def check_spread(x: np.ndarray, what: str) -> None:
    """Raise ``DegenerateError`` if the ``(N, 2)`` points ``x`` coincide or lie on one line."""
    c = x - x.mean(axis=0)
    # Singular values of c from its 2x2 scatter matrix in closed form (no LAPACK/BLAS call for N x 2).
    sxx, syy, sxy = (c[:, 0] ** 2).sum(), (c[:, 1] ** 2).sum(), (c[:, 0] * c[:, 1]).sum()
    mid, rad = 0.5 * (sxx + syy), np.hypot(0.5 * (sxx - syy), sxy)
    s = np.sqrt(np.maximum([mid + rad, mid - rad], 0.0))
    scale = max(1.0, float(np.abs(x).max()))
    if s[0] <= _COLLINEAR_RTOL * scale:
        raise DegenerateError(f"all points in {what} coincide", code=Reason.DEGENERATE_GEOMETRY)
    if s[1] <= _COLLINEAR_RTOL * s[0]:
        raise DegenerateError(f"the points in {what} are collinear", code=Reason.DEGENERATE_GEOMETRY)


def point_pairs(x1, x2, min_count: int, what: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Validated ``(N, 2)`` float64 pairs with at least ``min_count`` matches, spread in both images."""
    a, b = as_point_pairs(x1, x2, min_count=min_count)
    check_spread(a, f"x1{what}")
    check_spread(b, f"x2{what}")
    return a, b
