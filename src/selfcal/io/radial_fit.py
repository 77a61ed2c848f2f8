"""The distortion part of the outputs: a radially symmetric model (``selfcal.distortion.RadialModel`` or anything
with ``.center`` and a vectorised ``.f(r)``) sampled into ``RadialSamples``, and its best fit by the models other
tools load: OpenCV's polynomial ``plumb_bob`` (k1, k2, p1 = p2 = 0, k3) and OpenCV's fisheye (Kannala–Brandt
k1..k4).

The radial model (Tardif–Sturm–Roy 2006, eq. 1–2) back-projects a pixel ``x`` at distance ``r`` from the centre
``c`` to the ray ``[x - c, f(r)]``; ``f`` is known up to scale. The writers fix the scale so that ``f(0) = fx``
(near the centre the camera is the pinhole ``K``), so the undistorted normalised radius is ``ru = r / f(r)`` and
the view angle ``theta = atan2(r, f(r))``. The OpenCV models map those to the distorted pixel radius:

- plumb_bob: ``r = fx ru (1 + k1 ru^2 + k2 ru^4 + k3 ru^6)``,
- fisheye:   ``r = fx theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)``,

both linear in the coefficients, so each fit is one linear least-squares solve with pixel residuals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["RadialSamples", "OpenCVFit", "sample_radial", "fit_opencv"]

_SAMPLES = 129


@dataclass(frozen=True)
class RadialSamples:
    """A radial distortion function sampled at radii ``0 .. r_max`` (pixels), usable wherever a model is.

    Attributes
    ----------
    center : ndarray (2,)
        Distortion centre, pixels (OpenCV convention).
    radii, values : ndarray (S,)
        ``f(radii)``, in the scale of the source model.
    kind : str
        ``"discrete"``, ``"polynomial"`` or the name of the source class.
    coefficients : tuple of float
        The polynomial's coefficients when the source had them, else empty.
    """

    center: np.ndarray
    radii: np.ndarray
    values: np.ndarray
    kind: str = "discrete"
    coefficients: tuple = field(default_factory=tuple)

    def f(self, r) -> np.ndarray:
        """``f(r)`` by linear interpolation between the samples (constant beyond the last one)."""
        return np.interp(np.asarray(r, dtype=np.float64), self.radii, self.values)


@dataclass(frozen=True)
class OpenCVFit:
    """Best fit of an OpenCV distortion model to a radial function.

    ``model`` is ``"plumb_bob"`` (``coefficients`` = k1, k2, p1, p2, k3 with p = 0) or ``"fisheye"``
    (k1..k4); ``n_radial`` is the number of non-zero radial terms used; ``rms_px`` / ``max_px`` the pixel
    residuals of the fit over the image's radii.
    """

    model: str
    coefficients: tuple
    n_radial: int
    rms_px: float
    max_px: float


def _coefficients(model) -> tuple:
    for name in ("coefficients", "coeffs"):
        c = getattr(model, name, None)
        if c is not None:
            return tuple(float(v) for v in np.asarray(c, dtype=np.float64).ravel())
    return ()


def sample_radial(model, image_size) -> RadialSamples:
    """Sample ``model.f`` from the centre to the farthest image corner (or the model's ``max_radius`` if smaller).

    Parameters
    ----------
    model : RadialModel, RadialSamples or dict
        Anything with ``center`` (2,) and ``f(r)``, or a dict ``{"center", "radii", "f"}`` as in calibration.json.
    image_size : (width, height)

    Examples
    --------
    >>> import numpy as np
    >>> s = RadialSamples(np.array([50.0, 40.0]), np.array([0.0, 100.0]), np.array([500.0, 450.0]))
    >>> r = sample_radial(s, (100, 80))
    >>> float(r.radii[-1]) == float(np.hypot(50, 40)), round(float(r.values[0]), 1)
    (True, 500.0)
    """
    if isinstance(model, RadialSamples):
        src = model
    elif isinstance(model, dict):
        try:
            src = RadialSamples(
                np.asarray(model["center"], dtype=np.float64),
                np.asarray(model["radii"], dtype=np.float64),
                np.asarray(model["f"], dtype=np.float64),
                str(model.get("model", "discrete")),
                tuple(model.get("coefficients") or ()),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"distortion must have center, radii and f: {exc}") from None
    else:
        src = model
    try:
        c = np.asarray(src.center, dtype=np.float64).ravel()
    except (AttributeError, TypeError, ValueError):
        raise InputError(f"distortion model {type(model).__name__} has no numeric .center") from None
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise InputError(f"distortion centre must be 2 finite numbers, got {c}")
    w, h = image_size
    corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])
    r_max = float(np.max(np.hypot(*(corners - c).T)))
    trusted = getattr(src, "max_radius", None)  # a RadialModel is valid only over the radii its data covered
    if isinstance(trusted, (int, float)) and np.isfinite(trusted) and 0 < trusted < r_max:
        r_max = float(trusted)
    radii = np.linspace(0.0, r_max, _SAMPLES)
    try:
        values = np.asarray(src.f(radii), dtype=np.float64).reshape(radii.shape)
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputError(f"distortion model {type(model).__name__} has no usable f(r): {exc}") from None
    if not np.all(np.isfinite(values)):
        raise InputError("the distortion function f(r) is not finite over the image")
    if values[0] <= 0:
        raise InputError(f"the distortion function must be positive at the centre, got f(0) = {values[0]}")
    kind = getattr(src, "kind", None) or getattr(src, "model", None)
    kind = kind if isinstance(kind, str) else type(src).__name__
    return RadialSamples(c, radii, values, kind, _coefficients(src))


def _lstsq_fit(basis: np.ndarray, target: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    k, *_ = np.linalg.lstsq(basis[:, :n], target, rcond=None)
    return k, basis[:, :n] @ k - target


def fit_opencv(samples: RadialSamples, fx: float, *, tolerance_px: float = 0.01) -> dict[str, OpenCVFit]:
    """Fit OpenCV's models to ``samples`` (scaled so that ``f(0) = fx``); the fewest radial terms that fit.

    For each model, the smallest number of radial terms whose pixel RMS is within ``max(tolerance_px,
    1.1 x best)`` is kept. ``plumb_bob`` is absent when ``f`` reaches 0 (a field of view of 180 degrees or more,
    which a polynomial in ``ru`` cannot represent).

    Returns
    -------
    dict
        ``{"plumb_bob": OpenCVFit, "fisheye": OpenCVFit}`` (plumb_bob possibly absent) and ``"best"``: the one with
        the lower RMS (plumb_bob on a tie: within 10% or a tenth of the tolerance).

    Examples
    --------
    >>> import numpy as np
    >>> r = np.linspace(0, 400, 50)
    >>> s = RadialSamples(np.zeros(2), r, 500.0 * np.ones_like(r))   # a pinhole
    >>> fit = fit_opencv(s, 500.0)
    >>> fit["best"].model, fit["best"].n_radial, fit["best"].rms_px < 1e-9
    ('plumb_bob', 1, True)
    """
    r = samples.radii
    g = samples.values * (fx / samples.values[0])
    theta = np.arctan2(r, g)
    fits = {}
    variants = {"fisheye": (theta, 4)}
    if np.all(g > 0):
        variants["plumb_bob"] = (r / g, 3)
    for name, (u, n_max) in variants.items():
        basis = fx * u[:, None] * u[:, None] ** (2 * np.arange(1, n_max + 1))
        target = r - fx * u
        trials = [_lstsq_fit(basis, target, n) for n in range(1, n_max + 1)]
        rms = [float(np.sqrt(np.mean(e**2))) for _, e in trials]
        n = next(i for i in range(n_max) if rms[i] <= max(tolerance_px, 1.1 * min(rms)))
        k = np.zeros(n_max)
        k[: n + 1] = trials[n][0]
        coeffs = (k[0], k[1], 0.0, 0.0, k[2]) if name == "plumb_bob" else tuple(k)
        fits[name] = OpenCVFit(
            name, tuple(float(v) for v in coeffs), n + 1, rms[n], float(np.abs(trials[n][1]).max())
        )
    best = fits["fisheye"]
    if "plumb_bob" in fits and fits["plumb_bob"].rms_px <= 1.1 * best.rms_px + 0.1 * tolerance_px:
        best = fits["plumb_bob"]
    fits["best"] = best
    return fits
