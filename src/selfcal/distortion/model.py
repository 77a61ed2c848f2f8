"""``RadialModel``: the general radially symmetric camera of Tardif–Sturm–Roy (section 3) — a distortion centre
``(cx, cy)`` and a distortion function ``f(r)``, the focal length as a function of the distance ``r`` to the
centre, so that pixel ``x`` back-projects to the ray ``[x - cx, y - cy, f(r)]``. ``f`` is a polynomial (eq. 1) or
a table of samples (eq. 2) interpolated linearly. Back-projection (forward and backward cones), projection,
the principal distortion circle, and rectification into a (possibly rotated) virtual pinhole (section 3).
The conversions to and from OpenCV's models are in :mod:`.convert` (which builds on this module).

Pixel coordinates follow OpenCV (the centre of the top-left pixel is ``(0, 0)``). ``f`` is known up to a global
scale (the focal length, section 4.3): angles of rays are only metric once :meth:`RadialModel.with_focal` set it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from .._validate import as_matrix, as_points
from ..errors import InputError
from ..records import Verdict

__all__ = ["RadialModel"]


def _as_vector(v, name: str, min_len: int = 1) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64).ravel()
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric: {exc}") from None
    if a.size < min_len:
        raise InputError(f"{name} needs at least {min_len} values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite values")
    return a


@dataclass(frozen=True, eq=False)
class RadialModel:
    """A radially symmetric central camera: distortion centre and distortion function ``f(r)`` (pixels).

    Exactly one representation is set: ``coeffs`` (``lambda_0 .. lambda_d`` of eq. 1, ``f(r) = sum lambda_i
    r^i``) or ``values`` (eq. 2: ``f`` at radii ``0, step, 2 step, ...``, linear in between). ``max_radius`` is
    the largest radius the function is trusted at (the data's extent after calibration).

    A calibration's result (:func:`~.plumbline.plumbline`, :func:`~.from_motion.from_tracks`,
    :func:`~.from_motion.from_plane`) is a ``RadialModel`` carrying the result core beside the model:

    - ``covariance`` (``(2, 2)`` px^2, of the centre, or ``None`` where the centre was not estimated) with
      ``parameter_names`` (``("cx", "cy")``), ``stddev`` (dict, ``{}`` without a covariance) and
      ``determinacy`` (name -> :class:`selfcal.determinacy.Determinacy`);
    - ``rms``: pixels, the RMS over all line points of their first-order (Sampson) image distance to the curve
      their line's best plane of rays projects to (``None`` for a model given by hand);
    - ``verdict`` (:class:`selfcal.records.Verdict`: ``GOOD``, or ``WEAK`` when the centre is weakly determined;
      ``None`` for a model given by hand) and ``warnings`` (tuple of :class:`selfcal.reasons.Note`);
    - extras: ``line_residuals`` (per line, the angles in radians between its rays and their best plane through
      the optical centre), ``cost`` (their sum of squares, the geometric cost of section 4.2), ``cost_history``,
      ``centre_path`` (``(k, 2)``, the centre at each step) and ``source`` (how the model was obtained, in
      words); conversions set ``fit_rms`` (pixels).

    Examples
    --------
    >>> m = RadialModel.polynomial((500.0, 500.0), [300.0, 0.0, -1.0 / 1200], max_radius=600)
    >>> round(m.principal_circle_radius, 3)
    600.0
    >>> m.backproject([[500.0, 500.0]]).round(3).tolist()
    [[0.0, 0.0, 1.0]]
    >>> x = [[700.0, 520.0]]
    >>> np.allclose(m.project(m.backproject(x)), x)
    True

    A model refuses what it cannot represent: OpenCV's polynomial model needs a forward cone to fit.

    >>> from selfcal.distortion import opencv_from_radial
    >>> opencv_from_radial(m, max_angle=0.01)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the model covers fewer than 10 samples below 0.01 degrees: nothing to fit
    """

    centre: np.ndarray
    coeffs: np.ndarray | None = None
    values: np.ndarray | None = None
    step: float = 1.0
    max_radius: float | None = None
    line_residuals: tuple = ()
    cost: float | None = None
    cost_history: tuple = ()
    centre_path: np.ndarray | None = None
    source: str = "given"
    fit_rms: float | None = None
    covariance: np.ndarray | None = None
    parameter_names: tuple[str, ...] = ()
    stddev: dict = field(default_factory=dict)
    determinacy: dict = field(default_factory=dict)
    rms: float | None = None
    verdict: Verdict | None = None
    warnings: tuple = ()
    _table: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        c = _as_vector(self.centre, "centre")
        if c.size != 2:
            raise InputError(f"centre must have 2 coordinates, got {c.size}")
        object.__setattr__(self, "centre", c)
        if (self.coeffs is None) == (self.values is None):
            raise InputError("give exactly one of coeffs (eq. 1 polynomial) or values (eq. 2 samples)")
        if self.coeffs is not None:
            object.__setattr__(self, "coeffs", _as_vector(self.coeffs, "coeffs"))
            if self.max_radius is None:
                raise InputError(
                    "a polynomial RadialModel needs max_radius (the radius range it is valid on)"
                )
        else:
            v = _as_vector(self.values, "values", min_len=2)
            object.__setattr__(self, "values", v)
            if not (np.isfinite(self.step) and self.step > 0):
                raise InputError(f"step must be positive, got {self.step}")
            object.__setattr__(self, "max_radius", float(self.step * (v.size - 1)))
        if not (np.isfinite(self.max_radius) and self.max_radius > 0):
            raise InputError(f"max_radius must be positive, got {self.max_radius}")
        object.__setattr__(self, "max_radius", float(self.max_radius))
        if not self.focal > 0:
            raise InputError(
                f"f(0) must be positive (the focal length at the distortion centre), got {self.focal}"
            )

    # ------------------------------------------------------------------ constructors
    @classmethod
    def polynomial(cls, centre, coeffs, *, max_radius: float, **kw) -> RadialModel:
        """Eq. (1): ``f(r) = sum_i coeffs[i] r^i`` (pixels), valid for ``r <= max_radius``."""
        return cls(centre=centre, coeffs=coeffs, max_radius=max_radius, **kw)

    @classmethod
    def discrete(cls, centre, values, *, step: float = 1.0, **kw) -> RadialModel:
        """Eq. (2): ``f(k step) = values[k]``, linear interpolation in between."""
        return cls(centre=centre, values=values, step=step, **kw)

    # ------------------------------------------------------------------ the function
    @property
    def kind(self) -> str:
        """``"polynomial"`` (eq. 1) or ``"discrete"`` (eq. 2)."""
        return "polynomial" if self.coeffs is not None else "discrete"

    def f(self, r) -> np.ndarray:
        """The distortion function at radii ``r`` (any shape, pixels); linear extrapolation past the table."""
        r = np.asarray(r, dtype=np.float64)
        if self.coeffs is not None:
            return np.polynomial.polynomial.polyval(r, self.coeffs)
        v, s = self.values, self.step
        i = np.clip(np.floor(r / s).astype(np.int64), 0, v.size - 2)
        w = r / s - i
        return (1 - w) * v[i] + w * v[i + 1]

    def df(self, r) -> np.ndarray:
        """``f'(r)`` at radii ``r`` (pixels per pixel): the polynomial's derivative, or the slope of the table's
        segment (that of the last segment past the table)."""
        r = np.asarray(r, dtype=np.float64)
        if self.coeffs is not None:
            return np.polynomial.polynomial.polyval(r, np.polynomial.polynomial.polyder(self.coeffs))
        v, s = self.values, self.step
        i = np.clip(np.floor(r / s).astype(np.int64), 0, v.size - 2)
        return (v[i + 1] - v[i]) / s

    @property
    def focal(self) -> float:
        """``f(0)``: the focal length at the distortion centre (in the model's scale)."""
        return float(self.f(0.0))

    def with_focal(self, focal: float) -> RadialModel:
        """The same camera with ``f`` scaled so that ``f(0) = focal`` (fixes the scale of section 4.3)."""
        if not (np.isfinite(focal) and focal > 0):
            raise InputError(f"focal must be positive, got {focal}")
        k = float(focal) / self.focal
        if self.coeffs is not None:
            return replace(self, coeffs=self.coeffs * k, _table={})
        return replace(self, values=self.values * k, _table={})

    def samples(self, step: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``(radii, f(radii))`` on ``[0, max_radius]`` every ``step`` px (for plots and files)."""
        r = np.arange(0.0, self.max_radius + 1e-9, step)
        return r, self.f(r)

    def to_dict(self) -> dict:
        """Plain-JSON description: kind, centre, and coefficients or samples."""
        d = {"kind": self.kind, "centre": self.centre.tolist(), "max_radius": self.max_radius}
        if self.coeffs is not None:
            d["coeffs"] = self.coeffs.tolist()
        else:
            d.update(step=self.step, values=self.values.tolist())
        return d

    @property
    def principal_circle_radius(self) -> float | None:
        """The radius of the principal distortion circle (``f = 0``, scene points on the principal plane), or
        ``None`` if ``f`` keeps its sign on ``[0, max_radius]`` (a field of view below 180 degrees)."""
        r, fr = self.samples(min(1.0, self.max_radius / 64))
        s = np.sign(fr) != np.sign(fr[0])
        if not s.any():
            return None
        k = int(np.argmax(s))
        lo, hi = r[k - 1], r[k]
        for _ in range(60):  # bisection to machine precision inside the sign change
            mid = 0.5 * (lo + hi)
            if np.sign(self.f(mid)) == np.sign(fr[0]):
                lo = mid
            else:
                hi = mid
        return float(0.5 * (lo + hi))

    # ------------------------------------------------------------------ geometry
    def _offsets(self, x, name="x") -> tuple[np.ndarray, np.ndarray]:
        d = as_points(x, name) - self.centre
        return d, np.hypot(d[:, 0], d[:, 1])

    def backproject(self, x) -> np.ndarray:
        """Pixels ``(N, 2)`` -> unit rays ``(N, 3)`` along ``[x - cx, y - cy, f(r)]``.

        Beyond the principal distortion circle ``f < 0`` and the ray points backwards (``z < 0``).
        """
        d, r = self._offsets(x)
        q = np.column_stack([d, self.f(r)])  # never zero: f(0) > 0 is checked on construction
        return q / np.linalg.norm(q, axis=1)[:, None]

    def _inverse_table(self) -> tuple[np.ndarray, np.ndarray]:
        """``(theta, r)`` on the increasing part of ``theta(r) = atan2(r, f(r))``, for projection."""
        if "theta" not in self._table:
            r = np.linspace(0.0, self.max_radius, 4097)
            th = np.arctan2(r, self.f(r))
            inc = np.diff(th) > 0
            n = inc.size if inc.all() else int(np.argmin(inc))
            self._table["theta"], self._table["r"] = th[: n + 1], r[: n + 1]
        return self._table["theta"], self._table["r"]

    def project(self, rays) -> np.ndarray:
        """Rays or camera-frame points ``(N, 3)`` -> pixels ``(N, 2)``.

        Rows whose angle to the optical axis is outside what ``[0, max_radius]`` covers are NaN (unseen, as in
        ``selfcal.simulate``).
        """
        q = as_points(rays, "rays", dim=3)
        rho = np.hypot(q[:, 0], q[:, 1])
        th = np.arctan2(rho, q[:, 2])
        tab_th, tab_r = self._inverse_table()
        r = np.interp(th, tab_th, tab_r)
        theta = lambda rr: np.arctan2(rr, self.f(rr))
        for _ in range(2):  # Newton polish of the table look-up
            slope = (theta(r + 1e-4) - theta(r - 1e-4)) / 2e-4
            r = np.clip(r - (theta(r) - th) / np.where(slope > 0, slope, np.inf), 0.0, self.max_radius)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(rho[:, None] > 0, q[:, :2] / rho[:, None], 0.0)
        x = self.centre + r[:, None] * u
        x[(th > tab_th[-1] + 1e-12) | (rho + np.abs(q[:, 2]) == 0)] = np.nan
        return x

    # ------------------------------------------------------------------ rectification
    def _virtual(self, focal, rotation, principal_point):
        g = self.focal if focal is None else float(focal)
        if not (np.isfinite(g) and g > 0):
            raise InputError(f"focal must be positive, got {focal}")
        R = np.eye(3) if rotation is None else as_matrix(rotation, "rotation")
        if rotation is not None and not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
            raise InputError("rotation must be a 3x3 rotation matrix")
        pp = self.centre if principal_point is None else _as_vector(principal_point, "principal_point")
        return g, R, pp

    def rectify_points(
        self, x, focal: float | None = None, *, rotation=None, principal_point=None
    ) -> np.ndarray:
        """Pixels ``(N, 2)`` -> their images in a virtual pinhole camera (section 3).

        The pinhole has focal ``focal`` (default ``f(0)``, the scale of the original image at its centre),
        principal point ``principal_point`` (default the distortion centre) and orientation ``rotation`` (3x3,
        maps the true camera's frame to the virtual one: for cameras beyond 180 degrees, turn it towards the
        part to rectify). Rows whose rays point behind the virtual camera are NaN.

        Examples
        --------
        >>> m = RadialModel.polynomial((500.0, 500.0), [400.0, 0.0, -1e-4], max_radius=700)
        >>> m.rectify_points([[500.0, 500.0], [600.0, 500.0]]).round(2).tolist()
        [[500.0, 500.0], [600.25, 500.0]]
        """
        g, R, pp = self._virtual(focal, rotation, principal_point)
        q = self.backproject(x) @ R.T
        with np.errstate(invalid="ignore", divide="ignore"):
            out = pp + g * q[:, :2] / q[:, 2:3]
        out[q[:, 2] <= 1e-12] = np.nan
        return out

    def rectification_maps(
        self,
        size: tuple[int, int],
        focal: float | None = None,
        *,
        rotation=None,
        fov: float | None = None,
        principal_point=None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(map_x, map_y)`` float32 ``(h, w)`` for ``cv2.remap`` producing the rectified image of ``size`` (w, h).

        ``fov`` (degrees, horizontal) sets the virtual focal to ``(w / 2) / tan(fov / 2)`` instead of ``focal``;
        ``principal_point`` defaults to the output's centre when ``fov`` or ``rotation`` is given, else to the
        distortion centre (so that the maps agree with :meth:`rectify_points`). Pixels with no source are -1.
        """
        w, h = (int(v) for v in size)
        if w < 1 or h < 1:
            raise InputError(f"size must be positive (w, h), got {size}")
        if fov is not None:
            if focal is not None:
                raise InputError("give focal or fov, not both")
            if not 0 < fov < 180:
                raise InputError(f"fov must be within (0, 180) degrees, got {fov}")
            focal = (w / 2) / np.tan(np.deg2rad(fov) / 2)
        if principal_point is None and (fov is not None or rotation is not None):
            principal_point = ((w - 1) / 2, (h - 1) / 2)
        g, R, pp = self._virtual(focal, rotation, principal_point)
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        rays = np.column_stack([u.ravel() - pp[0], v.ravel() - pp[1], np.full(u.size, g)]) @ R
        x = self.project(rays)
        x[~np.isfinite(x)] = -1.0
        return x[:, 0].reshape(h, w).astype(np.float32), x[:, 1].reshape(h, w).astype(np.float32)

    def rectify_image(self, image, size=None, focal=None, *, rotation=None, fov=None, principal_point=None):
        """The rectified image (``cv2.remap``, bilinear, black outside); ``size`` defaults to the input's."""
        img = np.asarray(image)
        if img.ndim not in (2, 3) or img.size == 0:
            raise InputError(f"image must be a 2D or 3D array, got shape {img.shape}")
        size = (img.shape[1], img.shape[0]) if size is None else size
        mx, my = self.rectification_maps(
            size, focal, rotation=rotation, fov=fov, principal_point=principal_point
        )
        return cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
