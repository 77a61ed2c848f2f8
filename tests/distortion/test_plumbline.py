"""Tests of plumbline calibration (eq. 4) with distortion-centre search (eq. 6, grid)."""

import numpy as np
import pytest

from selfcal.determinacy import Determinacy
from selfcal.distortion import plumbline
from selfcal.distortion.refine import sampson_residuals
from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason
from selfcal.records import Verdict
from selfcal.simulate import RadialCamera, radial_camera, random_lines


def _f_error(cam, m, lines):
    """Largest error of f (best scale) over the radii covered by the lines, relative to max |f|."""
    r = np.hypot(*(np.concatenate(lines) - cam.centre).T)
    r = np.linspace(r.min(), r.max(), 200)
    ft, fm = cam.f(r), m.f(r)
    k = (ft @ fm) / (fm @ fm)
    return np.abs(k * fm - ft).max() / np.abs(ft).max()


@pytest.mark.parametrize(
    "name", ["8mm", "3.5mm-fisheye", "kb-fisheye", "hyper-catadioptric", "para-catadioptric"]
)
def test_noise_free_recovery_each_family(name):
    cam = radial_camera(name)
    s = random_lines(cam, 11, 30, rng=11)
    m = plumbline(s.lines, model="polynomial", centre=np.array(cam.centre) + [20.0, -15.0])
    assert np.hypot(*(m.centre - cam.centre)) < 0.05
    assert _f_error(cam, m, s.clean) < 1e-3
    assert m.cost < 1e-6 and len(m.line_residuals) == 11
    assert m.centre_path.shape[1] == 2 and np.allclose(m.centre_path[0], np.array(cam.centre) + [20, -15])
    assert m.cost_history[-1] <= m.cost_history[0]


def test_noise_free_discrete_model_and_principal_circle():
    cam = radial_camera("para-catadioptric")
    s = random_lines(cam, 11, 60, rng=3)
    m = plumbline(s.lines, centre=np.array(cam.centre) + [10.0, 10.0])
    assert m.kind == "discrete"
    assert np.hypot(*(m.centre - cam.centre)) < 1.5
    assert _f_error(cam, m, s.clean) < 0.01
    assert abs(m.principal_circle_radius - cam.principal_circle_radius) < 3.0


def test_fixed_centre_is_exact_and_returned():
    cam = radial_camera("3.5mm-fisheye")
    s = random_lines(cam, 4, 40, rng=2)
    m = plumbline(s.lines, model="polynomial", centre=cam.centre, centre_search="none")
    assert np.allclose(m.centre, cam.centre) and m.source == "fixed centre"
    assert _f_error(cam, m, s.clean) < 1e-3


def test_noisy_quantised_accuracy():
    cam = radial_camera("3.5mm-fisheye")
    s = random_lines(cam, 11, 100, noise=1.0, quantize=True, rng=4)
    m = plumbline(s.lines, image_size=(1000, 1000))
    assert np.hypot(*(m.centre - cam.centre)) < 15.0
    assert _f_error(cam, m, s.clean) < 0.05
    # mean angle residual of the order of the noise over the focal length
    assert np.sqrt(m.cost / 1100) < 3 * 1.0 / cam.focal
    # the image residual is the noise (1 px, plus the quantisation's 0.3 px), the centre's deviation a pixel
    assert 0.9 < m.rms < 1.1 and m.verdict is Verdict.GOOD and m.warnings == ()
    assert set(m.stddev) == {"cx", "cy"} and all(0.5 < v < 2.0 for v in m.stddev.values())
    assert all(v is Determinacy.DETERMINED for v in m.determinacy.values()) and m.covariance.shape == (2, 2)


def test_fixed_centre_has_no_covariance_and_noise_free_rms_is_zero():
    cam = radial_camera("3.5mm-fisheye")
    s = random_lines(cam, 4, 40, rng=2)
    m = plumbline(s.lines, model="polynomial", centre=cam.centre, centre_search="none")
    assert m.covariance is None and m.stddev == {} and m.determinacy == {} and m.parameter_names == ()
    assert m.rms < 1e-3 and m.verdict is Verdict.GOOD


def test_weak_centre_is_a_warning():
    # mild distortion (8 mm lens) and 3 px noise: the centre stands, weakly determined (cx about 23 px, cy 27 px
    # since the search's cost is the Sampson image distance; cy alone before, at 22 px: over 2 % of the image)
    cam = radial_camera("8mm")
    s = random_lines(cam, 11, 100, noise=3.0, rng=4)
    m = plumbline(s.lines, model="polynomial")
    assert m.verdict is Verdict.WEAK and m.determinacy["cy"] is Determinacy.WEAK
    (note,) = m.warnings
    assert note.code is Reason.WEAK_PARAMETER and note.parameters == ("cx", "cy")


def test_grid_search_from_far():
    cam = radial_camera("equisolid-fisheye")
    s = random_lines(cam, 11, 40, rng=5)
    m = plumbline(
        s.lines, model="polynomial", centre=np.array(cam.centre) + [50.0, 40.0], centre_search="grid"
    )
    # the degree-6 polynomial cannot represent the equisolid f exactly: noise-free, the centre is as good as
    # the model (0.04 px linear, 0.07 px after the refinement on the image distance)
    assert np.hypot(*(m.centre - cam.centre)) < 0.1
    assert m.source.startswith("grid")


def test_radial_lines_are_degenerate():
    c = np.array([500.0, 500.0])
    t = np.linspace(20, 400, 30)[:, None]
    lines = [c + t * [np.cos(a), np.sin(a)] for a in (0.1, 0.9, 2.0, 3.0)]
    with pytest.raises(DegenerateError, match="radial") as e:
        plumbline(lines, centre=c, centre_search="none")
    assert e.value.code is Reason.DEGENERATE_GEOMETRY
    # from another start they are straight lines explained by a constant f wherever the centre is
    with pytest.raises(DegenerateError, match="radial") as e:
        plumbline(lines, model="polynomial", centre=c + [30.0, 20.0])
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and e.value.parameters == ("cx", "cy")


def test_straight_lines_leave_centre_undetermined():
    pin = RadialCamera("pinhole", "pinhole", 800.0, (), (500.0, 500.0), np.deg2rad(50))
    s = random_lines(pin, 6, 30, rng=1)
    with pytest.raises(DegenerateError, match="do not determine cx") as e:
        plumbline(s.lines, model="polynomial", image_size=(1000, 1000))
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and e.value.parameters == ("cx", "cy")


def test_bad_input():
    good = [np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.5], [3.0, 4.0]])] * 3
    with pytest.raises(InputError, match="at least 3"):
        plumbline([np.zeros((2, 2))] + good)
    with pytest.raises(InputError, match="NaN"):
        plumbline([np.array([[0.0, np.nan], [1, 1], [2, 2]])] + good)
    with pytest.raises(InputError, match="line"):
        plumbline(good[:2])
    with pytest.raises(InputError, match="non-empty"):
        plumbline([])
    with pytest.raises(InputError, match="model"):
        plumbline(good, model="spline")
    with pytest.raises(InputError, match="search_step"):
        plumbline(good, search_step=0.0)
    with pytest.raises(InputError, match="centre"):
        plumbline(good, centre=[1.0, np.inf])
    with pytest.raises(InputError, match="triplets"):
        plumbline([np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.5]])] * 3, model="polynomial")


def _image_cost(m, lines):
    """Sum of squared Sampson image distances (px^2) of the points to their lines' curves (the refined cost)."""
    pts = np.concatenate(lines)
    starts = np.cumsum([0] + [len(p) for p in lines[:-1]])
    lop = np.repeat(np.arange(len(lines)), [len(p) for p in lines])
    s = np.hypot(*(pts - m.centre).T).max()
    mu = m.coeffs * s ** np.arange(m.coeffs.size) / m.coeffs[0]
    return float(np.sum((s * sampson_residuals((pts - m.centre) / s, mu, starts, lop)[0]) ** 2))


def test_refinement_improves_the_linear_solution():
    cam = radial_camera("3.5mm-fisheye")
    s = random_lines(cam, 11, 100, noise=1.0, rng=0)
    lin = plumbline(s.lines, model="polynomial", image_size=(1000, 1000), refine=False)
    ref = plumbline(s.lines, model="polynomial", image_size=(1000, 1000))
    assert "refined" in ref.source and "refined" not in lin.source
    assert np.hypot(*(ref.centre - lin.centre)) <= 10.0 + 1e-9  # the trust region
    assert _image_cost(ref, s.lines) < _image_cost(lin, s.lines)
    # about the noise: 1 px per point
    assert _image_cost(ref, s.lines) / 1100 < 1.2
    assert np.hypot(*(ref.centre - cam.centre)) < 1.5  # linear: 5 px
    assert _f_error(cam, ref, s.clean) < 0.008  # linear: 1.3%
