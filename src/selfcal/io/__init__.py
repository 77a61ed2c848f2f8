"""``selfcal.io``: the files of a calibration and the correspondence inputs other tools make.

Modules: :mod:`.atomic` (all-or-nothing writing), :mod:`.calibration_json` (``calibration.json``, schema
``selfcal.calibration/2``, writer and validating reader, which reads ``/1`` too), :mod:`.opencv_yaml`
(``opencv.yaml`` for ``cv2.FileStorage``), :mod:`.colmap` (COLMAP text model writer/reader, COLMAP database
matches), :mod:`.outputs` (``write_outputs``, ``write_report``).

Layers: io reads the records of :mod:`selfcal.records` (never the pipeline) and sits above :mod:`selfcal.report`,
which renders the page that :func:`write_outputs` writes. The distortion's samples and its OpenCV model come from
:mod:`selfcal.distortion.sampling`, shared with the report.
"""

from .atomic import write_atomically
from .calibration_json import (
    SCHEMA,
    SCHEMAS,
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
from .opencv_yaml import UNDISTORT_CRITERIA, opencv_distortion, read_opencv_yaml, write_opencv_yaml
from .outputs import OUTPUT_FILES, write_outputs, write_report

__all__ = [
    "SCHEMA",
    "SCHEMAS",
    "OUTPUT_FILES",
    "write_outputs",
    "write_report",
    "write_atomically",
    "calibration_to_dict",
    "calibration_to_json",
    "write_calibration",
    "read_calibration",
    "UNDISTORT_CRITERIA",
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
]
