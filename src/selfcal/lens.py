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
OPENCV_FISHEYE (k1..k4)   5
============== ========== ==============

``LENS_CHOICES`` maps the short option names used by the refinements (``"none"``, ``"k1"``, ``"k1k2"``,
``"k1k2k3"``) to them.

The fisheye model (Kannala-Brandt; OpenCV's ``cv2.fisheye``, COLMAP's ``OPENCV_FISHEYE``) is a second branch for
wide lenses. It maps the camera-frame RAY ``X_c = (a, b, z)``, not ``X_c / Z_c``, so rays at or past 90 degrees
project::

    theta = atan2(r, z),  r = |(a, b)|,   theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8),
    x_d = (theta_d / r) (a, b),   pixel = K [x_d, 1]^T

(:func:`fisheye_project`, its Jacobian :func:`fisheye_project_jacobian`, the inverse :func:`fisheye_rays`).
``FISHEYE_CHOICES`` names its rungs (``"fisheye-k1"`` .. ``"fisheye-k1k2k3k4"``: the first coefficients fitted,
the others held at 0); each is an ``OPENCV_FISHEYE`` lens with its four coefficients.
:func:`distort`, :func:`undistort`, :func:`distort_pixels` and :func:`undistort_pixels` take a :class:`LensModel`
for ``k`` too, of either branch.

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
    "FISHEYE",
    "FISHEYE_CHOICES",
    "WIDE_RADIUS",
    "rung_model",
    "rung_names",
    "rung_label",
    "LensModel",
    "fisheye_project",
    "fisheye_project_jacobian",
    "fisheye_rays",
    "fisheye_from_radial",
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
    "OPENCV_FISHEYE": ("k1", "k2", "k3", "k4"),
}
#: COLMAP's camera model ids.
COLMAP_IDS = {"PINHOLE": 1, "SIMPLE_RADIAL": 2, "RADIAL": 3, "RADIAL3": 6, "OPENCV_FISHEYE": 5}
#: The fisheye model's name (a key of :data:`MODELS`).
FISHEYE = "OPENCV_FISHEYE"
#: The fisheye branch's option names -> how many of its coefficients are fitted (the rest held at 0).
FISHEYE_CHOICES: dict[str, int] = {
    "fisheye-k1": 1,
    "fisheye-k1k2": 2,
    "fisheye-k1k2k3": 3,
    "fisheye-k1k2k3k4": 4,
}
#: The refinements' option names -> model names, in ladder order.
LENS_CHOICES: dict[str, str] = {
    "none": "PINHOLE",
    "k1": "SIMPLE_RADIAL",
    "k1k2": "RADIAL",
    "k1k2k3": "RADIAL3",
}
#: ``lens="auto"`` tries the fisheye branch of a refinement's ladder (the moving bundle adjustment's, the rotating
#: ML's) when an inlier observation lies farther than this many focal lengths from the principal point (45
#: degrees off the axis for a pinhole, 57 for an equidistant lens), or when the polynomial ladder chose its top
#: rung.
WIDE_RADIUS = 1.0


def rung_model(rung: str) -> str:
    """The model (a key of :data:`MODELS`) of a ladder rung of either branch (:data:`LENS_CHOICES`,
    :data:`FISHEYE_CHOICES`).

    >>> rung_model("k1k2"), rung_model("fisheye-k1")
    ('RADIAL', 'OPENCV_FISHEYE')
    """
    return FISHEYE if rung in FISHEYE_CHOICES else LENS_CHOICES[rung]


def rung_names(rung: str) -> tuple[str, ...]:
    """The coefficients a rung fits (a fisheye rung its first ones, the others held at 0).

    >>> rung_names("k1k2"), rung_names("fisheye-k1k2")
    (('k1', 'k2'), ('k1', 'k2'))
    """
    return MODELS[rung_model(rung)][: FISHEYE_CHOICES.get(rung, 4)]


def rung_label(rung: str) -> str:
    """The rung as the ladders' reasons name it: its model, and for the fisheye branch the coefficients fitted.

    >>> rung_label("k1k2k3"), rung_label("fisheye-k1k2")
    ('RADIAL3', 'OPENCV_FISHEYE (k1, k2)')
    """
    if rung in FISHEYE_CHOICES:
        return f"{FISHEYE} ({', '.join(rung_names(rung))})"
    return LENS_CHOICES[rung]


def _coeffs(k) -> np.ndarray:
    k = np.asarray(k, dtype=np.float64).ravel()
    if k.size > 3:
        raise InputError(f"a radial lens has at most 3 coefficients (k1, k2, k3), got {k.size}")
    return np.concatenate([k, np.zeros(3 - k.size)])


def distort(x, k) -> np.ndarray:
    """Distorted normalised points ``(..., 2)`` of normalised points ``x`` ``(..., 2)``; ``k`` = ``()``,
    ``(k1,)``, ``(k1, k2)`` or ``(k1, k2, k3)``.

    ``k`` may be a :class:`LensModel` (either branch: a fisheye lens maps the ray ``(x, 1)``).

    >>> distort([[0.5, 0.0]], [-0.2]).round(6).tolist()
    [[0.475, 0.0]]
    """
    x = np.asarray(x, dtype=np.float64)
    if isinstance(k, LensModel):
        if k.model == FISHEYE:
            return fisheye_project(np.concatenate([x, np.ones_like(x[..., :1])], axis=-1), k.params)
        k = k.params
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

    ``k`` may be a :class:`LensModel`; for a fisheye lens the rays of :func:`fisheye_rays` as normalised points,
    NaN at or past 90 degrees (no pinhole point).
    """
    xd = np.asarray(xd, dtype=np.float64)
    if isinstance(k, LensModel):
        if k.model == FISHEYE:
            rays = fisheye_rays(xd, k.params)
            with np.errstate(invalid="ignore", divide="ignore"):
                x = rays[..., :2] / rays[..., 2:]
            x[~(rays[..., 2] > 0)] = np.nan
            return x
        k = k.params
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


def _fisheye_coeffs(k) -> np.ndarray:
    k = np.asarray(k, dtype=np.float64).ravel()
    if k.size > 4:
        raise InputError(f"a fisheye lens has at most 4 coefficients (k1..k4), got {k.size}")
    return np.concatenate([k, np.zeros(4 - k.size)])


def _theta_d(theta, k):
    """``(theta_d, d theta_d / d theta)`` of the fisheye polynomial, ``k`` the 4 coefficients."""
    k1, k2, k3, k4 = k
    t2 = theta * theta
    theta_d = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    slope = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
    return theta_d, slope


def fisheye_project(rays, k) -> np.ndarray:
    """Distorted normalised points ``(..., 2)`` of camera-frame rays ``(..., 3)`` (any length, any direction
    but straight back) through the fisheye lens ``k`` = ``(k1, .., k4)`` (fewer: the rest 0): OpenCV's
    ``cv2.fisheye.projectPoints`` on the normalised plane, past 90 degrees too.

    >>> fisheye_project([[1.0, 0.0, 0.0]], []).round(6).tolist()  # a ray at 90 degrees, equidistant
    [[1.570796, 0.0]]
    """
    rays = np.asarray(rays, dtype=np.float64)
    kk = _fisheye_coeffs(k)
    p, z = rays[..., :2], rays[..., 2]
    r = np.hypot(p[..., 0], p[..., 1])
    theta_d, _ = _theta_d(np.arctan2(r, z), kk)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(r > 0, theta_d / np.where(r > 0, r, 1.0), 1.0 / z)
    return p * s[..., None]


def fisheye_project_jacobian(rays, k) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives of :func:`fisheye_project` at ``rays`` ``(..., 3)``: by the ray, ``(..., 2, 3)``, and by the
    coefficients given, ``(..., 2, len(k))``.

    With ``s = theta_d / r`` the point is ``s (a, b)``; ``d s / d r`` at fixed ``z`` is
    ``(theta_d' z r / rho^2 - theta_d) / r^2`` (``rho^2 = r^2 + z^2``), which near the axis loses its digits
    to cancellation: there (``r < 1e-4 |z|``) its series ``(2 k1 - 2/3) r / z^3``.
    """
    rays = np.asarray(rays, dtype=np.float64)
    n_k = np.asarray(k).size
    kk = _fisheye_coeffs(k)
    p, z = rays[..., :2], rays[..., 2]
    r = np.hypot(p[..., 0], p[..., 1])
    rho2 = r * r + z * z
    theta = np.arctan2(r, z)
    theta_d, slope = _theta_d(theta, kk)
    near = r < 1e-4 * np.abs(z)
    rs = np.where(r > 0, r, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        theta_over_r = np.where(r > 0, theta / rs, 1.0 / z)
        s = np.where(r > 0, theta_d / rs, 1.0 / z)
        # (d s / d r) / r: the Jacobian's p p^T term
        dsr = np.where(near, (2.0 * kk[0] - 2.0 / 3.0) / z**3, (slope * z * rs / rho2 - theta_d) / rs**3)
    Jp = s[..., None, None] * np.eye(2) + dsr[..., None, None] * (p[..., :, None] * p[..., None, :])
    Jz = p * (-slope / rho2)[..., None]
    J_ray = np.concatenate([Jp, Jz[..., None]], axis=-1)
    t2 = theta * theta
    Jk = np.stack([p * (theta_over_r * t2**i)[..., None] for i in range(1, n_k + 1)], axis=-1)
    return J_ray, Jk.reshape(*p.shape, n_k)


def fisheye_rays(xd, k, *, iterations: int = 30, tol: float = 1e-14) -> np.ndarray:
    """Unit rays ``(..., 3)`` of distorted normalised points ``xd`` ``(..., 2)`` through the fisheye lens ``k``
    (Newton on ``theta_d(theta) = |xd|`` from ``theta = |xd|``, over ``[0, pi]``); NaN where it does not converge
    (where the polynomial folds back).

    >>> r = fisheye_rays(fisheye_project([[0.3, -0.1, 0.2]], [0.02, -0.01]), [0.02, -0.01])
    >>> bool(np.allclose(r, np.array([0.3, -0.1, 0.2]) / np.linalg.norm([0.3, -0.1, 0.2])))
    True
    """
    xd = np.asarray(xd, dtype=np.float64)
    kk = _fisheye_coeffs(k)
    td = np.hypot(xd[..., 0], xd[..., 1])
    theta = td.copy()
    for _ in range(iterations):
        f, slope = _theta_d(theta, kk)
        with np.errstate(invalid="ignore", divide="ignore"):
            step = (f - td) / slope
        theta = np.clip(theta - step, 0.0, np.pi)
        if np.nanmax(np.abs(step), initial=0.0) < tol:
            break
    f, slope = _theta_d(theta, kk)
    theta[~((np.abs(f - td) < 1e-12 * np.maximum(1.0, td)) & (slope > 0))] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(td > 0, np.sin(theta) / np.where(td > 0, td, 1.0), 1.0)
    return np.concatenate([xd * u[..., None], np.cos(theta)[..., None]], axis=-1)


def fisheye_from_radial(k, r_max: float, n: int = 4) -> np.ndarray:
    """The first ``n`` fisheye coefficients whose lens best matches the radial lens ``k`` (the same distorted
    radius of each ray, least squares over pinhole radii ``0 .. r_max``): a start for a fisheye fit from a
    radial one, the same camera where the radial fit holds.

    >>> fisheye_from_radial([], 1.0, 2).round(3).tolist()  # the pinhole itself, theta_d = tan(theta)
    [0.319, 0.199]
    """
    if not (np.isfinite(r_max) and r_max > 0) or not 1 <= int(n) <= 4:
        raise InputError(f"need r_max > 0 and 1 <= n <= 4, got {r_max}, {n}")
    r = np.linspace(0.0, float(r_max), 101)[1:]
    r_d = distort(np.column_stack([r, np.zeros_like(r)]), k)[:, 0]
    theta = np.arctan(r)
    A = np.column_stack([theta ** (2 * i + 1) for i in range(1, int(n) + 1)])
    return np.linalg.lstsq(A, r_d - theta, rcond=None)[0]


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
    inversion fails); ``cv2.undistortPoints(pix, K, (k1, k2, 0, 0), P=K)`` (for a fisheye :class:`LensModel`,
    ``cv2.fisheye.undistortPoints(pix, K, (k1, .., k4), P=K)``, NaN at or past 90 degrees)."""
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
        """OpenCV's ``distCoeffs`` ``(k1, k2, p1, p2, k3)``; of a fisheye lens ``cv2.fisheye``'s ``D``,
        ``(k1, k2, k3, k4)``."""
        if self.model == FISHEYE:
            return self.params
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
