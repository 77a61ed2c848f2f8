"""The rotating camera's parameter models (:mod:`selfcal.rotating.params`) and what ``calibrate`` builds on them:
the round trip parameters -> matrices -> parameters, ``dK/dp`` against finite differences, the principal point
following the zoom (``"zoom-pp-known-aspect"``: exact and noisy recovery, its refusal on a fixed zoom, its
principal points against ``"varying-known-aspect"``'s) and the per-frame standard deviations ``frame_stddev``.

The zoom: 1024x768, f 900 -> 2700 over 6 frames, the principal point ``(520, 380) + (12, -8) g_k`` with
``g_k = f_k / f_0 - 1`` (0 .. 2), panning and tilting by a few degrees; correspondences of
:func:`selfcal.simulate.rotating_scene` (its own K and rotations: :func:`selfcal.simulate.lens_zoom_sequence`
walks the principal point at random)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal import DegenerateError, Intrinsics
from selfcal.reasons import Reason
from selfcal.rotating import calibrate, rotation_from_pan_tilt_roll
from selfcal.rotating.params import (
    MODELS,
    matrices_from_params,
    matrix_derivatives,
    parameter_names,
    params_from_matrices,
)
from selfcal.simulate import rotating_scene

SIZE = (1024, 768)
ZOOM = "zoom-pp-known-aspect"
N_FRAMES = 6


def _random_params(model, n, aspect, rng):
    """Plausible pixel parameters of ``model`` for ``n`` frames (a zoom: distinct focal lengths)."""
    f = np.sort(rng.uniform(800, 2500, n))
    pp = rng.uniform([480, 350], [540, 410], (n, 2))
    if model == "constant":
        return np.array([1.03 * f[0], f[0], *pp[0], rng.uniform(-2, 2)])
    if model == "shared-pp-known-aspect":
        return np.concatenate([pp[0], f])
    if model == ZOOM:
        return np.concatenate([pp[0], rng.uniform(-30, 30, 2), f])
    if model == "shared-pp":
        return np.concatenate([pp[0], np.column_stack([f * rng.uniform(0.95, 1.05, n), f]).ravel()])
    if model == "varying-known-aspect":
        return np.column_stack([f, pp]).ravel()
    return np.column_stack([f * rng.uniform(0.95, 1.05, n), f, pp]).ravel()


def _zoom_camera(d=(12.0, -8.0), f_end=2700.0, aspect=1.0, pan=5.0, tilt=3.0):
    """Per-frame K (principal point ``c + d g_k``) and rotations ``R_0 = I``, pan and tilt of a few degrees."""
    f = 900.0 * (f_end / 900.0) ** (np.arange(N_FRAMES) / (N_FRAMES - 1))
    g = f / f[0] - 1.0
    Ks = [
        Intrinsics(aspect * fk, fk, 520.0 + d[0] * gk, 380.0 + d[1] * gk) for fk, gk in zip(f, g, strict=True)
    ]
    R = [np.eye(3)] + [
        rotation_from_pan_tilt_roll(pan * np.sin(1.7 * k), tilt * (np.cos(1.1 * k) - 1.0), 0.2 * k)
        for k in range(1, N_FRAMES)
    ]
    return Ks, np.array(R)


def _homographies(Ks, R):
    return [Ks[k].K @ R[k] @ Ks[0].K_inv for k in range(1, len(Ks))]


def _noisy(Ks, R, seed, noise=0.5, n_points=60):
    """Homographies fitted to noisy matches (seen in every frame) and the matches, frame 0 -> k."""
    s = rotating_scene(seed, intrinsics=Ks, rotations=R, n_points=n_points, noise=noise, image_size=SIZE)
    pairs = [s.matches(0, k) for k in range(1, s.n_frames)]
    return [cv2.findHomography(a, b, 0)[0] for a, b in pairs], pairs


def _fit_ml(Ks, R, seed, model, **kw):
    Hs, pairs = _noisy(Ks, R, seed, **kw)
    return calibrate(Hs, model=model, image_size=SIZE, matches=pairs, refine="ml", lens="none")


def _pp_errors(res, Ks):
    return np.array([np.hypot(e.cx - t.cx, e.cy - t.cy) for e, t in zip(res.intrinsics, Ks, strict=True)])


def _focal_errors(res, Ks):
    return np.array([e.fy / t.fy - 1.0 for e, t in zip(res.intrinsics, Ks, strict=True)])


@pytest.mark.parametrize("aspect", [1.0, 1.07])
@pytest.mark.parametrize("model", MODELS)
def test_params_round_trip(model, aspect, rng):
    n = 5
    p = _random_params(model, n, aspect, rng)
    assert len(parameter_names(model, n)) == len(p)
    K = matrices_from_params(model, p, n, aspect)
    assert K.shape == (n, 3, 3) and np.all(K[:, 2] == [0.0, 0.0, 1.0])
    assert np.allclose(params_from_matrices(model, K, aspect), p, rtol=1e-12, atol=1e-9)


def test_zoom_model_places_the_principal_point_on_the_zoom():
    p = np.array([500.0, 400.0, 10.0, -6.0, 1000.0, 1500.0, 3000.0])
    K = matrices_from_params(ZOOM, p, 3, 1.1)
    # g = 0, 0.5, 2
    assert np.allclose(K[:, :2, 2], [[500, 400], [505, 397], [520, 388]], atol=1e-12)
    assert np.allclose(K[:, 0, 0], [1100, 1650, 3300]) and np.allclose(K[:, 1, 1], [1000, 1500, 3000])
    # principal points off the line: the least-squares line through them
    K[:, 0, 2] += [1.0, -2.0, 1.0]
    c, d = params_from_matrices(ZOOM, K, 1.1)[[0, 2]]
    A = np.column_stack([np.ones(3), [0.0, 0.5, 2.0]])
    assert np.allclose([c, d], np.linalg.lstsq(A, K[:, 0, 2], rcond=None)[0], atol=1e-9)


@pytest.mark.parametrize("aspect", [1.0, 1.07])
@pytest.mark.parametrize("model", MODELS)
def test_matrix_derivatives_match_central_differences(model, aspect, rng):
    n = 4
    p = _random_params(model, n, aspect, rng)
    if model == ZOOM:
        p[2:4] = [25.0, -18.0]  # a large shift along the zoom: the nonlinear terms matter
    G = matrix_derivatives(model, p, n, aspect)
    assert G.shape == (len(p), n, 3, 3)
    num = np.zeros_like(G)
    for j in range(len(p)):
        h = 1e-4 * max(1.0, abs(p[j]))
        e = np.zeros_like(p)
        e[j] = h
        num[j] = (
            matrices_from_params(model, p + e, n, aspect) - matrices_from_params(model, p - e, n, aspect)
        ) / (2 * h)
    assert np.abs(G - num).max() < 1e-6 * np.abs(G).max()
    if model == ZOOM:
        # K is not linear here: a focal moves the principal points of the other frames (frame 0's moves theirs)
        assert np.abs(G[4, 1:, 0, 2]).min() > 1e-3 and np.abs(G[4:, 0, :2, 2]).max() < 1e-15


@pytest.mark.parametrize("aspect", [1.0, 1.07])
def test_zoom_pp_noise_free_exact(aspect):
    Ks, R = _zoom_camera(aspect=aspect)
    res = calibrate(_homographies(Ks, R), model=ZOOM, image_size=SIZE, aspect=aspect)
    assert res.model == ZOOM and res.refinement == "transfer"
    for est, true in zip(res.intrinsics, Ks, strict=True):
        assert np.allclose(est.K, true.K, rtol=1e-6, atol=1e-6 * true.fy), (est, true)
    assert np.allclose(res.rotations, R, atol=1e-7)
    # the transfer refinement has no noise estimate: no covariance, no per-frame standard deviations
    assert res.covariance is None and res.frame_stddev == ({},) * N_FRAMES


def test_zoom_pp_noise_free_matches_exact():
    Ks, R = _zoom_camera()
    res = _fit_ml(Ks, R, 3, ZOOM, noise=0.0)
    assert res.rms < 1e-6
    assert np.abs(_focal_errors(res, Ks)).max() < 1e-7 and _pp_errors(res, Ks).max() < 1e-5


@pytest.fixture(scope="module")
def zoom_fits():
    """The zoom at 0.5 px, seed 0, fitted by both models with per-frame principal points."""
    Ks, R = _zoom_camera()
    return Ks, {m: _fit_ml(Ks, R, 0, m) for m in (ZOOM, "varying-known-aspect")}


def test_zoom_pp_noisy_focal_and_stddev(zoom_fits):
    Ks, fits = zoom_fits
    res = fits[ZOOM]
    err = _focal_errors(res, Ks)
    # measured on seed 0: worst frame 0.30 %, worst principal point 18.3 px (100 seeds: worst-frame focal median
    # 0.9 %, 90 % of the seeds under 2.4 %; principal point median 15 px)
    assert np.abs(err).max() < 0.01
    assert _pp_errors(res, Ks).max() < 40.0
    sd = res.frame_stddev
    assert len(sd) == N_FRAMES and all(set(s) == {"fx", "fy", "cx", "cy"} for s in sd)
    vals = np.array([[s[n] for n in ("fx", "fy", "cx", "cy")] for s in sd])
    assert np.all(np.isfinite(vals)) and np.all(vals > 0)
    assert np.allclose(vals[:, 0], vals[:, 1], rtol=1e-12)  # fx = fy (aspect 1)
    # the spread of fy, cx, cy over 100 seeds of this zoom (Monte Carlo): the stated ones of one seed within 25 %
    mc = np.array(
        [
            [10.9, 5.92, 5.17],
            [13.93, 5.95, 5.22],
            [17.07, 6.37, 5.79],
            [21.59, 7.41, 7.08],
            [26.51, 9.25, 9.2],
            [33.24, 11.94, 12.2],
        ]
    )
    assert np.all(np.abs(vals[:, 1:] / mc - 1) < 0.25), vals[:, 1:] / mc
    # the stated uncertainty covers the truth (4 sigma, one trial)
    fy = np.array([t.fy for t in Ks])
    assert np.all(np.abs(err) * fy < 4 * vals[:, 1])
    assert 1 < res.stddev["dcx"] < 20 and 1 < res.stddev["dcy"] < 20  # measured 5.4, 5.8 px


def test_zoom_pp_beats_per_frame_principal_points(zoom_fits):
    """The principal point pooled along the zoom, against one per frame, on a zoom whose principal point does
    follow it: over 100 seeds (pan 5, tilt 3 degrees, 60 points, 0.5 px) the worst frame's error had median
    15.1 px against 30.9 px (90th percentile 25.3 against 55.5) and was smaller on 97 of them."""
    Ks, fits = zoom_fits
    zoom_pp, varying = _pp_errors(fits[ZOOM], Ks).max(), _pp_errors(fits["varying-known-aspect"], Ks).max()
    # measured on seed 0: 18.3 px against 27.4 px; worst focal 0.30 % against 4.1 %
    assert zoom_pp < varying
    assert (
        np.abs(_focal_errors(fits[ZOOM], Ks)).max()
        < 0.5 * np.abs(_focal_errors(fits["varying-known-aspect"], Ks)).max()
    )


def test_frame_stddev_of_a_shared_principal_point():
    Ks, R = _zoom_camera(d=(0.0, 0.0), aspect=1.07)
    Hs, pairs = _noisy(Ks, R, 1)
    res = calibrate(
        Hs, model="shared-pp-known-aspect", image_size=SIZE, aspect=1.07, matches=pairs, refine="ml"
    )
    st, sd = res.stddev, res.frame_stddev
    assert len(sd) == N_FRAMES and st["cx"] > 0 and st["cy"] > 0
    for k, s in enumerate(sd):
        assert s["cx"] == pytest.approx(st["cx"], rel=1e-9) and s["cy"] == pytest.approx(st["cy"], rel=1e-9)
        assert s["fy"] == pytest.approx(st[f"f[{k}]"], rel=1e-9)
        assert s["fx"] == pytest.approx(1.07 * st[f"f[{k}]"], rel=1e-9)


def test_frame_stddev_along_the_zoom(zoom_fits):
    """Frame 0's principal point is ``(cx, cy)`` itself; every frame's is the covariance carried through the
    pixel parameters by finite differences (independent of the conditioned units the fit ran in)."""
    Ks, fits = zoom_fits
    res = fits[ZOOM]
    st, sd = res.stddev, res.frame_stddev
    assert sd[0]["cx"] == pytest.approx(st["cx"], rel=1e-9) and sd[0]["cy"] == pytest.approx(
        st["cy"], rel=1e-9
    )
    for k in range(N_FRAMES):
        assert sd[k]["fy"] == pytest.approx(st[f"f[{k}]"], rel=1e-9)
    p = params_from_matrices(ZOOM, np.array([k.K for k in res.intrinsics]))
    J = np.zeros((N_FRAMES, 4, len(p)))
    for j in range(len(p)):
        h = 1e-5 * max(1.0, abs(p[j]))
        e = np.zeros_like(p)
        e[j] = h
        dK = (matrices_from_params(ZOOM, p + e, N_FRAMES) - matrices_from_params(ZOOM, p - e, N_FRAMES)) / (
            2 * h
        )
        J[:, :, j] = dK[:, [0, 1, 0, 1], [0, 1, 2, 2]]
    want = np.sqrt(np.einsum("fep,pq,feq->fe", J, res.covariance, J))
    got = np.array([[s[n] for n in ("fx", "fy", "cx", "cy")] for s in sd])
    assert np.allclose(got, want, rtol=1e-6)
    # the shift along the zoom adds its own uncertainty: the long end's principal point is looser than frame 0's
    assert sd[-1]["cx"] > sd[0]["cx"] and sd[-1]["cy"] > sd[0]["cy"]


@pytest.mark.parametrize("refine", ["none", "transfer"])
def test_fixed_zoom_is_refused(refine):
    Ks, R = _zoom_camera(f_end=900.0)
    with pytest.raises(DegenerateError, match="dcx") as exc:
        calibrate(_homographies(Ks, R), model=ZOOM, image_size=SIZE, refine=refine)
    assert exc.value.code is Reason.UNDETERMINED_PARAMETER and exc.value.parameters == ("dcx", "dcy")
    # a zoom of 3 %, under ZOOM_MIN (5 %), is refused too; the model with free principal points is not
    Ks, R = _zoom_camera(f_end=927.0)
    with pytest.raises(DegenerateError, match="spread by 3.0 %"):
        calibrate(_homographies(Ks, R), model=ZOOM, image_size=SIZE, refine=refine)
    res = calibrate(_homographies(Ks, R), model="varying-known-aspect", image_size=SIZE, refine=refine)
    assert len(res.intrinsics) == N_FRAMES


def test_a_small_zoom_over_the_threshold_is_fitted():
    Ks, R = _zoom_camera(f_end=1000.0)  # 11 %
    res = calibrate(_homographies(Ks, R), model=ZOOM, image_size=SIZE)
    assert np.abs(_focal_errors(res, Ks)).max() < 1e-6 and _pp_errors(res, Ks).max() < 1e-4
