"""``selfcal.calibrate`` end to end on rendered images with a known camera, and every refusal it must make."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

import selfcal
from selfcal import CalibrationResult, DegenerateError, InputError, calibrate
from selfcal.determinacy import Determinacy
from selfcal.pipeline.options import CalibrateOptions
from selfcal.pipeline.stages import lens, moving
from selfcal.reasons import Note, Reason
from selfcal.records import Configuration, Diagnostics, PairGeometry


def test_moving_camera_recovers_k(moving_small, moving_small_result):
    r, K = moving_small_result, moving_small.K
    assert isinstance(r, CalibrationResult)
    assert r.method == "moving" and r.configuration is Configuration.GENERAL
    assert abs(r.intrinsics.fx / K.fx - 1) < 0.01 and abs(r.intrinsics.fy / K.fy - 1) < 0.01
    assert abs(r.intrinsics.cx - K.cx) < 4 and abs(r.intrinsics.cy - K.cy) < 4
    assert r.intrinsics.skew == 0.0 and "skew" not in r.stddev
    # the stated uncertainty covers the error (|z| < 3; measured 0.5, 0.5, 0.5, 0.2) and is not inflated
    # (bounds: 1 % of the focal, 12 px on the principal point of a 400x300 image)
    for name, bound in (("fx", 0.01 * K.fx), ("fy", 0.01 * K.fy), ("cx", 12.0), ("cy", 12.0)):
        err = getattr(r.intrinsics, name) - getattr(K, name)
        assert 0 < r.stddev[name] < bound and abs(err) < 3 * r.stddev[name]
    assert r.covariance.shape == (5, 5) and np.allclose(r.covariance, r.covariance.T)
    assert np.isclose(np.sqrt(r.covariance[0, 0]), r.stddev["fx"])
    assert len(r.poses) == 4 and r.rms < 1.0
    assert r.input["kind"] == "images" and len(r.input["used"]) == 4
    assert any("started from the Kruppa equations" in why for why in r.reasons)
    # the only note it may carry: cy weak in this nearly coplanar four-view layout (stated, not hidden)
    assert all(w.code is Reason.WEAK_PARAMETER and set(w.parameters) <= {"cy"} for w in r.warnings)
    assert all(r.determinacy[n] is Determinacy.DETERMINED for n in ("fx", "fy", "cx", "cy"))
    # a pinhole render: the lens ladder stays at none, and says why
    assert r.lens is not None and r.lens.model == "PINHOLE" and r.lens.params == ()
    assert any("BIC" in why for why in r.reasons)
    json.dumps(r.summary())  # console --json output is plain JSON


def test_moving_camera_diagnostics(moving_small_result):
    r = moving_small_result
    d = r.diagnostics
    assert isinstance(d, Diagnostics) and d.names == tuple(r.input["used"]) and len(d.names) == 4
    assert len(d.pairs) == 6 and all(isinstance(p, PairGeometry) for p in d.pairs)
    assert sum(p.configuration is Configuration.GENERAL for p in d.pairs) >= 3
    assert len(d.thumbnails) == 4 and max(d.thumbnails[0].shape) == 400 and d.thumbnail_scale == 1.2
    assert len(d.kruppa_candidates) >= 1 and d.kruppa_residuals.shape == (len(d.kruppa_residuals),)
    assert np.all(d.kruppa_residuals < 0.05)
    assert d.observations.shape[0] == 4 and d.observations.shape[2] == 2 and d.rms_per_view.shape == (4,)
    # the histogram's residuals are those behind the final RMS
    assert len(d.residuals) > 400 and abs(np.sqrt(np.mean(d.residuals**2)) - r.rms) < 0.25 * r.rms
    assert d.frame_stddev is None and 0 < d.seconds < 600


def test_moving_camera_poses_match_truth(moving_small, moving_small_result):
    for v, (R, _) in enumerate(moving_small_result.poses):
        R_true = moving_small.relative_motion(0, v)[0]
        angle = np.degrees(np.arccos(np.clip((np.trace(R.T @ R_true) - 1) / 2, -1, 1)))
        assert angle < 0.5


def test_rotating_zooming_camera(rotating_small, rotating_small_result):
    r = rotating_small_result
    assert r.method == "rotating" and r.configuration in (Configuration.PANORAMIC, Configuration.PLANAR)
    assert len(r.frames) == 5 and r.intrinsics == r.frames[0]
    d = r.diagnostics
    assert len(d.frame_stddev) == 5 and all(
        0 < sd["fx"] < 0.02 * k.fx for sd, k in zip(d.frame_stddev, r.frames, strict=True)
    )
    assert d.frame_stddev[0]["fx"] == r.stddev["fx"] and d.kruppa_candidates == () and d.observations is None
    assert len(d.residuals) > 200 and np.median(d.residuals) < 1.0
    assert any(x.startswith("maximum-likelihood refinement on") for x in r.reasons)
    f_true = np.array([k.fx for k in rotating_small.intrinsics])
    f = np.array([k.fx for k in r.frames])
    # measured: 0.01 to 0.15 % (frame 0 to 4); stated 0.6-0.9 px on ~360 px
    assert np.max(np.abs(f / f_true - 1)) < 0.005
    z = (f - f_true) / np.array([sd["fx"] for sd in d.frame_stddev])
    assert np.all(np.abs(z) < 3), z
    assert abs((f[-1] / f[0]) / (f_true[-1] / f_true[0]) - 1) < 0.03  # the zoom ratio
    assert all(np.allclose(R @ R.T, np.eye(3), atol=1e-9) for R, _ in r.poses)


def test_pure_translation_is_refused(translation_seq):
    with pytest.raises(DegenerateError, match="pure translation") as exc:
        calibrate(list(translation_seq.images), progress=False)
    assert exc.value.code is Reason.PURE_TRANSLATION


def test_single_image_is_refused(moving_small):
    # one image goes to its lens alone (lines in it); a scene of textured blobs has none
    with pytest.raises(DegenerateError, match="no straight lines") as exc:
        calibrate([moving_small.images[0]], progress=False)
    assert exc.value.code is Reason.NO_STRAIGHT_LINES


def test_single_usable_image_names_the_skipped_file(tmp_path, moving_small):
    import cv2

    good = tmp_path / "good.png"
    cv2.imwrite(str(good), moving_small.images[0])
    bad = tmp_path / "bad.png"
    bad.write_bytes(good.read_bytes()[:300])
    with pytest.raises(DegenerateError, match=r"no straight lines.*skipped bad.png"):
        calibrate([str(bad), str(good)], progress=False)


def test_no_overlap_is_refused(rng):
    noise = [(rng.random((240, 320)) * 255).astype(np.uint8) for _ in range(2)]
    with pytest.raises(DegenerateError, match="no image pair shares enough consistent matches") as exc:
        calibrate(noise, progress=False)
    assert exc.value.code is Reason.NO_OVERLAP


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
        ({"max_frames": 1}, "max_frames must be an integer of at least 2"),
        ({"seed": -1}, "seed must be a non-negative integer"),
        ({"rng": 3}, "unknown option 'rng'"),
    ],
)
def test_bad_options(kwargs, message):
    imgs = [np.zeros((64, 64), np.uint8)] * 2
    with pytest.raises(InputError, match=message):
        calibrate(imgs, progress=False, **kwargs)


def test_options_nest_and_keywords_override():
    o = CalibrateOptions.from_flat(features="orb", threshold=2.0, focal_guess=700.0, image_size=(640, 480))
    assert o.features.method == "orb" and o.two_view.threshold == 2.0 and o.priors.focal_guess == 700.0
    assert o.input.image_size == (640, 480) and o.mode == "auto" and o.seed == 0
    assert CalibrateOptions.from_flat(o, mode="moving").flat() == {**o.flat(), "mode": "moving"}
    assert CalibrateOptions().check() == CalibrateOptions()


def test_correspondence_file_gives_the_same_path(tmp_path, moving_small):
    obs = moving_small.observations_true + np.random.default_rng(1).normal(scale=0.3, size=(4, 200, 2))
    tracks = [[None if np.isnan(p[0]) else p.tolist() for p in obs[:, n]] for n in range(obs.shape[1])]
    p = tmp_path / "tracks.json"
    p.write_text(json.dumps({"image_size": [400, 300], "tracks": tracks}))
    r = calibrate(p, progress=False)
    assert r.input["kind"] == "matches" and r.method == "moving"
    assert r.diagnostics.thumbnails == () and r.diagnostics.residuals.size > 0
    assert abs(r.intrinsics.fx / moving_small.K.fx - 1) < 0.02


def test_top_level_export():
    assert selfcal.calibrate is calibrate and "calibrate" in selfcal.__all__


def test_distortion_evidence_and_refusal(rng):
    def pairs(frac, rms):
        inl = np.arange(100) < 100 * frac
        x = np.zeros((100, 2))
        return [PairGeometry(0, 1, x, x, Configuration.GENERAL, F_inliers=inl, F_rms=rms)] * 3

    auto, none = CalibrateOptions(), CalibrateOptions(distortion="none")
    note = lens.evidence(pairs(0.65, 0.6), auto)
    assert isinstance(note, Note) and note.code is Reason.LENS_DISTORTION and "65%" in note
    assert lens.evidence(pairs(0.95, 0.25), auto) is None
    assert lens.evidence(pairs(0.5, 0.9), none) is None
    noise = [(rng.random((120, 160)) * 255).astype(np.uint8) for _ in range(2)]
    with pytest.raises(DegenerateError, match="radial distortion undetermined") as exc:
        calibrate(noise, mode="distortion", progress=False)
    assert exc.value.code is Reason.UNDETERMINED_PARAMETER and exc.value.parameters == ("distortion",)


def test_video_of_a_rotating_zoom_is_calibrated_from_its_keyframes(tmp_path):
    """Eight frames, every one a keyframe; their features matched as images' are, then the ML refinement
    (measured: every frame's focal -0.42 %; from the KLT tracks themselves, before, +2.9 %)."""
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
    assert r.method == "rotating" and len(r.frames) == 8
    f = np.array([k.fx for k in r.frames])
    f_true = np.array([k.fx for k in seq.intrinsics])
    assert np.max(np.abs(f / f_true - 1)) < 0.015
    assert abs((f[-1] / f[0]) / (f_true[-1] / f_true[0]) - 1) < 0.01


def test_implausible_kruppa_start_is_refused_naming_the_focal():
    from selfcal import Intrinsics

    moving.check_plausible_start(Intrinsics(800, 800, 320, 240), (640, 480))  # a camera: no error
    with pytest.raises(
        DegenerateError, match=r"implausible focal length \(fy 10.5 px.*critical motion"
    ) as exc:
        moving.check_plausible_start(Intrinsics(74.1, 10.5, 315, 226), (640, 480))
    assert exc.value.code is Reason.IMPLAUSIBLE and exc.value.parameters == ("fy",)


def test_two_views_say_what_to_do(moving_small):
    with pytest.raises(DegenerateError, match="at least three overlapping views") as exc:
        calibrate(list(moving_small.images[:2]), progress=False)
    assert exc.value.code is Reason.TOO_FEW and "Kruppa" not in str(exc.value)
