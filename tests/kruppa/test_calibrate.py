"""``calibrate``: every method end to end, the degenerate cases with their reasons, bad input."""

import dataclasses

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.determinacy import Determinacy
from selfcal.errors import DegenerateError, InputError
from selfcal.kruppa import KruppaResult, calibrate, check_determined
from selfcal.kruppa.fundamentals import SAME_TOL
from selfcal.linalg import rotation_from_rotvec
from selfcal.reasons import Reason
from selfcal.records import Verdict
from selfcal.simulate import fundamental_from_motion, lf_intrinsics, two_view


@pytest.mark.parametrize("seed", range(3))
def test_auto_recovers_random_intrinsics_exactly(seed, random_camera, random_fundamentals):
    rng = np.random.default_rng(100 + seed)
    cam = random_camera(rng)
    res = calibrate(random_fundamentals(rng, cam, 4), image_size=(512, 512))
    assert isinstance(res, KruppaResult) and res.method == "continuation+optimize"
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7, atol=1e-6)
    assert res.residual < 1e-9 and len(res.candidates) > 0 and res.displacements == (0, 1, 2, 3)
    assert set(res.stddev) == {"alpha_u", "alpha_v", "u0", "v0", "theta"}


@pytest.mark.parametrize("method", ["continuation", "optimize", "kalman"])
def test_every_method_on_exact_data(method, random_fundamentals):
    cam = lf_intrinsics()
    Fs = random_fundamentals(np.random.default_rng(8), cam, 5)
    init = Intrinsics(700, 900, 240, 250) if method != "continuation" else None
    res = calibrate(Fs, method=method, image_size=(512, 512), init=init)
    rtol = (
        5e-3 if method == "kalman" else 1e-7
    )  # the filter assumes noisy F (std 1e-3): it converges gradually
    np.testing.assert_allclose(res.intrinsics.params[:4], cam.params[:4], rtol=rtol)
    assert res.method == method


def test_kalman_without_init_starts_from_three_displacements(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(8), lf_intrinsics(), 5)
    res = calibrate(Fs, method="kalman", image_size=(512, 512))
    assert res.method == "optimize(3)+kalman"
    np.testing.assert_allclose(res.intrinsics.params[:4], lf_intrinsics().params[:4], rtol=1e-6)
    assert res.parameter_names == ("alpha_u", "alpha_v", "u0", "v0")


def test_auto_with_fixed_principal_point(random_fundamentals):
    cam = lf_intrinsics()
    res = calibrate(random_fundamentals(np.random.default_rng(1), cam, 2), principal_point=(cam.cx, cam.cy))
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7)
    assert res.method == "optimize" and res.parameter_names == ("alpha_u", "alpha_v")


def test_fewer_displacements_than_the_model_needs(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(1), lf_intrinsics(), 2)
    with pytest.raises(DegenerateError, match="needs at least 3") as e:
        calibrate(Fs)
    assert e.value.code is Reason.TOO_FEW
    with pytest.raises(DegenerateError, match="needs at least 2") as e:
        calibrate(Fs[:1], zero_skew=True)
    assert e.value.code is Reason.TOO_FEW


def test_pure_translation(random_fundamentals):
    cam = lf_intrinsics()
    Fs = random_fundamentals(np.random.default_rng(1), cam, 3)
    Fs[1] = fundamental_from_motion(cam, cam, np.eye(3), np.array([0.3, -1.0, 0.4]))
    with pytest.raises(DegenerateError, match="displacement 1 is a pure translation") as e:
        calibrate(Fs)
    assert e.value.code is Reason.PURE_TRANSLATION


def test_pure_rotation(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(1), lf_intrinsics(), 3)
    Fs.append(two_view(np.random.default_rng(0), motion="rotation").F)  # the simulator's F of a rotation
    with pytest.raises(DegenerateError, match="displacement 3 is a pure rotation") as e:
        calibrate(Fs)
    assert e.value.code is Reason.DEGENERATE_GEOMETRY


def test_the_same_displacement_twice(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(1), lf_intrinsics(), 3)
    Fs.append(-2.5 * Fs[0])
    with pytest.raises(DegenerateError, match="displacements 0 and 3 are the same") as e:
        calibrate(Fs)
    assert e.value.code is Reason.REPEATED_DISPLACEMENT


def test_rotations_about_one_axis_leave_a_parameter_undetermined(rng):
    cam = lf_intrinsics()
    Fs = [
        fundamental_from_motion(cam, cam, rotation_from_rotvec([np.deg2rad(a), 0, 0]), rng.normal(size=3))
        for a in (15, 25, 35, 45)
    ]
    with pytest.raises(DegenerateError, match="undetermined: alpha_u") as e:
        calibrate(Fs, method="optimize", image_size=(512, 512), init=cam)
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and e.value.parameters[0] == "alpha_u"


@pytest.mark.parametrize(
    "Fs, match",
    [
        ([np.eye(3)[:2]] * 3, "shape"),
        ([np.full((3, 3), np.nan)] * 3, "NaN"),
        ([np.diag([1.0, 2.0, 3.0])] * 3, "not of rank 2"),
        ([np.outer([1.0, 2, 3], [1.0, 0, 2])] * 3, "rank 1"),
        (5, "sequence"),
    ],
)
def test_bad_fundamental_matrices(Fs, match):
    with pytest.raises(InputError, match=match):
        calibrate(Fs)


def test_bad_options(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(1), lf_intrinsics(), 3)
    with pytest.raises(InputError, match="method must be one of"):
        calibrate(Fs, method="bundle")
    with pytest.raises(InputError, match="init must be an Intrinsics"):
        calibrate(Fs, init=(800, 800, 256, 256))
    with pytest.raises(InputError, match="principal_point is supported"):
        calibrate(Fs, method="continuation", principal_point=(256, 256))


def _estimated(sample):
    """F and its covariance estimated from the sample's noisy matches (as a user would have them)."""
    from selfcal.twoview import fundamental

    r = fundamental(sample.x1, sample.x2, robust=False)
    return r.F, r.covariance


def _noisy_general(seed, n=3):
    rng = np.random.default_rng(seed)
    return [_estimated(two_view(rng, n_points=150, noise=0.5)) for _ in range(n)]


def test_noisy_pure_translation_is_recognised_from_its_covariance():
    est = _noisy_general(2)
    T = two_view(np.random.default_rng(3), n_points=150, noise=0.5, motion="translation")
    F_t, C_t = _estimated(T)
    assert np.linalg.norm(F_t + F_t.T) > 1e-3  # far above the exact tolerance: only the chi-square test tells
    Fs, Cs = [F for F, _ in est] + [F_t], [C for _, C in est] + [C_t]
    with pytest.raises(
        DegenerateError, match="displacement 3 is a pure translation .*within its covariance"
    ) as e:
        calibrate(Fs, covariances=Cs, image_size=(512, 512))
    assert e.value.code is Reason.PURE_TRANSLATION
    res = calibrate(
        Fs[:3], covariances=Cs[:3], image_size=(512, 512), method="optimize"
    )  # they pass the test
    assert abs(res.intrinsics.fx / lf_intrinsics().fx - 1) < 0.05


def test_noisy_repeated_displacement_is_recognised_from_the_covariances():
    est = _noisy_general(4)
    first = two_view(np.random.default_rng(4), n_points=150, noise=0.5)
    again = two_view(np.random.default_rng(40), n_points=150, noise=0.5, R=first.R, t=first.t)
    (F0, C0), (F1, C1) = _estimated(first), _estimated(again)
    assert np.linalg.norm(F0 - F1) > 100 * SAME_TOL  # the exact test alone would not fire
    Fs, Cs = [F0, est[1][0], F1, est[2][0]], [C0, est[1][1], C1, est[2][1]]
    with pytest.raises(
        DegenerateError, match="displacements 0 and 2 are the same .*within their covariances"
    ) as e:
        calibrate(Fs, covariances=Cs, image_size=(512, 512))
    assert e.value.code is Reason.REPEATED_DISPLACEMENT


def test_noisy_rotations_about_one_axis_are_undetermined_not_garbage():
    """With noise no singular value vanishes; the parameters' spread says what the constraints leave open."""
    rng = np.random.default_rng(0)
    Fs, Cs = [], []
    for _ in range(4):
        R = rotation_from_rotvec([0, rng.uniform(0.2, 0.5), 0])
        t = rng.normal(size=3)
        F, C = _estimated(two_view(rng, n_points=200, noise=0.5, R=R, t=t))
        Fs.append(F)
        Cs.append(C)
    with pytest.raises(
        DegenerateError, match=r"do not determine .*alpha_v \(±.* px on .*\): .*unconstrained"
    ) as e:
        calibrate(Fs, image_size=(512, 512), zero_skew=True)
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and "alpha_v" in e.value.parameters
    with pytest.raises(DegenerateError, match=r"determine .*alpha_v") as e:
        calibrate(Fs, image_size=(512, 512), covariances=Cs, method="optimize")
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and "alpha_v" in e.value.parameters


def test_check_determined():
    """Only UNCONSTRAINED refuses (beyond the image's side, or 0.5 rad); the levels come from the policy."""
    size = (512, 512)
    levels = check_determined(
        np.diag([225.0, 100.0, 1e-4]), ("alpha_u", "u0", "theta"), size, values={"alpha_u": 640.0}
    )
    assert levels == {
        "alpha_u": Determinacy.WEAK,  # 15 px on 640: 2.3 %, over the 2 % bound of a focal length
        "u0": Determinacy.DETERMINED,  # 10 px on 512: 1.95 %, under the 2 % bound of a length
        "theta": Determinacy.DETERMINED,  # 0.01 rad
    }
    assert check_determined(None, ("alpha_u",), size) == {}
    with pytest.raises(DegenerateError, match=r"determine u0 \(±600 px.*\), theta \(±0.6 rad") as e:
        check_determined(np.diag([100.0, 600.0**2, 0.36]), ("alpha_u", "u0", "theta"), size)
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and e.value.parameters == ("u0", "theta")
    with pytest.raises(DegenerateError, match="alpha_u") as e:
        check_determined(np.diag([np.nan, 1.0]), ("alpha_u", "alpha_v"), size)
    assert e.value.parameters == ("alpha_u",)
    # Just under the image's side: undetermined, not refused (a start that a later stage refines).
    assert check_determined(np.diag([500.0**2]), ("u0",), size) == {"u0": Determinacy.UNDETERMINED}


def test_the_inverse_displacement_is_the_same_displacement(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(1), lf_intrinsics(), 3)
    Fs.append(-3.0 * Fs[1].T)  # the camera moved back: F^T, the same Kruppa equations
    with pytest.raises(
        DegenerateError, match=r"displacements 1 and 3 are the same \(one is the inverse"
    ) as e:
        calibrate(Fs)
    assert e.value.code is Reason.REPEATED_DISPLACEMENT
    # Noisy: the same motion seen again with the images swapped.
    est = _noisy_general(5)
    first = two_view(np.random.default_rng(5), n_points=150, noise=0.5)
    back = two_view(np.random.default_rng(50), n_points=150, noise=0.5, R=first.R, t=first.t)
    (F0, C0), (Fb, Cb) = _estimated(first), _estimated(dataclasses.replace(back, x1=back.x2, x2=back.x1))
    Fs, Cs = [F0, est[1][0], est[2][0], Fb], [C0, est[1][1], est[2][1], Cb]
    with pytest.raises(
        DegenerateError, match=r"displacements 0 and 3 are the same \(one is the inverse.*covariances"
    ) as e:
        calibrate(Fs, covariances=Cs, image_size=(512, 512))
    assert e.value.code is Reason.REPEATED_DISPLACEMENT


def test_distinct_displacements_drops_repeats_and_inverses():
    import numpy as np

    from selfcal.kruppa import distinct_displacements
    from selfcal.simulate import displacements

    Fs = [s.F for s in displacements(np.random.default_rng(7), 3)]
    assert distinct_displacements([Fs[0], Fs[1], -2.0 * Fs[0], Fs[1].T, Fs[2]]) == [0, 1, 4]
    assert distinct_displacements(Fs) == [0, 1, 2]


def test_the_result_core():
    """stddev a dict ({} without covariance), no pixel rms, per-displacement residuals, levels, verdict, notes."""
    from selfcal.simulate import displacements

    Fs = [s.F for s in displacements(np.random.default_rng(1), 4)]
    minimal = calibrate(Fs[:2], zero_skew=True, image_size=(512, 512))  # as many equations as unknowns
    assert minimal.covariance is None and minimal.stddev == {} and minimal.determinacy == {}
    assert minimal.rms is None and minimal.verdict is Verdict.GOOD and minimal.warnings == ()
    assert minimal.residuals.shape == (2,) and minimal.residuals.max() < 1e-12
    est = _noisy_general(2, n=4)
    res = calibrate([F for F, _ in est], covariances=[C for _, C in est], image_size=(512, 512))
    assert set(res.stddev) == set(res.determinacy) == set(res.parameter_names)
    assert res.residuals.shape == (4,) and 1e-5 < res.residuals.max() < 0.1
    assert res.residual == pytest.approx(np.sqrt(np.sum(res.residuals**2) / 12))
    # 0.5 px on four 150-point pairs: the focal lengths to ~1.5 %, under the policy's 2 % (determined).
    rel = {n: res.stddev[n] / getattr(res.intrinsics, f) for n, f in (("alpha_u", "fx"), ("alpha_v", "fy"))}
    assert all(0.005 < r < 0.02 for r in rel.values()), rel
    assert res.determinacy["alpha_u"] is res.determinacy["alpha_v"] is Determinacy.DETERMINED
    assert res.verdict is Verdict.GOOD and res.warnings == ()
    # at 2 px the same pairs leave them weak, and say so
    rng = np.random.default_rng(2)
    noisy = [_estimated(two_view(rng, n_points=150, noise=2.0)) for _ in range(4)]
    res = calibrate([F for F, _ in noisy], covariances=[C for _, C in noisy], image_size=(512, 512))
    weak = tuple(n for n, lv in res.determinacy.items() if lv >= Determinacy.WEAK)
    assert "alpha_v" in weak and res.verdict is Verdict.WEAK
    note = next(n for n in res.warnings if n.code is Reason.WEAK_PARAMETER)
    assert note.parameters == weak and "alpha_v" in note and "poorly (±" in note


def test_auto_falls_back_to_the_default_guess_on_the_code_not_the_words(monkeypatch, random_fundamentals):
    import importlib

    module = importlib.import_module("selfcal.kruppa.calibrate")  # the package attribute is the function

    Fs = random_fundamentals(np.random.default_rng(8), lf_intrinsics(), 4)

    def no_root(*args, **kwargs):
        raise DegenerateError("none of the roots is admissible", code=Reason.NO_ADMISSIBLE_ROOT)

    monkeypatch.setattr(module, "solve_continuation", no_root)
    res = calibrate(Fs, image_size=(512, 512))
    assert res.method.startswith("default-guess+optimize")
    np.testing.assert_allclose(res.intrinsics.params, lf_intrinsics().params, rtol=1e-7, atol=1e-6)
    assert res.warnings[0].code is Reason.FALLBACK and "default guess" in res.warnings[0]

    def words_only(*args, **kwargs):
        raise DegenerateError("no admissible root (but another reason)", code=Reason.DEGENERATE_GEOMETRY)

    monkeypatch.setattr(module, "solve_continuation", words_only)
    with pytest.raises(DegenerateError) as e:
        calibrate(Fs, image_size=(512, 512))
    assert e.value.code is Reason.DEGENERATE_GEOMETRY
