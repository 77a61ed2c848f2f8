"""``selfcal.pipeline``: from images (files, folders, globs, video) or correspondences to a calibration.

Modules: :mod:`.inputs` (reading frames), :mod:`.features` (SIFT/ORB, matching, KLT), :mod:`.tracks` (multi-view
tracks), :mod:`.correspondences` (JSON/CSV/COLMAP matches), :mod:`.geometry` (two-view geometry per pair),
:mod:`.choose` (the ``mode="auto"`` decision), :mod:`.options` (``CalibrateOptions``), :mod:`.stages` (the
stages of a calibration), :mod:`.calibrate` (``calibrate``: their order), :mod:`.command` (``selfcal
calibrate``). The records (``CalibrationResult``, ``PairGeometry``, ``Diagnostics``) live in
:mod:`selfcal.records` and are re-exported here.
"""

from ..records import PARAMETER_NAMES, CalibrationResult, Diagnostics, PairGeometry
from .calibrate import calibrate
from .choose import Decision, choose_mode
from .correspondences import Correspondences, read_correspondences
from .features import Features, detect, klt_tracks, match
from .geometry import candidate_pairs, pair_geometry
from .inputs import Source, iter_frames, read_image, resolve_inputs
from .options import CalibrateOptions
from .tracks import build_tracks, track_lengths

__all__ = [
    "calibrate",
    "CalibrateOptions",
    "CalibrationResult",
    "Diagnostics",
    "PARAMETER_NAMES",
    "Decision",
    "choose_mode",
    "Correspondences",
    "read_correspondences",
    "Features",
    "detect",
    "match",
    "klt_tracks",
    "PairGeometry",
    "pair_geometry",
    "candidate_pairs",
    "Source",
    "resolve_inputs",
    "read_image",
    "iter_frames",
    "build_tracks",
    "track_lengths",
]
