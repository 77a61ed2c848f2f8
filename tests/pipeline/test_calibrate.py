"""``selfcal.calibrate`` end to end on rendered images with a known camera, and every refusal it must make."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

import selfcal
from selfcal import CalibrationResult, DegenerateError, InputError, calibrate


def test_moving_camera_recovers_k(moving_small, moving_small_result):
    r, K = moving_small_result, moving_small.K
    assert isinstance(r, CalibrationResult)
    assert r.method.startswith("moving: kruppa") and r.configuration == "GENERAL"
    assert abs(r.intrinsics.fx / K.fx - 1) < 0.01 and abs(r.intrinsics.fy / K.fy - 1) < 0.01
    assert abs(r.intrinsics.cx - K.cx) < 4 and abs(r.intrinsics.cy - K.cy) < 4
    assert r.intrinsics.skew == 0.0 and "skew" not in r.stddev
    # the stated uncertainty covers the error (4 sigma) and is not absurdly small
    for name in ("fx", "fy", "cx", "cy"):
        err = abs(getattr(r.intrinsics, name) - getattr(K, name))
        assert 0 < r.stddev[name] and err < 4 * r.stddev[name] + 0.5
    assert r.covariance.shape == (5, 5) and np.allclose(r.covariance, r.covariance.T)
    assert np.isclose(np.sqrt(r.covariance[0, 0]), r.stddev["fx"])
    assert len(r.poses) == 4 and r.rms < 1.0
    assert r.input["kind"] == "images" and len(r.input["used"]) == 4
    assert any("Kruppa" in why for why in r.reasons) and r.warnings == ()
    assert {"pairs", "thumbnails", "kruppa_candidates"} <= set(r.diagnostics)
    json.dumps(r.summary())  # console --json output is plain JSON


def test_moving_camera_poses_match_truth(moving_small, moving_small_result):
    for v, (R, _) in enumerate(moving_small_result.poses):
        R_true = moving_small.relative_motion(0, v)[0]
        angle = np.degrees(np.arccos(np.clip((np.trace(R.T @ R_true) - 1) / 2, -1, 1)))
        assert angle < 0.5


def test_rotating_zooming_camera(rotating_small):
    r = calibrate(list(rotating_small.images), progress=False)
    assert r.method.startswith("rotating") and r.configuration in ("PANORAMIC", "PLANAR")
    assert len(r.frames) == 5 and r.intrinsics == r.frames[0]
    assert any(x.startswith("maximum-likelihood refinement on") for x in r.reasons)
    f_true = np.array([k.fx for k in rotating_small.intrinsics])
    f = np.array([k.fx for k in r.frames])
    assert np.max(np.abs(f / f_true - 1)) < 0.06
    assert abs((f[-1] / f[0]) / (f_true[-1] / f_true[0]) - 1) < 0.03  # the zoom ratio
    assert all(np.allclose(R @ R.T, np.eye(3), atol=1e-9) for R, _ in r.poses)


def test_pure_translation_is_refused(translation_seq):
    with pytest.raises(DegenerateError, match="pure translation"):
        calibrate(list(translation_seq.images), progress=False)


def test_single_image_is_refused(moving_small):
    with pytest.raises(InputError, match="single usable image.*at least two"):
        calibrate([moving_small.images[0]], progress=False)


def test_single_usable_image_names_the_skipped_file(tmp_path, moving_small):
    import cv2

    good = tmp_path / "good.png"
    cv2.imwrite(str(good), moving_small.images[0])
    bad = tmp_path / "bad.png"
    bad.write_bytes(good.read_bytes()[:300])
    with pytest.raises(InputError, match=r"single usable image \(good.png\).*skipped bad.png"):
        calibrate([str(bad), str(good)], progress=False)


def test_no_overlap_is_refused(rng):
    noise = [(rng.random((240, 320)) * 255).astype(np.uint8) for _ in range(2)]
    with pytest.raises(DegenerateError, match="no image pair shares enough consistent matches"):
        calibrate(noise, progress=False)


def test_bad_file_in_a_set_is_skipped_and_all_bad_is_named(tmp_path, rng):
    for k in range(2):
        cv2.imwrite(str(tmp_path / f"n{k}.png"), (rng.random((120, 160)) * 255).astype(np.uint8))
    (tmp_path / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    # the broken file is skipped (no InputError about it); the rest then fails for its own reason
    with pytest.raises(DegenerateError, match="no image pair"):
        calibrate(tmp_path, progress=False)
    with pytest.raises(InputError, match=r"broken\.png"):
        calibrate([tmp_path / "broken.png"], progress=False)
    with pytest.raises(InputError, match="exceeds the limit"):
        calibrate([tmp_path / "n0.png"], max_pixels=100, progress=False)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mode": "zoom"}, "mode must be one of"),
        ({"distortion": "fisheye"}, "distortion must be one of"),
        ({"focal_guess": -5.0}, "focal_guess must be a positive number"),
        ({"aspect": float("nan")}, "aspect must be a positive number"),
        ({"features": "surf"}, "features must be one of"),
        ({"threshold": 0}, "threshold must be a positive"),
        ({"every": 0}, "every must be a positive integer"),
    ],
)
def test_bad_options(kwargs, message):
    imgs = [np.zeros((64, 64), np.uint8)] * 2
    with pytest.raises(InputError, match=message):
        calibrate(imgs, progress=False, **kwargs)


def test_correspondence_file_gives_the_same_path(tmp_path, moving_small):
    obs = moving_small.observations_true + np.random.default_rng(1).normal(scale=0.3, size=(4, 200, 2))
    tracks = [[None if np.isnan(p[0]) else p.tolist() for p in obs[:, n]] for n in range(obs.shape[1])]
    p = tmp_path / "tracks.json"
    p.write_text(json.dumps({"image_size": [400, 300], "tracks": tracks}))
    r = calibrate(p, progress=False)
    assert r.input["kind"] == "matches" and r.method.startswith("moving")
    assert abs(r.intrinsics.fx / moving_small.K.fx - 1) < 0.02


def test_top_level_export():
    assert selfcal.calibrate is calibrate and "calibrate" in selfcal.__all__


def test_distortion_evidence_and_refusal(rng):
    from types import SimpleNamespace as NS

    from selfcal.pipeline.calibrate import _wants_distortion

    def pairs(frac, rms):
        inl = np.arange(100) < 100 * frac
        return [NS(F_inliers=inl, F_rms=rms, n_matches=100)] * 3

    warnings = []
    assert (
        not _wants_distortion("auto", pairs(0.65, 0.6), 1.0, [], warnings)
        and "lens distortion" in warnings[0]
    )
    warnings = []
    assert not _wants_distortion("auto", pairs(0.95, 0.25), 1.0, [], warnings) and not warnings
    # a moving camera's bundle adjustment holds the lens: no warning, no distortion-first
    assert not _wants_distortion("auto", pairs(0.65, 0.6), 1.0, [], warnings, "moving") and not warnings
    assert not _wants_distortion("none", pairs(0.5, 0.9), 1.0, [], warnings) and not warnings
    reasons = []
    assert _wants_distortion("discrete", pairs(0.95, 0.25), 1.0, reasons, []) and "as asked" in reasons[0]
    noise = [(rng.random((120, 160)) * 255).astype(np.uint8) for _ in range(2)]
    with pytest.raises(DegenerateError, match="radial distortion undetermined"):
        calibrate(noise, mode="distortion", progress=False)


def test_video_is_tracked_with_klt(tmp_path):
    from selfcal.simulate import rotating_sequence

    seq = rotating_sequence(
        9, n_views=8, image_size=(320, 240), pan_deg=14, tilt_deg=4, zoom=(1.0, 1.2), n_points=0
    )
    path = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (320, 240))
    for im in seq.images:
        vw.write(cv2.cvtColor(im, cv2.COLOR_GRAY2BGR))
    vw.release()
    r = calibrate(path, progress=False)
    assert r.input["kind"] == "video" and r.input["used"][0] == "clip.avi#0"
    assert r.method.startswith("rotating") and len(r.frames) == 8
    f = np.array([k.fx for k in r.frames])
    f_true = np.array([k.fx for k in seq.intrinsics])
    assert np.max(np.abs(f / f_true - 1)) < 0.1
    assert abs((f[-1] / f[0]) / (f_true[-1] / f_true[0]) - 1) < 0.02


def test_implausible_kruppa_start_is_refused_naming_the_focal():
    from selfcal import Intrinsics
    from selfcal.pipeline.calibrate import _check_plausible_start

    _check_plausible_start(Intrinsics(800, 800, 320, 240), (640, 480))  # a camera: no error
    with pytest.raises(DegenerateError, match=r"implausible focal length \(fy 10.5 px.*critical motion"):
        _check_plausible_start(Intrinsics(74.1, 10.5, 315, 226), (640, 480))
