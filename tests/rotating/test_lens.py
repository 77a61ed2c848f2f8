"""The radial lens of a rotating and zooming camera, refined with the per-frame intrinsics by the
maximum-likelihood refinement on the matches (``selfcal.rotating.calibrate(lens=...)``, issues 11 and 15):
correspondences of :func:`selfcal.simulate.lens_zoom_sequence`, not rendered images."""

import json

import cv2
import numpy as np
import pytest

import selfcal
from selfcal.errors import DegenerateError, InputError
from selfcal.io.calibration_json import read_calibration, write_calibration
from selfcal.reasons import Reason
from selfcal.rotating import calibrate
from selfcal.rotating.params import params_from_matrices
from selfcal.rotating.refine import _Lens, _MLProblem, _Model, observations
from selfcal.simulate import lens_zoom_sequence

SMALL = dict(n_frames=6, n_points=20, zoom=2.5, rotation_deg=6.0)


def _pairs(z):
    pairs = [z.matches(0, k) for k in range(1, z.n_frames)]
    Hs = [cv2.findHomography(a, b, 0)[0] for a, b in pairs]
    return Hs, pairs


def _fit(z, **kw):
    Hs, pairs = _pairs(z)
    return calibrate(Hs, model="varying", image_size=z.image_size, matches=pairs, **kw)


def _focal_errors(res, z):
    return np.array([k.fy / t.fy - 1 for k, t in zip(res.intrinsics, z.intrinsics, strict=True)])


@pytest.fixture(scope="module")
def zoom_lens():
    """k1 from -0.2 (wide) to 0 (long end), linear in 1/f, 0.5 px noise."""
    return lens_zoom_sequence(4, k1=-0.2, k1_tele=0.0, noise=0.5, **SMALL)


@pytest.mark.slow
def test_noise_free_fixed_lens_is_recovered_exactly():
    z = lens_zoom_sequence(1, k1=-0.25, k2=0.06, noise=0.0, **SMALL)
    res = _fit(z, lens="k1k2", lens_variation="shared")
    assert res.lens.model == "RADIAL" and res.rms < 1e-6
    assert np.allclose(res.lens.params, (-0.25, 0.06), atol=1e-6)
    assert np.abs(_focal_errors(res, z)).max() < 1e-7
    pp = max(np.hypot(k.cx - t.cx, k.cy - t.cy) for k, t in zip(res.intrinsics, z.intrinsics, strict=True))
    assert pp < 1e-4
    assert all(f.params == res.lens.params for f in res.frame_lenses)


def test_noise_free_lens_following_the_zoom_is_recovered_exactly():
    z = lens_zoom_sequence(2, k1=-0.2, k1_tele=0.0, noise=0.0, **SMALL)
    res = _fit(z, lens="k1", lens_variation="inverse-focal")
    assert res.lens_variation == "inverse-focal" and res.rms < 1e-6
    got = np.array([f.params[0] for f in res.frame_lenses])
    assert np.allclose(got, z.coefficients[:, 0], atol=1e-6)
    assert np.abs(_focal_errors(res, z)).max() < 1e-7


@pytest.mark.slow
def test_noisy_zoom_lens_is_chosen_and_accurate(zoom_lens):
    z = zoom_lens
    pinhole = _fit(z)
    res = _fit(z, lens="k1")
    err = _focal_errors(res, z)
    # the pinhole's focal is far off; through the estimated lens it is within 1.5 %
    assert np.median(np.abs(_focal_errors(pinhole, z))) > 0.1
    assert np.abs(err).max() < 0.015
    assert res.lens.model != "PINHOLE" and res.lens_variation in ("inverse-focal", "per-frame")
    got = np.array([f.params[0] for f in res.frame_lenses])
    assert np.abs(got - z.coefficients[:, 0]).max() < 0.02
    # the stated uncertainty covers the truth (4 sigma: one trial)
    sd = np.array([res.stddev[f"fy[{k}]"] for k in range(z.n_frames)])
    assert np.all(np.abs(err) * np.array([t.fy for t in z.intrinsics]) < 4 * sd)
    assert res.lens.covariance is not None and res.lens.reasons[0].code is Reason.LENS_DISTORTION
    # lens="k1": its three variations are the candidates
    assert "chosen by BIC" in res.lens.reasons[0] and len(res.lens.reasons) == 1 + 3


@pytest.mark.slow
def test_no_distortion_chooses_the_pinhole():
    z = lens_zoom_sequence(5, k1=0.0, noise=0.5, **SMALL)
    res, pinhole = _fit(z, lens="auto"), _fit(z)
    assert res.lens.model == "PINHOLE" and res.lens.params == () and res.lens_variation == "shared"
    assert len(res.lens.reasons) == 1 + 10  # every rung, each shared, inverse-focal and per-frame
    # the pinhole chosen is the plain maximum-likelihood fit
    assert np.allclose(res.focal_lengths, pinhole.focal_lengths, rtol=1e-6)


def test_a_fixed_zoom_keeps_one_shared_lens():
    z = lens_zoom_sequence(6, k1=-0.2, noise=0.5, **{**SMALL, "zoom": 1.0})
    res = _fit(z, lens="auto")
    # no zoom: the lens that follows it is not even tried (none, k1, k1k2, k1k2k3 shared)
    assert res.lens_variation == "shared" and len(res.lens.reasons) == 1 + 4
    assert res.lens.model == "SIMPLE_RADIAL" and abs(res.lens.params[0] + 0.2) < 0.02


def test_lens_and_focal_that_cannot_be_told_apart_are_refused(monkeypatch):
    """The evidence asks for the lens, and with it the focal is loose (20 %) while the pinhole's is not (1 %):
    refused with the one criterion of selfcal.lens, naming the lens and the focal parameters."""
    import selfcal.rotating.lens_fit as lens_fit

    z = lens_zoom_sequence(6, k1=-0.2, noise=0.5, **{**SMALL, "zoom": 1.0})
    monkeypatch.setattr(
        lens_fit, "_focal_rel", lambda ref, idx: np.full(len(idx), 0.2 if ref.lens_params.size else 0.01)
    )
    with pytest.raises(
        DegenerateError, match=r"the lens \(k1\) and the focal length \(fx\[0\], fy\[0\]"
    ) as exc:
        _fit(z, lens="k1")
    assert exc.value.code is Reason.LENS_DISTORTION and exc.value.parameters[:3] == ("k1", "fx[0]", "fy[0]")


@pytest.mark.parametrize(
    "kw,message",
    [
        ({"lens": "fisheye"}, "lens must be one of"),
        ({"lens_variation": "cubic"}, "lens_variation must be one of"),
        ({"lens": "k1", "refine": "transfer"}, "estimated by the 'ml' refinement"),
    ],
)
def test_bad_input(kw, message):
    z = lens_zoom_sequence(0, k1=-0.1, noise=0.0, **SMALL)
    Hs, pairs = _pairs(z)
    with pytest.raises(InputError, match=message):
        calibrate(Hs, model="varying", image_size=z.image_size, matches=pairs, **kw)


def test_calibrate_on_correspondences_through_a_lens_returns_the_lens(tmp_path):
    z = lens_zoom_sequence(8, k1=-0.2, k1_tele=0.0, noise=0.5, **{**SMALL, "n_points": 40})
    obs = z.observations
    matches = []
    for i in range(z.n_frames):
        for j in range(i + 1, z.n_frames):
            ok = np.isfinite(obs[i, :, 0]) & np.isfinite(obs[j, :, 0])
            if ok.sum() >= 12:
                matches.append({"i": i, "j": j, "x1": obs[i, ok].tolist(), "x2": obs[j, ok].tolist()})
    path = tmp_path / "zoom.json"
    path.write_text(json.dumps({"image_size": list(z.image_size), "matches": matches}))
    res = selfcal.calibrate(path, progress=False, seed=0, mode="rotating")
    assert res.method == "rotating" and res.lens is not None and res.lens.model != "PINHOLE"
    assert len(res.frame_lenses) == len(res.frames) == z.n_frames
    err = res.intrinsics.fy - z.intrinsics[0].fy
    assert abs(err) < 3 * res.stddev["fy"] and abs(err) < 0.05 * z.intrinsics[0].fy
    assert any("chosen by BIC" in r for r in res.reasons)
    # calibration.json carries each frame's lens beside its intrinsics
    back = read_calibration(write_calibration(res, tmp_path / "calibration.json"))
    np.testing.assert_allclose(
        [x.params for x in back.frame_lenses], [x.params for x in res.frame_lenses], rtol=0, atol=1e-12
    )
    assert back.frame_lenses[0].model == res.lens.model and len(back.frames) == z.n_frames
    # --distortion none holds a pinhole, whose focal lengths this lens biases (15 % at a stated 2.7 %): the
    # matches ask for k1 (BIC), refused naming it and the focal lengths
    with pytest.raises(DegenerateError) as exc:
        selfcal.calibrate(path, progress=False, seed=0, mode="rotating", distortion="none")
    assert exc.value.code is Reason.LENS_DISTORTION and exc.value.parameters[:2] == ("k1", "f[0]")


@pytest.mark.parametrize("model", ["varying-known-aspect", "shared-pp"])
@pytest.mark.parametrize("variation", ["shared", "inverse-focal", "per-frame"])
def test_ml_jacobian_matches_a_finite_difference(model, variation):
    """The maximum-likelihood refinement's analytic Jacobian (exact ``dH/dp``, through the lens) against a
    central difference of its residuals: a wrong derivative would still converge, only slower and elsewhere."""
    rng = np.random.default_rng(3)
    n = 4
    K = np.array(
        [[[1.1 + 0.2 * k, 0.0, 0.04 - 0.01 * k], [0, 1.1 + 0.2 * k, -0.02], [0, 0, 1]] for k in range(n)]
    )
    p0 = params_from_matrices(model, K, 1.0)
    p = p0 * (1 + 0.01 * rng.normal(size=p0.size))
    w = rng.normal(scale=0.1, size=(n - 1, 3))
    matches = [
        (i, j, rng.uniform(-0.6, 0.6, (5, 2)), rng.uniform(-0.6, 0.6, (5, 2)))
        for i, j in ((0, 1), (1, 2), (0, 3))
    ]
    frame, point_of, obs, n_u = observations(matches)
    lens = _Lens(2, variation, n)
    prob = _MLProblem(_Model(model, n, 1.0), lens, len(p), w.size, n_u, point_of, frame, obs)
    l0 = lens.start([-0.15, 0.05]) + 0.01 * rng.normal(size=lens.n_l)
    x = np.concatenate([p, l0, w.ravel(), rng.uniform(-0.5, 0.5, 2 * n_u)])
    J = prob.jacobian(x).toarray()
    h = 1e-6
    fd = np.column_stack(
        [(prob.residuals(x + h * e) - prob.residuals(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    )
    assert np.abs(J - fd).max() < 1e-6 * max(1.0, np.abs(fd).max())
