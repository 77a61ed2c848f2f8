"""Rendered sequences with their ground truth: the cameras of the demo, the tests and the benchmarks.

Owns :class:`RenderedSequence` (rendered views, the true cameras and ground-truth points, the true F, H and
transfer between views) and the sequence makers, all through :func:`render_sequence`:
:func:`moving_sequence` (general motion), :func:`rotating_sequence` (pan, tilt and zoom about the centre),
:func:`fisheye_sequence` (a 180 degree lens), and the degenerate :func:`translation_sequence` (no rotation)
and :func:`plane_sequence` (a single wall).

Conventions: the camera of view ``v`` maps ``X`` to ``x ~ K_v (R_v X + t_v)`` (through the lens when there is
one); ``x_j^T F x_i = 0`` and ``x_j ~ H x_i`` for views ``i``, ``j``; pixel centres at integer coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_points, as_rng
from ..camera import Intrinsics
from ..errors import DegenerateError, InputError
from ..reasons import Reason
from .lenses import FisheyeLens, Lens, _check_lens, _pixel_rays
from .luong_faugeras import MultiViewScene, fundamental_from_motion
from .render import (
    RENDER_IMAGE_SIZE,
    _as_intrinsics,
    _as_pose,
    _as_size,
    look_at,
    project_points,
    render_view,
)
from .scene import _CONTENT, _ROOM_HALF, TexturedScene, make_scene

__all__ = [
    "RenderedSequence",
    "render_sequence",
    "moving_sequence",
    "rotating_sequence",
    "fisheye_sequence",
    "translation_sequence",
    "plane_sequence",
]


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

        Raises ``DegenerateError`` (``Reason.DEGENERATE_GEOMETRY``) when the camera centres coincide (no
        epipolar geometry).

        Examples
        --------
        >>> import numpy as np
        >>> from selfcal.simulate import moving_sequence, rotating_sequence
        >>> seq = moving_sequence(0, n_views=2, n_points=20, image_size=(64, 48))
        >>> x1, x2 = seq.pair(0, 1)
        >>> bool(np.abs(np.einsum("ij,jk,ik->i", np.c_[x2, np.ones(len(x2))], seq.fundamental(0, 1),
        ...                       np.c_[x1, np.ones(len(x1))])).max() < 1e-9)
        True
        >>> rotating_sequence(0, n_views=2, n_points=20, image_size=(64, 48)).fundamental(0, 1)
        Traceback (most recent call last):
        ...
        selfcal.errors.DegenerateError: views 0 and 1 share their centre (pure rotation): F is undefined
        """
        R, t = self.relative_motion(i, j)
        if np.linalg.norm(t) < 1e-12:
            raise DegenerateError(
                f"views {i} and {j} share their centre (pure rotation): F is undefined",
                code=Reason.DEGENERATE_GEOMETRY,
            )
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
        Frobenius norm. Raises ``DegenerateError`` (``Reason.DEGENERATE_GEOMETRY``) when the centres differ
        (no homography relates the views of a non-planar scene).

        Examples
        --------
        >>> import numpy as np
        >>> from selfcal.simulate import moving_sequence, rotating_sequence
        >>> seq = rotating_sequence(0, n_views=2, n_points=20, image_size=(64, 48))
        >>> x1, x2 = seq.pair(0, 1)
        >>> y = np.c_[x1, np.ones(len(x1))] @ seq.homography(0, 1).T
        >>> bool(np.abs(y[:, :2] / y[:, 2:] - x2).max() < 1e-6)
        True
        >>> moving_sequence(0, n_views=2, n_points=20, image_size=(64, 48)).homography(0, 1)
        Traceback (most recent call last):
        ...
        selfcal.errors.DegenerateError: views 0 and 1 have different centres: no homography relates them
        """
        R, t = self.relative_motion(i, j)
        if np.linalg.norm(t) > 1e-12:
            raise DegenerateError(
                f"views {i} and {j} have different centres: no homography relates them",
                code=Reason.DEGENERATE_GEOMETRY,
            )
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
