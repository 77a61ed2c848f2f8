"""The principal-point search of Seo–Hong section 3: the scale factors are linear given the principal points
(eqs. 4–6, or 9–10), so the principal points are found by minimising the orthogonality error of eq. (8), either
by the paper's area search (here a vectorised grid, refined twice around its best cell) or by
Levenberg–Marquardt from the image centre.

Works in conditioned coordinates (:func:`selfcal.rotating.equations.conditioner`); ``x_k ~ H_k x_0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..linalg import rotvec_from_rotation
from .equations import orthogonality_error, principal_point_free, rotations_eq7, scale_factors

__all__ = ["Eq8Solution", "solve_at", "search_principal_points", "axis_row_weights"]

# Section 4: a rotation whose axis is within this angle of the x (or y) axis counts as a rotation about it.
AXIS_TOL_DEG = 3.0


@dataclass(frozen=True)
class Eq8Solution:
    """Principal points ``pp`` (N+1, 2), scale factors ``alpha``/``beta`` (N+1), rotations ``R`` (N, 3, 3) of
    eq. (7) (not yet projected onto SO(3)) and the error ``E`` of eq. (8), all conditioned."""

    pp: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    R: np.ndarray
    E: float


class _Problem:
    def __init__(self, Hn, shared_pp, aspect, row_weights):
        self.Hn, self.shared, self.aspect, self.w = Hn, shared_pp, aspect, row_weights
        self.n = len(Hn) + 1

    def pp(self, q):
        q = np.asarray(q, dtype=np.float64)
        if self.shared:
            return np.broadcast_to(q[..., None, :], (*q.shape[:-1], self.n, 2))
        return q.reshape(*q.shape[:-1], self.n, 2)

    def solve(self, q, clip=False):
        Hbar = principal_point_free(self.Hn, self.pp(q))
        a2, b2 = scale_factors(Hbar, self.aspect, self.w)
        if clip:  # LM: keep the residual smooth and finite where a scale factor would be imaginary
            a2, b2 = np.abs(a2) + 1e-12, np.abs(b2) + 1e-12
        alpha, beta = np.sqrt(a2), np.sqrt(b2)
        return alpha, beta, rotations_eq7(Hbar, alpha, beta)

    def residuals(self, q):
        return orthogonality_error(self.solve(q, clip=True)[2])

    def energy(self, Q):
        """Eq. (8) at a batch of candidates ``Q`` (G, P); +inf where a scale factor is not positive."""
        Hbar = principal_point_free(self.Hn, self.pp(Q))
        a2, b2 = scale_factors(Hbar, self.aspect, self.w)
        ok = (a2 > 0).all(-1) & (b2 > 0).all(-1)
        alpha, beta = np.sqrt(np.abs(a2)), np.sqrt(np.abs(b2))
        with np.errstate(all="ignore"):
            E = (orthogonality_error(rotations_eq7(Hbar, alpha, beta)) ** 2).sum(-1)
        return np.where(ok & np.isfinite(E), E, np.inf)


def axis_row_weights(R: np.ndarray, tol_deg: float = AXIS_TOL_DEG) -> np.ndarray:
    """Row weights (N, 3) of eq. (9): a rotation about the x axis keeps only row 3, about the y axis only row 2
    (section 4); any other rotation keeps all three rows."""
    w = np.ones((len(R), 3))
    for k, Rk in enumerate(R):
        v = rotvec_from_rotation(Rk)
        n = np.linalg.norm(v)
        if n == 0:
            continue
        cos_tol = np.cos(np.deg2rad(tol_deg))
        if abs(v[0]) / n >= cos_tol:
            w[k] = [0.0, 0.0, 1.0]
        elif abs(v[1]) / n >= cos_tol:
            w[k] = [0.0, 1.0, 0.0]
    return w


def _area(problem: _Problem, centre: np.ndarray, half: np.ndarray, steps: int = 41, levels: int = 3):
    """Grid over ``centre +- half`` of one shared principal point, shrunk around the best cell ``levels`` times."""
    best = np.asarray(centre, dtype=np.float64)
    for _ in range(levels):
        gx = best[0] + np.linspace(-half[0], half[0], steps)
        gy = best[1] + np.linspace(-half[1], half[1], steps)
        Q = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
        E = problem.energy(Q)
        if not np.isfinite(E).any():
            return None
        best = Q[np.argmin(E)]
        half = half * 4.0 / (steps - 1)  # the next grid spans two cells either side of the best one
    return best


def _solution(problem: _Problem, q) -> Eq8Solution:
    alpha, beta, R = problem.solve(q, clip=True)
    return Eq8Solution(problem.pp(q).copy(), alpha, beta, R, float((orthogonality_error(R) ** 2).sum()))


def solve_at(Hn: np.ndarray, pp, *, aspect: float | None = None, row_weights=None) -> Eq8Solution:
    """Eqs. (4)–(8) at one shared principal point ``pp`` (2,) (conditioned), without any search."""
    return _solution(_Problem(Hn, True, aspect, row_weights), np.asarray(pp, dtype=np.float64))


def search_principal_points(
    Hn: np.ndarray,
    *,
    shared_pp: bool,
    aspect: float | None,
    search: str,
    window: tuple[float, float],
    row_weights: np.ndarray | None = None,
) -> Eq8Solution:
    """Minimise eq. (8) over the principal points.

    Parameters
    ----------
    Hn : (N, 3, 3) conditioned homographies frame 0 -> k.
    shared_pp : one principal point for all frames (sections 4, 5) or one per frame (section 3).
    aspect : known ``alpha / beta`` (section 4) or ``None`` (unknown, per-frame scale factors).
    search : ``"area"`` (grid of the shared principal point over ``window``, then Levenberg–Marquardt from the
        best cell, which only polishes it below the grid's resolution for a shared principal point and frees the
        per-frame principal points otherwise) or ``"lm"`` (Levenberg–Marquardt from the image centre).
    window : half-size (conditioned units) of the area searched around the image centre.
    """
    problem = _Problem(Hn, shared_pp, aspect, row_weights)
    n_par = 2 if shared_pp else 2 * problem.n
    q0 = np.zeros(n_par)
    if search == "area":
        shared = _Problem(Hn, True, aspect, row_weights)
        c = _area(shared, np.zeros(2), np.asarray(window, dtype=np.float64))
        if c is not None:
            q0 = c if shared_pp else np.tile(c, problem.n)
    # LM from the centre ("lm"), or a polish of the best grid cell ("area"), or from the shared grid optimum.
    method = "lm" if problem.residuals(q0).size >= n_par else "trf"
    q0 = least_squares(problem.residuals, q0, method=method, xtol=1e-12, ftol=1e-12, gtol=1e-12).x
    return _solution(problem, q0)
