"""``selfcal.io``: the outputs of a calibration and the correspondence inputs other tools make.

Modules: :mod:`.atomic` (all-or-nothing writing), :mod:`.calibration_json` (``calibration.json``, schema
``selfcal.calibration/1``, writer and validating reader), :mod:`.opencv_yaml` (``opencv.yaml`` for
``cv2.FileStorage``), :mod:`.colmap` (COLMAP text model writer/reader, COLMAP database matches),
:mod:`.radial_fit` (a ``RadialModel`` sampled, and its best OpenCV model), :mod:`.outputs` (``write_outputs``).
"""

from .atomic import write_atomically
from .calibration_json import (
    SCHEMA,
    calibration_to_dict,
    calibration_to_json,
    read_calibration,
    write_calibration,
)
from .colmap import (
    ColmapCamera,
    ColmapImage,
    ColmapModel,
    colmap_camera,
    colmap_text,
    read_colmap_matches,
    read_colmap_model,
    write_colmap,
)
from .opencv_yaml import opencv_distortion, read_opencv_yaml, write_opencv_yaml
from .outputs import OUTPUT_FILES, write_outputs
from .radial_fit import best_opencv, model_from_samples, sample_radial

__all__ = [
    "SCHEMA",
    "OUTPUT_FILES",
    "write_outputs",
    "write_atomically",
    "calibration_to_dict",
    "calibration_to_json",
    "write_calibration",
    "read_calibration",
    "opencv_distortion",
    "write_opencv_yaml",
    "read_opencv_yaml",
    "colmap_camera",
    "colmap_text",
    "write_colmap",
    "read_colmap_model",
    "read_colmap_matches",
    "ColmapCamera",
    "ColmapImage",
    "ColmapModel",
    "best_opencv",
    "sample_radial",
    "model_from_samples",
]
