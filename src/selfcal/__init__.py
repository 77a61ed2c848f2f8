"""selfcal: camera self-calibration from images of an unknown scene.

Public names: :class:`Intrinsics`, the errors (:class:`SelfCalError`, :class:`InputError`,
:class:`DegenerateError`) and the subpackages ``simulate``, ``twoview``, ``polysolve``, ``kruppa``,
``motion``, ``rotating``, ``distortion``, ``pipeline``, ``io``, ``report``.
"""

from importlib.metadata import PackageNotFoundError, version

from .camera import Intrinsics
from .errors import DegenerateError, InputError, SelfCalError
from .pipeline import CalibrationResult, calibrate

try:
    __version__ = version("selfcal")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0"

__all__ = [
    "Intrinsics",
    "SelfCalError",
    "InputError",
    "DegenerateError",
    "calibrate",
    "CalibrationResult",
    "__version__",
]
