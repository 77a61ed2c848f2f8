"""``selfcal.simulate``: the one simulator used by tests, benchmarks and the demo. Every function takes a
seeded ``numpy.random.Generator`` (or an int seed; ``None`` means seed 0).

- :mod:`.luong_faugeras` — moving camera, constant intrinsics (pairs, displacements, multi-view scenes).
- :mod:`.seo_hong` — rotating and zooming camera with per-frame intrinsics.
- :mod:`.radial` — radially symmetric cameras (barrel to para-catadioptric beyond 180 degrees), line images,
  translation tracks, a plane seen twice.
- :mod:`.render` — rendered images of a textured non-planar scene (OpenCV remap), lenses, sequences.
"""

from . import luong_faugeras, radial, render, seo_hong
from .luong_faugeras import *  # noqa: F403
from .radial import *  # noqa: F403
from .render import *  # noqa: F403
from .seo_hong import *  # noqa: F403

__all__ = [*luong_faugeras.__all__, *seo_hong.__all__, *radial.__all__, *render.__all__]
