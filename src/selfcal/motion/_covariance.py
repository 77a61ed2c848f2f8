"""Covariance of the intrinsic parameters from a final least-squares Jacobian (scaled by the residual variance),
with the point blocks of a bundle adjustment eliminated by the Schur complement, the rank test that turns an
undetermined parameter into a ``DegenerateError``, and the verdict the refinements give their answer."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import DegenerateError
from ..reasons import Reason

# Relative eigenvalue below which a direction of the normal matrix counts as undetermined.
_RANK_TOL = 1e-9


def reduced_normal_matrix(J, n_points: int = 0) -> np.ndarray:
    """``J^T J`` with the trailing ``3 n_points`` point columns eliminated (Schur complement), dense."""
    J = sp.csr_matrix(J)
    H = (J.T @ J).tocsc()
    n = H.shape[0]
    m = n - 3 * n_points
    Hcc = H[:m, :m].toarray()
    if n_points == 0:
        return Hcc
    Hcp = H[:m, m:].toarray()
    Hpp = H[m:, m:]
    # Hpp is 3x3 block diagonal: invert block by block.
    blocks = np.stack([Hpp[3 * j : 3 * j + 3, 3 * j : 3 * j + 3].toarray() for j in range(n_points)])
    inv = np.linalg.pinv(blocks)
    Hpp_inv = sp.block_diag(list(inv), format="csc")
    return Hcc - Hcp @ (Hpp_inv @ Hcp.T)


def _undetermined(Sn: np.ndarray, k: int, names: tuple[str, ...]) -> list[str]:
    """Names of the leading ``k`` parameters along null directions of their marginal information
    ``S_kk - S_km S_mm^+ S_mk`` (the other parameters eliminated)."""
    if k == 0:
        return []
    Skk, Skm, Smm = Sn[:k, :k], Sn[:k, k:], Sn[k:, k:]
    Sint = Skk - Skm @ np.linalg.pinv(Smm, rcond=1e-12, hermitian=True) @ Skm.T if Smm.size else Skk
    wi, Vi = np.linalg.eigh(Sint)
    null = Vi[:, wi <= 1e-7 * max(np.abs(Skk).max(), 1e-300)]
    return [names[i] for i in range(k) if null.size and np.abs(null[i]).max() > 0.1]


def parameter_covariance(
    J, residuals: np.ndarray, names: tuple[str, ...], *, n_points: int = 0, why: str = ""
) -> tuple[np.ndarray, float]:
    """Covariance of all non-point parameters and the residual variance ``sigma^2``.

    ``sigma^2 = |r|^2 / (m - n)`` (``m`` residuals, ``n`` free parameters) scales ``(J^T J)^-1``. Raises
    ``DegenerateError`` naming the leading parameters ``names`` (the intrinsics) that lie along a null
    direction of the normal matrix, with ``why`` (a description of the camera configuration) appended.
    """
    k = len(names)
    m, n = J.shape
    S = reduced_normal_matrix(J, n_points)
    d = np.sqrt(np.clip(np.diag(S), 1e-300, None))
    Sn = S / np.outer(d, d)
    w, V = np.linalg.eigh(Sn)
    null = w <= _RANK_TOL * w[-1]
    if null.any():
        what = _undetermined(Sn, k, names)
        if what:
            raise DegenerateError(
                f"the views do not determine {', '.join(what)} (normal matrix rank-deficient, relative "
                f"eigenvalue {w[0]:.1e})" + (f": {why}" if why else ""),
                code=Reason.UNDETERMINED_PARAMETER,
                parameters=tuple(what),
            )
        # Only motion directions are free (e.g. a nearly pure rotation between close views): the intrinsics
        # are determined, their covariance is the pseudo-inverse's (free directions dropped).
        w = np.where(null, np.inf, w)
    cov = (V / w) @ V.T / np.outer(d, d)
    dof = max(m - n, 1)
    sigma2 = float(np.sum(np.asarray(residuals) ** 2) / dof)
    return sigma2 * cov, sigma2
