import cv2
import numpy as np
import pytest

from selfcal.camera import Intrinsics
from selfcal.errors import InputError
from selfcal.lens import (
    LensModel,
    distort,
    distort_jacobian,
    distort_pixels,
    fisheye_from_radial,
    fisheye_project,
    fisheye_project_jacobian,
    fisheye_rays,
    undistort,
    undistort_pixels,
)

K = Intrinsics(640.0, 650.0, 401.0, 297.0)
WEBCAM = (-0.266, -0.039, 0.238)  # OpenCV's calibration of ../shared/data/opencv-chessboard's camera


def _opencv(k) -> np.ndarray:
    """OpenCV's (k1, k2, p1, p2, k3) of a radial ``k``."""
    k = [*k, 0.0, 0.0, 0.0][:3]
    return np.array([k[0], k[1], 0.0, 0.0, k[2]])


@pytest.mark.parametrize("k", [(), (-0.27,), (-0.27, -0.04), (0.1, 0.02), WEBCAM])
def test_distort_is_opencv(k):
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(-0.6, 0.6, (200, 2)), np.ones(200)])
    d = _opencv(k)
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K.K, d)
    ours = distort_pixels(X[:, :2] @ K.K[:2, :2].T + K.K[:2, 2], K, k)
    np.testing.assert_allclose(ours, ref[:, 0], atol=1e-9)


@pytest.mark.parametrize("k", [(-0.27,), (-0.27, -0.04), (0.1, 0.02), WEBCAM])
def test_undistort_is_opencv(k):
    rng = np.random.default_rng(1)
    pix = rng.uniform([100, 80], [700, 520], (300, 2))  # inside the fold of the strongest lens
    d = _opencv(k)
    ref = cv2.undistortPoints(
        pix[:, None], K.K, d, P=K.K, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    )[:, 0]
    ours = undistort_pixels(pix, K, k)
    np.testing.assert_allclose(ours, ref, atol=1e-4)
    np.testing.assert_allclose(distort_pixels(ours, K, k), pix, atol=1e-8)


def test_jacobian_by_differences():
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.7, 0.7, (50, 2))
    k = np.array([-0.25, 0.07, 0.1])
    Jx, Jk = distort_jacobian(x, k)
    h = 1e-7
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        np.testing.assert_allclose(Jx[:, :, i], (distort(x + e, k) - distort(x - e, k)) / (2 * h), atol=1e-7)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        np.testing.assert_allclose(Jk[:, :, i], (distort(x, k + e) - distort(x, k - e)) / (2 * h), atol=1e-7)
    assert distort_jacobian(x, k[:1])[1].shape == (50, 2, 1)


def test_undistort_beyond_fold_is_nan():
    # x (1 - 0.5 r^2) peaks at r = 0.816 (value 0.544): no preimage beyond
    assert np.isnan(undistort([[0.6, 0.0]], [-0.5])).all()


def test_record():
    lm = LensModel("RADIAL", (-0.2, 0.01), np.diag([1e-4, 4e-4]))
    assert lm.colmap_id == 3 and lm.opencv[:2] == (-0.2, 0.01)
    assert lm.stddev == pytest.approx({"k1": 0.01, "k2": 0.02})
    assert LensModel("RADIAL3", WEBCAM).colmap_id == 6 and LensModel("RADIAL3", WEBCAM).opencv == tuple(
        _opencv(WEBCAM)
    )
    with pytest.raises(ValueError):
        LensModel("RADIAL", (0.1,))
    with pytest.raises(ValueError, match="at most 3"):
        distort([[0.1, 0.2]], [0.1, 0.0, 0.0, 0.1])


def test_bic_choice_takes_the_simplest_model_within_the_margin():
    from selfcal.errors import InputError
    from selfcal.lens import BIC_MARGIN, bic_choice

    n = 1000
    ln = np.log(n)
    # scores relative to the pinhole: k1 gains 1.5 (within the margin of 2: not earned), k1k2 gains 5 over k1
    rss = np.array([100.0, 100.0 - ln - 1.5, 100.0 - 2 * ln - 6.5])
    i, scores = bic_choice(rss, [4, 5, 6], n, 1.0)
    assert i == 2 and np.allclose(scores - scores[0], [0.0, -1.5, -6.5])
    # the richest is within the margin of the lowest only when the margin is wider than its gain over k1
    assert bic_choice(rss[:2], [4, 5], n, 1.0)[0] == 0  # k1's 1.5 is not positive evidence
    assert BIC_MARGIN == 2.0 and bic_choice(rss[:2], [4, 5], n, 1.0, margin=1.0)[0] == 1
    assert bic_choice(rss, [4, 5, 6], n, 1.0, margin=5.5)[0] == 1  # within 5.5 of the lowest: k1 is simpler
    # ties are broken by the rank given (e.g. a lower rung before square pixels), not by position
    assert bic_choice([10.0, 10.0], [4, 4], n, 1.0, rank=[1, 0])[0] == 1
    with pytest.raises(InputError, match="noise_variance and n_residuals must be positive"):
        bic_choice(rss, [4, 5, 6], n, 0.0)


# ------------------------------------------------------------------------------------ the fisheye model
KB = (0.02, -0.01, 0.002, -0.0005)  # the Kannala-Brandt coefficients of benchmarks/lenses.py's lenses


def _wide_rays(n, max_deg, seed):
    """``n`` camera-frame rays (not unit) up to ``max_deg`` off the axis."""
    rng = np.random.default_rng(seed)
    theta = np.deg2rad(rng.uniform(0.0, max_deg, n))
    phi = rng.uniform(0.0, 2 * np.pi, n)
    d = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    return d * rng.uniform(0.5, 5.0, (n, 1))


@pytest.mark.parametrize("k", [(), (0.1,), KB[:2], KB])
def test_fisheye_is_cv2_fisheye(k):
    X = _wide_rays(300, 89.0, 3)
    D = np.array([*k, 0.0, 0.0, 0.0, 0.0][:4])
    ref, _ = cv2.fisheye.projectPoints(X[:, None], np.zeros(3), np.zeros(3), K.K, D)
    ours = fisheye_project(X, k) @ K.K[:2, :2].T + K.K[:2, 2]
    np.testing.assert_allclose(ours, ref[:, 0], atol=1e-6)
    # undistorted: OpenCV's pinhole pixels of the same rays; ours through the LensModel
    lens = LensModel("OPENCV_FISHEYE", D)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    back = cv2.fisheye.undistortPoints(ref, K.K, D, P=K.K, criteria=crit)[:, 0]
    mine = undistort_pixels(ref[:, 0], K, lens)
    inside = np.hypot(*fisheye_project(X, k).T) < np.pi / 2  # where OpenCV does not clamp theta_d to pi / 2
    assert inside.mean() > 0.8
    np.testing.assert_allclose(mine[inside], back[inside], rtol=1e-9, atol=1e-6)
    pin = X[:, :2] / X[:, 2:] @ K.K[:2, :2].T + K.K[:2, 2]
    np.testing.assert_allclose(distort_pixels(pin, K, lens), ref[:, 0], atol=1e-6)


def test_fisheye_past_ninety_degrees_and_back():
    X = _wide_rays(200, 170.0, 4)
    k = (0.05, -0.002)  # increasing up to 270 degrees (KB folds back before 170)
    xd = fisheye_project(X, k)
    assert np.all(np.isfinite(xd))
    rays = fisheye_rays(xd, k)
    np.testing.assert_allclose(rays, X / np.linalg.norm(X, axis=1, keepdims=True), atol=1e-10)
    lens = LensModel("OPENCV_FISHEYE", (*k, 0.0, 0.0))
    back = undistort(xd, lens)
    assert np.all(np.isnan(back[X[:, 2] < 0])) and np.all(np.isfinite(back[X[:, 2] > 1e-9]))
    assert lens.opencv == (*k, 0.0, 0.0) and lens.colmap_id == 5
    # where the polynomial folds back, no ray: NaN
    assert np.isnan(fisheye_rays([[4.0, 0.0]], KB)).all()


def test_fisheye_jacobian_by_differences():
    X = np.vstack([_wide_rays(60, 150.0, 5), [[1e-7, -2e-7, 2.0], [0.0, 0.0, 1.5]]])  # and next to the axis
    J, Jk = fisheye_project_jacobian(X, KB[:3])
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        num = (fisheye_project(X + e, KB[:3]) - fisheye_project(X - e, KB[:3])) / (2 * h)
        np.testing.assert_allclose(J[:, :, i], num, atol=1e-7)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        num = (fisheye_project(X, np.add(KB[:3], e)) - fisheye_project(X, np.subtract(KB[:3], e))) / (2 * h)
        np.testing.assert_allclose(Jk[:, :, i], num, atol=1e-7)


def test_fisheye_from_radial_matches_the_radial_lens():
    k = (-0.3, 0.1)
    c = fisheye_from_radial(k, 0.8)
    r = np.linspace(0.01, 0.8, 50)
    x = np.column_stack([r, 0 * r])
    fish = LensModel("OPENCV_FISHEYE", c)
    assert np.max(np.abs(distort(x, fish) - distort(x, k))) < 1e-3  # 0.6 px at f 640
    with pytest.raises(InputError, match="at most 4"):
        fisheye_project([[0.1, 0.0, 1.0]], [0.1] * 5)
