"""selfcal: camera self-calibration from images of an unknown scene.

Public names: :class:`Intrinsics`, the errors (:class:`SelfCalError`, :class:`InputError`,
:class:`DegenerateError`), :func:`calibrate` and the :class:`CalibrationResult` it returns, and the subpackages
``simulate``, ``twoview``, ``polysolve``, ``kruppa``, ``motion``, ``rotating``, ``distortion``, ``pipeline``,
``io``, ``report``, and ``batch`` (many sequences on dask: ``selfcal.batch(inputs, out)``, a callable package).

``import selfcal`` loads only the camera and the errors; ``calibrate``, ``CalibrationResult`` and the
subpackages are imported on first use (module ``__getattr__``, PEP 562), so that a program that only reads a
``calibration.json`` or builds an :class:`Intrinsics` does not pay for OpenCV and the pipeline.

Examples
--------
>>> import selfcal
>>> float(selfcal.Intrinsics(500, 500, 320, 240).K[0, 0])
500.0
>>> selfcal.simulate.__name__  # imported on first use
'selfcal.simulate'
"""

import importlib

from ._version import VERSION as __version__
from .camera import Intrinsics
from .errors import DegenerateError, InputError, SelfCalError

#: Names loaded on first use: name -> the module that defines it.
_LAZY = {"calibrate": "selfcal.pipeline", "CalibrationResult": "selfcal.records"}
_SUBPACKAGES = (
    "simulate",
    "twoview",
    "polysolve",
    "kruppa",
    "motion",
    "rotating",
    "distortion",
    "pipeline",
    "io",
    "report",
    "batch",
)

__all__ = [
    "Intrinsics",
    "SelfCalError",
    "InputError",
    "DegenerateError",
    "calibrate",
    "CalibrationResult",
    "batch",
    "__version__",
]


def __getattr__(name: str):
    # The one deliberate function-level import in selfcal: it keeps ``import selfcal`` cheap.
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    elif name in _SUBPACKAGES:
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later look-ups find it without coming here
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY, *_SUBPACKAGES})
