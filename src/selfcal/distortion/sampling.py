"""The distortion part of the outputs: a ``selfcal.distortion.RadialModel`` sampled over the image (for
``calibration.json`` and the report, ``selfcal.io`` and ``selfcal.report`` both read it from here, so that the
file and the page show the same model) and the OpenCV model that holds it best, fitted by
``selfcal.distortion.opencv_from_radial`` / ``fisheye_from_radial`` with ``f(0) = fx`` (near the centre the
camera is the pinhole ``K``).

The radial model (Tardif–Sturm–Roy 2006, eq. 1–2) back-projects a pixel ``x`` at distance ``r`` from the centre
``c`` to the ray ``[x - c, f(r)]``; OpenCV's models distort about the principal point of ``camera_matrix``, so they
hold it exactly only where ``c`` is that principal point (``opencv.yaml`` records ``c``).
"""

from __future__ import annotations

import numpy as np

from ..errors import DegenerateError, InputError
from ..reasons import Reason
from .convert import Conversion, fisheye_from_radial, opencv_from_radial
from .model import RadialModel

__all__ = ["OPENCV_NAMES", "radial_model", "sample_radial", "model_from_samples", "best_opencv"]

_SAMPLES = 129
#: ``Conversion.kind`` -> the ``distortion_model`` name OpenCV's calibration files use.
OPENCV_NAMES = {"opencv": "plumb_bob", "fisheye": "fisheye"}


def radial_model(model) -> RadialModel:
    """``model`` itself if it is a ``RadialModel``; ``InputError`` naming what it is otherwise."""
    if not isinstance(model, RadialModel):
        raise InputError(f"distortion must be a selfcal.distortion.RadialModel, got {type(model).__name__}")
    return model


def sample_radial(model, image_size, n: int = _SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """``(radii, f(radii))``: ``n`` radii from 0 to the farthest image corner, or to the model's ``max_radius``
    (the radii its data covered) if that is smaller.

    Examples
    --------
    >>> m = RadialModel.polynomial((50.0, 40.0), [500.0, 0.0, -1e-3], max_radius=200)
    >>> r, f = sample_radial(m, (100, 80))
    >>> float(r[-1]) == float(np.hypot(50, 40)), float(f[0])
    (True, 500.0)
    """
    m = radial_model(model)
    w, h = image_size
    corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])
    r_max = min(float(np.max(np.hypot(*(corners - m.centre).T))), m.max_radius)
    radii = np.linspace(0.0, r_max, n)
    values = np.asarray(m.f(radii), dtype=np.float64)
    if not np.all(np.isfinite(values)):
        raise InputError("the distortion function f(r) is not finite over the image")
    return radii, values


def model_from_samples(centre, radii, values) -> RadialModel:
    """The discrete model (eq. 2, one value per pixel of radius) through samples ``f(radii)``, radii increasing
    from 0 (how ``calibration.json``'s ``radii`` / ``f`` read back when its ``native`` form is absent)."""
    grid = np.arange(0.0, np.floor(radii[-1]) + 1.0)
    return RadialModel.discrete(centre, np.interp(grid, radii, values), step=1.0)


def best_opencv(model, fx: float) -> Conversion:
    """The better of OpenCV's polynomial (``kind="opencv"``: ``k1, k2, p1 = p2 = 0, k3``) and fisheye
    (``kind="fisheye"``: ``k1..k4``) fits of ``model`` scaled to ``f(0) = fx``; the polynomial on a tie (within 10%
    or 1e-3 px), as more tools read it.

    Raises ``DegenerateError`` when neither fits (the model covers almost no angle below 90 degrees).

    Examples
    --------
    >>> m = RadialModel.polynomial((320.0, 240.0), [500.0, 0.0, -2e-4], max_radius=400)
    >>> c = best_opencv(m, 800.0)
    >>> c.kind, float(c.K[0, 0])
    ('opencv', 800.0)
    """
    m = radial_model(model)
    fits, why = [], []
    for fit in (opencv_from_radial, fisheye_from_radial):
        try:
            fits.append(fit(m, focal=float(fx)))
        except DegenerateError as exc:
            why.append(str(exc))
    if not fits:
        raise DegenerateError(
            f"no OpenCV distortion model holds this lens: {'; '.join(why)}", code=Reason.LENS_DISTORTION
        )
    if len(fits) == 2 and fits[0].rms > 1.1 * fits[1].rms + 1e-3:
        return fits[1]
    return fits[0]
