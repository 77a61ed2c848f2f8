"""Line images from images (Tardif–Sturm–Roy, section 4: the plumbline input, found automatically): owns
:func:`edge_chains` (Canny edges at sub-pixel positions, linked into ordered 8-connected chains, split at corners
and junctions) and :func:`lines_from_images` (the chains of one image or many that one radial lens explains, kept
by a robust search), which :func:`selfcal.distortion.plumbline` then calibrates.

The robust search: the division model (``f(r) = 1 + k r^2``, the first two terms of eq. 1, under which a line
image is a circle) is scored on a grid of distortion centres and ``k`` (down to a 180-degree circle at half the
half-diagonal) by a truncated quadratic (MSAC) of each chain's Sampson image distance to its best line curve,
each chain weighted by its length (short arcs of any smooth curve fit any lens; the long line images tell the
lenses apart); the inliers go through plumbline (the general polynomial model at that centre), and then, a few
rounds, the chains within :data:`INLIER_PX` of their curve under the last lens go through plumbline with the
centre search (the even polynomial) and every chain is scored again: the division model cannot follow a lens
past 180 degrees, and chains chosen under a wrong centre only confirm it (measured on ``OcamCalib/image.jpg``:
the longest line images, the edges of a laptop and of a sheet, 2 to 3 px off their curves under the division
model's lens and left out, the centre then 75 px off). Each chain is thinned to points in proportion to its
length. Builds on :mod:`.plumbline` and :mod:`.refine`.

Examples
--------
>>> img = np.full((120, 160), 60, np.uint8)
>>> img[30:90, 40:120] = 200  # a rectangle: four straight edges
>>> len(edge_chains(img))
4
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import DegenerateError, InputError
from ..reasons import Reason
from .plumbline import plumbline
from .refine import sampson_distances

__all__ = ["edge_chains", "lines_from_images", "render_grid", "INLIER_PX", "MIN_LINES", "MIN_SPAN"]

#: A chain is a line image when the RMS Sampson distance (pixels) of its points to their line's curve under the
#: calibrated model is at most this: sub-pixel Canny edges on real images sit within ~0.3 px of a straight edge.
INLIER_PX = 1.0
#: Fewer line images than this, or than a tenth of the chains, is no evidence of a lens (plumbline's centre
#: search needs 3; random smooth curves agree with one model by chance in ones and twos).
MIN_LINES = 6
#: The line images must span this many image diagonals in all: short arcs of random smooth edges (clouds:
#: 13 chains over 0.8 diagonals in a test) fit one lens by chance; the real images here give 3 or more.
MIN_SPAN = 2.0
#: Turning angle (degrees) over :data:`_TURN_WINDOW` points either side at which a chain is split (a corner): a
#: line image turns far less (a fisheye's tightest line image, radius ~ 150 px, turns ~ 4 degrees over 10 px).
_TURN_DEGREES = 25.0
#: Spacing (px) of the points a chain is thinned to for the fits: points in proportion to length.
_SPACING = 8.0
#: Rounds of choosing the chains under the lens plumbline found on the last choice.
_ROUNDS = 3
_TURN_WINDOW = 5
_NEIGHBOURS = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1))


def _gray(image, k: int) -> np.ndarray:
    """One image as float32 grayscale on a 0..255 scale (``InputError`` naming what is wrong)."""
    if not isinstance(image, np.ndarray):
        raise InputError(f"images[{k}] must be a numpy array (an image), got {type(image).__name__}")
    if image.ndim == 3 and image.shape[2] in (1, 3, 4):
        img = image[..., 0] if image.shape[2] == 1 else None
    elif image.ndim == 2:
        img = image
    else:
        raise InputError(f"images[{k}] must be (h, w) or (h, w, 1|3|4), got shape {image.shape}")
    if image.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        raise InputError(f"images[{k}] must be uint8, uint16 or float, got dtype {image.dtype}")
    if min(image.shape[:2]) < 16:
        raise InputError(f"images[{k}] is {image.shape[1]}x{image.shape[0]}: too small to hold line images")
    a = image.astype(np.float32)
    if not np.all(np.isfinite(a)):
        raise InputError(f"images[{k}] contains NaN or infinite values")
    if img is None:
        a = cv2.cvtColor(a[..., :3], cv2.COLOR_BGR2GRAY)
    elif image.ndim == 3:
        a = a[..., 0]
    # on a 0..255 scale (the black surround of a fisheye is judged on it): uint16 scaled, float in [0, 1] too
    if image.dtype == np.uint16:
        return a * (255.0 / 65535.0)
    if image.dtype != np.uint8 and a.size and a.max() <= 1.0:
        return a * 255.0
    return a


def _edges(gray: np.ndarray, sigma: float):
    """Canny edge pixels ``(y, x)`` and their sub-pixel positions ``(N, 2)`` (x, y): the peak of the gradient
    magnitude along the gradient's direction, by a parabola through three samples."""
    g = cv2.GaussianBlur(gray, (0, 0), sigma)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.hypot(gx, gy)
    hi = max(0.15 * float(np.percentile(mag, 99)), 8.0)  # an absolute floor: flat images have no edges
    edge = cv2.Canny(
        np.clip(gx * 8, -32767, 32767).astype(np.int16),  # Canny's 16-bit gradients: keep the sub-unit part
        np.clip(gy * 8, -32767, 32767).astype(np.int16),
        0.4 * hi * 8,
        hi * 8,
        L2gradient=True,
    )
    edge[[0, -1], :] = 0
    edge[:, [0, -1]] = 0
    edge[_outside(gray, sigma)] = 0
    ys, xs = np.nonzero(edge)
    ang = np.arctan2(gy[ys, xs], gx[ys, xs])
    sx, sy = np.rint(np.cos(ang)).astype(int), np.rint(np.sin(ang)).astype(int)
    m0, mp, mm = mag[ys, xs], mag[ys + sy, xs + sx], mag[ys - sy, xs - sx]
    den = mm - 2 * m0 + mp
    t = np.clip(np.where(den < 0, 0.5 * (mm - mp) / np.where(den < 0, den, -1.0), 0.0), -0.5, 0.5)
    sub = np.column_stack([xs + t * sx, ys + t * sy]).astype(np.float64)
    return edge > 0, ys, xs, sub


def _outside(gray: np.ndarray, sigma: float) -> np.ndarray:
    """The black surround of a fisheye's image circle (pixels below 15 of 255 connected to the image's
    corners, when all four are dark and the image's middle is not), widened by the blur: its edge is the circle's rim, a cone of rays and no line image, though one
    radial model explains it as well as a line (the principal circle of a lens with f = 0 there)."""
    dark = (gray < 15).astype(np.uint8)
    h, w = dark.shape
    if not dark[[0, 0, -1, -1], [0, -1, 0, -1]].all() or dark[h // 2, w // 2]:
        return np.zeros(dark.shape, dtype=bool)
    lab = cv2.connectedComponents(dark, connectivity=8)[1]
    corners = np.unique(lab[[0, 0, -1, -1], [0, -1, 0, -1]])
    out = np.isin(lab, corners[corners > 0]).astype(np.uint8)
    r = int(np.ceil(3 * sigma)) + 2
    return cv2.dilate(out, np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0


def _link(edge: np.ndarray) -> list[list[int]]:
    """Ordered chains of flat pixel indices: walks from the end points (one neighbour), then from what is left
    (loops), always to the unvisited neighbour that turns least (4-neighbours first on a tie)."""
    h, w = edge.shape
    flat = bytearray(edge.astype(np.uint8).ravel().tobytes())
    offs = [dy * w + dx for dx, dy in _NEIGHBOURS]
    steps = _NEIGHBOURS
    count = cv2.filter2D(edge.astype(np.uint8), cv2.CV_16S, np.ones((3, 3), np.float32)) - edge
    ends = np.flatnonzero((count.ravel() == 1) & edge.ravel()).tolist()
    rest = np.flatnonzero(edge.ravel()).tolist()
    chains = []
    for start in ends + rest:
        if not flat[start]:
            continue
        flat[start] = 0
        chain, cur, last = [start], start, None
        while True:
            best, best_turn = None, 9
            for k, o in enumerate(offs):
                if flat[cur + o]:
                    # the L1 change of the step (0 straight on, 1 per 45 degrees near the axes); the order of
                    # _NEIGHBOURS puts the 4-neighbours first, so they win a tie
                    turn = (
                        0
                        if last is None
                        else abs(steps[k][0] - steps[last][0]) + abs(steps[k][1] - steps[last][1])
                    )
                    if turn < best_turn:
                        best, best_turn = k, turn
            if best is None:
                break
            cur += offs[best]
            flat[cur] = 0
            chain.append(cur)
            last = best
        if len(chain) > 1:
            chains.append(chain)
    return chains


def _split(p: np.ndarray, min_length: float) -> list[np.ndarray]:
    """``p`` ``(n, 2)`` ordered cut at corners (turning over :data:`_TURN_DEGREES`) and gaps; pieces at least
    ``min_length`` px long."""
    k = _TURN_WINDOW
    if p.shape[0] < 2 * k + 2:
        return []
    cuts = [0]
    gap = np.flatnonzero(np.hypot(*np.diff(p, axis=0).T) > 2.5) + 1
    a = p[k:-k] - p[: -2 * k]  # direction behind point i (i = k .. n-k-1)
    b = p[2 * k :] - p[k:-k]  # direction ahead
    cosang = np.sum(a * b, axis=1) / np.maximum(np.hypot(*a.T) * np.hypot(*b.T), 1e-12)
    turn = np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))
    corner = turn > _TURN_DEGREES
    # one cut per run of corner points, at its sharpest turn
    runs = np.flatnonzero(np.diff(np.concatenate([[0], corner.astype(np.int8), [0]])))
    for s, e in zip(runs[::2], runs[1::2], strict=True):
        cuts.append(k + s + int(np.argmax(turn[s:e])))
    cuts = sorted(set(cuts) | set(gap.tolist()) | {p.shape[0]})
    out = []
    for s, e in zip(cuts[:-1], cuts[1:], strict=True):
        # drop the window either side of a corner: the blur rounds it off
        q = p[s + (k if s > 0 else 0) : e - (k if e < p.shape[0] else 0)]
        if q.shape[0] >= 8 and np.hypot(*np.diff(q, axis=0).T).sum() >= min_length:
            out.append(q)
    return out


def edge_chains(image, *, sigma: float = 1.2, min_length: float | None = None) -> list[np.ndarray]:
    """Edge chains of one image: ordered ``(n, 2)`` float64 sub-pixel points (OpenCV pixel convention), split
    at corners and junctions, each at least ``min_length`` px long (default 3 % of the image's diagonal,
    at least 20 px). Any smooth edge is a chain: :func:`lines_from_images` keeps those one lens explains.

    Examples
    --------
    >>> img = np.full((120, 160), 60, np.uint8)
    >>> img[30:90, 40:120] = 200
    >>> [c.shape[0] > 30 for c in edge_chains(img)]
    [True, True, True, True]
    """
    gray = _gray(image, 0)
    h, w = gray.shape
    if min_length is None:
        min_length = max(20.0, 0.03 * float(np.hypot(w, h)))
    edge, ys, xs, sub = _edges(gray, float(sigma))
    where = np.full(h * w, -1, dtype=np.int64)
    where[ys * w + xs] = np.arange(ys.size)
    chains = []
    for chain in _link(edge):
        chains.extend(_split(sub[where[np.asarray(chain)]], float(min_length)))
    return chains


def _even(p: np.ndarray, n: int) -> np.ndarray:
    """At most ``n`` points of ``p``, evenly spread along it."""
    return p if p.shape[0] <= n else p[np.round(np.linspace(0, p.shape[0] - 1, n)).astype(int)]


def _division_scores(pts, starts, lop, centres, ks, scale, tol):
    """MSAC scores ``(C, K)`` of the division model at each centre and ``k`` (normalised by ``scale``) and the
    per-chain RMS Sampson distances (pixels) ``(C, K, L)``: each chain's best curve
    ``a x + b y + c (1 + k r^2) = 0`` (the smallest eigenvector of its scatter) and its points' distances."""
    counts = np.diff(np.append(starts, pts.shape[0]))
    d = (pts[None] - centres[:, None]) / scale  # (C, M, 2)
    r2 = np.sum(d**2, axis=-1)
    out_rms = np.empty((centres.shape[0], ks.size, starts.size))
    for j, k in enumerate(ks):
        z = 1 + k * r2
        q = np.concatenate([d, z[..., None]], axis=-1)  # (C, M, 3)
        S = np.add.reduceat(q[..., :, None] * q[..., None, :], starts, axis=1)  # (C, L, 3, 3)
        n = np.linalg.eigh(S)[1][..., :, 0]  # (C, L, 3)
        nl = n[:, lop]
        g = np.sum(q * nl, axis=-1)
        gx = nl[..., 0] + 2 * k * nl[..., 2] * d[..., 0]
        gy = nl[..., 1] + 2 * k * nl[..., 2] * d[..., 1]
        dist = g / np.maximum(np.hypot(gx, gy), 1e-12) * scale
        out_rms[:, j] = np.sqrt(np.add.reduceat(dist**2, starts, axis=1) / counts)
    cost = np.minimum(out_rms**2, tol**2) * counts
    return cost.sum(axis=-1), out_rms


def _chain_rms(model, chains) -> np.ndarray:
    """Per chain, the RMS Sampson distance (pixels) of its points to its best line curve under ``model``."""
    pts = np.vstack(chains)
    starts = np.cumsum([0] + [c.shape[0] for c in chains[:-1]])
    lop = np.repeat(np.arange(len(chains)), [c.shape[0] for c in chains])
    d = pts - model.centre
    r = np.hypot(d[:, 0], d[:, 1])
    res = sampson_distances(d, model.f(r), model.df(r), starts, lop)[0]
    counts = np.diff(np.append(starts, pts.shape[0]))
    return np.sqrt(np.add.reduceat(res**2, starts) / counts)


def _check_span(raw, keep, w: int, h: int) -> None:
    """Refuse when the chains ``keep`` span fewer than :data:`MIN_SPAN` image diagonals in all."""
    span = sum(float(np.hypot(*np.diff(raw[t], axis=0).T).sum()) for t in keep) / float(np.hypot(w, h))
    if span < MIN_SPAN:
        raise _refuse(
            f"the {len(keep)} edge chains one lens explains span {span:.2g} image diagonals, {MIN_SPAN:g} needed"
        )


def _refuse(what: str) -> DegenerateError:
    return DegenerateError(
        f"no straight lines: {what}; the image shows no straight structures (edges of buildings, furniture, "
        "a grid) that one radial lens explains",
        code=Reason.NO_STRAIGHT_LINES,
    )


def lines_from_images(
    images,
    *,
    sigma: float = 1.2,
    min_length: float | None = None,
    inlier_px: float = INLIER_PX,
    max_lines: int = 40,
    max_points: int = 40,
    rng=0,
) -> list[np.ndarray]:
    """The edge chains of ``images`` that are images of straight lines through one radially symmetric lens.

    Parameters
    ----------
    images : ndarray or sequence of ndarray
        One image or several of the same camera (``(h, w)`` or ``(h, w, 3|4)`` BGR, uint8, uint16 or float), all
        of one size.
    sigma : float
        Gaussian blur (px) before Canny.
    min_length : float, optional
        Shortest chain kept (px); default 3 % of the image's diagonal, at least 20 px.
    inlier_px : float
        A chain is a line image when its points' RMS Sampson distance to their line's curve, under the lens the
        search found, is at most this (pixels).
    max_lines, max_points
        The longest ``max_lines`` line images are returned, each thinned to one point per 8 px of its length,
        8 to ``max_points`` points, evenly spread (a long chain weighs more; bounds the cost of
        :func:`~selfcal.distortion.plumbline`).
    rng
        Seeds plumbline's triplet choice.

    Returns
    -------
    list of (n_i, 2) float64
        Line images (pixels, OpenCV convention), longest first: the input of
        :func:`~selfcal.distortion.plumbline`.

    Raises
    ------
    InputError
        No image, not an image array (shape, dtype, NaN), images of different sizes.
    DegenerateError
        ``Reason.NO_STRAIGHT_LINES``: fewer than :data:`MIN_LINES` chains (or a tenth of them) agree with one
        lens, or they span fewer than :data:`MIN_SPAN` image diagonals: foliage, clouds, a blank wall.

    Examples
    --------
    >>> from selfcal.distortion import plumbline
    >>> from selfcal.simulate import radial_camera
    >>> img = render_grid(radial_camera("equisolid-wide"), (256, 256), tilt=(0.15, -0.1), spacing=0.5)
    >>> chains = lines_from_images(img, max_lines=20)
    >>> len(chains), chains[0].dtype, chains[0].shape[1]
    (20, dtype('float64'), 2)
    >>> m = plumbline(chains, model="even", image_size=(256, 256))
    >>> bool(m.rms < 0.5), m.verdict, [n.code.name for n in m.warnings]
    (True, <Verdict.WEAK: 'weak'>, ['WEAK_PARAMETER'])

    (One view of one grid locates the distortion centre only weakly: the jackknife over the lines says so.)

    Smoothed noise (clouds) has edges but no line images:

    >>> rng = np.random.default_rng(0)
    >>> clouds = cv2.GaussianBlur(rng.uniform(0, 255, (240, 320)).astype(np.float32), (0, 0), 6)
    >>> lines_from_images(clouds)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: no straight lines: ...
    """
    seq = [images] if isinstance(images, np.ndarray) else list(images)
    if not seq:
        raise InputError("no images given")
    grays = [_gray(im, k) for k, im in enumerate(seq)]
    h, w = grays[0].shape
    for k, g in enumerate(grays):
        if g.shape != (h, w):
            raise InputError(
                f"images[{k}] is {g.shape[1]}x{g.shape[0]}, images[0] {w}x{h}: one camera, one size"
            )
    raw = [c for g in grays for c in edge_chains(g, sigma=sigma, min_length=min_length)]
    if len(raw) < MIN_LINES:
        raise _refuse(f"{len(raw)} edge chain(s) long enough, {MIN_LINES} needed")
    raw, length, chains = _candidates(raw, max_lines, max_points)
    few = [_even(c, 12) for c in raw]  # the grid search scores 12 points a chain (its cost is points x nodes)
    pts = np.vstack(few)
    starts = np.cumsum([0] + [c.shape[0] for c in few[:-1]])
    lop = np.repeat(np.arange(len(few)), [c.shape[0] for c in few])
    scale = float(np.hypot(w, h)) / 2
    weight = length / length.mean()
    # centres within 12 % of the image's size of its middle; k from very strong barrel (a 180-degree circle at
    # 0.5 half-diagonals, as a fisheye whose image circle is inside the frame) to mild pincushion
    gx, gy = np.meshgrid(np.linspace(-0.12, 0.12, 5) * w, np.linspace(-0.12, 0.12, 5) * h)
    centres = np.column_stack([gx.ravel(), gy.ravel()]) + ((w - 1) / 2, (h - 1) / 2)
    ks = np.linspace(-4.0, 0.4, 45)
    i, j, rms = _division_search(pts, starts, lop, centres, ks, scale, 2 * inlier_px, weight)
    # a finer grid about the best node, half a step either way
    fx, fy = np.meshgrid(np.linspace(-1, 1, 5) * 0.03 * w, np.linspace(-1, 1, 5) * 0.03 * h)
    centres = centres[i] + np.column_stack([fx.ravel(), fy.ravel()])
    ks = ks[j] + np.linspace(-0.05, 0.05, 11)
    i, j, rms = _division_search(pts, starts, lop, centres, ks, scale, 2 * inlier_px, weight)
    inl = np.flatnonzero(rms < 2 * inlier_px)
    need = max(MIN_LINES, len(chains) // 10)
    if inl.size < need:
        raise _refuse(f"{inl.size} of {len(chains)} edge chains agree with one lens, {need} needed")
    _check_span(raw, inl, w, h)
    # the general model (eq. 1) at that centre on the inliers, then every chain scored again under it
    try:
        m = plumbline(
            [chains[t] for t in inl[:max_lines]],
            model="polynomial",
            degree=4,
            centre=centres[i],
            centre_search="none",
            image_size=(w, h),
            rng=rng,
        )
    except DegenerateError as exc:
        raise _refuse(f"the chains that agree with one lens are degenerate ({exc})") from None
    good = _reselect(m, chains, inlier_px, max_lines, (w, h), rng)
    if good.size < need:
        raise _refuse(f"{good.size} of {len(chains)} edge chains are line images of one lens, {need} needed")
    _check_span(raw, good, w, h)
    return [chains[t] for t in good[:max_lines]]


def _division_search(pts, starts, lop, centres, ks, scale, tol, weight):
    """The best node ``(centre index, k index, per-chain RMS there)`` of :func:`_division_scores`, each chain's
    truncated cost weighted by its length: short arcs of any smooth curve fit any lens, and must not outvote
    the long line images that tell the lenses apart."""
    rms = _division_scores(pts, starts, lop, centres, ks, scale, tol)[1]
    cost = np.sum(np.minimum(rms**2, tol**2) * weight, axis=-1)
    i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    return i, j, rms[i, j]


def _length(c: np.ndarray) -> float:
    return float(np.hypot(*np.diff(c, axis=0).T).sum())


def _candidates(raw, max_lines: int, max_points: int):
    """The ``2 max_lines`` chains of the most points, their lengths (px) and the chains thinned for the fits: points in
    proportion to length (one per :data:`_SPACING` px, 8 to ``max_points``), a long chain being the stronger
    evidence of the lens."""
    raw = sorted(raw, key=lambda c: -c.shape[0])[: 2 * max_lines]  # sub-pixel edge points: ~1 a pixel
    length = np.array([_length(c) for c in raw])
    chains = [_even(c, int(np.clip(n / _SPACING, 8, max_points))) for c, n in zip(raw, length, strict=True)]
    return raw, length, chains


def _reselect(model, chains, inlier_px, max_lines, size, rng, rounds: int = _ROUNDS):
    """The chains within ``inlier_px`` of their curve under ``model``, then, :data:`_ROUNDS` times, under
    plumbline (the even polynomial with the centre search) on the longest ``max_lines`` of them: the division
    model's node is only a start (it cannot follow a lens past 180 degrees, and its centre is on a coarse
    grid), and chains chosen under a wrong centre would only confirm it. Stops when the choice repeats or
    the search is refused (the last choice stands)."""
    good = np.flatnonzero(_chain_rms(model, chains) <= inlier_px)
    for _ in range(rounds):
        if good.size < MIN_LINES:
            break
        try:
            model = plumbline(
                [chains[t] for t in good[:max_lines]],
                model="even",
                centre=model.centre,
                image_size=size,
                rng=rng,
                uncertainty="curvature",
            )
        except DegenerateError:
            break
        again = np.flatnonzero(_chain_rms(model, chains) <= inlier_px)
        if np.array_equal(again[:max_lines], good[:max_lines]):
            break
        good = again
    return good


def render_grid(camera, size: tuple[int, int], *, spacing: float = 0.25, tilt=(0.0, 0.0)) -> np.ndarray:
    """A uint8 image of a grid of dark bands on white, on a plane at distance 1 in front of a
    :class:`selfcal.simulate.RadialCamera` (turned by ``tilt``, radians about x then y), bands ``spacing``
    apart: the camera's whole image resampled to ``size`` (w, h), so its distortion centre there is
    ``(centre + 0.5) * size / camera.image_size - 0.5`` and ``f`` scales with the size. For the tests and
    examples of :func:`lines_from_images`.
    """
    w, h = (int(v) for v in size)
    s = np.array([w, h], dtype=np.float64) / np.asarray(camera.image_size, dtype=np.float64)
    # rendered at twice the resolution and averaged down: anti-aliased edges
    u, v = np.meshgrid(np.arange(2 * w) / 2 - 0.25, np.arange(2 * h) / 2 - 0.25)
    x = (np.column_stack([u.ravel(), v.ravel()]) + 0.5) / s - 0.5
    rays = camera.backproject(x)
    ax, ay = tilt
    Rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    Ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    R = Ry @ Rx
    n = R @ np.array([0.0, 0.0, 1.0])
    with np.errstate(invalid="ignore", divide="ignore"):
        t = 1.0 / (rays @ n)
        p = (rays * t[:, None]) @ R  # plane coordinates
    ok = np.flatnonzero(np.isfinite(t) & (t > 0) & (t < 20))  # rays that meet the plane within 20 units
    dark = np.zeros(u.size, dtype=bool)
    for a in (p[ok, 0], p[ok, 1]):
        dark[ok[np.abs((a / spacing + 0.5) % 1 - 0.5) < 0.15]] = True
    img = np.where(dark, 40.0, 230.0)
    img[np.setdiff1d(np.arange(u.size), ok)] = 128.0  # no plane: flat grey
    img = img.reshape(2 * h, 2 * w).astype(np.float32)
    return np.rint(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)).astype(np.uint8)
