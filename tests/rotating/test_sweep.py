"""A broadcast camera's sweep (issue 15, the geometry of benchmarks/rotating_lens.py): matches of neighbouring
frames only, their homographies chained into the start (``chain_from_first``), the maximum-likelihood refinement
on every pair (tracks by ``refine.observations``), the square-pixel model ``"varying-known-aspect"``, and the
lens of ``rotating.track``. Correspondences of :func:`selfcal.simulate.lens_zoom_sequence`, not rendered images.

The accuracy bounds are the benchmark's figures (``--quick``, 2 seeds, 8 frames, 60 points per frame) plus a
margin: pinhole focal median 0.10 %, k1 -0.3 / k2 +0.1 1.15 %, k1 -0.2 -> 0 along the zoom 0.22 %."""

import cv2
import numpy as np
import pytest

from selfcal.errors import InputError
from selfcal.rotating import calibrate, chain_from_first, track
from selfcal.rotating.refine import observations
from selfcal.simulate import lens_zoom_sequence

SWEEP = dict(n_frames=8, zoom=3.0, n_points=60, rotation_deg=5.0, sweep_deg=40.0)


def _fit(z, hops=2, **kw):
    pairs = z.linked_matches(hops)
    Hs = chain_from_first({k: cv2.findHomography(a, b, 0)[0] for k, (a, b) in pairs.items()}, z.n_frames)
    return calibrate(Hs, model="varying-known-aspect", image_size=z.image_size, matches=pairs, **kw)


def _focal_errors(res, z):
    return np.array([k.fy / t.fy - 1 for k, t in zip(res.intrinsics, z.intrinsics, strict=True)])


def test_observations_join_matches_of_neighbours_into_tracks():
    a, b, c = (
        np.array([[1.0, 2.0], [3.0, 4.0]]),
        np.array([[5.0, 6.0], [7.0, 8.0]]),
        np.array([[9.0, 9.0]] * 2),
    )
    c[1] = [0.0, 1.0]
    frame, point_of, obs, n = observations([(0, 1, a, b), (1, 2, b, c)])
    # two tracks through frames 0, 1, 2; one row per (frame, pixel), sorted by frame
    assert n == 2 and frame.tolist() == [0, 0, 1, 1, 2, 2]
    assert len({tuple(point_of[frame == f]) for f in range(3)}) <= 2
    track0 = point_of[(obs == a[0]).all(axis=1)][0]
    assert np.array_equal(
        np.sort(obs[point_of == track0], axis=0), np.sort(np.array([a[0], b[0], c[0]]), axis=0)
    )


def test_chain_from_first_composes_the_pairs_and_names_a_frame_it_cannot_reach():
    rng = np.random.default_rng(0)
    H01, H12 = np.eye(3) + 0.1 * rng.normal(size=(3, 3)), np.eye(3) + 0.1 * rng.normal(size=(3, 3))
    H02 = H12 @ H01
    got = chain_from_first({(0, 1): H01, (2, 1): np.linalg.inv(H12)}, 3)
    assert np.allclose(got[1], H02 / np.linalg.norm(H02) * np.sign(got[1][2, 2] * H02[2, 2]))
    with pytest.raises(InputError, match=r"frame\(s\) \[2\]"):
        chain_from_first({(0, 1): H01}, 3)


def test_noise_free_sweep_linked_by_neighbours_is_recovered_exactly():
    z = lens_zoom_sequence(3, k1=0.0, noise=0.0, **SWEEP)
    pairs = z.linked_matches(1)
    assert sorted(pairs) == [(k - 1, k) for k in range(1, z.n_frames)]  # neighbours only
    res = _fit(z, hops=1)
    assert res.rms < 1e-6 and np.abs(_focal_errors(res, z)).max() < 1e-7
    pp = max(np.hypot(k.cx - t.cx, k.cy - t.cy) for k, t in zip(res.intrinsics, z.intrinsics, strict=True))
    assert pp < 1e-4


def test_noisy_pinhole_sweep_is_accurate_and_its_interval_covers():
    z = lens_zoom_sequence(0, k1=0.0, noise=0.5, **SWEEP)
    res = _fit(z)
    err = _focal_errors(res, z)
    sd = np.array([res.stddev[f"f[{k}]"] for k in range(z.n_frames)]) / [t.fy for t in z.intrinsics]
    # benchmark: median 0.10 %, worst seed 0.22 %; stated about 0.2 %
    assert np.median(np.abs(err)) < 0.004 and np.all(np.abs(err) < 3 * sd) and sd.max() < 0.004


def test_dict_matches_must_reach_every_frame():
    z = lens_zoom_sequence(0, k1=0.0, noise=0.0, **{**SWEEP, "n_frames": 4})
    pairs = z.linked_matches()
    Hs = chain_from_first({k: cv2.findHomography(a, b, 0)[0] for k, (a, b) in pairs.items()}, z.n_frames)
    with pytest.raises(InputError, match=r"no pair with frame\(s\) \[2, 3\]"):
        calibrate(Hs, model="varying-known-aspect", image_size=z.image_size, matches={(0, 1): pairs[(0, 1)]})
    with pytest.raises(InputError, match="frames must differ"):
        calibrate(Hs, model="varying-known-aspect", image_size=z.image_size, matches={(1, 1): pairs[(0, 1)]})


@pytest.mark.slow
@pytest.mark.parametrize(
    "kw,bound,chosen",
    [
        # benchmark --quick: median 1.15 %, this seed the worst, 2.2 % at 2.5 stated sigma (the strong lens and
        # the focal scale are coupled: 0.85 % stated)
        (dict(k1=-0.3, k2=0.1), 0.025, ("RADIAL", "RADIAL3")),
        (dict(k1=-0.2, k1_tele=0.0), 0.010, ("SIMPLE_RADIAL", "RADIAL")),  # benchmark 0.22 % median
    ],
)
def test_lens_on_the_sweep_is_chosen_and_accurate(kw, bound, chosen):
    z = lens_zoom_sequence(1, noise=0.5, **kw, **SWEEP)
    res = _fit(z, lens="auto")
    err = _focal_errors(res, z)
    sd = np.array([res.stddev[f"f[{k}]"] for k in range(z.n_frames)]) / [t.fy for t in z.intrinsics]
    assert res.lens.model in chosen and np.median(np.abs(err)) < bound and np.all(np.abs(err) < 3 * sd)
    if "k1_tele" in kw:
        assert res.lens_variation in ("inverse-focal", "per-frame")
        got = np.array([f.params[0] for f in res.frame_lenses])
        assert np.abs(got - z.coefficients[:, 0]).max() < 0.02


@pytest.mark.slow
def test_track_carries_the_lens_that_follows_the_zoom():
    z = lens_zoom_sequence(
        0, n_frames=9, zoom=2.5, n_points=60, noise=0.5, rotation_deg=5, sweep_deg=30, k1=-0.2, k1_tele=0.0
    )
    pairs = [z.matches(k - 1, k) for k in range(1, z.n_frames)]
    ft = np.array([k.fy for k in z.intrinsics])
    pinhole = track(pairs, image_size=z.image_size, window=4)
    res = track(pairs, image_size=z.image_size, window=4, lens="auto")
    # measured: the pinhole 24 % off, through the lens 0.5 % median (12 frames, 80 points)
    assert np.nanmedian(np.abs(pinhole.focal_lengths[:, 1] / ft - 1)) > 0.1
    assert res.reliable.all() and np.median(np.abs(res.focal_lengths[:, 1] / ft - 1)) < 0.015
    k1 = np.array([lens.params[0] for lens in res.frame_lenses])
    assert np.abs(k1 - z.coefficients[:, 0]).max() < 0.04


def test_track_refuses_an_unknown_lens():
    with pytest.raises(InputError, match="lens must be one of"):
        track([(np.zeros((30, 2)), np.zeros((30, 2)))], image_size=(640, 480), lens="fisheye")
