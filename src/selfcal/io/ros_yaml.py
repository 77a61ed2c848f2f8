"""``camera_info.yaml``: the calibration as ROS / ROS 2 load it (``camera_calibration_parsers``, the
``camera_info_manager`` of every camera driver): ``image_width``, ``image_height``, ``camera_name``,
``camera_matrix``, ``distortion_model``, ``distortion_coefficients``, ``rectification_matrix`` and
``projection_matrix``, each matrix as ``{rows, cols, data}`` in row-major order.

ROS's pixel convention is OpenCV's (``image_geometry`` calls OpenCV), so the numbers are selfcal's own. The lens:

- ``plumb_bob`` (``k1, k2, p1, p2, k3``): ``result.lens`` exactly, ``(k1, k2, 0, 0, k3)``; a general
  ``result.distortion`` as the OpenCV polynomial that holds it best, its fit residual in a comment;
- ``equidistant`` (``k1..k4``, ROS's name for OpenCV's fisheye model) only where a fisheye model exists: the
  fisheye fit of a general ``result.distortion`` that :func:`selfcal.distortion.sampling.best_opencv` prefers;
- no distortion: ``plumb_bob`` with five zeros (what ROS writes for an undistorted camera).

``rectification_matrix`` is the identity (one camera: nothing to rectify to) and ``projection_matrix`` is
``[K | 0]``: the rectified image keeps the camera matrix, as ``cv2.undistortPoints(x, K, d, P=K)`` does. A zooming
camera has no single ``camera_info``: the file holds frame 0 (``result.intrinsics``) and says so in a comment;
``calibration.json`` holds every frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..records import CalibrationResult
from .atomic import write_atomically
from .opencv_yaml import opencv_distortion

__all__ = ["ROS_FILE", "ros_yaml_text", "write_ros_yaml"]

#: The file name :func:`selfcal.io.write_outputs` gives it.
ROS_FILE = "camera_info.yaml"
#: OpenCV's ``distortion_model`` names -> ROS's (``sensor_msgs/distortion_models.h``).
_ROS_MODELS = {"plumb_bob": "plumb_bob", "fisheye": "equidistant", "none": "plumb_bob"}


def _matrix(name: str, M: np.ndarray) -> list[str]:
    M = np.atleast_2d(np.asarray(M, dtype=np.float64))
    data = ", ".join(repr(float(v)) for v in M.ravel())
    return [f"{name}:", f"  rows: {M.shape[0]}", f"  cols: {M.shape[1]}", f"  data: [{data}]"]


def ros_yaml_text(result: CalibrationResult, *, camera_name: str = "camera") -> str:
    """The ``camera_info`` YAML of ``result`` (see the module's docstring).

    Examples
    --------
    >>> import yaml
    >>> from selfcal import Intrinsics
    >>> from selfcal.lens import LensModel
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 790, 320, 240), (640, 480), "moving", Configuration.GENERAL,
    ...                       lens=LensModel("RADIAL3", (-0.2, 0.05, 0.01)))
    >>> info = yaml.safe_load(ros_yaml_text(r))
    >>> info["distortion_model"], info["distortion_coefficients"]["data"]
    ('plumb_bob', [-0.2, 0.05, 0.0, 0.0, 0.01])
    >>> info["projection_matrix"]["data"][:4], info["image_width"]
    ([800.0, 0.0, 320.0, 0.0], 640)

    A camera name ROS would not accept is refused:

    >>> ros_yaml_text(r, camera_name="my camera")
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: camera_name must be a ROS name (letters, digits, '_'), got 'my camera'
    """
    if not (camera_name and camera_name.replace("_", "a").isalnum() and camera_name[0].isalpha()):
        raise InputError(f"camera_name must be a ROS name (letters, digits, '_'), got {camera_name!r}")
    model, coeffs, fit_rms = opencv_distortion(result)
    K = result.intrinsics.K
    w, h = (int(v) for v in result.image_size)
    lines = [f"# selfcal {result.method} calibration (ROS camera_info, read by camera_calibration_parsers)"]
    if result.lens is not None and result.lens.model != "PINHOLE":
        lines.append(
            f"# lens {result.lens.model} {dict(zip(result.lens.names, result.lens.params, strict=True))}: exact"
        )
    elif fit_rms is not None:
        lines.append(
            f"# distortion: the best {_ROS_MODELS[model]} fit of selfcal's radial model, rms {fit_rms:.3g} px"
        )
    if result.frames is not None and len(result.frames) > 1:
        focals = ", ".join(f"{f.fx:.2f}" for f in result.frames)
        lines.append(
            f"# a zooming camera: frame 0 of {len(result.frames)} (fx per frame: {focals}); see calibration.json"
        )
    lines += [f"image_width: {w}", f"image_height: {h}", f"camera_name: {camera_name}"]
    lines += _matrix("camera_matrix", K)
    lines.append(f"distortion_model: {_ROS_MODELS[model]}")
    lines += _matrix("distortion_coefficients", np.asarray(coeffs).reshape(1, -1))
    lines += _matrix("rectification_matrix", np.eye(3))
    lines += _matrix("projection_matrix", np.hstack([K, np.zeros((3, 1))]))
    return "\n".join(lines) + "\n"


def write_ros_yaml(
    result: CalibrationResult, path, *, force: bool = False, camera_name: str = "camera"
) -> Path:
    """Write ``camera_info.yaml`` atomically (refuses to overwrite unless ``force``)."""
    return write_atomically({Path(path): ros_yaml_text(result, camera_name=camera_name)}, force=force)[0]
