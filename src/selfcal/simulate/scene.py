"""The procedural textured scene the renderer draws: a closed room of textured walls with boxes and a
slanted panel in it (or a single textured wall), and the intersection of rays with it.

Owns :class:`TexturedScene` (textured rectangles, their texture atlas and the nearest-hit ray intersection),
the textures (:func:`_texture`: seeded, multi-scale, non-repetitive), the room's layout (walls, floor,
ceiling, seven boxes, a panel) and :func:`make_scene`, which builds a seed's scene once and caches it.

Conventions: metres; world y points down (as in a camera held upright), eye level is y = 0, the floor is at
y = +1.6 m; the boxes stand around ``_CONTENT``, the point the moving and translating cameras look at.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from .._validate import as_rng
from ..errors import InputError

__all__ = ["TexturedScene", "make_scene"]

_FLOOR_Y = 1.6
_CEILING_Y = -2.4
_ROOM_HALF = 6.0
# Where the boxes stand; the moving and translating cameras look at it.
_CONTENT = np.array([1.0, 0.5, 2.5])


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
    room = np.array([[-_ROOM_HALF, _CEILING_Y, -_ROOM_HALF], [_ROOM_HALF, _FLOOR_Y, _ROOM_HALF]])
    return textured_scene(quads, rng, texels_per_metre, enclosure=room if kind == "room" else None)


def textured_scene(quads, rng, texels_per_metre: float, *, enclosure=None) -> TexturedScene:
    """The :class:`TexturedScene` of rectangles ``(name, origin, u, v)`` (full-length edges ``u``, ``v``), each
    with its own texture drawn from ``rng``: ``texels_per_metre`` on walls, floors and ceilings (names starting
    so), twice that on objects (seen from closer); faces named ``"box..."`` are one-sided."""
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
    names = tuple(q[0] for q in quads)
    one_sided = np.array([n.startswith("box") for n in names])
    for a in (enclosure, one_sided):
        if a is not None:
            a.flags.writeable = False
    return TexturedScene(*arrays[:5], arrays[6], arrays[5], names, enclosure, one_sided)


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
