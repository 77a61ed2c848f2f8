import numpy as np
import pytest

from selfcal.camera import Intrinsics
from selfcal.determinacy import Determinacy, parameters_at
from selfcal.errors import DegenerateError, InputError
from selfcal.linalg import rotvec_from_rotation
from selfcal.motion import calibrate_global, describe_layout
from selfcal.reasons import Reason
from selfcal.records import Verdict
from selfcal.simulate import lf_intrinsics, multi_view

K_TRUE = lf_intrinsics()
START = Intrinsics(700.0, 1000.0, 256.0, 256.0)


def _max_rel(K, ref):
    e = K.relative_error(ref)
    return max(e["fx"], e["fy"], e["cx"], e["cy"])


def test_exact_recovery(general_poses, observe):
    Rs, ts = general_poses
    obs, X = observe(Rs, ts, n=120)
    r = calibrate_global(obs, image_size=(512, 512), init=START)
    assert _max_rel(r.intrinsics, K_TRUE) < 1e-6
    assert r.rms < 1e-5 and r.parameter_names == ("fx", "fy", "cx", "cy") and r.fixed == ("skew",)
    assert r.verdict is Verdict.GOOD and r.warnings == () and set(r.determinacy) == set(r.parameter_names)
    for v in range(5):
        R, t = r.poses[v]
        assert np.linalg.norm(rotvec_from_rotation(R @ Rs[v].T)) < 1e-6
    # Points and translations share one unknown scale.
    ok = np.isfinite(r.points).all(axis=1)
    s = np.linalg.norm(ts[1]) / np.linalg.norm(r.poses[1][1])
    assert np.allclose(r.points[ok] * s, X[ok], atol=1e-5)
    assert len(r.pairs) == 10 and r.init_method == "given"


def test_two_views_need_a_fixed_principal_point(general_poses, observe):
    Rs, ts = general_poses
    obs, _ = observe(Rs[:2], ts[:2], n=100)
    with pytest.raises(DegenerateError, match="single displacement") as e:
        calibrate_global(obs, image_size=(512, 512), init=START)
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and e.value.parameters
    start = Intrinsics(700.0, 1000.0, K_TRUE.cx, K_TRUE.cy)
    r = calibrate_global(obs, image_size=(512, 512), init=start, fix_principal_point=True)
    assert _max_rel(r.intrinsics, K_TRUE) < 1e-6 and r.layout == "two-views"


def test_mouv_default_start_noisy(general_poses, observe):
    Rs, ts = general_poses
    obs, _ = observe(Rs, ts, n=150, noise=1.0, seed=2)
    r = calibrate_global(obs, image_size=(512, 512), init="guess")
    assert r.init_method == "guess" and r.initial.fx == pytest.approx(1.2 * 512)
    for n in ("fx", "fy", "cx", "cy"):
        err = abs(getattr(r.intrinsics, n) - getattr(K_TRUE, n))
        assert err < 4 * r.stddev[n]
    assert abs(r.intrinsics.fx / K_TRUE.fx - 1) < 0.03
    assert r.rms_per_view.shape == (5,) and 0.9 < r.rms < 1.6
    assert r.layout == "general" and r.covariance.shape == (4, 4) and r.converged
    lo, hi = r.interval95("fx")
    assert hi - lo == pytest.approx(2 * 1.96 * r.stddev["fx"])


def test_default_start_uses_kruppa_where_available(general_poses, observe):
    Rs, ts = general_poses
    obs, _ = observe(Rs[:4], ts[:4], n=80, noise=0.5, seed=3)
    r = calibrate_global(obs, image_size=(512, 512))
    assert r.init_method == "kruppa" and r.init_note == ""
    assert abs(r.intrinsics.fx / K_TRUE.fx - 1) < 0.03


def test_without_a_kruppa_start_the_guessed_starts_compete(general_poses, observe, monkeypatch):
    from selfcal.motion import joint

    def no_root(*args, **kwargs):
        raise DegenerateError("no admissible root", code=Reason.UNDETERMINED_PARAMETER)

    monkeypatch.setattr(joint, "kruppa_calibrate", no_root)
    seen = []
    solve = joint._from_start
    monkeypatch.setattr(joint, "_from_start", lambda **kw: seen.append(kw["how"]) or solve(**kw))
    Rs, ts = general_poses
    obs, _ = observe(Rs, ts, n=150, noise=0.5, seed=2)
    r = calibrate_global(obs, image_size=(512, 512))
    assert seen == ["guess"] * len(joint.GUESS_FOCALS)
    assert r.init_method == "guess" and "no admissible root" in r.init_note and "(3 answered)" in r.init_note
    assert r.initial.fx / 512 in joint.GUESS_FOCALS and abs(r.intrinsics.fx / K_TRUE.fx - 1) < 0.02


def test_a_refused_kruppa_start_is_retried_from_the_guesses(general_poses, observe, monkeypatch):
    from selfcal.motion import joint

    solve = joint._from_start

    def refuse_kruppa(**kw):
        if kw["how"] == "kruppa":
            raise DegenerateError("stuck in a rank-deficient minimum", code=Reason.UNDETERMINED_PARAMETER)
        return solve(**kw)

    monkeypatch.setattr(joint, "_from_start", refuse_kruppa)
    Rs, ts = general_poses
    obs, _ = observe(Rs, ts, n=150, noise=0.5, seed=2)
    r = calibrate_global(obs, image_size=(512, 512))
    assert r.init_method == "guess" and r.init_note.startswith("Kruppa start refused (stuck")
    assert abs(r.intrinsics.fx / K_TRUE.fx - 1) < 0.02


def test_truncated_cost_counts_the_rejected_observations():
    from types import SimpleNamespace

    from selfcal.motion.joint import _truncated_cost

    inl = np.ones((2, 10), bool)
    inl[0, :3] = False
    fit = SimpleNamespace(rms=0.5, inliers=inl)
    assert _truncated_cost(fit, 20, 2.5) == pytest.approx(0.25 * 17 + 6.25 * 3)


def test_eq23_alone_without_bundle(general_poses, observe):
    Rs, ts = general_poses
    obs, _ = observe(Rs, ts, n=120, noise=0.5, seed=4)
    r = calibrate_global(obs, image_size=(512, 512), init=START, bundle=False)
    assert not r.bundle and abs(r.intrinsics.fx / K_TRUE.fx - 1) < 0.05
    assert r.epipolar_rms < 1.5


def test_fixed_principal_point_and_free_skew(general_poses, observe):
    Rs, ts = general_poses
    obs, _ = observe(Rs[:4], ts[:4], n=80)
    r = calibrate_global(obs, image_size=(512, 512), init="guess", fix_principal_point=True)
    assert r.parameter_names == ("fx", "fy") and (r.intrinsics.cx, r.intrinsics.cy) == (255.5, 255.5)
    assert set(r.stddev) == {"fx", "fy"}
    # The true principal point is ~10 px off the centre: the scales absorb it, within a few percent.
    assert abs(r.intrinsics.fx / K_TRUE.fx - 1) < 0.05
    r5 = calibrate_global(obs, image_size=(512, 512), init=START, zero_skew=False)
    assert r5.parameter_names == ("fx", "fy", "cx", "cy", "skew") and abs(r5.intrinsics.skew) < 1e-4


def test_collinear_centres_with_rotation_are_not_degenerate(observe, look_at):
    rng = np.random.default_rng(1)
    d = np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1])
    Rs, ts = [np.eye(3)], [np.zeros(3)]
    for k in range(1, 5):
        C = 0.8 * k * d
        R = look_at(C, rng.uniform(-0.3, 0.3))
        Rs.append(R)
        ts.append(-R @ C)
    obs, _ = observe(Rs, ts, noise=0.5)
    r = calibrate_global(obs, image_size=(512, 512), init=START)  # no Python warning: a Note in the result
    assert r.layout == "collinear-centres"
    (note,) = r.warnings
    assert note.code is Reason.WEAK_PARAMETER and note.parameters == ("fx", "fy")
    assert "collinear-centres" in note and "determine fx, fy weakly" in note
    assert r.verdict is Verdict.WEAK
    assert abs(r.intrinsics.fx / K_TRUE.fx - 1) < 0.03


@pytest.mark.parametrize("noise", [0.0, 0.5])
def test_pure_translation_with_kruppa_start_raises(noise, observe):
    rng = np.random.default_rng(0)
    ts = [np.zeros(3)] + [rng.normal(size=3) for _ in range(2)]
    obs, _ = observe([np.eye(3)] * 3, ts, n=60, noise=noise)
    with pytest.raises(DegenerateError, match="pure translation") as e:
        calibrate_global(obs, image_size=(512, 512))
    assert e.value.code is Reason.PURE_TRANSLATION
    with pytest.raises(DegenerateError, match="pure translation") as e:
        calibrate_global(obs, image_size=(512, 512), init=START)
    assert e.value.code is Reason.PURE_TRANSLATION and e.value.parameters


def test_planar_motion_raises(ring, observe):
    # Rotations about parallel axes, centres on a plane perpendicular to them: a critical motion.
    Rs, ts = ring
    obs, _ = observe(Rs, ts, n=60)
    with pytest.raises(DegenerateError, match="planar motion") as e:
        calibrate_global(obs, image_size=(512, 512), init=START)
    assert e.value.code is Reason.CRITICAL_MOTION and e.value.parameters


def test_planar_motion_raises_from_every_start(ring, observe):
    # the default start's refusal stands when no guessed start answers either
    Rs, ts = ring
    obs, _ = observe(Rs, ts, n=60)
    with pytest.raises(DegenerateError) as e:
        calibrate_global(obs, image_size=(512, 512))
    assert e.value.code in (Reason.CRITICAL_MOTION, Reason.UNDETERMINED_PARAMETER) and e.value.parameters


def test_planar_scene_raises():
    s = multi_view(2, n_views=3, n_points=80, planar=True, translation=(1.5, 2.5))
    with pytest.raises(DegenerateError, match="planar") as e:
        calibrate_global(s.observations, image_size=s.image_size, init=START)
    assert e.value.code is Reason.PLANAR_SCENE


def test_describe_layout(ring, general_poses, look_at):
    assert describe_layout(*ring) == "planar-motion"
    assert describe_layout(*general_poses) == "general"
    assert describe_layout(*(a[:2] for a in general_poses)) == "two-views"
    C = np.array([[1.0, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1.0, 0]]) * 2
    Rs = np.array([look_at(c, r) for c, r in zip(C, [0.0, 0.2, -0.2, 0.1], strict=True)])
    ts = -np.einsum("vij,vj->vi", Rs, C)
    assert describe_layout(Rs, ts) == "coplanar-centres"


def test_disjoint_views_raise():
    s = multi_view(0, n_views=2, n_points=50)
    obs = np.full((2, 100, 2), np.nan)
    obs[0, :50] = s.observations[0]
    obs[1, 50:] = s.observations[1]
    with pytest.raises(DegenerateError, match="too few common points") as e:
        calibrate_global(obs, image_size=s.image_size, init=START)
    assert e.value.code is Reason.NO_OVERLAP


def test_bad_input():
    s = multi_view(0, n_views=2, n_points=20)
    obs = s.observations
    with pytest.raises(InputError, match="shape"):
        calibrate_global(obs[0], image_size=(512, 512))
    with pytest.raises(InputError, match="at least 2 views"):
        calibrate_global(obs[:1], image_size=(512, 512))
    bad = obs.copy()
    bad[0, 0, 0] = np.inf
    with pytest.raises(InputError, match="infinite"):
        calibrate_global(bad, image_size=(512, 512))
    bad[0, 0] = [np.nan, 3.0]
    with pytest.raises(InputError, match="both coordinates"):
        calibrate_global(bad, image_size=(512, 512))
    with pytest.raises(InputError, match="image_size"):
        calibrate_global(obs, image_size=(0, 512))
    with pytest.raises(InputError, match="image_size"):
        calibrate_global(obs, image_size="big")
    with pytest.raises(InputError, match="init"):
        calibrate_global(obs, image_size=(512, 512), init="best")
    with pytest.raises(InputError, match="numeric"):
        calibrate_global([["a"]], image_size=(512, 512))


def test_gross_outliers_are_rejected(general_poses, observe):
    Rs, ts = general_poses
    obs, _ = observe(Rs[:4], ts[:4], n=100, noise=0.5, seed=5)
    rng = np.random.default_rng(5)
    seen = np.argwhere(np.isfinite(obs[..., 0]))
    bad = seen[rng.choice(len(seen), size=len(seen) // 10, replace=False)]
    obs[bad[:, 0], bad[:, 1]] = rng.uniform(0, 511, size=(len(bad), 2))
    r = calibrate_global(obs, image_size=(512, 512), init=START)
    assert r.inliers[bad[:, 0], bad[:, 1]].mean() < 0.05
    assert abs(r.intrinsics.fx / K_TRUE.fx - 1) < 0.03 and r.rms < 0.8


def test_ring_of_cameras_names_the_weak_parameters(ring_of_cameras, observe):
    # Close to planar motion about the cameras' y axes: the vanishing point of the axis (fy, cy) is weak.
    Rs, ts = ring_of_cameras(8, jitter_deg=2.0)
    assert describe_layout(Rs, ts) == "ring: close to critical"
    # 1.5 px: enough noise that the weak directions' deviations pass the 0.5 % floor of what is called weak.
    obs, _ = observe(Rs, ts, n=150, noise=1.5, seed=1)
    r = calibrate_global(obs, image_size=(512, 512), init=Intrinsics(700.0, 700.0, 256.0, 256.0), rng=0)
    assert r.layout == "ring: close to critical"
    weak = set(parameters_at(r.determinacy, Determinacy.WEAK))
    assert weak >= {"fy", "cy"} and "cx" not in weak
    (note,) = r.warnings
    assert note.code is Reason.WEAK_PARAMETER and set(note.parameters) == weak
    assert "ring: close to critical" in note and "determine" in note and "cy = " in note and "+-" in note
    K = K_TRUE
    # Weak but honest: the stated deviations are larger where the data are weaker, and cover the truth.
    assert r.stddev["cy"] > 3 * r.stddev["cx"]
    for n in r.parameter_names:
        assert abs(getattr(r.intrinsics, n) - getattr(K, n)) < 4 * r.stddev[n], n


def test_exact_ring_on_a_tilted_mount_raises(ring_of_cameras, observe):
    Rs, ts = ring_of_cameras(6)
    assert describe_layout(Rs, ts) == "planar-motion"
    obs, _ = observe(Rs, ts, n=80)
    with pytest.raises(DegenerateError, match=r"determine .*cy.*planar motion") as e:
        calibrate_global(obs, image_size=(512, 512), init=START)
    assert e.value.code is Reason.CRITICAL_MOTION and "cy" in e.value.parameters


def test_general_configuration_has_no_weak_parameter(general_poses, observe):
    obs, _ = observe(*general_poses, n=120, noise=0.5, seed=3)
    r = calibrate_global(obs, image_size=(512, 512), init=START)
    assert r.layout == "general" and r.warnings == () and r.verdict is Verdict.GOOD
    assert set(r.determinacy.values()) == {Determinacy.DETERMINED}
