"""A camera turning about its centre through a wide lens, from the pipeline (issue 12): its pairs fit no pinhole
homography, so the pinhole GRIC calls them GENERAL; ``rotation_through_lens`` finds the homographies through a
radial lens, ``selfcal.calibrate`` tries the rotating path with the lens first, and the moving camera through the
same lens keeps the moving path.

The camera: 800x600, an equidistant fisheye (``r = theta``, OpenCV ``cv2.fisheye`` with k = 0) whose farthest
corner is 60 degrees off the axis (120 degrees across it), principal point (403, 296); 0.5 px noise."""

from __future__ import annotations

import json

import numpy as np
import pytest

import selfcal
from selfcal import Intrinsics
from selfcal.pipeline.calibrate import fallback
from selfcal.pipeline.choose import Decision, rotation_through_lens
from selfcal.pipeline.geometry import pair_geometry, wide_homography
from selfcal.reasons import Reason
from selfcal.records import Configuration
from selfcal.rotating import rotation_from_pan_tilt_roll
from selfcal.simulate import FisheyeLens

SIZE = (800, 600)
PP = (403.0, 296.0)
LENS = FisheyeLens(fov_deg=124.0)
F_TRUE = float(np.hypot(SIZE[0] - 1 - PP[0], SIZE[1] - 1 - PP[1]) / np.deg2rad(60.0))
K_TRUE = Intrinsics(F_TRUE, F_TRUE, *PP)
NOISE = 0.5


def _project(d):
    """Pixels of camera-frame directions ``d`` (M, 3) through the lens, and which land in the image."""
    rho = np.hypot(d[:, 0], d[:, 1])
    theta = np.arctan2(rho, d[:, 2])
    r = LENS.radius(theta)
    m = d[:, :2] * np.divide(r, rho, out=np.zeros_like(r), where=rho > 0)[:, None]
    pix = m * F_TRUE + PP
    ok = (theta < LENS.max_angle) & (pix >= 0).all(axis=1) & (pix <= np.array(SIZE) - 1).all(axis=1)
    return pix, ok


def _pairs(rotations, rng, n=1500):
    """``{(i, j): (x_i, x_j)}`` of scene directions seen by frames rotated by ``rotations`` (or, for ``(R, t)``
    poses, points 4-9 m away seen by a moving camera)."""
    X = rng.normal(size=(n, 3))
    X /= np.linalg.norm(X, axis=1, keepdims=True)
    moving = isinstance(rotations[0], tuple)
    if moving:
        X = X * rng.uniform(4.0, 9.0, (n, 1))
    pix, seen = [], []
    for pose in rotations:
        R, t = pose if moving else (pose, np.zeros(3))
        p, ok = _project(X @ R.T + t)
        pix.append(p + rng.normal(scale=NOISE, size=p.shape))
        seen.append(ok)
    out = {}
    for i in range(len(rotations)):
        for j in range(i + 1, len(rotations)):
            both = seen[i] & seen[j]
            a, b = pix[i][both], pix[j][both]
            inside = ((a >= 0) & (a <= np.array(SIZE) - 1) & (b >= 0) & (b <= np.array(SIZE) - 1)).all(axis=1)
            if inside.sum() >= 30:
                out[(i, j)] = (a[inside], b[inside])
    return out


ROTATIONS = [
    rotation_from_pan_tilt_roll(p, t, r)
    for p, t, r in ((0, 0, 0), (20, 5, 3), (-15, 12, -4), (8, -18, 6), (-22, -8, 2))
]
POSES = [(np.eye(3), np.zeros(3))] + [
    (rotation_from_pan_tilt_roll(p, t, 0.0), np.array(c, float))
    for p, t, c in ((6, 2, (0.8, 0.1, 0.0)), (-5, 4, (-0.7, 0.3, 0.2)), (3, -6, (0.2, -0.8, 0.1)))
]


def _geometry(pairs):
    return [pair_geometry(i, j, a, b, threshold=1.0, rng=0) for (i, j), (a, b) in pairs.items()]


def test_pinhole_calls_the_rotation_general_and_the_lens_finds_the_homographies():
    rot = _geometry(_pairs(ROTATIONS, np.random.default_rng(0)))
    assert sum(p.configuration is Configuration.GENERAL for p in rot) >= len(rot) - 1
    explained, examined = rotation_through_lens(rot, SIZE)
    assert examined >= 3 and 2 * explained > examined
    moving = _geometry(_pairs(POSES, np.random.default_rng(1)))
    assert rotation_through_lens(moving, SIZE)[0] == 0


def test_wide_homography_is_the_least_squares_fit_of_the_fundamental_inliers():
    p = _geometry(_pairs(ROTATIONS, np.random.default_rng(0)))[0]
    q = wide_homography(p)
    assert np.array_equal(q.H_inliers, p.F_inliers) and q.H_covariance is None
    # a pinhole homography through the fisheye: pixels of misfit, the robust one's inliers only the centre's
    assert 1.0 < q.H_rms < 20.0


def test_calibrate_takes_the_rotating_path_through_the_lens(tmp_path):
    pairs = _pairs(ROTATIONS, np.random.default_rng(0))
    path = tmp_path / "rotating_fisheye.json"
    matches = [{"i": i, "j": j, "x1": a.tolist(), "x2": b.tolist()} for (i, j), (a, b) in pairs.items()]
    path.write_text(json.dumps({"image_size": list(SIZE), "matches": matches}))
    res = selfcal.calibrate(path, progress=False)
    assert res.method == "rotating"
    assert abs(res.intrinsics.fx / F_TRUE - 1) < 0.015
    assert np.hypot(res.intrinsics.cx - PP[0], res.intrinsics.cy - PP[1]) < 5.0
    assert "FISHEYE" in res.lens.model
    assert any("wide lens" in str(r) for r in res.reasons)
    # the truth within the stated 3 sigma
    assert abs(res.intrinsics.fx - F_TRUE) <= 3 * res.stddev["fx"]


def test_fallback_to_the_rotating_path_on_a_lens_refusal():
    moving = Decision("moving", Configuration.GENERAL, ())
    lens = selfcal.DegenerateError("the lens and the focal cannot be told apart", code=Reason.LENS_DISTORTION)
    mode, configuration, why, wide = fallback(moving, lens, [], "auto")
    assert (mode, configuration, wide) == ("rotating", Configuration.PLANAR, True) and "wide lens" in why
    assert fallback(moving, lens, [], "moving") is None  # a forced mode is obeyed
    weak = selfcal.DegenerateError("the data do not determine fx", code=Reason.UNDETERMINED_PARAMETER)
    assert fallback(moving, weak, [], "auto") is None
    assert fallback(moving, weak, [], "auto", distorted=True)[3] is True


def test_forced_rotating_mode_without_homographies_is_refused_with_the_evidence(tmp_path):
    pairs = _pairs(POSES, np.random.default_rng(1))
    path = tmp_path / "moving_fisheye.json"
    matches = [{"i": i, "j": j, "x1": a.tolist(), "x2": b.tolist()} for (i, j), (a, b) in pairs.items()]
    path.write_text(json.dumps({"image_size": list(SIZE), "matches": matches}))
    with pytest.raises(selfcal.DegenerateError, match="homographies"):
        selfcal.calibrate(path, mode="rotating", progress=False)
