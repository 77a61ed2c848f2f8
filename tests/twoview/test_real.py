"""Real images (``../shared/data``): the Oxford boat pair against its ground-truth homography and a
Middlebury temple pair against the F of its reference cameras. Skipped where the data are absent."""

from __future__ import annotations

import cv2
import numpy as np

from selfcal.simulate import fundamental_from_motion
from selfcal.twoview import Configuration, fundamental, homography, symmetric_epipolar_rms, transfer_errors


def _sift_matches(a, b):
    sift = cv2.SIFT_create(4000)
    k1, d1 = sift.detectAndCompute(a, None)
    k2, d2 = sift.detectAndCompute(b, None)
    pairs = cv2.BFMatcher().knnMatch(d1, d2, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < 0.8 * p[1].distance]
    x1 = np.float64([k1[m.queryIdx].pt for m in good])
    x2 = np.float64([k2[m.trainIdx].pt for m in good])
    return x1, x2


def test_oxford_boat_homography_against_ground_truth(shared_data):
    d = shared_data / "oxford-boat"
    a, b = cv2.imread(str(d / "img1.pgm"), 0), cv2.imread(str(d / "img2.pgm"), 0)
    H_gt = np.loadtxt(d / "H1to2p")
    x1, x2 = _sift_matches(a, b)
    r = homography(x1, x2, threshold=1.0, rng=0)
    # Ground-truth transfer of a grid over image 1.
    g = np.stack(np.meshgrid(np.linspace(0, 849, 15), np.linspace(0, 679, 12)), -1).reshape(-1, 2)
    y = np.c_[g, np.ones(len(g))] @ H_gt.T
    y = y[:, :2] / y[:, 2:]
    err = float(np.sqrt(np.mean(transfer_errors(r.H, g, y) ** 2)))
    H_cv, _ = cv2.findHomography(x1, x2, cv2.USAC_MAGSAC, 1.0, maxIters=10000, confidence=0.999)
    err_cv = float(np.sqrt(np.mean(transfer_errors(H_cv, g, y) ** 2)))
    assert err < 0.5 and err < 1.5 * err_cv
    assert r.n_inliers > 0.6 * len(x1) and r.rms < 1.0
    # A zooming, rotating camera on a far scene: one homography explains the matches.
    assert r.configuration in (Configuration.PLANAR, Configuration.PANORAMIC)


def test_middlebury_temple_fundamental_against_reference_cameras(shared_data):
    d = shared_data / "middlebury-temple-ring"
    rows = [line.split() for line in (d / "templeSR_par.txt").read_text().splitlines()[1:] if line.strip()]

    def camera(i):
        v = np.array(rows[i][1:], dtype=float)
        return v[:9].reshape(3, 3), v[9:18].reshape(3, 3), v[18:21]

    (K1, R1, t1), (K2, R2, t2) = camera(0), camera(1)
    R = R2 @ R1.T
    F_ref = fundamental_from_motion(K1, K2, R, t2 - R @ t1)
    x1, x2 = _sift_matches(cv2.imread(str(d / rows[0][0]), 0), cv2.imread(str(d / rows[1][0]), 0))
    r = fundamental(x1, x2, threshold=1.0, rng=0)
    assert r.configuration is Configuration.GENERAL and r.n_inliers >= 60
    # Our inliers satisfy the reference epipolar geometry to sub-pixel accuracy ...
    assert symmetric_epipolar_rms(F_ref, x1[r.inliers], x2[r.inliers]) < 1.0
    # ... and our F's epipoles point the same way as the reference ones (the baseline direction).
    e_ref = np.linalg.svd(F_ref)[2][-1]
    e = np.linalg.svd(r.F)[2][-1]
    assert abs(float(e @ e_ref)) > 0.95
