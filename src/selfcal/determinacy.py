"""The one determinacy policy: from standard deviations and the image size, whether each parameter is determined,
weak, undetermined or unconstrained. Every stage (Kruppa, the moving-camera refinement, the rotating camera, the
distortion) and the pipeline ask this module; none keeps thresholds of its own.

The table (relative standard deviation of the parameter; a focal length relative to itself, any other length — a
principal point coordinate, a skew, a distortion centre — relative to the image's longer side, an angle in
radians):

=============  ==========  ==========  ==============  ==============
parameter      scale       weak above  undetermined    unconstrained
=============  ==========  ==========  ==============  ==============
focal length   the focal   2 %         5 %             100 % of the longer side (absolute)
other length   longer side 2 %         10 %            100 %
angle          1 rad       0.01        0.05            0.5
=============  ==========  ==========  ==============  ==============

What each level means and who acts on it:

- ``DETERMINED``: nothing to say.
- ``WEAK``: the answer stands, with a warning naming the parameter (:class:`selfcal.reasons.Reason.WEAK_PARAMETER`).
- ``UNDETERMINED``: a final answer is refused (the pipeline raises ``DegenerateError`` with
  ``Reason.UNDETERMINED_PARAMETER`` naming it); an estimator returns it flagged, so a later stage can still refine.
- ``UNCONSTRAINED``: the data carry no information at all (a standard deviation beyond the image, or not finite):
  even a start is refused.

Near a critical motion (a ring of views, coplanar centres) the noise keeps the normal matrix regular while one
direction is nearly free; ``near_critical=True`` then also calls ``WEAK`` a parameter whose relative deviation is
over :data:`NEAR_CRITICAL_RATIO` times the best one's, over :data:`NEAR_CRITICAL_MIN_PX` pixels and over
:data:`NEAR_CRITICAL_MIN_REL`.

Examples
--------
>>> from selfcal.determinacy import Determinacy, assess
>>> v = assess({"fx": 2.0, "cx": 90.0}, {"fx": 800.0, "cx": 320.0}, (640, 480))
>>> v["fx"] is Determinacy.DETERMINED, v["cx"] is Determinacy.UNDETERMINED
(True, True)

A refusal names the parameters:

>>> from selfcal.determinacy import require_determined
>>> require_determined({"fx": 60.0}, {"fx": 800.0}, (640, 480))
Traceback (most recent call last):
...
selfcal.errors.DegenerateError: the data do not determine fx (±60 px on 800.0, over 5%)
"""

from __future__ import annotations

import enum
import math
import re
from collections.abc import Mapping

from .errors import DegenerateError
from .reasons import Reason
from .records import Verdict

__all__ = [
    "Determinacy",
    "THRESHOLDS",
    "kind_of",
    "relative_stddev",
    "assess",
    "parameters_at",
    "describe",
    "require_determined",
    "verdict_from",
    "principal_point_inside",
    "NEAR_CRITICAL_RATIO",
    "NEAR_CRITICAL_MIN_PX",
    "NEAR_CRITICAL_MIN_REL",
]


class Determinacy(enum.IntEnum):
    """How well the data determine a parameter; ordered, so ``level >= Determinacy.UNDETERMINED`` reads well."""

    DETERMINED = 0
    WEAK = 1
    UNDETERMINED = 2
    UNCONSTRAINED = 3


#: ``kind -> (weak, undetermined, unconstrained)`` relative bounds (see the module's table).
THRESHOLDS = {
    "focal": (0.02, 0.05, None),  # unconstrained: the standard deviation exceeds the image's longer side
    "length": (0.02, 0.10, 1.0),
    "angle": (0.01, 0.05, 0.5),
}
NEAR_CRITICAL_RATIO = 2.5
NEAR_CRITICAL_MIN_PX = 0.5
NEAR_CRITICAL_MIN_REL = 0.005

_FOCAL = re.compile(r"^(fx|fy|f|alpha_u|alpha_v|focal)(\[\d+\])?$")
_ANGLE = re.compile(r"^(theta|angle)(\[\d+\])?$")


def kind_of(name: str) -> str:
    """``"focal"``, ``"angle"`` or ``"length"`` for a parameter name (``fx``, ``f[3]``, ``alpha_u``, ``theta``,
    ``cx``, ``u0``, ``skew``, ...)."""
    if _FOCAL.match(name):
        return "focal"
    if _ANGLE.match(name):
        return "angle"
    return "length"


def _scale(name: str, value: float | None, image_size) -> float:
    kind = kind_of(name)
    if kind == "angle":
        return 1.0
    if kind == "focal":
        if value is None or not math.isfinite(value) or value == 0:
            return float(max(image_size))
        return abs(float(value))
    return float(max(image_size))


def relative_stddev(name: str, stddev: float, value: float | None, image_size) -> float:
    """The standard deviation over the parameter's scale (see the module's table); ``inf`` when not finite."""
    s = float(stddev)
    if not math.isfinite(s):
        return math.inf
    return s / _scale(name, value, image_size)


def _level(name: str, stddev: float, value: float | None, image_size) -> Determinacy:
    s = float(stddev)
    if not math.isfinite(s):
        return Determinacy.UNCONSTRAINED
    weak, undetermined, unconstrained = THRESHOLDS[kind_of(name)]
    rel = relative_stddev(name, s, value, image_size)
    if unconstrained is None:  # a focal length: no information once its deviation exceeds the image itself
        if s > float(max(image_size)):
            return Determinacy.UNCONSTRAINED
    elif rel > unconstrained:
        return Determinacy.UNCONSTRAINED
    if rel > undetermined:
        return Determinacy.UNDETERMINED
    if rel > weak:
        return Determinacy.WEAK
    return Determinacy.DETERMINED


def _values(values) -> Mapping[str, float]:
    if values is None:
        return {}
    if isinstance(values, Mapping):
        return values
    # an Intrinsics (or any record with fx, fy, cx, cy, skew attributes)
    return {n: float(getattr(values, n)) for n in ("fx", "fy", "cx", "cy", "skew") if hasattr(values, n)}


def assess(
    stddev: Mapping[str, float], values, image_size, *, near_critical: bool = False
) -> dict[str, Determinacy]:
    """The level of every parameter in ``stddev``.

    Parameters
    ----------
    stddev : mapping name -> float
        Standard deviations (pixels; radians for angles). Fixed parameters are simply absent.
    values : mapping name -> float, or Intrinsics
        The estimates (only focal lengths' values matter: they are their own scale).
    image_size : (width, height)
    near_critical : bool, default False
        Also flag as weak the parameters much worse determined than the best one (see the module's docstring).

    Returns
    -------
    dict name -> Determinacy
    """
    vals = _values(values)
    out = {n: _level(n, s, vals.get(n), image_size) for n, s in stddev.items()}
    if near_critical and len(stddev) > 1:
        rel = {n: relative_stddev(n, s, vals.get(n), image_size) for n, s in stddev.items()}
        best = min(rel.values())
        for n, r in rel.items():
            if (
                out[n] == Determinacy.DETERMINED
                and r > NEAR_CRITICAL_RATIO * best
                and float(stddev[n]) > NEAR_CRITICAL_MIN_PX
                and r > NEAR_CRITICAL_MIN_REL
            ):
                out[n] = Determinacy.WEAK
    return out


def parameters_at(levels: Mapping[str, Determinacy], at_least: Determinacy) -> tuple[str, ...]:
    """The names whose level is ``at_least`` or worse, in the order given."""
    return tuple(n for n, lv in levels.items() if lv >= at_least)


def describe(names, stddev: Mapping[str, float], values, image_size) -> str:
    """``"fx (±60 px on 800.0, over 5%), cy (±90 px, over 10% of the image)"``: the words for a refusal."""
    vals = _values(values)
    parts = []
    for n in names:
        s = float(stddev[n])
        kind = kind_of(n)
        _, bound, _ = THRESHOLDS[kind]
        if kind == "focal":
            v = vals.get(n)
            on = f" on {abs(v):.1f}" if v is not None else ""
            parts.append(f"{n} (±{s:.3g} px{on}, over {100 * bound:.0f}%)")
        elif kind == "angle":
            parts.append(f"{n} (±{s:.3g} rad, over {bound:g} rad)")
        else:
            parts.append(f"{n} (±{s:.3g} px, over {100 * bound:.0f}% of the image)")
    return ", ".join(parts)


def require_determined(
    stddev: Mapping[str, float],
    values,
    image_size,
    *,
    at_least: Determinacy = Determinacy.UNDETERMINED,
    why: str = "",
    code: Reason = Reason.UNDETERMINED_PARAMETER,
    near_critical: bool = False,
) -> dict[str, Determinacy]:
    """Raise ``DegenerateError`` (``code``, the parameters named) when any parameter is at ``at_least`` or worse;
    else return the levels.

    ``why`` is appended to the message (e.g. the configuration of the views).
    """
    levels = assess(stddev, values, image_size, near_critical=near_critical)
    bad = parameters_at(levels, at_least)
    if bad:
        raise DegenerateError(
            "the data do not determine "
            + describe(bad, stddev, values, image_size)
            + (f": {why}" if why else ""),
            code=code,
            parameters=bad,
        )
    return levels


def verdict_from(
    levels: Mapping[str, Determinacy], *, implausible: bool = False, inconsistent: bool = False
) -> Verdict:
    """The estimator's overall :class:`selfcal.records.Verdict`: ``IMPLAUSIBLE`` over ``INCONSISTENT`` over
    ``WEAK`` (any parameter weak or worse) over ``GOOD``.

    Examples
    --------
    >>> verdict_from({"fx": Determinacy.DETERMINED, "cy": Determinacy.WEAK})
    <Verdict.WEAK: 'weak'>
    """
    if implausible:
        return Verdict.IMPLAUSIBLE
    if inconsistent:
        return Verdict.INCONSISTENT
    return Verdict.WEAK if any(lv >= Determinacy.WEAK for lv in levels.values()) else Verdict.GOOD


def principal_point_inside(intrinsics, image_size) -> bool:
    """Whether the principal point lies inside the image (pixel centres from ``0`` to ``W - 1``, ``H - 1``)."""
    w, h = image_size
    return bool(0.0 <= intrinsics.cx <= w - 1 and 0.0 <= intrinsics.cy <= h - 1)
