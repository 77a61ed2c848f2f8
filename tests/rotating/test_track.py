"""selfcal.rotating.track: per-frame focal, principal point and angles over a zoom; flagged frames; inputs."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal import InputError, Intrinsics
from selfcal.reasons import Note, Reason
from selfcal.records import Verdict
from selfcal.rotating import rotation_from_pan_tilt_roll, track
from selfcal.simulate import rotating_scene, zoom_sequence


def _pairs(seq, noisy=True):
    return [seq.matches(k - 1, k, noisy=noisy) for k in range(1, seq.n_frames)]


def test_noise_free_zoom_is_recovered():
    seq = zoom_sequence(1, n_frames=12, noise=0.0, pp_drift=0.0)
    res = track(_pairs(seq), image_size=seq.image_size, homography="opencv")
    true_f = np.array([k.fy for k in seq.intrinsics])
    assert res.reliable.all() and res.n_frames == 12 and res.flags == (None,) * 12
    # Windows of 5 frames panning 16 degrees determine every focal to within 1 % for 1 px of transfer error.
    assert set(res.verdict) == {Verdict.GOOD}
    assert np.allclose(res.focal_lengths[:, 1], true_f, rtol=1e-5)
    true_angles = np.array([[4.0 * i, 2.0 * np.sin(0.7 * i)] for i in range(12)])
    assert np.allclose(res.angles[:, :2], true_angles, atol=1e-3)
    assert np.allclose(res.principal_points, [[(1280 - 1) / 2, (720 - 1) / 2]], atol=1e-2)


@pytest.mark.parametrize("homography", ["selfcal", "opencv"])
def test_noisy_zoom_focal_error(homography):
    seq = zoom_sequence(2, n_frames=12, noise=0.5)
    res = track(_pairs(seq), image_size=seq.image_size, homography=homography)
    true_f = np.array([k.fy for k in seq.intrinsics])
    rel = np.abs(res.focal_lengths[:, 1] / true_f - 1)
    assert res.reliable.all()
    assert rel.max() < 0.05  # a 2x zoom followed to within 5% in every frame at 0.5 px
    # The zoom ratio (what a broadcast overlay needs) is better than the absolute focal.
    ratio = res.focal_lengths[:, 1] / res.focal_lengths[0, 1]
    assert np.abs(ratio / (true_f / true_f[0]) - 1).max() < 0.02


def test_varying_model_follows_the_principal_point():
    seq = zoom_sequence(3, n_frames=11, noise=0.0, pp_drift=3.0)
    res = track(_pairs(seq), image_size=seq.image_size, model="varying", homography="opencv")
    true_pp = np.array([[k.cx, k.cy] for k in seq.intrinsics])
    assert np.allclose(res.principal_points, true_pp, atol=0.2)  # MAGSAC's H is exact to ~0.01 px


def test_bad_link_is_flagged_and_restarts_orientation():
    seq = zoom_sequence(4, n_frames=12, noise=0.3)
    pairs = _pairs(seq)
    pairs[6] = (pairs[6][0][:6], pairs[6][1][:6])  # a link with too few matches
    res = track(pairs, image_size=seq.image_size, homography="opencv")
    flag = res.flags[7]
    assert not res.reliable[7] and isinstance(flag, Note) and flag.code is Reason.TOO_FEW
    assert "chain broken" in flag and "6 matches" in flag
    assert res.reliable[:7].all() and res.reliable[8:].all()
    assert (res.segment[:7] == 0).all() and (res.segment[7:] == 1).all()
    true_f = np.array([k.fy for k in seq.intrinsics])
    assert np.abs(res.focal_lengths[res.reliable, 1] / true_f[res.reliable] - 1).max() < 0.05


def test_outlier_link_is_flagged_by_its_transfer_error():
    seq = zoom_sequence(5, n_frames=11, noise=0.3)
    pairs = _pairs(seq)
    rng = np.random.default_rng(0)
    a, b = pairs[3]
    pairs[3] = (a, b + rng.normal(scale=8.0, size=b.shape))  # every match displaced: no good homography
    res = track(pairs, image_size=seq.image_size, homography="opencv", max_rms=2.0)
    assert not res.reliable[4] and "inliers" in res.flags[4] and res.flags[4].code is Reason.NO_OVERLAP
    assert res.reliable[:4].all() and res.reliable[5:].all()  # frame 5 is matched against frame 4's data


def test_frames_are_tracked_from_images():
    """Rendered frames: a textured image seen by a panning camera (planar scene at infinity = rotation)."""
    import cv2

    rng = np.random.default_rng(0)
    tex = cv2.GaussianBlur((rng.uniform(0, 255, (900, 1600))).astype(np.uint8), (0, 0), 1.5)

    Kt = Intrinsics(700, 700, 799.5, 449.5)  # the texture is the image of a wide reference camera
    frames, true_f = [], []
    for i in range(7):
        K = Intrinsics(500 + 30 * i, 500 + 30 * i, 319.5, 239.5)
        H = (
            Kt.K @ rotation_from_pan_tilt_roll(3.0 * i, 1.5 * i - 4, 0.0).T @ K.K_inv
        )  # frame pixel -> texture
        frames.append(cv2.warpPerspective(tex, H, (640, 480), flags=cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR))
        true_f.append(K.fy)
    res = track(frames, model="shared-pp-known-aspect", window=3, rng=0)
    assert res.reliable.all()
    assert np.abs(res.focal_lengths[:, 1] / np.array(true_f) - 1).max() < 0.05


def test_degenerate_window_is_flagged_with_its_code():
    """Frames that only roll about the optical axis: every window is refused and its frames carry the code."""
    Ks = [Intrinsics(800 + 20 * k, 800 + 20 * k, 319.5, 239.5) for k in range(7)]
    R = [rotation_from_pan_tilt_roll(0.0, 0.0, 3.0 * k) for k in range(7)]
    s = rotating_scene(np.random.default_rng(1), intrinsics=Ks, rotations=R, n_points=100)
    pairs = [s.matches(k - 1, k) for k in range(1, 7)]
    res = track(pairs, image_size=(640, 480), window=3)
    assert not res.reliable.any()
    assert {f.code for f in res.flags} == {Reason.OPTICAL_AXIS_ROTATION}
    assert "window calibration failed" in res.flags[1] and res.flags[1].parameters[0] == "f[0]"


def test_bad_input():
    seq = zoom_sequence(6, n_frames=6)
    with pytest.raises(InputError, match="image_size is required"):
        track(_pairs(seq))
    with pytest.raises(InputError, match="empty"):
        track([], image_size=(640, 480))
    with pytest.raises(InputError, match="model"):
        track(_pairs(seq), image_size=seq.image_size, model="zoom")
    with pytest.raises(InputError, match="at least 4 homographies"):
        track(_pairs(seq), image_size=seq.image_size, model="varying", window=3)
    with pytest.raises(InputError, match="homography"):
        track(_pairs(seq), image_size=seq.image_size, homography="ransac")
