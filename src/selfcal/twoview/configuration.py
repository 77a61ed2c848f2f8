"""What a pair of views can tell: the :class:`~selfcal.records.Configuration` of two views (the enum lives in
the leaf module :mod:`selfcal.records` and is re-exported here), decided by Torr's geometric robust information
criterion (GRIC) between a fundamental matrix and a homography, and, when the homography wins, whether it is
conjugate to a rotation (a camera turning about its centre) or induced by a plane.

GRIC (Torr 1998) of a model of dimension ``d`` with ``k`` parameters fitted to ``n`` matches (data
dimension ``r = 4``) with squared errors ``e_i^2`` and noise ``sigma``::

    GRIC = sum_i min(e_i^2 / sigma^2, 2 (r - d)) + n d log(r) + k log(r n)

F: ``d = 3``, ``k = 7``, errors = Sampson distances. H: ``d = 2``, ``k = 8``, errors = Sampson errors of
the homography. The model with the lower GRIC explains the data with fewer effective degrees of freedom.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DegenerateError, InputError
from ..records import Configuration  # re-exported: the enum lives in the leaf records module
from ._charts import central_jacobian
from .covariance import _homography_covariance
from .epipolar import _sampson
from .transfer import _sampson_h

__all__ = ["Configuration", "ModelSelection", "gric", "select_model", "is_rotation_homography"]

# Without a covariance, a homography whose determinant-normalised eigenvalues have moduli within this
# ratio of each other is taken as conjugate to a rotation (K R K^-1); with one, the test is statistical.
ROTATION_TOL = 0.03
GATE = 3.0  # matches within GATE * threshold of F or of H take part in the model selection


@dataclass(frozen=True)
class ModelSelection:
    """Outcome of :func:`select_model`: the configuration, both GRIC scores (``gric_h`` is inf without a
    homography), the noise level used (px) and the spread of the homography's eigenvalue moduli
    (``max/min - 1``; inf when F won and the rotation test was not run)."""

    configuration: Configuration
    gric_f: float
    gric_h: float
    sigma: float
    eigen_spread: float


def gric(errors2: np.ndarray, sigma: float, *, d: int, k: int, r: int = 4) -> float:
    """Torr's GRIC of a model (see the module docstring) from squared errors ``(n,)`` in px^2.

    Examples
    --------
    >>> import numpy as np
    >>> round(gric(np.zeros(10), 1.0, d=3, k=7), 3)  # no residuals: only the penalties remain
    67.411
    """
    e2 = np.asarray(errors2, dtype=np.float64)
    n = e2.size
    rho = np.minimum(e2 / sigma**2, 2.0 * (r - d))
    return float(rho.sum() + n * d * np.log(r) + k * np.log(r * n))


def _log_spread(H: np.ndarray) -> float:
    mod = np.abs(np.linalg.eigvals(H))
    return float(np.log(mod.max() / mod.min()))


def _log_real_modulus(H: np.ndarray) -> float:
    """``log |lambda_r|`` of ``H / det(H)^(1/3)`` whose other two eigenvalues are a complex pair (0 for a
    rotation; smooth in ``H``, unlike the spread, whose max/min has a kink there); NaN if all are real."""
    lam = np.linalg.eigvals(H / np.cbrt(np.linalg.det(H)))
    im = np.abs(lam.imag)
    if im.max() <= 1e-12 * np.abs(lam).max():
        return float("nan")
    return float(np.log(abs(lam[np.argmin(im)].real)))


def is_rotation_homography(H, *, covariance=None, tol: float = ROTATION_TOL) -> tuple[bool, float]:
    """Whether ``H`` is conjugate to a rotation, ``H ~ K R K^-1`` (a camera turning about its centre).

    A real matrix whose eigenvalues, after scaling to ``det = 1``, are ``1, exp(+-i theta)`` with
    ``theta != 0`` is similar to a rotation, and with ``P = K Q`` (RQ) that is ``K R' K^-1``. As the two
    complex eigenvalues share their modulus, the test is on ``t = log |lambda_r|`` of the real one: with
    ``covariance`` (9x9 of ``H.ravel()``) ``|t|`` must be within 3 first-order standard deviations, without
    it the spread ``max|lambda| / min|lambda| - 1`` within ``tol``. Three real eigenvalues (no turn) with
    ``H`` not the identity is an elation (a plane under a translation parallel to it), not a rotation.

    Returns
    -------
    (bool, float)
        The decision and the relative spread of the eigenvalue moduli, ``max|lambda| / min|lambda| - 1``.

    Examples
    --------
    >>> import numpy as np
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> c, s = np.cos(0.3), np.sin(0.3)
    >>> R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    >>> is_rotation_homography(K @ R @ np.linalg.inv(K))[0]
    True
    """
    H = np.asarray(H, dtype=np.float64)
    det = np.linalg.det(H)
    if det == 0 or not np.isfinite(det):
        return False, float("inf")
    Hn = H / np.cbrt(det)
    spread = float(np.expm1(_log_spread(Hn)))
    t = _log_real_modulus(Hn)
    if np.isnan(t):  # no turn: a rotation only if H is the identity
        return bool(np.linalg.norm(Hn - np.eye(3)) <= tol), spread
    if covariance is None:
        return bool(spread <= tol), spread
    # First-order standard deviation of t, by central differences along H's entries.
    h = H.ravel()
    g = central_jacobian(lambda q: _log_real_modulus(q.reshape(3, 3)), h, step=1e-7 * np.linalg.norm(h))
    std = float(np.sqrt(max(float(g.ravel() @ covariance @ g.ravel()), 0.0)))
    return bool(abs(t) <= max(3.0 * std, 1e-9)), spread


def select_model(
    x1: np.ndarray,
    x2: np.ndarray,
    F: np.ndarray,
    H: np.ndarray | None,
    *,
    threshold: float,
    sigma: float | None = None,
    h_covariance: np.ndarray | None = None,
) -> ModelSelection:
    """Decide the :class:`Configuration` of validated ``(N, 2)`` matches from fitted ``F`` and ``H``.

    Parameters
    ----------
    x1, x2 : ndarray (N, 2)
        All matches; those that neither model accepts (gross outliers) are left out of the scores.
    F, H : ndarray (3, 3)
        Fitted models, ``x2^T F x1 = 0`` and ``x2 ~ H x1``; ``H=None`` (no homography could be fitted)
        means GENERAL.
    threshold : float
        Inlier threshold, pixels: the gate of the scored matches (``GATE * threshold``), the default noise
        level, and a median displacement below it means the views did not move.
    sigma : float, optional
        Pixel noise (standard deviation per coordinate). Default ``threshold / 2``: the threshold is read
        as the usual 2-sigma (95 %) inlier gate. A threshold far from 2 sigma makes the decision less
        reliable.
    h_covariance : ndarray (9, 9), optional
        Covariance of ``H.ravel()`` for the rotation test; computed from H's inliers when not given.

    Returns
    -------
    ModelSelection

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> from selfcal.twoview import eight_point, homography_dlt
    >>> s = two_view(rng=0, n_points=100, noise=0.5, motion="rotation")
    >>> F, H = eight_point(s.x1, s.x2), homography_dlt(s.x1, s.x2)
    >>> select_model(s.x1, s.x2, F, H, threshold=1.0).configuration.name
    'PANORAMIC'
    """
    eF = _sampson(F, x1, x2) ** 2
    eH = np.full(len(x1), np.inf) if H is None else (_sampson_h(H, x1, x2) ** 2).sum(axis=1)
    thr2 = threshold**2
    # Matches that neither model comes near (gross outliers) say nothing about F against H, yet GRIC would
    # charge them more under H (cap 4 against 2): score only those within GATE thresholds of one model. The
    # gate is wide so that the inliers' noise is not truncated (that would bias sigma and the scores).
    gate = (GATE * threshold) ** 2
    keep = (eF < gate) | (eH < gate)
    if keep.sum() >= 8:
        eF, eH, x1, x2 = eF[keep], eH[keep], x1[keep], x2[keep]
    if sigma is None:
        # Not estimated from the residuals: on a plane or a rotation F is not unique and its best member
        # over-fits the noise (its residuals fall well below sigma), which would tip GRIC towards F.
        sigma = threshold / 2.0
    gF = gric(eF, sigma, d=3, k=7)
    gH = np.inf if H is None else gric(eH, sigma, d=2, k=8)
    inliers = eH < thr2
    rot, spread = False, float("inf")
    if H is not None and gH < gF:
        cov = h_covariance
        if cov is None:
            try:
                cov = _homography_covariance(
                    H, x1[inliers], x2[inliers]
                )  # H's own noise: H is the model here
            except (DegenerateError, InputError):
                cov = None
        rot, spread = is_rotation_homography(H, covariance=cov)
    if gH >= gF:
        config = Configuration.GENERAL
    elif inliers.any() and np.median(np.linalg.norm(x2[inliers] - x1[inliers], axis=1)) < threshold:
        config = Configuration.DEGENERATE  # the views did not move
    else:
        config = Configuration.PANORAMIC if rot else Configuration.PLANAR
    return ModelSelection(config, gF, gH, sigma, spread)
