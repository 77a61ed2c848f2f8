"""The ``mode="auto"`` decision: which calibration path the evidence of the pairs supports, and why
(:func:`choose_mode`). Mostly PANORAMIC pairs -> a rotating/zooming camera (Seo–Hong); GENERAL pairs -> a moving
camera (Kruppa, then global refinement); mostly PLANAR pairs (homographies that are not conjugate rotations) -> a
rotating camera that zooms, or a planar scene (a facade, a floor seen by a moving camera), which the rotating fit
tells apart (``selfcal.calibrate`` then falls back to the moving path: :func:`selfcal.pipeline.calibrate.fallback`);
a pure translation or no usable pair -> ``DegenerateError`` naming the cause. A forced mode is obeyed, with a
warning when the evidence disagrees.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from .._validate import check_choice
from ..errors import DegenerateError
from ..reasons import Note, Reason
from ..records import Configuration, PairGeometry
from ..twoview.radial import select_model_radial

__all__ = ["Decision", "choose_mode", "MODES", "is_pure_translation", "rotation_through_lens"]

MODES = ("auto", "moving", "rotating", "distortion")
#: A rotating camera gives no GENERAL pair but noise may flag a few; a moving one often sees a dominant plane in
#: some pairs. So GENERAL pairs mean a moving camera unless PLANAR ones make up at least this fraction.
HOMOGRAPHY_MAJORITY = 0.75

#: :func:`rotation_through_lens` examines at most this many GENERAL pairs (those with most matches), this many
#: matches of each (a random subset), and stops after this many pairs when none has passed.
LENS_ROTATION_PAIRS, LENS_ROTATION_MATCHES, LENS_ROTATION_EARLY = 6, 400, 3


@dataclass(frozen=True)
class Decision:
    """``mode`` ("moving", "rotating" or "distortion"), the dominant ``configuration``, ``reasons`` for the
    choice (words) and ``warnings`` (:class:`~selfcal.reasons.Note`, ``Reason.EVIDENCE_DISAGREES``: evidence
    that disagrees with a forced mode); ``counts``: pairs per configuration."""

    mode: str
    configuration: Configuration
    reasons: tuple[str, ...]
    warnings: tuple[Note, ...] = ()
    counts: dict | None = None


def is_pure_translation(p: PairGeometry, *, threshold: float = 1.0) -> bool:
    """Whether pair ``p`` is explained by a pure translation: the skew-symmetric model ``F = [e]_x`` fits its
    inliers (``p.T_rms``) about as well as the general F does (within twice ``p.F_rms``, or ``threshold``
    pixels)."""
    return bool(np.isfinite(p.T_rms) and p.T_rms <= max(2.0 * p.F_rms, threshold))


def rotation_through_lens(pairs, image_size, *, threshold: float = 1.0, seed: int = 0) -> tuple[int, int]:
    """``(explained, examined)``: of the GENERAL pairs examined (at most :data:`LENS_ROTATION_PAIRS`, those with
    most matches), how many a homography explains once both views are undistorted by one division-model lens
    (:func:`selfcal.twoview.radial.select_model_radial` calling them PANORAMIC or PLANAR at a non-zero
    coefficient).

    A camera turning about its centre through a wide lens has no pinhole homography (a 120-degree equidistant
    lens misfits one by 4 px RMS), so the pinhole GRIC calls its pairs GENERAL and the moving path, given a
    rotation, is confidently wrong (measured: the focal +2.8 % and +190 % at 0.5-0.6 px residual on two of ten
    seeds, refusals on four). Measured on that lens at 0.5 px: GRIC(H) - GRIC(F) through the division lens -30 to
    +3 with 55-65 % of the matches within 1 px, against +300 with 6 % for a moving camera through the same lens;
    an equisolid lens needs the division model's second coefficient (one explained 2-6 of 6 pairs per seed, and 3
    of 10 seeds went to the moving path, -4.5 to +4.7 % wrong; with it 6 of 6, 20 of 20 seeds rotating).
    Examined on :data:`LENS_ROTATION_MATCHES` matches per pair, stopping after :data:`LENS_ROTATION_EARLY` pairs
    when none is explained (a moving camera's pairs cost ~0.2 s each); ``seed`` seeds the sampling (a fixed one
    keeps the caller's random stream as it was).
    """
    rng = np.random.default_rng(seed)
    general = sorted(
        (p for p in pairs if p.configuration is Configuration.GENERAL and p.n_matches >= 30),
        key=lambda p: -p.n_matches,
    )[:LENS_ROTATION_PAIRS]
    explained = examined = 0
    for p in general:
        idx = np.arange(p.n_matches)
        if len(idx) > LENS_ROTATION_MATCHES:
            idx = np.sort(rng.choice(idx, LENS_ROTATION_MATCHES, replace=False))
        sel = select_model_radial(p.x1[idx], p.x2[idx], image_size, threshold=threshold, rng=rng)
        examined += 1
        explained += sel.configuration in (Configuration.PANORAMIC, Configuration.PLANAR) and sel.lam != 0
        if examined >= LENS_ROTATION_EARLY and not explained:
            break
    return explained, examined


def choose_mode(pairs, *, mode: str = "auto", names=None, threshold: float = 1.0) -> Decision:
    """Decide the calibration path from the per-pair configurations.

    Parameters
    ----------
    pairs : list of PairGeometry
        Two-view geometry of the matched pairs (:func:`selfcal.pipeline.geometry.pair_geometry`).
    mode : {"auto", "moving", "rotating", "distortion"}, default "auto"
        ``"auto"`` decides; the others force a path.
    names : sequence of str, optional
        View names, used in messages.
    threshold : float, default 1.0
        Inlier threshold of the two-view fits, pixels (see :func:`is_pure_translation`).

    Returns
    -------
    Decision

    Raises
    ------
    DegenerateError
        No pair with a usable geometry (no overlap / too few matches) or a pure translation.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.records import PairGeometry
    >>> pano = PairGeometry(0, 1, np.zeros((0, 2)), np.zeros((0, 2)), Configuration.PANORAMIC, H=np.eye(3))
    >>> d = choose_mode([pano] * 3)
    >>> d.mode, d.configuration
    ('rotating', <Configuration.PANORAMIC: 'panoramic'>)

    A camera that only translates is refused:

    >>> none = np.zeros((0, 2))
    >>> shift = PairGeometry(0, 1, none, none, Configuration.GENERAL, F_rms=0.3, T_rms=0.3)
    >>> choose_mode([shift] * 3)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: pure translation: 3 of 3 usable pairs are explained by a camera that only ...
    """
    check_choice(mode, MODES, "mode")
    pairs = list(pairs)
    label = (lambda v: str(names[v])) if names is not None else (lambda v: f"view {v}")
    C = Configuration
    usable = [p for p in pairs if p.configuration is not C.DEGENERATE]
    counts = Counter(p.configuration for p in pairs)
    summary = ", ".join(
        f"{counts[c]} {c}" for c in (C.GENERAL, C.PANORAMIC, C.PLANAR, C.DEGENERATE) if counts[c]
    )
    if mode == "distortion":
        return Decision(
            "distortion", _dominant(counts), ("distortion calibration was asked for (--mode distortion)",)
        )
    if not usable:
        if not pairs:
            raise DegenerateError(
                "fewer than two usable images: calibration needs at least two overlapping views",
                code=Reason.TOO_FEW,
            )
        worst = ", ".join(f"{label(p.i)}-{label(p.j)}" for p in pairs[:4])
        raise DegenerateError(
            f"no image pair shares enough consistent matches (no overlap or too few matches: {worst}"
            f"{', ...' if len(pairs) > 4 else ''})",
            code=Reason.NO_OVERLAP,
        )
    general = [p for p in usable if p.configuration is C.GENERAL]
    translation = [p for p in usable if is_pure_translation(p, threshold=threshold)]
    n = len(usable)
    if len(translation) >= HOMOGRAPHY_MAJORITY * n and mode != "rotating":
        raise DegenerateError(
            f"pure translation: {len(translation)} of {n} usable pairs are explained by a camera that only "
            "translates (F = [e]_x), for which the Kruppa equations are tautologies and the focal length is "
            "undetermined; rotate the camera between views",
            code=Reason.PURE_TRANSLATION,
            parameters=("fx", "fy"),
        )
    if mode == "auto":
        if counts[C.PANORAMIC] >= max(counts[C.GENERAL], counts[C.PLANAR]) and counts[C.PANORAMIC] > 0:
            return Decision(
                "rotating",
                C.PANORAMIC,
                (
                    f"{counts[C.PANORAMIC]} of {n} usable pairs are explained by a homography of the whole image "
                    f"(pure rotation about the camera centre): rotating/zooming camera ({summary})",
                ),
                counts=dict(counts),
            )
        if general and counts[C.PLANAR] < HOMOGRAPHY_MAJORITY * n:
            return Decision(
                "moving",
                C.GENERAL,
                (
                    f"{counts[C.GENERAL]} of {n} usable pairs have a general epipolar geometry (the camera moved "
                    f"and the scene is not planar): moving camera, Kruppa then global refinement ({summary})",
                ),
                counts=dict(counts),
            )
        return Decision(
            "rotating",
            C.PLANAR,
            (
                f"{counts[C.PLANAR]} of {n} usable pairs are explained by a homography that is not a conjugate "
                "rotation: a rotating camera that zooms (or a planar scene, which the rotating fit then rejects) "
                f"({summary})",
            ),
            counts=dict(counts),
        )
    if mode == "moving":
        if not general:
            raise DegenerateError(
                f"moving-camera calibration needs pairs with a general epipolar geometry, found none ({summary})",
                code=Reason.EVIDENCE_DISAGREES,
            )
        against = "most pairs look like a pure rotation" if counts[C.PANORAMIC] > counts[C.GENERAL] else ""
        return _forced("moving", C.GENERAL, against, summary, counts)
    if not any(p.H is not None for p in pairs):
        raise DegenerateError(
            f"rotating-camera calibration needs homographies between views, found none ({summary})",
            code=Reason.EVIDENCE_DISAGREES,
        )
    against = "most pairs show parallax" if counts[C.GENERAL] > counts[C.PANORAMIC] else ""
    return _forced("rotating", C.PANORAMIC, against, summary, counts)


def _forced(mode: str, configuration: Configuration, against: str, summary: str, counts: Counter) -> Decision:
    """The decision of a forced ``mode``, with an ``EVIDENCE_DISAGREES`` note when ``against`` says why."""
    warnings = ()
    if against:
        warnings = (
            Note(Reason.EVIDENCE_DISAGREES, f"--mode {mode} was forced although {against} ({summary})"),
        )
    return Decision(
        mode, configuration, (f"{mode} camera was asked for (--mode {mode})",), warnings, dict(counts)
    )


def _dominant(counts: Counter) -> Configuration:
    return counts.most_common(1)[0][0] if counts else Configuration.DEGENERATE
