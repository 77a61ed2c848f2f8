"""The final checks on a path's answer, before ``selfcal.calibrate`` returns it: never a confident wrong answer.

- Every estimated parameter through the one policy, :func:`selfcal.determinacy.require_determined` at
  ``UNDETERMINED``: a parameter the views do not determine is named in a ``DegenerateError``
  (``Reason.UNDETERMINED_PARAMETER``), not returned.
- ``WEAK`` parameters become ``Reason.WEAK_PARAMETER`` notes (unless a stage already said so).
- ``distortion="auto"`` with the pairs' evidence of lens distortion (a ``Reason.LENS_DISTORTION`` note) and a
  final residual beyond the pinhole's: refused (``Reason.LENS_DISTORTION``), the focal would be biased. Only a
  path without a lens model gets that note: the moving path's bundle adjustment refines the lens with the
  intrinsics (``CalibrationResult.lens``), so there the pairs' misfit is no evidence against the answer.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...determinacy import Determinacy, parameters_at, require_determined
from ...errors import DegenerateError
from ...reasons import Note, Reason
from ..options import CalibrateOptions
from .answer import Answer
from .lens import DISTORTION_RMS_FRACTION

__all__ = ["VerdictStage", "run"]


@dataclass(frozen=True)
class VerdictStage:
    """``determinacy``: parameter name -> :class:`~selfcal.determinacy.Determinacy` of the final answer;
    ``warnings``: the notes this stage adds (weak parameters)."""

    determinacy: dict
    warnings: tuple[Note, ...] = ()


def run(
    answer: Answer, image_size, options: CalibrateOptions, warnings=(), *, distortion_estimated: bool
) -> VerdictStage:
    """Judge ``answer`` (``warnings``: every note so far).

    Raises
    ------
    DegenerateError
        A parameter is undetermined (named), or the residuals show the lens distortion a pinhole cannot hold.
    """
    hint = "" if options.priors.fix_principal_point else "; --fix-principal-point may help"
    levels = require_determined(
        answer.stddev, answer.intrinsics, image_size, why=f"close to a critical motion{hint}"
    )
    weak = parameters_at(levels, Determinacy.WEAK)
    said = {n for w in warnings if w.code is Reason.WEAK_PARAMETER for n in w.parameters}
    new = [n for n in weak if n not in said]
    notes = []
    if new:
        which = ", ".join(f"{n} (±{answer.stddev[n]:.3g} px)" for n in new)
        notes.append(
            Note(Reason.WEAK_PARAMETER, f"the views determine {which} poorly", parameters=tuple(new))
        )
    lens = any(w.code is Reason.LENS_DISTORTION for w in warnings)
    if options.distortion == "auto" and not distortion_estimated and lens:
        rms = answer.rms
        if rms is not None and rms > DISTORTION_RMS_FRACTION * options.two_view.threshold:
            raise DegenerateError(
                f"the images do not fit a pinhole camera (residual RMS {rms:.2f} px, and the pairs keep few "
                "matches): lens distortion is likely and would bias the focal length; use --distortion "
                "polynomial (needs a translating or rotating camera, or a plane) or --distortion none to accept "
                "a pinhole",
                code=Reason.LENS_DISTORTION,
            )
    return VerdictStage(levels, tuple(notes))
