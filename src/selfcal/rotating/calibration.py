"""``calibrate``: per-frame intrinsics and rotations of a camera rotating about its centre, from the homographies
between frame 0 and every other frame (Seo & Hong 1999), with the models of :mod:`selfcal.rotating.params`,
the principal-point search of :mod:`selfcal.rotating.search` and the refinement of :mod:`selfcal.rotating.refine`.

Convention: ``Hs[k-1]`` maps frame 0 to frame k, ``x_k ~ H_k x_0``, ``H_k = K_k R_k K_0^-1`` (eq. 1); a camera maps
a world point ``X`` to ``x ~ K_k R_k X`` (frame 0 is the world frame, ``R_0 = I``); pixels as OpenCV.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_image_size, as_matrices, as_matrix, as_point_pairs, check_choice
from ..camera import Intrinsics
from ..determinacy import Determinacy, assess, describe, kind_of, parameters_at, verdict_from
from ..errors import DegenerateError, InputError, SelfCalError
from ..lens import LensModel, undistort_pixels
from ..linalg import project_to_so3, rotvec_from_rotation
from ..reasons import Note, Reason
from ..records import Verdict, stddev_from
from ..twoview.homography import homography_dlt
from .constant import constant_diac
from .equations import conditioner, orthogonality_error
from .lens_fit import LENS_OPTIONS, VARIATION_OPTIONS, ZOOM_MIN, fit_lens
from .params import (
    MIN_HOMOGRAPHIES,
    MODELS,
    matrices_from_params,
    matrix_derivatives,
    parameter_names,
    params_from_matrices,
)
from .refine import refine as _refine
from .search import axis_row_weights, search_principal_points, solve_at

__all__ = ["RotatingResult", "calibrate", "chain_from_first", "MODELS", "MIN_HOMOGRAPHIES"]

SEARCHES = ("lm", "area")
REFINEMENTS = ("auto", "none", "transfer", "weighted", "ml")
# Rotations whose axes leave a parameter determined by less than this (degrees of the relevant rotation-vector
# components, largest over the frames) are treated as the degenerate rotations of sections 4 and 5.
DEGENERATE_DEG = 0.5
# Focal lengths below this fraction of max(w, h) (a field of view over 157 degrees) are not a pinhole camera's.
MIN_FOCAL = 0.1


@dataclass(frozen=True)
class RotatingResult:
    """Per-frame calibration of a rotating camera (frame 0 first).

    Attributes
    ----------
    intrinsics : tuple of :class:`~selfcal.Intrinsics`, one per frame (N + 1).
    rotations : (N + 1, 3, 3) ``R_k`` (frame 0 -> frame k camera coordinates), ``R_0 = I``, in SO(3).
    error : the orthogonality error ``E`` of eq. (8) at the final estimate (conditioned coordinates).
    rms : residual RMS in pixels of the refinement: for ``"ml"`` the pixel-noise estimate
        ``sqrt(SSR / (m - n))`` of the reprojection residuals of the matches; for ``"transfer"`` the RMS
        transfer distance (pixels) of a grid of frame-0 points between the model's and the given homographies;
        for ``"weighted"`` the RMS of the whitened homography entries (unitless, about 1 when the model holds);
        0.0 when ``refinement == "none"``.
    covariance : (P, P) first-order covariance of the model parameters (pixels), ordered as
        ``parameter_names``; ``None`` when the refinement gives none (``"none"``, ``"transfer"``).
    parameter_names : names of the model's parameters, e.g. ``("cx", "cy", "f[0]", "f[1]")``.
    stddev : dict name -> standard deviation (pixels) from ``covariance``; ``{}`` without one.
    frame_stddev : one dict per frame, the standard deviations (pixels) of its ``fx, fy, cx, cy`` from
        ``covariance`` through ``dK/dp`` (first order; :func:`selfcal.rotating.params.matrix_derivatives`): the
        model's own for a per-frame parameter, a shared one's for every frame, and for ``"zoom-pp-known-aspect"``
        the principal point ``c + d g_k`` of each frame; ``{}`` per frame without a covariance.
    determinacy : dict name -> :class:`selfcal.determinacy.Determinacy` of every model parameter, by the one
        policy (:func:`selfcal.determinacy.assess`) on ``stddev``; for ``"transfer"`` on the standard deviations
        that 1 px of transfer noise would give (the refinement has no noise estimate); ``{}`` for ``"none"``.
    verdict : :class:`selfcal.records.Verdict`: ``IMPLAUSIBLE`` when a principal point lies outside the image or
        a focal length is below ``MIN_FOCAL * max(w, h)``; else ``INCONSISTENT`` when the refinement's RMS
        (``"ml"``, ``"transfer"``) exceeds ``max_rms`` px — the homographies are not those of a rotating camera
        of this model; else ``WEAK`` when any parameter is ``WEAK`` or worse in ``determinacy`` — the rotations
        barely determine it (e.g. mostly about the optical axis); else ``GOOD``. Degenerate rotations raise.
    warnings : tuple of :class:`selfcal.reasons.Note`, one per reason the verdict is not ``GOOD``
        (``WEAK_PARAMETER`` / ``UNDETERMINED_PARAMETER`` naming the parameters, ``INCONSISTENT``,
        ``IMPLAUSIBLE``).
    model, search, refinement : what was run.
    converged : the final solver reported success.
    lens : :class:`selfcal.lens.LensModel` of frame 0, refined with the intrinsics by ``"ml"`` (``PINHOLE``
        without a lens); its ``reasons`` are the choice's evidence (:class:`selfcal.reasons.Note`, one line per
        candidate; :mod:`selfcal.rotating.lens_fit`). The intrinsics are those of the pinhole behind the lens:
        a matched pixel ``x`` of frame k is ``selfcal.lens.distort_pixels`` of its ray's pinhole pixel (through
        an ``OPENCV_FISHEYE`` lens, the fisheye branch of a wide view, ``K_k [fisheye_project(ray), 1]``: rays
        past 90 degrees too).
    frame_lenses : one :class:`selfcal.lens.LensModel` per frame (all equal unless ``lens_variation`` varies).
    lens_variation : how ``k1`` follows the zoom: ``"shared"``, ``"inverse-focal"`` or ``"per-frame"``
        (:data:`selfcal.rotating.refine.LENS_VARIATIONS`).
    ssr, n_residuals, n_parameters : ``"ml"`` only (else 0): the sum of squared reprojection residuals (px²),
        their number, and the camera and lens parameters fitted (the points' excluded), for comparing models of
        the same matches (e.g. :func:`selfcal.lens.bic_choice`).
    """

    intrinsics: tuple
    rotations: np.ndarray
    error: float
    rms: float
    covariance: np.ndarray | None
    parameter_names: tuple
    model: str
    search: str
    refinement: str
    converged: bool
    stddev: dict = field(default_factory=dict)
    frame_stddev: tuple[dict, ...] = ()
    determinacy: dict = field(default_factory=dict)
    verdict: Verdict = Verdict.GOOD
    warnings: tuple[Note, ...] = ()
    lens: LensModel = LensModel()
    frame_lenses: tuple[LensModel, ...] = ()
    lens_variation: str = "shared"
    ssr: float = 0.0
    n_residuals: int = 0
    n_parameters: int = 0

    @property
    def focal_lengths(self) -> np.ndarray:
        """``(N + 1, 2)`` array of ``(fx, fy)`` per frame."""
        return np.array([[k.fx, k.fy] for k in self.intrinsics])

    def homographies(self) -> np.ndarray:
        """``(N, 3, 3)`` model homographies ``K_k R_k K_0^-1`` (unit Frobenius norm), k = 1..N."""
        K0i = self.intrinsics[0].K_inv
        H = np.array([k.K @ R @ K0i for k, R in zip(self.intrinsics[1:], self.rotations[1:], strict=True)])
        return H / np.linalg.norm(H, axis=(1, 2), keepdims=True)


def _check_homographies(Hs) -> np.ndarray:
    H = np.array(as_matrices(Hs, "Hs", "homographies")).reshape(-1, 3, 3)
    for i, h in enumerate(H):
        s = np.linalg.svd(h, compute_uv=False)
        if s[-1] <= 1e-12 * s[0]:
            raise InputError(f"Hs[{i}] is singular: not a homography between two views of a rotating camera")
    return H


def _check_degenerate(model: str, R: np.ndarray) -> None:
    """Sections 4–5: rotations about the optical axis only leave the scale undetermined; about the x axis only
    alpha (fx), about the y axis only beta (fy), for the models with per-frame aspect."""
    w = np.degrees(np.array([rotvec_from_rotation(r) for r in R[1:]]))
    names = parameter_names(model, len(R))
    if np.abs(w[:, :2]).max() < DEGENERATE_DEG:
        raise DegenerateError(
            "the rotations are about the optical axis only (largest pan/tilt "
            f"{np.abs(w[:, :2]).max():.2f} degrees): the focal lengths are undetermined",
            code=Reason.OPTICAL_AXIS_ROTATION,
            parameters=tuple(n for n in names if kind_of(n) == "focal"),
        )
    if model in ("shared-pp", "varying"):
        if np.abs(w[:, 1:]).max() < DEGENERATE_DEG:
            raise DegenerateError(
                "the rotations are about the x axis only: alpha (fx, the horizontal scale factor) is undetermined",
                code=Reason.OPTICAL_AXIS_ROTATION,
                parameters=tuple(n for n in names if n.startswith("fx[")),
            )
        if np.abs(w[:, [0, 2]]).max() < DEGENERATE_DEG:
            raise DegenerateError(
                "the rotations are about the y axis only: beta (fy, the vertical scale factor) is undetermined",
                code=Reason.OPTICAL_AXIS_ROTATION,
                parameters=tuple(n for n in names if n.startswith("fy[")),
            )


def _check_zoom(model: str, K: np.ndarray) -> None:
    """``"zoom-pp-known-aspect"`` needs a zoom: focal lengths ``K[:, 1, 1]`` spreading by at most
    :data:`selfcal.rotating.lens_fit.ZOOM_MIN` leave every ``g_k = f_k / f_0 - 1`` near 0, and with them the
    principal point's shift along the zoom (``dcx, dcy``) undetermined: refused rather than fitted."""
    if model != "zoom-pp-known-aspect":
        return
    spread = float(K[:, 1, 1].max() / K[:, 1, 1].min() - 1.0)
    if not spread > ZOOM_MIN:
        raise DegenerateError(
            f"the focal lengths spread by {100 * spread:.1f} % (a zoom needs over {100 * ZOOM_MIN:g} %): a fixed "
            "zoom leaves the principal point's shift along it (dcx, dcy) undetermined (model "
            "'shared-pp-known-aspect' shares one principal point)",
            code=Reason.UNDETERMINED_PARAMETER,
            parameters=("dcx", "dcy"),
        )


def _frame_stddev(model, p, aspect, cov, n_frames) -> tuple[dict, ...]:
    """Each frame's standard deviations of ``fx, fy, cx, cy`` (pixels) from the parameters' covariance ``cov``
    (pixels) through ``dK/dp`` at ``p`` (first order; ``dK/dp`` is scale-free, the same in pixels as in
    conditioned units); ``{}`` per frame without a covariance."""
    if cov is None:
        return ({},) * n_frames
    G = matrix_derivatives(model, p, n_frames, aspect)[:, :, [0, 1, 0, 1], [0, 1, 2, 2]]  # (n_p, frames, 4)
    var = np.einsum("pfe,pq,qfe->fe", G, cov, G)
    return tuple(
        {n: float(np.sqrt(max(v, 0.0))) for n, v in zip(("fx", "fy", "cx", "cy"), row, strict=True)}
        for row in var
    )


def _parameter_values(names, intr) -> dict[str, float]:
    """Pixel value of every model parameter (``f[k]`` is frame k's ``fy``; unindexed names are frame 0's); the
    zoom's principal-point shifts ``dcx``, ``dcy`` are no entry of a frame's K and are left out (only a focal
    length's value is a scale, :func:`selfcal.determinacy.assess`)."""
    out = {}
    for n in names:
        base, _, k = n.partition("[")
        if base in ("dcx", "dcy"):
            continue
        K = intr[int(k[:-1]) if k else 0]
        out[n] = float(getattr(K, "fy" if base == "f" else base))
    return out


def _verdict(
    levels, sd, values, image_size, implausible, inconsistent, basis
) -> tuple[Verdict, tuple[Note, ...]]:
    """The verdict and its notes (see :class:`RotatingResult`); ``implausible``/``inconsistent``: the words, or
    ``""`` when the estimate is not; ``basis``: what the standard deviations are for (appended to the notes)."""
    notes = []
    weak = [n for n, lv in levels.items() if lv == Determinacy.WEAK]
    if weak:
        spread = ", ".join(f"{n} ±{sd[n]:.3g} px" for n in weak)
        notes.append(
            Note(Reason.WEAK_PARAMETER, f"the rotations determine {spread} poorly{basis}", tuple(weak))
        )
    bad = parameters_at(levels, Determinacy.UNDETERMINED)
    if bad:
        notes.append(
            Note(
                Reason.UNDETERMINED_PARAMETER,
                "the rotations do not determine " + describe(bad, sd, values, image_size) + basis,
                bad,
            )
        )
    if inconsistent:
        notes.insert(0, Note(Reason.INCONSISTENT, inconsistent))
    if implausible:
        notes.insert(0, Note(Reason.IMPLAUSIBLE, implausible))
    verdict = verdict_from(levels, implausible=bool(implausible), inconsistent=bool(inconsistent))
    return verdict, tuple(notes)


def _check_matches(matches, n) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
    """``[(i, j, x_i, x_j), ...]`` (pixels) of ``matches``: N pairs ``(x0, xk)`` (frames 0 and k = 1..N) or a
    mapping ``{(i, j): (x_i, x_j)}`` of any pairs of the ``n + 1`` frames that reaches every frame."""
    if isinstance(matches, dict):
        out = []
        for key, m in matches.items():
            if not (
                isinstance(key, tuple)
                and len(key) == 2
                and all(isinstance(v, (int, np.integer)) for v in key)
            ):
                raise InputError(f"matches keys must be frame pairs (i, j), got {key!r}")
            i, j = (int(v) for v in key)
            if not (0 <= i <= n and 0 <= j <= n and i != j):
                raise InputError(f"matches pair {key!r}: frames must differ and lie in 0..{n}")
            out.append((i, j, *as_point_pairs(m[0], m[1], min_count=4)))
        unseen = sorted(set(range(n + 1)) - {v for i, j, _, _ in out for v in (i, j)})
        if unseen:
            raise InputError(f"matches give no pair with frame(s) {unseen}")
        return out
    if len(matches) != n:
        raise InputError(
            f"matches must hold one (x0, xk) pair per homography: {n} expected, got {len(matches)}"
        )
    return [(0, k + 1, *as_point_pairs(m[0], m[1], min_count=4)) for k, m in enumerate(matches)]


def chain_from_first(pair_homographies: dict, n_frames: int) -> list[np.ndarray]:
    """``H_k`` (``x_k ~ H_k x_0``, unit norm) of frames k = 1..n_frames-1 along the fewest-hop chain of the
    pairs ``{(i, j): H_ij}`` (``x_j ~ H_ij x_i``), breadth first from frame 0.

    Raises
    ------
    InputError
        a frame the pairs do not connect to frame 0.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.rotating import chain_from_first
    >>> H01, H12 = np.diag([2.0, 2.0, 1.0]), np.diag([1.0, 3.0, 1.0])
    >>> H02 = chain_from_first({(0, 1): H01, (1, 2): H12}, 3)[1]
    >>> bool(np.allclose(H02 / H02[2, 2], np.diag([2.0, 6.0, 1.0])))
    True
    >>> chain_from_first({(0, 1): H01}, 3)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: no chain of matched pairs links frame(s) [2] to frame 0
    """
    links: dict[int, list] = {v: [] for v in range(n_frames)}
    for (i, j), Hij in pair_homographies.items():
        links[i].append((j, Hij))
        links[j].append((i, np.linalg.inv(Hij)))
    H0, queue = {0: np.eye(3)}, [0]
    for u in queue:
        for v, Huv in links[u]:
            if v not in H0:
                H0[v] = Huv @ H0[u]
                H0[v] /= np.linalg.norm(H0[v])
                queue.append(v)
    lost = sorted(set(range(n_frames)) - set(H0))
    if lost:
        raise InputError(f"no chain of matched pairs links frame(s) {lost} to frame 0")
    return [H0[k] for k in range(1, n_frames)]


def calibrate(
    Hs,
    *,
    model: str = "varying",
    image_size: tuple[int, int],
    aspect: float = 1.0,
    search: str = "lm",
    matches=None,
    covariances=None,
    refine: str = "auto",
    window: float = 0.15,
    max_rms: float = 2.0,
    lens: str = "none",
    lens_variation: str = "auto",
) -> RotatingResult:
    """Per-frame intrinsics and rotations of a rotating (and zooming) camera from homographies.

    Parameters
    ----------
    Hs : sequence of N (3, 3) arrays; ``Hs[k-1]`` maps frame 0 to frame k (``x_k ~ H_k x_0``, eq. 1).
    model : ``"varying"`` (everything but the skew varies, sections 3 and 6, N >= 4), ``"varying-known-aspect"``
        (per-frame focal and principal point, ``fx = aspect * fy``, N >= 2), ``"zoom-pp-known-aspect"`` (per-frame
        focal, ``fx = aspect * fy``, the principal point following the zoom linearly in the focal length,
        :mod:`selfcal.rotating.params`, N >= 2; a fixed zoom refuses), ``"shared-pp"`` (one
        principal point shared by every frame and estimated, per-frame scale factors, section 5, N >= 2),
        ``"shared-pp-known-aspect"`` (the shared principal point, ``fx = aspect * fy``, section 4, N >= 1) or
        ``"constant"`` (Hartley's constant K, N >= 2).
    image_size : ``(width, height)`` in pixels.
    aspect : ``fx / fy`` for the ``"...-known-aspect"`` models (default 1.0); ignored by the others.
    search : ``"lm"`` (Levenberg–Marquardt on eq. 8 from the image centre, default) or ``"area"`` (the paper's
        area search, a vectorised grid of the principal point within ``window`` of the centre). ``"constant"``
        needs no search (linear).
    matches : optional ``[(x0, xk), ...]`` (each (M_k, 2), pixels), the inlier matches behind each homography, or
        ``{(i, j): (x_i, x_j), ...}``, the matches of any pairs of frames (e.g. the neighbours of a panning
        sweep whose late frames do not overlap frame 0; every frame in some pair): the estimate is then refined
        by maximum likelihood (reprojection error) on all of them. Identical rows of one frame in different
        pairs are taken as the same scene point (a track; :func:`selfcal.rotating.refine.observations`).
    covariances : optional N (9, 9) covariances of ``vec(H_k)`` (row-major, pixels): a whitened fit of the
        homographies when ``matches`` are not given.
    refine : ``"auto"`` (default: ``"ml"`` with matches, ``"weighted"`` with covariances, else ``"transfer"``,
        the transfer error of a grid of points), one of these explicitly, or ``"none"`` (the paper's eq. 8 only).
    window : half-size of the area search around the image centre, as a fraction of ``max(width, height)``.
    max_rms : refinement RMS (pixels) above which the verdict is ``Verdict.INCONSISTENT``.
    lens : the radial lens the ``"ml"`` refinement estimates with the intrinsics (the matches are then distorted
        pixels): ``"none"`` (a pinhole, default), a rung of :data:`selfcal.lens.LENS_CHOICES` (``"k1"``,
        ``"k1k2"``, ``"k1k2k3"``) or ``"auto"`` (climb the ladder, chosen by BIC, and for a wide view the
        fisheye branch, ``OPENCV_FISHEYE``, whose rays may pass 90 degrees; see :mod:`selfcal.rotating.lens_fit`).
    lens_variation : how ``k1`` follows the zoom: ``"shared"``, ``"inverse-focal"`` (``k1 = a + b / f``),
        ``"per-frame"``, or ``"auto"`` (default: the shared lens, and on a zoom both others, chosen by BIC).

    Returns
    -------
    RotatingResult

    Raises
    ------
    InputError
        malformed input, or fewer homographies than the model needs (the message says how many).
    DegenerateError
        rotations that cannot determine the model (``Reason.OPTICAL_AXIS_ROTATION`` naming the focal parameters:
        about the optical axis only; for ``"shared-pp"`` and ``"varying"`` about the x or y axis only;
        ``Reason.CRITICAL_MOTION`` for ``"constant"``: all about one axis; ``Reason.UNDETERMINED_PARAMETER`` for
        ``"zoom-pp-known-aspect"`` on a fixed zoom), or no real camera (``Reason.IMPLAUSIBLE``).

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal import Intrinsics
    >>> from selfcal.rotating import calibrate, rotation_from_pan_tilt_roll
    >>> K0, K1 = Intrinsics(1000, 1000, 330, 230), Intrinsics(1100, 1100, 330, 230)
    >>> H = K1.K @ rotation_from_pan_tilt_roll(10, 10) @ K0.K_inv
    >>> res = calibrate([H], model="shared-pp-known-aspect", image_size=(640, 480))
    >>> [round(k.fx, 3) for k in res.intrinsics]
    [1000.0, 1100.0]

    Exact here, yet one homography would leave the focal lengths to about 2 % for 1 px of transfer error:

    >>> res.verdict.name, res.warnings[0].code.name, res.warnings[0].parameters
    ('WEAK', 'WEAK_PARAMETER', ('f[0]', 'f[1]'))

    A roll about the optical axis leaves the focal lengths free; the refusal names them:

    >>> roll = K1.K @ rotation_from_pan_tilt_roll(0, 0, 15) @ K0.K_inv
    >>> calibrate([roll], model="shared-pp-known-aspect", image_size=(640, 480))
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the rotations are about the optical axis only (largest pan/tilt 0.00 degrees): the focal lengths are undetermined
    """
    check_choice(model, MODELS, "model")
    check_choice(search, SEARCHES, "search")
    check_choice(refine, REFINEMENTS, "refine")
    check_choice(lens, LENS_OPTIONS, "lens")
    check_choice(lens_variation, VARIATION_OPTIONS, "lens_variation")
    H = _check_homographies(Hs)
    need = MIN_HOMOGRAPHIES[model]
    if len(H) < need:
        raise InputError(
            f"model {model!r} needs at least {need} homograph{'y' if need == 1 else 'ies'} "
            f"({need + 1} frames), got {len(H)}"
        )
    w_img, h_img = (int(v) for v in as_image_size(image_size))
    if not (np.isfinite(aspect) and aspect > 0):
        raise InputError(f"aspect must be a positive number, got {aspect!r}")
    if not (np.isfinite(window) and 0 < window <= 1):
        raise InputError(f"window must lie in (0, 1], got {window!r}")
    kind = refine
    if kind == "auto":
        kind = "ml" if matches is not None else "weighted" if covariances is not None else "transfer"
    if kind == "ml" and matches is None:
        raise InputError("refine='ml' needs the point matches (matches=[(x0, xk), ...])")
    if kind == "weighted" and covariances is None:
        raise InputError("refine='weighted' needs the homographies' covariances")
    if lens != "none" and kind != "ml":
        raise InputError(f"lens={lens!r} is estimated by the 'ml' refinement: it needs the point matches")

    n_frames = len(H) + 1
    T = conditioner((w_img, h_img))
    Ti = np.linalg.inv(T)
    s = 1.0 / T[0, 0]
    Hn = T @ H @ Ti
    Hn /= np.linalg.norm(Hn, axis=(1, 2), keepdims=True)
    known_aspect = float(aspect) if model.endswith("known-aspect") else None
    model_aspect = known_aspect or 1.0

    if model == "constant":
        K = constant_diac(Hn).K
        Kn = np.repeat(K[None], n_frames, axis=0)
        Mk = np.linalg.inv(Kn[1:]) @ Hn @ Kn[:1]
        R_alg = Mk / np.cbrt(np.linalg.det(Mk))[:, None, None]
        search_used = "linear"
    else:
        # "varying-known-aspect" starts from one shared principal point (section 4) and the refinement frees them:
        # eq. (8)'s per-frame principal points trade against the rotations and, on homographies biased by a lens,
        # slid into explaining them away (measured: k1 -0.3, the rotations shrank to 0.01 degrees)
        shared = model != "varying"
        opts = dict(shared_pp=shared, aspect=known_aspect, window=(window, window))
        weights = None
        # The image-centre start: its rotations decide which rows of eq. (9) are valid (section 4) and reveal
        # degenerate rotations before the search can slide into another explanation of them.
        start = solve_at(Hn, np.zeros(2), aspect=known_aspect or 1.0)
        R_start = np.array([project_to_so3(r) for r in start.R])
        _check_degenerate(model, np.concatenate([np.eye(3)[None], R_start]))
        if known_aspect is not None:
            weights = axis_row_weights(R_start)
        sol = search_principal_points(Hn, search=search, row_weights=weights, **opts)
        Kn = np.zeros((n_frames, 3, 3))
        Kn[:, 0, 0], Kn[:, 1, 1], Kn[:, 2, 2] = sol.alpha, sol.beta, 1.0
        Kn[:, :2, 2] = sol.pp
        R_alg = sol.R
        search_used = search
    R0 = np.concatenate([np.eye(3)[None], [project_to_so3(r) for r in R_alg]])
    _check_degenerate(model, R0)
    _check_zoom(model, Kn)
    p = params_from_matrices(model, Kn, model_aspect)
    names = parameter_names(model, n_frames)
    cov, sens, rms, converged = None, None, 0.0, True
    lens_fit = None
    if kind != "none":
        kw = {}
        if kind == "ml":
            pairs = _check_matches(matches, len(H))
            kw["matches"] = [
                (i, j, a @ T[:2, :2].T + T[:2, 2], b @ T[:2, :2].T + T[:2, 2]) for i, j, a, b in pairs
            ]
        elif kind == "weighted":
            if len(covariances) != len(H):
                raise InputError(
                    f"covariances must hold one 9x9 matrix per homography, got {len(covariances)}"
                )
            # vec(T H T^-1) is linear in vec(H): map each covariance to conditioned coordinates.
            A = np.kron(T, Ti.T)
            kw["covariances"] = [
                A @ as_matrix(C, f"covariances[{i}]", (9, 9)) @ A.T / np.linalg.norm(T @ H[i] @ Ti) ** 2
                for i, C in enumerate(covariances)
            ]
        else:
            kw["bounds"] = (
                T[:2, :2] @ [0.0, 0.0] + T[:2, 2],
                T[:2, :2] @ [w_img - 1.0, h_img - 1.0] + T[:2, 2],
            )
        if kind == "ml":

            def reseed(fit):
                """The closed form on the matches undistorted by ``fit``'s lens: ``(p, R)``, or None."""
                Kp = Ti @ matrices_from_params(model, fit.p, n_frames, model_aspect)
                C = fit.coefficients
                try:
                    Hij = {}
                    for i, j, a, b in pairs:
                        a, b = undistort_pixels(a, Kp[i], C[i]), undistort_pixels(b, Kp[j], C[j])
                        ok = np.isfinite(a + b).all(axis=1)
                        Hij[(i, j)] = homography_dlt(a[ok], b[ok])
                    H2 = chain_from_first(Hij, n_frames)
                    r = calibrate(
                        H2,
                        model=model,
                        image_size=image_size,
                        aspect=aspect,
                        search=search,
                        refine="none",
                        window=window,
                    )
                except SelfCalError:
                    return None
                Kr = T @ np.array([k.K for k in r.intrinsics])
                return params_from_matrices(model, Kr, model_aspect), r.rotations

            lens_fit = fit_lens(
                model,
                p,
                R0,
                aspect=model_aspect,
                matches=kw["matches"],
                names=names,
                lens=lens,
                variation=lens_variation,
                noise_scale=s,
                reseed=reseed if lens != "none" else None,
            )
            ref = lens_fit.refined
        else:
            ref = _refine(kind, model, p, R0, aspect=model_aspect, Hn=Hn, **kw)
        p, R0, converged = ref.p, ref.R, ref.converged
        rms = ref.rms * (s if kind in ("ml", "transfer") else 1.0)
        if kind == "transfer":
            sens = ref.covariance  # = pixel covariance for 1 px of transfer noise (both scale by s)
        else:
            cov = sens = ref.covariance * s**2
        Kn = matrices_from_params(model, p, n_frames, model_aspect)
        _check_degenerate(model, R0)  # the refinement may slide into a degenerate explanation
    Kpix = Ti @ Kn
    try:
        intr = tuple(Intrinsics.from_K(k) for k in Kpix)
    except InputError as exc:
        raise DegenerateError(
            f"the homographies give no real camera: {exc}", code=Reason.IMPLAUSIBLE
        ) from None
    Mk = np.linalg.inv(Kn[1:]) @ Hn @ Kn[:1]
    E = float((orthogonality_error(Mk / np.cbrt(np.linalg.det(Mk))[:, None, None]) ** 2).sum())
    values = _parameter_values(names, intr)
    sens_sd = stddev_from(sens, names)
    levels = assess(sens_sd, values, (w_img, h_img))
    fmin = min(min(k.fx, k.fy) for k in intr)
    implausible = ""
    if any(not (0 <= k.cx <= w_img - 1 and 0 <= k.cy <= h_img - 1) for k in intr):
        implausible = "a principal point lies outside the image: not a rotating camera of this model"
    elif fmin < MIN_FOCAL * max(w_img, h_img):
        implausible = (
            f"a focal length of {fmin:.3g} px is not a pinhole camera's (under {MIN_FOCAL:g} of the image)"
        )
    inconsistent = ""
    if kind in ("ml", "transfer") and rms > max_rms:
        inconsistent = (
            f"the refinement's RMS {rms:.3g} px exceeds {max_rms:g} px: the homographies are not those of a "
            f"rotating camera of model {model!r}"
        )
    basis = " (for 1 px of transfer error)" if kind == "transfer" else ""
    verdict, notes = _verdict(levels, sens_sd, values, (w_img, h_img), implausible, inconsistent, basis)
    return RotatingResult(
        intrinsics=intr,
        rotations=R0,
        error=E,
        rms=float(rms),
        covariance=cov,
        parameter_names=names,
        model=model,
        search=search_used,
        refinement=kind,
        converged=converged,
        stddev=stddev_from(cov, names),
        frame_stddev=_frame_stddev(model, p, model_aspect, cov, n_frames),
        determinacy=levels,
        verdict=verdict,
        warnings=notes,
        lens=LensModel() if lens_fit is None else lens_fit.lens,
        frame_lenses=(LensModel(),) * n_frames if lens_fit is None else lens_fit.frame_lenses,
        lens_variation="shared" if lens_fit is None else lens_fit.variation,
        ssr=0.0 if lens_fit is None else float(lens_fit.refined.ssr * s**2),
        n_residuals=0 if lens_fit is None else lens_fit.refined.n_residuals,
        n_parameters=0 if lens_fit is None else len(p) + len(lens_fit.refined.lens_params),
    )
