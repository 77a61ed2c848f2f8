import numpy as np
import pytest

from selfcal.camera import Intrinsics
from selfcal.determinacy import Determinacy
from selfcal.errors import DegenerateError, InputError
from selfcal.motion import bundle_adjust
from selfcal.reasons import Reason
from selfcal.records import Verdict
from selfcal.simulate import multi_view


@pytest.fixture(scope="module")
def scene():
    return multi_view(11, n_views=5, n_points=120, translation=(2.0, 3.0))


def _start(s):
    return Intrinsics(s.K.fx * 1.05, s.K.fy * 0.96, s.K.cx + 8, s.K.cy - 6)


def test_exact_recovery(scene):
    ba = bundle_adjust(
        scene.observations_true, _start(scene), scene.rotations, scene.translations, scene.points + 0.05
    )
    err = ba.intrinsics.relative_error(scene.K)
    assert max(err["fx"], err["fy"], err["cx"], err["cy"]) < 1e-6
    assert ba.rms < 1e-5 and ba.inliers.sum() == np.isfinite(scene.observations_true[..., 0]).sum()
    assert ba.parameter_names == ("fx", "fy", "cx", "cy") and ba.covariance.shape == (4, 4)
    assert set(ba.determinacy.values()) == {Determinacy.DETERMINED} and ba.verdict is Verdict.GOOD


def test_pure_translation_is_refused_with_the_parameters(scene):
    X, t = scene.points[:40], np.array([1.0, 0.2, 0.1])
    obs = np.stack([scene.K.project(X), scene.K.project(X + t)])
    with pytest.raises(DegenerateError, match="do not determine fx, fy, cx, cy") as e:
        bundle_adjust(obs, _start(scene), [np.eye(3)] * 2, [np.zeros(3), t], X, image_size=(512, 512))
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and e.value.parameters == ("fx", "fy", "cx", "cy")


def test_noisy_accuracy_and_noise_estimate(scene):
    rng = np.random.default_rng(0)
    obs = scene.observations_true + rng.normal(scale=1.0, size=scene.observations.shape)
    ba = bundle_adjust(obs, _start(scene), scene.rotations, scene.translations, scene.points)
    for n in ("fx", "fy", "cx", "cy"):
        assert abs(getattr(ba.intrinsics, n) - getattr(scene.K, n)) < 4 * ba.stddev[n]
    assert 0.85 < ba.sigma < 1.15
    assert ba.rms_per_view.shape == (5,) and np.all(ba.rms_per_view < 1.6)


def test_outliers_are_rejected(scene):
    rng = np.random.default_rng(1)
    obs = scene.observations_true + rng.normal(scale=0.5, size=scene.observations.shape)
    seen = np.argwhere(np.isfinite(obs[..., 0]))
    bad = seen[rng.choice(len(seen), size=len(seen) // 20, replace=False)]
    obs[bad[:, 0], bad[:, 1]] += rng.uniform(20, 60, size=(len(bad), 2))
    ba = bundle_adjust(obs, _start(scene), scene.rotations, scene.translations, scene.points)
    # An offset along the epipolar line of a two-view point is absorbed by the point; most are caught.
    assert ba.inliers[bad[:, 0], bad[:, 1]].mean() < 0.2
    assert abs(ba.intrinsics.fx / scene.K.fx - 1) < 0.02
    assert ba.rms < 0.8


def test_fixed_parameters_stay(scene):
    K0 = _start(scene)
    ba = bundle_adjust(
        scene.observations_true, K0, scene.rotations, scene.translations, scene.points, free=("fx", "fy")
    )
    assert ba.intrinsics.cx == K0.cx and set(ba.stddev) == {"fx", "fy"}


def test_bad_input(scene):
    K0 = _start(scene)
    with pytest.raises(InputError, match="view 0"):
        bundle_adjust(scene.observations, K0, scene.rotations[::-1], scene.translations[::-1], scene.points)
    with pytest.raises(InputError, match="need rotations"):
        bundle_adjust(scene.observations, K0, scene.rotations[:2], scene.translations, scene.points)
    with pytest.raises(InputError, match="free"):
        bundle_adjust(scene.observations, K0, scene.rotations, scene.translations, scene.points, free=("f",))


def _z_scores(scene, seeds):
    """(err / stated sd) of fx, fy, cx, cy over noise draws of 1 px."""
    z = []
    for seed in seeds:
        rng = np.random.default_rng(100 + seed)
        obs = scene.observations_true + rng.normal(scale=1.0, size=scene.observations.shape)
        ba = bundle_adjust(obs, _start(scene), scene.rotations, scene.translations, scene.points)
        z.append(
            [(getattr(ba.intrinsics, n) - getattr(scene.K, n)) / ba.stddev[n] for n in ba.parameter_names]
        )
    return np.array(z)


def test_stated_sigma_is_neither_inflated_nor_too_small(scene):
    # Two-sided: an inflated sigma drives the z-scores' RMS far below 1, an optimistic one far above.
    z = _z_scores(scene, range(12))
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert np.all((0.6 < rms) & (rms < 1.5)), rms


@pytest.mark.slow
def test_stated_95_interval_covers_the_truth(scene):
    # The covariance is honest: over 200 noise draws the true parameters lie in the stated 95 % interval 90-99 %
    # of the time (binomial sd 1.5 % at 95 %), for each of fx, fy, cx, cy.
    hits = np.abs(_z_scores(scene, range(200))) <= 1.96
    coverage = hits.mean(axis=0)
    assert np.all((0.90 <= coverage) & (coverage <= 0.99)), coverage


# ------------------------------------------------------------------------------------------------ the lens
def _through_lens(scene, k):
    """The scene's pinhole observations seen through the radial lens ``k`` (selfcal.lens, OpenCV's model)."""
    from selfcal.lens import distort_pixels

    obs = scene.observations_true.copy()
    ok = np.isfinite(obs[..., 0])
    obs[ok] = distort_pixels(obs[ok], scene.K, k)
    return obs


@pytest.fixture(scope="module")
def wide():
    # a 512x512 image at f ~ 640 only reaches r ~ 0.55: spread the points to reach the corners
    return multi_view(3, n_views=6, n_points=250, translation=(2.0, 3.0), spread=9.0)


@pytest.mark.parametrize("k", [(-0.2,), (-0.25, 0.08)])
def test_lens_exact_recovery(wide, k):
    obs = _through_lens(wide, k)
    lens = "k1" if len(k) == 1 else "k1k2"
    ba = bundle_adjust(obs, _start(wide), wide.rotations, wide.translations, wide.points + 0.05, lens=lens)
    err = ba.intrinsics.relative_error(wide.K)
    assert max(err.values()) < 1e-6 and ba.rms < 1e-5
    np.testing.assert_allclose(ba.lens.params, k, atol=1e-7)
    assert ba.lens.covariance.shape == (len(k), len(k))


def test_auto_chooses_pinhole_without_distortion(wide):
    rng = np.random.default_rng(4)
    obs = wide.observations_true + rng.normal(scale=0.5, size=wide.observations_true.shape)
    ba = bundle_adjust(
        obs, _start(wide), wide.rotations, wide.translations, wide.points, lens="auto", square_pixels="auto"
    )
    assert ba.lens.model == "PINHOLE" and ba.lens.params == ()
    assert not ba.square_pixels  # multi_view's fx != fy
    assert len(ba.choice) == 8 and ba.lens.reasons  # four lenses, each with and without fx = fy


def test_auto_chooses_the_lens_and_square_pixels(wide):
    from selfcal.simulate import multi_view

    K = Intrinsics(640.0, 640.0, 260.0, 250.0)
    s = multi_view(3, n_views=6, n_points=250, translation=(2.0, 3.0), spread=9.0, K=K)
    rng = np.random.default_rng(5)
    obs = _through_lens(s, (-0.25, 0.05)) + rng.normal(scale=0.5, size=s.observations_true.shape)
    K0 = Intrinsics(K.fx * 1.05, K.fy * 0.96, K.cx + 8, K.cy - 6)
    ba = bundle_adjust(
        obs,
        K0,
        s.rotations,
        s.translations,
        s.points,
        lens="auto",
        square_pixels="auto",
        covariance="cluster",
    )
    assert ba.lens.model in ("SIMPLE_RADIAL", "RADIAL") and ba.square_pixels
    assert ba.intrinsics.fx == ba.intrinsics.fy and abs(ba.intrinsics.fx / 640 - 1) < 0.01
    z = (ba.intrinsics.fx - 640) / ba.stddev["fx"]
    assert abs(z) < 3 and set(ba.cluster_stddev) >= {"f", "k1"}


# ------------------------------------------------------------------------------------- the fisheye branch
def _fisheye_scene(seed, half_fov_deg, f, n_views=6, per_view=30, noise=0.5):
    """A moving camera through a Kannala-Brandt lens (``selfcal.simulate.FisheyeLens``, the coefficients of
    benchmarks/lenses.py's): each view sees points along rays up to ``half_fov_deg`` off its axis, 4-9 m away;
    ``(K, obs, rotations, translations, points)``, the points seen by 3 views or more."""
    from selfcal.simulate import FisheyeLens, random_rotation

    lens = FisheyeLens(0.02, -0.01, 0.002, 0.0, fov_deg=2 * half_fov_deg)
    K = Intrinsics(f, f, 403.0, 296.0)
    rng = np.random.default_rng(seed)
    poses = [(np.eye(3), np.zeros(3))]
    for _ in range(1, n_views):
        R = random_rotation(rng, rng.uniform(10.0, 25.0))
        poses.append((R, -R @ rng.uniform(-1.5, 1.5, 3)))
    X = []
    for R, t in poses:
        th = np.arccos(rng.uniform(np.cos(np.deg2rad(half_fov_deg)), 1.0, per_view))
        ph = rng.uniform(0, 2 * np.pi, per_view)
        d = np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])
        X.append((d * rng.uniform(4.0, 9.0, (per_view, 1)) - t) @ R)
    X = np.vstack(X)
    obs = np.full((n_views, len(X), 2), np.nan)
    for v, (R, t) in enumerate(poses):
        Xc = X @ R.T + t
        r = np.hypot(Xc[:, 0], Xc[:, 1])
        th = np.arctan2(r, Xc[:, 2])
        ok = th < lens.max_angle
        m = Xc[ok, :2] * (lens.radius(th[ok]) / r[ok])[:, None]
        obs[v, ok] = m * f + [K.cx, K.cy]
    keep = np.isfinite(obs[..., 0]).sum(axis=0) >= 3
    obs = obs[:, keep] + rng.normal(scale=noise, size=obs[:, keep].shape)
    return K, obs, np.array([R for R, _ in poses]), np.array([t for _, t in poses]), X[keep]


def test_auto_climbs_the_fisheye_branch_on_a_120_degree_lens():
    # 120 degrees across: the polynomial ladder cannot hold it (benchmarks/lenses.py: RADIAL3's focal -0.33 %,
    # its distortion field 21 px off); the fisheye branch wins by BIC.
    K, obs, Rs, ts, X = _fisheye_scene(0, 60.0, 475.0)
    K0 = Intrinsics(K.fx * 1.02, K.fy * 1.02, K.cx + 3, K.cy - 3)
    ba = bundle_adjust(obs, K0, Rs, ts, X, lens="auto", square_pixels=True)
    assert ba.lens.model == "OPENCV_FISHEYE" and len(ba.lens.params) == 4 and ba.lens.colmap_id == 5
    assert abs(ba.intrinsics.fx / K.fx - 1) < 0.006  # the benchmark's median |error| ~0.1 %, plus a margin
    assert abs(ba.lens.params[0] - 0.02) < 0.01 and ba.rms < 0.8
    assert any("fisheye branch tried" in r for r in ba.lens.reasons)
    assert any(r.startswith("RADIAL3") for r in ba.choice) and any("OPENCV_FISHEYE" in r for r in ba.choice)


def test_fisheye_refines_rays_past_ninety_degrees():
    # 200 degrees across: a pinhole projection cannot hold the rays behind the image plane; the fisheye maps rays
    K, obs, Rs, ts, X = _fisheye_scene(1, 100.0, 300.0, per_view=25)
    seen = np.isfinite(obs[..., 0])
    behind = np.array([(X @ R.T + t)[:, 2] < 0 for R, t in zip(Rs, ts, strict=True)]) & seen
    assert behind.sum() > 50
    K0 = Intrinsics(K.fx * 1.03, K.fy * 1.03, K.cx + 4, K.cy - 4)
    ba = bundle_adjust(obs, K0, Rs, ts, X + 0.02, lens="fisheye-k1k2k3", square_pixels=True)
    assert abs(ba.intrinsics.fx / K.fx - 1) < 0.003 and ba.rms < 0.8
    assert ba.inliers[behind].mean() > 0.95
    np.testing.assert_allclose(ba.lens.params[:3], (0.02, -0.01, 0.002), atol=0.003)
    assert ba.lens.params[3] == 0.0 and ba.lens.covariance.shape == (4, 4) and ba.lens.covariance[3, 3] == 0


def test_an_ordinary_lens_keeps_the_polynomial_unless_the_fisheye_is_very_strongly_better():
    # within one focal length both families image the rays alike: a fisheye winner by less than
    # FISHEYE_EVIDENCE (strecha-entry-P10: 9.8 over RADIAL3) gives way to the polynomials' choice
    from selfcal.motion.bundle import FISHEYE_EVIDENCE, ORDINARY_RADIUS, fisheye_earned

    fish = ("fisheye-k1k2", False)
    bic = {("k1k2k3", False): 109.8, ("k1k2k3", True): 132.5, fish: 100.0}
    assert not fisheye_earned(fish, bic, 0.55)
    assert fisheye_earned(fish, {**bic, ("k1k2k3", False): 100.0 + FISHEYE_EVIDENCE}, 0.55)
    assert fisheye_earned(fish, bic, ORDINARY_RADIUS + 0.01)  # a wide view: the evidence margin is BIC's own
    assert fisheye_earned(("k1k2k3", False), bic, 0.55)
