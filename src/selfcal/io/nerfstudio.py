"""``transforms.json``: the calibration and the poses as Nerfstudio's data parser reads them (the input of NeRF
and Gaussian-splatting trainers, which otherwise get it from COLMAP through ``ns-process-data``).

The schema, field by field (``nerfstudio/data/dataparsers/nerfstudio_dataparser.py``):

- ``camera_model``: ``"OPENCV"`` (``k1, k2, k3, k4`` radial on the normalised radius squared, ``p1, p2``
  tangential) or ``"OPENCV_FISHEYE"`` (``k1..k4`` on the angle);
- ``fl_x, fl_y, cx, cy, w, h``: at the top level when every frame shares them, else in each frame (a zoom);
- ``k1, k2, k3, k4, p1, p2``: at the top level (the parser reads the distortion there only);
- ``frames``: per image, ``file_path`` (relative to the file's folder where the image is a file, else its name)
  and ``transform_matrix``, the 4x4 camera-to-world matrix in the OpenGL convention (camera x right, y up, z
  back: the camera looks down -z).

Conversions from selfcal's conventions:

- pixels: Nerfstudio puts the centre of pixel ``(i, j)`` at ``(i + 0.5, j + 0.5)`` (it casts rays through
  ``index + 0.5``, as COLMAP, from which its ``ns-process-data`` copies ``cx``); selfcal at ``(i, j)``, so
  ``cx = selfcal cx + 0.5`` (and ``cy``);
- poses: selfcal's ``x ~ K (R X + t)`` is the world-to-camera map of OpenCV's camera (x right, y down, z
  forward); its camera-to-world matrix is ``[R^T | -R^T t]``, and OpenGL's camera flips y and z:
  ``transform_matrix = [R^T | -R^T t] diag(1, -1, -1, 1)``. The world frame is selfcal's (no reorientation; the
  parser's ``orientation_method`` and ``auto_scale_poses`` re-centre it as they do COLMAP's);
- the lens: ``result.lens`` exactly as ``k1, k2, k3`` (``k4 = p1 = p2 = 0``): Nerfstudio's radial factor
  ``1 + k1 r^2 + k2 r^4 + k3 r^6 + k4 r^8`` is OpenCV's; a general ``result.distortion`` as its best OpenCV
  fit, polynomial or fisheye (``selfcal_distortion_fit_rms_px`` gives the fit's residual; the parser ignores
  keys it does not know).

Nerfstudio has no skew: a skew is refused (:class:`FormatRefused`), and so is a result without poses.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..records import CalibrationResult
from ..report.views import posed_views
from .atomic import write_atomically
from .calibration_json import checked_poses, pose_names
from .formats import FormatRefused, image_paths, refuse_skew
from .opencv_yaml import opencv_distortion

__all__ = ["NERFSTUDIO_FILE", "OPENGL_FROM_OPENCV", "transform_matrix", "nerfstudio_json", "write_nerfstudio"]

#: The file name :func:`selfcal.io.write_outputs` gives it.
NERFSTUDIO_FILE = "transforms.json"
#: OpenCV's camera axes (x right, y down, z forward) to OpenGL's (x right, y up, z back).
OPENGL_FROM_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
#: Nerfstudio's pixel centres are at ``index + 0.5``; selfcal's at ``index``.
_SHIFT = 0.5


def transform_matrix(R, t) -> np.ndarray:
    """Nerfstudio's camera-to-world ``transform_matrix`` (OpenGL camera axes) of selfcal's pose
    ``x ~ K (R X + t)``.

    >>> T = transform_matrix(np.eye(3), [0.0, 0.0, 2.0])
    >>> T[:3, 3].tolist(), T[:3, 2].tolist()   # the centre, and the camera's back (+z) in the world
    ([0.0, 0.0, -2.0], [0.0, 0.0, -1.0])
    """
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64).reshape(3)
    c2w = np.eye(4)
    c2w[:3, :3] = R.T
    c2w[:3, 3] = -R.T @ t
    return c2w @ OPENGL_FROM_OPENCV


def _camera(k, w: int, h: int) -> dict:
    return {"fl_x": k.fx, "fl_y": k.fy, "cx": k.cx + _SHIFT, "cy": k.cy + _SHIFT, "w": w, "h": h}


def nerfstudio_json(result: CalibrationResult, out_dir=None) -> str:
    """``transforms.json`` for ``result`` (see the module's docstring); ``file_path`` is relative to ``out_dir``
    (the folder the file goes to) where an image is a file and ``out_dir`` is given, else the image's name.

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> from selfcal.lens import LensModel
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 790, 320, 240), (640, 480), "moving", Configuration.GENERAL,
    ...                       poses=((np.eye(3), np.zeros(3)),), lens=LensModel("SIMPLE_RADIAL", (-0.1,)))
    >>> doc = json.loads(nerfstudio_json(r))
    >>> doc["camera_model"], doc["fl_x"], doc["cx"], doc["k1"], doc["frames"][0]["file_path"]
    ('OPENCV', 800.0, 320.5, -0.1, 'frame_0000')

    Without poses there is nothing for a trainer to place:

    >>> nerfstudio_json(CalibrationResult(Intrinsics(800, 790, 320, 240), (640, 480), "distortion",
    ...                                   Configuration.GENERAL))
    Traceback (most recent call last):
    ...
    selfcal.io.formats.FormatRefused: nerfstudio: the result has no camera poses ...
    """
    refuse_skew(result, "nerfstudio")
    poses = checked_poses(result)
    if not poses:
        raise FormatRefused(
            "nerfstudio",
            f"the result has no camera poses (method {result.method!r}): transforms.json places each image "
            "by its pose; calibration.json and opencv.yaml hold the camera",
            parameters=("poses",),
        )
    w, h = (int(v) for v in result.image_size)
    model, coeffs, fit_rms = opencv_distortion(result)
    doc: dict = {}
    if model == "fisheye":
        doc["camera_model"] = "OPENCV_FISHEYE"
        lens = dict(zip(("k1", "k2", "k3", "k4"), (float(v) for v in coeffs), strict=True))
        lens.update(p1=0.0, p2=0.0)
    else:
        doc["camera_model"] = "OPENCV"
        k1, k2, p1, p2, k3 = (float(v) for v in coeffs)
        lens = {"k1": k1, "k2": k2, "k3": k3, "k4": 0.0, "p1": p1, "p2": p2}
    frames = list(result.frames) if result.frames is not None else [result.intrinsics] * len(poses)
    shared = len(set(frames)) == 1
    if shared:
        doc.update(_camera(frames[0], w, h))
    doc.update(lens)
    if fit_rms is not None:
        doc["selfcal_distortion_fit_rms_px"] = float(fit_rms)
    files = image_paths(result)
    names = pose_names(result)
    posed, all_names = posed_views(result), result.diagnostics.names
    views = [all_names[v] for v in posed] if posed is not None and all_names else names
    out = None if out_dir is None else Path(out_dir).resolve()
    doc["frames"] = []
    for v, ((R, t), name, view) in enumerate(zip(poses, names, views, strict=True)):
        path = files.get(str(view))
        if path is not None and out is not None:
            path = os.path.relpath(Path(path).resolve(), out).replace(os.sep, "/")
        frame = {"file_path": path or name, "transform_matrix": transform_matrix(R, t).tolist()}
        if not shared:
            frame.update(_camera(frames[v] if len(frames) == len(poses) else frames[0], w, h))
        doc["frames"].append(frame)
    return json.dumps(doc, indent=2) + "\n"


def write_nerfstudio(result: CalibrationResult, path, *, force: bool = False) -> Path:
    """Write ``transforms.json`` atomically (``file_path`` relative to its folder; refuses to overwrite unless
    ``force``)."""
    path = Path(path)
    return write_atomically({path: nerfstudio_json(result, path.parent)}, force=force)[0]
