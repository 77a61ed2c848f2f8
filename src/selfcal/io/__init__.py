"""``selfcal.io``: the files of a calibration and the correspondence inputs other tools make.

Modules: :mod:`.atomic` (all-or-nothing writing), :mod:`.calibration_json` (``calibration.json``, schema
``selfcal.calibration/2``, writer and validating reader, which reads ``/1`` too), :mod:`.opencv_yaml`
(``opencv.yaml`` for ``cv2.FileStorage``), :mod:`.colmap` (COLMAP text model writer/reader, COLMAP database
matches), :mod:`.outputs` (``write_outputs`` in the formats chosen by name, ``write_report``); the interchange formats
:mod:`.ros_yaml` (ROS ``camera_info.yaml``), :mod:`.kalibr_yaml` (Kalibr ``camchain.yaml``), :mod:`.nerfstudio`
(``transforms.json``) and :mod:`.hugin_pto` (a Hugin ``panorama.pto`` of a rotating camera), each refusing with
:class:`.formats.FormatRefused` what it cannot hold.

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
from .formats import FormatRefused
from .hugin_pto import hugin_pto_text, write_hugin_pto
from .kalibr_yaml import kalibr_yaml_text, write_kalibr_yaml
from .nerfstudio import nerfstudio_json, write_nerfstudio
from .opencv_yaml import UNDISTORT_CRITERIA, opencv_distortion, read_opencv_yaml, write_opencv_yaml
from .outputs import (
    ALL_OUTPUT_FILES,
    DEFAULT_FORMATS,
    FORMATS,
    OUTPUT_FILES,
    Written,
    output_files,
    parse_formats,
    write_outputs,
    write_report,
)
from .ros_yaml import ros_yaml_text, write_ros_yaml

__all__ = [
    "SCHEMA",
    "SCHEMAS",
    "OUTPUT_FILES",
    "ALL_OUTPUT_FILES",
    "FORMATS",
    "DEFAULT_FORMATS",
    "parse_formats",
    "output_files",
    "Written",
    "FormatRefused",
    "ros_yaml_text",
    "write_ros_yaml",
    "kalibr_yaml_text",
    "write_kalibr_yaml",
    "nerfstudio_json",
    "write_nerfstudio",
    "hugin_pto_text",
    "write_hugin_pto",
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
