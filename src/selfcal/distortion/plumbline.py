"""Plumbline calibration (Tardif–Sturm–Roy, section 4): owns the public entry point :func:`plumbline`, which
checks the input, prepares the lines and the constraints of eq. (4) (:mod:`.lines`) and searches the distortion
centre (:mod:`.centre`); builds on both and on :mod:`.refine`.

Internally every length is divided by a scale ``s`` (the largest distance of a point from the initial centre),
so ``f(0) = 1`` there; the returned model is in pixels with ``f(0) = s`` — the focal length is not determined by
lines (section 4.3), call :meth:`RadialModel.with_focal` once it is known.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from .._validate import as_points, check_choice
from ..errors import InputError
from .centre import UNCERTAINTIES, search_centre
from .lines import MODELS, prepare_lines
from .model import RadialModel

__all__ = ["plumbline", "single_threaded_blas"]


def single_threaded_blas():
    """Context limiting BLAS to one thread: these small dense solves run many times, and threaded BLAS only
    oversubscribes the cores."""
    return threadpool_limits(limits=1, user_api="blas")


def plumbline(
    lines,
    *,
    model: str = "discrete",
    degree: int = 6,
    centre=None,
    image_size: tuple[int, int] | None = None,
    centre_search: str = "alternate",
    grid_radius: float = 60.0,
    grid_step: float = 10.0,
    smoothness: float = 1e2,
    max_iter: int = 50,
    tol: float = 1e-3,
    refine: bool = True,
    search_step: float = 4.0,
    min_separation: float | None = None,
    max_triplets: int = 400,
    rng=0,
    uncertainty: str = "jackknife",
) -> RadialModel:
    """Calibrate a general radially symmetric camera from line images (Tardif–Sturm–Roy, section 4).

    Parameters
    ----------
    lines : list of (n_i, 2) arrays
        Pixel images of collinear scene points (OpenCV pixel convention), ``n_i >= 3`` each.
    model : {"discrete", "polynomial", "even"}
        Eq. (2) one sample per pixel of radius, eq. (1) of degree ``degree``, or eq. (1) with the even powers
        only (``f'(0) = 0``, as a smooth lens has: the division model and its higher terms; the odd powers let
        f bend where no line point constrains it, e.g. 20 % of f(0) near the centre of edge chains that keep
        away from it). Returned as a polynomial model.
    degree : int
        Polynomial degree (also used by the grid search of the discrete model). Default 6.
    centre : (2,) array, optional
        Initial (or, with ``centre_search="none"``, fixed) distortion centre; default the image centre
        ``((w-1)/2, (h-1)/2)`` if ``image_size`` is given, else the middle of the points' bounding box.
    centre_search : {"alternate", "grid", "none"}
        ``"alternate"``: section 4.2's alternation (f by eq. 4, then the centre by the linearised eq. 6),
        each step accepted only if it lowers the geometric cost (else halved); ``"grid"``: exhaustive search on
        a grid of step ``grid_step`` px within ``grid_radius`` px of the initial centre (vectorised, polynomial
        f), then the alternation from the best node; ``"none"``: keep ``centre``.
    smoothness : float
        Weight of the second-difference term of the discrete model (relative to the data term). Default 1e2.
    max_iter, tol
        Alternation limits: at most ``max_iter`` centre updates, stop when one moves less than ``tol`` px.
    refine : bool
        Polynomial (or even) model with a centre search: finish with a non-linear refinement of the centre and the
        coefficients on the Sampson image distance of the points to their lines' curves (:mod:`.refine`,
        ``scipy.optimize.least_squares``), started from the linear solution, the centre kept within 10 px of
        it. ``False`` returns the paper's linear solution. Default True; ignored for the discrete model.
    search_step : float
        Sample spacing (px) of the discrete f while the centre is searched (the final f has one sample per
        pixel, eq. 2); the smoothness prior is scaled to be the same. Default 4.
    min_separation, max_triplets, rng
        Triplet selection (see :func:`prepare_lines`).
    uncertainty : {"jackknife", "curvature"}
        The centre's covariance: from the curvature of the geometric cost (every point's residual taken as
        independent noise), and, with ``"jackknife"`` (the default) on the refined polynomial (or even) model,
        at least the delete-a-group jackknife over the lines (8 groups, each left out in turn and the centre
        refined again): edge chains share their errors along their length, and a chain that is not quite a
        line image pulls the centre its own way, which the curvature does not see (measured on
        ``OcamCalib/image.jpg``: the curvature said ±3.5 px for a centre 75 px off). Costs 8 refinements.

    Returns
    -------
    RadialModel
        The model with the result core (see :class:`RadialModel`): with a centre search, ``covariance``,
        ``stddev`` and ``determinacy`` of ``("cx", "cy")`` (see ``uncertainty``; ``{}``
        with ``centre_search="none"``); ``rms`` in pixels, the RMS first-order (Sampson) image distance of the
        points to the curves their lines' best planes project to; ``verdict`` (``WEAK`` when the centre is
        weakly determined) and ``warnings``; beside them ``line_residuals`` (angles, radians, per line),
        ``cost`` (their sum of squares), ``cost_history`` (the search's cost at each step: the sum of squared
        Sampson image distances, normalised units), ``centre_path`` and ``source`` (the search used).
        ``f(0)`` is the normalising scale (see the module docstring): the focal length itself is not
        determined by lines.

    Raises
    ------
    InputError
        Malformed lines (fewer than 3 points, NaN), fewer lines or points than the unknowns need.
    DegenerateError
        ``Reason.DEGENERATE_GEOMETRY``: all lines radial (through the centre);
        ``Reason.UNDETERMINED_PARAMETER`` (parameters ``cx, cy``): a centre search on lines showing no
        measurable distortion, the centre's standard deviation over 10 % of the image's longer side
        (:mod:`selfcal.determinacy`; without ``image_size`` the points' bounding box stands in for the image);
        ``Reason.TOO_FEW``: too few lines for the discrete f.

    Examples
    --------
    >>> from selfcal.simulate import random_lines
    >>> s = random_lines("3.5mm-fisheye", 11, 60, rng=0)
    >>> m = plumbline(s.lines, model="polynomial", image_size=(1000, 1000))
    >>> bool(np.hypot(*(m.centre - s.camera.centre)) < 0.1), m.verdict, bool(m.rms < 1e-3)
    (True, <Verdict.GOOD: 'good'>, True)

    Straight line images (a pinhole camera) cannot locate the distortion centre:

    >>> from selfcal.simulate import RadialCamera
    >>> pinhole = RadialCamera("pinhole", "pinhole", 800.0, (), (500.0, 500.0), np.deg2rad(50))
    >>> plumbline(random_lines(pinhole, 6, 30, rng=1).lines, model="polynomial", image_size=(1000, 1000))
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the data do not determine cx (...), cy (...): the line images show no ...
    """
    check_choice(model, MODELS, "model")
    if not (isinstance(degree, (int, np.integer)) and 1 <= degree <= 12):
        raise InputError(f"degree must be an integer in [1, 12], got {degree!r}")
    if centre_search not in ("alternate", "grid", "none"):
        raise InputError(f"centre_search must be 'alternate', 'grid' or 'none', got {centre_search!r}")
    if not (np.isfinite(search_step) and 0 < search_step <= 64):
        raise InputError(f"search_step must be in (0, 64] px, got {search_step}")
    if not (np.isfinite(smoothness) and smoothness >= 0):
        raise InputError(f"smoothness must be >= 0, got {smoothness}")
    check_choice(uncertainty, UNCERTAINTIES, "uncertainty")
    ls = prepare_lines(lines, min_separation=min_separation, max_triplets=max_triplets, rng=rng)
    searching = centre_search != "none"
    min_lines = 3 if searching else 2
    if ls.n_lines < min_lines:
        raise InputError(
            f"{ls.n_lines} line(s) given; at least {min_lines} are needed "
            f"({'with' if searching else 'without'} a distortion-centre search)"
        )
    unknowns = degree + (2 if searching else 0)
    if ls.triplets.shape[0] < unknowns:
        raise InputError(
            f"only {ls.triplets.shape[0]} usable point triplets (points too close together); {unknowns} unknowns"
        )
    if centre is not None:
        c0 = as_points(np.reshape(np.asarray(centre, dtype=np.float64), (1, -1)), "centre")[0]
    elif image_size is not None:
        c0 = (np.asarray(image_size, dtype=np.float64) - 1) / 2
    else:
        c0 = (ls.points.min(axis=0) + ls.points.max(axis=0)) / 2
    with single_threaded_blas():
        return search_centre(
            ls,
            c0,
            model=model,
            degree=int(degree),
            search=centre_search,
            grid_radius=float(grid_radius),
            grid_step=float(grid_step),
            smoothness=float(smoothness),
            max_iter=int(max_iter),
            tol=float(tol),
            refine=bool(refine),
            search_step=float(search_step),
            image_size=image_size,
            uncertainty=uncertainty,
        )
