"""selfcal.simulate.seo_hong: the rotating/zooming camera protocol is what it says it is."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal import InputError, Intrinsics
from selfcal.rotating import pan_tilt_roll, rotation_from_pan_tilt_roll
from selfcal.simulate import SH_TABLE1, rotating_scene, table1_scene, zoom_sequence
from selfcal.simulate.seo_hong import _rotation


def _transfer(H, x):
    y = np.hstack([x, np.ones((len(x), 1))]) @ H.T
    return y[:, :2] / y[:, 2:]


def test_table1_protocol():
    s = table1_scene(0, noise=0.0)
    t = SH_TABLE1["truth"]
    assert [k.fx for k in s.intrinsics] == [t["f0"], t["f1"]]
    assert (s.intrinsics[1].cx, s.intrinsics[1].cy) == (t["u"], t["v"])
    assert np.allclose(pan_tilt_roll(s.rotations[1]), [t["ry"], t["rx"], t["rz"]])
    x0, x1 = s.matches(0, 1)
    assert len(x0) == 100
    assert np.abs(_transfer(s.homography(0, 1), x0) - x1).max() < 1e-9
    assert np.all((x1 >= 0) & (x1 <= [639, 479]))


def test_noise_level():
    s = table1_scene(1, noise=0.7, n_points=2000)
    d = s.observations - s.observations_true
    assert abs(np.nanstd(d) - 0.7) < 0.03 and abs(np.nanmean(d)) < 0.03


def test_zoom_sequence():
    z = zoom_sequence(2, n_frames=12, zoom=2.0, pp_drift=3.0)
    f = np.array([k.fy for k in z.intrinsics])
    assert z.n_frames == 12 and np.isclose(f[-1] / f[0], 2.0)
    pp = np.array([[k.cx, k.cy] for k in z.intrinsics])
    assert np.allclose(pp[0], [639.5, 359.5]) and 0 < np.abs(np.diff(pp, axis=0)).max() < 15
    for k in range(1, 12):
        a, b = z.matches(k - 1, k, noisy=False)
        assert len(a) > 100
        assert np.abs(_transfer(z.homography(k - 1, k), a) - b).max() < 1e-7


def test_bad_input():
    K = Intrinsics(800, 800, 320, 240)
    with pytest.raises(InputError, match="matching intrinsics and rotations"):
        rotating_scene(0, intrinsics=[K], rotations=[np.eye(3)])
    with pytest.raises(InputError, match="overlap too little"):
        rotating_scene(0, intrinsics=[K, K], rotations=[np.eye(3), rotation_from_pan_tilt_roll(120, 0)])
    with pytest.raises(InputError, match="n_frames"):
        zoom_sequence(0, n_frames=1)


def test_rotations_follow_the_rotating_convention():
    """The simulator builds its rotations itself (it imports no estimator): they must be rotating.angles'."""
    rng = np.random.default_rng(3)
    for pan, tilt, roll in rng.uniform(-60, 60, (5, 3)):
        assert np.allclose(
            _rotation(pan, tilt, roll), rotation_from_pan_tilt_roll(pan, tilt, roll), atol=1e-14
        )
