"""Conversions between :class:`RadialModel` and the models users already have, by least-squares fitting with
the fit's residual reported in pixels: OpenCV's pinhole polynomial (``k1, k2, p1, p2, k3`` with ``p = 0``),
OpenCV's fisheye model (Kannala–Brandt ``k1..k4``) and the division model ``f(r) = F (1 + sum k_i (r/F)^(2i))``
(Fitzgibbon's, an even-power case of eq. 1 of Tardif–Sturm–Roy).

Conventions: ``K = [[F, 0, cx], [0, F, cy], [0, 0, 1]]`` with the distortion centre as principal point; OpenCV
maps a normalised undistorted radius ``t = tan(theta)`` to ``t (1 + k1 t^2 + k2 t^4 + k3 t^6)``, the fisheye model
maps ``theta`` to ``theta (1 + k1 theta^2 + ... + k4 theta^8)``; pixel radius is ``F`` times that. Only the
forward cone below ``max_angle`` is fitted (neither OpenCV model sees 90 degrees off-axis or beyond).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_matrix
from ..errors import DegenerateError, InputError
from ..reasons import Reason
from .model import RadialModel

__all__ = [
    "Conversion",
    "opencv_from_radial",
    "radial_from_opencv",
    "fisheye_from_radial",
    "radial_from_fisheye",
    "division_from_radial",
    "radial_from_division",
]


@dataclass(frozen=True)
class Conversion:
    """A fitted classical model: ``kind`` (``"opencv"``, ``"fisheye"``, ``"division"``), ``K`` (3x3),
    ``coeffs`` (OpenCV order: ``(k1, k2, p1, p2, k3)``; fisheye ``(k1, k2, k3, k4)``; division ``(k1, ...)``),
    and the fit's ``rms`` and ``max_error`` in pixels of image radius over ``[0, max_radius]``."""

    kind: str
    K: np.ndarray
    coeffs: np.ndarray
    rms: float
    max_error: float
    max_radius: float


def _forward_samples(model: RadialModel, focal, max_angle: float, n: int = 2000):
    m = model if focal is None else model.with_focal(focal)
    r = np.linspace(0.0, m.max_radius, n)[1:]
    th = np.arctan2(r, m.f(r))
    # stay on the increasing part of theta(r) and below max_angle
    inc = np.concatenate([[True], np.diff(th) > 0])
    keep = np.logical_and.accumulate(inc) & (th < np.deg2rad(max_angle))
    if keep.sum() < 10:
        raise DegenerateError(
            f"the model covers fewer than 10 samples below {max_angle} degrees: nothing to fit",
            code=Reason.TOO_FEW,
        )
    return m, r[keep], th[keep]


def _fit(kind: str, m: RadialModel, r: np.ndarray, th: np.ndarray, n_terms: int) -> Conversion:
    F = m.focal
    if kind == "opencv":
        base = np.tan(th)
    elif kind == "fisheye":
        base = th
    else:  # division: fit f itself, then measure the error in pixels through the projection
        u = r / F
        A = u[:, None] ** (2 * np.arange(1, n_terms + 1))
        k = np.linalg.lstsq(A, m.f(r) / F - 1, rcond=None)[0]
        div = RadialModel.polynomial(m.centre, _division_coeffs(F, k), max_radius=float(r.max()))
        pred = np.hypot(*(div.project(m.backproject(m.centre + np.column_stack([r, 0 * r]))) - m.centre).T)
        err = np.abs(pred - r)
        K = np.array([[F, 0, m.centre[0]], [0, F, m.centre[1]], [0, 0, 1.0]])
        return Conversion(kind, K, k, float(np.sqrt(np.mean(err**2))), float(err.max()), float(r.max()))
    A = F * base[:, None] * base[:, None] ** (2 * np.arange(1, n_terms + 1))
    k = np.linalg.lstsq(A, r - F * base, rcond=None)[0]
    err = np.abs(F * base + A @ k - r)
    coeffs = np.array([k[0], k[1], 0.0, 0.0, k[2]]) if kind == "opencv" else k
    K = np.array([[F, 0, m.centre[0]], [0, F, m.centre[1]], [0, 0, 1.0]])
    return Conversion(kind, K, coeffs, float(np.sqrt(np.mean(err**2))), float(err.max()), float(r.max()))


def _division_coeffs(F: float, k: np.ndarray) -> np.ndarray:
    """Eq. (1) coefficients of ``f(r) = F (1 + sum k_i (r / F)^(2 i))``."""
    c = np.zeros(2 * k.size + 1)
    c[0] = F
    c[2::2] = F * k / F ** (2 * np.arange(1, k.size + 1))
    return c


def opencv_from_radial(
    model: RadialModel, *, focal: float | None = None, max_angle: float = 80.0
) -> Conversion:
    """Fit OpenCV's ``(k1, k2, p1=0, p2=0, k3)`` to ``model`` (scaled to ``f(0) = focal`` if given).

    Examples
    --------
    >>> m = RadialModel.polynomial((320.0, 240.0), [500.0, 0.0, -2e-4], max_radius=400)
    >>> c = opencv_from_radial(m)
    >>> float(c.K[0, 0]), bool(c.rms < 0.5)
    (500.0, True)
    """
    m, r, th = _forward_samples(model, focal, max_angle)
    return _fit("opencv", m, r, th, 3)


def fisheye_from_radial(
    model: RadialModel, *, focal: float | None = None, max_angle: float = 89.0
) -> Conversion:
    """Fit OpenCV's fisheye (Kannala–Brandt) ``(k1, k2, k3, k4)`` to ``model``."""
    m, r, th = _forward_samples(model, focal, max_angle)
    return _fit("fisheye", m, r, th, 4)


def division_from_radial(
    model: RadialModel, *, n_terms: int = 2, focal: float | None = None, max_angle: float = 179.0
) -> Conversion:
    """Fit the division model ``f(r) = F (1 + sum_i k_i (r/F)^(2i))``, ``i = 1..n_terms`` (also beyond 90 deg)."""
    if not 1 <= n_terms <= 6:
        raise InputError(f"n_terms must be within [1, 6], got {n_terms}")
    m, r, th = _forward_samples(model, focal, max_angle)
    return _fit("division", m, r, th, n_terms)


def _from_samples(centre, F, r, f, kind, degree, theta) -> RadialModel:
    """A RadialModel fitted to samples ``f(r)`` (``r`` increasing from 0), with ``fit_rms`` in pixels."""
    R = float(r.max())
    if kind == "polynomial":
        u = r / R
        mu = np.linalg.lstsq(u[:, None] ** np.arange(degree + 1), f, rcond=None)[0]
        model = RadialModel.polynomial(centre, mu / R ** np.arange(degree + 1), max_radius=R)
    elif kind == "discrete":
        grid = np.arange(0.0, np.floor(R) + 1)
        model = RadialModel.discrete(centre, np.interp(grid, r, f), step=1.0)
    else:
        raise InputError(f"kind must be 'polynomial' or 'discrete', got {kind!r}")
    rays = np.column_stack([np.sin(theta), 0 * theta, np.cos(theta)])
    pred = model.project(rays)[:, 0] - model.centre[0]
    ok = np.isfinite(pred) & (r <= model.max_radius)
    err = np.abs(pred[ok] - r[ok])
    rms = float(np.sqrt(np.mean(err**2))) if err.size else float("inf")
    return RadialModel(
        centre=model.centre,
        coeffs=model.coeffs,
        values=model.values,
        step=model.step,
        max_radius=model.max_radius,
        source=f"fitted to {kind}",
        fit_rms=rms,
    )


def _check_K(K) -> tuple[float, np.ndarray]:
    K = as_matrix(K, "K")
    if abs(K[0, 1]) > 1e-9 * abs(K[0, 0]):
        raise InputError("K has skew; a radially symmetric model needs zero skew")
    F = 0.5 * (K[0, 0] + K[1, 1])
    if not F > 0:
        raise InputError(f"K must have positive focal lengths, got {K[0, 0]}, {K[1, 1]}")
    return F, K[:2, 2].copy()


def _radial_range(max_radius, image_size, centre) -> float:
    if max_radius is None:
        if image_size is None:
            raise InputError("give max_radius or image_size (the radius range to fit over)")
        w, h = image_size
        corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=float)
        max_radius = float(np.hypot(*(corners - centre).T).max())
    if not (np.isfinite(max_radius) and max_radius > 0):
        raise InputError(f"max_radius must be positive, got {max_radius}")
    return float(max_radius)


def _from_forward(K, radius_of_theta, theta_max, max_radius, image_size, kind, degree) -> RadialModel:
    F, c = _check_K(K)
    R = _radial_range(max_radius, image_size, c)
    th = np.linspace(0.0, theta_max, 4000)[1:]
    r = F * radius_of_theta(th)
    inc = np.logical_and.accumulate(np.concatenate([[True], np.diff(r) > 0]))
    keep = inc & (r <= R)
    if keep.sum() < 10:
        raise DegenerateError(
            "the distortion coefficients give no increasing radius range to fit (not a physical lens)",
            code=Reason.IMPLAUSIBLE,
        )
    th, r = th[keep], r[keep]
    f = r / np.tan(th)
    return _from_samples(
        c, F, np.concatenate([[0.0], r]), np.concatenate([[F], f]), kind, degree, np.concatenate([[0.0], th])
    )


def radial_from_opencv(
    K, dist, *, max_radius=None, image_size=None, kind: str = "polynomial", degree: int = 6
) -> RadialModel:
    """RadialModel (eq. 1 of ``degree`` or eq. 2) fitted to OpenCV's ``K`` and ``dist`` (``k1, k2, p1, p2[, k3]``;
    the tangential ``p`` are ignored: the model is radially symmetric), over radii up to ``max_radius`` (default
    the farthest image corner of ``image_size``). ``fit_rms`` is the radius error in pixels.

    Examples
    --------
    >>> m = radial_from_opencv([[500, 0, 320], [0, 500, 240], [0, 0, 1]], [-0.2, 0.05, 0, 0, 0], image_size=(640, 480))
    >>> bool(m.fit_rms < 0.05), round(m.focal)
    (True, 500)
    """
    d = np.zeros(5)
    dv = np.asarray(dist, dtype=np.float64).ravel()
    if dv.size not in (4, 5) or not np.all(np.isfinite(dv)):
        raise InputError(
            f"dist must hold 4 or 5 finite OpenCV coefficients (k1, k2, p1, p2[, k3]), got {dist!r}"
        )
    d[: dv.size] = dv
    k1, k2, k3 = d[0], d[1], d[4]
    rad = lambda th: np.tan(th) * (1 + k1 * np.tan(th) ** 2 + k2 * np.tan(th) ** 4 + k3 * np.tan(th) ** 6)
    return _from_forward(K, rad, np.deg2rad(89.0), max_radius, image_size, kind, degree)


def radial_from_fisheye(
    K, D, *, max_radius=None, image_size=None, kind: str = "polynomial", degree: int = 6
) -> RadialModel:
    """RadialModel fitted to OpenCV's fisheye / Kalibr's Kannala–Brandt ``K`` and ``D = (k1, k2, k3, k4)``."""
    k = np.asarray(D, dtype=np.float64).ravel()
    if k.size != 4 or not np.all(np.isfinite(k)):
        raise InputError(f"D must hold 4 finite Kannala-Brandt coefficients, got {D!r}")
    rad = lambda th: th * (1 + k[0] * th**2 + k[1] * th**4 + k[2] * th**6 + k[3] * th**8)
    return _from_forward(K, rad, np.deg2rad(120.0), max_radius, image_size, kind, degree)


def radial_from_division(centre, focal: float, coeffs, *, max_radius: float) -> RadialModel:
    """The division model as the exact eq. (1) polynomial ``f(r) = F (1 + sum k_i (r/F)^(2i))`` (``fit_rms = 0``)."""
    k = np.asarray(coeffs, dtype=np.float64).ravel()
    if not np.all(np.isfinite(k)) or not (np.isfinite(focal) and focal > 0):
        raise InputError("focal must be positive and coeffs finite")
    m = RadialModel.polynomial(centre, _division_coeffs(float(focal), k), max_radius=max_radius)
    return RadialModel(
        centre=m.centre, coeffs=m.coeffs, max_radius=m.max_radius, source="division model", fit_rms=0.0
    )
