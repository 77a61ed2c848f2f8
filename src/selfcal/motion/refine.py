"""MIN-LIN and MIN-DIST refinement of displacements (Luong–Faugeras section 4.1, eqs. 21–22), optionally jointly
with the intrinsics: one displacement with alpha_u, alpha_v (section 4.3, "using a single displacement") and the
engine of the joint refinement over many displacements (eq. 23, used by :mod:`.joint`).

Each motion has five parameters: the rotation vector ``r`` (``R = exp([r]_x)``) and two coordinates of the unit
translation ``t`` in the tangent plane of the sphere at its start ``t0``: ``t = (t0 + B a) / |t0 + B a|`` with
``B`` an orthonormal basis of ``t0``'s orthogonal complement. Unlike the paper's ``t1/t3, t2/t3`` this is
regular for every direction, including ``t3 = 0``.

Convention: ``x1 ~ K X``, ``x2 ~ K (R X + t)``, ``F = K^-T [t]_x R K^-1``, ``x2^T F x1 = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares

from .._validate import as_point_pairs, check_choice
from ..camera import Intrinsics
from ..errors import InputError
from ..linalg import rotation_from_rotvec, rotvec_from_rotation, skew_matrix
from ..records import stddev_from
from ._covariance import parameter_covariance
from .factor import Motion, symmetric_epipolar_distances, triangulate_pair

__all__ = [
    "INTRINSIC_NAMES",
    "CRITERIA",
    "EpipolarFit",
    "refine_motion",
    "refine_motion_and_scales",
    "refine_epipolar",
]

INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "skew")
CRITERIA = ("min-dist", "min-lin")
# Tight LSMR tolerances: the default inexact steps slow trust-region convergence several-fold here.
LSMR_OPTIONS = {"atol": 1e-8, "btol": 1e-8}


def sphere_basis(t0: np.ndarray) -> np.ndarray:
    """``(3, 2)`` orthonormal basis of the plane orthogonal to the unit vector ``t0``."""
    Q, _ = np.linalg.qr(np.column_stack([t0, np.eye(3)]))
    return Q[:, 1:3]


def _unit(t) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64).ravel()
    n = np.linalg.norm(t)
    if t.shape != (3,) or not np.isfinite(n) or n == 0:
        raise InputError(f"a translation must be a finite non-zero 3-vector, got {t}")
    return t / n


def _residuals(F, x1, x2, criterion) -> np.ndarray:
    if criterion == "min-dist":
        return symmetric_epipolar_distances(F, x1, x2)
    # MIN-LIN (eq. 21): the algebraic residual with Tr(F^T F) = 1.
    F = F / np.linalg.norm(F)
    return np.einsum(
        "ij,jk,ik->i", np.hstack([x2, np.ones((len(x2), 1))]), F, np.hstack([x1, np.ones((len(x1), 1))])
    )


def _cheirality(K: Intrinsics, x1, x2, R, t):
    """Of ``(R, +-t)`` and its twisted pair ``((2 t t^T - I) R, +-t)`` — equal under eqs. 21–23 — the one with
    most points in front of both cameras."""
    y1, y2 = K.normalize(x1), K.normalize(x2)
    twisted = (2.0 * np.outer(t, t) - np.eye(3)) @ R
    best = None
    for Rc, tc in ((R, t), (R, -t), (twisted, t), (twisted, -t)):
        z1, z2 = triangulate_pair(y1, y2, Rc, tc)
        n_front = int(np.sum((z1 > 0) & (z2 > 0)))
        if best is None or n_front > best[2]:
            best = (Rc, tc, n_front)
    return best


@dataclass(frozen=True)
class EpipolarFit:
    """Result of :func:`refine_epipolar`.

    ``intrinsics`` (the fixed ones unchanged), ``motions`` (one :class:`Motion` per displacement),
    ``parameter_names`` (the refined intrinsic parameters, the order of ``covariance``'s first rows),
    ``covariance`` (``(k + 5 n, k + 5 n)``: intrinsics then 5 motion parameters per displacement), ``stddev``
    (standard deviations of the refined intrinsics by name, pixels), ``rms`` over all residuals (pixels for
    MIN-DIST: the symmetric epipolar distances; algebraic for MIN-LIN), ``sigma2`` the residual variance,
    ``criterion``, ``n_residuals``, ``success`` of the optimiser.
    """

    intrinsics: Intrinsics
    motions: tuple[Motion, ...]
    parameter_names: tuple[str, ...]
    covariance: np.ndarray
    stddev: dict
    rms: float
    sigma2: float
    criterion: str
    n_residuals: int
    success: bool

    @property
    def intrinsic_covariance(self) -> np.ndarray:
        """The ``(k, k)`` block of ``covariance`` of the refined intrinsics (``parameter_names``)."""
        k = len(self.parameter_names)
        return self.covariance[:k, :k]


def refine_epipolar(
    pairs,
    K,
    motions,
    *,
    free: tuple[str, ...] = (),
    criterion: str = "min-dist",
    loss: str = "linear",
    loss_scale: float = 1.0,
    why: str = "",
) -> EpipolarFit:
    """Minimise MIN-DIST (eq. 22/23) or MIN-LIN (eq. 21) over displacements and the ``free`` intrinsics.

    Parameters
    ----------
    pairs : sequence of ``(x1, x2)``
        Matched pixels of each displacement, ``(N_i, 2)`` each, ``N_i >= 6``.
    K : Intrinsics
        Starting (or known) intrinsics.
    motions : sequence of ``(R, t)``
        Starting motion of each displacement (``R`` 3x3, ``t`` any non-zero scale).
    free : tuple of str
        Intrinsic parameters refined, from ``INTRINSIC_NAMES``; ``()`` refines the motions only.
        ``("fx", "fy", "cx", "cy")`` over ``n`` displacements is the ``5 n + 4`` unknowns of eq. (23).
    criterion : {"min-dist", "min-lin"}
        Eq. (22) symmetric point-to-epipolar-line distances (pixels) or eq. (21) algebraic residuals.
    loss, loss_scale : str, float
        ``scipy.optimize.least_squares`` robust loss and its scale (pixels); ``"linear"`` is plain least squares.
    why : str
        Description of the camera configuration, quoted if the normal matrix is singular.

    Returns
    -------
    EpipolarFit

    Raises
    ------
    DegenerateError
        When the data do not determine the refined parameters (e.g. the intrinsics under pure translation).
    """
    check_choice(criterion, CRITERIA, "criterion")
    bad = [f for f in free if f not in INTRINSIC_NAMES]
    if bad or len(set(free)) != len(free):
        raise InputError(f"free must be distinct names from {INTRINSIC_NAMES}, got {free}")
    if not isinstance(K, Intrinsics):
        raise InputError(f"K must be an Intrinsics, got {type(K).__name__}")
    pairs = [as_point_pairs(a, b, min_count=6) for a, b in pairs]
    if len(pairs) != len(motions) or not pairs:
        raise InputError(
            f"need one motion per displacement, got {len(motions)} motions for {len(pairs)} pairs"
        )
    idx = [INTRINSIC_NAMES.index(f) for f in free]
    k, n = len(idx), len(pairs)
    t0s = [_unit(t) for _, t in motions]
    bases = [sphere_basis(t) for t in t0s]
    p0 = np.concatenate(
        [K.params[idx]] + [np.concatenate([rotvec_from_rotation(R), np.zeros(2)]) for R, _ in motions]
    )
    base_params = K.params.copy()

    def unpack(p):
        q = base_params.copy()
        q[idx] = p[:k]
        Kp = np.array([[q[0], q[4], q[2]], [0.0, q[1], q[3]], [0.0, 0.0, 1.0]])
        out = []
        for i in range(n):
            m = p[k + 5 * i : k + 5 * i + 5]
            t = t0s[i] + bases[i] @ m[3:]
            out.append((rotation_from_rotvec(m[:3]), t / np.linalg.norm(t)))
        return q, Kp, out

    def fun(p):
        _, Kp, mots = unpack(p)
        Ki = np.linalg.inv(Kp)
        return np.concatenate(
            [
                _residuals(Ki.T @ skew_matrix(t) @ R @ Ki, a, b, criterion)
                for (a, b), (R, t) in zip(pairs, mots, strict=True)
            ]
        )

    per = 2 if criterion == "min-dist" else 1
    rows = [per * len(a) for a, _ in pairs]
    pattern = sp.lil_matrix((sum(rows), k + 5 * n), dtype=np.int8)
    r0 = 0
    for i, m in enumerate(rows):
        pattern[r0 : r0 + m, :k] = 1
        pattern[r0 : r0 + m, k + 5 * i : k + 5 * i + 5] = 1
        r0 += m
    res = least_squares(
        fun,
        p0,
        jac_sparsity=pattern,
        method="trf",
        x_scale="jac",
        loss=loss,
        f_scale=loss_scale,
        max_nfev=100,
        tr_options=LSMR_OPTIONS,
    )
    q, _, mots = unpack(res.x)
    r = res.fun
    if loss != "linear":
        # Effective residuals of the robust cost (what J^T J approximates the Hessian of).
        r = np.sqrt(2.0 * res.cost / len(r)) * np.ones_like(r)
    cov, sigma2 = parameter_covariance(res.jac, r, tuple(free), why=why)
    Kf = Intrinsics.from_params(q)
    motions_out = []
    for i, ((R, t), (a, b)) in enumerate(zip(mots, pairs, strict=True)):
        R, t, n_front = _cheirality(Kf, a, b, R, t)
        d = _residuals(Kf.K_inv.T @ skew_matrix(t) @ R @ Kf.K_inv, a, b, criterion)
        block = cov[k + 5 * i : k + 5 * i + 5, k + 5 * i : k + 5 * i + 5]
        motions_out.append(Motion(R, t, float(np.sqrt(np.mean(d**2))), n_front, criterion, block))
    return EpipolarFit(
        Kf,
        tuple(motions_out),
        tuple(free),
        cov,
        stddev_from(cov[:k, :k], tuple(free)),
        float(np.sqrt(np.mean(res.fun**2))),
        sigma2,
        criterion,
        len(res.fun),
        bool(res.success),
    )


def refine_motion(x1, x2, K, R0, t0, *, criterion: str = "min-dist") -> Motion:
    """MIN-DIST (eq. 22) or MIN-LIN (eq. 21) refinement of one displacement for known intrinsics.

    Parameters
    ----------
    x1, x2 : (N, 2) arrays
        Matched pixels, ``N >= 6``.
    K : Intrinsics
        Known intrinsics (both views).
    R0, t0 : (3, 3), (3,) arrays
        Starting motion, e.g. from :func:`factor`.
    criterion : {"min-dist", "min-lin"}

    Returns
    -------
    Motion
        Refined ``R``, unit ``t``, the criterion's RMS and the 5x5 covariance of (rotation vector, tangent
        coordinates of t).

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> s = two_view(0, n_points=50, noise=0.5)
    >>> m = refine_motion(s.x1, s.x2, s.K, np.eye(3), np.array([0.0, 0.0, 1.0]))
    >>> bool(np.linalg.norm(rotvec_from_rotation(m.R @ s.R.T)) < 0.05)
    True
    """
    return refine_epipolar([(x1, x2)], K, [(R0, t0)], criterion=criterion).motions[0]


def refine_motion_and_scales(x1, x2, K, R0, t0, *, criterion: str = "min-dist") -> EpipolarFit:
    """One displacement refined jointly with ``alpha_u, alpha_v`` (fx, fy), the principal point held fixed
    (section 4.3, "using a single displacement": 7 unknowns).

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> from selfcal.motion import factor
    >>> s = two_view(3, n_points=100)
    >>> K0 = Intrinsics(700.0, 1000.0, s.K.cx, s.K.cy)
    >>> m0 = factor(s.F, K0, s.x1, s.x2)
    >>> fit = refine_motion_and_scales(s.x1, s.x2, K0, m0.R, m0.t)
    >>> fit.parameter_names, sorted(fit.stddev)
    (('fx', 'fy'), ['fx', 'fy'])
    """
    return refine_epipolar([(x1, x2)], K, [(R0, t0)], free=("fx", "fy"), criterion=criterion)
