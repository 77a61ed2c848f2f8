"""The renderer: images of a :class:`~selfcal.simulate.TexturedScene` seen by a camera, through a lens or not,
and the exact projections of world points that are their ground truth.

Owns :func:`render_view` (the inverse-mapping rasteriser), :func:`project_points` (pixels of world points,
with occlusion by the scene), :func:`look_at` (the pose of an upright camera looking at a point), the image
size the sequences use (:data:`RENDER_IMAGE_SIZE`) and the checks of a camera's arguments (intrinsics, pose,
image size) the sequence makers share.

Conventions
-----------
- A camera maps a world point ``X`` to ``x ~ K (R X + t)`` (Luong–Faugeras eq. 2, ``A = K`` of eq. 3). Its
  centre is ``C = -R^T t``.
- Pixel centres are at integer coordinates (OpenCV); ``image_size`` is ``(width, height)``.

Rendering is by inverse mapping: each output pixel is back-projected to its ray, intersected with every
textured rectangle (nearest positive depth wins), and the texture is looked up bilinearly with
``cv2.remap``; the geometry is float64 and exact, so ground-truth projections of 3D points agree with the
image content to interpolation accuracy.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from .._validate import as_matrix, as_points, as_rng
from ..camera import Intrinsics
from ..errors import InputError
from .lenses import _check_lens, _pixel_rays, _project_rays
from .scene import TexturedScene, _dot3

__all__ = ["RENDER_IMAGE_SIZE", "look_at", "render_view", "project_points"]

RENDER_IMAGE_SIZE = (640, 480)
_MAX_SIDE = 8192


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
