"""The global minimisation of section 3.3 of Luong & Faugeras (1997): non-linear least squares
(``scipy.optimize.least_squares``) over any number of displacements of the proportionality error of the Kruppa
coefficients (the corrected eq. 19, :func:`selfcal.kruppa.proportionality_error`), all three components per
displacement, optionally whitened by the covariance of each ``F``.

Parameters: ``alpha_u, alpha_v, u0, v0, theta`` (eq. 3), four with zero skew, or ``alpha_u, alpha_v`` with the
principal point fixed. The solver works in normalised image coordinates (see :class:`selfcal.kruppa.normalization.Normalization`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..camera import Intrinsics
from ..errors import DegenerateError, InputError
from ..reasons import Reason
from .equations import proportionality_error
from .fundamentals import validate_fundamentals
from .models import Model, default_guess, model_for
from .normalization import Normalization, normalization

__all__ = ["OptimizeResult", "solve_optimize"]

# Tight: exact data must give the parameters to ~1e-9 (the cost is a few more iterations).
_TOLERANCES = dict(ftol=1e-14, xtol=1e-14, gtol=1e-14)


@dataclass(frozen=True)
class OptimizeResult:
    """Outcome of :func:`solve_optimize`.

    ``covariance`` (over ``parameter_names``, pixels and radians) is ``(J^T J)^-1`` of the whitened problem
    when covariances of ``F`` were given, else ``(J^T J)^-1`` times the residual variance per independent
    equation (two per displacement); ``None`` when there are no more equations than parameters and no
    covariance of ``F``. ``residual`` is the RMS of the unweighted proportionality errors.
    """

    intrinsics: Intrinsics
    covariance: np.ndarray | None
    parameter_names: tuple[str, ...]
    residual: float
    residuals: np.ndarray
    init: Intrinsics
    success: bool
    nfev: int


def fundamental_covariance(norm: Normalization, F: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Covariance of ``vec(F_n)`` (row-major) for ``F_n = T^-T F T^-1 / |.|``, first order."""
    Ti = np.linalg.inv(norm.T)
    G = np.kron(Ti.T, Ti.T)  # vec_r(A F B) = (A kron B^T) vec_r(F), here A = Ti^T, B = Ti
    c = 1.0 / np.linalg.norm(Ti.T @ F @ Ti)
    return c * c * G @ C @ G.T


def error_jacobian_F(F: np.ndarray, K: np.ndarray, step: float = 1e-7) -> np.ndarray:
    """d proportionality_error / d vec(F) (3, 9), central differences (``F`` of unit norm)."""
    J = np.empty((3, 9))
    for i in range(9):
        d = np.zeros(9)
        d[i] = step
        J[:, i] = (
            proportionality_error(F + d.reshape(3, 3), K) - proportionality_error(F - d.reshape(3, 3), K)
        ) / (2 * step)
    return J


def _whitener(J: np.ndarray, C: np.ndarray) -> np.ndarray:
    """``W`` (2, 3) with ``W Sigma_r W^T = I`` on the two independent directions of ``Sigma_r = J C J^T``."""
    lam, V = np.linalg.eigh(J @ C @ J.T)
    lam, V = lam[-2:], V[:, -2:]
    if lam[0] <= 1e-12 * max(lam[1], 1e-300):
        raise InputError("a covariance of F leaves a Kruppa equation without uncertainty (rank-deficient)")
    return (V / np.sqrt(lam)).T


def stacked_errors(p: np.ndarray, Fn: list[np.ndarray], model: Model, weights=None) -> np.ndarray:
    """All proportionality errors (3 per ``F``, or 2 whitened ones where ``weights[i]`` is given)."""
    K = model.intrinsics(p).kruppa
    out = []
    for i, F in enumerate(Fn):
        r = proportionality_error(F, K)
        out.append(r if weights is None or weights[i] is None else weights[i] @ r)
    return np.concatenate(out)


def _bounds(model: Model):
    lo = [1e-6, 1e-6] + [-np.inf] * (model.size - 2)
    hi = [np.inf] * model.size
    if "theta" in model.names:
        lo[-1], hi[-1] = 0.05, np.pi - 0.05
    return np.array(lo), np.array(hi)


def solve_optimize(
    Fs,
    *,
    init: Intrinsics | None = None,
    zero_skew: bool = False,
    principal_point=None,
    image_size=None,
    covariances=None,
) -> OptimizeResult:
    """Least-squares intrinsics from any number of fundamental matrices.

    Parameters
    ----------
    Fs : sequence of (3, 3) arrays
        Fundamental matrices (``x2^T F x1 = 0``) of displacements of one camera with constant intrinsics.
    init : Intrinsics, optional
        Starting point; default the paper's arbitrary guess (:func:`default_guess`).
    zero_skew : bool
        Fix ``theta = pi/2`` (four parameters).
    principal_point : (u0, v0), optional
        Fix the principal point (two parameters ``alpha_u, alpha_v``; zero skew).
    image_size : (width, height), optional
        Normalisation, and the default guess for another size than the paper's 512x512.
    covariances : sequence of (9, 9) arrays or None, optional
        Covariance of each ``vec(F)`` (row-major, for ``F`` as given); each displacement's errors are then
        whitened.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import displacements
    >>> from selfcal.kruppa import solve_optimize
    >>> from selfcal import Intrinsics
    >>> Fs = [s.F for s in displacements(np.random.default_rng(1), 4)]
    >>> res = solve_optimize(Fs, init=Intrinsics(700, 900, 250, 250), zero_skew=True, image_size=(512, 512))
    >>> round(res.intrinsics.fx, 3), round(res.intrinsics.fy, 3)
    (640.125, 943.695)
    """
    Fs, covs = validate_fundamentals(Fs, covariances)
    model = model_for(zero_skew, principal_point)
    if len(Fs) < model.min_displacements:
        raise DegenerateError(
            f"{len(Fs)} displacement(s) given; the model {model.names} needs at least {model.min_displacements}",
            code=Reason.TOO_FEW,
        )
    init = default_guess(image_size) if init is None else init
    if not isinstance(init, Intrinsics):
        raise InputError(f"init must be an Intrinsics, got {type(init).__name__}")
    norm = normalization(Fs, image_size)
    Fn = [norm.fundamental(F) for F in Fs]
    mn = model.normalized(norm)
    p = np.clip(
        mn.params(norm.to_normalized(init)),
        *(b + s * 1e-9 for b, s in zip(_bounds(mn), (1, -1), strict=True)),
    )
    Cn = [None if C is None else fundamental_covariance(norm, F, C) for F, C in zip(Fs, covs, strict=True)]
    weighted = any(C is not None for C in Cn)
    weights = None
    for _ in range(2 if weighted else 1):
        if weighted:
            K = mn.intrinsics(p).kruppa
            weights = [
                None if C is None else _whitener(error_jacobian_F(F, K), C)
                for F, C in zip(Fn, Cn, strict=True)
            ]
        res = least_squares(
            stacked_errors,
            p,
            args=(Fn, mn, weights),
            bounds=_bounds(mn),
            x_scale="jac",
            method="trf",
            **_TOLERANCES,
        )
        p = res.x
    cam = norm.to_pixels(mn.intrinsics(p))
    if zero_skew or principal_point is not None:
        cam = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, 0.0)
    J = res.jac
    n_eq = 2 * len(Fs)  # independent proportionality equations (eq. 15 is built into the zero-skew model)
    cov = None
    JTJ_inv = np.linalg.pinv(J.T @ J)
    if weighted:
        cov = JTJ_inv
    elif n_eq > model.size:
        cov = JTJ_inv * (2.0 * res.cost / (n_eq - model.size))
    if cov is not None:
        D = norm.parameter_jacobian(model.size)
        cov = D @ cov @ D.T
    raw = stacked_errors(p, Fn, mn)
    return OptimizeResult(
        intrinsics=cam,
        covariance=cov,
        parameter_names=model.names,
        residual=float(np.sqrt(np.mean(raw**2))),
        residuals=raw,
        init=init,
        success=bool(res.success),
        nfev=int(res.nfev),
    )
