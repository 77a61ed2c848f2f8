"""The radial lens of a rotating (and zooming) camera, refined with the per-frame intrinsics and the rotations by
the maximum-likelihood refinement on the matches (:func:`selfcal.rotating.refine.refine`), and chosen by the
evidence: owns :func:`fit_lens` (the ladder, its choice and its refusal) and :data:`ZOOM_MIN`.

The ladder is :mod:`selfcal.lens`'s, PINHOLE -> SIMPLE_RADIAL -> RADIAL -> RADIAL3, each rung warm-started from
the one below. On a zoom (focal lengths spreading by more than :data:`ZOOM_MIN`) every lens rung is also fitted
with ``k1`` following the zoom (issue 15): ``k1_k = a + b / f_k`` (``"inverse-focal"``) and one ``k1`` per frame
(``"per-frame"``), ``k2``, ``k3`` shared. The candidates are scored by :func:`selfcal.lens.bic_choice` on the
refined residuals (the same criterion as the moving camera's bundle adjustment): the simplest within
:data:`selfcal.lens.BIC_MARGIN` of the lowest BIC. A fixed zoom keeps one shared lens.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..determinacy import kind_of
from ..lens import (
    BIC_MARGIN,
    LENS_CHOICES,
    MAX_LENS_FOCAL_REL_STD,
    MODELS,
    LensModel,
    bic_choice,
    check_lens_focal,
)
from ..reasons import Note, Reason
from .params import matrices_from_params, params_from_matrices
from .refine import LENS_VARIATIONS, MAX_ML_ITER, Refined, coefficient_covariances, refine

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
#: Models with a principal point per frame, whose first lens fit starts on :data:`COARSE_MODEL`'s shared one.
PER_FRAME_PP = ("varying", "varying-known-aspect")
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
    prev = base
    for rung in rungs:
        n_k = len(MODELS[LENS_CHOICES[rung]])
        if n_k == 0:
            continue
        if prev is base and reseed is not None:
            # the pinhole's intrinsics are biased by the lens, and the lens fit would crawl from them along the
            # valley of the focal scale: a short fit of the lens, then the closed form on the matches it
            # undistorts restarts near the answer. With per-frame principal points both run on one shared
            # principal point first (COARSE_MODEL): from the pinhole's start the free ones walked out of the
            # image (measured: k1 -0.3 on a 40-degree sweep, the principal point 118 % of the width off)
            coarse = model if model not in PER_FRAME_PP else COARSE_MODEL
            rough = _as_model(ml(lens=(n_k, "shared"), start=_as_model(base, coarse), max_iter=RESEED_ITER))
            seeded = reseed(rough)
            if seeded is not None:
                prev = Refined(*seeded, rough.rms, None, False, coefficients=rough.coefficients, model=model)
                if coarse != model:
                    prev = _as_model(ml(lens=(n_k, "shared"), start=_as_model(prev, coarse)))
        # each rung from the one below (a shared lens), each variation from its rung's shared lens
        prev = ml(lens=(n_k, "shared"), start=prev)
        for v in variations:
            fits[(rung, v)] = prev if v == "shared" else ml(lens=(n_k, v), start=prev)
    keys = list(fits)
    n_par = [len(fits[k].p) + len(fits[k].lens_params) for k in keys]
    # the richest candidate's noise estimate SSR / (m - n) scales every score (as GRIC does)
    richest = fits[keys[int(np.argmax(n_par))]]
    i_best, scores = bic_choice(
        [fits[k].ssr for k in keys],
        n_par,
        richest.n_residuals,
        max(richest.rms**2, 1e-300),
        rank=[(n, rungs.index(k[0]), LENS_VARIATIONS.index(k[1])) for n, k in zip(n_par, keys, strict=True)],
    )
    best = keys[i_best]
    ref = fits[best]
    lens_names = MODELS[LENS_CHOICES[best[0]]]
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
    reasons = []
    if len(keys) > 1:
        reasons.append(
            Note(
                code,
                f"lens {LENS_CHOICES[best[0]]}"
                + (f" with k1 {best[1]}" if best[0] != "none" and best[1] != "shared" else "")
                + f" chosen by BIC (the simplest within {BIC_MARGIN:g} of the lowest) among {len(keys)} candidates",
                lens_names,
            )
        )
        for k, s in zip(keys, scores, strict=True):
            r = fits[k]
            rms = noise_scale * np.sqrt(r.ssr / max(r.n_residuals, 1))
            reasons.append(
                Note(
                    code,
                    f"{LENS_CHOICES[k[0]]}{'' if k[0] == 'none' or k[1] == 'shared' else ', k1 ' + k[1]}: RMS "
                    f"{rms:.3f} px, BIC {s - scores[i_best]:+.1f} against the chosen one",
                    MODELS[LENS_CHOICES[k[0]]],
                )
            )
    model_name = LENS_CHOICES[best[0]]
    covs = coefficient_covariances(model, aspect, ref, best[1]) if lens_names else None
    frame_lenses = tuple(
        LensModel(
            model_name, tuple(ref.coefficients[k]) if lens_names else (), None if covs is None else covs[k]
        )
        for k in range(n_frames)
    )
    lens0 = LensModel(model_name, frame_lenses[0].params, frame_lenses[0].covariance, tuple(reasons))
    return LensFit(ref, lens0, frame_lenses, best[1] if lens_names else "shared")
