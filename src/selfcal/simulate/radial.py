"""The Tardif–Sturm–Roy simulation protocol (section 6 of the paper): 1000x1000 radially symmetric cameras from
mild barrel distortion through fisheyes to a para-catadioptric camera seeing more than 180 degrees; images of
random 3D line segments (plumblines), Gaussian pixel noise of 0–6 px optionally quantised to pixels; point tracks
under pure translation (each track is a line image); a textured plane seen twice (point matches, and optionally
the two images rendered with ``cv2.remap``).

Camera model: a camera centred at the origin looking down +Z maps a direction at angle ``theta`` from the optical
axis to the image radius ``r = radius(theta)`` around the distortion centre ``(cx, cy)``; the paper's distortion
function is ``f(r) = r / tan(theta(r))`` so that pixel ``x`` back-projects to ``[x - cx, y - cy, f(r)]``.
World points map to camera coordinates ``R X + t``. Pixel coordinates follow OpenCV (the centre of the top-left
pixel is ``(0, 0)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .._validate import as_points, as_rng
from ..errors import InputError
from .luong_faugeras import random_rotation

__all__ = [
    "RADIAL_IMAGE_SIZE",
    "RadialCamera",
    "radial_cameras",
    "radial_camera",
    "LineSample",
    "random_lines",
    "translation_tracks",
    "PlaneSample",
    "plane_two_views",
]

RADIAL_IMAGE_SIZE = (1000, 1000)


@dataclass(frozen=True)
class RadialCamera:
    """A radially symmetric central camera: ``r = radius(theta)`` around ``centre``.

    ``family`` is one of ``"pinhole"`` (``F tan theta``), ``"opencv"`` (``F tan theta (1 + k1 t^2 + k2 t^4)``,
    ``t = tan theta``), ``"equidistant"`` (``F theta``), ``"equisolid"`` (``2 F sin(theta/2)``),
    ``"kannala-brandt"`` (``F theta (1 + k1 theta^2 + ... + k4 theta^8)``), ``"stereographic"``
    (``2 F tan(theta/2)``, also a para-catadioptric camera), ``"unified"`` (``F sin theta / (xi + cos theta)``,
    a hyperbolic catadioptric camera). ``theta_max`` (radians) bounds the field of view.

    Examples
    --------
    >>> cam = radial_camera("para-catadioptric")
    >>> round(cam.principal_circle_radius, 1)
    330.0
    >>> round(float(cam.f(np.array([0.0]))[0]), 6) == cam.focal
    True
    """

    name: str
    family: str
    focal: float
    params: tuple = ()
    centre: tuple = (500.0, 500.0)
    theta_max: float = np.pi / 2
    image_size: tuple = RADIAL_IMAGE_SIZE

    def radius(self, theta: np.ndarray) -> np.ndarray:
        """Image radius (pixels) of directions at angle ``theta`` (radians) from the optical axis."""
        th = np.asarray(theta, dtype=np.float64)
        F, p = self.focal, self.params
        if self.family == "pinhole":
            return F * np.tan(th)
        if self.family == "opencv":
            t2 = np.tan(th) ** 2
            return F * np.tan(th) * (1 + p[0] * t2 + p[1] * t2**2)
        if self.family == "equidistant":
            return F * th
        if self.family == "equisolid":
            return 2 * F * np.sin(th / 2)
        if self.family == "kannala-brandt":
            t2 = th**2
            return F * th * (1 + t2 * (p[0] + t2 * (p[1] + t2 * (p[2] + t2 * p[3]))))
        if self.family == "stereographic":
            return 2 * F * np.tan(th / 2)
        if self.family == "unified":
            return F * np.sin(th) / (p[0] + np.cos(th))
        raise InputError(f"unknown camera family {self.family!r}")

    @property
    def max_radius(self) -> float:
        """Image radius of the field-of-view limit ``theta_max``."""
        return float(self.radius(self.theta_max))

    def theta(self, r: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`radius` on ``[0, theta_max]`` by vectorised bisection (radius is increasing)."""
        r = np.asarray(r, dtype=np.float64)
        grid = np.linspace(0.0, self.theta_max, 4097)
        th = np.interp(r, self.radius(grid), grid)
        for _ in range(3):  # Newton steps polish the table look-up to machine precision
            h = 1e-7
            slope = (self.radius(th + h) - self.radius(th - h)) / (2 * h)
            th = np.clip(th - (self.radius(th) - r) / slope, 0.0, self.theta_max)
        return th

    def f(self, r: np.ndarray) -> np.ndarray:
        """The paper's distortion function ``f(r) = r / tan theta(r)`` (eq. 1/2 ground truth); ``f(0) = r'(0)``."""
        r = np.asarray(r, dtype=np.float64)
        th = self.theta(r)
        safe = r > 1e-9
        out = np.full_like(r, float(self.radius(1e-8)) / 1e-8)
        out[safe] = r[safe] * np.cos(th[safe]) / np.sin(th[safe])
        return out

    @property
    def principal_circle_radius(self) -> float | None:
        """Radius where ``f = 0`` (directions at 90 degrees), or ``None`` if the field of view is below 180."""
        return float(self.radius(np.pi / 2)) if self.theta_max > np.pi / 2 else None

    def project(self, Xc: np.ndarray) -> np.ndarray:
        """Camera-frame points ``(N, 3)`` -> pixels ``(N, 2)``; NaN beyond ``theta_max``."""
        Xc = np.asarray(Xc, dtype=np.float64)
        rho = np.hypot(Xc[:, 0], Xc[:, 1])
        th = np.arctan2(rho, Xc[:, 2])
        r = self.radius(np.minimum(th, self.theta_max))
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(rho[:, None] > 0, Xc[:, :2] / rho[:, None], 0.0)
        x = np.asarray(self.centre) + r[:, None] * u
        x[th > self.theta_max] = np.nan
        return x

    def backproject(self, x: np.ndarray) -> np.ndarray:
        """Pixels ``(N, 2)`` -> unit rays ``(N, 3)`` in the camera frame (NaN beyond ``max_radius``)."""
        d = np.asarray(x, dtype=np.float64) - np.asarray(self.centre)
        r = np.hypot(d[:, 0], d[:, 1])
        th = self.theta(np.minimum(r, self.max_radius))
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(r[:, None] > 0, d / r[:, None], 0.0)
        rays = np.column_stack([np.sin(th)[:, None] * u, np.cos(th)])
        rays[r > self.max_radius] = np.nan
        return rays

    def visible(self, x: np.ndarray) -> np.ndarray:
        """Boolean mask of pixels inside the image and inside the field of view."""
        x = np.asarray(x, dtype=np.float64)
        w, h = self.image_size
        with np.errstate(invalid="ignore"):
            inside = (x[:, 0] >= 0) & (x[:, 0] <= w - 1) & (x[:, 1] >= 0) & (x[:, 1] <= h - 1)
            r = np.hypot(x[:, 0] - self.centre[0], x[:, 1] - self.centre[1])
            return inside & (r <= self.max_radius)


_CAMERAS = (
    # From small to very large distortion; the first, fifth and last stand for the paper's real 8 mm lens,
    # 3.5 mm fisheye and para-catadioptric camera (principal distortion circle near 330 px as in fig. 9).
    RadialCamera("8mm", "opencv", 1100.0, (-0.12, 0.02), (503.0, 497.0), np.deg2rad(40)),
    RadialCamera("barrel-moderate", "opencv", 800.0, (-0.2, 0.03), (497.0, 505.0), np.deg2rad(45)),
    RadialCamera("equisolid-wide", "equisolid", 520.0, (), (505.0, 498.0), np.deg2rad(70)),
    RadialCamera(
        "kb-wide", "kannala-brandt", 450.0, (-0.02, 0.01, -0.005, 0.001), (495.0, 503.0), np.deg2rad(75)
    ),
    RadialCamera("3.5mm-fisheye", "equidistant", 330.0, (), (512.0, 523.0), np.deg2rad(93)),
    RadialCamera("equisolid-fisheye", "equisolid", 360.0, (), (490.0, 510.0), np.deg2rad(95)),
    RadialCamera("stereographic-fisheye", "stereographic", 260.0, (), (508.0, 492.0), np.deg2rad(96)),
    RadialCamera(
        "kb-fisheye", "kannala-brandt", 310.0, (0.02, -0.01, 0.002, 0.0), (501.0, 507.0), np.deg2rad(100)
    ),
    RadialCamera("hyper-catadioptric", "unified", 300.0, (0.8,), (496.0, 502.0), np.deg2rad(110)),
    RadialCamera("para-catadioptric", "stereographic", 165.0, (), (504.0, 496.0), np.deg2rad(115)),
)


def radial_cameras() -> tuple[RadialCamera, ...]:
    """The ten simulated cameras of the protocol, from mild barrel to a para-catadioptric camera > 180 degrees."""
    return _CAMERAS


def radial_camera(name: str) -> RadialCamera:
    """One of :func:`radial_cameras` by name (``"8mm"``, ``"3.5mm-fisheye"``, ``"para-catadioptric"``, ...)."""
    for cam in _CAMERAS:
        if cam.name == name:
            return cam
    raise InputError(f"unknown radial camera {name!r}; known: {', '.join(c.name for c in _CAMERAS)}")


@dataclass(frozen=True)
class LineSample:
    """Line images: ``lines`` (list of ``(n_i, 2)`` observed pixels), ``clean`` (the same without noise),
    ``planes`` (``(L, 3)`` unit normals of the planes through the optical centre containing the 3D lines)."""

    camera: RadialCamera
    lines: list
    clean: list
    planes: np.ndarray
    noise: float
    quantize: bool


def _add_noise(x: np.ndarray, rng: np.random.Generator, noise: float, quantize: bool) -> np.ndarray:
    y = x + rng.normal(scale=noise, size=x.shape) if noise > 0 else x.copy()
    return np.round(y) if quantize else y


def random_lines(
    camera: RadialCamera | str,
    n_lines: int = 11,
    n_points: int = 100,
    *,
    noise: float = 0.0,
    quantize: bool = False,
    min_axis_angle: float = 10.0,
    rng=None,
) -> LineSample:
    """Images of ``n_lines`` random 3D line segments, ``n_points`` points each, all inside the image.

    A segment joins two scene points on the rays of two random visible pixels; its plane through the optical
    centre makes at least ``min_axis_angle`` degrees with the optical axis (so that no line image is radial).
    Points are evenly spaced along the visible part of the image curve. Gaussian noise of ``noise`` px is
    added, then rounded to whole pixels if ``quantize``.

    Examples
    --------
    >>> s = random_lines("3.5mm-fisheye", 5, 50, noise=1.0, quantize=True, rng=1)
    >>> len(s.lines), s.lines[0].shape
    (5, (50, 2))
    """
    cam = radial_camera(camera) if isinstance(camera, str) else camera
    if n_lines < 1 or n_points < 3:
        raise InputError(f"need n_lines >= 1 and n_points >= 3, got {n_lines} and {n_points}")
    if not 0 <= noise <= 50:
        raise InputError(f"noise must be within [0, 50] px, got {noise}")
    rng = as_rng(rng)
    w, h = cam.image_size
    lines, clean, planes = [], [], []
    sin_min = np.sin(np.deg2rad(min_axis_angle))
    while len(lines) < n_lines:
        x = np.column_stack([rng.uniform(0, w - 1, 2), rng.uniform(0, h - 1, 2)])
        if not cam.visible(x).all():
            continue
        d = cam.backproject(x)
        n = np.cross(d[0], d[1])
        if np.linalg.norm(n) < 1e-3:
            continue
        n /= np.linalg.norm(n)
        if abs(n[2]) < sin_min:
            continue
        # The 3D segment between two points at random depths: its image is the curve between x[0] and x[1].
        A, B = d[0] * rng.uniform(1, 3), d[1] * rng.uniform(1, 3)
        s = np.linspace(0.0, 1.0, 20 * n_points)
        pts = cam.project(A[None] + s[:, None] * (B - A)[None])
        ok = cam.visible(pts)
        pts = pts[ok]
        if len(pts) < n_points:
            continue
        # Resample evenly by arc length so points spread along the whole image curve.
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        if arc[-1] < 0.1 * min(w, h):
            continue
        t = np.linspace(0.0, arc[-1], n_points)
        p = np.column_stack([np.interp(t, arc, pts[:, 0]), np.interp(t, arc, pts[:, 1])])
        # Re-project the resampled points exactly onto the curve (linear interpolation is only approximate).
        rays = cam.backproject(p)
        rays -= (rays @ n)[:, None] * n[None]
        p = cam.project(rays)
        if not cam.visible(p).all():
            continue
        noisy = _add_noise(p, rng, noise, quantize)
        lines.append(noisy)
        clean.append(p)
        planes.append(n)
    return LineSample(cam, lines, clean, np.array(planes), float(noise), bool(quantize))


def translation_tracks(
    camera: RadialCamera | str,
    n_points: int = 50,
    n_frames: int = 20,
    *,
    direction=None,
    step: float = 0.1,
    noise: float = 0.0,
    quantize: bool = False,
    rng=None,
) -> np.ndarray:
    """Point tracks ``(V, N, 2)`` of a camera translating along ``direction`` (NaN where unseen).

    Scene points lie 2–6 units from the camera, anywhere in its field of view; frame ``k`` sees ``X - k step d``.
    Each track is the image of collinear 3D points, hence a line image (section 5 of the paper).

    Examples
    --------
    >>> T = translation_tracks("3.5mm-fisheye", 30, 10, rng=0)
    >>> T.shape
    (10, 30, 2)
    """
    cam = radial_camera(camera) if isinstance(camera, str) else camera
    rng = as_rng(rng)
    d = np.array([1.0, 0.3, 0.4]) if direction is None else np.asarray(direction, dtype=np.float64)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise InputError(f"direction must be a non-zero 3-vector, got {direction!r}")
    d = d / np.linalg.norm(d)
    w, h = cam.image_size
    seeds = np.column_stack([rng.uniform(0, w - 1, 4 * n_points), rng.uniform(0, h - 1, 4 * n_points)])
    seeds = seeds[cam.visible(seeds)][:n_points]
    X = cam.backproject(seeds) * rng.uniform(2, 6, len(seeds))[:, None]
    frames = []
    for k in range(n_frames):
        x = cam.project(X - k * step * d)
        x[~cam.visible(x)] = np.nan
        frames.append(_add_noise(x, rng, noise, quantize))
    return np.stack(frames)


@dataclass(frozen=True)
class PlaneSample:
    """A textured plane seen twice: matches ``x1 -> x2`` (``(N, 2)`` each, noise-free unless ``noise``), the
    relative pose (camera 2 sees ``R X + t`` of camera-1 coordinates), the plane ``n . X = dist`` (camera 1),
    and, when rendered, the two uint8 images."""

    camera: RadialCamera
    x1: np.ndarray
    x2: np.ndarray
    R: np.ndarray
    t: np.ndarray
    normal: np.ndarray
    dist: float
    images: tuple | None


def _plane_hits(cam: RadialCamera, x: np.ndarray, R: np.ndarray, t: np.ndarray, n: np.ndarray, dist: float):
    """Camera-1 coordinates of the plane points seen at pixels ``x`` of a camera with pose ``(R, t)``."""
    rays_c = cam.backproject(x)  # in this camera's frame
    origin = -R.T @ t  # this camera's centre in camera-1 coordinates
    rays = rays_c @ R  # R^T ray, row-wise
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = (dist - n @ origin) / (rays @ n)
    X = origin[None] + depth[:, None] * rays
    X[~(depth > 1e-6)] = np.nan
    return X


def _texture(rng: np.random.Generator, size: int = 1024) -> np.ndarray:
    """A seeded multi-scale random texture (uint8) so that optical flow locks on everywhere."""
    tex = np.zeros((size, size), np.float32)
    for scale in (4, 16, 64, 256):
        small = rng.uniform(0, 1, (scale, scale)).astype(np.float32)
        tex += cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC) * (256 / scale) ** 0.3
    tex -= tex.min()
    return (255 * tex / tex.max()).astype(np.uint8)


def plane_two_views(
    camera: RadialCamera | str,
    *,
    rotation_deg: float = 10.0,
    translation: float = 0.3,
    grid_step: int = 10,
    noise: float = 0.0,
    render: bool = False,
    rng=None,
) -> PlaneSample:
    """A textured plane in front of the camera, seen from two poses (section 5 of the paper).

    The plane is ``Z = 2`` tilted by up to 20 degrees in camera 1; camera 2 is rotated by ``rotation_deg`` about
    a random axis and translated by ``translation`` (plane distance 2). Matches are the grid pixels (every
    ``grid_step`` px) of image 1 whose plane point is visible in image 2. With ``render=True`` both images are
    rendered (``cv2.remap`` of a seeded texture, black where the plane is not seen). ``translation=0`` gives a
    pure rotation, which the paper handles as the plane case.

    Examples
    --------
    >>> s = plane_two_views("3.5mm-fisheye", rng=0)
    >>> s.x1.shape == s.x2.shape
    True
    """
    cam = radial_camera(camera) if isinstance(camera, str) else camera
    rng = as_rng(rng)
    n = random_rotation(rng, (0, 20)) @ np.array([0.0, 0.0, 1.0])
    dist = 2.0
    R = random_rotation(rng, rotation_deg)
    t = rng.normal(size=3)
    t = translation * t / np.linalg.norm(t)
    w, h = cam.image_size
    gx, gy = np.meshgrid(np.arange(0, w, grid_step, dtype=float), np.arange(0, h, grid_step, dtype=float))
    x1 = np.column_stack([gx.ravel(), gy.ravel()])
    x1 = x1[cam.visible(x1)]
    X = _plane_hits(cam, x1, np.eye(3), np.zeros(3), n, dist)
    ok = np.all(np.isfinite(X), axis=1)
    x1, X = x1[ok], X[ok]
    Xc2 = X @ R.T + t
    x2 = cam.project(Xc2)
    ok = cam.visible(x2)
    x1, x2 = x1[ok], x2[ok]
    x1 = _add_noise(x1, rng, noise, False)
    x2 = _add_noise(x2, rng, noise, False)
    images = None
    if render:
        tex = _texture(rng)
        # Plane coordinates: an orthonormal basis (e1, e2) of the plane, 1 texture pixel = 2 mm.
        e1 = np.cross(n, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        base = dist * n
        px = np.column_stack(
            [a.ravel() for a in np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))]
        )
        images = []
        for Rk, tk in ((np.eye(3), np.zeros(3)), (R, t)):
            Xk = _plane_hits(cam, px, Rk, tk, n, dist)
            u = (Xk - base) @ e1 * 500 + tex.shape[1] / 2
            v = (Xk - base) @ e2 * 500 + tex.shape[0] / 2
            u = np.where(np.isfinite(u), u, -1e4).astype(np.float32).reshape(h, w)
            v = np.where(np.isfinite(v), v, -1e4).astype(np.float32).reshape(h, w)
            img = cv2.remap(tex, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
            img[(u < -1e3) | ~cam.visible(px).reshape(h, w)] = 0
            images.append(img)
        images = tuple(images)
    return PlaneSample(cam, as_points(x1, "x1"), as_points(x2, "x2"), R, t, n, dist, images)
