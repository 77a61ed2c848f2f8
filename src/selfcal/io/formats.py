"""What the interchange writers (:mod:`.ros_yaml`, :mod:`.kalibr_yaml`, :mod:`.nerfstudio`, :mod:`.hugin_pto`)
share: :class:`FormatRefused`, the refusal of a format that cannot hold a result exactly, and the checks every
writer makes before it writes (no skew where the format has none, one camera where it holds one).

A writer never drops a coefficient silently: it writes the result exactly, or writes the closest form it can
hold and says so in the file (a fit's residual), or refuses with :class:`FormatRefused` naming the format, what
it cannot hold and which format can.
"""

from __future__ import annotations

from ..errors import InputError
from ..reasons import Reason
from ..records import CalibrationResult

__all__ = ["FormatRefused", "refuse_skew", "image_paths"]


class FormatRefused(InputError):
    """A format cannot hold the result: ``format`` (its name, as ``--format`` spells it), ``code``
    (``Reason.UNREPRESENTABLE``) and the ``parameters`` it cannot hold.

    Examples
    --------
    >>> e = FormatRefused("kalibr", "radtan has no k3", parameters=("k3",))
    >>> str(e), e.format, e.code.name, e.parameters
    ('kalibr: radtan has no k3', 'kalibr', 'UNREPRESENTABLE', ('k3',))
    """

    def __init__(self, format: str, message: str, *, parameters: tuple[str, ...] = ()):
        super().__init__(f"{format}: {message}")
        self.format = format
        self.code = Reason.UNREPRESENTABLE
        self.parameters = tuple(parameters)

    def __reduce__(self):
        return (_rebuild, (self.format, str(self).split(": ", 1)[1], self.parameters))


def _rebuild(format, message, parameters):
    return FormatRefused(format, message, parameters=parameters)


def refuse_skew(result: CalibrationResult, format: str) -> None:
    """``FormatRefused`` when a camera of ``result`` has a skew (beyond 1e-9 of fx) that ``format`` cannot hold.

    >>> from selfcal import Intrinsics
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240, 2.0), (640, 480), "moving", Configuration.GENERAL)
    >>> refuse_skew(r, "kalibr")
    Traceback (most recent call last):
    ...
    selfcal.io.formats.FormatRefused: kalibr: the skew 2 px has no place in this format ...
    """
    for k in result.frames or (result.intrinsics,):
        if abs(k.skew) > 1e-9 * abs(k.fx):
            raise FormatRefused(
                format,
                f"the skew {k.skew:.6g} px has no place in this format (rectangular pixels only); "
                "calibrate with --zero-skew, or use opencv.yaml / ros, whose camera matrix holds it",
                parameters=("skew",),
            )


def image_paths(result: CalibrationResult) -> dict[str, str]:
    """Display name -> the image file it names, for the inputs that are files (``result.input["paths"]``):
    the path whose trailing components are the name (names are file names, or relative to a shared folder)."""
    paths = [str(p) for p in result.input.get("paths") or ()]
    out = {}
    for name in result.diagnostics.names:
        tail = "/" + str(name).replace("\\", "/")
        hits = [p for p in paths if ("/" + p.replace("\\", "/")).endswith(tail)]
        if len(hits) == 1:
            out[str(name)] = hits[0]
    return out
