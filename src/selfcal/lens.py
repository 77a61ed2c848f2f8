"""The radial lens of a pinhole-plus-distortion camera, as COLMAP and OpenCV write it (a leaf module: numpy and ``selfcal.errors`` only).

A camera maps a world point ``X`` to the normalised point ``x = (X_c / Z_c, Y_c / Z_c)`` of the camera frame
``X_c = R X + t``, distorts it, then applies ``K``::

    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6),   r^2 = x . x,   pixel = K [x_d, 1]^T

This is exactly OpenCV's radial model with ``distCoeffs = (k1, k2, 0, 0, k3)`` (``cv2.projectPoints``,
``cv2.undistortPoints``) and COLMAP's ``SIMPLE_RADIAL`` (``k1``) / ``RADIAL`` (``k1, k2``) distortion (COLMAP's
models also tie ``fx = fy``; with ``fx != fy`` its ``OPENCV`` model holds the same lens with ``p1 = p2 = 0``;
``k3`` needs its ``FULL_OPENCV`` model, the tangential and rational terms zero).

The ladder of nested models, by their COLMAP names and the flat parameter vector each one carries:

============== ========== ==============
model          params     COLMAP id
============== ========== ==============
PINHOLE        ()         1
SIMPLE_RADIAL  (k1,)      2
RADIAL         (k1, k2)   3
RADIAL3        (k1,k2,k3) 6 (FULL_OPENCV)
============== ========== ==============

``LENS_CHOICES`` maps the short option names used by the refinements (``"none"``, ``"k1"``, ``"k1k2"``,
``"k1k2k3"``) to them.

The refinements that climb the ladder (``selfcal.motion.bundle_adjust``, ``selfcal.rotating.calibrate``) share
its criterion here: :func:`bic_choice` (BIC on the refined residuals, the simplest model within
:data:`BIC_MARGIN` of the lowest) and :func:`check_lens_focal` (the refusal when the lens and the focal length
cannot be told apart).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import DegenerateError, InputError
from .reasons import Reason

__all__ = [
    "MODELS",
    "LENS_CHOICES",
    "LensModel",
    "distort",
    "distort_jacobian",
    "undistort",
    "distort_pixels",
    "undistort_pixels",
    "BIC_MARGIN",
    "MAX_LENS_FOCAL_REL_STD",
    "bic_choice",
    "check_lens_focal",
]

#: Model name -> names of its flat parameter vector (nested: each extends the previous one).
MODELS: dict[str, tuple[str, ...]] = {
    "PINHOLE": (),
    "SIMPLE_RADIAL": ("k1",),
    "RADIAL": ("k1", "k2"),
    "RADIAL3": ("k1", "k2", "k3"),
}
#: COLMAP's camera model ids.
COLMAP_IDS = {"PINHOLE": 1, "SIMPLE_RADIAL": 2, "RADIAL": 3, "RADIAL3": 6}
#: The refinements' option names -> model names, in ladder order.
LENS_CHOICES: dict[str, str] = {
    "none": "PINHOLE",
    "k1": "SIMPLE_RADIAL",
    "k1k2": "RADIAL",
    "k1k2k3": "RADIAL3",
}


def _coeffs(k) -> np.ndarray:
    k = np.asarray(k, dtype=np.float64).ravel()
    if k.size > 3:
        raise InputError(f"a radial lens has at most 3 coefficients (k1, k2, k3), got {k.size}")
    return np.concatenate([k, np.zeros(3 - k.size)])


def distort(x, k) -> np.ndarray:
    """Distorted normalised points ``(..., 2)`` of normalised points ``x`` ``(..., 2)``; ``k`` = ``()``,
    ``(k1,)``, ``(k1, k2)`` or ``(k1, k2, k3)``.

    >>> distort([[0.5, 0.0]], [-0.2]).round(6).tolist()
    [[0.475, 0.0]]
    """
    x = np.asarray(x, dtype=np.float64)
    k1, k2, k3 = _coeffs(k)
    r2 = np.sum(x * x, axis=-1, keepdims=True)
    return x * (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)))


def distort_jacobian(x, k) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives of :func:`distort` at ``x`` ``(..., 2)``: by the point, ``(..., 2, 2)``, and by the
    coefficients given, ``(..., 2, len(k))``."""
    x = np.asarray(x, dtype=np.float64)
    n_k = np.asarray(k).size
    k1, k2, k3 = _coeffs(k)
    r2 = np.sum(x * x, axis=-1)
    g = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    dg = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d g / d r2
    Jx = g[..., None, None] * np.eye(2) + 2.0 * dg[..., None, None] * (x[..., :, None] * x[..., None, :])
    r4 = r2 * r2
    Jk = np.stack([x * r2[..., None], x * r4[..., None], x * (r4 * r2)[..., None]], axis=-1)[..., :n_k]
    return Jx, Jk


def undistort(xd, k, *, iterations: int = 30, tol: float = 1e-14) -> np.ndarray:
    """Normalised points ``x`` with ``distort(x, k) = xd`` (Newton on the 2D equation from ``x = xd``); NaN where
    it does not converge (beyond the radius where the polynomial folds back).

    >>> x = np.array([[0.3, -0.2]])
    >>> bool(np.allclose(undistort(distort(x, [-0.2, 0.05]), [-0.2, 0.05]), x))
    True
    """
    xd = np.asarray(xd, dtype=np.float64)
    if not np.any(_coeffs(k)):
        return xd.copy()
    x = xd.copy()
    for _ in range(iterations):
        Jx, _ = distort_jacobian(x, k)
        r = distort(x, k) - xd
        step = np.linalg.solve(Jx, r[..., None])[..., 0]
        x = x - step
        if np.nanmax(np.abs(step), initial=0.0) < tol:
            break
    bad = ~(np.abs(distort(x, k) - xd).max(axis=-1) < 1e-9)
    x[bad] = np.nan
    return x


def _K(K) -> np.ndarray:
    K = np.asarray(getattr(K, "K", K), dtype=np.float64)
    if K.shape != (3, 3):
        raise InputError(f"K must be 3x3 or an Intrinsics, got shape {K.shape}")
    return K


def distort_pixels(pix, K, k) -> np.ndarray:
    """Pixels of a pinhole camera ``K`` ``(N, 2)`` -> the same rays' pixels through the lens ``k``."""
    K = _K(K)
    pix = np.asarray(pix, dtype=np.float64)
    h = np.column_stack([pix, np.ones(len(pix))]) @ np.linalg.inv(K).T
    xd = distort(h[:, :2] / h[:, 2:], k)
    return xd @ K[:2, :2].T + K[:2, 2]


def undistort_pixels(pix, K, k) -> np.ndarray:
    """Pixels through the lens ``k`` ``(N, 2)`` -> the pixels of the pinhole camera ``K`` (NaN where the
    inversion fails); ``cv2.undistortPoints(pix, K, (k1, k2, 0, 0), P=K)``."""
    K = _K(K)
    pix = np.asarray(pix, dtype=np.float64)
    h = np.column_stack([pix, np.ones(len(pix))]) @ np.linalg.inv(K).T
    x = undistort(h[:, :2] / h[:, 2:], k)
    return x @ K[:2, :2].T + K[:2, 2]


@dataclass(frozen=True)
class LensModel:
    """A fitted radial lens: ``model`` (a key of :data:`MODELS`), ``params`` (its flat vector, in the order of
    ``names``), their ``covariance`` ``(n, n)`` (``None`` when not estimated) and ``reasons`` (why this model:
    the evidence of the ladder).

    >>> LensModel("SIMPLE_RADIAL", (-0.1,)).opencv
    (-0.1, 0.0, 0.0, 0.0, 0.0)
    """

    model: str = "PINHOLE"
    params: tuple[float, ...] = ()
    covariance: np.ndarray | None = None
    reasons: tuple[str, ...] = field(default=())

    def __post_init__(self):
        if self.model not in MODELS:
            raise InputError(f"lens model must be one of {tuple(MODELS)}, got {self.model!r}")
        if len(self.params) != len(MODELS[self.model]):
            raise InputError(
                f"{self.model} takes {len(MODELS[self.model])} parameters, got {len(self.params)}"
            )
        object.__setattr__(self, "params", tuple(float(p) for p in self.params))

    @property
    def names(self) -> tuple[str, ...]:
        return MODELS[self.model]

    @property
    def colmap_id(self) -> int:
        return COLMAP_IDS[self.model]

    @property
    def opencv(self) -> tuple[float, ...]:
        """OpenCV's ``distCoeffs`` ``(k1, k2, p1, p2, k3)``."""
        k1, k2, k3 = _coeffs(self.params)
        return (float(k1), float(k2), 0.0, 0.0, float(k3))

    @property
    def stddev(self) -> dict:
        if self.covariance is None:
            return {}
        return {n: float(np.sqrt(self.covariance[i, i])) for i, n in enumerate(self.names)}

    def to_dict(self) -> dict:
        return {
            "model": self.model,
            "colmap_id": self.colmap_id,
            "params": dict(zip(self.names, self.params, strict=True)),
            "stddev": self.stddev,
            "opencv": list(self.opencv),
            "reasons": list(self.reasons),
        }


#: A richer lens (or a free aspect, a varying lens) is chosen only when it lowers BIC by more than this
#: (Kass & Raftery's "positive evidence"; measured: a pinhole render at 0.14 px picked k1 = -0.004 at a BIC
#: gain of 0.8 without it).
BIC_MARGIN = 2.0
#: A lens whose focal relative standard deviation exceeds this (while the pinhole's does not) cannot be told
#: apart from the focal length (:func:`check_lens_focal`).
MAX_LENS_FOCAL_REL_STD = 0.05


def bic_choice(rss, n_params, n_residuals: int, noise_variance: float, *, rank=None, margin=BIC_MARGIN):
    """``(index, scores)``: the candidate models' BIC ``rss / noise_variance + n_params ln(n_residuals)``
    (``noise_variance``: of the richest candidate's residuals, the same for all) and the index of the chosen
    one, the simplest (lowest ``rank``, by default ``n_params``) of those within ``margin`` of the lowest score: a
    richer model must earn its parameters.

    >>> i, bic = bic_choice([110.0, 100.5, 100.0], [4, 5, 6], 100, 1.0)
    >>> int(i), bic.round(1).tolist()
    (1, [128.4, 123.5, 127.6])
    """
    rss = np.asarray(rss, dtype=np.float64)
    n_params = np.asarray(n_params, dtype=np.float64)
    if rss.shape != n_params.shape or rss.size == 0:
        raise InputError(f"need one rss and one n_params per candidate, got {rss.shape} and {n_params.shape}")
    if not (noise_variance > 0 and n_residuals > 0):
        raise InputError(
            f"noise_variance and n_residuals must be positive, got {noise_variance}, {n_residuals}"
        )
    scores = rss / noise_variance + n_params * np.log(n_residuals)
    rank = list(n_params) if rank is None else list(rank)
    within = [i for i in range(len(scores)) if scores[i] <= scores.min() + margin]
    return min(within, key=lambda i: rank[i]), scores


def check_lens_focal(rel: float, rel0: float, lens_names, focal_names, why: str = "") -> None:
    """Refuse (``Reason.LENS_DISTORTION``, naming both) a lens the views cannot tell from the focal length:
    with the lens the focal's relative standard deviation ``rel`` exceeds :data:`MAX_LENS_FOCAL_REL_STD` while the
    pinhole's, ``rel0``, does not.

    >>> check_lens_focal(0.01, 0.005, ("k1",), ("f",))
    >>> check_lens_focal(0.2, 0.01, ("k1",), ("f",))
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the lens (k1) and the focal length (f) cannot be told apart: ...
    """
    if rel <= MAX_LENS_FOCAL_REL_STD or not rel0 <= MAX_LENS_FOCAL_REL_STD:
        return
    raise DegenerateError(
        f"the lens ({', '.join(lens_names)}) and the focal length ({', '.join(focal_names)}) cannot be told "
        f"apart: the evidence asks for the lens, and with it the focal is uncertain to {100 * rel:.0f}% "
        f"(a pinhole's {100 * rel0:.1f}%, but biased by the lens); views reaching the image corners, or a "
        "lens calibrated beforehand, would separate them" + (f": {why}" if why else ""),
        code=Reason.LENS_DISTORTION,
        parameters=(*lens_names, *focal_names),
    )
