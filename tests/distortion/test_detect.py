"""Tests of line images found in images (``selfcal.distortion.lines_from_images``) and plumbline on them."""

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from selfcal.distortion import RadialModel, edge_chains, lines_from_images, plumbline
from selfcal.distortion.detect import _chain_rms, render_grid
from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason
from selfcal.records import Verdict
from selfcal.simulate import radial_camera

SIZE = (256, 256)
FISHEYE = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "fisheye-kalibr"


@pytest.fixture(scope="module")
def scene():
    """A grid on a plane seen by a wide equisolid lens, the camera's whole image rendered at 256x256."""
    cam = radial_camera("equisolid-wide")
    img = render_grid(cam, SIZE, tilt=(0.15, -0.1), spacing=0.5)
    s = SIZE[0] / cam.image_size[0]
    radii = np.arange(0.0, np.floor(cam.max_radius * s))
    truth = RadialModel.discrete((np.asarray(cam.centre) + 0.5) * s - 0.5, s * cam.f(radii / s))
    return img, truth, lines_from_images(img, max_lines=20)


def test_chains_are_line_images_of_the_true_lens(scene):
    img, truth, lines = scene
    assert len(lines) >= 12
    assert all(c.dtype == np.float64 and c.ndim == 2 and c.shape[1] == 2 for c in lines)
    rms = _chain_rms(truth, lines)  # Sampson distances (px) to their curves under the true lens
    # sub-pixel edges on the true curves (measured: median 0.09 px; one chain of 20 at 1.3 px)
    assert np.median(rms) < 0.15 and np.mean(rms < 0.5) >= 0.9
    # they are curves, not segments: the lens bends the longest of them by pixels
    bends = [np.abs((c - c.mean(0)) @ np.linalg.svd(c - c.mean(0))[2][-1]).max() for c in lines]
    assert max(bends) > 1.5


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured: the centre 25 px off, stated ±12 / ±8 px (WEAK; the curvature alone said ±2.7 px): the "
    "longest chain, the rendered plane's far edge, is no line image (1.3 px from its curve under the true lens) "
    "but fits a wrong one within 1 px; the f shape 39 % off at the largest radius",
)
def test_plumbline_on_found_lines_recovers_the_lens(scene):
    img, truth, lines = scene
    m = plumbline(lines, model="even", image_size=SIZE)
    assert np.hypot(*(m.centre - truth.centre)) < 15
    r = np.linspace(0, m.max_radius, 100)
    fm, ft = m.f(r), truth.f(r)
    k = fm @ ft / (fm @ fm)
    assert np.abs(k * fm - ft).max() / ft[0] < 0.05


def test_smoothed_noise_has_no_straight_lines():
    rng = np.random.default_rng(3)
    clouds = cv2.GaussianBlur(rng.uniform(0, 255, (240, 320)).astype(np.float32), (0, 0), 5)
    with pytest.raises(DegenerateError, match="no straight lines") as e:
        lines_from_images([clouds, clouds[::-1].copy()])
    assert e.value.code is Reason.NO_STRAIGHT_LINES
    flat = np.full((120, 160), 77, np.uint8)
    with pytest.raises(DegenerateError) as e:
        lines_from_images(flat)
    assert e.value.code is Reason.NO_STRAIGHT_LINES


def test_a_rectangle_gives_its_four_sides():
    img = np.full((120, 160), 60, np.uint8)
    img[30:90, 40:120] = 200
    chains = edge_chains(img)
    assert len(chains) == 4
    for c in chains:  # each side at its sub-pixel edge: x = 39.5 / 119.5 or y = 29.5 / 89.5
        spread = np.ptp(c, axis=0)
        along = int(np.argmin(spread))
        assert spread[along] < 0.3
        assert min(abs(c[:, along].mean() - v) for v in (39.5, 119.5, 29.5, 89.5)) < 0.3


@pytest.mark.parametrize(
    "bad, words",
    [
        ([], "no images"),
        (np.zeros((5, 5), np.uint8), "too small"),
        (np.zeros((40, 40, 2), np.uint8), "shape"),
        (np.zeros((40, 40), np.int32), "dtype"),
        (np.full((40, 40), np.nan), "NaN"),
        ("image.png", "numpy array"),
        ([np.zeros((40, 40), np.uint8), np.zeros((40, 50), np.uint8)], "one size"),
    ],
)
def test_bad_input(bad, words):
    with pytest.raises(InputError, match=words):
        lines_from_images(bad)


@pytest.mark.skipif(
    not FISHEYE.is_dir(), reason="../shared/data/fisheye-kalibr is absent (a user's checkout)"
)
def test_real_fisheye_centre_is_within_its_stated_uncertainty():
    """``OcamCalib/image.jpg`` alone (a 190-degree lens, its image circle inside the frame): before, the chains
    chosen under a wrong lens put the centre 75 px off OcamCalib's at a stated ±3.5 px."""
    text = (FISHEYE / "OcamCalib" / "OcamCalib.yml").read_text()
    # the file's cx, cy are already column, row (OpenCV order): the rim of the image circle, fitted to the
    # dark surround, is centred at about (357, 251)
    ref = np.array([float(re.search(rf"^\s*{k}:\s*(\S+)", text, re.M).group(1)) for k in ("cx", "cy")])
    img = cv2.imread(str(FISHEYE / "OcamCalib" / "image.jpg"), cv2.IMREAD_GRAYSCALE)
    m = plumbline(lines_from_images(img), model="even", image_size=(752, 480))
    z = (m.centre - ref) / np.array([m.stddev["cx"], m.stddev["cy"]])
    # measured: 25 px off (x 25.0, y -0.4) at ±41 / ±52 px (the jackknife over the lines; the curvature alone
    # said ±4.8 px); the centre weakly determined, and said so
    assert np.hypot(*(m.centre - ref)) < 40 and np.all(np.abs(z) < 2)
    assert m.verdict is Verdict.WEAK and any(n.code is Reason.WEAK_PARAMETER for n in m.warnings)
