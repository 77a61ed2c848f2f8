"""A rotating camera that zooms 2x through a lens whose barrel fades along the zoom, made from a real photo by exact
homographies (``selfcal.simulate.photo_zoom_sequence``), through the whole pipeline ``selfcal.calibrate`` (issue
15). The frames' truth is checked cheaply on a synthetic photo; the pipeline runs are slow (about 30 s of CPU
each, plus 20 s to build the frames) and skip where ``../shared/data`` is absent."""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest

import selfcal
from selfcal.errors import DegenerateError
from selfcal.lens import distort_pixels, undistort_pixels
from selfcal.reasons import Reason
from selfcal.simulate import photo_zoom_sequence


def test_frames_follow_the_stated_homographies_and_lens():
    """A bright dot of the photo lands where the lens and ``K_k R_k K_ref^-1`` put it: placed in the photo to
    fall on a corner of the wide frame, where the barrel moves it by 1.5 px (measured: within 0.004 px)."""
    kw = dict(n_frames=3, f_start=300, image_size=(160, 120), sweep_deg=6, tilt_deg=2, k1=-0.4, k1_tele=-0.1)
    s = photo_zoom_sequence(np.zeros((480, 640), np.float32), 0, **kw)
    K, R, c, target = s.intrinsics[0], s.rotations[0], s.coefficients[0], np.array([[135.0, 20.0]])
    ray = R.T @ np.r_[K.normalize(undistort_pixels(target, K, c))[0], 1.0]
    dot = s.photo_intrinsics.project(ray[None])[0]
    pinhole = K.project((R @ ray)[None])[0]
    assert np.linalg.norm(pinhole - target[0]) > 1.0  # the lens matters there
    yy, xx = np.mgrid[:480, :640]
    photo = np.exp(-((xx - dot[0]) ** 2 + (yy - dot[1]) ** 2) / (2 * 2.0**2)).astype(np.float32)
    s = photo_zoom_sequence(photo, 0, **kw)
    checked = 0
    for img, K, R, c in zip(s.images, s.intrinsics, s.rotations, s.coefficients, strict=True):
        x = K.K @ R @ ray
        want = distort_pixels((x[:2] / x[2])[None], K, c)[0]
        if not (np.all(want >= 6) and np.all(want <= np.array(s.image_size) - 7)):
            continue  # the dot is off this frame (or on its edge)
        checked += 1
        w = np.clip(img, 0, None) * (img > 0.2 * img.max())
        got = np.array([(w * np.arange(160)).sum(), (w * np.arange(120)[:, None]).sum()]) / w.sum()
        assert np.linalg.norm(got - want) < 0.2, f"dot at {got}, the truth says {want}"
    assert checked >= 1


@functools.cache
def _sequences(photo_path):
    photo = cv2.imread(str(photo_path))
    if photo is None:
        pytest.fail(f"{photo_path} is missing: the data set is incomplete")
    lensed = photo_zoom_sequence(photo, 0)
    return lensed, photo_zoom_sequence(photo, 0, k1=0.0, k1_tele=0.0, photo_focal=lensed.photo_intrinsics.fx)


@pytest.fixture
def photo_zoom(shared_data):
    """8 frames of 1024x768 from strecha-entry-P10's 0000.jpg: focal 1400 -> 2800, a 35-degree pan, k1 -0.12 ->
    -0.02; and the same frames without the lens (built once, about 40 s)."""
    return _sequences(shared_data / "strecha-entry-P10" / "images" / "0000.jpg")


def _errors(res, seq):
    focal = np.array([k.fy / t.fy - 1 for k, t in zip(res.frames, seq.intrinsics, strict=True)])
    w = seq.image_size[0]
    pp = np.array(
        [np.hypot(k.cx - t.cx, k.cy - t.cy) / w for k, t in zip(res.frames, seq.intrinsics, strict=True)]
    )
    return np.abs(focal), pp


@pytest.mark.slow
def test_zoom_lens_from_a_real_photo(photo_zoom):
    """The per-frame focal and lens (measured: focal 0.035 % median, 0.045 % worst; principal point 0.10 % of
    the width; k1 within 0.0011 of each frame's; the issue's goal 0.5 % / 1 % / 1 %)."""
    seq = photo_zoom[0]
    r = selfcal.calibrate(list(seq.images), progress=False, seed=0)
    assert r.method == "rotating" and len(r.frames) == seq.n_frames
    focal, pp = _errors(r, seq)
    assert np.median(focal) < 0.0015 and focal.max() < 0.002, f"focal errors {100 * focal} %"
    assert pp.max() < 0.003, f"principal point errors {100 * pp} % of the width"
    assert r.lens.model != "PINHOLE"
    k1 = np.array([L.params[0] for L in r.frame_lenses])
    assert np.abs(k1 - seq.coefficients[:, 0]).max() < 0.005, f"k1 {k1} vs {seq.coefficients[:, 0]}"


@pytest.mark.slow
def test_zoom_lens_without_a_lens_model_is_refused(photo_zoom):
    """``distortion="none"`` on the lensed frames: refused, naming the lens (measured: k1 -0.085 asked for)."""
    with pytest.raises(DegenerateError) as err:
        selfcal.calibrate(list(photo_zoom[0].images), progress=False, seed=0, distortion="none")
    assert err.value.code is Reason.LENS_DISTORTION


@pytest.mark.slow
def test_zoom_from_a_real_photo_without_a_lens(photo_zoom):
    """The same frames without the lens: a pinhole chosen (measured: focal 0.18 % median and worst, principal
    point 0.12 % of the width)."""
    seq = photo_zoom[1]
    r = selfcal.calibrate(list(seq.images), progress=False, seed=0)
    assert r.method == "rotating" and len(r.frames) == seq.n_frames
    focal, pp = _errors(r, seq)
    assert focal.max() < 0.004, f"focal errors {100 * focal} %"
    assert pp.max() < 0.004, f"principal point errors {100 * pp} % of the width"
    assert r.lens.model == "PINHOLE"
