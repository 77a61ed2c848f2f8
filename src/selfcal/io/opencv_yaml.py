"""``opencv.yaml``: the calibration as ``cv2.FileStorage`` writes and reads it (``camera_matrix``,
``distortion_coefficients``, ``image_width`` / ``image_height``), and its reader.

The keys follow OpenCV's ``calibration.cpp`` sample, so tools that load its output load this file.
``distortion_model`` is ``"plumb_bob"`` (5 coefficients k1, k2, p1, p2, k3: use ``cv2.undistort``), ``"fisheye"``
(4 coefficients k1..k4: use ``cv2.fisheye``) or ``"none"``. The pixel convention is OpenCV's own.

Which lens the coefficients hold:

- ``result.lens`` (the moving camera's radial lens, :mod:`selfcal.lens`) when it is not ``PINHOLE``: its own
  vector ``(k1, k2, 0, 0, 0)``, exact (OpenCV's radial model is the same function), with ``lens_model`` its name
  (``SIMPLE_RADIAL`` / ``RADIAL``). ``cv2.undistortPoints(x, camera_matrix, distortion_coefficients,
  P=camera_matrix, criteria=UNDISTORT_CRITERIA)`` is :func:`selfcal.lens.undistort_pixels` (OpenCV's default of 5
  iterations stops short: 7e-3 px in the corners of a webcam's lens).
- ``result.lens`` when it is ``OPENCV_FISHEYE`` (the bundle adjustment's fisheye branch, a wide lens):
  ``distortion_model: fisheye`` with its ``(k1, k2, k3, k4)``, exact: ``cv2.fisheye.undistortPoints(x,
  camera_matrix, distortion_coefficients, P=camera_matrix)`` is :func:`selfcal.lens.undistort_pixels` for rays
  under 90 degrees (``cv2.fisheye.undistortImage`` rectifies an image).
- else ``result.distortion`` (a general ``RadialModel``): the best-fitting OpenCV model, with
  ``distortion_fit_rms_px`` the fit's residual and ``distortion_centre`` selfcal's distortion centre (OpenCV's
  models distort about the principal point of ``camera_matrix``; they are exact only where the two coincide).
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from ..camera import Intrinsics
from ..distortion.sampling import OPENCV_NAMES, best_opencv, radial_model
from ..errors import InputError, SelfCalError
from ..lens import FISHEYE
from ..records import CalibrationResult
from ..report.views import radial_lens
from .atomic import write_atomically

__all__ = ["UNDISTORT_CRITERIA", "opencv_distortion", "write_opencv_yaml", "read_opencv_yaml"]

#: ``criteria`` for ``cv2.undistortPoints`` that iterate until convergence (to about 1e-10 px).
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)


def opencv_distortion(result: CalibrationResult) -> tuple[str, np.ndarray, float | None]:
    """``(distortion_model, coefficients, fit_rms_px)``: the lens's own ``("plumb_bob", (k1, k2, 0, 0, k3),
    None)`` when ``result.lens`` distorts (exact, no fit; ``("fisheye", (k1, k2, k3, k4), None)`` for an
    ``OPENCV_FISHEYE`` lens), else the OpenCV model best holding
    ``result.distortion`` (:func:`selfcal.distortion.sampling.best_opencv`), else ``("none", zeros(5), None)``.

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> from selfcal.lens import LensModel
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL,
    ...                       lens=LensModel("RADIAL", (-0.2, 0.05)))
    >>> model, coeffs, _ = opencv_distortion(r)
    >>> model, coeffs.tolist()
    ('plumb_bob', [-0.2, 0.05, 0.0, 0.0, 0.0])
    >>> import dataclasses
    >>> model, coeffs, _ = opencv_distortion(dataclasses.replace(r, lens=LensModel(FISHEYE, (0.02, -0.01, 0, 0))))
    >>> model, coeffs.tolist()
    ('fisheye', [0.02, -0.01, 0.0, 0.0])
    """
    lens = radial_lens(result)
    if lens is not None:
        kind = "fisheye" if lens.model == FISHEYE else "opencv"
        return OPENCV_NAMES[kind], np.asarray(lens.opencv, dtype=np.float64), None
    if result.distortion is None:
        return "none", np.zeros(5), None
    best = best_opencv(result.distortion, result.intrinsics.fx)
    return OPENCV_NAMES[best.kind], np.asarray(best.coeffs, dtype=np.float64), best.rms


def opencv_writer(result: CalibrationResult):
    """A function ``write(path)`` that writes ``opencv.yaml`` for ``result`` with ``cv2.FileStorage``."""
    model, coeffs, fit_rms = opencv_distortion(result)
    lens = radial_lens(result)
    w, h = (int(v) for v in result.image_size)
    centre = None if result.distortion is None else radial_model(result.distortion).centre

    def write(tmp: Path) -> None:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        if not fs.isOpened():
            raise InputError(f"cv2.FileStorage cannot open {tmp} for writing")
        try:
            fs.write("calibration_time", time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()))
            fs.write("image_width", w)
            fs.write("image_height", h)
            fs.write("camera_matrix", result.intrinsics.K)
            fs.write("distortion_model", model)
            fs.write("distortion_coefficients", coeffs.reshape(1, -1))
            if lens is not None:
                fs.writeComment(
                    f"selfcal lens {lens.model} ({', '.join(lens.names)}) about the principal point, exact:"
                )
                fs.writeComment(
                    "cv2.fisheye.undistortPoints(x, camera_matrix, distortion_coefficients, P=camera_matrix) "
                    "rectifies as selfcal does (rays under 90 degrees; cv2.fisheye.undistortImage for images)"
                    if lens.model == FISHEYE
                    else "cv2.undistortPoints(x, camera_matrix, distortion_coefficients, P=camera_matrix, "
                    "criteria=(COUNT + EPS, 50, 1e-10)) rectifies as selfcal does"
                )
                fs.write("lens_model", lens.model)
            elif fit_rms is not None:
                fs.write("distortion_fit_rms_px", float(fit_rms))
                # OpenCV distorts about the principal point; where selfcal's centre differs, say by how much.
                fs.write("distortion_centre", centre.reshape(1, 2))
            if result.rms is not None:
                fs.write("avg_reprojection_error", float(result.rms))
            if result.frames is not None:
                fs.write("nframes", len(result.frames))
                fs.write("frame_camera_matrices", np.array([f.K.ravel() for f in result.frames]))
            fs.write("method", result.method)
            fs.write("configuration", str(result.configuration))
        finally:
            fs.release()

    return write


def write_opencv_yaml(result: CalibrationResult, path, *, force: bool = False) -> Path:
    """Write ``opencv.yaml`` atomically with ``cv2.FileStorage`` (refuses to overwrite unless ``force``).

    Examples
    --------
    >>> import tempfile, pathlib, cv2
    >>> from selfcal import Intrinsics
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 790, 320, 240), (640, 480), "moving", Configuration.GENERAL)
    >>> p = write_opencv_yaml(r, pathlib.Path(tempfile.mkdtemp()) / "opencv.yaml")
    >>> fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    >>> fs.getNode("camera_matrix").mat()[1, 1], fs.getNode("image_width").real()
    (np.float64(790.0), 640.0)
    """
    return write_atomically({Path(path): opencv_writer(result)}, force=force)[0]


def read_opencv_yaml(path) -> dict:
    """Read an OpenCV calibration file: ``{"intrinsics", "distortion_model", "distortion_coefficients",
    "image_size", "frames", "lens_model"}`` (``frames`` a list of Intrinsics or ``None``; ``lens_model`` selfcal's
    lens name or ``None``). ``InputError`` when keys are missing."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise InputError(f"{path} is not an OpenCV FileStorage file: {exc.msg.strip()}") from None
    try:
        K = fs.getNode("camera_matrix").mat()
        if K is None:
            raise InputError(f"{path}: missing camera_matrix")
        try:
            intr = Intrinsics.from_K(K)
        except SelfCalError as exc:
            raise InputError(f"{path}: camera_matrix: {exc}") from None
        d = fs.getNode("distortion_coefficients").mat()
        model = fs.getNode("distortion_model").string() or ("plumb_bob" if d is not None else "none")
        frames = fs.getNode("frame_camera_matrices").mat()
        lens_model = fs.getNode("lens_model").string() or None
        size = (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real()))
    finally:
        fs.release()
    return {
        "intrinsics": intr,
        "distortion_model": model,
        "distortion_coefficients": np.zeros(5) if d is None else d.ravel(),
        "image_size": size,
        "frames": None if frames is None else [Intrinsics.from_K(k.reshape(3, 3)) for k in frames],
        "lens_model": lens_model,
    }
