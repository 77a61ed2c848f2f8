"""Hartley's linear self-calibration of a rotating camera with constant intrinsics (Seo–Hong reference [1]):
``H_k omega H_k^T = omega`` with ``omega = K K^T`` and ``det H_k = 1``, solved for the six entries of ``omega``.

Convention: ``x_k ~ H_k x_0``, ``H_k = K R_k K^-1``.
"""

from __future__ import annotations

import numpy as np

from ..camera import Intrinsics
from ..errors import DegenerateError
from ..reasons import Reason

__all__ = ["constant_diac"]

_SYM = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
_BASIS = np.zeros((6, 3, 3))
for _i, (_r, _c) in enumerate(_SYM):
    _BASIS[_i, _r, _c] = _BASIS[_i, _c, _r] = 1.0

# A second null direction this small relative to the largest singular value means the rotations share an axis.
_AXIS_TOL = 1e-4


def constant_diac(Hn: np.ndarray) -> Intrinsics:
    """``K`` (as :class:`~selfcal.Intrinsics`, any skew) of the camera with ``H_k = K R_k K^-1``, linearly.

    Parameters
    ----------
    Hn : (N, 3, 3) homographies, N >= 2, best in conditioned coordinates.

    Raises
    ------
    DegenerateError
        when all rotations share one axis (``Reason.CRITICAL_MOTION``: ``omega`` is then a one-parameter family,
        Hartley 1997) or when the solution is not positive definite (``Reason.IMPLAUSIBLE``, from
        :meth:`selfcal.Intrinsics.from_kruppa`: no real camera, noise or a non-rotating camera).
    """
    Hn = Hn / np.cbrt(np.linalg.det(Hn))[:, None, None]
    # Rows: the upper triangle of H B_i H^T - B_i for every basis matrix B_i of a symmetric omega.
    HB = np.einsum("kij,bjl,kml->kbim", Hn, _BASIS, Hn) - _BASIS[None]
    rows = np.stack([HB[:, :, r, c] for r, c in _SYM], axis=1)  # (N, 6 equations, 6 unknowns)
    A = rows.reshape(-1, 6)
    _, s, Vt = np.linalg.svd(A)
    if s[-2] <= _AXIS_TOL * s[0]:
        raise DegenerateError(
            "all rotations are about one axis: a constant K is not determined by them (rotate about two axes)",
            code=Reason.CRITICAL_MOTION,
        )
    omega = np.einsum("b,bij->ij", Vt[-1], _BASIS)
    return Intrinsics.from_kruppa(omega * np.sign(omega[2, 2]))
