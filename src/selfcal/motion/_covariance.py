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


def _schur_parts(J, n_points: int):
    """``(S, E, m)``: the reduced normal matrix ``S = H_cc - H_cp H_pp^-1 H_pc`` (dense), the elimination
    operator ``E = H_cp H_pp^-1`` (sparse, None without points) and the number ``m`` of non-point columns."""
    J = sp.csr_matrix(J)
    H = (J.T @ J).tocsc()
    n = H.shape[0]
    m = n - 3 * n_points
    Hcc = H[:m, :m].toarray()
    if n_points == 0:
        return Hcc, None, m
    Hcp = H[:m, m:].toarray()
    Hpp = H[m:, m:]
    # Hpp is 3x3 block diagonal: invert block by block.
    blocks = np.stack([Hpp[3 * j : 3 * j + 3, 3 * j : 3 * j + 3].toarray() for j in range(n_points)])
    inv = np.linalg.pinv(blocks)
    E = sp.csr_matrix(Hcp) @ sp.block_diag(list(inv), format="csc")
    return Hcc - np.asarray(E @ Hcp.T), E, m


def reduced_normal_matrix(J, n_points: int = 0) -> np.ndarray:
    """``J^T J`` with the trailing ``3 n_points`` point columns eliminated (Schur complement), dense."""
    return _schur_parts(J, n_points)[0]


def cluster_covariance(J, residuals: np.ndarray, clusters: np.ndarray, n_points: int = 0) -> np.ndarray:
    """Cluster-robust ("sandwich") covariance of the non-point parameters, the residuals grouped by view.

    ``S^-1 (sum_v g_v g_v^T) S^-1 * c`` with ``g_v`` the view's reduced score ``J_v,c^T r_v - E J_v,p^T r_v``
    (the points eliminated as in :func:`reduced_normal_matrix`, ``E = H_cp H_pp^-1``), ``S`` the reduced normal
    matrix and ``c = G / (G - 1) * (m - 1) / (m - n)`` the usual small-sample factor (``G`` views, ``m``
    residuals, ``n`` parameters; Cameron & Miller 2015, "CR1"). It is the infinitesimal jackknife over views:
    where the model holds it agrees with ``sigma^2 S^-1`` up to sampling noise; where the residuals of a view
    share a systematic misfit (a lens the model does not hold, a view with a bias of its own) their scores add
    up and it grows, as a view jackknife would, without the jackknife's upward bias under a correct model
    (the Efron-Stein inequality) or its re-solves.
    """
    J = sp.csr_matrix(J)
    r = np.asarray(residuals, dtype=np.float64)
    labels, idx = np.unique(np.asarray(clusters), return_inverse=True)
    G = len(labels)
    m_res, n = J.shape
    R = sp.csr_matrix((r, (np.arange(m_res), idx)), shape=(m_res, G))
    scores = np.asarray((J.T @ R).todense())  # (n, G): each view's gradient of the half squared error
    S, E, m = _schur_parts(J, n_points)
    g = scores[:m] - (np.asarray(E @ scores[m:]) if E is not None else 0.0)
    S_inv = np.linalg.pinv(S, hermitian=True)
    c = G / max(G - 1, 1) * (m_res - 1) / max(m_res - n, 1)
    return c * (S_inv @ (g @ g.T) @ S_inv)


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
