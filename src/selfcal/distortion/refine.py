"""Non-linear refinement of the distortion centre and the polynomial distortion function (eq. 1) on a geometric
cost, started from the linear solution of eq. (4) + (6): the paper's linear solution is the initialiser, this is
the polish a demanding user expects (Tardif–Sturm–Roy, section 4.2, minimise a geometric error).

The residual of a point is its first-order (Sampson) image distance, in pixels, to the curve its line's plane
projects to: ``g / |grad_x g|`` with ``g = q(x) . n`` the sine of the angle between the unit ray ``q(x)`` and the
plane's normal ``n``. Unlike the angle itself it does not depend on the unknown global scale of ``f`` (a larger
``f`` shrinks every angle), so the refinement cannot lower the cost by inflating ``f``. Each line's plane is
eliminated (variable projection: the smallest eigenvector of its rays' scatter), so the unknowns are the centre
and ``mu_1 .. mu_d`` (``mu_0 = 1`` fixes the scale, as the linear solver does). Normalised units throughout
(pixels divided by the problem's scale).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from .lines import LineSet

__all__ = ["refine", "sampson_residuals", "sampson_distances"]

_P = np.polynomial.polynomial


def sampson_residuals(
    d: np.ndarray, mu: np.ndarray, starts: np.ndarray, line_of_point: np.ndarray, normals=None
):
    """Signed Sampson distances ``(M,)`` of centred points ``d`` ``(M, 2)`` to their lines' curves for
    ``f(r) = sum mu_i r^i`` and the unit plane normals ``normals`` ``(L, 3)`` (default: the best planes of the
    rays, the smallest eigenvectors of their scatter). Returns ``(residuals, normals)``."""
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
    return sampson_distances(
        d, _P.polyval(r, mu), _P.polyval(r, _P.polyder(mu)), starts, line_of_point, normals
    )


def sampson_distances(
    d: np.ndarray,
    fv: np.ndarray,
    dfv: np.ndarray,
    starts: np.ndarray,
    line_of_point: np.ndarray,
    normals=None,
):
    """As :func:`sampson_residuals` for any ``f`` given by its values ``fv`` and derivatives ``dfv`` ``(M,)`` at
    the points (in the units of ``d``: pixels in, pixels out)."""
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
    k = np.sqrt(np.mean(r**2) / np.mean(fv**2))  # rays at the data-defined scale: well-conditioned planes
    q = np.column_stack([d, k * fv])
    nq = np.linalg.norm(q, axis=1, keepdims=True)
    qh = q / nq
    dq = np.zeros((d.shape[0], 2, 3))  # d q / d x, d q / d y
    dq[:, 0, 0] = dq[:, 1, 1] = 1.0
    dq[:, :, 2] = (k * dfv / r)[:, None] * d
    dqh = (dq - qh[:, None, :] * np.sum(dq * qh[:, None, :], axis=2, keepdims=True)) / nq[:, :, None]
    if normals is None:
        S = np.add.reduceat(qh[:, :, None] * qh[:, None, :], starts, axis=0)
        normals = np.linalg.eigh(S)[1][:, :, 0]
    nl = normals[line_of_point]
    g = np.sum(qh * nl, axis=1)
    grad = np.einsum("mjk,mk->mj", dqh, nl)
    return g / np.maximum(np.hypot(grad[:, 0], grad[:, 1]), 1e-12), normals


def refine(
    ls: LineSet,
    points: np.ndarray,
    centre: np.ndarray,
    mu: np.ndarray,
    *,
    trust: float = np.inf,
    max_nfev: int = 50,
    free=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Refine ``centre`` (``(2,)``, normalised units like ``points`` ``(M, 2)``) and the polynomial ``mu``
    (``mu_0 = 1``) by ``scipy.optimize.least_squares`` (trust-region reflective, exact solver, a finite-difference
    Jacobian of ``2 + d + 2 L`` columns for ``L`` lines in ``2 + d + 2`` evaluations), the centre bounded to ``trust`` of its start.
    ``free``: the indices of the coefficients that vary (default ``1 .. d``; the others keep their start).
    Returns ``(centre, mu)`` with ``mu_0 = 1``; never a worse point than the start."""
    starts, lop = ls.starts, ls.line_of_point
    mu = np.asarray(mu, dtype=np.float64)
    n0 = sampson_residuals(points - centre, mu, starts, lop)[1]
    # each normal moves in the tangent plane of its start: n = normalise(n0 + a e1 + b e2)
    e1 = np.cross(n0, np.eye(3)[np.argmin(np.abs(n0), axis=1)])
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(n0, e1)
    free = np.arange(1, mu.size) if free is None else np.asarray(free, dtype=np.int64)
    L, p = n0.shape[0], free.size

    def coefficients(x):
        out = mu.copy()
        out[free] = x[2 : 2 + p]
        return out

    def resid(x):
        ab = x[2 + p :].reshape(L, 2)
        n = n0 + ab[:, :1] * e1 + ab[:, 1:] * e2
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return sampson_residuals(points - x[:2], coefficients(x), starts, lop, n)[0]

    lop_col = 2 + p + 2 * lop  # the column of each point's line's first normal parameter
    rows = np.arange(lop.size)

    def jac(x):
        # forward differences as scipy's "2-point", but the normals of all lines perturbed at once (each moves
        # only its own line's residuals): 2 + d + 2 evaluations instead of 2 + d + 2 L
        r0 = resid(x)
        J = np.zeros((r0.size, x.size))
        h = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x))
        for j in range(2 + p):
            xp = x.copy()
            xp[j] += h[j]
            J[:, j] = (resid(xp) - r0) / h[j]
        for k in (0, 1):
            xp = x.copy()
            xp[2 + p + k :: 2] += h[2 + p + k :: 2]
            J[rows, lop_col + k] = (resid(xp) - r0) / h[lop_col + k]
        return J

    x0 = np.concatenate([centre, mu[free], np.zeros(2 * L)])
    lo, hi = np.full(x0.size, -np.inf), np.full(x0.size, np.inf)
    lo[:2], hi[:2] = centre - trust, centre + trust
    # dense finite differences and the exact trust-region solver: the sparse (lsmr) one crawls along the flat
    # valleys of the centre (e.g. tracks sharing one vanishing point)
    sol = least_squares(
        resid,
        x0,
        jac=jac,
        bounds=(lo, hi),
        method="trf",
        tr_solver="exact",
        x_scale="jac",
        max_nfev=max_nfev,
        gtol=1e-12,
    )
    return sol.x[:2], coefficients(sol.x)
