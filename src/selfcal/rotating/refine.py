"""Non-linear refinement of a rotating camera after the algebraic eq. (8) fit of Seo–Hong: per-frame K (in the
chosen model's parameters), rotations ``R_k`` (rotation vectors, ``R_0 = I``) and, on point matches, one
direction per scene point. Three error functions, minimised with ``scipy.optimize.least_squares``, except
``"ml"``: a Levenberg–Marquardt on the reduced camera system (:func:`_schur_lm`) with an analytic sparse Jacobian.


- ``"ml"``: reprojection error of the matches in every frame (maximum likelihood under Gaussian pixel noise;
  each scene point is parametrised by its noise-free position in frame 0, i.e. the ray ``K_0^-1 [u, 1]``; through
  a fisheye lens by a unit bearing vector instead, :class:`_FisheyeProblem`, so rays past 90 degrees refine);
- ``"weighted"``: the homographies' entries whitened by their covariances;
- ``"transfer"``: transfer error of a grid of frame-0 points through the model's homography against the measured
  one (a geometric error when only the homographies are known).

Conditioned coordinates throughout (:func:`selfcal.rotating.equations.conditioner`); ``x_k ~ K_k R_k K_0^-1 x_0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeResult, least_squares
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from ..lens import (
    distort,
    distort_jacobian,
    distort_pixels,
    fisheye_project,
    fisheye_project_jacobian,
    fisheye_rays,
    undistort_pixels,
)
from .params import NONLINEAR_MODELS, matrices_from_params, matrix_derivatives

__all__ = ["Refined", "refine", "observations", "LENS_VARIATIONS", "coefficient_covariances"]

# A well-posed refinement converges in a few tens of iterations; a degenerate one would wander far longer.
MAX_NFEV = 300
# Steps of the maximum-likelihood refinement: a well-determined model converges in 5-30 from the eq. (8) start;
# a weak one (e.g. "varying" on a few small rotations) crawls along its valley and stops here, converged=False.
MAX_ML_ITER = 100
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
    #: ``"ml"`` only: the lens parameters ``l`` (see :class:`_Lens`), every frame's coefficients
    #: ``(N+1, n_k)``, the covariance of ``[p, l]``, the points ``u`` (conditioned, undistorted, frame 0), the sum
    #: of squared residuals, their number, and the noise variance the covariances are scaled by (the larger of
    #: ``SSR / (m - n)`` and the squared robust MAD scale, conditioned units).
    lens_params: np.ndarray = field(default_factory=lambda: np.zeros(0))
    coefficients: np.ndarray | None = None
    joint_covariance: np.ndarray | None = None
    points: np.ndarray | None = None
    ssr: float = 0.0
    n_residuals: int = 0
    noise_variance: float = 0.0
    #: the model ``p`` belongs to (:data:`selfcal.rotating.params.MODELS`)
    model: str = ""
    #: ``"ml"`` through the fisheye lens (``fisheye=True``): ``coefficients`` are its first ``n_k``
    #: Kannala-Brandt ones, ``points`` is ``None`` and ``rays`` every scene point's unit direction (frame 0)
    rays: np.ndarray | None = None


class _Model:
    def __init__(self, model, n_frames, aspect):
        self.model, self.n, self.aspect = model, n_frames, aspect
        self._G = None  # a linear model's dK/dp, the same at every p

    def matrices(self, p):
        return matrices_from_params(self.model, p, self.n, self.aspect)

    def derivatives(self, p):
        """``dK/dp`` ``(n_p, n_frames, 3, 3)`` at ``p`` (:func:`selfcal.rotating.params.matrix_derivatives`);
        computed once for a model linear in ``p``."""
        if self.model in NONLINEAR_MODELS:
            return matrix_derivatives(self.model, p, self.n, self.aspect)
        if self._G is None or self._G.shape[0] != len(p):
            self._G = matrix_derivatives(self.model, p, self.n, self.aspect)
        return self._G

    def homographies(self, p, w):
        """``H_k = K_k R_k K_0^-1`` for k = 0..N (``H_0 = I`` exactly), from model parameters ``p`` and rotation
        vectors ``w`` (N, 3); also the rotations."""
        K = self.matrices(p)
        R = np.concatenate([np.eye(3)[None], _rodrigues(w)])
        K0i = _upper_inverse(K[0])
        H = K @ R @ K0i
        H[0] = np.eye(3)
        return H, R

    def homography_derivatives(self, p, w, G) -> np.ndarray:
        """``(n_p + 3N, N+1, 3, 3)``: ``dH_k`` by each model parameter (exact, ``G`` the ``dK/dp`` at ``p``,
        :meth:`derivatives`) and by each rotation vector entry (a central difference of frame k's
        rotation alone; ``H_k`` depends on ``w_k`` only). ``dH_0 = 0`` (``H_0 = I``)."""
        K = self.matrices(p)
        R = np.concatenate([np.eye(3)[None], _rodrigues(w)])
        K0i = _upper_inverse(K[0])
        KR = K @ R
        n_p, n = len(p), len(w)
        dH = np.zeros((n_p + 3 * n, n + 1, 3, 3))
        # d(K_k R_k K_0^-1) = dK_k R_k K_0^-1 - K_k R_k K_0^-1 dK_0 K_0^-1
        dH[:n_p] = G @ R @ K0i - KR @ K0i @ G[:, :1] @ K0i
        dH[:n_p, 0] = 0.0
        step = 1e-6 * np.maximum(1.0, np.abs(w))
        frames = np.arange(1, n + 1)
        for j in range(3):
            e = np.zeros_like(w)
            e[:, j] = step[:, j]
            dR = (_rodrigues(w + e) - _rodrigues(w - e)) / (2 * step[:, j, None, None])
            dH[n_p + 3 * (frames - 1) + j, frames] = K[1:] @ dR @ K0i
        return dH


def _upper_inverse(K0) -> np.ndarray:
    """The inverse of an upper-triangular calibration matrix (closed form: called in every evaluation)."""
    (a, s, cx), (_, b, cy) = K0[0], K0[1]
    return np.array([[1 / a, -s / (a * b), (s * cy - b * cx) / (a * b)], [0, 1 / b, -cy / b], [0, 0, 1.0]])


#: How the lens follows the zoom (issue 15; ``k2``, ``k3`` are always shared): one lens for every frame
#: (``"shared"``), ``k1_k = a + b / f_k`` with ``f_k`` frame k's conditioned ``fy`` (``"inverse-focal"``: barrel
#: at the wide end fading towards the long end), or a ``k1`` per frame (``"per-frame"``).
LENS_VARIATIONS = ("shared", "inverse-focal", "per-frame")


class _Lens:
    """The lens parameters ``l`` of ``n_k`` radial coefficients (:mod:`selfcal.lens`, on the normalised
    coordinates ``K_k^-1 x``) varying over ``n_frames`` frames as ``variation`` says."""

    def __init__(self, n_k: int, variation: str, n_frames: int):
        self.n_k, self.variation, self.n = n_k, variation if n_k else "shared", n_frames
        extra = {"shared": 0, "inverse-focal": 1, "per-frame": n_frames - 1}[self.variation]
        self.n_l = n_k + extra

    def start(self, k) -> np.ndarray:
        """``l`` of one shared lens ``k`` (the coefficients of a simpler fit, zero-padded)."""
        k = np.concatenate([np.asarray(k, dtype=np.float64).ravel(), np.zeros(3)])[: self.n_k]
        if self.variation == "inverse-focal":
            return np.concatenate([k[:1], [0.0], k[1:]])
        if self.variation == "per-frame":
            return np.concatenate([np.full(self.n, k[0]), k[1:]]) if self.n_k else k
        return k

    def coefficients(self, l, K) -> np.ndarray:
        """``(n_frames, n_k)`` coefficients of every frame."""
        C = np.empty((self.n, self.n_k))
        if self.variation == "shared":
            C[:] = l
        elif self.variation == "inverse-focal":
            C[:, 0] = l[0] + l[1] / K[:, 1, 1]
            C[:, 1:] = l[2:]
        else:
            C[:, 0] = l[: self.n]
            C[:, 1:] = l[self.n :]
        return C

    def jacobians(self, l, K, G) -> tuple[np.ndarray, np.ndarray]:
        """``dC/dl`` ``(n_frames, n_k, n_l)`` and ``dC/dp`` ``(n_frames, n_k, n_p)`` (``G``: ``dK/dp``,
        ``(n_p, n_frames, 3, 3)``)."""
        dl = np.zeros((self.n, self.n_k, self.n_l))
        dp = np.zeros((self.n, self.n_k, G.shape[0]))
        if self.variation == "shared":
            dl[:] = np.eye(self.n_k)
        elif self.variation == "inverse-focal":
            f = K[:, 1, 1]
            dl[:, 0, 0], dl[:, 0, 1] = 1.0, 1.0 / f
            dl[:, 1:, 2:] = np.eye(self.n_k - 1)
            dp[:, 0, :] = (-l[1] / f**2)[:, None] * G[:, :, 1, 1].T
        else:
            dl[np.arange(self.n), 0, np.arange(self.n)] = 1.0
            dl[:, 1:, self.n :] = np.eye(self.n_k - 1)
        return dl, dp


def coefficient_covariances(model: str, aspect: float, ref: Refined, variation: str) -> np.ndarray:
    """``(n_frames, n_k, n_k)``: the covariance of every frame's lens coefficients of the ``"ml"`` fit ``ref``
    whose lens varied as ``variation`` says (first order, from ``ref.joint_covariance``)."""
    n_frames, n_k = ref.coefficients.shape
    mdl, lens = _Model(model, n_frames, aspect), _Lens(n_k, variation, n_frames)
    dCl, dCp = lens.jacobians(ref.lens_params, mdl.matrices(ref.p), mdl.derivatives(ref.p))
    J = np.concatenate([dCp, dCl], axis=2)
    return J @ ref.joint_covariance @ np.swapaxes(J, 1, 2)


# The entries of K a lens's pixels depend on, and their indices: fx, fy, skew, cx, cy.
_K_ROWS, _K_COLS = [0, 1, 0, 0, 1], [0, 1, 1, 2, 2]


class _MLProblem:
    """Reprojection residuals of the matches through the lens and their analytic sparse Jacobian.

    Unknowns ``[p, l, w, u]``: model parameters, lens parameters (:class:`_Lens`), rotation vectors (frames
    1..N), and each scene point's noise-free undistorted frame-0 position ``u_i`` (its ray ``K_0^-1 [u_i, 1]``,
    also for a point frame 0 does not see). Residuals, one pair per observation (:func:`observations`, frame
    by frame): ``D_k(pi(H_k [u_i, 1])) - x`` with ``D_k``
    the lens of frame k applied about its principal point (:func:`selfcal.lens.distort_pixels`; the identity
    without a lens). ``dH/dp`` is exact and ``dH/dw`` a central difference of each frame's rotation
    (:meth:`_Model.homography_derivatives`, accurate to ~1e-10); the chain rule through the projection and the
    lens is analytic, so one Jacobian costs about two residual evaluations instead of the ~``len(p) + 5`` of a
    grouped finite difference.
    """

    def __init__(self, mdl, lens, n_p, n_w, n_u, point_of, frame, obs):
        self.mdl, self.lens, self.n_p, self.n_w = mdl, lens, n_p, n_w
        n_l = lens.n_l
        self.frame, self.point_of, self.obs = frame, point_of, obs
        edges = np.searchsorted(self.frame, np.arange(mdl.n + 1))
        self.slices = [slice(edges[k], edges[k + 1]) for k in range(mdl.n)]
        n_o, n_cam = len(self.obs), n_p + n_l + n_w
        self.n_cam = n_cam
        self.shape = (2 * n_o, n_cam + 2 * n_u)
        # CSR pattern, sorted columns [p | l | w_k | u_i]; frame 0's rows hold frame 1's w columns as zeros
        per_obs = np.concatenate(
            [
                np.broadcast_to(np.arange(n_p + n_l), (n_o, n_p + n_l)),
                (n_p + n_l + 3 * (np.maximum(self.frame, 1) - 1))[:, None] + np.arange(3),
                (n_cam + 2 * self.point_of)[:, None] + np.arange(2),
            ],
            axis=1,
        )
        self.width = per_obs.shape[1]
        self.indices = np.repeat(per_obs, 2, axis=0).ravel()
        self.indptr = self.width * np.arange(2 * n_o + 1)

    def _split(self, x):
        n_p, n_l, n_w = self.n_p, self.lens.n_l, self.n_w
        return (
            x[:n_p],
            x[n_p : n_p + n_l],
            x[n_p + n_l : n_p + n_l + n_w].reshape(-1, 3),
            x[n_p + n_l + n_w :].reshape(-1, 2),
        )

    def predicted(self, x):
        p, l, w, u = self._split(x)
        H, _ = self.mdl.homographies(p, w)
        y = _project(H[self.frame], u[self.point_of])
        if not self.lens.n_k:
            return y
        K = self.mdl.matrices(p)
        C = self.lens.coefficients(l, K)
        for k, sl in enumerate(self.slices):
            y[sl] = distort_pixels(y[sl], K[k], C[k])
        return y

    def residuals(self, x):
        return (self.predicted(x) - self.obs).ravel()

    def jacobian(self, x):
        p, l, w, u = self._split(x)
        n_p = self.n_p
        G = self.mdl.derivatives(p)
        H, _ = self.mdl.homographies(p, w)
        dH = self.mdl.homography_derivatives(p, w, G)
        n_o = len(self.frame)
        dp = np.zeros((n_o, 2, n_p))
        dl = np.zeros((n_o, 2, self.lens.n_l))
        dw = np.zeros((n_o, 2, 3))
        du = np.zeros((n_o, 2, 2))
        K = self.mdl.matrices(p)
        if self.lens.n_k:
            C = self.lens.coefficients(l, K)
            dCl, dCp = self.lens.jacobians(l, K, G)
        # frame by frame: each frame's H depends on a few parameters only (frame 0's on none, H_0 = I)
        for f, sl in enumerate(self.slices):
            if sl.stop == sl.start:
                continue
            h = np.concatenate([u[self.point_of[sl]], np.ones((sl.stop - sl.start, 1))], axis=1)
            y3 = h @ H[f].T
            iz = 1.0 / y3[:, 2]
            P = np.zeros((len(h), 2, 3))  # d pi / d y
            P[:, 0, 0] = P[:, 1, 1] = iz
            P[:, :, 2] = -y3[:, :2] * iz[:, None] ** 2
            if f:
                nz = np.flatnonzero(np.abs(dH[:n_p, f]).reshape(n_p, -1).max(axis=1) > 0)
                dp[sl, :, nz] = np.einsum("oab,cbd,od->oac", P, dH[nz, f], h)
                dw[sl] = np.einsum("oab,cbd,od->oac", P, dH[n_p + 3 * (f - 1) : n_p + 3 * f, f], h)
            du[sl] = P @ H[f][:, :2]
            if not self.lens.n_k:
                continue
            y = y3[:, :2] * iz[:, None]
            Kl, c = K[f, :2, :2], K[f, :2, 2]
            n = np.linalg.solve(Kl, (y - c).T).T
            g = distort(n, C[f])
            Jx, Jk = distort_jacobian(n, C[f])
            M = Kl @ Jx @ np.linalg.inv(Kl)  # d D / d y
            IM = np.eye(2) - M
            z = np.zeros(len(g))
            dK = np.stack(  # d D / d (fx, fy, skew, cx, cy)
                [
                    np.stack([g[:, 0], z], 1) - M[:, :, 0] * n[:, :1],
                    np.stack([z, g[:, 1]], 1) - M[:, :, 1] * n[:, 1:],
                    np.stack([g[:, 1], z], 1) - M[:, :, 0] * n[:, 1:],
                    IM[:, :, 0],
                    IM[:, :, 1],
                ],
                axis=2,
            )
            KJ = Kl @ Jk  # (o, 2, n_k) d D / d coefficients
            Gf = G[:, f, _K_ROWS, _K_COLS].T  # (5, n_p)
            dp[sl] = M @ dp[sl] + dK @ Gf + KJ @ dCp[f]
            dl[sl] = KJ @ dCl[f]
            dw[sl] = M @ dw[sl]
            du[sl] = M @ du[sl]
        data = np.concatenate([dp, dl, dw, du], axis=2).ravel()
        return csr_matrix((data, self.indices, self.indptr), shape=self.shape)


class _FisheyeProblem(_MLProblem):
    """:class:`_MLProblem` through the fisheye lens (:func:`selfcal.lens.fisheye_project`, one shared lens):
    each scene point is a unit bearing vector, not a pinhole point of frame 0, so rays at and past 90 degrees
    refine. Point ``i``'s two unknowns ``u_i`` are its pinhole coordinates in a frame ``Q_i`` of its own (fixed,
    its start direction along ``Q_i``'s z axis): ``d_i ~ Q_i [u_i, 1]``, so ``u_i`` stays near 0 wherever the
    ray points. Residuals ``K_k[:2] [fisheye(R_k d_i), 1] - x``: the ray of frame 0 turned by ``R_k`` into
    frame k and projected through its ``K_k`` and the lens (a pixel of frame i maps to frame j by
    ``R_j R_i^T``); the intrinsics do not enter the rays.
    """

    def __init__(self, mdl, lens, n_p, n_w, n_u, point_of, frame, obs, Q):
        super().__init__(mdl, lens, n_p, n_w, n_u, point_of, frame, obs)
        self.Q = Q

    def _rays(self, u, R, rows):
        """Camera-frame rays ``(o, 3)`` of the observations ``rows`` of one frame (rotation ``R``)."""
        h = np.concatenate([u[self.point_of[rows]], np.ones((rows.stop - rows.start, 1))], axis=1)
        return np.einsum("ij,ojk,ok->oi", R, self.Q[self.point_of[rows]], h), h

    def predicted(self, x):
        p, l, w, u = self._split(x)
        _, R = self.mdl.homographies(p, w)
        K = self.mdl.matrices(p)
        y = np.empty_like(self.obs)
        for k, sl in enumerate(self.slices):
            rays, _ = self._rays(u, R[k], sl)
            y[sl] = fisheye_project(rays, l) @ K[k, :2, :2].T + K[k, :2, 2]
        return y

    def jacobian(self, x):
        p, l, w, u = self._split(x)
        n_p, n = self.n_p, len(w)
        _, R = self.mdl.homographies(p, w)
        K = self.mdl.matrices(p)
        G = self.mdl.derivatives(p)
        step = 1e-6 * np.maximum(1.0, np.abs(w))
        dR = np.zeros((n + 1, 3, 3, 3))  # dR[k, j]: d R_k / d w_k[j]
        for j in range(3):
            e = np.zeros_like(w)
            e[:, j] = step[:, j]
            dR[1:, j] = (_rodrigues(w + e) - _rodrigues(w - e)) / (2 * step[:, j, None, None])
        n_o = len(self.frame)
        dp = np.zeros((n_o, 2, n_p))
        dl = np.zeros((n_o, 2, self.lens.n_l))
        dw = np.zeros((n_o, 2, 3))
        du = np.zeros((n_o, 2, 2))
        for f, sl in enumerate(self.slices):
            if sl.stop == sl.start:
                continue
            rays, h = self._rays(u, R[f], sl)
            xd = fisheye_project(rays, l)
            Jr, Jk = fisheye_project_jacobian(rays, l)
            Kl = K[f, :2, :2]
            KJ = Kl @ Jr  # (o, 2, 3) d pixel / d ray
            Qh = np.einsum("ojk,ok->oj", self.Q[self.point_of[sl]], h)  # the frame-0 ray
            du[sl] = KJ @ R[f] @ self.Q[self.point_of[sl]][:, :, :2]
            if f:
                dw[sl] = np.einsum("oai,jik,ok->oaj", KJ, dR[f], Qh)
            dl[sl] = Kl @ Jk
            z = np.zeros(len(xd))
            one = np.ones(len(xd))
            dK = np.stack(  # d pixel / d (fx, fy, skew, cx, cy)
                [
                    np.stack([xd[:, 0], z], 1),
                    np.stack([z, xd[:, 1]], 1),
                    np.stack([xd[:, 1], z], 1),
                    np.stack([one, z], 1),
                    np.stack([z, one], 1),
                ],
                axis=2,
            )
            dp[sl] = dK @ G[:, f, _K_ROWS, _K_COLS].T
        data = np.concatenate([dp, dl, dw, du], axis=2).ravel()
        return csr_matrix((data, self.indices, self.indptr), shape=self.shape)


def _frames_along(d) -> np.ndarray:
    """``(M, 3, 3)`` rotations whose third column is the unit vector ``d`` (M, 3): each point's own frame."""
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    a = np.where(np.abs(d[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(a, d)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return np.stack([e1, np.cross(d, e1), d], axis=2)


def _rays_from(mdl, p, w, k, frame, point_of, obs, n_u, fallback) -> np.ndarray:
    """``(n_u, 3)`` start of every point's unit direction (frame 0): its first observation through frame
    ``f``'s ``K`` and the fisheye lens ``k``, turned back by ``R_f^T``; ``fallback`` (n_u, 3) where the lens
    images no ray there."""
    first = np.unique(point_of, return_index=True)[1]
    _, R = mdl.homographies(p, w)
    K = mdl.matrices(p)
    d = fallback.copy()
    for f in np.unique(frame[first]):
        rows = first[frame[first] == f]
        h = np.column_stack([obs[rows], np.ones(len(rows))]) @ np.linalg.inv(K[f]).T
        r = fisheye_rays(h[:, :2], k) @ R[f]
        ok = np.isfinite(r).all(axis=1)
        d[point_of[rows[ok]]] = r[ok]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _unit_rays(prob, u) -> np.ndarray:
    """``(n_u, 3)`` unit frame-0 directions of the fisheye problem's points ``u``."""
    d = np.einsum("mjk,mk->mj", prob.Q, np.column_stack([u, np.ones(len(u))]))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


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
    J = J.tocsc()  # column slices of a CSC matrix are cheap
    Jc, Ju = J[:, :n_cam].toarray(), J[:, n_cam:]
    return Jc.T @ Jc, (Ju.T @ Jc).T.reshape(n_cam, -1, 2), _point_blocks(Ju)


def _reduced(A, Bb, Dblk, lam):
    """The reduced camera matrix ``S = A' - B D'^-1 B^T`` with Marquardt damping ``lam`` of both diagonals;
    also ``B D'^-1`` and ``D'^-1``."""
    Di = _block_inverse(Dblk + lam * Dblk * np.eye(2))
    BDi = np.einsum("cmi,mij->cmj", Bb, Di)
    n_cam = len(A)
    return A + lam * np.diag(np.diag(A)) - BDi.reshape(n_cam, -1) @ Bb.reshape(n_cam, -1).T, BDi, Di


def _block_inverse(D) -> np.ndarray:
    """Inverses of the points' 2x2 blocks ``(M, 2, 2)``; a block its views no longer constrain (a point run off
    to where its image barely moves, measured: a polynomial lens fitted to a fisheye, condition 1e32) gets the
    pseudo-inverse of its eigenvalues above 1e-12 of its largest: no pull, instead of an inverse of 1e30
    entries whose reduced camera matrix the SVD of the covariance could not take."""
    det = D[:, 0, 0] * D[:, 1, 1] - D[:, 0, 1] * D[:, 1, 0]
    scale = np.abs(D).max(axis=(1, 2))
    ok = np.isfinite(det) & (det > 1e-12 * scale**2)
    Di = np.zeros_like(D)
    Di[ok] = np.linalg.inv(D[ok])
    if not ok.all():
        evals, evecs = np.linalg.eigh(np.nan_to_num(D[~ok]))
        keep = evals > 1e-12 * np.maximum(evals.max(axis=1, keepdims=True), 1e-250)
        inv = np.where(keep, 1.0 / np.where(keep, evals, 1.0), 0.0)
        Di[~ok] = np.einsum("mij,mj,mkj->mik", evecs, inv, evecs)
    return Di


def _schur_lm(fun, jac, x0, n_cam, max_iter=MAX_ML_ITER):
    """Levenberg–Marquardt for camera parameters ``x[:n_cam]`` plus per-point pairs ``x[n_cam:]``: each step
    eliminates the points by the Schur complement of their 2x2 blocks (bundle adjustment's reduced camera
    system, H&Z A6.3), so a step costs one small dense solve. ``least_squares``' iterative ``lsmr`` steps
    converge slowly on this coupling (hundreds of evaluations), its exact solver would factor the whole
    dense Jacobian. The damping follows the gain ratio (Nielsen's update, Madsen, Nielsen & Tingleff 2004,
    eq. 3.16): a lens and the focal lengths lie along a curved valley that the x10 / x0.1 rule crossed in
    zig-zags (measured: 99 iterations not converged, against 70 converged). Returns a ``least_squares``-like
    ``OptimizeResult`` (``x``, ``fun``, ``jac``, ``success``, ``nfev``)."""
    x, r = x0.copy(), fun(x0)
    cost, lam, nu, success, nfev = float(r @ r), 1e-3, 2.0, False, 1
    J = jac(x)
    for _ in range(max_iter):
        A, Bb, Dblk = _normal_blocks(J, n_cam)
        g = J.T @ r
        gc, gu = g[:n_cam], g[n_cam:].reshape(-1, 2)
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
            lam *= nu
            nu *= 2.0
        if cost_new > cost:  # no decrease: at the minimum if even a huge damping fails, else out of budget
            success = lam > 1e10
            break
        # the decrease the damped linear model predicted: step . (lam D step - g), D the damped diagonals
        damped = np.concatenate([np.diag(A) * dc, (np.diagonal(Dblk, axis1=1, axis2=2) * du).ravel()])
        predicted = float(step @ (lam * damped - g))
        drop = cost - cost_new
        rho = drop / predicted if predicted > 0 else 1.0
        x, r, cost = x + step, r_new, cost_new
        J = jac(x)
        lam, nu = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), 1e-12), 2.0
        if drop <= ML_FTOL * cost or np.linalg.norm(step) <= 1e-10 * (1e-10 + np.linalg.norm(x)):
            success = True
            break
    return OptimizeResult(x=x, fun=r, jac=J, success=success, nfev=nfev)


def observations(matches) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The scene points behind pairwise matches ``[(i, j, x_i, x_j), ...]`` (frames ``i != j``): a point is a
    connected set of (frame, pixel) nodes, identical pixels of one frame in different pairs being one node (a
    track through neighbouring frames, or frame 0's pixel matched to several frames). Returns ``frame``,
    ``point_of`` (M,), ``obs`` (M, 2), one row per node sorted by frame, and the number of points."""
    nodes = np.concatenate(
        [np.column_stack([np.full(len(a), f), a]) for i, j, a, b in matches for f, a in ((i, a), (j, b))]
    )
    keys, node_of = np.unique(nodes, axis=0, return_inverse=True)  # sorted by frame first
    node_of = node_of.ravel()
    sizes = np.array([len(a) for _, _, a, _ in matches])
    starts = np.concatenate([[0], np.cumsum(2 * sizes)[:-1]])
    first = np.concatenate([s + np.arange(m) for s, m in zip(starts, sizes, strict=True)])
    second = np.concatenate([s + m + np.arange(m) for s, m in zip(starts, sizes, strict=True)])
    n = len(keys)
    edges = csr_matrix((np.ones(len(first)), (node_of[first], node_of[second])), shape=(n, n))
    n_u, point_of = connected_components(edges, directed=False)
    return keys[:, 0].astype(int), point_of, keys[:, 1:], int(n_u)


def _points_from(mdl, p, w, C, frame, point_of, obs, n_u) -> np.ndarray:
    """``(n_u, 2)`` start of every point's frame-0 position ``u``: its first observation (lowest frame)
    undistorted by that frame's lens ``C`` (``None``: none) and mapped to frame 0 by ``H_f^-1``."""
    first = np.unique(point_of, return_index=True)[1]
    H, _ = mdl.homographies(p, w)
    K = mdl.matrices(p)
    u = np.empty((n_u, 2))
    for f in np.unique(frame[first]):
        rows = first[frame[first] == f]
        x = obs[rows]
        if C is not None and C.shape[1]:
            v = undistort_pixels(x, K[f], C[f])
            x = np.where(np.isfinite(v), v, x)
        u[point_of[rows]] = _project(np.linalg.inv(H[f]), x)
    return u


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
    lens: tuple[int, str] = (0, "shared"),
    start: Refined | None = None,
    max_iter: int = MAX_ML_ITER,
    fisheye: bool = False,
) -> Refined:
    """Minimise the error ``kind`` (``"ml"``, ``"weighted"`` or ``"transfer"``) from ``p0``, ``R0`` (N+1, 3, 3).

    ``matches``: conditioned ``[(i, j, x_i, x_j), ...]`` for ``"ml"`` (any pairs of frames, see
    :func:`observations`); ``covariances``: 9x9 of each conditioned
    ``Hn[k]`` for ``"weighted"``; ``bounds``: ``(lo, hi)`` corners of the conditioned image for ``"transfer"``.
    ``"ml"`` only: ``lens = (n_k, variation)`` estimates ``n_k`` radial coefficients varying as ``variation``
    (:data:`LENS_VARIATIONS`) says; ``start``, a simpler ``"ml"`` fit of the same matches, warm-starts the
    parameters, the points (``start.points``; ``None``: the frame-0 matches undistorted by its lens) and the
    lens (``p0``, ``R0`` are then ignored); ``max_iter``: of its Levenberg–Marquardt. ``fisheye``: the lens is
    the fisheye one (:class:`_FisheyeProblem`, ``n_k`` coefficients, shared), the points unit rays (from
    ``start.rays``, else each point's first observation through the start's ``K`` and its ``coefficients`` as
    the fisheye lens).
    """
    if start is not None:
        p0, R0 = start.p, start.R
    n_frames = len(R0)
    mdl = _Model(model, n_frames, aspect)
    w0 = Rotation.from_matrix(R0[1:]).as_rotvec().ravel()
    n_p, n_w = len(p0), w0.size

    if kind == "ml":
        frame, point_of, obs, n_u = observations(matches)
        lm = _Lens(lens[0], "shared" if fisheye else lens[1], n_frames)
        l0, C0, u_start = lm.start(()), None, None
        if start is not None:
            u_start, C0 = start.points, start.coefficients
            l0 = lm.start(C0[0] if C0 is not None else ())
            if C0 is not None and C0.shape[1] and lm.variation == "per-frame":
                l0[:n_frames] = C0[:, 0]
        if fisheye:
            d0 = start.rays if start is not None and start.rays is not None else None
            if d0 is None:  # each point from its first observation, through the start's K and fisheye lens
                flat = _points_from(mdl, p0, w0.reshape(-1, 3), None, frame, point_of, obs, n_u)
                fallback = np.column_stack([flat, np.ones(n_u)]) @ np.linalg.inv(mdl.matrices(p0)[0]).T
                d0 = _rays_from(mdl, p0, w0.reshape(-1, 3), l0, frame, point_of, obs, n_u, fallback)
            ml = _FisheyeProblem(mdl, lm, n_p, n_w, n_u, point_of, frame, obs, _frames_along(d0))
            u_start = np.zeros((n_u, 2))
        else:
            ml = _MLProblem(mdl, lm, n_p, n_w, n_u, point_of, frame, obs)
        if u_start is None:  # each point from its first observation, through the start's lens
            u_start = _points_from(mdl, p0, w0.reshape(-1, 3), C0, frame, point_of, obs, n_u)
        # Small dense products in a loop: threaded BLAS only oversubscribes the cores (seconds on a loaded machine).
        with threadpool_limits(limits=1, user_api="blas"):
            sol = _schur_lm(
                ml.residuals, ml.jacobian, np.concatenate([p0, l0, w0, u_start.ravel()]), ml.n_cam, max_iter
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

    r = sol.fun
    dof = max(r.size - sol.x.size, 1)
    if kind == "ml":
        p, l, w, u = ml._split(sol.x)
        _, R = mdl.homographies(p, w)
        ssr = float(r @ r)
        # the robust (MAD) scale guards the stated uncertainty against a few bad matches
        s2 = max(ssr / dof, (1.4826 * float(np.median(np.abs(r)))) ** 2)
        with threadpool_limits(limits=1, user_api="blas"):
            joint = _covariance(sol.jac, s2, n_p + lm.n_l, n_cam=ml.n_cam)
        # ML: the noise estimate sqrt(SSR / dof) (the point parameters absorb part of the raw residual).
        return Refined(
            p.copy(),
            R,
            float(np.sqrt(ssr / dof)),
            joint[:n_p, :n_p],
            bool(sol.success),
            lens_params=l.copy(),
            coefficients=lm.coefficients(l, mdl.matrices(p)),
            joint_covariance=joint,
            points=None if fisheye else u.copy(),
            ssr=ssr,
            n_residuals=int(r.size),
            noise_variance=s2,
            model=model,
            rays=_unit_rays(ml, u) if fisheye else None,
        )
    _, R = mdl.homographies(sol.x[:n_p], sol.x[n_p : n_p + n_w].reshape(-1, 3))
    # whitened residuals; for "transfer" the covariance a unit (conditioned) noise would give
    cov = _covariance(sol.jac, 1.0, n_p)
    return Refined(sol.x[:n_p].copy(), R, float(np.sqrt(np.mean(r**2))), cov, bool(sol.success), model=model)
