"""The ``mode="auto"`` decision: which calibration path the evidence of the pairs supports, and why
(:func:`choose_mode`). Mostly PANORAMIC pairs -> a rotating/zooming camera (Seo–Hong); GENERAL pairs -> a moving
camera (Kruppa, then global refinement); mostly PLANAR pairs (homographies that are not conjugate rotations) -> a
rotating camera that zooms, or a planar scene, which the rotating fit tells apart; a pure translation or no usable
pair -> ``DegenerateError`` naming the cause. A forced mode is obeyed, with a warning when the evidence disagrees.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from .._validate import check_choice
from ..errors import DegenerateError

__all__ = ["Decision", "choose_mode", "MODES", "is_pure_translation"]

MODES = ("auto", "moving", "rotating", "distortion")
#: A rotating camera gives no GENERAL pair but noise may flag a few; a moving one often sees a dominant plane in
#: some pairs. So GENERAL pairs mean a moving camera unless PLANAR ones make up at least this fraction.
HOMOGRAPHY_MAJORITY = 0.75


@dataclass(frozen=True)
class Decision:
    """``mode`` ("moving", "rotating" or "distortion"), the dominant ``configuration``, ``reasons`` for the
    choice and ``warnings`` (evidence that disagrees with a forced mode), all in words."""

    mode: str
    configuration: str
    reasons: tuple[str, ...]
    warnings: tuple[str, ...] = ()
    counts: dict | None = None


def is_pure_translation(p, *, threshold: float = 1.0) -> bool:
    """Whether pair ``p`` (a PairGeometry) is explained by a pure translation: the skew-symmetric model
    ``F = [e]_x`` fits its inliers (``p.T_rms``) about as well as the general F does (within twice ``p.F_rms``,
    or ``threshold`` pixels)."""
    t_rms = getattr(p, "T_rms", float("inf"))
    return bool(np.isfinite(t_rms) and t_rms <= max(2.0 * getattr(p, "F_rms", 0.0), threshold))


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
    >>> from types import SimpleNamespace as NS
    >>> d = choose_mode([NS(configuration="PANORAMIC", F=None, i=0, j=1)] * 3)
    >>> d.mode, d.configuration
    ('rotating', 'PANORAMIC')
    """
    check_choice(mode, MODES, "mode")
    pairs = list(pairs)
    label = (lambda v: str(names[v])) if names is not None else (lambda v: f"view {v}")
    usable = [p for p in pairs if p.configuration != "DEGENERATE"]
    counts = Counter(p.configuration for p in pairs)
    summary = ", ".join(
        f"{counts[c]} {c}" for c in ("GENERAL", "PANORAMIC", "PLANAR", "DEGENERATE") if counts[c]
    )
    if mode == "distortion":
        return Decision(
            "distortion", _dominant(counts), ("distortion calibration was asked for (--mode distortion)",)
        )
    if not usable:
        if not pairs:
            raise DegenerateError(
                "fewer than two usable images: calibration needs at least two overlapping views"
            )
        worst = ", ".join(f"{label(p.i)}-{label(p.j)}" for p in pairs[:4])
        raise DegenerateError(
            f"no image pair shares enough consistent matches (no overlap or too few matches: {worst}"
            f"{', ...' if len(pairs) > 4 else ''})"
        )
    general = [p for p in usable if p.configuration == "GENERAL"]
    translation = [p for p in usable if is_pure_translation(p, threshold=threshold)]
    n = len(usable)
    if len(translation) >= HOMOGRAPHY_MAJORITY * n and mode != "rotating":
        raise DegenerateError(
            f"pure translation: {len(translation)} of {n} usable pairs are explained by a camera that only "
            "translates (F = [e]_x), for which the Kruppa equations are tautologies and the focal length is "
            "undetermined; rotate the camera between views"
        )
    if mode == "auto":
        if counts["PANORAMIC"] >= max(counts["GENERAL"], counts["PLANAR"]) and counts["PANORAMIC"] > 0:
            return Decision(
                "rotating",
                "PANORAMIC",
                (
                    f"{counts['PANORAMIC']} of {n} usable pairs are explained by a homography of the whole image "
                    f"(pure rotation about the camera centre): rotating/zooming camera ({summary})",
                ),
                counts=dict(counts),
            )
        if general and counts["PLANAR"] < HOMOGRAPHY_MAJORITY * n:
            return Decision(
                "moving",
                "GENERAL",
                (
                    f"{counts['GENERAL']} of {n} usable pairs have a general epipolar geometry (the camera moved "
                    f"and the scene is not planar): moving camera, Kruppa then global refinement ({summary})",
                ),
                counts=dict(counts),
            )
        return Decision(
            "rotating",
            "PLANAR",
            (
                f"{counts['PLANAR']} of {n} usable pairs are explained by a homography that is not a conjugate "
                "rotation: a rotating camera that zooms (or a planar scene, which the rotating fit then rejects) "
                f"({summary})",
            ),
            counts=dict(counts),
        )
    warnings = []
    if mode == "moving":
        if not general:
            raise DegenerateError(
                f"moving-camera calibration needs pairs with a general epipolar geometry, found none ({summary})"
            )
        if counts["PANORAMIC"] > counts["GENERAL"]:
            warnings.append(
                f"--mode moving was forced although most pairs look like a pure rotation ({summary})"
            )
        return Decision(
            "moving",
            "GENERAL",
            ("moving camera was asked for (--mode moving)",),
            tuple(warnings),
            dict(counts),
        )
    if not any(p.H is not None for p in usable) and not any(getattr(p, "H", None) is not None for p in pairs):
        raise DegenerateError(
            f"rotating-camera calibration needs homographies between views, found none ({summary})"
        )
    if counts["GENERAL"] > counts["PANORAMIC"]:
        warnings.append(f"--mode rotating was forced although most pairs show parallax ({summary})")
    return Decision(
        "rotating",
        "PANORAMIC",
        ("rotating camera was asked for (--mode rotating)",),
        tuple(warnings),
        dict(counts),
    )


def _dominant(counts: Counter) -> str:
    return counts.most_common(1)[0][0] if counts else "DEGENERATE"
