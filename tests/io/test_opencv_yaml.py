"""opencv.yaml: what cv2.FileStorage reads back, and that OpenCV's undistortion with it matches the model (the
real webcam lens of ``result.lens``: exactly; a general distortion: to its fit)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal.errors import InputError
from selfcal.io import read_opencv_yaml, write_opencv_yaml
from selfcal.io.opencv_yaml import UNDISTORT_CRITERIA
from selfcal.lens import undistort_pixels


def _fs(path):
    return cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)


def test_filestorage_reads_camera_matrix_and_size(minimal_result, tmp_path):
    p = write_opencv_yaml(minimal_result, tmp_path / "opencv.yaml")
    fs = _fs(p)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), minimal_result.intrinsics.K)
    assert int(fs.getNode("image_width").real()) == 640 and int(fs.getNode("image_height").real()) == 480
    np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat(), np.zeros((1, 5)))
    assert fs.getNode("distortion_model").string() == "none" and fs.getNode("lens_model").empty()
    fs.release()
    assert [q.name for q in tmp_path.iterdir()] == ["opencv.yaml"]


def test_distortion_coefficients_undistort_like_the_model(lens_result, tmp_path):
    p = write_opencv_yaml(lens_result, tmp_path / "opencv.yaml")
    back = read_opencv_yaml(p)
    assert back["distortion_model"] == "plumb_bob"
    assert back["intrinsics"] == lens_result.intrinsics
    K, d = back["intrinsics"].K, back["distortion_coefficients"]
    rng = np.random.default_rng(0)
    x = rng.uniform([0, 0], lens_result.image_size, (300, 2))
    m = lens_result.distortion
    # The lens's distortion centre is its principal point, so OpenCV's model can hold it exactly.
    c = m.centre
    g = m.f(np.hypot(*(x - c).T)) * K[0, 0] / m.focal
    ours = (x - c) / g[:, None]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    cv = cv2.undistortPoints(x.reshape(-1, 1, 2), K, d, criteria=crit).reshape(-1, 2)
    # OpenCV distorts in (x / fx, y / fy), the radial model in square pixels: with the real fy/fx (within a
    # percent of 1) they differ by a few hundredths of a pixel (the fit itself is exact to 1e-4 px).
    cv[:, 1] *= K[1, 1] / K[0, 0]
    assert np.abs(cv - ours).max() * K[0, 0] < 0.15  # pixels


def test_zoom_writes_every_frame(zoom_result, tmp_path):
    back = read_opencv_yaml(write_opencv_yaml(zoom_result, tmp_path / "opencv.yaml"))
    assert back["frames"] == list(zoom_result.frames) and len(back["frames"]) == 6
    assert back["intrinsics"] == zoom_result.frames[0]


def test_no_overwrite(minimal_result, tmp_path):
    (tmp_path / "opencv.yaml").write_text("mine")
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_opencv_yaml(minimal_result, tmp_path / "opencv.yaml")
    assert (tmp_path / "opencv.yaml").read_text() == "mine"


def test_reader_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_opencv_yaml(tmp_path / "none.yaml")
    (tmp_path / "empty.yaml").write_text("%YAML:1.0\n---\nimage_width: 3\n")
    with pytest.raises(InputError, match="missing camera_matrix"):
        read_opencv_yaml(tmp_path / "empty.yaml")


def _grid(size, n=(41, 31)):
    """Pixels over the whole image, corners included, ``(N, 2)``."""
    w, h = size
    x, y = np.meshgrid(np.linspace(0, w - 1, n[0]), np.linspace(0, h - 1, n[1]))
    return np.column_stack([x.ravel(), y.ravel()])


def test_lens_coefficients_rectify_as_selfcal(webcam_result, tmp_path):
    r, lens = webcam_result, webcam_result.lens
    p = write_opencv_yaml(r, tmp_path / "opencv.yaml")
    fs = _fs(p)
    K, d = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
    assert fs.getNode("distortion_model").string() == "plumb_bob"
    assert fs.getNode("lens_model").string() == lens.model == "RADIAL3"
    assert fs.getNode("distortion_fit_rms_px").empty()  # the lens is exact, not a fit
    fs.release()
    k1, k2, k3 = lens.params
    assert d.tolist() == [k1, k2, 0.0, 0.0, k3] and d[0] < -0.2  # the webcam's barrel
    x = _grid(r.image_size)
    ours = undistort_pixels(x, r.intrinsics.K, lens.params)
    assert np.all(np.isfinite(ours))
    src = x.reshape(-1, 1, 2)
    cv = cv2.undistortPoints(src, K, d, P=K, criteria=UNDISTORT_CRITERIA).reshape(-1, 2)
    assert np.abs(cv - ours).max() < 1e-6  # pixels
    assert np.abs(ours - x).max() > 50  # and the lens moves the corners far
    # OpenCV's default (5 iterations, no convergence test) stops short in the corners of this lens.
    short = cv2.undistortPoints(src, K, d, P=K).reshape(-1, 2)
    assert np.abs(short - ours).max() > 1e-3
    back = read_opencv_yaml(p)
    assert back["lens_model"] == "RADIAL3" and back["intrinsics"] == r.intrinsics
