"""The lenses images are rendered through, and the ray geometry of a camera with a lens.

Owns :class:`Lens` (a radially symmetric lens: ``radius(theta)`` and its inverse), :class:`PolynomialLens`
(OpenCV's ``k1, k2, k3``), :class:`FisheyeLens` (Kannala–Brandt, equidistant when all ``k`` are zero),
:class:`CallableLens` (any radial function), and the two directions of the camera's ray projection: pixels to
camera-frame rays (``_pixel_rays``) and rays to pixels (``_project_rays``), through a :class:`Lens`, through
any camera model with ``backproject``/``project`` (e.g. ``selfcal.distortion.RadialModel``) or a pinhole.

Conventions: the camera-frame direction at angle ``theta`` from the optical axis and azimuth ``phi`` lands at
the normalised radius ``r = lens.radius(theta)``: ``x = K [r cos(phi), r sin(phi), 1]^T``; pixel centres at
integer coordinates (OpenCV).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..camera import Intrinsics
from ..errors import InputError

__all__ = ["Lens", "PolynomialLens", "FisheyeLens", "CallableLens"]


class Lens:
    """A radially symmetric lens: ``radius(theta)`` (normalised image radius of a ray at ``theta`` radians from
    the optical axis, strictly increasing on ``[0, max_angle]``) and ``max_angle`` (radians; may exceed pi/2).

    Subclasses define ``radius`` and ``max_angle``; :meth:`angle` inverts ``radius`` numerically.
    """

    max_angle: float

    def radius(self, theta: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def angle(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`radius`: ``(theta, valid)`` for normalised radii ``r``; ``valid`` is False beyond
        ``radius(max_angle)`` (no ray reaches there) and ``theta`` is 0 there.

        A dense table gives the start, two Newton steps make it exact to about 1e-12 rad.
        """
        r = np.asarray(r, dtype=np.float64)
        grid = np.linspace(0.0, self.max_angle, 4097)
        table = self.radius(grid)
        valid = r <= table[-1]
        theta = np.interp(r, table, grid)
        h = 1e-7
        for _ in range(2):
            slope = (self.radius(theta + h) - self.radius(theta - h)) / (2 * h)
            theta = np.clip(theta - (self.radius(theta) - r) / slope, 0.0, self.max_angle)
        return np.where(valid, theta, 0.0), valid

    def _check_monotonic(self, name: str) -> None:
        grid = np.linspace(0.0, self.max_angle, 4097)
        r = self.radius(grid)
        if not np.all(np.isfinite(r)) or np.any(np.diff(r) <= 0) or r[0] != 0:
            raise InputError(
                f"{name}: radius(theta) must be finite, 0 at theta=0 and strictly increasing up to max_angle"
            )


def _monotonic_limit(radius, upper: float) -> float:
    """Largest angle below ``upper`` up to which ``radius`` keeps increasing (a barrel polynomial folds back)."""
    grid = np.linspace(0.0, upper, 20001)
    r = radius(grid)
    bad = np.flatnonzero(~(np.diff(r) > 0) | ~np.isfinite(r[1:]))
    return float(grid[bad[0]]) if bad.size else upper


@dataclass(frozen=True)
class PolynomialLens(Lens):
    """OpenCV's radial polynomial: ``r = r_u (1 + k1 r_u^2 + k2 r_u^4 + k3 r_u^6)``, ``r_u = tan(theta)``
    (``cv2.projectPoints`` with ``distCoeffs = (k1, k2, 0, 0, k3)``).

    ``max_angle`` is where the polynomial stops increasing (strong barrel folds back), at most 89 degrees.
    """

    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    max_angle: float = field(init=False)

    def __post_init__(self):
        for name in ("k1", "k2", "k3"):
            if not np.isfinite(getattr(self, name)):
                raise InputError(f"PolynomialLens.{name} must be finite")
        object.__setattr__(self, "max_angle", _monotonic_limit(self.radius, np.deg2rad(89.0)))
        if self.max_angle < np.deg2rad(5.0):
            raise InputError(
                f"PolynomialLens(k1={self.k1}, k2={self.k2}, k3={self.k3}) folds back below 5 degrees"
            )

    def radius(self, theta):
        ru = np.tan(np.asarray(theta, dtype=np.float64))
        r2 = ru * ru
        return ru * (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)))


@dataclass(frozen=True)
class FisheyeLens(Lens):
    """Kannala–Brandt fisheye (OpenCV ``cv2.fisheye``): ``r = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 +
    k4 theta^8)``; all ``k = 0`` is the equidistant lens ``r = theta``. ``fov_deg`` is the full field of view
    (180 by default, up to 300), i.e. ``max_angle = fov_deg / 2``.
    """

    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    fov_deg: float = 180.0
    max_angle: float = field(init=False)

    def __post_init__(self):
        if not (0 < self.fov_deg <= 300):
            raise InputError(f"FisheyeLens.fov_deg must lie in (0, 300], got {self.fov_deg}")
        object.__setattr__(self, "max_angle", float(np.deg2rad(self.fov_deg) / 2))
        self._check_monotonic("FisheyeLens")

    def radius(self, theta):
        th = np.asarray(theta, dtype=np.float64)
        t2 = th * th
        return th * (1.0 + t2 * (self.k1 + t2 * (self.k2 + t2 * (self.k3 + t2 * self.k4))))


@dataclass(frozen=True)
class CallableLens(Lens):
    """Any radial lens: ``func(theta) -> r`` (vectorised over a float64 array, strictly increasing on
    ``[0, max_angle]``, ``func(0) = 0``), ``max_angle`` in radians.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import CallableLens
    >>> stereographic = CallableLens(lambda th: 2 * np.tan(th / 2), max_angle=np.deg2rad(110))
    >>> float(stereographic.angle(np.array([2 * np.tan(0.5)]))[0][0])  # doctest: +ELLIPSIS
    1.0...
    """

    func: object = None
    max_angle: float = np.pi / 2

    def __post_init__(self):
        if not callable(self.func):
            raise InputError("CallableLens.func must be a callable theta -> r")
        if not (0 < self.max_angle <= np.pi):
            raise InputError(f"CallableLens.max_angle must lie in (0, pi], got {self.max_angle}")
        self._check_monotonic("CallableLens")

    def radius(self, theta):
        return np.asarray(self.func(np.asarray(theta, dtype=np.float64)), dtype=np.float64)


def _check_lens(lens):
    if lens is None or isinstance(lens, Lens):
        return lens
    if callable(getattr(lens, "backproject", None)) and callable(getattr(lens, "project", None)):
        return lens
    raise InputError(
        f"distortion must be None, a Lens (PolynomialLens, FisheyeLens, CallableLens) or a camera model with "
        f"backproject(x) -> rays and project(rays) -> x (e.g. selfcal.distortion.RadialModel), got "
        f"{type(lens).__name__}"
    )


def _pixel_rays(K: Intrinsics, lens, pix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame rays ``(M, 3)`` (not unit for the pinhole) of pixels ``(M, 2)`` and which pixels see."""
    if lens is not None and not isinstance(lens, Lens):
        # A camera model (e.g. RadialModel): a pixel sees when its ray projects back to where it came from.
        rays = np.asarray(lens.backproject(pix), dtype=np.float64)
        with np.errstate(invalid="ignore"):
            back = np.asarray(lens.project(rays), dtype=np.float64)
            sees = np.all(np.abs(back - pix) < 1e-3, axis=1)
        return rays, sees
    my = (pix[:, 1] - K.cy) / K.fy
    m = np.column_stack([(pix[:, 0] - K.cx - K.skew * my) / K.fx, my])
    if lens is None:
        return np.hstack([m, np.ones((len(m), 1))]), np.ones(len(m), dtype=bool)
    r = np.hypot(m[:, 0], m[:, 1])
    theta, valid = lens.angle(r)
    scale = np.divide(np.sin(theta), r, out=np.ones_like(r), where=r > 0)
    return np.column_stack([m[:, 0] * scale, m[:, 1] * scale, np.cos(theta)]), valid


def _project_rays(K: Intrinsics, lens, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``(N, 2)`` of camera-frame directions ``(N, 3)`` and which of them the camera images."""
    rho = np.hypot(d[:, 0], d[:, 1])
    theta = np.arctan2(rho, d[:, 2])
    if lens is None:
        valid = d[:, 2] > 1e-9
        m = d[:, :2] / np.where(valid, d[:, 2], 1.0)[:, None]
    elif isinstance(lens, Lens):
        valid = theta <= lens.max_angle
        r = lens.radius(np.minimum(theta, lens.max_angle))
        m = d[:, :2] * np.divide(r, rho, out=np.zeros_like(r), where=rho > 0)[:, None]
    else:
        x = np.asarray(lens.project(d), dtype=np.float64)
        return np.nan_to_num(x), np.all(np.isfinite(x), axis=1)
    x = np.column_stack([m, np.ones(len(m))]) @ K.K.T
    return x[:, :2], valid
