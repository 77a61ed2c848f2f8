import cv2
import numpy as np
import pytest

from selfcal.errors import DegenerateError, InputError
from selfcal.linalg import rotvec_from_rotation, skew_matrix
from selfcal.motion import decompose_essential, essential_from_fundamental, factor
from selfcal.reasons import Reason
from selfcal.simulate import two_view


def _angle(R1, R2):
    return np.degrees(np.linalg.norm(rotvec_from_rotation(R1 @ R2.T)))


@pytest.mark.parametrize("seed", range(5))
def test_exact_motion_from_true_F(seed):
    s = two_view(seed, n_points=40)
    m = factor(s.F, s.K, s.x1, s.x2)
    assert _angle(m.R, s.R) < 1e-7
    assert np.allclose(m.t, s.t / np.linalg.norm(s.t), atol=1e-9)
    assert m.n_front == 40 and m.rms < 1e-8


def test_four_decompositions_all_factor_E():
    s = two_view(1)
    E = essential_from_fundamental(s.F, s.K)
    sols = decompose_essential(E)
    assert len(sols) == 4
    for R, t in sols:
        assert np.isclose(np.linalg.det(R), 1.0) and np.isclose(np.linalg.norm(t), 1.0)
        E2 = skew_matrix(t) @ R
        assert min(np.linalg.norm(E2 / np.linalg.norm(E2) - s_ * E) for s_ in (1, -1)) < 1e-9


def test_matches_opencv_recover_pose():
    s = two_view(2, n_points=60, noise=0.5)
    F, _ = cv2.findFundamentalMat(s.x1, s.x2, cv2.FM_8POINT)
    m = factor(F, s.K, s.x1, s.x2)
    E = essential_from_fundamental(F, s.K)
    _, R, t, _ = cv2.recoverPose(E, s.x1, s.x2, s.K.K)
    assert _angle(m.R, R) < 1e-6
    assert np.allclose(m.t, t.ravel(), atol=1e-6)


def test_noisy_accuracy():
    errs = []
    for seed in range(10):
        s = two_view(seed, n_points=100, noise=0.5)
        F, _ = cv2.findFundamentalMat(s.x1, s.x2, cv2.FM_8POINT)
        m = factor(F, s.K, s.x1, s.x2)
        errs.append(_angle(m.R, s.R))
    assert np.median(errs) < 0.5  # degrees


def test_rank_one_E_is_degenerate():
    with pytest.raises(DegenerateError, match="rank < 2") as e:
        decompose_essential(np.diag([1.0, 0.0, 0.0]))
    assert e.value.code is Reason.DEGENERATE_GEOMETRY


def test_cheirality_failure_is_degenerate():
    s = two_view(3, n_points=40)
    # Half of the points behind both cameras: no decomposition puts a majority in front.
    X = np.vstack([s.X[:20], -s.X[20:]])
    Xc2 = X @ s.R.T + s.t
    assert np.all(Xc2[20:, 2] < 0)
    x1, x2 = s.K.project(X), s.K.project(Xc2)
    with pytest.raises(DegenerateError, match="cheirality") as e:
        factor(s.F, s.K, x1, x2)
    assert e.value.code is Reason.INCONSISTENT


def test_bad_input():
    s = two_view(0, n_points=10)
    with pytest.raises(InputError, match="shape"):
        factor(np.eye(2), s.K, s.x1, s.x2)
    with pytest.raises(InputError, match="same number"):
        factor(s.F, s.K, s.x1, s.x2[:5])
    with pytest.raises(InputError, match="zero matrix"):
        essential_from_fundamental(np.zeros((3, 3)), s.K)
    with pytest.raises(InputError, match="NaN"):
        factor(np.full((3, 3), np.nan), s.K, s.x1, s.x2)
