"""A walk around a courtyard: the rendered view graph of a real walk, where each view sees mostly one or two
large planar facades and the floor, and overlaps only its neighbours.

Owns :func:`courtyard_scene` (four textured facades around a textured floor, open to the sky) and
:func:`courtyard_sequence` (a camera walking a loop inside it, looking outwards at the facades).

Conventions: metres; world y points down, eye level is y = 0 and the floor is at y = +1.6 m (as
:mod:`.scene`); a camera maps ``X`` to ``x ~ K (R X + t)``; pixel centres at integer coordinates.
"""

from __future__ import annotations

import functools

import numpy as np

from .._validate import as_rng
from ..camera import Intrinsics
from ..errors import InputError
from .render import _as_size, look_at
from .scene import _FLOOR_Y, TexturedScene, textured_scene
from .sequences import RenderedSequence, _check_views, render_sequence

__all__ = ["courtyard_scene", "courtyard_sequence", "COURTYARD_HALF", "FACADE_HEIGHT"]

#: Half the side of the square courtyard, metres (the facades stand at x, z = +-COURTYARD_HALF).
COURTYARD_HALF = 7.0
#: Height of the facades above the floor, metres.
FACADE_HEIGHT = 9.0


@functools.lru_cache(maxsize=2)
def _build(seed: int, texels_per_metre: float) -> TexturedScene:
    H, F = COURTYARD_HALF, _FLOOR_Y
    top = F - FACADE_HEIGHT
    quads = [
        ("wall north", [-H, top, H], [2 * H, 0, 0], [0, FACADE_HEIGHT, 0]),
        ("wall south", [H, top, -H], [-2 * H, 0, 0], [0, FACADE_HEIGHT, 0]),
        ("wall west", [-H, top, -H], [0, 0, 2 * H], [0, FACADE_HEIGHT, 0]),
        ("wall east", [H, top, H], [0, 0, -2 * H], [0, FACADE_HEIGHT, 0]),
        ("floor", [-H, F, -H], [2 * H, 0, 0], [0, 0, 2 * H]),
    ]
    return textured_scene(quads, np.random.default_rng(seed), texels_per_metre)


def courtyard_scene(rng=None, *, texels_per_metre: float = 100.0) -> TexturedScene:
    """A square courtyard, ``2 COURTYARD_HALF`` metres a side: four textured facades ``FACADE_HEIGHT`` metres
    high around a textured floor, open to the sky (rays that miss every surface see black). Built once per
    seed and cached (its arrays are read-only).

    Examples
    --------
    >>> from selfcal.simulate import courtyard_scene
    >>> scene = courtyard_scene(0)
    >>> scene.n_planes, scene.names[-1]
    (5, 'floor')
    """
    rng = as_rng(rng)
    if not (10.0 <= texels_per_metre <= 400.0):
        raise InputError(f"texels_per_metre must lie in [10, 400], got {texels_per_metre}")
    return _build(int(rng.integers(2**62)), float(texels_per_metre))


def courtyard_sequence(
    rng=None,
    *,
    n_views: int = 16,
    K: Intrinsics | None = None,
    image_size=(640, 480),
    distortion=None,
    radius: float = 2.0,
    tilt_deg: float = 10.0,
    **kwargs,
) -> RenderedSequence:
    """A camera walking once round a loop of ``radius`` metres about the courtyard's centre, looking outwards
    (and ``tilt_deg`` down, so the floor is in view), ``n_views`` views evenly spaced in heading (jittered by
    the seed): each view sees one facade, or two at a corner, and the floor; a view overlaps its neighbours
    by 45-65 % (of its pixels), the views two steps away by 15-35 %, the others not at all (with the default
    16 views, ``radius`` and ``K``). The loop closes: the last view overlaps the first.

    ``K`` defaults to ``fx = fy = 0.6 width`` (a horizontal field of view of about 80 degrees) with the principal point
    a little off the centre; ``distortion`` is a lens of :mod:`.lenses` (None: a pinhole); other keyword
    arguments go to :func:`render_sequence` (``n_points``, ``noise``, ``image_noise``, ``supersample``).

    Examples
    --------
    >>> from selfcal.simulate import courtyard_sequence
    >>> seq = courtyard_sequence(0, n_views=16, n_points=200, image_size=(160, 120))
    >>> len(seq.images), seq.kind, seq.observations.shape
    (16, 'courtyard', (16, 200, 2))

    A loop needs at least three views:

    >>> courtyard_sequence(0, n_views=2)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: n_views must be an integer >= 3, got 2
    """
    rng = as_rng(rng)
    _check_views(n_views, 3)
    if not (0.0 <= radius <= 0.6 * COURTYARD_HALF):
        raise InputError(f"radius must lie in [0, {0.6 * COURTYARD_HALF:g}] m, got {radius}")
    w, h = _as_size(image_size)
    scene = courtyard_scene(rng)
    if K is None:
        f = 0.6 * w
        K = Intrinsics(f, f, (w - 1) / 2 + 0.015 * w, (h - 1) / 2 - 0.01 * h)
    step = 2 * np.pi / n_views
    Rs, ts = [], []
    for k in range(n_views):
        heading = k * step + rng.uniform(-0.08, 0.08) * step
        out = np.array([np.sin(heading), 0.0, np.cos(heading)])
        C = radius * out + np.array([0.0, rng.uniform(-0.15, 0.15), 0.0])
        # look outwards (a few degrees off the radial direction) and down at the floor
        yaw = heading + np.deg2rad(rng.uniform(-4, 4))
        tilt = np.deg2rad(tilt_deg + rng.uniform(-6, 6))
        d = np.array([np.sin(yaw) * np.cos(tilt), np.sin(tilt), np.cos(yaw) * np.cos(tilt)])
        R, t = look_at(C, C + d, roll_deg=rng.uniform(-5, 5))
        Rs.append(R)
        ts.append(t)
    return render_sequence(
        scene, K, np.array(Rs), np.array(ts), (w, h), distortion, rng=rng, kind="courtyard", **kwargs
    )
