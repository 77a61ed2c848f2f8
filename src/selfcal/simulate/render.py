"""Rendered images of a textured non-planar scene, so the whole image pipeline (features, matching, two-view
geometry, self-calibration) is demoed and tested without downloaded data.

Owns: the procedural scene (:func:`make_scene`: a closed room of textured walls with boxes and a slanted panel
in it), the lenses images are rendered through (:class:`PolynomialLens`: OpenCV's ``k1, k2, k3``;
:class:`FisheyeLens`: Kannala–Brandt, equidistant when all ``k`` are zero; :class:`CallableLens`: any radial
function; or any model with ``backproject``, e.g. ``selfcal.distortion.RadialModel``), the inverse-mapping
renderer (:func:`render_view`, :func:`project_points`) and the sequence makers with their ground truth
(:func:`moving_sequence`, :func:`rotating_sequence`, :func:`fisheye_sequence`, and the degenerate
:func:`translation_sequence` and :func:`plane_sequence`, all through :func:`render_sequence`).

Conventions
-----------
- A camera maps a world point ``X`` to ``x ~ K (R X + t)`` (Luong–Faugeras eq. 2, ``A = K`` of eq. 3). Its
  centre is ``C = -R^T t``.
- With a lens, the camera-frame direction at angle ``theta`` from the optical axis and azimuth ``phi`` lands
  at the normalised radius ``r = lens.radius(theta)``: ``x = K [r cos(phi), r sin(phi), 1]^T``.
- Pixel centres are at integer coordinates (OpenCV); ``image_size`` is ``(width, height)``.
- World frame: y points down (as in a camera held upright), eye level is y = 0, the floor is at y = +1.6 m.

Rendering is by inverse mapping: each output pixel is back-projected to its ray, intersected with every
textured rectangle (nearest positive depth wins), and the texture is looked up bilinearly with
``cv2.remap``; the geometry is float64 and exact, so ground-truth projections of 3D points (``observations``)
agree with the image content to interpolation accuracy.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import cv2
import numpy as np

from .._validate import as_matrix, as_points, as_rng
from ..camera import Intrinsics
from ..errors import DegenerateError, InputError
from .luong_faugeras import MultiViewScene, fundamental_from_motion

__all__ = [
    "RENDER_IMAGE_SIZE",
    "Lens",
    "PolynomialLens",
    "FisheyeLens",
    "CallableLens",
    "TexturedScene",
    "make_scene",
    "look_at",
    "render_view",
    "project_points",
    "RenderedSequence",
    "render_sequence",
    "moving_sequence",
    "rotating_sequence",
    "fisheye_sequence",
    "translation_sequence",
    "plane_sequence",
]

RENDER_IMAGE_SIZE = (640, 480)
_MAX_SIDE = 8192
_FLOOR_Y = 1.6
_CEILING_Y = -2.4
_ROOM_HALF = 6.0
# Where the boxes stand; the moving and translating cameras look at it.
_CONTENT = np.array([1.0, 0.5, 2.5])


# --------------------------------------------------------------------------------------------------- lenses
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


# ---------------------------------------------------------------------------------------------------- scene
@dataclass(frozen=True, eq=False)
class TexturedScene:
    """Textured rectangles: rectangle ``p`` spans ``origins[p] + a axes_u[p] + b axes_v[p]`` for
    ``0 <= a <= sizes[p, 0]``, ``0 <= b <= sizes[p, 1]`` (metres, unit orthogonal axes). Its texture occupies
    the atlas from column/row ``offsets[p]``, ``texels_per_metre[p]`` texels a metre; rectangles are two-sided.
    ``enclosure``, when set, says that rectangles 0-5 are the faces of that axis-aligned box, in the order
    +z, -z, -x, +x, +y, -y (a room the camera stands in). ``one_sided`` marks faces of closed solids (their
    normal ``u x v`` points outwards), which are skipped when seen from behind.
    """

    origins: np.ndarray  # (P, 3)
    axes_u: np.ndarray  # (P, 3)
    axes_v: np.ndarray  # (P, 3)
    sizes: np.ndarray  # (P, 2)
    offsets: np.ndarray  # (P, 2)
    texels_per_metre: np.ndarray  # (P,)
    atlas: np.ndarray  # (H, W) uint8
    names: tuple[str, ...]
    enclosure: np.ndarray | None = None  # (2, 3) lower and upper corner when planes 0-5 form a box
    one_sided: np.ndarray | None = None  # (P,) bool: seen only from the side its normal u x v points to

    @functools.cached_property
    def normals(self) -> np.ndarray:
        return np.cross(self.axes_u, self.axes_v)

    @functools.cached_property
    def _spheres(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bounding spheres ``(centres, radii)``: one per rectangle (about its centre, through its corners),
        then one per group of rectangles, and each rectangle's group row in them (its own row when alone).
        Rectangles named ``"<group> <part>"`` (e.g. ``"box0 face2"``) form a group."""
        P = self.n_planes
        eu = self.axes_u * self.sizes[:, :1]
        ev = self.axes_v * self.sizes[:, 1:]
        corners = self.origins[:, None] + np.stack([np.zeros((P, 3)), eu, ev, eu + ev], axis=1)  # (P, 4, 3)
        centres = list(corners.mean(axis=1))
        radii = list(np.linalg.norm(corners - corners.mean(axis=1, keepdims=True), axis=2).max(axis=1))
        keys = [n.split(" ")[0] for n in self.names]
        groups = np.arange(P)
        for key in dict.fromkeys(keys):
            members = [p for p in range(P) if keys[p] == key]
            if len(members) > 1:
                pts = corners[members].reshape(-1, 3)
                groups[members] = len(centres)
                centres.append(pts.mean(axis=0))
                radii.append(np.linalg.norm(pts - pts.mean(axis=0), axis=1).max())
        return np.array(centres), np.array(radii) * (1 + 1e-9) + 1e-9, groups

    @property
    def n_planes(self) -> int:
        return len(self.origins)

    def intersect(self, C: np.ndarray, d: np.ndarray, *, max_depth=None):
        """Nearest hits of the rays ``C + lam d`` from one centre ``C`` ``(3,)`` along ``d`` ``(M, 3)``.

        Returns ``(lam, plane, a, b)``: depth along ``d`` (inf for a miss), rectangle index (-1 for a miss)
        and the in-plane coordinates (metres). ``max_depth`` (``(M,)``) only keeps hits nearer than it.

        When the scene has an ``enclosure`` (its first six rectangles are the faces of an axis-aligned box)
        and ``C`` is inside it, the exit face comes from the slab test; the other rectangles are only tested
        for the rays inside the bounding cone (seen from ``C``) of their group (a box's faces are one group).
        """
        d = np.asarray(d, dtype=np.float64)
        return self._intersect(
            np.asarray(C, dtype=np.float64).reshape(3), np.ascontiguousarray(d.T), max_depth
        )

    def _intersect(self, C, dT, max_depth=None):
        """:meth:`intersect` on rays stored as ``(3, M)`` (row-wise numpy is several times faster here)."""
        M = dT.shape[1]
        best = np.full(M, np.inf) if max_depth is None else np.array(max_depth, dtype=np.float64)
        plane = np.full(M, -1)
        a_best = np.zeros(M)
        b_best = np.zeros(M)
        first = 0
        if self.enclosure is not None and np.all((C > self.enclosure[0]) & (C < self.enclosure[1])):
            first = 6
            lo, hi = self.enclosure
            lam = np.full(M, np.inf)
            face = np.full(M, -1)
            # Face order of the enclosure: +z, -z, -x, +x, +y (floor), -y (ceiling).
            for k, (pos, neg) in ((2, (0, 1)), (0, (3, 2)), (1, (4, 5))):
                up = dT[k] > 0
                with np.errstate(divide="ignore", invalid="ignore"):
                    lam_k = (np.where(up, hi[k], lo[k]) - C[k]) / dT[k]
                nearer = (lam_k > 0) & (lam_k < lam)  # d_k = 0 gives -inf, inf or NaN: never nearer
                lam = np.where(nearer, lam_k, lam)
                face = np.where(nearer, np.where(up, pos, neg), face)
            hit = (face >= 0) & (lam < best)
            face = np.where(hit, face, 0)
            lam = np.where(hit, lam, 0.0)
            rel = [C[k] + lam * dT[k] - self.origins[face, k] for k in range(3)]
            best = np.where(hit, lam, best)
            plane = np.where(hit, face, -1)  # a_best, b_best of misses are 0
            a_best = sum(rel[k] * self.axes_u[face, k] for k in range(3))
            b_best = sum(rel[k] * self.axes_v[face, k] for k in range(3))
        if first == self.n_planes:
            return np.where(plane >= 0, best, np.inf), plane, a_best, b_best
        normals = self.normals
        planes = np.arange(first, self.n_planes)
        if self.one_sided is not None:
            # A one-sided face seen from behind is a far side of a closed solid: never the nearest hit.
            facing = np.einsum("ij,ij->i", C - self.origins[planes], normals[planes]) > 0
            planes = planes[facing | ~self.one_sided[planes]]
        d_norm = np.sqrt(dT[0] * dT[0] + dT[1] * dT[1] + dT[2] * dT[2])
        centres, radii, groups = self._spheres
        for g in dict.fromkeys(groups[planes]):
            cand = _in_cone(C, centres[g], radii[g], dT, d_norm)
            if cand.size == 0:
                continue
            # The group's candidate rays are gathered once; its faces update them with masks, not indices.
            dp = dT[:, cand]
            lam_c, plane_c, a_c, b_c = best[cand], plane[cand], a_best[cand], b_best[cand]
            for p in planes[groups[planes] == g]:
                with np.errstate(divide="ignore", invalid="ignore"):
                    lam = ((self.origins[p] - C) @ normals[p]) / _dot3(normals[p], dp)
                    rel = (C - self.origins[p])[:, None] + lam * dp
                    a = _dot3(self.axes_u[p], rel)
                    b = _dot3(self.axes_v[p], rel)
                    ok = (lam > 1e-9) & (lam < lam_c) & (a >= 0) & (a <= self.sizes[p, 0])
                    ok &= (b >= 0) & (b <= self.sizes[p, 1])
                lam_c = np.where(ok, lam, lam_c)
                plane_c = np.where(ok, p, plane_c)
                a_c = np.where(ok, a, a_c)
                b_c = np.where(ok, b, b_c)
            best[cand], plane[cand], a_best[cand], b_best[cand] = lam_c, plane_c, a_c, b_c
        return np.where(plane >= 0, best, np.inf), plane, a_best, b_best


def _dot3(v, A):
    """``v @ A`` for a 3-vector and a ``(3, M)`` array, written out: BLAS is slow on such thin products."""
    return v[0] * A[0] + v[1] * A[1] + v[2] * A[2]


def _in_cone(C, centre, radius, dT, d_norm):
    """Indices of the rays whose direction lies in the cone from ``C`` around the sphere (all of them when
    ``C`` is inside it): ``cos(ray, centre) >= cos(cone)``, i.e. ``(c . d) / |c| >= cos(cone) |d|``."""
    to_centre = centre - C
    dist = np.linalg.norm(to_centre)
    if dist <= radius:
        return np.arange(dT.shape[1])
    cos_cone = np.sqrt(1.0 - (radius / dist) ** 2)
    return np.flatnonzero(_dot3(to_centre / dist, dT) >= cos_cone * d_norm)


def _texture(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """High-contrast, multi-scale, non-repetitive texture: smooth noise at three scales under a few thousand
    antialiased shapes of log-uniform size and random grey, band-limited so bilinear lookup does not alias."""
    base = np.zeros((h, w), np.float32)
    for cell, amp in ((48, 1.0), (12, 0.6), (3, 0.3)):
        small = rng.standard_normal((h // cell + 2, w // cell + 2)).astype(np.float32)
        base += amp * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    img = np.clip(128 + 45 * base, 0, 255).astype(np.uint8)
    n_shapes = max(4, int(h * w / 500))
    kinds = rng.integers(0, 3, n_shapes)
    centres = rng.uniform([0, 0], [w, h], size=(n_shapes, 2))
    sizes = np.exp(rng.uniform(np.log(1.5), np.log(28.0), n_shapes))
    greys = rng.integers(0, 256, n_shapes)
    angles = rng.uniform(0, 2 * np.pi, n_shapes)
    jitter = rng.uniform(-0.4, 0.4, (n_shapes, 4))
    aspect = rng.uniform(0.3, 1.0, n_shapes)
    for k in range(n_shapes):
        c = centres[k]
        s = sizes[k]
        colour = int(greys[k])
        if kinds[k] == 0:  # ellipse
            cv2.ellipse(
                img,
                (int(c[0]), int(c[1])),
                (max(1, int(s)), max(1, int(s * aspect[k]))),
                float(np.rad2deg(angles[k])),
                0,
                360,
                colour,
                -1,
                cv2.LINE_AA,
            )
        else:  # an irregular triangle or quadrilateral: corners for SIFT
            n_vert = 3 if kinds[k] == 1 else 4
            phis = angles[k] + np.arange(n_vert) * 2 * np.pi / n_vert + jitter[k, :n_vert]
            radii = s * np.where(np.arange(n_vert) % 2 == 0, 1.0, aspect[k])
            pts = c + np.column_stack([radii * np.cos(phis), radii * np.sin(phis)])
            cv2.fillPoly(img, [np.round(pts * 16).astype(np.int32)], colour, cv2.LINE_AA, shift=4)
    return cv2.GaussianBlur(img, (0, 0), 0.7)


def _box_faces(centre_xz, size, yaw):
    """The four sides and the top of a box standing on the floor: ``(origin, u, v)`` with full-length edges."""
    sx, sy, sz = size
    c, s = np.cos(yaw), np.sin(yaw)
    ex = np.array([c, 0.0, s]) * sx
    ez = np.array([-s, 0.0, c]) * sz
    up = np.array([0.0, -sy, 0.0])
    base = np.array([centre_xz[0], _FLOOR_Y, centre_xz[1]]) - ex / 2 - ez / 2
    corners = [base, base + ex, base + ex + ez, base + ez]
    # Sides run from corner i+1 back to corner i so that every normal u x v points outwards.
    faces = [(corners[(i + 1) % 4] + up, corners[i] - corners[(i + 1) % 4], -up) for i in range(4)]
    faces.append((base + up, ex, ez))
    return faces


def _room_quads(rng):
    H, F, C = _ROOM_HALF, _FLOOR_Y, _CEILING_Y
    hgt = F - C
    quads = [
        ("wall +z", [-H, C, H], [2 * H, 0, 0], [0, hgt, 0]),
        ("wall -z", [H, C, -H], [-2 * H, 0, 0], [0, hgt, 0]),
        ("wall -x", [-H, C, -H], [0, 0, 2 * H], [0, hgt, 0]),
        ("wall +x", [H, C, H], [0, 0, -2 * H], [0, hgt, 0]),
        ("floor", [-H, F, -H], [2 * H, 0, 0], [0, 0, 2 * H]),
        ("ceiling", [-H, C, -H], [2 * H, 0, 0], [0, 0, 2 * H]),
    ]
    # Boxes of different heights and depths around the content point (a staircase-like cluster, a pillar),
    # jittered by the seed: no single plane dominates any view.
    layout = [
        ((-0.6, 0.3), (1.2, 1.6, 1.0)),
        ((0.8, -0.5), (1.0, 0.8, 1.2)),
        ((1.4, 1.1), (0.9, 2.2, 0.9)),
        ((-2.4, 2.0), (1.0, 1.2, 1.0)),
        ((2.8, 2.4), (1.2, 1.0, 0.8)),
        ((-1.6, -1.2), (0.6, 0.6, 0.6)),
        ((3.2, -0.6), (0.5, 3.2, 0.5)),
    ]
    for k, ((dx, dz), size) in enumerate(layout):
        centre = _CONTENT[[0, 2]] + np.array([dx, dz]) + rng.uniform(-0.15, 0.15, 2)
        size = np.array(size) * rng.uniform(0.85, 1.15, 3)
        for j, (o, u, v) in enumerate(_box_faces(centre, size, rng.uniform(-0.6, 0.6))):
            quads.append((f"box{k} face{j}", o, u, v))
    # A panel leaning against the +z wall.
    tilt = np.deg2rad(rng.uniform(20, 35))
    length = 2.6
    foot = np.array([_CONTENT[0] - 3.0, F, H - length * np.sin(tilt)])
    quads.append(
        (
            "panel",
            foot + [0, -length * np.cos(tilt), length * np.sin(tilt)],
            [2.0, 0, 0],
            [0, length * np.cos(tilt), -length * np.sin(tilt)],
        )
    )
    return quads


def _pack(shapes, width=4096, pad=4):
    """Shelf packing of texture tiles ``(h, w)`` into an atlas; returns offsets ``(P, 2)`` (col, row) and size."""
    order = sorted(range(len(shapes)), key=lambda i: -shapes[i][0])
    offsets = np.zeros((len(shapes), 2))
    x = y = shelf = 0
    for i in order:
        h, w = shapes[i]
        if x + w + 2 * pad > width:
            x, y, shelf = 0, y + shelf, 0
        offsets[i] = (x + pad, y + pad)
        x += w + 2 * pad
        shelf = max(shelf, h + 2 * pad)
    return offsets, (y + shelf, width)


@functools.lru_cache(maxsize=4)
def _build_scene(seed: int, texels_per_metre: float, kind: str) -> TexturedScene:
    rng = np.random.default_rng(seed)
    # The plane: one 16 x 10 m wall at the room's +z wall, nothing around it (the rest of the view is black).
    quads = (
        _room_quads(rng)
        if kind == "room"
        else [("wall plane", [-8.0, -5.0, _ROOM_HALF], [16, 0, 0], [0, 10, 0])]
    )
    origins, us, vs, sizes, shapes, density = [], [], [], [], [], []
    for name, o, u, v in quads:
        u, v = np.asarray(u, float), np.asarray(v, float)
        su, sv = np.linalg.norm(u), np.linalg.norm(v)
        origins.append(np.asarray(o, float))
        us.append(u / su)
        vs.append(v / sv)
        sizes.append((su, sv))
        # Objects are seen from closer than the walls: finer texture keeps their features as dense.
        density.append(texels_per_metre * (1.0 if name.startswith(("wall", "floor", "ceiling")) else 2.0))
        shapes.append((int(np.ceil(sv * density[-1])), int(np.ceil(su * density[-1]))))
    offsets, (H, W) = _pack(shapes)
    atlas = np.zeros((H, W), np.uint8)
    pad = 4
    for (h, w), (ox, oy) in zip(shapes, offsets.astype(int), strict=True):
        tile = cv2.copyMakeBorder(_texture(rng, h, w), pad, pad, pad, pad, cv2.BORDER_REFLECT)
        atlas[oy - pad : oy + h + pad, ox - pad : ox + w + pad] = tile
    arrays = [np.array(a) for a in (origins, us, vs, sizes)] + [offsets, atlas, np.array(density)]
    for a in arrays:
        a.flags.writeable = False  # the scene is cached and shared
    room = np.array([[-_ROOM_HALF, _CEILING_Y, -_ROOM_HALF], [_ROOM_HALF, _FLOOR_Y, _ROOM_HALF]])
    names = tuple(q[0] for q in quads)
    one_sided = np.array([n.startswith("box") for n in names])
    for a in (room, one_sided):
        a.flags.writeable = False
    return TexturedScene(
        *arrays[:5], arrays[6], arrays[5], names, room if kind == "room" else None, one_sided
    )


def make_scene(rng=None, *, kind: str = "room", texels_per_metre: float = 100.0) -> TexturedScene:
    """A closed 12 x 12 x 4 m room (walls, floor, ceiling) with seven boxes of different sizes (one a pillar)
    and a slanted panel in it, every surface with its own seeded texture; or (``kind="plane"``) a single
    16 x 10 m textured wall, the degenerate planar scene.

    ``texels_per_metre`` sets the texture resolution of the walls, floor and ceiling (100: a texel is 1-2
    pixels at 4 m with f = 600 px); the boxes and the panel, seen from closer, get twice as many.
    The scene of a given seed is built once and cached (its arrays are read-only).

    Examples
    --------
    >>> from selfcal.simulate import make_scene
    >>> scene = make_scene(0)
    >>> scene.n_planes, scene.atlas.dtype.name
    (42, 'uint8')
    """
    rng = as_rng(rng)
    if kind not in ("room", "plane"):
        raise InputError(f"kind must be 'room' or 'plane', got {kind!r}")
    if not (10.0 <= texels_per_metre <= 400.0):
        raise InputError(f"texels_per_metre must lie in [10, 400], got {texels_per_metre}")
    return _build_scene(int(rng.integers(2**62)), float(texels_per_metre), kind)


# ------------------------------------------------------------------------------------------------ rendering
def _as_intrinsics(K) -> Intrinsics:
    return K if isinstance(K, Intrinsics) else Intrinsics.from_K(as_matrix(K, "K"))


def _as_pose(R, t) -> tuple[np.ndarray, np.ndarray]:
    R = as_matrix(R, "R")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError("R must be a rotation matrix (orthonormal, determinant +1)")
    t = np.asarray(t, dtype=np.float64)
    if t.shape not in ((3,), (3, 1)) or not np.all(np.isfinite(t)):
        raise InputError(f"t must be a finite 3-vector, got shape {t.shape}")
    return R, t.reshape(3)


def _as_size(image_size) -> tuple[int, int]:
    try:
        w, h = (int(s) for s in image_size)
    except (TypeError, ValueError):
        raise InputError(f"image_size must be (width, height), got {image_size!r}") from None
    if not (8 <= w <= _MAX_SIDE and 8 <= h <= _MAX_SIDE) or (w, h) != tuple(image_size):
        raise InputError(f"image_size must be two integers in [8, {_MAX_SIDE}], got {image_size!r}")
    return w, h


def look_at(C, target, *, roll_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` of an upright camera at ``C`` looking at ``target`` (world y down), rolled by ``roll_deg``
    about its optical axis; ``x ~ K (R X + t)`` with ``t = -R C``."""
    C = np.asarray(C, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - C
    if np.linalg.norm(z) == 0 or abs(z[1]) >= 0.999 * np.linalg.norm(z):
        raise InputError("look_at: the target must differ from C and not lie straight above or below it")
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(np.deg2rad(roll_deg)), np.sin(np.deg2rad(roll_deg))
    R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.vstack([x, y, z])
    return R, -R @ C


def render_view(
    scene: TexturedScene,
    K,
    R,
    t,
    image_size=RENDER_IMAGE_SIZE,
    distortion=None,
    *,
    supersample: int = 1,
    image_noise: float = 0.0,
    rng=None,
) -> np.ndarray:
    """Render the scene seen by the camera ``x ~ K (R X + t)``, optionally through a radial lens.

    Parameters
    ----------
    scene : TexturedScene
    K : Intrinsics or (3, 3) array
    R : (3, 3) rotation, t : (3,) translation (world to camera)
    image_size : (width, height), default (640, 480)
    distortion : None (pinhole), a :class:`Lens`, or a model with ``backproject(x (M, 2)) -> rays (M, 3)``
        (then ``K`` is unused for the rays: the model carries its own centre and focal function).
    supersample : int, default 1
        Render ``s x s`` rays per pixel and average them (``cv2.INTER_AREA``): less aliasing where the texture
        is minified (fisheye periphery, strong zoom-out).
    image_noise : float, default 0
        Standard deviation of Gaussian grey-level noise added (drawn from ``rng``).

    Returns
    -------
    (height, width) uint8 grey image; pixels that see no surface or lie outside the lens's image circle are 0.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal import Intrinsics
    >>> from selfcal.simulate import make_scene, render_view
    >>> img = render_view(make_scene(0), Intrinsics(500, 500, 319.5, 239.5), np.eye(3), np.zeros(3))
    >>> img.shape, img.dtype.name
    ((480, 640), 'uint8')
    """
    if not isinstance(scene, TexturedScene):
        raise InputError(f"scene must be a TexturedScene (see make_scene), got {type(scene).__name__}")
    K = _as_intrinsics(K)
    R, t = _as_pose(R, t)
    w, h = _as_size(image_size)
    lens = _check_lens(distortion)
    if int(supersample) != supersample or not 1 <= supersample <= 4:
        raise InputError(f"supersample must be an integer in [1, 4], got {supersample}")
    if not (np.isfinite(image_noise) and image_noise >= 0):
        raise InputError(f"image_noise must be a non-negative number, got {image_noise}")
    s = int(supersample)
    try:
        rays, sees = _camera_rays(K, lens, w, h, s)
    except TypeError:  # an unhashable camera model: no caching
        rays, sees = _camera_rays.__wrapped__(K, lens, w, h, s)
    _, plane, a, b = scene._intersect(-R.T @ t, np.stack([_dot3(R[:, k], rays) for k in range(3)]))
    plane[~sees] = -1
    tpm = np.append(scene.texels_per_metre, 0.0)[plane]
    # Misses read far outside the atlas, where BORDER_CONSTANT gives black.
    off_x = np.append(scene.offsets[:, 0] - 0.5, -1e5)[plane]
    off_y = np.append(scene.offsets[:, 1] - 0.5, -1e5)[plane]
    map_x = (off_x + a * tpm).astype(np.float32).reshape(h * s, w * s)
    map_y = (off_y + b * tpm).astype(np.float32).reshape(h * s, w * s)
    img = cv2.remap(
        scene.atlas, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    )
    if s > 1:
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    if image_noise > 0:
        noisy = img + as_rng(rng).normal(scale=image_noise, size=img.shape)
        img = np.clip(np.round(noisy), 0, 255).astype(np.uint8)
    return img


@functools.lru_cache(maxsize=2)  # 7-30 MB an entry
def _camera_rays(K: Intrinsics, lens, w: int, h: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame rays ``(3, M)`` of the ``s x s`` sub-pixel samples of every pixel (row-major) and which
    pixels see, cached per camera:
    a sequence with constant intrinsics back-projects its pixels once."""
    # Pixel i covers [i - 0.5, i + 0.5], split into s samples.
    us = (np.arange(w * s) + 0.5) / s - 0.5
    vs = (np.arange(h * s) + 0.5) / s - 0.5
    pix = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)
    rays, sees = _pixel_rays(K, lens, pix)
    rays = np.ascontiguousarray(rays.T)  # (3, M): the layout the intersection runs fastest on
    rays.flags.writeable = False
    sees.flags.writeable = False
    return rays, sees


def project_points(X, K, R, t, image_size=RENDER_IMAGE_SIZE, distortion=None, *, scene=None) -> np.ndarray:
    """Pixels ``(N, 2)`` of world points ``X`` ``(N, 3)`` in the camera ``x ~ K (R X + t)`` through the lens,
    NaN where a point is outside the image (or the lens's field of view) or, when ``scene`` is given,
    hidden behind another surface.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal import Intrinsics
    >>> from selfcal.simulate import project_points
    >>> project_points([[0.0, 0.0, 5.0]], Intrinsics(500, 500, 320, 240), np.eye(3), np.zeros(3))
    array([[320., 240.]])
    """
    X = as_points(X, "X", dim=3)
    K = _as_intrinsics(K)
    R, t = _as_pose(R, t)
    w, h = _as_size(image_size)
    lens = _check_lens(distortion)
    d = X @ R.T + t
    x, ok = _project_rays(K, lens, d)
    ok &= (x[:, 0] >= -0.5) & (x[:, 0] <= w - 0.5) & (x[:, 1] >= -0.5) & (x[:, 1] <= h - 0.5)
    if scene is not None and ok.any():
        C = -R.T @ t
        idx = np.flatnonzero(ok)
        # Occluded when any surface is hit strictly before the point along the segment C -> X.
        _, plane, _, _ = scene.intersect(C, X[idx] - C, max_depth=np.full(idx.size, 1.0 - 1e-7))
        ok[idx[plane >= 0]] = False
    x[~ok] = np.nan
    return x


# ------------------------------------------------------------------------------------------------ sequences
@dataclass(frozen=True, eq=False)
class RenderedSequence(MultiViewScene):
    """Rendered views with their ground truth; a :class:`~selfcal.simulate.MultiViewScene` (``observations``
    ``(V, N, 2)`` of ``points`` ``(N, 3)``, NaN where a point is unseen or occluded; ``pair``,
    ``relative_motion``) plus:

    ``images`` (V uint8 ``(h, w)``), ``intrinsics`` (one :class:`Intrinsics` per frame; ``K`` is the first
    frame's), ``lens`` (None for a pinhole), ``kind`` (``"moving"``, ``"rotating"``, ``"fisheye"``,
    ``"translation"``) and the ``scene``. The camera of view ``v`` maps ``X`` to
    ``x ~ K_v (R_v X + t_v)`` (through the lens when there is one).
    """

    images: tuple = ()
    intrinsics: tuple = ()
    lens: object = None
    kind: str = ""
    scene: object = None

    def fundamental(self, i: int, j: int) -> np.ndarray:
        """True ``F`` with ``x_j^T F x_i = 0`` (of the undistorted pinhole images when there is a lens).

        Raises ``DegenerateError`` when the camera centres coincide (no epipolar geometry).
        """
        R, t = self.relative_motion(i, j)
        if np.linalg.norm(t) < 1e-12:
            raise DegenerateError(f"views {i} and {j} share their centre (pure rotation): F is undefined")
        return fundamental_from_motion(self.intrinsics[i], self.intrinsics[j], R, t)

    def surface_points(self, i: int, x) -> np.ndarray:
        """World points ``(N, 3)`` seen at pixels ``x`` ``(N, 2)`` of view ``i`` (NaN where a pixel sees
        nothing): the exact depth of any feature, e.g. a detected keypoint."""
        x = as_points(x, "x")
        R, t = self.rotations[i], self.translations[i]
        rays, sees = _pixel_rays(self.intrinsics[i], self.lens, x)
        C = -R.T @ t
        lam, plane, _, _ = self.scene.intersect(C, rays @ R)
        X = C + lam[:, None] * (rays @ R)
        X[~sees | (plane < 0)] = np.nan
        return X

    def transfer(self, i: int, j: int, x) -> np.ndarray:
        """Where pixels ``x`` ``(N, 2)`` of view ``i`` appear in view ``j`` (ground truth through the scene's
        depth), NaN where the surface point is hidden or outside view ``j``."""
        X = self.surface_points(i, x)
        out = np.full((len(X), 2), np.nan)
        ok = np.all(np.isfinite(X), axis=1)
        if ok.any():
            R, t = self.rotations[j], self.translations[j]
            out[ok] = project_points(
                X[ok], self.intrinsics[j], R, t, self.image_size, self.lens, scene=self.scene
            )
        return out

    def homography(self, i: int, j: int) -> np.ndarray:
        """True ``H`` with ``x_j ~ H x_i`` for a camera rotating about its centre: ``K_j R K_i^-1``, unit
        Frobenius norm. Raises ``DegenerateError`` when the centres differ (no homography relates the views)."""
        R, t = self.relative_motion(i, j)
        if np.linalg.norm(t) > 1e-12:
            raise DegenerateError(f"views {i} and {j} have different centres: no homography relates them")
        H = self.intrinsics[j].K @ R @ self.intrinsics[i].K_inv
        return H / np.linalg.norm(H)


def render_sequence(
    scene: TexturedScene,
    intrinsics,
    rotations,
    translations,
    image_size=RENDER_IMAGE_SIZE,
    distortion=None,
    *,
    rng=None,
    n_points: int = 400,
    noise: float = 0.0,
    image_noise: float = 0.0,
    supersample: int = 1,
    kind: str = "custom",
) -> RenderedSequence:
    """Render views of ``scene`` for the given cameras and sample ground-truth points on the visible surfaces.

    ``intrinsics`` is one :class:`Intrinsics` (or 3x3 K) for every view, or a list, one per view;
    ``rotations`` ``(V, 3, 3)``, ``translations`` ``(V, 3)``. Ground-truth points are hits of random pixels'
    rays (equally many from each view), kept when seen unoccluded in at least two views (at most
    ``n_points``); ``noise`` is Gaussian pixel noise on their observations (the images are not affected).

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal import Intrinsics
    >>> from selfcal.simulate import look_at, make_scene, render_sequence
    >>> poses = [look_at([x, 0.0, -2.0], [1.0, 0.5, 2.5]) for x in (0.0, 0.8)]
    >>> seq = render_sequence(make_scene(0), Intrinsics(500, 500, 319.5, 239.5), [p[0] for p in poses],
    ...                       [p[1] for p in poses], n_points=100)
    >>> seq.images[0].shape, seq.pair(0, 1)[0].shape[1]
    ((480, 640), 2)
    """
    rng = as_rng(rng)
    rotations = np.asarray(rotations, dtype=np.float64)
    translations = np.asarray(translations, dtype=np.float64)
    if rotations.ndim != 3 or rotations.shape[1:] != (3, 3) or translations.shape != (len(rotations), 3):
        raise InputError(
            f"rotations must be (V, 3, 3) and translations (V, 3), got {rotations.shape}, {translations.shape}"
        )
    V = len(rotations)
    if V < 1:
        raise InputError("at least one view is needed")
    Ks = (
        [_as_intrinsics(k) for k in intrinsics]
        if isinstance(intrinsics, (list, tuple))
        else [_as_intrinsics(intrinsics)] * V
    )
    if len(Ks) != V:
        raise InputError(f"{len(Ks)} intrinsics given for {V} views")
    if n_points < 0 or noise < 0:
        raise InputError("n_points and noise must be non-negative")
    w, h = _as_size(image_size)
    lens = _check_lens(distortion)
    poses = [_as_pose(R, t) for R, t in zip(rotations, translations, strict=True)]
    images = tuple(
        render_view(scene, K, R, t, (w, h), lens, supersample=supersample, image_noise=image_noise, rng=rng)
        for K, (R, t) in zip(Ks, poses, strict=True)
    )
    # Ground-truth points: hits of random pixels (away from the border) of every view.
    chunks = []
    per_view = int(np.ceil(3 * n_points / V)) if n_points else 0
    for K, (R, t) in zip(Ks, poses, strict=True):
        pix = rng.uniform([2, 2], [w - 3, h - 3], size=(per_view, 2))
        rays, sees = _pixel_rays(K, lens, pix)
        C = -R.T @ t
        lam, plane, a, b = scene.intersect(C, rays @ R)
        # Points within 2 cm of a rectangle's edge are dropped: their visibility flips at occlusion boundaries.
        edge = np.minimum(np.minimum(a, b), np.minimum(scene.sizes[plane, 0] - a, scene.sizes[plane, 1] - b))
        ok = sees & (plane >= 0) & (edge > 0.02)
        chunks.append(C + lam[ok, None] * (rays[ok] @ R))
    X = np.vstack(chunks) if chunks else np.zeros((0, 3))
    obs = np.stack(
        [
            project_points(X, K, R, t, (w, h), lens, scene=scene) if len(X) else np.zeros((0, 2))
            for K, (R, t) in zip(Ks, poses, strict=True)
        ]
    )
    seen = np.isfinite(obs[..., 0]).sum(axis=0)
    keep = np.flatnonzero(seen >= min(2, V))
    keep = rng.permutation(keep)[:n_points]
    X, obs_true = X[keep], obs[:, keep]
    noisy = obs_true + rng.normal(scale=noise, size=obs_true.shape) if noise > 0 else obs_true.copy()
    return RenderedSequence(
        K=Ks[0],
        rotations=rotations.copy(),
        translations=translations.copy(),
        points=X,
        observations=noisy,
        observations_true=obs_true,
        image_size=(w, h),
        noise=float(noise),
        images=images,
        intrinsics=tuple(Ks),
        lens=lens,
        kind=kind,
        scene=scene,
    )


def _default_K(image_size, focal_ratio=0.9) -> Intrinsics:
    """A plausible camera: focal ``focal_ratio * width``, principal point a little off the centre."""
    w, h = image_size
    return Intrinsics(focal_ratio * w, focal_ratio * w, (w - 1) / 2 + 0.02 * w, (h - 1) / 2 - 0.015 * h)


def _orbit_poses(rng, n_views, radius, arc_deg, target=_CONTENT):
    """Camera centres on an arc around ``target`` at eye height (jittered), each looking at ``target`` with
    jitter and a small roll: general motion with wide baselines."""
    angles = np.deg2rad(np.linspace(-arc_deg / 2, arc_deg / 2, n_views) + rng.uniform(-3, 3, n_views))
    Rs, ts = [], []
    for ang in angles:
        r = rng.uniform(*radius)
        C = target + np.array([r * np.sin(ang), 0.0, -r * np.cos(ang)])
        C[1] = rng.uniform(-0.6, 0.3)
        R, t = look_at(C, target + rng.uniform(-0.3, 0.3, 3), roll_deg=rng.uniform(-8, 8))
        Rs.append(R)
        ts.append(t)
    return np.array(Rs), np.array(ts)


def _check_views(n_views, least):
    if not isinstance(n_views, (int, np.integer)) or n_views < least:
        raise InputError(f"n_views must be an integer >= {least}, got {n_views!r}")


def moving_sequence(
    rng=None,
    *,
    n_views: int = 6,
    K: Intrinsics | None = None,
    image_size=RENDER_IMAGE_SIZE,
    distortion=None,
    arc_deg: float = 70.0,
    radius: tuple[float, float] = (3.8, 4.8),
    **kwargs,
) -> RenderedSequence:
    """A camera walking around the boxes on an arc of ``arc_deg`` degrees at ``radius`` metres, looking at them
    (general motion, wide baselines, the room's corner and floor behind: a non-planar scene).

    ``K`` defaults to ``f = 0.9 width`` with the principal point a little off the centre; other keyword
    arguments go to :func:`render_sequence` (``n_points``, ``noise``, ``image_noise``, ``supersample``).

    Examples
    --------
    >>> from selfcal.simulate import moving_sequence
    >>> seq = moving_sequence(0, n_views=2, n_points=50)
    >>> len(seq.images), seq.observations.shape
    (2, (2, 50, 2))
    """
    rng = as_rng(rng)
    _check_views(n_views, 2)
    scene = make_scene(rng)
    Rs, ts = _orbit_poses(rng, n_views, radius, arc_deg)
    K = K or _default_K(_as_size(image_size))
    return render_sequence(scene, K, Rs, ts, image_size, distortion, rng=rng, kind="moving", **kwargs)


def rotating_sequence(
    rng=None,
    *,
    n_views: int = 6,
    K: Intrinsics | None = None,
    image_size=RENDER_IMAGE_SIZE,
    zoom: tuple[float, float] = (1.0, 2.0),
    pan_deg: float = 40.0,
    tilt_deg: float = 15.0,
    roll_deg: float = 3.0,
    **kwargs,
) -> RenderedSequence:
    """A pan-tilt-zoom camera rotating about its centre (the world origin, so ``t = 0``): pan over
    ``pan_deg``, tilt within ``+-tilt_deg``, roll within ``+-roll_deg``, focal length growing linearly by the
    factors ``zoom`` (1x to 2x) from ``K``'s (principal point and aspect fixed). Any two views are related by
    ``H = K_j R K_i^-1`` (:meth:`RenderedSequence.homography`), the setting of Seo–Hong.

    ``K`` defaults to ``f = 0.7 width`` (the wide end of the zoom). ``tilt_deg=0, roll_deg=0`` rotates about
    the camera's y axis only, the degenerate case of Seo–Hong section 5 (the ``beta_k`` are undetermined).

    Examples
    --------
    >>> from selfcal.simulate import rotating_sequence
    >>> seq = rotating_sequence(0, n_views=3, n_points=50)
    >>> [round(k.fx) for k in seq.intrinsics]
    [448, 672, 896]
    """
    rng = as_rng(rng)
    _check_views(n_views, 2)
    lo, hi = zoom
    if not (0 < lo and 0 < hi):
        raise InputError(f"zoom factors must be positive, got {zoom}")
    scene = make_scene(rng)
    K0 = K or _default_K(_as_size(image_size), 0.7)
    C = np.zeros(3)  # at the world origin (eye level, mid-room): t = 0 in every view
    pans = np.linspace(-pan_deg / 2, pan_deg / 2, n_views) + rng.uniform(-2, 2, n_views)
    tilts = tilt_deg * np.sin(np.linspace(0, 2 * np.pi, n_views, endpoint=False) + rng.uniform(0, 2 * np.pi))
    Rs, ts, Ks = [], [], []
    for k, (pan, tilt) in enumerate(zip(np.deg2rad(pans), np.deg2rad(tilts), strict=True)):
        d = np.array([np.sin(pan) * np.cos(tilt), np.sin(tilt), np.cos(pan) * np.cos(tilt)])
        R, t = look_at(C, C + d, roll_deg=rng.uniform(-roll_deg, roll_deg))
        Rs.append(R)
        ts.append(t)
        z = lo + (hi - lo) * k / max(n_views - 1, 1)
        Ks.append(Intrinsics(K0.fx * z, K0.fy * z, K0.cx, K0.cy, K0.skew * z))
    return render_sequence(
        scene, Ks, np.array(Rs), np.array(ts), image_size, rng=rng, kind="rotating", **kwargs
    )


def fisheye_sequence(
    rng=None,
    *,
    n_views: int = 4,
    image_size=RENDER_IMAGE_SIZE,
    lens: Lens | None = None,
    K: Intrinsics | None = None,
    motion: str = "general",
    **kwargs,
) -> RenderedSequence:
    """A fisheye camera moving in the room: an equidistant 180 degree lens by default (``FisheyeLens()``),
    ``K`` scaled so that the image circle fits the image height; ``motion`` is ``"general"`` (an arc around
    the boxes) or ``"translation"`` (fixed orientation, the degenerate case distortion self-calibration
    from tracks uses). ``supersample`` defaults to 2 here (the periphery is strongly minified).

    Examples
    --------
    >>> from selfcal.simulate import fisheye_sequence
    >>> seq = fisheye_sequence(0, n_views=2, n_points=50)
    >>> round(float(seq.lens.max_angle), 4), int(seq.images[0][0, 0])  # 90 degrees; the corner sees nothing
    (1.5708, 0)
    """
    rng = as_rng(rng)
    _check_views(n_views, 2)
    if motion not in ("general", "translation"):
        raise InputError(f"motion must be 'general' or 'translation', got {motion!r}")
    lens = lens or FisheyeLens()
    w, h = _as_size(image_size)
    if K is None:
        f = (min(w, h) / 2 - 2) / lens.radius(lens.max_angle)
        K = Intrinsics(f, f, (w - 1) / 2 + 0.01 * w, (h - 1) / 2 - 0.01 * h)
    scene = make_scene(rng)
    if motion == "general":
        Rs, ts = _orbit_poses(rng, n_views, (2.5, 3.5), 80.0)
    else:
        Rs, ts = _translation_poses(rng, n_views, (0.3, 0.8))
    kwargs.setdefault("supersample", 2)
    return render_sequence(scene, K, Rs, ts, (w, h), lens, rng=rng, kind="fisheye", **kwargs)


def _translation_poses(rng, n_views, step):
    R, t0 = look_at([_CONTENT[0] - 0.5, -0.2, _CONTENT[2] - 4.5], _CONTENT, roll_deg=rng.uniform(-5, 5))
    C0 = -R.T @ t0
    Cs = [C0]
    for _ in range(n_views - 1):
        d = rng.normal(size=3) * [1.0, 0.4, 0.6]
        Cs.append(Cs[-1] + rng.uniform(*step) * d / np.linalg.norm(d))
    return np.repeat(R[None], n_views, axis=0), np.array([-R @ C for C in Cs])


def translation_sequence(
    rng=None,
    *,
    n_views: int = 5,
    K: Intrinsics | None = None,
    image_size=RENDER_IMAGE_SIZE,
    distortion=None,
    step: tuple[float, float] = (0.3, 0.8),
    **kwargs,
) -> RenderedSequence:
    """A camera translating without rotating (steps of ``step`` metres in random directions): the degenerate
    motion of Kruppa self-calibration (every F is ``[e']_x``, it carries no information on K).

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import translation_sequence
    >>> seq = translation_sequence(0, n_views=2, n_points=50)
    >>> bool(np.allclose(seq.rotations[0], seq.rotations[1]))
    True
    """
    rng = as_rng(rng)
    _check_views(n_views, 2)
    scene = make_scene(rng)
    Rs, ts = _translation_poses(rng, n_views, step)
    K = K or _default_K(_as_size(image_size))
    return render_sequence(scene, K, Rs, ts, image_size, distortion, rng=rng, kind="translation", **kwargs)


def plane_sequence(
    rng=None,
    *,
    n_views: int = 4,
    K: Intrinsics | None = None,
    image_size=RENDER_IMAGE_SIZE,
    distortion=None,
    arc_deg: float = 40.0,
    **kwargs,
) -> RenderedSequence:
    """A camera moving in front of one textured wall (``make_scene(kind="plane")``), 3.5-4.5 m away on an arc
    of ``arc_deg`` degrees: the planar degenerate case (every pair is related by a homography, F is not
    unique, the Kruppa equations are not determined). The wall fills the view.

    Examples
    --------
    >>> from selfcal.simulate import plane_sequence
    >>> plane_sequence(0, n_views=2, n_points=50).scene.n_planes
    1
    """
    rng = as_rng(rng)
    _check_views(n_views, 2)
    scene = make_scene(rng, kind="plane")
    Rs, ts = _orbit_poses(rng, n_views, (3.5, 4.5), arc_deg, target=np.array([0.0, 0.0, _ROOM_HALF]))
    K = K or _default_K(_as_size(image_size))
    return render_sequence(scene, K, Rs, ts, image_size, distortion, rng=rng, kind="plane", **kwargs)
