"""The radial lens of a rotating (and zooming) camera, refined with the per-frame intrinsics and the rotations by
the maximum-likelihood refinement on the matches (:func:`selfcal.rotating.refine.refine`), and chosen by the
evidence: owns :func:`fit_lens` (the ladder, its choice and its refusal) and :data:`ZOOM_MIN`.

The ladder is :mod:`selfcal.lens`'s, PINHOLE -> SIMPLE_RADIAL -> RADIAL -> RADIAL3, each rung warm-started from
the one below. On a zoom (focal lengths spreading by more than :data:`ZOOM_MIN`) every lens rung is also fitted
with ``k1`` following the zoom (issue 15): ``k1_k = a + b / f_k`` (``"inverse-focal"``) and one ``k1`` per frame
(``"per-frame"``), ``k2``, ``k3`` shared. The candidates are scored by :func:`selfcal.lens.bic_choice` on the
refined residuals (the same criterion as the moving camera's bundle adjustment): the simplest within
:data:`selfcal.lens.BIC_MARGIN` of the lowest BIC. A fixed zoom keeps one shared lens.

The fisheye branch (Kannala-Brandt, :data:`selfcal.lens.FISHEYE`, one shared lens; issue 12) is tried by
``lens="auto"`` when the ladder chose its top rung or an observation lies more than
:data:`selfcal.lens.WIDE_RADIUS` focal lengths from its principal point, as :func:`selfcal.motion.bundle_adjust` does: the points become unit bearing
vectors (:class:`selfcal.rotating.refine._FisheyeProblem`), so rays past 90 degrees refine. Its ``k1..k3`` rung
starts from the best polynomial fit turned into the fisheye that images the same rays alike
(:func:`selfcal.lens.fisheye_from_radial`), then ``k1..k4``, ``k1, k2`` and ``k1`` from it; all are scored with
the polynomial candidates, the noise variance the smaller of the two branches' richest. Measured
(benchmarks/fisheye.py, rotating, 120-degree lenses across the corner, 4 projections x 3 seeds): the fisheye
chosen in all 12, focal within 0.12 % (before: RADIAL3 at -0.12..-0.27 % with 0-33 % coverage, two fits
failed to PINHOLE at +81 / +123 %, one crash), the 95 % interval covering in 12 / 12. A rung whose fit ends
worse than the pinhole it contains diverged: it is dropped from the candidates with a ``Reason.NOT_CONVERGED``
note in the lens's reasons.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..determinacy import kind_of
from ..lens import (
    BIC_MARGIN,
    FISHEYE,
    FISHEYE_CHOICES,
    LENS_CHOICES,
    MAX_LENS_FOCAL_REL_STD,
    MODELS,
    WIDE_RADIUS,
    LensModel,
    bic_choice,
    check_lens_focal,
    fisheye_from_radial,
    rung_label,
    rung_model,
    rung_names,
)
from ..reasons import Note, Reason
from .params import matrices_from_params, params_from_matrices
from .refine import LENS_VARIATIONS, MAX_ML_ITER, Refined, coefficient_covariances, observations, refine

__all__ = ["LensFit", "fit_lens", "ZOOM_MIN", "LENS_OPTIONS", "VARIATION_OPTIONS"]

#: ``lens=`` of :func:`selfcal.rotating.calibrate`: a rung of the ladder, or ``"auto"`` (climb it).
LENS_OPTIONS = ("auto", *LENS_CHOICES)
#: ``lens_variation=``: one of :data:`selfcal.rotating.refine.LENS_VARIATIONS` or ``"auto"``.
VARIATION_OPTIONS = ("auto", *LENS_VARIATIONS)
#: ``lens_variation="auto"`` tries a lens that follows the zoom only when the frames' focal lengths (the pinhole
#: fit's ``fy``) spread by more than this fraction (``max / min - 1``): a fixed zoom keeps one lens.
ZOOM_MIN = 0.05
#: Iterations of the short lens fit whose undistorted matches re-seed the closed-form fit (see ``reseed``).
RESEED_ITER = 15
#: Iterations of the pinhole fit on the ladder (see :func:`fit_lens`).
BASE_ITER = 30
#: Models whose principal point differs from frame to frame (freely, or along the zoom), whose first lens fit
#: starts on :data:`COARSE_MODEL`'s shared one.
PER_FRAME_PP = ("varying", "varying-known-aspect", "zoom-pp-known-aspect")
COARSE_MODEL = "shared-pp-known-aspect"


@dataclass(frozen=True)
class LensFit:
    """The chosen fit: ``refined`` (the :class:`~selfcal.rotating.refine.Refined` of the chosen candidate),
    ``lens`` (frame 0's :class:`~selfcal.lens.LensModel`, with the choice's reasons as
    :class:`~selfcal.reasons.Note`), ``frame_lenses`` (one per frame) and ``variation``."""

    refined: Refined
    lens: LensModel
    frame_lenses: tuple[LensModel, ...]
    variation: str


def _focal_rel(ref: Refined, focal_idx) -> np.ndarray:
    """Relative standard deviations of the focal parameters (conditioned units cancel)."""
    sd = np.sqrt(np.maximum(np.diag(ref.joint_covariance)[focal_idx], 0.0))
    return sd / np.abs(ref.p[focal_idx])


def fit_lens(
    model: str,
    p0,
    R0,
    *,
    aspect: float,
    matches: list,
    names: tuple[str, ...],
    lens: str = "auto",
    variation: str = "auto",
    noise_scale: float = 1.0,
    reseed=None,
) -> LensFit:
    """Refine ``model`` (parameters ``p0``, rotations ``R0``, conditioned) on the conditioned ``matches`` with
    the lens ``lens`` (a key of :data:`selfcal.lens.LENS_CHOICES` or ``"auto"``) varying as ``variation``
    says (or ``"auto"``), and choose by BIC. ``names``: the model's parameter names (for the refusal);
    ``noise_scale``: pixels per conditioned unit (for the reasons' RMS); ``reseed(fit)``: the model's
    parameters and rotations ``(p, R)`` of the closed-form fit to the matches undistorted by ``fit``'s lens
    (``None`` when it fails), which restarts the first lens rung.

    Raises
    ------
    DegenerateError
        ``Reason.LENS_DISTORTION`` naming the lens coefficients and the focal parameters: the evidence asks for
        a lens, and with it a focal length is uncertain beyond :data:`selfcal.lens.MAX_LENS_FOCAL_REL_STD`
        while the pinhole's is not (:func:`selfcal.lens.check_lens_focal`).
    """
    rungs = list(LENS_CHOICES) if lens == "auto" else [lens]
    n_frames = len(R0)

    def ml(start=None, **kw) -> Refined:
        """The ML fit of ``start``'s model (``model`` without a start)."""
        m = model if start is None else start.model
        return refine("ml", m, p0, R0, aspect=aspect, matches=matches, start=start, **kw)

    def _as_model(fit: Refined, to: str = model) -> Refined:
        """``fit`` as a start of the model ``to`` (shared entries averaged, per-frame ones copied)."""
        if fit.model == to:
            return fit
        K = matrices_from_params(fit.model, fit.p, n_frames, aspect)
        p = params_from_matrices(to, K, aspect)
        return Refined(
            p, fit.R, fit.rms, None, False, coefficients=fit.coefficients, points=fit.points, model=to
        )

    # the pinhole: converged when no lens is asked; on the ladder its score only has to lose to a lens it cannot
    # explain (its LM crawls along the lens-biased valley), so it gets BASE_ITER iterations
    base = ml(max_iter=MAX_ML_ITER if rungs == ["none"] else BASE_ITER)
    f = np.array([K[1, 1] for K in matrices_from_params(model, base.p, n_frames, aspect)])
    zooms = f.max() / f.min() - 1.0 > ZOOM_MIN
    if variation == "auto":
        variations = list(LENS_VARIATIONS) if zooms else ["shared"]
    else:
        variations = [variation]
    fits: dict[tuple[str, str], Refined] = {}
    if "none" in rungs:
        fits[("none", "shared")] = base
    prev, dropped = base, []
    for rung in rungs:
        n_k = len(MODELS[LENS_CHOICES[rung]])
        if n_k == 0:
            continue
        rough_fit = None
        if prev is base and reseed is not None:
            # the pinhole's intrinsics are biased by the lens, and the lens fit would crawl from them along the
            # valley of the focal scale: a short fit of the lens, then the closed form on the matches it
            # undistorts restarts near the answer. With per-frame principal points both run on one shared
            # principal point first (COARSE_MODEL): from the pinhole's start the free ones walked out of the
            # image (measured: k1 -0.3 on a 40-degree sweep, the principal point 118 % of the width off)
            coarse = model if model not in PER_FRAME_PP else COARSE_MODEL
            rough_fit = ml(lens=(n_k, "shared"), start=_as_model(base, coarse), max_iter=RESEED_ITER)
            rough = _as_model(rough_fit)
            seeded = reseed(rough)
            if seeded is not None:
                prev = Refined(*seeded, rough.rms, None, False, coefficients=rough.coefficients, model=model)
                if coarse != model:
                    prev = _as_model(ml(lens=(n_k, "shared"), start=_as_model(prev, coarse)))
            else:
                rough_fit = None
        # each rung from the one below (a shared lens), each variation from its rung's shared lens
        below = prev
        prev = ml(lens=(n_k, "shared"), start=prev)
        if rough_fit is not None and not prev.ssr <= rough_fit.ssr:
            # the closed form on matches its short lens fit undistorts can land in another valley (measured: a
            # 120-degree equisolid fisheye through k1, 133 px against the short fit's 0.6): continue that fit
            prev = ml(lens=(n_k, "shared"), start=rough)
        if not prev.ssr <= base.ssr:
            # a lens fits at least as well as the pinhole it contains: this one diverged (a polynomial folding
            # over inside the image), so it is no candidate and the next rung starts below it
            dropped.append(rung)
            prev = below
            continue
        for v in variations:
            fits[(rung, v)] = prev if v == "shared" else ml(lens=(n_k, v), start=prev)
    fish_note = None
    if lens == "auto":
        best = _choose(fits, rungs)[0]
        poly = [k for k in fits if k[0] != "none" and k[1] == "shared"]
        radius = _image_radius(matches, fits[best], aspect)
        if poly and (best[0] == rungs[-1] or radius > WIDE_RADIUS):
            # the fisheye branch (as selfcal.motion.bundle_adjust's), from the best polynomial fit turned into the
            # fisheye imaging its points alike (selfcal.lens.fisheye_from_radial over the pinhole radii it sees)
            why_try = (
                f"the view is wide, an inlier {radius:.2f} focal lengths from the principal point"
                if radius > WIDE_RADIUS
                else f"the polynomial ladder chose its top rung, {LENS_CHOICES[rungs[-1]]}"
            )
            top = fits[min(poly, key=lambda k: fits[k].ssr)]
            k_f = fisheye_from_radial(top.coefficients[0], _pinhole_radius(matches, top, aspect), 3)
            seed = Refined(
                top.p, top.R, top.rms, None, False, coefficients=k_f[None].repeat(n_frames, 0), model=model
            )
            fitted = []
            for rung, start in (
                ("fisheye-k1k2k3", seed),
                ("fisheye-k1k2k3k4", None),
                ("fisheye-k1k2", None),
                ("fisheye-k1", None),
            ):
                fit = ml(
                    lens=(FISHEYE_CHOICES[rung], "shared"),
                    start=start or fits[("fisheye-k1k2k3", "shared")],
                    fisheye=True,
                )
                if not fit.ssr <= base.ssr:
                    dropped.append(rung)
                    if rung == "fisheye-k1k2k3":
                        break
                    continue
                fits[(rung, "shared")] = fit
                fitted.append(rung)
            fish_note = Note(
                Reason.LENS_DISTORTION,
                f"fisheye branch tried, {why_try}: {', '.join(rung_label(r) for r in fitted) or 'no rung'} fitted",
                MODELS[FISHEYE],
            )
    best, i_best, keys, scores = _choose(fits, rungs)
    ref = fits[best]
    fish = best[0] in FISHEYE_CHOICES
    lens_names = rung_names(best[0])
    focal_idx = [i for i, n in enumerate(names) if kind_of(n) == "focal"]
    if best[0] != "none" and focal_idx:
        rel = _focal_rel(ref, focal_idx)
        worst = [names[i] for i, r in zip(focal_idx, rel, strict=True) if r > MAX_LENS_FOCAL_REL_STD]
        check_lens_focal(
            float(rel.max()),
            float(_focal_rel(base, focal_idx).max()),
            lens_names,
            tuple(worst) or (names[focal_idx[0]],),
        )
    code = Reason.LENS_DISTORTION
    reasons = [
        Note(
            Reason.NOT_CONVERGED,
            f"lens {rung_label(r)} dropped from the ladder: its fit diverged (fitting worse than the pinhole)",
            rung_names(r),
        )
        for r in dropped
    ]
    if len(keys) > 1:
        reasons.append(
            Note(
                code,
                f"lens {rung_label(best[0])}"
                + (f" with k1 {best[1]}" if best[0] != "none" and best[1] != "shared" else "")
                + f" chosen by BIC (the simplest within {BIC_MARGIN:g} of the lowest) among {len(keys)} candidates",
                lens_names,
            )
        )
        if fish_note is not None:
            reasons.append(fish_note)
        for k, s in zip(keys, scores, strict=True):
            r = fits[k]
            rms = noise_scale * np.sqrt(r.ssr / max(r.n_residuals, 1))
            reasons.append(
                Note(
                    code,
                    f"{rung_label(k[0])}{'' if k[0] == 'none' or k[1] == 'shared' else ', k1 ' + k[1]}: RMS "
                    f"{rms:.3f} px, BIC {s - scores[i_best]:+.1f} against the chosen one",
                    rung_names(k[0]),
                )
            )
    model_name = rung_model(best[0])
    covs = coefficient_covariances(model, aspect, ref, best[1]) if lens_names else None
    C = ref.coefficients
    if fish:  # an OPENCV_FISHEYE lens carries its four coefficients, those not fitted 0 (their variance too)
        pad = 4 - C.shape[1]
        C = np.pad(C, ((0, 0), (0, pad)))
        covs = np.pad(covs, ((0, 0), (0, pad), (0, pad)))
    frame_lenses = tuple(
        LensModel(model_name, tuple(C[k]) if lens_names else (), None if covs is None else covs[k])
        for k in range(n_frames)
    )
    lens0 = LensModel(model_name, frame_lenses[0].params, frame_lenses[0].covariance, tuple(reasons))
    return LensFit(ref, lens0, frame_lenses, best[1] if lens_names else "shared")


def _choose(fits: dict, rungs: list) -> tuple:
    """``(best, its index, keys, scores)``: BIC over the candidates ``fits`` (:func:`selfcal.lens.bic_choice`),
    the noise variance the smaller of the richest polynomial and the richest fisheye fit's ``SSR / (m - n)``
    (as GRIC does); ranked by parameters, then polynomial before fisheye, then the lens variation."""
    keys = list(fits)
    n_par = [len(fits[k].p) + len(fits[k].lens_params) for k in keys]
    order = [*rungs, *FISHEYE_CHOICES]
    s2 = []
    for branch in (False, True):
        mine = [i for i, k in enumerate(keys) if (k[0] in FISHEYE_CHOICES) == branch]
        if mine:
            s2.append(fits[keys[max(mine, key=lambda i: n_par[i])]].rms ** 2)
    i_best, scores = bic_choice(
        [fits[k].ssr for k in keys],
        n_par,
        fits[keys[0]].n_residuals,
        max(min(s2), 1e-300),
        rank=[(n, order.index(k[0]), LENS_VARIATIONS.index(k[1])) for n, k in zip(n_par, keys, strict=True)],
    )
    return keys[i_best], i_best, keys, scores


def _observed(matches, fit: Refined, aspect: float):
    """Every observation's normalised point ``K_f^-1 x`` (o, 2), its frame and its point (:func:`observations`)."""
    frame, point_of, obs, _ = observations(matches)
    K = matrices_from_params(fit.model, fit.p, len(fit.R), aspect)
    h = np.einsum("oij,oj->oi", np.linalg.inv(K)[frame], np.column_stack([obs, np.ones(len(obs))]))
    return h[:, :2], frame, point_of


def _image_radius(matches, fit: Refined, aspect: float = 1.0) -> float:
    """The largest distance of an observation from its frame's principal point, in focal lengths."""
    n, _, _ = _observed(matches, fit, aspect)
    return float(np.hypot(n[:, 0], n[:, 1]).max(initial=0.0))


def _pinhole_radius(matches, fit: Refined, aspect: float) -> float:
    """The largest pinhole radius of the rays the polynomial ``fit`` sees (its points ``u`` turned into every
    frame that observes them, in front of it)."""
    _, frame, point_of = _observed(matches, fit, aspect)
    K = matrices_from_params(fit.model, fit.p, len(fit.R), aspect)
    ray0 = np.column_stack([fit.points, np.ones(len(fit.points))]) @ np.linalg.inv(K[0]).T
    rays = np.einsum("oij,oj->oi", fit.R[frame], ray0[point_of])
    front = rays[:, 2] > 0
    return float(np.max(np.hypot(rays[front, 0], rays[front, 1]) / rays[front, 2], initial=1e-3))
