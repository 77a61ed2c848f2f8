"""The pipeline's distortion-only answers: one image calibrated by the straight lines in it, and
``mode="distortion"`` answering only a determined lens (else a refusal naming why)."""

import cv2
import numpy as np
import pytest

from selfcal import calibrate
from selfcal.distortion.detect import render_grid
from selfcal.errors import DegenerateError
from selfcal.reasons import Reason
from selfcal.simulate import radial_camera


@pytest.fixture(scope="module")
def grid_image(tmp_path_factory):
    """One image of a grid through a wide equisolid lens (the camera's whole image at 256x256), as a file."""
    path = tmp_path_factory.mktemp("one") / "grid.png"
    cv2.imwrite(
        str(path), render_grid(radial_camera("equisolid-wide"), (256, 256), tilt=(0.15, -0.1), spacing=0.5)
    )
    return path


def test_single_image_answers_its_lens_with_the_given_focal(grid_image):
    r = calibrate(str(grid_image), focal_guess=140.0, progress=False)
    assert r.method == "distortion" and r.distortion is not None
    assert r.intrinsics.fx == r.intrinsics.fy == 140.0
    # the centre, through the policy (under 10 % of the image; the jackknife over the lines: 11 / 5 px)
    assert set(r.stddev) == {"cx", "cy"} and max(r.stddev.values()) < 0.1 * 256
    assert np.allclose((r.intrinsics.cx, r.intrinsics.cy), r.distortion.centre)
    assert r.rms is not None and r.rms < 1.0
    # the focal is said to be the guess, not measured
    note = next(w for w in r.warnings if w.code is Reason.UNDETERMINED_PARAMETER)
    assert note.parameters == ("fx", "fy") and "focal guess" in note
    assert any("single image" in why for why in r.reasons)


@pytest.mark.slow  # 8-11 s
def test_single_image_without_focal_is_refused_naming_the_focal(grid_image):
    with pytest.raises(DegenerateError, match="do not determine fx, fy: the lens is determined") as exc:
        calibrate(str(grid_image), progress=False)
    assert exc.value.code is Reason.UNDETERMINED_PARAMETER and exc.value.parameters == ("fx", "fy")


def test_single_image_without_straight_lines_is_refused(tmp_path):
    rng = np.random.default_rng(1)
    clouds = cv2.GaussianBlur(rng.uniform(0, 255, (240, 320)).astype(np.float32), (0, 0), 5)
    path = tmp_path / "clouds.png"
    cv2.imwrite(str(path), clouds.astype(np.uint8))
    with pytest.raises(DegenerateError, match="no straight lines") as exc:
        calibrate(str(path), focal_guess=300.0, progress=False)
    assert exc.value.code is Reason.NO_STRAIGHT_LINES


def test_single_image_with_a_pinhole_only_has_nothing_to_calibrate(grid_image):
    with pytest.raises(DegenerateError, match="nothing to calibrate") as exc:
        calibrate(str(grid_image), distortion="none", progress=False)
    assert exc.value.code is Reason.TOO_FEW
