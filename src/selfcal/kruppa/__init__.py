"""``selfcal.kruppa``: self-calibration of a moving camera with constant intrinsics from the fundamental
matrices of its displacements (section 3 of Luong & Faugeras 1997).

- :mod:`.fundamentals` — validation of the fundamental matrices and the degeneracies visible in them alone.
- :mod:`.normalization` — the image normalisation the solvers work in.
- :mod:`.models` — the parameter models of section 3.3 (five, four with zero skew, two with the principal point
  fixed) and the default guess.
- :mod:`.equations` — Kruppa equations (epipole and SVD forms), Huang–Faugeras, Trivedi, orthogonality.
- :mod:`.continuation` — all roots by homotopy continuation, voting (section 3.2).
- :mod:`.optimize` — least squares of the proportionality error (section 3.3, eq. 19 corrected).
- :mod:`.kalman` — the iterated extended Kalman filter (section 3.3).
- :mod:`.identifiability` — which parameters a set of displacements leaves undetermined.
- :mod:`.calibrate` — :func:`calibrate`, the entry point.
"""

from .calibrate import METHODS, KruppaResult, calibrate
from .continuation import Candidate, ContinuationResult, relative_distance, solve_continuation
from .equations import *  # noqa: F401,F403
from .equations import __all__ as _eq_all
from .fundamentals import distinct_displacements
from .identifiability import Identifiability, check_determined, check_identifiable, identifiability
from .kalman import KruppaFilter
from .optimize import OptimizeResult, solve_optimize

__all__ = [
    "calibrate",
    "KruppaResult",
    "METHODS",
    "solve_continuation",
    "ContinuationResult",
    "Candidate",
    "relative_distance",
    "solve_optimize",
    "OptimizeResult",
    "KruppaFilter",
    "identifiability",
    "check_identifiable",
    "check_determined",
    "distinct_displacements",
    "Identifiability",
    *_eq_all,
]
