"""``selfcal.kruppa.calibrate``: the one entry point to Kruppa self-calibration of a moving camera with constant
intrinsics (section 3 of Luong & Faugeras 1997): continuation with no initial guess, least squares over all
displacements, the iterated extended Kalman filter, or ``"auto"`` (continuation, then least squares); the
degeneracy checks; and the result type."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import check_choice
from ..camera import Intrinsics
from ..determinacy import Determinacy, parameters_at, principal_point_inside, relative_stddev, verdict_from
from ..errors import DegenerateError, InputError
from ..reasons import Note, Reason
from ..records import Verdict, stddev_from
from .continuation import Candidate, solve_continuation
from .fundamentals import validate_fundamentals
from .identifiability import check_determined, check_identifiable
from .kalman import KruppaFilter
from .models import model_for
from .normalization import normalization
from .optimize import solve_optimize, stacked_errors

__all__ = ["KruppaResult", "calibrate", "METHODS"]

METHODS = ("auto", "continuation", "optimize", "kalman")


@dataclass(frozen=True)
class KruppaResult:
    """Self-calibration from fundamental matrices.

    Attributes
    ----------
    intrinsics : Intrinsics
        The estimate (pixels; zero skew for ``zero_skew``, a fixed principal point and the Kalman filter).
    covariance : (p, p) array or None
        Covariance of ``parameter_names`` (pixels, radians): from the least-squares Jacobian, the Kalman
        filter's state covariance, or for continuation the spread of the voted roots; ``None`` where none can
        be estimated (a minimal problem without covariances of ``F``, a single voting system).
    parameter_names : tuple of str
        Among ``alpha_u, alpha_v, u0, v0, theta`` (eq. 3).
    stddev : dict
        Standard deviation per parameter name (pixels, radians for theta); ``{}`` without a covariance.
    rms : None
        Always ``None``: the Kruppa equations have no residual in pixels (see ``residual``, dimensionless).
    determinacy : dict
        Parameter name -> :class:`selfcal.determinacy.Determinacy` (``{}`` without a covariance); the lengths'
        scale is the image's longer side, or the normalisation's scale where the image size is not given.
    verdict : Verdict
        ``WEAK`` when a parameter is weak or undetermined, ``IMPLAUSIBLE`` when the principal point is outside
        the image (``image_size`` given), else ``GOOD``.
    warnings : tuple of Note
        A ``Reason.WEAK_PARAMETER`` note naming the weak or undetermined parameters; a ``Reason.FALLBACK`` note
        when ``"auto"`` started from the default guess.
    candidates : tuple of Candidate
        Every admissible root of the continuation systems with its vote count (empty for other methods).
    residual : float
        RMS of the proportionality errors ``k/|k| - k'/|k'|`` (dimensionless, normalised coordinates) over all
        displacements at the estimate.
    residuals : (D,) array
        Per displacement of ``Fs``, the norm of its proportionality error at the estimate (what the report draws).
    method : str
        What ran, e.g. ``"continuation+optimize"``.
    displacements : tuple of int
        Indices into ``Fs`` of the displacements used.
    singular_values : (p,) array
        Of the linearised constraints at the estimate (see :func:`selfcal.kruppa.identifiability`).
    """

    intrinsics: Intrinsics
    covariance: np.ndarray | None
    parameter_names: tuple[str, ...]
    stddev: dict = field(default_factory=dict)
    rms: float | None = None
    determinacy: dict = field(default_factory=dict)
    verdict: Verdict = Verdict.GOOD
    warnings: tuple[Note, ...] = ()
    candidates: tuple[Candidate, ...] = ()
    residual: float = float("nan")
    residuals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    method: str = ""
    displacements: tuple[int, ...] = ()
    singular_values: np.ndarray = field(default_factory=lambda: np.zeros(0))


def calibrate(
    Fs,
    *,
    method: str = "auto",
    zero_skew: bool = False,
    image_size=None,
    init: Intrinsics | None = None,
    covariances=None,
    principal_point=None,
    rng=None,
) -> KruppaResult:
    """Intrinsics of a camera with constant parameters from the fundamental matrices of its displacements.

    Parameters
    ----------
    Fs : sequence of (3, 3) arrays
        One fundamental matrix per displacement, ``x2^T F x1 = 0`` (pixels, OpenCV convention); any scale.
        The displacements need not form a sequence.
    method : {"auto", "continuation", "optimize", "kalman"}
        ``"continuation"``: all roots of the Kruppa systems of the first three displacements (two with
        ``zero_skew``), vote, average (section 3.2). ``"optimize"``: least squares over all displacements from
        ``init`` or the paper's default guess (section 3.3). ``"kalman"``: the IEKF over the displacements in
        order, from ``init`` or else from the minimisation over the first three (zero skew). ``"auto"``:
        ``init`` if given, else continuation (the default guess when it finds no admissible root), then least
        squares over all displacements.
    zero_skew : bool
        Orthogonal pixel axes (``theta = pi/2``): 4 parameters, two displacements suffice.
    image_size : (width, height), optional
        Improves the conditioning (coordinates are normalised by it) and sets the default guess.
    init : Intrinsics, optional
        Initial guess for ``"optimize"``, ``"kalman"`` and ``"auto"``.
    covariances : sequence of (9, 9) arrays (or None entries), optional
        Covariance of each ``vec(F)`` (row-major, for ``F`` as given): weights the least squares and feeds the
        Kalman filter.
    principal_point : (u0, v0), optional
        Fix the principal point (``"optimize"``/``"auto"``: the two parameters ``alpha_u, alpha_v``).
    rng : numpy.random.Generator, int or None
        Seeds the homotopy (``None``: fixed seed).

    Returns
    -------
    KruppaResult

    Raises
    ------
    InputError
        Malformed input: not a 3x3 finite matrix, not rank 2, unknown method, bad covariance shape.
    DegenerateError
        Fewer displacements than the model needs; a pure translation (antisymmetric ``F``); a pure rotation
        (zero ``F``); two equal (or mutually inverse) displacements; no admissible root (continuation); or a set of displacements
        that leaves parameters undetermined (named, from the singular values of the constraint Jacobian, or,
        with noise, a standard deviation beyond the image scale: :func:`selfcal.kruppa.check_determined`).
        With ``covariances``, "antisymmetric" and "equal" are chi-square tests against the noise of ``F``
        (an estimated ``F`` is never exactly either); without them only exact data are recognised.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import displacements
    >>> from selfcal.kruppa import calibrate
    >>> Fs = [s.F for s in displacements(np.random.default_rng(1), 4)]
    >>> res = calibrate(Fs, image_size=(512, 512))
    >>> res.method, [round(float(v), 3) for v in res.intrinsics.params[:4]]
    ('continuation+optimize', [640.125, 943.695, 246.096, 255.648])

    A displacement repeated (here as its inverse, ``F^T``) adds no equation, and three are needed:

    >>> calibrate([Fs[0], Fs[1], Fs[0].T])
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: displacements 0 and 2 are the same (one is the inverse of the other, F ~ F^T): they give only two independent equations

    The code says why, for a program: ``exc.code is Reason.REPEATED_DISPLACEMENT``.
    """
    check_choice(method, METHODS, "method")
    if init is not None and not isinstance(init, Intrinsics):
        raise InputError(f"init must be an Intrinsics, got {type(init).__name__}")
    Fv, covs = validate_fundamentals(Fs, covariances)
    if method == "kalman":
        zero_skew = True
    model = model_for(zero_skew, principal_point)
    if len(Fv) < model.min_displacements:
        raise DegenerateError(
            f"{len(Fv)} displacement(s) given; the model {', '.join(model.names)} needs at least "
            f"{model.min_displacements} (each displacement gives two independent Kruppa equations"
            + (", eq. 15 a third)" if model.size == 4 else ")"),
            code=Reason.TOO_FEW,
        )
    if principal_point is not None and method in ("continuation", "kalman"):
        raise InputError(f"principal_point is supported by 'optimize' and 'auto', not {method!r}")
    common = dict(zero_skew=zero_skew, image_size=image_size)
    candidates: tuple[Candidate, ...] = ()
    cov = None
    notes: list[Note] = []
    used = tuple(range(len(Fv)))
    if method == "continuation":
        cont = solve_continuation(Fv, rng=rng, **common)
        cam, cov, candidates, used, label = (
            cont.intrinsics,
            cont.covariance,
            cont.candidates,
            cont.displacements,
            method,
        )
    elif method == "kalman":
        cam, cov, label = _kalman(Fv, covs, init, image_size)
    else:
        label = "optimize"
        start = init
        if method == "auto" and init is None and principal_point is None:
            try:
                cont = solve_continuation(Fv, rng=rng, **common)
                start, candidates, label = cont.intrinsics, cont.candidates, "continuation+optimize"
            except DegenerateError as exc:
                if exc.code is not Reason.NO_ADMISSIBLE_ROOT:
                    raise
                label = "default-guess+optimize (continuation found no admissible root)"
                notes.append(
                    Note(Reason.FALLBACK, f"{exc}; the least squares started from the default guess")
                )
        opt = solve_optimize(Fv, init=start, principal_point=principal_point, covariances=covs, **common)
        cam, cov = opt.intrinsics, opt.covariance
    ident = check_identifiable([Fv[i] for i in used], cam, principal_point=principal_point, **common)
    norm = normalization(Fv, image_size)
    # The lengths' scale: the image's longer side (the normalisation's scale), known or estimated.
    scale_size = (norm.scale, norm.scale)
    values = cam.to_paper()
    levels = check_determined(
        cov, model.names, scale_size, values=values, singular_values=ident.singular_values
    )
    stddev = stddev_from(cov, model.names)
    weak = parameters_at(levels, Determinacy.WEAK)
    if weak:
        notes.append(
            Note(
                Reason.WEAK_PARAMETER,
                "the displacements determine "
                + ", ".join(
                    f"{n} poorly (±{stddev[n]:.3g} {'rad' if n == 'theta' else 'px'}, "
                    f"{100 * relative_stddev(n, stddev[n], values[n], scale_size):.1f} %)"
                    for n in weak
                ),
                parameters=weak,
            )
        )
    mn = model.normalized(norm)
    raw = stacked_errors(mn.params(norm.to_normalized(cam)), [norm.fundamental(F) for F in Fv], mn)
    return KruppaResult(
        intrinsics=cam,
        covariance=cov,
        parameter_names=model.names,
        stddev=stddev,
        rms=None,
        determinacy=levels,
        verdict=verdict_from(
            {n: Determinacy.WEAK for n in weak},
            implausible=image_size is not None and not principal_point_inside(cam, image_size),
        ),
        warnings=tuple(notes),
        candidates=candidates,
        residual=float(np.sqrt(np.mean(raw**2))),
        residuals=np.linalg.norm(raw.reshape(-1, 3), axis=1),
        method=label,
        displacements=used,
        singular_values=ident.singular_values,
    )


def _kalman(Fv, covs, init, image_size):
    label = "kalman"
    if init is None:
        if len(Fv) < 3:
            raise DegenerateError(
                "the Kalman filter needs an init or three displacements to initialise from",
                code=Reason.TOO_FEW,
            )
        first = solve_optimize(Fv[:3], zero_skew=True, image_size=image_size, covariances=covs[:3])
        init, P0, rest = first.intrinsics, first.covariance, range(3, len(Fv))
        label = "optimize(3)+kalman"
    else:
        P0, rest = None, range(len(Fv))
    kf = KruppaFilter(
        init, P0 if P0 is not None and np.all(np.linalg.eigvalsh(P0) > 0) else None, image_size=image_size
    )
    for i in rest:
        kf.update(Fv[i], covs[i])
    return kf.intrinsics, kf.covariance, label
