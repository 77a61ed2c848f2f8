"""``selfcal.motion``: motion after calibration, global self-calibration and Euclidean reconstruction
(Luong–Faugeras sections 4 and 5.3).

- :mod:`.factor` — FACTOR: ``E = K^T F K`` (eq. 20), its four decompositions, cheirality.
- :mod:`.refine` — MIN-LIN / MIN-DIST refinement of the five motion parameters, alone or with the intrinsics.
- :mod:`.joint` — :func:`calibrate_global`, the joint refinement of intrinsics and motions (eq. 23) then bundle
  adjustment.
- :mod:`.bundle` — bundle adjustment of shared intrinsics, all poses and all points (robust loss).
- :mod:`.reconstruction` — projection matrices, triangulation, Umeyama alignment, PLY export.
- :mod:`.register` — incremental registration: views placed by PnP with the current intrinsics and lens.
"""

from .bundle import *  # noqa: F401,F403
from .bundle import __all__ as _bundle_all
from .factor import *  # noqa: F401,F403
from .factor import __all__ as _factor_all
from .joint import *  # noqa: F401,F403
from .joint import __all__ as _joint_all
from .reconstruction import *  # noqa: F401,F403
from .reconstruction import __all__ as _rec_all
from .refine import *  # noqa: F401,F403
from .refine import __all__ as _refine_all
from .register import *  # noqa: F401,F403
from .register import __all__ as _register_all

__all__ = [*_factor_all, *_refine_all, *_joint_all, *_bundle_all, *_rec_all, *_register_all]
