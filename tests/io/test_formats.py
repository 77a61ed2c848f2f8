"""The interchange formats on real pipeline results: ROS camera_info and Kalibr camchain YAML (read with PyYAML,
as their YAML parsers do, key by key), Nerfstudio's transforms.json (its data parser's schema field by field, and
its camera model re-projecting the real points), Hugin's .pto (PanoTools' documented equations, and Hugin's own
``pano_trafo`` where it is installed); the selection by name and the refusals."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from selfcal.cli import main
from selfcal.errors import InputError
from selfcal.io import (
    ALL_OUTPUT_FILES,
    FormatRefused,
    hugin_pto_text,
    kalibr_yaml_text,
    nerfstudio_json,
    output_files,
    parse_formats,
    ros_yaml_text,
    write_outputs,
)
from selfcal.lens import LensModel, distort, undistort
from selfcal.pipeline import command
from selfcal.reasons import Reason


def _observations(result):
    obs = np.asarray(result.diagnostics.observations, dtype=np.float64)
    assert obs.shape[0] == len(result.poses)
    return obs


def _project(result, X, R, t):
    """selfcal's camera: ``x ~ K distort(R X + t)``."""
    Xc = X @ np.asarray(R).T + t
    xn = Xc[:, :2] / Xc[:, 2:]
    if result.lens is not None:
        xn = distort(xn, result.lens.params)
    K = result.intrinsics.K
    return xn @ K[:2, :2].T + K[:2, 2]


# ---------------------------------------------------------------------------------------------------- ROS
def test_ros_camera_info_holds_the_real_lens_exactly(webcam_result):
    r = webcam_result
    info = yaml.safe_load(ros_yaml_text(r))
    keys = {"image_width", "image_height", "camera_name", "camera_matrix", "distortion_model"}
    keys |= {"distortion_coefficients", "rectification_matrix", "projection_matrix"}
    assert keys <= set(info)
    assert (info["image_width"], info["image_height"]) == tuple(r.image_size) == (800, 600)

    def mat(name):
        m = info[name]
        return np.array(m["data"], dtype=np.float64).reshape(m["rows"], m["cols"])

    K, D = mat("camera_matrix"), mat("distortion_coefficients")
    np.testing.assert_array_equal(K, r.intrinsics.K)
    assert info["distortion_model"] == "plumb_bob" and D.shape == (1, 5)
    assert r.lens.model == "RADIAL3" and D[0, 4] == r.lens.params[2] != 0.0  # k3 kept, not dropped
    np.testing.assert_array_equal(mat("rectification_matrix"), np.eye(3))
    np.testing.assert_array_equal(mat("projection_matrix"), np.hstack([K, np.zeros((3, 1))]))
    # ROS projects with OpenCV: the file's K and D re-project the real points as selfcal does
    obs = _observations(r)
    errors = []
    for v, (R, t) in enumerate(r.poses):
        good = np.all(np.isfinite(r.points), axis=1)
        X = r.points[good]
        cv, _ = cv2.projectPoints(X, cv2.Rodrigues(np.asarray(R))[0], np.asarray(t, float), K, D)
        np.testing.assert_allclose(cv.reshape(-1, 2), _project(r, X, R, t), atol=1e-6)
        seen = np.all(np.isfinite(obs[v][good]), axis=1)
        errors.append(cv.reshape(-1, 2)[seen] - obs[v][good][seen])
    rms = float(np.sqrt(np.mean(np.concatenate(errors) ** 2) * 2))
    assert rms < 1.0 and abs(rms - r.rms) < 0.5 * r.rms


def test_ros_zoom_holds_frame_zero_and_says_so(zoom_result):
    text = ros_yaml_text(zoom_result)
    info = yaml.safe_load(text)
    assert info["camera_matrix"]["data"][0] == zoom_result.frames[0].fx
    assert "a zooming camera: frame 0 of 6" in text


# ------------------------------------------------------------------------------------------------- Kalibr
def test_kalibr_camchain_keys_of_the_real_moving_camera(moving_result):
    doc = yaml.safe_load(kalibr_yaml_text(moving_result))
    cam = doc["cam0"]
    i = moving_result.intrinsics
    assert cam["camera_model"] == "pinhole" and cam["distortion_model"] == "radtan"
    assert cam["intrinsics"] == [i.fx, i.fy, i.cx, i.cy] and cam["resolution"] == [640, 480]
    assert cam["distortion_coeffs"] == [0.0, 0.0, 0.0, 0.0] and cam["rostopic"].startswith("/")


def test_kalibr_radtan_holds_k1_k2_and_refuses_the_real_k3(webcam_result):
    # the real webcam lens is RADIAL3 (k3 0.238): radtan cannot hold it, and the refusal names it
    with pytest.raises(FormatRefused, match=r"k3 = 0\.23\d+.*radtan") as err:
        kalibr_yaml_text(webcam_result)
    assert err.value.code is Reason.UNREPRESENTABLE and err.value.parameters == ("k3",)
    k1, k2, _ = webcam_result.lens.params
    two = dataclasses.replace(webcam_result, lens=LensModel("RADIAL", (k1, k2)))
    assert yaml.safe_load(kalibr_yaml_text(two))["cam0"]["distortion_coeffs"] == [k1, k2, 0.0, 0.0]


# --------------------------------------------------------------------------------------------- Nerfstudio
#: nerfstudio's CAMERA_MODEL_TO_TYPE keys that selfcal may write, and the keys its data parser reads.
NS_MODELS = {"OPENCV", "OPENCV_FISHEYE"}
NS_CAMERA = ("fl_x", "fl_y", "cx", "cy", "w", "h")
NS_LENS = ("k1", "k2", "k3", "k4", "p1", "p2")


def _ns_project(doc, frame, X):
    """Nerfstudio's camera: OpenGL axes, pixel centres at ``index + 0.5``, the OpenCV radial factor."""
    cam = {k: frame.get(k, doc.get(k)) for k in NS_CAMERA}
    T = np.array(frame["transform_matrix"])
    Xc = (np.c_[X, np.ones(len(X))] @ np.linalg.inv(T).T)[:, :3]
    x, y = Xc[:, 0] / -Xc[:, 2], -Xc[:, 1] / -Xc[:, 2]  # (x - cx) / fx and (y - cy) / fy, y down
    r2 = x * x + y * y
    k1, k2, k3, k4 = (doc[k] for k in NS_LENS[:4])
    g = 1 + r2 * (k1 + r2 * (k2 + r2 * (k3 + r2 * k4)))
    px = np.c_[cam["fl_x"] * x * g + cam["cx"], cam["fl_y"] * y * g + cam["cy"]]
    return px - 0.5  # to selfcal's pixel centres


def _check_schema(doc, n_frames):
    assert doc["camera_model"] in NS_MODELS
    assert all(isinstance(doc[k], float) for k in NS_LENS)
    assert len(doc["frames"]) == n_frames
    for frame in doc["frames"]:
        assert isinstance(frame["file_path"], str)
        T = np.array(frame["transform_matrix"])
        assert T.shape == (4, 4) and T[3].tolist() == [0.0, 0.0, 0.0, 1.0]
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
        assert np.linalg.det(T[:3, :3]) > 0


def test_nerfstudio_reprojects_the_real_lens_points(webcam_result):
    r = webcam_result
    doc = json.loads(nerfstudio_json(r))
    _check_schema(doc, len(r.poses))
    assert doc["camera_model"] == "OPENCV" and doc["k3"] == r.lens.params[2] and doc["k4"] == 0.0
    assert isinstance(doc["w"], int) and doc["cx"] == r.intrinsics.cx + 0.5
    good = np.all(np.isfinite(r.points), axis=1)
    obs = _observations(r)
    for v, ((R, t), frame) in enumerate(zip(r.poses, doc["frames"], strict=True)):
        ns = _ns_project(doc, frame, r.points[good])
        np.testing.assert_allclose(ns, _project(r, r.points[good], R, t), atol=1e-6)
        seen = np.all(np.isfinite(obs[v][good]), axis=1)
        assert np.sqrt(np.mean((ns[seen] - obs[v][good][seen]) ** 2) * 2) < 3 * r.rms
        # the camera looks down -z: the points are in front
        Xc = (np.c_[r.points[good], np.ones(good.sum())] @ np.linalg.inv(frame["transform_matrix"]).T)[:, 2]
        assert np.all(Xc < 0)


def test_nerfstudio_zoom_frames_carry_their_intrinsics(zoom_result, tmp_path):
    r = zoom_result
    doc = json.loads(nerfstudio_json(r, tmp_path))
    _check_schema(doc, 6)
    assert "fl_x" not in doc and [f["fl_x"] for f in doc["frames"]] == [k.fx for k in r.frames]
    # a real match of frames i, j: the ray of x1 through frame i lands on x2 in frame j
    frames = doc["frames"]
    worst = 0.0
    for pair in r.diagnostics.pairs:
        if pair.H_inliers is None:
            continue
        x1, x2 = pair.x1[pair.H_inliers], pair.x2[pair.H_inliers]
        fi, fj = frames[pair.i], frames[pair.j]
        d = np.c_[(x1[:, 0] + 0.5 - fi["cx"]) / fi["fl_x"], -(x1[:, 1] + 0.5 - fi["cy"]) / fi["fl_y"]]
        rays = np.c_[d, -np.ones(len(d))] @ np.array(fi["transform_matrix"])[:3, :3].T
        far = rays * 1e3 + np.array(fi["transform_matrix"])[:3, 3]
        worst = max(worst, float(np.median(np.hypot(*(_ns_project(doc, fj, far) - x2).T))))
    assert worst < 1.5  # pixels: the median transfer error of every pair's inliers


def test_nerfstudio_file_path_is_relative_to_the_output(moving_result, tmp_path):
    images = tmp_path / "photos"
    images.mkdir()
    names = tuple(f"{n}.png" for n in moving_result.diagnostics.names)
    for n in names:
        (images / n).write_bytes(b"")
    r = dataclasses.replace(
        moving_result,
        diagnostics=dataclasses.replace(moving_result.diagnostics, names=names),
        input={"kind": "images", "paths": [str(images / n) for n in names]},
    )
    doc = json.loads(nerfstudio_json(r, tmp_path / "calib"))
    assert [f["file_path"] for f in doc["frames"]] == [f"../photos/{n}" for n in names]


# -------------------------------------------------------------------------------------------------- Hugin
def _pto(text):
    """PanoTools' ``i`` lines as dicts of numbers (the documented keys), and the ``c`` lines."""
    images, points = [], []
    for line in text.splitlines():
        if line.startswith(("i ", "c ")):
            tokens = [t for t in line.split()[1:] if not t.startswith('n"')]
            d = {t[0]: float(t[1:]) for t in tokens}
            (images if line[0] == "i" else points).append(d)
    return images, points


def _panotools_to_pano(img, x, pano_w):
    """An image pixel to the equirectangular panorama, by PanoTools' documented equations (the inverse of its
    radial polynomial by Newton)."""
    w, h = img["w"], img["h"]
    f = w / 2 / np.tan(np.radians(img["v"]) / 2)
    u = x - [(w - 1) / 2 + img["d"], (h - 1) / 2 + img["e"]]
    R, (a, b, c) = min(w, h) / 2, (img["a"], img["b"], img["c"])
    rd = np.hypot(*u.T)
    ru = rd.copy()
    for _ in range(50):
        rho = ru / R
        g = a * rho**3 + b * rho**2 + c * rho + 1 - a - b - c
        dg = (3 * a * rho**2 + 2 * b * rho + c) / R
        ru -= (ru * g - rd) / (g + ru * dg)
    u = u * np.divide(ru, rd, out=np.ones_like(rd), where=rd > 0)[:, None]
    C = Rotation.from_euler("YXZ", [img["y"], img["p"], img["r"]], degrees=True).as_matrix()
    d = np.c_[u / f, np.ones(len(u))] @ C.T
    lon, lat = np.arctan2(d[:, 0], d[:, 2]), np.arctan2(-d[:, 1], np.hypot(d[:, 0], d[:, 2]))
    return np.c_[
        (pano_w - 1) / 2 + lon * pano_w / (2 * np.pi), (pano_w / 2 - 1) / 2 - lat * pano_w / 2 / np.pi
    ]


def _selfcal_to_pano(k, R, x, pano_w, lens=None):
    xn = (x - [k.cx, k.cy]) / [k.fx, k.fy]
    if lens is not None:
        xn = undistort(xn, lens.params)
    d = np.c_[xn, np.ones(len(xn))] @ np.asarray(R)  # R^T applied to each ray
    lon, lat = np.arctan2(d[:, 0], d[:, 2]), np.arctan2(-d[:, 1], np.hypot(d[:, 0], d[:, 2]))
    return np.c_[
        (pano_w - 1) / 2 + lon * pano_w / (2 * np.pi), (pano_w / 2 - 1) / 2 - lat * pano_w / 2 / np.pi
    ]


def _pano_width(text):
    p = next(line for line in text.splitlines() if line.startswith("p "))
    return int(next(t for t in p.split() if t.startswith("w"))[1:])


GRID = np.array([[x, y] for x in np.linspace(0, 639, 5) for y in np.linspace(0, 479, 4)])


@pytest.mark.parametrize("lens", [None, LensModel("SIMPLE_RADIAL", (-0.12,))], ids=["pinhole", "k1"])
def test_hugin_images_map_to_the_panorama_as_selfcal_does(zoom_result, lens):
    r = zoom_result if lens is None else dataclasses.replace(zoom_result, lens=lens)
    text = hugin_pto_text(r)
    images, points = _pto(text)
    W = _pano_width(text)
    assert len(images) == 6 and len(points) > 100
    if lens is not None:  # k1 alone is exact: a = c = 0
        assert all(abs(i["a"]) < 1e-6 and abs(i["c"]) < 1e-6 and i["b"] < 0 for i in images)
    for img, k, (R, _) in zip(images, r.frames, r.poses, strict=True):
        assert (img["w"], img["h"], img["f"]) == (640, 480, 0)
        assert img["d"] == pytest.approx(k.cx - 319.5) and img["e"] == pytest.approx(k.cy - 239.5)
        ours = _selfcal_to_pano(k, R, GRID, W, lens)
        # PanoTools' square pixels: sqrt(fx fy) moves the corners by up to |fx - fy| / 2 / f of the radius
        tol = 0.05 + 400 * abs(k.fx - k.fy) / (2 * k.fx) * W / (2 * np.pi * k.fx)
        assert np.abs(_panotools_to_pano(img, GRID, W) - ours).max() < tol


@pytest.mark.skipif(
    shutil.which("pano_trafo") is None, reason="Hugin's pano_trafo is not installed (hugin-tools)"
)
@pytest.mark.parametrize("lens", [None, LensModel("SIMPLE_RADIAL", (-0.12,))], ids=["pinhole", "k1"])
def test_hugins_pano_trafo_reads_the_project_as_documented(zoom_result, tmp_path, lens):
    r = zoom_result if lens is None else dataclasses.replace(zoom_result, lens=lens)
    text = hugin_pto_text(r)
    (tmp_path / "p.pto").write_text(text)
    images, _ = _pto(text)
    W = _pano_width(text)
    for n, img in enumerate(images):
        out = subprocess.run(
            ["pano_trafo", str(tmp_path / "p.pto"), str(n)],
            input="\n".join(f"{x} {y}" for x, y in GRID),
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        hugin = np.array([[float(v) for v in line.split()] for line in out.strip().splitlines()])
        np.testing.assert_allclose(hugin, _panotools_to_pano(img, GRID, W), atol=1e-3)


def test_hugin_refuses_a_moving_camera(moving_result):
    with pytest.raises(FormatRefused, match="about one centre") as err:
        hugin_pto_text(moving_result)
    assert err.value.parameters == ("poses",)


# ---------------------------------------------------------------------------------------- selection by name
def test_formats_by_name_are_written_alone(zoom_result, tmp_path):
    written = write_outputs(zoom_result, tmp_path, formats="ros,kalibr,nerfstudio,hugin")
    assert sorted(written) == sorted(["camera_info.yaml", "camchain.yaml", "transforms.json", "panorama.pto"])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(written) and not written.refused
    assert output_files("ros,kalibr,nerfstudio,hugin") == tuple(written)


def test_a_named_format_that_cannot_hold_the_result_writes_nothing(webcam_result, tmp_path):
    with pytest.raises(FormatRefused, match="kalibr: the lens has k3"):
        write_outputs(webcam_result, tmp_path / "out", formats="default,kalibr", report=False)
    assert not (tmp_path / "out").exists()


def test_all_writes_what_holds_the_result_and_names_the_rest(webcam_result, tmp_path):
    written = write_outputs(webcam_result, tmp_path, formats="all", report=False)
    assert set(written) == set(ALL_OUTPUT_FILES) - {"camchain.yaml", "panorama.pto", "report.html"}
    assert sorted(n.split(":")[1].strip() for n in written.refused) == ["hugin", "kalibr"]
    assert all(n.code is Reason.UNREPRESENTABLE for n in written.refused)


def test_format_names(tmp_path):
    assert parse_formats(None) == parse_formats("default") == ("json", "opencv", "colmap", "report")
    assert parse_formats("all") == parse_formats(["default", "ros", "kalibr", "nerfstudio", "hugin"])
    with pytest.raises(InputError, match="unknown format 'yml'"):
        parse_formats("ros,yml")


# -------------------------------------------------------------------------------------------- the command line
@pytest.fixture
def calibrated(monkeypatch):
    """``selfcal calibrate`` with ``calibrate`` answering a given real result (these tests check the writing)."""
    answer = {}
    monkeypatch.setattr(command, "calibrate", lambda inputs, options=None, *, progress=True: answer["result"])
    return answer


def test_cli_format_all_names_what_it_left_out(moving_result, calibrated, tmp_path, capsys):
    calibrated["result"] = moving_result
    out = tmp_path / "o"
    assert main(["calibrate", "x.png", "--out", str(out), "--format", "all", "--no-report", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"camera_info.yaml", "camchain.yaml", "transforms.json"} <= set(doc["outputs"])
    assert "panorama.pto" not in doc["outputs"] and not (out / "panorama.pto").exists()
    (refused,) = [w for w in doc["warnings"] if w["code"] == "unrepresentable"]
    assert refused["message"].startswith("not written: hugin: a panorama")


def test_cli_refuses_a_named_format_in_one_line_and_writes_nothing(
    webcam_result, calibrated, tmp_path, capsys
):
    calibrated["result"] = webcam_result
    out = tmp_path / "o"
    assert main(["calibrate", "x.png", "--out", str(out), "--format", "default,kalibr", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "kalibr: the lens has k3 = 0.23" in err[0] and not out.exists()


def test_cli_checks_every_formats_files_before_any_work(zoom_result, calibrated, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "camera_info.yaml").write_text("mine")
    assert main(["calibrate", "x.png", "--out", str(out), "--format", "hugin", "--quiet"]) == 2
    assert "camera_info.yaml already exists" in capsys.readouterr().err and "result" not in calibrated
    # the folder holds one run: under --force, what this run does not write goes
    calibrated["result"] = zoom_result
    assert (
        main(["calibrate", "x.png", "--out", str(out), "--format", "hugin,kalibr", "--quiet", "--force"]) == 0
    )
    assert sorted(p.name for p in out.iterdir()) == ["camchain.yaml", "panorama.pto"]
