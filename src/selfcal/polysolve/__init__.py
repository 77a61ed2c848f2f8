"""``selfcal.polysolve``: every root of a square system of quadratic polynomials by homotopy continuation
(total-degree start system, random complex gamma, projective patch, batched path tracking with an end game).

- :mod:`.system` — :class:`QuadraticSystem`, the coefficient-tensor representation.
- :mod:`.homotopy` — :func:`solve`, :class:`TrackerOptions` (its options), :class:`HomotopyResult`,
  :class:`PathStatus`, :func:`generic_start` (the cached start system of the parameter homotopy).
"""

from .homotopy import HomotopyResult, PathStatus, TrackerOptions, generic_start, solve
from .system import QuadraticSystem, as_coefficients

__all__ = [
    "QuadraticSystem",
    "as_coefficients",
    "solve",
    "HomotopyResult",
    "PathStatus",
    "TrackerOptions",
    "generic_start",
]
