"""Self-calibration of the radial model from the camera's motion instead of lines (Tardif–Sturm–Roy, section 5):
owns :func:`from_plane` and :func:`from_tracks`, which turn the motion into line images for :mod:`.plumbline`.

- :func:`from_plane`: two images of a textured plane of unknown structure (or a camera rotating about its
  optical centre, the same case). A radial line through the distortion centre in one image back-projects to a
  plane of rays through the optical axis, which cuts the scene plane in a 3D line: its matches in the other
  image are a line image. Dense matches come from OpenCV's DIS optical flow (both directions, forward-backward
  checked); the sparse variant finds, with a Hough transform of matched interest points (``cv2.HoughLinesPointSet``),
  the dominant lines passing near the current centre. The plumbline constraints of all line images are stacked
  and solved as in :func:`~.plumbline.plumbline`; the radial lines are redrawn around each new centre.
- :func:`from_tracks`: pure translation: every point track is the image of a 3D line.

The rectified points of the result are those of a pinhole camera with unknown focal length: give them to the
other selfcal methods (e.g. plane-based or Kruppa self-calibration) for it (section 4.3).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from .._validate import as_point_pairs
from ..errors import DegenerateError, InputError
from ..reasons import Reason
from .model import RadialModel
from .plumbline import plumbline, single_threaded_blas

__all__ = ["from_plane", "from_tracks", "radial_line_images", "hough_line_images"]


def from_tracks(tracks, *, min_points: int = 3, min_extent: float = 10.0, **kw) -> RadialModel:
    """Plumbline calibration from point tracks of a purely translating camera (each track is a line image).

    Parameters
    ----------
    tracks : (V, N, 2) array with NaN where unseen, or a list of (n_i, 2) arrays
        Pixel positions of ``N`` scene points over ``V`` frames.
    min_points, min_extent
        Tracks with fewer visible points, or spanning less than ``min_extent`` px, are dropped.
    **kw
        Passed to :func:`~.plumbline.plumbline` (``model``, ``degree``, ``centre``, ``image_size``, ...).

    Returns
    -------
    RadialModel
        As :func:`~.plumbline.plumbline` (the result core: the centre's ``covariance``, ``stddev`` and
        ``determinacy``; ``rms``, pixels, the Sampson image distance of the track points to their curves;
        ``verdict``, ``warnings``).

    Raises
    ------
    InputError
        Malformed tracks, or fewer than 3 usable ones.
    DegenerateError
        As :func:`~.plumbline.plumbline`: ``Reason.UNDETERMINED_PARAMETER`` (``cx, cy``) when the tracks are
        straight (no distortion to locate the centre with), ``Reason.DEGENERATE_GEOMETRY`` when all are radial.

    Examples
    --------
    >>> from selfcal.simulate import translation_tracks
    >>> T = translation_tracks("3.5mm-fisheye", 40, 15, rng=0)
    >>> m = from_tracks(T, model="polynomial", image_size=(1000, 1000))
    >>> bool(np.hypot(*(m.centre - (512, 523))) < 0.5), m.verdict, sorted(m.stddev)
    (True, <Verdict.GOOD: 'good'>, ['cx', 'cy'])

    A translating pinhole camera draws straight tracks: nothing locates the distortion centre.

    >>> from selfcal.simulate import RadialCamera
    >>> pinhole = RadialCamera("pinhole", "pinhole", 800.0, (), (500.0, 500.0), np.deg2rad(50))
    >>> from_tracks(translation_tracks(pinhole, 25, 12, step=0.15, rng=0), model="polynomial",
    ...             image_size=(1000, 1000))
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the data do not determine cx (...), cy (...): the line images show no ...
    """
    if isinstance(tracks, np.ndarray) or not isinstance(tracks, (list, tuple)):
        try:
            T = np.asarray(tracks, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(
                f"tracks must be a (V, N, 2) array or a list of (n_i, 2) arrays: {exc}"
            ) from None
        if T.ndim != 3 or T.shape[2] != 2:
            raise InputError(f"tracks must have shape (V, N, 2), got {T.shape}")
        if np.isinf(T).any():
            raise InputError("tracks contain infinite values (use NaN for unseen)")
        tracks = [T[:, j][np.all(np.isfinite(T[:, j]), axis=1)] for j in range(T.shape[1])]
    lines = []
    for t in tracks:
        t = np.asarray(t, dtype=np.float64)
        if t.ndim == 2 and t.shape[0] >= min_points and np.hypot(*np.ptp(t, axis=0)) >= min_extent:
            lines.append(t)
    if len(lines) < 3:
        raise InputError(
            f"only {len(lines)} tracks have >= {min_points} points over >= {min_extent} px; need 3"
        )
    return plumbline(lines, **kw)


def _sample_flow(flow: np.ndarray, x: np.ndarray) -> np.ndarray:
    m = x.astype(np.float32)
    fx = cv2.remap(flow[..., 0], m[:, 0:1], m[:, 1:2], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    fy = cv2.remap(flow[..., 1], m[:, 0:1], m[:, 1:2], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.column_stack([fx.ravel(), fy.ravel()]).astype(np.float64)


def radial_line_images(
    centre,
    flow12: np.ndarray,
    flow21: np.ndarray,
    *,
    n_radial: int = 24,
    spacing: float = 8.0,
    fb_tol: float = 0.3,
) -> list[np.ndarray]:
    """Line images in image 2 of ``n_radial`` radial lines through ``centre`` in image 1.

    ``flow12`` (``(h, w, 2)``, image 1 -> 2) gives the matches, ``flow21`` the forward-backward check: points
    whose round trip misses by more than ``fb_tol`` px, or that leave image 2, are dropped."""
    h, w = flow12.shape[:2]
    c = np.asarray(centre, dtype=np.float64)
    R = np.hypot(w, h)
    t = np.arange(-R, R, spacing)
    out = []
    for phi in np.arange(n_radial) * np.pi / n_radial:
        x1 = c + t[:, None] * [np.cos(phi), np.sin(phi)]
        x1 = x1[(x1[:, 0] >= 0) & (x1[:, 0] <= w - 1) & (x1[:, 1] >= 0) & (x1[:, 1] <= h - 1)]
        if len(x1) < 10:
            continue
        x2 = x1 + _sample_flow(flow12, x1)
        inside = (x2[:, 0] >= 0) & (x2[:, 0] <= w - 1) & (x2[:, 1] >= 0) & (x2[:, 1] <= h - 1)
        x1, x2 = x1[inside], x2[inside]
        if len(x2) < 10:
            continue
        back = x2 + _sample_flow(flow21, x2)
        ok = np.hypot(*(back - x1).T) < fb_tol
        if ok.sum() >= 10:
            out.append(x2[ok])
    return out


def hough_line_images(
    centre, x1: np.ndarray, x2: np.ndarray, *, n_lines: int = 24, rho_tol: float = 3.0, min_votes: int = 8
) -> list[np.ndarray]:
    """Line images in image 2 from matched interest points ``x1 -> x2``: a Hough transform of ``x1``
    (``cv2.HoughLinesPointSet``) restricted to lines passing within ``rho_tol`` px of ``centre``; the matches
    in image 2 of the points on each of the ``n_lines`` strongest lines (at least ``min_votes`` points)."""
    c = np.asarray(centre, dtype=np.float64)
    p = (x1 - c).astype(np.float32).reshape(-1, 1, 2)
    # rho cells as wide as the tolerance: the votes of a band of points count together
    res = cv2.HoughLinesPointSet(
        p, 4 * n_lines, max(3, min_votes // 2), -rho_tol, rho_tol, rho_tol, 0.0, np.pi, np.pi / 180
    )
    if res is None:
        return []
    res = res.reshape(-1, 3)  # votes, rho, theta
    out, used = [], []
    for _, rho, theta in res[np.argsort(-res[:, 0])]:
        if any(abs(np.angle(np.exp(2j * (theta - u)))) < np.deg2rad(2) for u in used):
            continue  # the same line found at a neighbouring (rho, theta) cell
        n = np.array([np.cos(theta), np.sin(theta)])
        on = np.abs((x1 - c) @ n - rho) < rho_tol
        if on.sum() >= min_votes:
            out.append(x2[on])
            used.append(theta)
        if len(out) == n_lines:
            break
    return out


def _gray(img, name):
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = cv2.cvtColor(a.astype(np.uint8), cv2.COLOR_BGR2GRAY)
    if a.ndim != 2 or a.size == 0:
        raise InputError(f"{name} must be a grayscale or BGR image, got shape {a.shape}")
    if a.dtype != np.uint8:
        raise InputError(f"{name} must be uint8, got {a.dtype}")
    return a


def _sparse_matches(g1, g2, max_corners=4000):
    p1 = cv2.goodFeaturesToTrack(g1, max_corners, 0.005, 5)
    if p1 is None or len(p1) < 20:
        raise DegenerateError(
            "too few interest points in image 1 (is the plane textured?)", code=Reason.TOO_FEW
        )
    p2, st, _ = cv2.calcOpticalFlowPyrLK(g1, g2, p1, None, winSize=(21, 21), maxLevel=4)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(g2, g1, p2, None, winSize=(21, 21), maxLevel=4)
    ok = (st.ravel() == 1) & (st2.ravel() == 1) & (np.hypot(*(back - p1).reshape(-1, 2).T) < 1.0)
    return p1.reshape(-1, 2)[ok].astype(np.float64), p2.reshape(-1, 2)[ok].astype(np.float64)


def from_plane(
    image1=None,
    image2=None,
    *,
    matches=None,
    method: str = "dense",
    model: str = "discrete",
    degree: int = 6,
    centre=None,
    image_size: tuple[int, int] | None = None,
    n_radial: int = 24,
    grid_radius: float = 60.0,
    grid_step: float = 20.0,
    tol: float = 0.5,
    **kw,
) -> RadialModel:
    """Self-calibrate the radial model from two views of a textured plane (section 5 of the paper).

    Parameters
    ----------
    image1, image2 : uint8 images (grayscale or BGR), same size
        The two views; with ``method="dense"`` matched by DIS optical flow, with ``"sparse"`` by interest points
        tracked with pyramidal Lucas–Kanade.
    matches : (x1, x2), optional
        Point matches ``(N, 2)`` each instead of images (the sparse Hough variant); needs ``image_size`` or
        ``centre``.
    model, degree, centre, **kw
        As :func:`~.plumbline.plumbline` (the centre defaults to the image centre).
    n_radial : int
        Radial lines (dense) or Hough lines (sparse) drawn in each image.
    grid_radius, grid_step, tol
        The centre search: a grid of step ``grid_step`` px within ``grid_radius`` px of the initial centre, then
        a compass search down to ``tol`` px; each candidate gets its own radial lines.

    Returns
    -------
    RadialModel
        As :func:`~.plumbline.plumbline` at the centre found (``rms`` in pixels: the Sampson image distance of
        the final line images to their curves), ``source`` naming the variant used. The centre is found by a
        search over candidate line images, not a least-squares fit, so it has no covariance: ``stddev`` and
        ``determinacy`` are ``{}``.

    Raises
    ------
    InputError
        Malformed images or matches, or neither given.
    DegenerateError
        ``Reason.TOO_FEW``: too few interest points, or fewer than 3 line images through any candidate centre
        (too little texture).

    Examples
    --------
    >>> from selfcal.simulate import plane_two_views
    >>> s = plane_two_views("3.5mm-fisheye", rotation_deg=15, translation=0.5, grid_step=6, rng=1)
    >>> m = from_plane(matches=(s.x1, s.x2), image_size=(1000, 1000), model="polynomial")
    >>> bool(np.hypot(*(m.centre - (512, 523))) < 10)  # 7.6 px: the plane variant is less precise than lines
    True

    A blank plane has no texture to match:

    >>> blank = np.zeros((64, 64), np.uint8)
    >>> from_plane(blank, blank, method="sparse")
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: too few interest points in image 1 (is the plane textured?)
    """
    if method not in ("dense", "sparse"):
        raise InputError(f"method must be 'dense' or 'sparse', got {method!r}")
    if matches is not None:
        if image1 is not None or image2 is not None:
            raise InputError("give either images or matches, not both")
        x1, x2 = as_point_pairs(*matches, min_count=30)
        method = "sparse"
        if centre is None and image_size is None:
            raise InputError("with matches, give image_size or centre")
        flows = None
    else:
        if image1 is None or image2 is None:
            raise InputError("give two images (image1, image2) or matches=(x1, x2)")
        g1, g2 = _gray(image1, "image1"), _gray(image2, "image2")
        if g1.shape != g2.shape:
            raise InputError(f"the images differ in size: {g1.shape} and {g2.shape}")
        image_size = (g1.shape[1], g1.shape[0])
        if method == "dense":
            dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
            flows = (dis.calc(g1, g2, None), dis.calc(g2, g1, None))
        else:
            x1, x2 = _sparse_matches(g1, g2)
            flows = None
    c0 = (
        (np.asarray(image_size, dtype=np.float64) - 1) / 2
        if centre is None
        else np.asarray(centre, np.float64)
    )

    def lines_at(c):
        if flows is not None:
            ls = radial_line_images(c, flows[0], flows[1], n_radial=n_radial)
            return ls + radial_line_images(c, flows[1], flows[0], n_radial=n_radial)
        return hough_line_images(c, x1, x2, n_lines=n_radial) + hough_line_images(c, x2, x1, n_lines=n_radial)

    def fit_at(c, kind):
        """Fixed-centre fit on the lines through ``c``, refitted once without points whose angle residual
        exceeds 3x the median (optical-flow outliers)."""
        ls = lines_at(c)
        if len(ls) < 3:
            return None, 0
        try:
            m = plumbline(ls, model=kind, degree=degree, centre=c, centre_search="none", **kw)
            lim = 3 * np.median(np.concatenate(m.line_residuals)) + 1e-12
            ls = [p[res < lim] for p, res in zip(ls, m.line_residuals, strict=True) if (res < lim).sum() >= 5]
            m = plumbline(ls, model=kind, degree=degree, centre=c, centre_search="none", **kw)
        except (InputError, DegenerateError):
            return None, 0
        return m, sum(len(p) for p in ls)

    def score(c):
        m, n = fit_at(c, "polynomial")
        return np.inf if m is None else m.cost / n

    # The radial lines are only line images when drawn through the true centre, so each candidate centre gets
    # its own lines and fixed-centre fit, scored by the mean squared angle (the exhaustive search of section
    # 4.2): a coarse grid, then a compass search down to ``tol``.
    g = np.arange(-grid_radius, grid_radius + 1e-9, grid_step)
    nodes = c0 + np.array([(a, b) for a in g for b in g if np.hypot(a, b) <= grid_radius + 1e-9])
    with single_threaded_blas():
        costs = np.array([score(p) for p in nodes])
    if not np.isfinite(costs).any():
        raise DegenerateError(
            "fewer than 3 line images found through any candidate centre (too little texture)",
            code=Reason.TOO_FEW,
        )
    c = nodes[int(np.argmin(costs))]
    C, path, step = float(costs.min()), [c0, c], grid_step / 2
    ring = np.column_stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)])
    while step >= tol:
        cand = c + step * ring
        cs = np.array([score(p) for p in cand])
        k = int(np.argmin(cs))
        if cs[k] < C:
            c, C = cand[k], float(cs[k])
            path.append(c)
        else:
            step /= 2
    result = fit_at(c, model)[0]
    if result is None:
        raise DegenerateError(
            "fewer than 3 line images found through the estimated centre", code=Reason.TOO_FEW
        )
    return replace(
        result,
        centre_path=np.array(path),
        cost_history=(C,),
        source=f"plane ({method}): grid + compass search of the centre, {len(nodes)} + {len(path) - 2} moves",
    )
