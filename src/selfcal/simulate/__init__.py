"""``selfcal.simulate``: the one simulator used by tests, benchmarks and the demo. Every function takes a
seeded ``numpy.random.Generator`` (or an int seed; ``None`` means seed 0).

- :mod:`.luong_faugeras` — moving camera, constant intrinsics (pairs, displacements, multi-view scenes).
- :mod:`.seo_hong` — rotating and zooming camera with per-frame intrinsics.
- :mod:`.radial` — radially symmetric cameras (barrel to para-catadioptric beyond 180 degrees), line images,
  translation tracks, a plane seen twice.
- :mod:`.render` — rendered images of a textured non-planar scene (OpenCV warps).
"""

from .luong_faugeras import *  # noqa: F401,F403
from .luong_faugeras import __all__ as _lf_all

__all__ = list(_lf_all)

# The other protocols are added by their modules as they land; each defines ``__all__``.
for _name in ("seo_hong", "radial", "render"):
    try:
        _mod = __import__(f"{__name__}.{_name}", fromlist=["__all__"])
    except ModuleNotFoundError as _exc:  # only a missing module is tolerated, never an error inside one
        if _exc.name != f"{__name__}.{_name}":
            raise
        continue
    for _sym in getattr(_mod, "__all__", []):
        globals()[_sym] = getattr(_mod, _sym)
        __all__.append(_sym)
