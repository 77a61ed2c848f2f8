"""The rotating camera's maximum-likelihood refinement through a fisheye lens (issue 12, item 3): unit bearing
vectors for the scene points, the Kannala-Brandt branch of the lens ladder, and a diverging polynomial rung
dropped instead of crashing."""

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from selfcal.lens import FISHEYE
from selfcal.reasons import Reason
from selfcal.rotating import calibrate, chain_from_first
from selfcal.rotating.params import params_from_matrices
from selfcal.rotating.refine import _covariance, _FisheyeProblem, _frames_along, _Lens, _Model, observations
from selfcal.twoview.homography import homography_dlt

SIZE = (800, 600)
PP = np.array([403.0, 296.0])
CORNER = float(np.hypot(403.0, 303.0))  # the farthest corner from PP
#: r(theta) of unit slope at the axis
PROJECTIONS = {"equidistant": lambda t: t, "equisolid": lambda t: 2.0 * np.sin(t / 2.0)}


def _turn(rng) -> np.ndarray:
    """Pan and tilt within +-25 degrees, roll within +-10."""
    pan, tilt, roll = (
        np.deg2rad(rng.uniform(-25, 25)),
        np.deg2rad(rng.uniform(-25, 25)),
        rng.uniform(-0.17, 0.17),
    )
    cp, sp, ct, st, cr, sr = np.cos(pan), np.sin(pan), np.cos(tilt), np.sin(tilt), np.cos(roll), np.sin(roll)
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, ct, -st], [0, st, ct]])
    Rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return Rz @ Rx @ Ry


def fisheye_rotation(projection, seed, n_frames, n_directions, noise=0.5):
    """Matches ``{(i, j): (x_i, x_j)}`` of a camera turning about its centre through a 120-degree lens (across
    the farthest image corner; the lens sees 2 degrees beyond), and its true focal length (benchmarks/fisheye.py's
    rotating protocol)."""
    r_of = PROJECTIONS[projection]
    half, reach = np.deg2rad(60.0), np.deg2rad(62.0)
    f = CORNER / r_of(half)
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n_directions, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pix, seen = [], []
    for R in [np.eye(3)] + [_turn(rng) for _ in range(1, n_frames)]:
        c = d @ R.T
        rho = np.hypot(c[:, 0], c[:, 1])
        theta = np.arctan2(rho, c[:, 2])
        r = r_of(np.minimum(theta, reach))
        p = f * c[:, :2] * np.divide(r, rho, out=np.zeros_like(r), where=rho > 0)[:, None] + PP
        seen.append((theta < reach) & np.all((p >= 0) & (p <= np.array(SIZE) - 1), axis=1))
        pix.append(p + rng.normal(scale=noise, size=p.shape))
    pairs = {}
    for i in range(n_frames):
        for j in range(i + 1, n_frames):
            both = seen[i] & seen[j]
            if both.sum() >= 30:
                pairs[(i, j)] = (pix[i][both], pix[j][both])
    return pairs, f


def _calibrate(pairs, n_frames):
    Hs = chain_from_first({k: homography_dlt(a, b) for k, (a, b) in pairs.items()}, n_frames)
    return calibrate(Hs, model="constant", image_size=SIZE, matches=pairs, lens="auto")


def test_a_120_degree_equidistant_rotation_chooses_the_fisheye_lens():
    """A polynomial lens folds over inside a 120-degree fisheye's image (the ladder used to pick RADIAL3 at
    -0.2 % with a stated 0.1 %, or fail to PINHOLE at +81 %); the fisheye branch holds it."""
    pairs, f = fisheye_rotation("equidistant", 0, 4, 400)
    res = _calibrate(pairs, 4)
    K = res.intrinsics[0]
    assert res.lens.model == FISHEYE and len(res.lens.params) == 4
    assert any("fisheye branch tried" in r for r in res.lens.reasons)
    assert abs(K.fx / f - 1) < 0.01
    assert abs(K.fx - f) < 3 * res.stddev["fx"]
    assert np.hypot(K.cx - PP[0], K.cy - PP[1]) < 3.0
    assert res.rms < 0.7


def test_fisheye_ml_jacobian_matches_a_finite_difference():
    """The bearing-vector refinement's analytic Jacobian, rays past 90 degrees included."""
    rng = np.random.default_rng(3)
    n = 4
    K = np.array(
        [[[1.1 + 0.2 * k, 0.01, 0.04 - 0.01 * k], [0, 1.1 + 0.2 * k, -0.02], [0, 0, 1]] for k in range(n)]
    )
    p = params_from_matrices("shared-pp", K, 1.0) * (1 + 0.01 * rng.normal(size=2 + 2 * n))
    w = rng.normal(scale=0.3, size=(n - 1, 3))
    matches = [
        (i, j, rng.uniform(-0.6, 0.6, (5, 2)), rng.uniform(-0.6, 0.6, (5, 2)))
        for i, j in ((0, 1), (1, 2), (0, 3))
    ]
    frame, point_of, obs, n_u = observations(matches)
    Q = _frames_along(rng.normal(size=(n_u, 3)))  # directions all round, some behind every camera
    prob = _FisheyeProblem(
        _Model("shared-pp", n, 1.0), _Lens(3, "shared", n), len(p), w.size, n_u, point_of, frame, obs, Q
    )
    x = np.concatenate([p, [0.02, -0.01, 0.003], w.ravel(), rng.uniform(-0.5, 0.5, 2 * n_u)])
    J = prob.jacobian(x).toarray()
    h = 1e-6
    fd = np.column_stack(
        [(prob.residuals(x + h * e) - prob.residuals(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    )
    assert np.abs(J - fd).max() < 1e-6 * max(1.0, np.abs(fd).max())


def test_a_point_its_views_no_longer_constrain_leaves_a_finite_covariance():
    """Regression (benchmarks/fisheye.py, equisolid 120 seed 1): a polynomial lens fitted to a fisheye ran a
    point off to where its 2x2 normal block had condition 1e32; its inverse of 1e30 entries made the reduced
    camera matrix unusable and ``numpy.linalg.LinAlgError: SVD did not converge`` escaped ``calibrate``."""
    rng = np.random.default_rng(0)
    J = rng.normal(size=(42, 3 + 6))
    for i in range(3):  # each residual sees one point (the blocks the Schur complement eliminates)
        J[np.arange(42) // 14 != i, 3 + 2 * i : 5 + 2 * i] = 0.0
    J[:, 3 + 3] = J[:, 3 + 2] * (1 + 1e-16)  # point 1: its second direction unseen (condition ~1e32)
    cov = _covariance(csr_matrix(J), 1.0, 3, n_cam=3)
    assert np.isfinite(cov).all()
    # the point pulls along the direction its views see, not along the unseen one: as if it had one unknown
    keep = [0, 1, 2, 3, 4, 5, 7, 8]
    S = J[:, keep].T @ J[:, keep]
    assert np.allclose(cov, np.linalg.inv(S)[:3, :3], rtol=1e-6)


@pytest.mark.slow
def test_the_equisolid_case_that_crashed_is_calibrated():
    """benchmarks/fisheye.py's rotating equisolid 120, seed 1 (6 frames, 1500 directions): crashed with an SVD
    that did not converge; now the diverging polynomial rungs are restarted or dropped and the fisheye wins.
    Measured: about 4 s."""
    pairs, f = fisheye_rotation("equisolid", 1, 6, 1500)
    res = _calibrate(pairs, 6)
    assert res.lens.model == FISHEYE
    assert abs(res.intrinsics[0].fx / f - 1) < 0.01
    assert all(n.code in (Reason.LENS_DISTORTION, Reason.NOT_CONVERGED) for n in res.lens.reasons)
