"""Bundle adjustment of shared intrinsics, all poses and all points (the trinocular/multi-view variant of
Luong–Faugeras section 5.3) with ``scipy.optimize.least_squares`` (``trf``, ``x_scale='jac'``, sparse Jacobian):
a robust pass (soft-L1 loss) finds the outlying observations, a plain least-squares pass on the others gives the
maximum-likelihood estimate under Gaussian noise and the covariance of the intrinsics from its Jacobian.

Convention: view ``v`` maps world ``X`` to ``x ~ K (R_v X + t_v)``. Gauge: view 0 stays at ``(I, 0)`` and one
translation coordinate (the largest of the view farthest from view 0) is held, which fixes the scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .._validate import as_image_size
from ..camera import Intrinsics
from ..determinacy import assess, principal_point_inside, verdict_from
from ..errors import DegenerateError, InputError
from ..reasons import Reason
from ..records import Verdict, stddev_from
from ._covariance import parameter_covariance
from .refine import INTRINSIC_NAMES
from .refine import LSMR_OPTIONS as _LSMR

__all__ = ["BundleResult", "bundle_adjust"]


@dataclass(frozen=True)
class BundleResult:
    """Result of :func:`bundle_adjust`.

    Attributes
    ----------
    intrinsics : Intrinsics
    covariance : (k, k) array
        Of the refined intrinsics, in the order of ``parameter_names`` (the points eliminated), from the final
        Jacobian scaled by the residual variance.
    parameter_names : tuple of str
        The refined intrinsic names (``free``).
    stddev : dict
        Standard deviations (pixels) of the refined intrinsics by name.
    rms : float
        Reprojection RMS over the inlier observations, pixels.
    determinacy : dict
        Parameter name -> :class:`selfcal.determinacy.Determinacy` (the policy, no near-critical rule).
    verdict : Verdict
        ``IMPLAUSIBLE`` (principal point outside the image), ``WEAK`` (a weak parameter) or ``GOOD``.
    rotations, translations : (V, 3, 3), (V, 3) arrays
    points : (N, 3) array
        NaN where not reconstructed.
    errors : (V, N) array
        Reprojection distances, pixels (NaN where unseen).
    inliers : (V, N) bool array
        Observations kept by the robust pass.
    rms_per_view : (V,) array
        Pixels, over the inliers.
    sigma : float
        The estimated noise standard deviation, pixels.
    success : bool
        Of the optimiser.
    """

    intrinsics: Intrinsics
    covariance: np.ndarray
    parameter_names: tuple[str, ...]
    stddev: dict
    rms: float
    determinacy: dict
    verdict: Verdict
    rotations: np.ndarray
    translations: np.ndarray
    points: np.ndarray
    errors: np.ndarray
    inliers: np.ndarray
    rms_per_view: np.ndarray
    sigma: float
    success: bool


def _project(Kp, rvecs, ts, X, cam, pt):
    R = Rotation.from_rotvec(rvecs[cam]).as_matrix()
    Xc = np.einsum("oij,oj->oi", R, X[pt]) + ts[cam]
    x = Xc[:, :2] / Xc[:, 2:3]
    u = Kp[0] * x[:, 0] + Kp[4] * x[:, 1] + Kp[2]
    v = Kp[1] * x[:, 1] + Kp[3]
    return np.column_stack([u, v])


def _skews(v):
    """``(M, 3, 3)`` cross-product matrices of ``(M, 3)`` vectors."""
    z = np.zeros(len(v))
    return np.stack(
        [
            np.stack([z, -v[:, 2], v[:, 1]], 1),
            np.stack([v[:, 2], z, -v[:, 0]], 1),
            np.stack([-v[:, 1], v[:, 0], z], 1),
        ],
        axis=1,
    )


def _right_jacobians(w):
    """``(V, 3, 3)`` right Jacobians of SO(3): ``exp([w + d]_x) ~ exp([w]_x) exp([J_r(w) d]_x)``."""
    th = np.linalg.norm(w, axis=1)
    W = _skews(w)
    small = th < 1e-6
    ths = np.where(small, 1.0, th)
    a = np.where(small, 0.5, (1 - np.cos(ths)) / ths**2)
    b = np.where(small, 1.0 / 6.0, (ths - np.sin(ths)) / ths**3)
    return np.eye(3) - a[:, None, None] * W + b[:, None, None] * (W @ W)


def _project_jacobian(Kp, idx, rvecs, ts, X, cam, pt):
    """``(M, 2, k + 9)`` derivatives of each projection by the free intrinsics ``idx``, the view's rotation
    vector and translation, and the point."""
    R = Rotation.from_rotvec(rvecs).as_matrix()
    Ro = R[cam]
    Xw = X[pt]
    Xc = np.einsum("oij,oj->oi", Ro, Xw) + ts[cam]
    z = Xc[:, 2]
    xn, yn = Xc[:, 0] / z, Xc[:, 1] / z
    one, zero = np.ones_like(z), np.zeros_like(z)
    dk = {
        0: (xn, zero),
        1: (zero, yn),
        2: (one, zero),
        3: (zero, one),
        4: (yn, zero),
    }
    Jk = np.stack([np.stack(dk[i], axis=1) for i in idx], axis=2) if idx else np.zeros((len(z), 2, 0))
    fx, fy, s = Kp[0], Kp[1], Kp[4]
    A = np.stack(
        [
            np.stack([fx / z, s / z, -(fx * xn + s * yn) / z], axis=1),
            np.stack([zero, fy / z, -fy * yn / z], axis=1),
        ],
        axis=1,
    )  # (M, 2, 3) d(u, v) / d Xc
    dw = -np.einsum("oij,ojk,okl->oil", Ro, _skews(Xw), _right_jacobians(rvecs)[cam])
    return np.concatenate([Jk, A @ dw, A, A @ Ro], axis=2)


def bundle_adjust(
    observations,
    K: Intrinsics,
    rotations,
    translations,
    points,
    *,
    free: tuple[str, ...] = ("fx", "fy", "cx", "cy"),
    loss_scale: float = 2.0,
    outlier_threshold: float | None = None,
    why: str = "",
    max_nfev: int = 100,
    image_size=None,
) -> BundleResult:
    """Refine shared intrinsics (the ``free`` ones), all poses and all points by minimising reprojection error.

    Parameters
    ----------
    observations : (V, N, 2) array
        Pixels, NaN where unseen.
    K : Intrinsics
        Starting intrinsics; the parameters not in ``free`` stay fixed.
    rotations, translations : (V, 3, 3), (V, 3) arrays
        Starting poses; view 0 must be ``(I, 0)`` (it fixes the gauge).
    points : (N, 3) array
        Starting points, NaN for points left out.
    free : tuple of str
        Refined intrinsic names from ``("fx", "fy", "cx", "cy", "skew")``.
    loss_scale : float
        Scale (pixels) of the soft-L1 loss of the robust pass.
    outlier_threshold : float or None
        Observations with a reprojection error above it after the robust pass are dropped; default
        ``max(3 loss_scale, 5 sigma)`` with ``sigma`` a robust (MAD) estimate of the noise.
    why : str
        Description of the configuration, quoted if the intrinsics turn out undetermined.
    max_nfev : int
        Evaluation budget of each pass.
    image_size : (width, height), optional
        The scale of the lengths for ``determinacy`` and the image for ``verdict``; default the extent of the
        observations (the largest coordinate seen, plus one).

    Returns
    -------
    BundleResult

    Raises
    ------
    DegenerateError
        When the normal matrix is singular in the intrinsics (the views do not determine them):
        ``Reason.UNDETERMINED_PARAMETER``, the parameters named; a view left without inlier:
        ``Reason.TOO_FEW``.

    Examples
    --------
    >>> from selfcal.simulate import multi_view
    >>> s = multi_view(0, n_views=4, n_points=60, noise=0.5)
    >>> K0 = Intrinsics(s.K.fx * 1.05, s.K.fy * 0.95, s.K.cx + 5, s.K.cy - 5)
    >>> ba = bundle_adjust(s.observations, K0, s.rotations, s.translations, s.points, image_size=s.image_size)
    >>> bool(abs(ba.intrinsics.fx / s.K.fx - 1) < 0.02), bool(ba.rms < 0.8), ba.parameter_names
    (True, True, ('fx', 'fy', 'cx', 'cy'))

    Two views that only translate cannot tell the intrinsics from the points' depths:

    >>> X, t = s.points[:40], np.array([1.0, 0.2, 0.1])
    >>> obs = np.stack([s.K.project(X), s.K.project(X + t)])
    >>> bundle_adjust(obs, K0, [np.eye(3)] * 2, [np.zeros(3), t], X, why="pure translation")
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the views do not determine fx, fy, cx, cy (normal matrix rank-deficient, ...): pure translation

    ``exc.code`` is ``Reason.UNDETERMINED_PARAMETER`` and ``exc.parameters`` names them.
    """
    obs = np.asarray(observations, dtype=np.float64)
    Rs = np.asarray(rotations, dtype=np.float64)
    ts = np.asarray(translations, dtype=np.float64)
    X0 = np.asarray(points, dtype=np.float64)
    V, N = obs.shape[:2]
    if Rs.shape != (V, 3, 3) or ts.shape != (V, 3) or X0.shape != (N, 3):
        raise InputError(
            f"need rotations (V,3,3), translations (V,3), points (N,3) for observations {obs.shape}, "
            f"got {Rs.shape}, {ts.shape}, {X0.shape}"
        )
    if not (np.allclose(Rs[0], np.eye(3)) and np.allclose(ts[0], 0)):
        raise InputError("view 0 must be at the origin (R = I, t = 0): it fixes the gauge")
    bad = [f for f in free if f not in INTRINSIC_NAMES]
    if bad:
        raise InputError(f"free must be names from {INTRINSIC_NAMES}, got {free}")
    idx = [INTRINSIC_NAMES.index(f) for f in free]
    k = len(idx)
    seen = np.isfinite(obs).all(axis=2) & np.isfinite(X0).all(axis=1)[None, :]
    # Scale gauge: hold the largest translation coordinate of the view farthest from view 0.
    far = 1 + int(np.argmax(np.linalg.norm(ts[1:], axis=1)))
    cam_free = np.ones((V, 6), dtype=bool)
    cam_free[0] = False
    cam_free[far, 3 + int(np.argmax(np.abs(ts[far])))] = False
    cams = np.hstack([Rotation.from_matrix(Rs).as_rotvec(), ts])
    q = K.params.copy()

    q, cams, X, _ = _solve(obs, seen, q, idx, cams, cam_free, X0, "soft_l1", loss_scale, max_nfev)
    err = _errors(obs, q, cams, X)
    if outlier_threshold is None:
        # Median of a 2D Gaussian error norm is sigma sqrt(2 ln 2).
        sigma_r = np.nanmedian(err[seen]) / np.sqrt(2 * np.log(2))
        outlier_threshold = max(3.0 * loss_scale, 5.0 * sigma_r)
    inl = seen & (err < outlier_threshold)
    inl[:, inl.sum(axis=0) < 2] = False  # a point seen once is not determined
    X[~inl.any(axis=0)] = np.nan
    q, cams, X, res = _solve(obs, inl, q, idx, cams, cam_free, X, "linear", loss_scale, max_nfev)
    n_pts = int(inl.any(axis=0).sum())
    cov, sigma2 = parameter_covariance(res.jac, res.fun, tuple(free), n_points=n_pts, why=why)
    err = _errors(obs, q, cams, X)
    e_in = np.where(inl, err, np.nan)
    counts = inl.sum(axis=1)
    if np.any(counts == 0):
        raise DegenerateError(
            f"views {np.flatnonzero(counts == 0).tolist()} keep no inlier observation", code=Reason.TOO_FEW
        )
    rms_v = np.sqrt(np.nansum(e_in**2, axis=1) / counts)
    R_out = Rotation.from_rotvec(cams[:, :3]).as_matrix()
    R_out[0] = np.eye(3)
    Kf = Intrinsics.from_params(q)
    names = tuple(free)
    stddev = stddev_from(cov[:k, :k], names)
    size = _extent(obs) if image_size is None else as_image_size(image_size)
    levels = assess(stddev, Kf, size)
    return BundleResult(
        intrinsics=Kf,
        covariance=cov[:k, :k],
        parameter_names=names,
        stddev=stddev,
        rms=float(np.sqrt(np.nansum(e_in**2) / counts.sum())),
        determinacy=levels,
        verdict=verdict_from(levels, implausible=not principal_point_inside(Kf, size)),
        rotations=R_out,
        translations=cams[:, 3:].copy(),
        points=X,
        errors=err,
        inliers=inl,
        rms_per_view=rms_v,
        sigma=float(np.sqrt(sigma2)),
        success=bool(res.success),
    )


def _extent(obs) -> tuple[int, int]:
    """``(width, height)`` of the smallest image holding every observation (pixel centres from 0)."""
    with np.errstate(invalid="ignore"):
        top = np.nanmax(obs.reshape(-1, 2), axis=0)
    return int(np.ceil(top[0])) + 1, int(np.ceil(top[1])) + 1


def _solve(obs, mask, q, idx, cams0, cam_free, X0, loss, loss_scale, max_nfev):
    """One ``least_squares`` pass over the observations in ``mask``; parameters: free intrinsics, free pose
    entries, then the points with an observation (the point columns last, as the Schur step expects)."""
    V, N = mask.shape
    k = len(idx)
    pts = np.flatnonzero(mask.any(axis=0))
    col_of_pt = -np.ones(N, dtype=int)
    col_of_pt[pts] = np.arange(len(pts))
    n_cam = int(cam_free.sum())
    cam, pt = np.nonzero(mask)
    uv = obs[cam, pt]

    def unpack(p):
        qq = q.copy()
        qq[idx] = p[:k]
        cams = cams0.copy()
        cams[cam_free] = p[k : k + n_cam]
        X = np.full((N, 3), np.nan)
        X[pts] = p[k + n_cam :].reshape(-1, 3)
        return qq, cams, X

    def fun(p):
        qq, cams, X = unpack(p)
        return (_project(qq, cams[:, :3], cams[:, 3:], X, cam, pt) - uv).ravel()

    # Each observation's two residuals depend on the intrinsics, its view's free entries and its point.
    col_cam = -np.ones((V, 6), dtype=int)
    col_cam[cam_free] = k + np.arange(n_cam)
    cc = col_cam[cam]
    pc = k + n_cam + 3 * col_of_pt[pt][:, None] + np.arange(3)
    cols_per_obs = np.hstack([np.tile(np.arange(k), (len(cam), 1)), cc, pc])  # (m, k + 6 + 3), -1 = none
    m, w = cols_per_obs.shape
    keep = np.broadcast_to((cols_per_obs >= 0)[:, None, :], (m, 2, w))
    rows = np.broadcast_to((2 * np.arange(m))[:, None, None] + np.arange(2)[None, :, None], (m, 2, w))[keep]
    cols = np.broadcast_to(cols_per_obs[:, None, :], (m, 2, w))[keep]
    n_par = k + n_cam + 3 * len(pts)

    def jac(p):
        qq, cams, X = unpack(p)
        vals = _project_jacobian(qq, idx, cams[:, :3], cams[:, 3:], X, cam, pt)[keep]
        return sp.csr_matrix((vals, (rows, cols)), shape=(2 * m, n_par))

    p0 = np.concatenate([q[idx], cams0[cam_free], X0[pts].ravel()])
    res = least_squares(
        fun,
        p0,
        jac=jac,
        method="trf",
        x_scale="jac",
        loss=loss,
        f_scale=loss_scale,
        max_nfev=max_nfev,
        tr_options=_LSMR,
    )
    qq, cams, X = unpack(res.x)
    return qq, cams, X, res


def _errors(obs, q, cams, X):
    V, N = obs.shape[:2]
    cam, pt = np.meshgrid(np.arange(V), np.arange(N), indexing="ij")
    cam, pt = cam.ravel(), pt.ravel()
    with np.errstate(invalid="ignore", divide="ignore"):
        proj = _project(q, cams[:, :3], cams[:, 3:], X, cam, pt).reshape(V, N, 2)
    return np.linalg.norm(proj - obs, axis=2)
