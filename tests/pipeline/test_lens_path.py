"""End to end through a real lens model: a rendered moving camera behind the webcam's lens (OpenCV k1 -0.266,
k2 -0.039, k3 0.238, the coefficients of ../shared/data/opencv-chessboard), calibrated by ``selfcal.calibrate``
(the session fixture ``real_lens`` of tests/conftest.py). Before the lens entered the bundle adjustment this
scene came out 22 % wrong at a stated 2.5 px."""

import cv2
import numpy as np

from selfcal.lens import undistort_pixels
from selfcal.reasons import Reason


def test_the_lens_and_the_focal_are_recovered(real_lens):
    r, K = real_lens.result, real_lens.sequence.K
    assert r.method == "moving" and r.lens.model == "RADIAL3"  # the rendered lens has k1, k2 and k3
    np.testing.assert_allclose(r.lens.params, (-0.266, -0.039, 0.238), atol=0.01)
    # measured: fx = fy = 640.52 (+0.08 %), stated sigma 0.38 px (z 1.4); COLMAP on the same images 0.2-0.45 %
    assert r.intrinsics.fx == r.intrinsics.fy  # square pixels chosen, as rendered
    err = r.intrinsics.fx - K.fx
    assert abs(err) < 0.003 * K.fx and 0 < r.stddev["fx"] < 0.005 * K.fx and abs(err) < 3 * r.stddev["fx"]
    assert abs(r.intrinsics.cx - K.cx) < 0.01 * 800 and abs(r.intrinsics.cy - K.cy) < 0.01 * 800
    assert any("chosen by BIC" in why for why in r.reasons)
    assert not any(w.code is Reason.LENS_DISTORTION for w in r.warnings)


def test_the_distortion_field_matches_the_true_lens(real_lens):
    """The displacement selfcal's lens predicts over the image, against the rendered lens's (k1, k2, k3)."""
    r, K = real_lens.result, real_lens.sequence.K
    u, v = np.meshgrid(np.linspace(0, 799, 17), np.linspace(0, 599, 13))
    grid = np.column_stack([u.ravel(), v.ravel()])
    ideal = cv2.undistortPoints(
        grid.reshape(-1, 1, 2),
        K.K,
        np.array([-0.266, -0.039, 0, 0, 0.238]),
        P=K.K,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12),
    ).reshape(-1, 2)
    ours = undistort_pixels(grid, r.intrinsics.K, r.lens.params)
    # measured: 0.07 px median, 0.28 px at the corners (issue 11's goal: 0.3 px over the image); with k1, k2
    # only the ladder stopped at 1.8 px median, 19 px at the corners
    d = np.linalg.norm(ours - ideal, axis=1)
    assert np.median(d) < 0.2 and d.max() < 0.5, (np.median(d), d.max())
