import cv2
import numpy as np
import pytest

from selfcal.camera import Intrinsics
from selfcal.errors import DegenerateError, InputError
from selfcal.linalg import rotation_from_rotvec, rotvec_from_rotation
from selfcal.motion import factor, refine_epipolar, refine_motion, refine_motion_and_scales
from selfcal.reasons import Reason
from selfcal.simulate import two_view


def _angle(R1, R2):
    return np.degrees(np.linalg.norm(rotvec_from_rotation(R1 @ R2.T)))


def _t_angle(t, t_true):
    return np.degrees(np.arccos(np.clip(t @ t_true / np.linalg.norm(t_true), -1, 1)))


@pytest.mark.parametrize("criterion", ["min-dist", "min-lin"])
def test_exact_recovery_from_perturbed_start(criterion):
    s = two_view(4, n_points=50)
    R0 = rotation_from_rotvec([0.05, -0.03, 0.02]) @ s.R
    t0 = s.t / np.linalg.norm(s.t) + np.array([0.1, -0.1, 0.05])
    m = refine_motion(s.x1, s.x2, s.K, R0, t0, criterion=criterion)
    assert _angle(m.R, s.R) < 1e-6 and _t_angle(m.t, s.t) < 1e-5
    assert m.method == criterion and m.n_front == 50


def test_translation_with_zero_t3_is_regular():
    # The paper's t1/t3, t2/t3 is singular here; the tangent-plane parameterisation is not.
    R = rotation_from_rotvec([0.0, 0.3, 0.0])
    s = two_view(5, n_points=60, noise=0.3, R=R, t=np.array([1.0, 0.0, 0.0]))
    m = refine_motion(s.x1, s.x2, s.K, np.eye(3), np.array([0.9, 0.1, 0.1]))
    assert _angle(m.R, s.R) < 0.5 and _t_angle(m.t, s.t) < 2.0
    assert np.all(np.isfinite(m.covariance))


def test_min_dist_at_least_as_precise_as_factor_with_noise():
    # Paper, section 4.2: with exact intrinsics MIN-DIST is the most precise, close to FACTOR.
    ef, ed = [], []
    for seed in range(12):
        s = two_view(seed, n_points=60, noise=1.0)
        F, _ = cv2.findFundamentalMat(s.x1, s.x2, cv2.FM_8POINT)
        m0 = factor(F, s.K, s.x1, s.x2)
        m1 = refine_motion(s.x1, s.x2, s.K, m0.R, m0.t)
        ef.append(_t_angle(m0.t, s.t))
        ed.append(_t_angle(m1.t, s.t))
    assert np.mean(ed) <= 1.05 * np.mean(ef)
    assert np.median(ed) < 3.0


def test_covariance_matches_scatter():
    s0 = two_view(0, n_points=80)
    rv = []
    sds = []
    for seed in range(30):
        rng = np.random.default_rng(seed)
        x1 = s0.x1_true + rng.normal(scale=0.5, size=s0.x1.shape)
        x2 = s0.x2_true + rng.normal(scale=0.5, size=s0.x2.shape)
        m = refine_motion(x1, x2, s0.K, s0.R, s0.t)
        rv.append(rotvec_from_rotation(m.R))
        sds.append(np.sqrt(np.diag(m.covariance))[:3])
    ratio = np.std(rv, axis=0) / np.mean(sds, axis=0)
    assert np.all((ratio > 0.5) & (ratio < 2.0))


def test_joint_scales_exact_and_noisy():
    s = two_view(3, n_points=100)
    K0 = Intrinsics(0.9 * s.K.fx, 1.1 * s.K.fy, s.K.cx, s.K.cy)
    m0 = factor(s.F, K0, s.x1, s.x2)
    fit = refine_motion_and_scales(s.x1, s.x2, K0, m0.R, m0.t)
    assert fit.parameter_names == ("fx", "fy") and set(fit.stddev) == {"fx", "fy"}
    assert abs(fit.intrinsics.fx / s.K.fx - 1) < 1e-6 and abs(fit.intrinsics.fy / s.K.fy - 1) < 1e-6
    assert fit.intrinsics.cx == s.K.cx
    sn = two_view(3, n_points=200, noise=0.5)
    F, _ = cv2.findFundamentalMat(sn.x1, sn.x2, cv2.FM_8POINT)
    m0 = factor(F, K0, sn.x1, sn.x2)
    fit = refine_motion_and_scales(sn.x1, sn.x2, K0, m0.R, m0.t)
    err = abs(fit.intrinsics.fx - s.K.fx)
    assert err < 5 * fit.stddev["fx"] + 1.0 and err / s.K.fx < 0.15


def test_pure_translation_leaves_scales_undetermined():
    s = two_view(1, n_points=60, motion="translation")
    m0 = factor(np.cross(np.eye(3), s.K.K @ s.t), s.K, s.x1, s.x2)  # F = [K t]_x up to scale
    with pytest.raises(DegenerateError, match="do not determine") as e:
        refine_motion_and_scales(s.x1, s.x2, s.K, m0.R, m0.t)
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and set(e.value.parameters) <= {"fx", "fy"}
    assert e.value.parameters


def test_bad_input():
    s = two_view(0, n_points=10)
    with pytest.raises(InputError, match="criterion"):
        refine_motion(s.x1, s.x2, s.K, s.R, s.t, criterion="l1")
    with pytest.raises(InputError, match="at least 6"):
        refine_motion(s.x1[:4], s.x2[:4], s.K, s.R, s.t)
    with pytest.raises(InputError, match="non-zero"):
        refine_motion(s.x1, s.x2, s.K, s.R, np.zeros(3))
    with pytest.raises(InputError, match="free"):
        refine_epipolar([(s.x1, s.x2)], s.K, [(s.R, s.t)], free=("f",))
    with pytest.raises(InputError, match="one motion per"):
        refine_epipolar([(s.x1, s.x2)], s.K, [])
    with pytest.raises(InputError, match="Intrinsics"):
        refine_motion(s.x1, s.x2, s.K.K, s.R, s.t)
