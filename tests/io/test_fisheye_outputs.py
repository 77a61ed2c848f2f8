"""The bundle adjustment's fisheye lens (``result.lens`` ``OPENCV_FISHEYE``, Kannala-Brandt) in the outputs:
opencv.yaml as ``cv2.fisheye`` reads it, COLMAP's ``OPENCV_FISHEYE`` as pycolmap projects it, calibration.json
read back, ROS / Kalibr ``equidistant``."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from selfcal import Intrinsics
from selfcal.io import (
    read_calibration,
    read_colmap_model,
    read_opencv_yaml,
    write_calibration,
    write_colmap,
    write_opencv_yaml,
)
from selfcal.io.kalibr_yaml import kalibr_yaml_text
from selfcal.io.ros_yaml import ros_yaml_text
from selfcal.lens import FISHEYE, LensModel, fisheye_project, undistort_pixels
from selfcal.records import CalibrationResult, Configuration, Diagnostics

try:
    import pycolmap
except ImportError:
    pycolmap = None

KB = (0.021, -0.0084, 0.0012, 0.0)


@pytest.fixture(scope="module")
def fisheye_result() -> CalibrationResult:
    """A 120-degree camera (800x600, f 475) with a fisheye lens, two poses and points seen in both, their tracks
    projected through the lens (0.3 px off, so the written errors are not all 0)."""
    K = Intrinsics(475.0, 475.0, 403.0, 296.0)
    rng = np.random.default_rng(0)
    th = np.deg2rad(rng.uniform(0, 55, 40))
    ph = rng.uniform(0, 2 * np.pi, 40)
    X = np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)]) * 5.0
    poses = (
        (np.eye(3), np.zeros(3)),
        (Rotation.from_rotvec([0, 0.05, 0.02]).as_matrix(), np.array([0.3, 0, 0])),
    )
    obs = np.array([fisheye_project(X @ R.T + t, KB) @ K.K[:2, :2].T + K.K[:2, 2] + 0.3 for R, t in poses])
    cov = np.diag([1e-6, 4e-7, 1e-7, 0.0])
    lens = LensModel(FISHEYE, KB, cov, ("lens OPENCV_FISHEYE (k1, k2, k3) and square pixels chosen by BIC",))
    return CalibrationResult(
        K,
        (800, 600),
        "moving",
        Configuration.GENERAL,
        lens=lens,
        poses=poses,
        points=X,
        diagnostics=Diagnostics(names=("a.png", "b.png"), views=(0, 1), observations=obs),
    )


def _grid(size, n=(21, 15)):
    w, h = size
    return np.stack(np.meshgrid(np.linspace(0, w - 1, n[0]), np.linspace(0, h - 1, n[1])), -1).reshape(-1, 2)


def test_opencv_yaml_is_cv2_fisheye(fisheye_result, tmp_path):
    r = fisheye_result
    p = write_opencv_yaml(r, tmp_path / "opencv.yaml")
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
    assert fs.getNode("distortion_model").string() == "fisheye"
    assert fs.getNode("lens_model").string() == FISHEYE
    fs.release()
    assert "cv2.fisheye.undistortPoints" in p.read_text()
    assert D.tolist() == list(KB)
    x = _grid(r.image_size)
    ours = undistort_pixels(x, r.intrinsics.K, r.lens)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    cv = cv2.fisheye.undistortPoints(x.reshape(-1, 1, 2), K, D, P=K, criteria=crit).reshape(-1, 2)
    assert np.all(np.isfinite(ours)) and np.abs(ours - x).max() > 200  # the corners move far
    assert np.abs(cv - ours).max() < 1e-6  # pixels
    back = read_opencv_yaml(p)
    assert back["distortion_model"] == "fisheye" and back["lens_model"] == FISHEYE
    assert back["distortion_coefficients"].tolist() == list(KB)


@pytest.mark.skipif(pycolmap is None, reason="pycolmap is not installed (pip install pycolmap)")
def test_colmap_opencv_fisheye_as_pycolmap_projects_it(fisheye_result, tmp_path):
    r = fisheye_result
    i = r.intrinsics
    write_colmap(r, tmp_path)
    rec = pycolmap.Reconstruction(str(tmp_path))
    cam = rec.cameras[1]
    assert cam.model_name == "OPENCV_FISHEYE"
    np.testing.assert_array_equal(cam.params, [i.fx, i.fy, i.cx + 0.5, i.cy + 0.5, *KB])
    th = np.deg2rad(np.linspace(0, 80, 30))
    Xc = np.column_stack([np.sin(th), 0.3 * np.sin(th), np.cos(th)]) * 3.0
    ours = fisheye_project(Xc, KB) @ i.K[:2, :2].T + i.K[:2, 2]
    np.testing.assert_allclose(cam.img_from_cam(Xc) - 0.5, ours, rtol=0, atol=1e-6)  # pixels
    written = np.array([p.error for p in rec.points3D.values()])  # our per-point errors, through the lens
    rec.update_point_3d_errors()
    np.testing.assert_allclose([p.error for p in rec.points3D.values()], written, rtol=1e-9, atol=1e-9)
    assert np.allclose(written, 0.3 * np.sqrt(2), atol=0.05)
    back = read_colmap_model(tmp_path).cameras[1]
    assert back.lens == LensModel(FISHEYE, KB) and back.intrinsics == i


def test_calibration_json_carries_the_fisheye(fisheye_result, tmp_path):
    r = fisheye_result
    back = read_calibration(write_calibration(r, tmp_path / "calibration.json")).lens
    assert (back.model, back.params, back.colmap_id, back.opencv) == (FISHEYE, KB, 5, KB)
    np.testing.assert_array_equal(back.covariance, r.lens.covariance)
    assert back.reasons == r.lens.reasons


def test_ros_and_kalibr_write_equidistant(fisheye_result):
    r = fisheye_result
    assert "distortion_model: equidistant" in ros_yaml_text(r)
    text = kalibr_yaml_text(r)
    assert "distortion_model: equidistant" in text and "0.021" in text
