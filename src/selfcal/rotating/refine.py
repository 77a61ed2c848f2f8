"""Non-linear refinement of a rotating camera after the algebraic eq. (8) fit of Seo–Hong: per-frame K (in the
chosen model's parameters), rotations ``R_k`` (rotation vectors, ``R_0 = I``) and, on point matches, one
direction per scene point. Three error functions, minimised with ``scipy.optimize.least_squares``, except
``"ml"``: a Levenberg–Marquardt on the reduced camera system (:func:`_schur_lm`) with an analytic sparse Jacobian.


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
from scipy.optimize import OptimizeResult, least_squares
from scipy.sparse import csr_matrix
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from .params import matrices_from_params

__all__ = ["Refined", "refine"]

# A well-posed refinement converges in a few tens of iterations; a degenerate one would wander far longer.
MAX_NFEV = 200
# Steps of the maximum-likelihood refinement: a well-determined model converges in 5-30 from the eq. (8) start;
# a weak one (e.g. "varying" on a few small rotations) crawls along its valley and stops here, converged=False.
MAX_ML_ITER = 50
# Relative cost decrease below which the maximum-likelihood refinement stops (scipy's default ftol is 1e-8).
ML_FTOL = 1e-10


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


class _MLProblem:
    """Reprojection residuals of the matches and their analytic sparse Jacobian.

    Unknowns ``[p, w, u]``: model parameters, rotation vectors (frames 1..N), and each scene point's noise-free
    frame-0 position ``u_i``. Residuals: ``u_i - x0_i`` (frame 0), then ``pi(H_k [u_i, 1]) - x_k`` per match.
    ``dH/d[p, w]`` is a central difference of the 3x3 matrices (cheap, accurate to ~1e-10); the chain rule
    through the projection is analytic, so one Jacobian costs about two residual evaluations instead of the
    ~``len(p) + 5`` of a grouped finite difference.
    """

    def __init__(self, mdl, n_p, n_w, u0, point_of, frame, obs):
        self.mdl, self.n_p, self.n_w, self.u0 = mdl, n_p, n_w, u0
        self.point_of, self.frame, self.obs = point_of, frame, obs
        n_u, n_o, n_cam = len(u0), len(obs), n_p + n_w
        self.shape = (2 * n_u + 2 * n_o, n_cam + 2 * n_u)
        # CSR pattern: prior rows hold their point's column; observation rows [p | w_k | u_i], sorted columns.
        cols_prior = n_cam + np.arange(2 * n_u)
        per_obs = np.concatenate(
            [
                np.broadcast_to(np.arange(n_p), (n_o, n_p)),
                (n_p + 3 * (frame - 1))[:, None] + np.arange(3),
                (n_cam + 2 * point_of)[:, None] + np.arange(2),
            ],
            axis=1,
        )
        self.width = per_obs.shape[1]
        self.indices = np.concatenate([cols_prior, np.repeat(per_obs, 2, axis=0).ravel()])
        self.indptr = np.concatenate(
            [np.arange(2 * n_u + 1), 2 * n_u + self.width * np.arange(1, 2 * n_o + 1)]
        )

    def _split(self, x):
        n_p, n_w = self.n_p, self.n_w
        return x[:n_p], x[n_p : n_p + n_w].reshape(-1, 3), x[n_p + n_w :].reshape(-1, 2)

    def residuals(self, x):
        p, w, u = self._split(x)
        H, _ = self.mdl.homographies(p, w)
        return np.concatenate(
            [(u - self.u0).ravel(), (_project(H[self.frame], u[self.point_of]) - self.obs).ravel()]
        )

    def jacobian(self, x):
        p, w, u = self._split(x)
        H, _ = self.mdl.homographies(p, w)
        theta = np.concatenate([p, w.ravel()])
        step = 1e-6 * np.maximum(1.0, np.abs(theta))
        dH = np.empty((theta.size, *H.shape))
        for c in range(theta.size):
            e = np.zeros(theta.size)
            e[c] = step[c]
            tp, tm = theta + e, theta - e
            Hp, _ = self.mdl.homographies(tp[: self.n_p], tp[self.n_p :].reshape(-1, 3))
            Hm, _ = self.mdl.homographies(tm[: self.n_p], tm[self.n_p :].reshape(-1, 3))
            dH[c] = (Hp - Hm) / (2 * step[c])
        k = self.frame
        h = np.concatenate([u[self.point_of], np.ones((len(k), 1))], axis=1)
        y = np.einsum("oij,oj->oi", H[k], h)
        iz = 1.0 / y[:, 2]
        P = np.zeros((len(k), 2, 3))  # d pi / d y
        P[:, 0, 0] = P[:, 1, 1] = iz
        P[:, :, 2] = -y[:, :2] * iz[:, None] ** 2
        n_w = self.n_w
        dHw = dH[self.n_p :].reshape(n_w // 3, 3, *H.shape)[k - 1, :, k]  # (obs, 3, 3, 3): d H_k / d w_k
        dp = np.einsum("oab,ocb->oac", P, np.einsum("cobd,od->ocb", dH[: self.n_p, k], h))
        dw = np.einsum("oab,oib->oai", P, np.einsum("oibd,od->oib", dHw, h))
        du = P @ H[k][:, :, :2]
        data = np.concatenate([np.ones(2 * len(self.u0)), np.concatenate([dp, dw, du], axis=2).ravel()])
        return csr_matrix((data, self.indices, self.indptr), shape=self.shape)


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
    A, Bb, Dblk = _normal_blocks(J, n_cam)
    S, _, _ = _reduced(A, Bb, Dblk, 0.0)
    return (np.linalg.pinv(S) * sigma2)[:n_keep, :n_keep]


def _point_blocks(Ju):
    """The 2x2 diagonal blocks ``(M, 2, 2)`` of ``Ju^T Ju`` for per-point column pairs (block-diagonal)."""
    D = (Ju.T @ Ju).tocsr()
    d, off = D.diagonal(), D.diagonal(1)[::2]
    return np.stack([np.stack([d[0::2], off], -1), np.stack([off, d[1::2]], -1)], 1)


def _normal_blocks(J, n_cam):
    """``J^T J`` of a camera-plus-points Jacobian in blocks: ``A`` (n_cam, n_cam), ``B`` as (n_cam, M, 2), and
    the points' 2x2 diagonal blocks (M, 2, 2)."""
    Jc, Ju = J[:, :n_cam].toarray(), J[:, n_cam:]
    return Jc.T @ Jc, (Ju.T @ Jc).T.reshape(n_cam, -1, 2), _point_blocks(Ju)


def _reduced(A, Bb, Dblk, lam):
    """The reduced camera matrix ``S = A' - B D'^-1 B^T`` with Marquardt damping ``lam`` of both diagonals;
    also ``B D'^-1`` and ``D'^-1``."""
    Di = np.linalg.inv(Dblk + lam * Dblk * np.eye(2))
    BDi = np.einsum("cmi,mij->cmj", Bb, Di)
    return A + lam * np.diag(np.diag(A)) - np.einsum("cmj,dmj->cd", BDi, Bb), BDi, Di


def _schur_lm(fun, jac, x0, n_cam):
    """Levenberg–Marquardt for camera parameters ``x[:n_cam]`` plus per-point pairs ``x[n_cam:]``: each step
    eliminates the points by the Schur complement of their 2x2 blocks (bundle adjustment's reduced camera
    system, H&Z A6.3), so a step costs one small dense solve. ``least_squares``' iterative ``lsmr`` steps
    converge slowly on this coupling (hundreds of evaluations), its exact solver would factor the whole
    dense Jacobian. Returns a ``least_squares``-like ``OptimizeResult`` (``x``, ``fun``, ``jac``, ``success``,
    ``nfev``)."""
    x, r = x0.copy(), fun(x0)
    cost, lam, success, nfev = float(r @ r), 1e-3, False, 1
    J = jac(x)
    for _ in range(MAX_ML_ITER):
        A, Bb, Dblk = _normal_blocks(J, n_cam)
        gc, gu = J[:, :n_cam].T @ r, (J[:, n_cam:].T @ r).reshape(-1, 2)
        while True:
            S, BDi, Di = _reduced(A, Bb, Dblk, lam)
            rhs = -(gc - np.einsum("cmj,mj->c", BDi, gu))
            try:
                dc = np.linalg.solve(S, rhs)
            except np.linalg.LinAlgError:
                dc = np.linalg.lstsq(S, rhs, rcond=None)[0]
            du = -np.einsum("mij,mj->mi", Di, gu + np.einsum("cmi,c->mi", Bb, dc))
            step = np.concatenate([dc, du.ravel()])
            r_new = fun(x + step)
            nfev += 1
            cost_new = float(r_new @ r_new)
            if cost_new <= cost or lam > 1e10 or nfev > MAX_NFEV:
                break
            lam *= 10.0
        if cost_new > cost:  # no decrease: at the minimum if even a huge damping fails, else out of budget
            success = lam > 1e10
            break
        drop = cost - cost_new
        x, r, cost = x + step, r_new, cost_new
        J = jac(x)
        lam = max(lam / 10.0, 1e-12)
        if drop <= ML_FTOL * cost or np.linalg.norm(step) <= 1e-10 * (1e-10 + np.linalg.norm(x)):
            success = True
            break
    return OptimizeResult(x=x, fun=r, jac=J, success=success, nfev=nfev)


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
        ml = _MLProblem(mdl, n_p, n_w, u0, point_of, frame, obs)
        # Small dense products in a loop: threaded BLAS only oversubscribes the cores (seconds on a loaded machine).
        with threadpool_limits(limits=1, user_api="blas"):
            sol = _schur_lm(ml.residuals, ml.jacobian, np.concatenate([p0, w0, u0.ravel()]), n_p + n_w)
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
        with threadpool_limits(limits=1, user_api="blas"):
            cov = _covariance(sol.jac, float(r @ r) / dof, n_p, n_cam=n_p + n_w)
    else:  # whitened residuals; for "transfer" the covariance a unit (conditioned) noise would give
        cov = _covariance(sol.jac, 1.0, n_p)
    # ML: the noise estimate sqrt(SSR / dof) (the point parameters absorb part of the raw residual).
    rms = float(np.sqrt(r @ r / dof)) if kind == "ml" else float(np.sqrt(np.mean(r**2)))
    return Refined(sol.x[:n_p].copy(), R, rms, cov, bool(sol.success))
