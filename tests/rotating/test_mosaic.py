"""selfcal.rotating.mosaic: frames rendered from one panorama are put back where they came from."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal import InputError, Intrinsics
from selfcal.rotating import mosaic, rotation_from_pan_tilt_roll


def _frames(rng):
    tex = cv2.GaussianBlur(rng.uniform(0, 255, (700, 1400)).astype(np.uint8), (0, 0), 2.0)
    Kt = Intrinsics(600, 600, 699.5, 349.5)
    Ks = [Intrinsics(420 + 40 * i, 420 + 40 * i, 159.5, 119.5) for i in range(3)]
    R = np.array([rotation_from_pan_tilt_roll(12.0 * i, 2.0 * i, 0.0) for i in range(3)])
    frames = [
        cv2.warpPerspective(
            tex, Kt.K @ Rk.T @ K.K_inv, (320, 240), flags=cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR
        )
        for K, Rk in zip(Ks, R, strict=True)
    ]
    return frames, Ks, R


@pytest.mark.parametrize("projection", ["planar", "cylindrical"])
def test_overlaps_agree_with_the_true_calibration(projection, rng):
    frames, Ks, R = _frames(rng)
    pano, cover, stack = mosaic(frames, Ks, R, projection=projection, layers=True)
    assert pano.dtype == np.uint8 and cover.max() >= 2 and stack.shape == (3, *pano.shape)
    assert pano.shape[1] > 1.3 * 320  # 24 degrees of pan widen the canvas
    both = np.isfinite(stack[0]) & np.isfinite(stack[1])
    assert both.sum() > 5000
    good = np.abs(stack[0] - stack[1])[both].mean()
    # A focal 5% off for frame 1 misplaces it: the overlap no longer agrees.
    wrong = list(Ks)
    wrong[1] = Intrinsics(1.05 * Ks[1].fx, 1.05 * Ks[1].fy, Ks[1].cx, Ks[1].cy)
    _, _, bad_stack = mosaic(frames, wrong, R, projection=projection, layers=True)
    both_b = np.isfinite(bad_stack[0]) & np.isfinite(bad_stack[1])
    bad = np.abs(bad_stack[0] - bad_stack[1])[both_b].mean()
    assert good < 4.0 and bad > 2.5 * good


def test_bad_input():
    frames = [np.zeros((10, 10), np.uint8)] * 2
    K = Intrinsics(10, 10, 4.5, 4.5)
    with pytest.raises(InputError, match="projection"):
        mosaic(frames, [K, K], np.array([np.eye(3)] * 2), projection="spherical")
    with pytest.raises(InputError, match="as many"):
        mosaic(frames, [K], np.array([np.eye(3)] * 2))
    with pytest.raises(InputError, match="NaN"):
        mosaic(frames, [K, K], np.full((2, 3, 3), np.nan))
