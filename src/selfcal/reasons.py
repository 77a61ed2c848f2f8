"""Reason codes: why selfcal refused, or what a warning is about, as data.

Owns :class:`Reason` (the codes), :class:`Note` (a warning: a code, the parameters concerned and the words for
people). :class:`selfcal.DegenerateError` carries a :class:`Reason` and the parameters too. People read the
words; code decides on the codes, never on the text of a message.

Examples
--------
>>> from selfcal.reasons import Note, Reason
>>> w = Note(Reason.WEAK_PARAMETER, "the views determine cy poorly (std 14 px)", parameters=("cy",))
>>> w.code is Reason.WEAK_PARAMETER, w.parameters, str(w)
(True, ('cy',), 'the views determine cy poorly (std 14 px)')
"""

from __future__ import annotations

import enum

__all__ = ["Reason", "Note"]


class Reason(enum.Enum):
    """Why an answer was refused or qualified. The value is the stable spelling written to ``calibration.json``."""

    #: The motion is (close to) critical for self-calibration: e.g. a ring of views about one axis.
    CRITICAL_MOTION = "critical-motion"
    #: The camera only translated: the Kruppa equations are trivially satisfied.
    PURE_TRANSLATION = "pure-translation"
    #: The same displacement repeated: it adds no constraint.
    REPEATED_DISPLACEMENT = "repeated-displacement"
    #: The rotations are about the optical axis only (or about one image axis only).
    OPTICAL_AXIS_ROTATION = "optical-axis-rotation"
    #: The data leave a named parameter undetermined (its uncertainty is beyond the policy's bound).
    UNDETERMINED_PARAMETER = "undetermined-parameter"
    #: The data determine a named parameter poorly (a warning, not a refusal).
    WEAK_PARAMETER = "weak-parameter"
    #: The views do not overlap, or too few of their matches agree.
    NO_OVERLAP = "no-overlap"
    #: Too few points, matches, views or tracks for the method.
    TOO_FEW = "too-few"
    #: The points lie on a plane (or a line): the two-view geometry is not general.
    PLANAR_SCENE = "planar-scene"
    #: The matches look random: no geometry explains more of them than chance would.
    RANDOM_MATCHES = "random-matches"
    #: The polynomial systems have no admissible (real, positive-definite) root.
    NO_ADMISSIBLE_ROOT = "no-admissible-root"
    #: The estimate is not a physical camera (a focal out of range, a principal point outside the image...).
    IMPLAUSIBLE = "implausible"
    #: The model does not explain the data (residuals beyond the noise).
    INCONSISTENT = "inconsistent"
    #: Residuals suggest lens distortion that the chosen model does not hold.
    LENS_DISTORTION = "lens-distortion"
    #: No straight structures in the images: no edge chains that one radial lens explains as line images.
    NO_STRAIGHT_LINES = "no-straight-lines"
    #: A degenerate configuration of points or matrices (collinear points, a singular matrix, ...).
    DEGENERATE_GEOMETRY = "degenerate-geometry"
    #: The iterative solver did not converge.
    NOT_CONVERGED = "not-converged"
    #: An input item was skipped (unreadable, of another size, ...).
    SKIPPED_INPUT = "skipped-input"
    #: A stage failed and another path was taken instead.
    FALLBACK = "fallback"
    #: The evidence disagrees with a forced choice.
    EVIDENCE_DISAGREES = "evidence-disagrees"
    #: An option was set that this kind of input does not use (e.g. the feature detector for a video).
    UNUSED_OPTION = "unused-option"
    #: An output format cannot hold the result exactly (a k3 for Kalibr's radtan, a moving camera for a panorama).
    UNREPRESENTABLE = "unrepresentable"
    #: The self-calibrated focal length and the images' EXIF focal length disagree beyond their uncertainty.
    EXIF_MISMATCH = "exif-mismatch"
    #: Anything else (every raise should name a more specific code; this one keeps old callers working).
    OTHER = "other"


class Note(str):
    """A warning: a :class:`Reason` code, the parameters concerned and the message for people.

    A ``Note`` is the message string itself (so it prints, joins and serialises as words) with the code and the
    parameters as attributes; code that decides tests ``note.code``, not the words.

    Parameters
    ----------
    code : Reason
    message : str
    parameters : tuple of str, default ()
        The parameters the note is about (e.g. ``("fx", "fy")``).
    """

    __slots__ = ("code", "parameters")

    def __new__(cls, code: Reason, message: str, parameters: tuple[str, ...] = ()):
        if not isinstance(code, Reason):
            raise TypeError(f"code must be a selfcal.reasons.Reason, got {code!r}")
        self = super().__new__(cls, message)
        self.code = code
        self.parameters = tuple(parameters)
        return self

    @property
    def message(self) -> str:
        return str.__str__(self)

    def __repr__(self) -> str:
        return f"Note({self.code.name}, {self.message!r}, parameters={self.parameters!r})"

    def __reduce__(self):
        return (Note, (self.code, self.message, self.parameters))

    def to_dict(self) -> dict:
        """JSON-ready ``{"code", "message", "parameters"}``."""
        return {"code": self.code.value, "message": self.message, "parameters": list(self.parameters)}
