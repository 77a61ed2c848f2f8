"""Non-linear refinement of a rotating camera after the algebraic eq. (8) fit of Seo–Hong: per-frame K (in the
chosen model's parameters), rotations ``R_k`` (rotation vectors, ``R_0 = I``) and, on point matches, one
direction per scene point. Three error functions, all minimised with ``scipy.optimize.least_squares``:

- ``"ml"``: reprojection error of the matches in every frame (maximum likelihood under Gaussian pixel noise;
  each scene point is parametrised by its noise-free position in frame 0, i.e. the ray ``K_0^-1 [u, 1]``);
- ``"weighted"``: the homographies' entries whitened by their covariances;
- ``"transfer"``: transfer error of a grid of frame-0 points through the model's homography against the measured
  one (a geometric error when only the homographies are known).

Conditioned coordinates throughout (:func:`selfcal.rotating.equations.conditioner`); ``x_k ~ K_k R_k K_0^-1 x_0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix
from scipy.spatial.transform import Rotation

from .params import matrices_from_params

__all__ = ["Refined", "refine"]

# A well-posed refinement converges in a few tens of iterations; a degenerate one would wander far longer.
MAX_NFEV = 200


@dataclass(frozen=True)
class Refined:
    """Refined model parameters ``p``, rotations ``R`` (N+1, 3, 3), residual RMS (conditioned units, per
    coordinate; for ``"ml"`` the noise estimate ``sqrt(SSR / (m - n))``), the covariance of ``p`` and the solver's success flag. For ``"transfer"`` the covariance is that
    of unit noise (conditioned units) on the grid points: a sensitivity, not an estimate."""

    p: np.ndarray
    R: np.ndarray
    rms: float
    covariance: np.ndarray | None
    converged: bool


class _Model:
    def __init__(self, model, n_frames, aspect):
        self.model, self.n, self.aspect = model, n_frames, aspect

    def homographies(self, p, w):
        """``H_k = K_k R_k K_0^-1`` for k = 0..N, from model parameters ``p`` and rotation vectors ``w`` (N, 3)."""
        K = matrices_from_params(self.model, p, self.n, self.aspect)
        R = np.concatenate([np.eye(3)[None], _rodrigues(w)])
        (a, s, cx), (_, b, cy) = K[0, 0], K[0, 1]
        K0i = np.array([[1 / a, -s / (a * b), (s * cy - b * cx) / (a * b)], [0, 1 / b, -cy / b], [0, 0, 1.0]])
        return K @ R @ K0i, R


def _rodrigues(w):
    """Rotation matrices (N, 3, 3) of rotation vectors (N, 3); called in every residual evaluation, so numpy
    instead of scipy's per-call overhead."""
    theta = np.linalg.norm(w, axis=1)[:, None, None]
    small = theta < 1e-8
    t = np.where(small, 1.0, theta)
    k = w[:, :, None] / t[..., 0:1]
    Kx = np.zeros((len(w), 3, 3))
    Kx[:, 0, 1], Kx[:, 0, 2], Kx[:, 1, 2] = -k[:, 2, 0], k[:, 1, 0], -k[:, 0, 0]
    Kx = Kx - np.swapaxes(Kx, 1, 2)
    R = np.eye(3) + np.sin(t) * Kx + (1 - np.cos(t)) * Kx @ Kx
    # Below 1e-8 rad: first order, I + [w]_x.
    Wx = Kx * t
    return np.where(small, np.eye(3) + Wx, R)


def _project(H, x):
    y = np.einsum("...ij,...j->...i", H, np.concatenate([x, np.ones((*x.shape[:-1], 1))], axis=-1))
    return y[..., :2] / y[..., 2:3]


def _transfer_grid(Hn, lo, hi, n=7):
    """Frame-0 grid points whose images by ``Hn[k]`` fall inside frame k, per homography (at least 4 each)."""
    g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)), -1).reshape(-1, 2)
    grids = []
    for H in Hn:
        y = _project(H, g)
        inside = np.all((y >= lo) & (y <= hi), axis=1)
        grids.append(g[inside] if inside.sum() >= 4 else g)
    return grids


def _whitener(H, C):
    """``W`` with ``W (h - h_hat)`` whitened, for unit-norm ``h`` and the 9x9 covariance ``C`` of ``vec(H)``."""
    h = H.ravel()
    nrm = np.linalg.norm(h)
    u = h / nrm
    J = (np.eye(9) - np.outer(u, u)) / nrm  # covariance of the unit-norm entries, first order
    evals, evecs = np.linalg.eigh(J @ C @ J.T)
    keep = evals > evals.max() * 1e-12
    return (evecs[:, keep] / np.sqrt(evals[keep])).T, u


def _covariance(J, sigma2, n_keep, n_cam=None):
    """First-order covariance of the first ``n_keep`` parameters, ``sigma2 (J^T J)^-1``. With ``n_cam`` the
    parameters after the first ``n_cam`` are per-point pairs, eliminated by the Schur complement of their 2x2
    blocks (the dense normal matrix of every point would be large)."""
    J = J.tocsc() if hasattr(J, "tocsc") else np.asarray(J)
    if n_cam is None:
        JtJ = (J.T @ J).toarray() if hasattr(J, "toarray") else J.T @ J
        return (np.linalg.pinv(JtJ) * sigma2)[:n_keep, :n_keep]
    Jc, Jp = J[:, :n_cam], J[:, n_cam:]
    A = (Jc.T @ Jc).toarray()
    B = (Jc.T @ Jp).toarray()  # (n_cam, 2 M)
    D = (Jp.T @ Jp).toarray()
    m = D.shape[0] // 2
    Dblk = np.stack([D[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] for i in range(m)])
    Dinv = np.linalg.inv(Dblk)
    Bb = B.reshape(n_cam, m, 2)
    S = A - np.einsum("cmi,mij,dmj->cd", Bb, Dinv, Bb)
    return (np.linalg.pinv(S) * sigma2)[:n_keep, :n_keep]


def refine(
    kind: str,
    model: str,
    p0: np.ndarray,
    R0: np.ndarray,
    *,
    aspect: float,
    Hn: np.ndarray | None = None,
    matches: list | None = None,
    covariances: list | None = None,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> Refined:
    """Minimise the error ``kind`` (``"ml"``, ``"weighted"`` or ``"transfer"``) from ``p0``, ``R0`` (N+1, 3, 3).

    ``matches``: conditioned ``[(x0, xk), ...]`` for ``"ml"``; ``covariances``: 9x9 of each conditioned
    ``Hn[k]`` for ``"weighted"``; ``bounds``: ``(lo, hi)`` corners of the conditioned image for ``"transfer"``.
    """
    n_frames = len(R0)
    mdl = _Model(model, n_frames, aspect)
    w0 = Rotation.from_matrix(R0[1:]).as_rotvec().ravel()
    n_p, n_w = len(p0), w0.size

    if kind == "ml":
        # Scene points: identical frame-0 positions across the pairs are one point.
        x0_all = np.concatenate([m[0] for m in matches])
        u0, point_of = np.unique(x0_all, axis=0, return_inverse=True)
        point_of = point_of.ravel()
        frame = np.concatenate([np.full(len(m[0]), k + 1) for k, m in enumerate(matches)])
        obs = np.concatenate([m[1] for m in matches])
        n_u = u0.size
        x0 = np.concatenate([p0, w0, u0.ravel()])

        def fun(x):
            H, _ = mdl.homographies(x[:n_p], x[n_p : n_p + n_w].reshape(-1, 3))
            u = x[n_p + n_w :].reshape(-1, 2)
            return np.concatenate([(u - u0).ravel(), (_project(H[frame], u[point_of]) - obs).ravel()])

        m0 = u0.size
        S = lil_matrix((m0 + 2 * len(obs), x0.size), dtype=int)
        S[np.arange(m0), n_p + n_w + np.arange(n_u)] = 1
        rows = m0 + 2 * np.arange(len(obs))
        for r in (rows, rows + 1):
            S[r[:, None], np.arange(n_p)[None, :]] = 1
            S[r[:, None], (n_p + 3 * (frame - 1))[:, None] + np.arange(3)[None, :]] = 1
            S[r[:, None], (n_p + n_w + 2 * point_of)[:, None] + np.arange(2)[None, :]] = 1
        sol = least_squares(
            fun,
            x0,
            jac_sparsity=S.tocsr(),
            x_scale="jac",
            method="trf",
            xtol=1e-10,
            ftol=1e-10,
            max_nfev=MAX_NFEV,
        )
    else:
        x0 = np.concatenate([p0, w0])
        if kind == "weighted":
            whiten = [_whitener(H, C) for H, C in zip(Hn, covariances, strict=True)]

            def fun(x):
                H, _ = mdl.homographies(x[:n_p], x[n_p:].reshape(-1, 3))
                out = []
                for Hk, (W, u) in zip(H[1:], whiten, strict=True):
                    h = Hk.ravel() / np.linalg.norm(Hk)
                    out.append(W @ (h * np.sign(h @ u) - u))
                return np.concatenate(out)
        else:
            grids = _transfer_grid(Hn, *bounds)
            which = np.concatenate([np.full(len(g), k) for k, g in enumerate(grids)])
            g_all = np.concatenate(grids)
            targets = _project(Hn[which], g_all)

            def fun(x):
                H, _ = mdl.homographies(x[:n_p], x[n_p:].reshape(-1, 3))
                return (_project(H[1:][which], g_all) - targets).ravel()

        # MINPACK's LM: small dense problems, and no LAPACK call that a loaded machine's BLAS threads would slow.
        sol = least_squares(
            fun,
            x0,
            x_scale="jac",
            method="lm",
            xtol=1e-12,
            ftol=1e-12,
            max_nfev=MAX_NFEV // 4,
        )

    _, R = mdl.homographies(sol.x[:n_p], sol.x[n_p : n_p + n_w].reshape(-1, 3))
    r = sol.fun
    dof = max(r.size - sol.x.size, 1)
    cov = None
    if kind == "ml":
        cov = _covariance(sol.jac, float(r @ r) / dof, n_p, n_cam=n_p + n_w)
    else:  # whitened residuals; for "transfer" the covariance a unit (conditioned) noise would give
        cov = _covariance(sol.jac, 1.0, n_p)
    # ML: the noise estimate sqrt(SSR / dof) (the point parameters absorb part of the raw residual).
    rms = float(np.sqrt(r @ r / dof)) if kind == "ml" else float(np.sqrt(np.mean(r**2)))
    return Refined(sol.x[:n_p].copy(), R, rms, cov, bool(sol.success))
