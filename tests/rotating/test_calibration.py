"""selfcal.rotating.calibrate: exact recovery per model and search, noisy accuracy on the paper's Table 1
protocol, OpenCV comparison, each degenerate rotation, too few homographies, bad input, real homographies."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal import DegenerateError, InputError, Intrinsics
from selfcal.determinacy import Determinacy
from selfcal.reasons import Reason
from selfcal.records import Verdict
from selfcal.rotating import calibrate, pan_tilt_roll, rotation_from_pan_tilt_roll
from selfcal.simulate import SH_TABLE1, rotating_scene, table1_scene

SIZE = (640, 480)


def _scene(model, n_frames, rng):
    """Per-frame K obeying ``model`` and rotations about mixed axes."""
    f = 900.0 + 60.0 * np.arange(n_frames)
    if model == "constant":
        Ks = [Intrinsics(950, 930, 325, 236)] * n_frames
    elif model == "shared-pp-known-aspect":
        Ks = [Intrinsics(1.05 * fk, fk, 331, 228) for fk in f]
    elif model == "shared-pp":
        Ks = [Intrinsics(fk * (1 + 0.02 * k), fk, 331, 228) for k, fk in enumerate(f)]
    else:
        Ks = [Intrinsics(fk * (1 + 0.02 * k), fk, 318 + 3 * k, 242 - 2 * k) for k, fk in enumerate(f)]
    R = [np.eye(3)] + [
        rotation_from_pan_tilt_roll(*rng.uniform(-12, 12, 2), rng.uniform(-3, 3)) for _ in Ks[1:]
    ]
    return Ks, np.array(R)


def _homographies(Ks, R):
    return [Ks[k].K @ R[k] @ Ks[0].K_inv for k in range(1, len(Ks))]


def _assert_same(res, Ks, R, tol_px):
    for est, true in zip(res.intrinsics, Ks, strict=True):
        assert np.allclose(est.params[:4], true.params[:4], atol=tol_px), (est, true)
    assert np.allclose(res.rotations, R, atol=1e-6)


@pytest.mark.parametrize(
    "model,n_h", [("shared-pp-known-aspect", 1), ("shared-pp", 2), ("varying", 4), ("constant", 2)]
)
@pytest.mark.parametrize("search", ["lm", "area"])
@pytest.mark.parametrize("refine", ["none", "transfer"])
def test_noise_free_exact_recovery(model, n_h, search, refine, rng):
    Ks, R = _scene(model, n_h + 1, rng)
    res = calibrate(
        _homographies(Ks, R), model=model, image_size=SIZE, aspect=1.05, search=search, refine=refine
    )
    _assert_same(res, Ks, R, 1e-4)
    assert res.model == model
    if refine == "none":  # no covariance: nothing to judge the determinacy by
        assert res.verdict is Verdict.GOOD and res.determinacy == {} and res.warnings == ()
    else:
        # Judged for 1 px of transfer error: +-12 degrees determine the focal lengths to a few percent (WEAK by
        # the policy; per-frame principal points of "varying" worse still), exact here all the same.
        assert set(res.determinacy) == set(res.parameter_names) and res.stddev == {}
        weak = [n for n, lv in res.determinacy.items() if lv >= Determinacy.WEAK]
        assert res.verdict is (Verdict.WEAK if weak else Verdict.GOOD)
        assert {p for w in res.warnings for p in w.parameters} == set(weak)
        assert {w.code for w in res.warnings} <= {Reason.WEAK_PARAMETER, Reason.UNDETERMINED_PARAMETER}
    assert len(res.intrinsics) == n_h + 1 and res.rotations.shape == (n_h + 1, 3, 3)
    assert np.allclose(res.rotations @ np.swapaxes(res.rotations, 1, 2), np.eye(3), atol=1e-9)
    if refine == "none" and search == "lm":
        assert res.error < 1e-12


@pytest.mark.parametrize("angles", [(0, 10, 0), (10, 0, 0)])
def test_known_aspect_single_axis_uses_the_valid_equation(angles):
    """Section 4: about the x (tilt) or y (pan) axis only, eq. (9) keeps its one valid row and still calibrates."""
    K0, K1 = Intrinsics(1000, 1000, 330, 230), Intrinsics(1100, 1100, 330, 230)
    H = K1.K @ rotation_from_pan_tilt_roll(*angles) @ K0.K_inv
    res = calibrate([H], model="shared-pp-known-aspect", image_size=SIZE, refine="none")
    assert [round(k.fx, 6) for k in res.intrinsics] == [1000.0, 1100.0]
    assert np.allclose(pan_tilt_roll(res.rotations[1]), angles, atol=1e-6)


def test_noise_free_ml_from_matches(rng):
    Ks, R = _scene("varying", 5, rng)
    scene = rotating_scene(rng, intrinsics=Ks, rotations=R, n_points=40)
    pairs = [scene.matches(0, k) for k in range(1, 5)]
    res = calibrate(scene.homographies(), model="varying", image_size=SIZE, matches=pairs)
    assert res.refinement == "ml" and res.rms < 1e-6
    _assert_same(res, Ks, R, 1e-4)


def _table1_runs(n_runs, noise, rng, kw):
    est = []
    for _ in range(n_runs):
        s = table1_scene(rng, noise=noise)
        x0, x1 = s.matches(0, 1)
        H, _ = cv2.findHomography(x0, x1, 0)
        r = calibrate([H], model="shared-pp-known-aspect", image_size=SIZE, **kw(x0, x1))
        est.append(
            [
                r.intrinsics[0].fx,
                r.intrinsics[1].fx,
                r.intrinsics[0].cx,
                r.intrinsics[0].cy,
                *pan_tilt_roll(r.rotations[1]),
            ]
        )
    return np.array(est), r


def test_table1_noisy_accuracy_ml_beats_paper():
    """Table 1 at 0.5 px: the ML refinement's spread is below the paper's (15.0, 16.9, 9.0, 9.5 px) and its
    predicted standard deviations agree with the observed spread."""
    est, last = _table1_runs(25, 0.5, np.random.default_rng(3), lambda a, b: {"matches": [(a, b)]})
    t = SH_TABLE1["truth"]
    truth = np.array([t["f0"], t["f1"], t["u"], t["v"], t["ry"], t["rx"], t["rz"]])
    rms = np.sqrt(np.mean((est - truth) ** 2, axis=0))
    paper = SH_TABLE1[0.5]["std"]
    assert rms[0] < paper["f0"] and rms[1] < paper["f1"] and rms[2] < paper["u"] and rms[3] < paper["v"]
    assert np.all(rms[4:6] < [paper["ry"], paper["rx"]])
    assert last.refinement == "ml" and 0.4 < last.rms < 0.6  # the noise level, recovered
    sd = last.stddev
    assert 0.6 < sd["f[0]"] / rms[0] < 1.6 and 0.6 < sd["cx"] / rms[2] < 1.6


def test_table1_from_homography_alone_beats_paper():
    est, _ = _table1_runs(25, 0.5, np.random.default_rng(4), lambda a, b: {})
    rms = np.sqrt(np.mean((est[:, :4] - [1000, 1100, 330, 230]) ** 2, axis=0))
    assert np.all(rms < [15.0, 16.9, 9.0, 9.5])


def test_weighted_fit_with_twoview_covariances(rng):
    from selfcal.twoview import homography

    Ks, R = _scene("shared-pp", 3, rng)
    scene = rotating_scene(rng, intrinsics=Ks, rotations=R, n_points=100, noise=0.5)
    fits = [homography(*scene.matches(0, k), robust=False, classify=False) for k in (1, 2)]
    res = calibrate(
        [f.H for f in fits], model="shared-pp", image_size=SIZE, covariances=[f.covariance for f in fits]
    )
    assert res.refinement == "weighted" and res.covariance.shape == (8, 8)
    for est, true in zip(res.intrinsics, Ks, strict=True):
        assert abs(est.fy - true.fy) < 0.05 * true.fy
    assert abs(res.intrinsics[0].cx - 331) < 25


def test_constant_matches_opencv_calibrate_rotating_camera(rng):
    """Noise-free, Hartley's linear solve is exact; OpenCV's calibrateRotatingCamera (centred coordinates, as a
    user gives them) agrees on the focal lengths to 0.1% but not on the principal point."""
    Ks, R = _scene("constant", 3, rng)
    Hs = _homographies(Ks, R)
    ours = calibrate(Hs, model="constant", image_size=SIZE, refine="none").intrinsics[0]
    C = np.array([[1, 0, -SIZE[0] / 2], [0, 1, -SIZE[1] / 2], [0, 0, 1.0]])
    ok, Kcv = cv2.detail.calibrateRotatingCamera([C @ H @ np.linalg.inv(C) for H in Hs])
    assert ok
    Kcv = np.linalg.inv(C) @ Kcv / Kcv[2, 2]
    assert np.allclose(ours.params[:4], Ks[0].params[:4], atol=1e-6)
    assert np.allclose([Kcv[0, 0], Kcv[1, 1]], [ours.fx, ours.fy], rtol=1e-3)
    assert np.hypot(*(Kcv[:2, 2] - [ours.cx, ours.cy])) > 1.0  # OpenCV's own error, documented by this test


def test_varying_beats_opencv_median_focal_on_a_zoom():
    """On a zoom the stitcher's one median focal is wrong for most frames; per-frame K is not."""
    from selfcal.simulate import zoom_sequence

    seq = zoom_sequence(5, n_frames=6, zoom=1.5, pan_deg=3.0, tilt_deg=3.0, noise=0.3, image_size=SIZE)
    Hs = [cv2.findHomography(*seq.matches(0, k), 0)[0] for k in range(1, 6)]
    res = calibrate(Hs, model="varying", image_size=SIZE)
    true_f = np.array([k.fy for k in seq.intrinsics])
    ours = np.sqrt(np.mean((res.focal_lengths[:, 1] - true_f) ** 2))
    assert ours < 0.03 * true_f.mean()
    assert ours < 0.5 * np.sqrt(np.mean((np.median(true_f) - true_f) ** 2))  # the best one focal can do


def test_degenerate_rotation_about_optical_axis():
    K = Intrinsics(1000, 1000, 320, 240)
    H = K.K @ rotation_from_pan_tilt_roll(0, 0, 15) @ K.K_inv
    with pytest.raises(DegenerateError, match="optical axis") as exc:
        calibrate([H], model="shared-pp-known-aspect", image_size=SIZE)
    assert exc.value.code is Reason.OPTICAL_AXIS_ROTATION and exc.value.parameters == ("f[0]", "f[1]")


@pytest.mark.parametrize("axis,param", [("x", "alpha"), ("y", "beta")])
@pytest.mark.parametrize("model,n_h", [("shared-pp", 2), ("varying", 4)])
def test_degenerate_single_axis_names_the_parameter(axis, param, model, n_h):
    Ks = [Intrinsics(1000 + 50 * k, 1000 + 50 * k, 320, 240) for k in range(n_h + 1)]
    ang = [(0.0, 5.0 * (k + 1)) if axis == "x" else (5.0 * (k + 1), 0.0) for k in range(n_h)]
    R = [np.eye(3)] + [rotation_from_pan_tilt_roll(*a) for a in ang]
    with pytest.raises(DegenerateError, match=param) as exc:
        calibrate(_homographies(Ks, R), model=model, image_size=SIZE)
    name = "fx" if param == "alpha" else "fy"
    assert exc.value.code is Reason.OPTICAL_AXIS_ROTATION
    assert exc.value.parameters == tuple(f"{name}[{k}]" for k in range(n_h + 1))


def test_degenerate_constant_one_axis():
    K = Intrinsics(1000, 1000, 320, 240)
    R = [np.eye(3), rotation_from_pan_tilt_roll(5, 5), rotation_from_pan_tilt_roll(10, 10)]
    R[2] = R[1] @ R[1]  # the same axis twice
    with pytest.raises(DegenerateError, match="one axis") as exc:
        calibrate(_homographies([K] * 3, R), model="constant", image_size=SIZE)
    assert exc.value.code is Reason.CRITICAL_MOTION


@pytest.mark.parametrize("model,need", [("varying", 4), ("shared-pp", 2), ("constant", 2)])
def test_too_few_homographies(model, need, rng):
    Ks, R = _scene(model, need, rng)
    with pytest.raises(InputError, match=f"needs at least {need} homographies"):
        calibrate(_homographies(Ks, R), model=model, image_size=SIZE)


def test_bad_input(rng):
    Ks, R = _scene("shared-pp", 3, rng)
    Hs = _homographies(Ks, R)
    with pytest.raises(InputError, match="model"):
        calibrate(Hs, model="zoom", image_size=SIZE)
    with pytest.raises(InputError, match="search"):
        calibrate(Hs, model="shared-pp", image_size=SIZE, search="grid")
    with pytest.raises(InputError, match="NaN"):
        calibrate([Hs[0], np.full((3, 3), np.nan)], model="shared-pp", image_size=SIZE)
    with pytest.raises(InputError, match="singular"):
        calibrate([Hs[0], np.ones((3, 3))], model="shared-pp", image_size=SIZE)
    with pytest.raises(InputError, match="shape"):
        calibrate([np.eye(2)], model="shared-pp-known-aspect", image_size=SIZE)
    with pytest.raises(InputError, match="image_size"):
        calibrate(Hs, model="shared-pp", image_size=(0, 480))
    with pytest.raises(InputError, match="one .x0, xk. pair per homography"):
        calibrate(Hs, model="shared-pp", image_size=SIZE, matches=[(np.zeros((5, 2)), np.zeros((5, 2)))])
    with pytest.raises(InputError, match="aspect"):
        calibrate(Hs, model="shared-pp-known-aspect", image_size=SIZE, aspect=-1.0)
    with pytest.raises(InputError, match="covariances"):
        calibrate(Hs, model="shared-pp", image_size=SIZE, refine="weighted")


def test_oxford_boat_zoom_ratio_and_degeneracy(shared_data):
    """Real homographies of a zoom with mostly in-plane rotation: the zoom ratio is right, the absolute focal
    is flagged, and the per-frame-principal-point model reports the optical-axis degeneracy."""
    d = shared_data / "oxford-boat"
    Hs = [np.loadtxt(d / f"H1to{k}p") for k in range(2, 7)]
    res = calibrate(Hs, model="shared-pp-known-aspect", image_size=(850, 680))
    ratio = res.focal_lengths[1:, 1] / res.focal_lengths[0, 1]
    affine_scale = np.array([np.sqrt(abs(np.linalg.det(H[:2, :2] / H[2, 2]))) for H in Hs])
    assert np.allclose(ratio, affine_scale, rtol=0.05)
    assert res.verdict is not Verdict.GOOD and res.warnings and res.warnings[0].code is not Reason.OTHER
    # the per-frame principal points go outside the image: not a camera, and the focal undetermined, both said
    varying = calibrate(Hs, model="varying", image_size=(850, 680))
    assert varying.verdict is Verdict.IMPLAUSIBLE
    codes = {n.code for n in varying.warnings}
    assert {Reason.IMPLAUSIBLE, Reason.UNDETERMINED_PARAMETER} <= codes


def test_result_helpers(rng):
    Ks, R = _scene("shared-pp", 3, rng)
    Hs = _homographies(Ks, R)
    res = calibrate(Hs, model="shared-pp", image_size=SIZE, refine="none")
    for Hm, H in zip(res.homographies(), Hs, strict=True):
        Hn = H / np.linalg.norm(H)
        assert np.allclose(Hm * np.sign(Hm.ravel() @ Hn.ravel()), Hn, atol=1e-9)
    assert res.stddev == {} and res.determinacy == {} and res.focal_lengths.shape == (3, 2)
    assert res.parameter_names[:2] == ("cx", "cy") and len(res.parameter_names) == 8


@pytest.mark.parametrize(
    "model,n_h", [("shared-pp-known-aspect", 1), ("shared-pp", 2), ("varying", 4), ("constant", 2)]
)
def test_noise_free_ml_every_model(model, n_h, rng):
    """The maximum-likelihood refinement keeps the exact solution of every model (scene points shared)."""
    Ks, R = _scene(model, n_h + 1, rng)
    scene = rotating_scene(rng, intrinsics=Ks, rotations=R, n_points=30)
    pairs = [scene.matches(0, k) for k in range(1, n_h + 1)]
    res = calibrate(_homographies(Ks, R), model=model, image_size=SIZE, aspect=1.05, matches=pairs)
    assert res.refinement == "ml" and res.converged and res.rms < 1e-6
    _assert_same(res, Ks, R, 1e-4)


@pytest.mark.parametrize(
    "n_k,variation", [(0, "shared"), (2, "shared"), (2, "inverse-focal"), (1, "per-frame")]
)
def test_ml_jacobian_is_the_derivative_of_the_residuals(rng, n_k, variation):
    from scipy.optimize._numdiff import approx_derivative

    from selfcal.rotating.refine import _Lens, _MLProblem, _Model

    n = 3
    p = np.tile([1.5, 1.6, 0.01, -0.02], n + 1) + 0.01 * rng.normal(size=4 * (n + 1))
    w = 0.1 * rng.normal(size=(n, 3))
    u0 = rng.uniform(-0.5, 0.5, (20, 2))
    # frame 0 sees every point, frames 1..n 15 each (rows sorted by frame, as refine.observations gives them)
    point_of = np.concatenate([np.arange(20), *(rng.permutation(20)[:15] for _ in range(n))])
    frame = np.concatenate([np.zeros(20, dtype=int), np.repeat(np.arange(1, n + 1), 15)])
    lens = _Lens(n_k, variation, n + 1)
    l = -0.1 + 0.05 * rng.normal(size=lens.n_l)
    obs = np.concatenate([u0, rng.normal(size=(45, 2))])
    ml = _MLProblem(_Model("varying", n + 1, 1.0), lens, p.size, w.size, 20, point_of, frame, obs)
    x = np.concatenate([p, l, w.ravel(), u0.ravel() + 0.01])
    J = ml.jacobian(x).toarray()
    assert np.allclose(J, approx_derivative(ml.residuals, x, method="3-point"), atol=1e-7)


def test_ml_on_a_noisy_zoom_beats_the_homographies_alone():
    """Six frames of a zoom, a few hundred noisy matches each: the ML refinement converges and improves the
    focal lengths over the homography-only fit (speed is measured in benchmarks/rotating.py)."""
    from selfcal.simulate import zoom_sequence

    z = zoom_sequence(3, n_frames=6, n_points=60, noise=0.5, pp_drift=0.0)
    pairs, Hs = [], []
    for k in range(1, 6):
        ok = np.isfinite(z.observations[0, :, 0]) & np.isfinite(z.observations[k, :, 0])
        pairs.append((z.observations[0, ok], z.observations[k, ok]))
        Hs.append(cv2.findHomography(*pairs[-1], 0)[0])
    f = np.array([k.fy for k in z.intrinsics])
    errs = {}
    for kw in ({}, {"matches": pairs}):
        r = calibrate(Hs, model="shared-pp", image_size=z.image_size, **kw)
        errs[r.refinement] = np.sqrt(np.mean((r.focal_lengths[:, 1] / f - 1) ** 2))
    assert r.converged and abs(r.rms - 0.5) < 0.05
    assert errs["ml"] < 0.5 * errs["transfer"]


def test_too_few_homographies_known_aspect():
    with pytest.raises(InputError, match="needs at least 1 homography .2 frames., got 0"):
        calibrate(np.zeros((0, 3, 3)), model="shared-pp-known-aspect", image_size=SIZE)


def test_verdict_follows_the_policy_on_the_ml_covariance():
    """ML on the Table 1 scene: its standard deviations are judged by selfcal.determinacy. At 0.2 px the
    focal lengths are known to about 0.4 % (GOOD); 5 degrees of rotation at 1 px leave them over 1 % (WEAK),
    and the warning names them."""
    rng = np.random.default_rng(8)
    for noise, angles, expected in ((0.2, (10.0, 10.0), Verdict.GOOD), (1.0, (3.0, 3.0), Verdict.WEAK)):
        K0, K1 = Intrinsics(1000, 1000, 330, 230), Intrinsics(1100, 1100, 330, 230)
        R = [np.eye(3), rotation_from_pan_tilt_roll(*angles)]
        s = rotating_scene(rng, intrinsics=[K0, K1], rotations=R, n_points=100, noise=noise)
        x0, x1 = s.matches(0, 1)
        res = calibrate(
            [cv2.findHomography(x0, x1, 0)[0]],
            model="shared-pp-known-aspect",
            image_size=SIZE,
            matches=[(x0, x1)],
        )
        assert res.verdict is expected, (noise, res.stddev)
        rel = res.stddev["f[0]"] / res.intrinsics[0].fy
        assert (rel < 0.01) == (expected is Verdict.GOOD)
        if expected is Verdict.WEAK:
            assert "f[0]" in {p for w in res.warnings for p in w.parameters}


def test_implausible_and_inconsistent_verdicts_carry_notes(rng):
    """Homographies of a rotating camera whose principal point the model cannot place inside the image
    (IMPLAUSIBLE), and a refinement whose RMS exceeds max_rms (INCONSISTENT): each with its Note."""
    Ks, R = _scene("varying", 5, rng)
    Hs = _homographies(Ks, R)
    res = calibrate(Hs, model="shared-pp", image_size=SIZE, max_rms=1e-9)
    assert res.verdict is Verdict.INCONSISTENT and res.warnings[0].code is Reason.INCONSISTENT
    Kfar = [Intrinsics(1000, 1000, 900, 240)] * 3
    Rr = [np.eye(3), rotation_from_pan_tilt_roll(8, 5), rotation_from_pan_tilt_roll(-6, 9)]
    far = calibrate(_homographies(Kfar, Rr), model="constant", image_size=SIZE, refine="none")
    assert far.verdict is Verdict.IMPLAUSIBLE and far.warnings[0].code is Reason.IMPLAUSIBLE
    assert abs(far.intrinsics[0].cx - 900) < 1e-6  # the estimate is exact: only its plausibility is refused
