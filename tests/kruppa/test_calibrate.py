"""``calibrate``: every method end to end, the degenerate cases with their reasons, bad input."""

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.errors import DegenerateError, InputError
from selfcal.kruppa import KruppaResult, calibrate
from selfcal.linalg import rotation_from_rotvec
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
    with pytest.raises(DegenerateError, match="needs at least 3"):
        calibrate(Fs)
    with pytest.raises(DegenerateError, match="needs at least 2"):
        calibrate(Fs[:1], zero_skew=True)


def test_pure_translation(random_fundamentals):
    cam = lf_intrinsics()
    Fs = random_fundamentals(np.random.default_rng(1), cam, 3)
    Fs[1] = fundamental_from_motion(cam, cam, np.eye(3), np.array([0.3, -1.0, 0.4]))
    with pytest.raises(DegenerateError, match="displacement 1 is a pure translation"):
        calibrate(Fs)


def test_pure_rotation(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(1), lf_intrinsics(), 3)
    Fs.append(two_view(np.random.default_rng(0), motion="rotation").F)  # the simulator's F of a rotation
    with pytest.raises(DegenerateError, match="displacement 3 is a pure rotation"):
        calibrate(Fs)


def test_the_same_displacement_twice(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(1), lf_intrinsics(), 3)
    Fs.append(-2.5 * Fs[0])
    with pytest.raises(DegenerateError, match="displacements 0 and 3 are the same"):
        calibrate(Fs)


def test_rotations_about_one_axis_leave_a_parameter_undetermined(rng):
    cam = lf_intrinsics()
    Fs = [
        fundamental_from_motion(cam, cam, rotation_from_rotvec([np.deg2rad(a), 0, 0]), rng.normal(size=3))
        for a in (15, 25, 35, 45)
    ]
    with pytest.raises(DegenerateError, match="undetermined: alpha_u"):
        calibrate(Fs, method="optimize", image_size=(512, 512), init=cam)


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
