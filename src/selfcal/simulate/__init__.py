"""``selfcal.simulate``: the one simulator used by tests, benchmarks and the demo. Every function takes a
seeded ``numpy.random.Generator`` (or an int seed; ``None`` means seed 0).

- :mod:`.luong_faugeras` — moving camera, constant intrinsics (pairs, displacements, multi-view scenes).
- :mod:`.seo_hong` — rotating and zooming camera with per-frame intrinsics.
- :mod:`.radial` — radially symmetric cameras (barrel to para-catadioptric beyond 180 degrees), line images,
  translation tracks, a plane seen twice.
- :mod:`.lenses` — the lenses images are rendered through and the camera's ray projection.
- :mod:`.scene` — the textured room (walls, boxes, a panel) or wall, and ray intersection with it.
- :mod:`.render` — the rasteriser (OpenCV remap) and the exact projection of world points.
- :mod:`.sequences` — rendered sequences with their ground truth (moving, rotating, fisheye, degenerate).
- :mod:`.zoom_lens` — a rotating and zooming camera through a radial lens that may change along the zoom.
- :mod:`.courtyard` — a walk round a courtyard of planar facades: views that overlap only their neighbours.

A leaf of the estimators: nothing here imports them (they are tested on what it generates).
"""

from . import courtyard, lenses, luong_faugeras, radial, render, scene, seo_hong, sequences, zoom_lens
from .courtyard import *  # noqa: F403
from .lenses import *  # noqa: F403
from .luong_faugeras import *  # noqa: F403
from .radial import *  # noqa: F403
from .render import *  # noqa: F403
from .scene import *  # noqa: F403
from .seo_hong import *  # noqa: F403
from .sequences import *  # noqa: F403
from .zoom_lens import *  # noqa: F403

__all__ = [
    *luong_faugeras.__all__,
    *seo_hong.__all__,
    *radial.__all__,
    *lenses.__all__,
    *scene.__all__,
    *render.__all__,
    *sequences.__all__,
    *courtyard.__all__,
    *zoom_lens.__all__,
]
