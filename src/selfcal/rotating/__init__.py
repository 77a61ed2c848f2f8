"""``selfcal.rotating``: a camera rotating about its centre with per-frame intrinsics (Seo & Hong 1999).

- :func:`calibrate` — per-frame K and rotations from the homographies frame 0 -> k (models ``"varying"``,
  ``"varying-known-aspect"``, ``"zoom-pp-known-aspect"`` (the principal point following the zoom),
  ``"shared-pp"``, ``"shared-pp-known-aspect"``, ``"constant"``), with a
  maximum-likelihood refinement on the matches of any pairs of frames (:func:`chain_from_first` chains their
  homographies into the start) that can hold the radial lens (``lens="auto"``: the ladder of :mod:`selfcal.lens` chosen by BIC, ``k1`` shared or
  following the zoom; :mod:`.lens_fit`).
- :func:`track` — a sequence of frames or frame-to-frame matches in, per-frame focal, principal point and
  pan/tilt/roll out, unreliable frames flagged.
- :func:`mosaic` — the frames warped onto a cylinder or a plane with the recovered rotations.
- :func:`pan_tilt_roll`, :func:`rotation_from_pan_tilt_roll` — angle conventions.
"""

from .angles import pan_tilt_roll, rotation_from_pan_tilt_roll
from .calibration import MIN_HOMOGRAPHIES, MODELS, RotatingResult, calibrate, chain_from_first
from .mosaic import mosaic
from .track import TrackResult, track

__all__ = [
    "MODELS",
    "MIN_HOMOGRAPHIES",
    "RotatingResult",
    "calibrate",
    "chain_from_first",
    "pan_tilt_roll",
    "rotation_from_pan_tilt_roll",
    "TrackResult",
    "track",
    "mosaic",
]
