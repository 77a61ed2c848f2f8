"""EXIF focal lengths (selfcal.pipeline.exif): read from rendered images that carry written EXIF (Pillow), as a
prior (``use_exif``) and as the cross-check of a real calibration, right and wrong; and ``../shared/data``'s real
images, none of which carries an EXIF focal length."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

import selfcal
from selfcal.pipeline.exif import (
    DIAGONAL_35MM,
    EXIF_TOLERANCE,
    SIGMAS,
    exif_cross_check,
    exif_prior,
    read_exif,
    source_exif,
)
from selfcal.pipeline.inputs import resolve_inputs
from selfcal.pipeline.options import CalibrateOptions
from selfcal.reasons import Reason

EXIF_IFD, FOCAL, FOCAL_35, X_RES, UNIT, PIXEL_X = 0x8769, 0x920A, 0xA405, 0xA20E, 0xA210, 0xA002


def _save(folder, images, tags_of):
    """Each image as ``frame<k>.png`` with the EXIF tags ``tags_of(k)``; the folder."""
    folder.mkdir(exist_ok=True)
    for k, img in enumerate(images):
        exif = Image.Exif()
        exif.get_ifd(EXIF_IFD).update(tags_of(k))
        Image.fromarray(np.asarray(img)).save(folder / f"frame{k}.png", exif=exif.tobytes())
    return folder


def _f35(focal_px, size):
    """The 35 mm equivalent a camera would write: rounded to a whole millimetre."""
    return round(focal_px * DIAGONAL_35MM / float(np.hypot(*size)))


def _sensor(focal_px, width):
    """FocalLength 4.0 mm with the focal plane's resolution (pixels per inch) of a camera of ``focal_px``."""
    return {FOCAL: 4.0, X_RES: focal_px / 4.0 * 25.4, UNIT: 2, PIXEL_X: width}


def _named(result, names):
    """The real result with its views named as the files are (the fixture calibrated the arrays)."""
    return dataclasses.replace(
        result, diagnostics=dataclasses.replace(result.diagnostics, names=tuple(names))
    )


def _check(real, folder):
    source = resolve_inputs(str(folder))
    return exif_cross_check(_named(real.result, source.names), exif_prior(CalibrateOptions(), source))


def test_exif_fields_become_pixels(tmp_path):
    p = _save(tmp_path / "a", [np.zeros((480, 640), np.uint8)], lambda k: _sensor(576.0, 640)) / "frame0.png"
    e = read_exif(p)
    assert (
        e.focal_mm == 4.0 and e.sensor_width_mm == pytest.approx(640 / (576 / 4.0)) and e.focal_35mm is None
    )
    assert e.focal_px == pytest.approx(576.0)
    q = _save(tmp_path / "b", [np.zeros((480, 640), np.uint8)], lambda k: {FOCAL_35: 31}) / "frame0.png"
    assert read_exif(q).focal_px == pytest.approx(31 * 800 / DIAGONAL_35MM)  # 573.2 px


@pytest.mark.parametrize("how", ["sensor", "35mm"])
def test_right_exif_agrees_with_the_real_calibration(real_moving, tmp_path, how):
    truth = real_moving.sequence.K.fx
    size = real_moving.result.image_size
    tags = _sensor(truth, size[0]) if how == "sensor" else {FOCAL_35: _f35(truth, size)}
    r = _check(real_moving, _save(tmp_path, real_moving.images, lambda k: tags))
    assert not [w for w in r.warnings if w.code is Reason.EXIF_MISMATCH]
    assert any("agrees with the EXIF of 5 images" in s for s in r.reasons)


def test_wrong_exif_is_named_with_both_focal_lengths(real_moving, tmp_path):
    r = _check(real_moving, _save(tmp_path, real_moving.images, lambda k: {FOCAL_35: 50}))
    (note,) = [w for w in r.warnings if w.code is Reason.EXIF_MISMATCH]
    exif_px = 50 * 800 / DIAGONAL_35MM  # 924.5 px against about 576
    assert f"fx {r.intrinsics.fx:.1f}" in note and f"{exif_px:.1f} px" in note and "5 of 5 images" in note
    assert note.parameters == ("fx",)


def test_the_tolerance_is_three_sigma_plus_five_percent(real_moving, tmp_path):
    fx, sd = real_moving.result.intrinsics.fx, real_moving.result.stddev["fx"]
    assert (SIGMAS, EXIF_TOLERANCE) == (3.0, 0.05)
    # an EXIF focal just inside and just outside fx -+ (3 sigma + 5 % of it)
    inside, outside = fx / (1 + EXIF_TOLERANCE) + 2 * sd, fx / (1 + EXIF_TOLERANCE) - 3 * sd - 1.0
    for focal, bad in ((inside, False), (outside, True)):
        folder = _save(tmp_path / f"{focal:.0f}", real_moving.images, lambda k, f=focal: _sensor(f, 640))
        r = _check(real_moving, folder)
        assert any(w.code is Reason.EXIF_MISMATCH for w in r.warnings) is bad, focal


def test_a_zoom_is_checked_frame_by_frame(real_rotating, tmp_path):
    truth = [k.fx for k in real_rotating.sequence.intrinsics]
    size = real_rotating.result.image_size
    right = _check(
        real_rotating, _save(tmp_path / "r", real_rotating.images, lambda k: _sensor(truth[k], size[0]))
    )
    assert any("agrees with the EXIF of 6 images" in s for s in right.reasons)
    # frame 3's EXIF claims frame 0's focal length
    wrong = _check(
        real_rotating,
        _save(tmp_path / "w", real_rotating.images, lambda k: _sensor(truth[0 if k == 3 else k], 640)),
    )
    (note,) = [w for w in wrong.warnings if w.code is Reason.EXIF_MISMATCH]
    assert "frame3.png" in note and "1 of 6 images" in note


def test_use_exif_is_the_focal_guess(real_moving, tmp_path):
    folder = _save(tmp_path, real_moving.images, lambda k: {FOCAL_35: 31})
    source = resolve_inputs(str(folder))
    assert len(source_exif(source)) == 5
    p = exif_prior(CalibrateOptions.from_flat(use_exif=True), source)
    assert p.options.priors.focal_guess == pytest.approx(31 * 800 / DIAGONAL_35MM)
    assert "from EXIF" in p.reasons[0] and not p.warnings
    # a focal guess given wins, and the unused option says so
    q = exif_prior(CalibrateOptions.from_flat(use_exif=True, focal_guess=600.0), source)
    assert q.options.priors.focal_guess == 600.0 and q.warnings[0].code is Reason.UNUSED_OPTION
    # without the option, EXIF is read for the cross-check only
    assert exif_prior(CalibrateOptions(), source).options == CalibrateOptions()


def test_shared_data_images_carry_no_exif_focal(shared_data):
    images = sorted(p for p in shared_data.rglob("*") if p.suffix.lower() in (".jpg", ".png", ".pgm"))
    assert len(images) > 40
    assert [p.name for p in images if read_exif(p) is not None] == []


@pytest.mark.slow
def test_calibrate_with_wrong_exif_as_the_guess_still_answers_and_warns(real_moving, tmp_path):
    """End to end (one real calibration, ~10 s idle): ``use_exif`` with EXIF 60 % off only starts the methods;
    the answer is the images' (as without it) and the cross-check names the disagreement."""
    folder = _save(tmp_path, real_moving.images, lambda k: {FOCAL_35: 50})
    r = selfcal.calibrate(str(folder), progress=False, seed=0, max_features=2000, use_exif=True)
    assert abs(r.intrinsics.fx / real_moving.result.intrinsics.fx - 1) < 0.01
    assert any(f"focal guess {50 * 800 / DIAGONAL_35MM:.1f} px from EXIF" in s for s in r.reasons)
    assert any(w.code is Reason.EXIF_MISMATCH for w in r.warnings)
