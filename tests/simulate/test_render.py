"""Tests of the renderer: rendered pixels agree with projections of ground-truth points, lenses agree with
OpenCV's models, sequences carry exact ground truth, bad input is refused."""

import cv2
import numpy as np
import pytest

from selfcal import DegenerateError, InputError, Intrinsics
from selfcal.linalg import homogeneous
from selfcal.simulate import (
    CallableLens,
    FisheyeLens,
    PolynomialLens,
    fisheye_sequence,
    look_at,
    make_scene,
    moving_sequence,
    plane_sequence,
    project_points,
    render_sequence,
    render_view,
    rotating_sequence,
    translation_sequence,
)


@pytest.fixture(scope="module")
def moving():
    return moving_sequence(0, n_views=3, n_points=300)


@pytest.fixture(scope="module")
def rotating():
    return rotating_sequence(0, n_views=3, n_points=300)


@pytest.fixture(scope="module")
def fisheye():
    return fisheye_sequence(0, n_views=2, n_points=300)


def sift_matches(img1, img2):
    sift = cv2.SIFT_create(3000)
    k1, d1 = sift.detectAndCompute(img1, None)
    k2, d2 = sift.detectAndCompute(img2, None)
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(d1, d2, k=2)
    good = [a for a, b in knn if a.distance < 0.8 * b.distance]
    x1 = np.array([k1[m.queryIdx].pt for m in good])
    x2 = np.array([k2[m.trainIdx].pt for m in good])
    return x1, x2


def symmetric_epipolar(F, x1, x2):
    a, b = homogeneous(x1), homogeneous(x2)
    l2, l1 = a @ F.T, b @ F
    r = np.einsum("ij,ij->i", b, l2)
    return np.sqrt((r**2 / (l2[:, 0] ** 2 + l2[:, 1] ** 2) + r**2 / (l1[:, 0] ** 2 + l1[:, 1] ** 2)) / 2)


# ----------------------------------------------------------------------------------------- geometry is exact
def test_pinhole_projection_is_K_R_t(moving):
    X = moving.points
    for v in range(moving.n_views):
        x = moving.observations_true[v]
        ok = np.isfinite(x[:, 0])
        assert ok.sum() > 100
        Xc = X[ok] @ moving.rotations[v].T + moving.translations[v]
        np.testing.assert_allclose(x[ok], moving.K.project(Xc), atol=1e-9)


def test_ground_truth_points_lie_on_the_surfaces_they_are_seen_on(moving):
    # A ground-truth point back-projected from its observation is found again at the same place.
    v = 1
    ok = np.isfinite(moving.observations_true[v, :, 0])
    X = moving.surface_points(v, moving.observations_true[v, ok])
    np.testing.assert_allclose(X, moving.points[ok], atol=1e-8)


def test_sift_matches_follow_the_true_geometry(moving):
    """The rendered content is where the geometry says: SIFT keypoints transferred through the true depth land
    on their matches to a fraction of a pixel, and the matches satisfy the true F."""
    x1, x2 = sift_matches(moving.images[0], moving.images[1])
    assert len(x1) > 300
    err = np.linalg.norm(moving.transfer(0, 1, x1) - x2, axis=1)
    ok = np.isfinite(err)
    assert ok.mean() > 0.9
    assert np.median(err[ok]) < 0.3
    assert np.mean(err[ok] < 1.0) > 0.85
    # Inliers of OpenCV's robust F fit lie within 1 px of the true epipolar lines.
    _, mask = cv2.findFundamentalMat(x1, x2, cv2.USAC_MAGSAC, 1.0, 0.999, 10000)
    inl = mask.ravel().astype(bool)
    d = symmetric_epipolar(moving.fundamental(0, 1), x1[inl], x2[inl])
    assert np.sqrt(np.mean(d**2)) < 0.5 and np.percentile(d, 95) < 1.0


def grey_at(img, x):
    return cv2.remap(img, x[:, :1].astype(np.float32), x[:, 1:].astype(np.float32), cv2.INTER_LINEAR).ravel()


@pytest.mark.parametrize("which", ["moving", "rotating", "fisheye"])
def test_images_show_the_same_surface_point_at_its_observations(which, request):
    """The grey level at a ground-truth point's observation is the same in two views (to resampling), and
    clearly different a few pixels off: the observations sit on the rendered content."""
    seq = request.getfixturevalue(which)
    x1, x2 = seq.pair(0, 1, noisy=False)
    assert len(x1) > 100
    g1 = grey_at(seq.images[0], x1).astype(float)
    same = np.median(np.abs(g1 - grey_at(seq.images[1], x2)))
    off = np.median(np.abs(g1 - grey_at(seq.images[1], x2 + [2.5, -2.5])))
    assert same < 6 and off > 3 * same


def test_rotating_sequence_is_a_homography_with_zoom(rotating):
    K0, K2 = rotating.intrinsics[0], rotating.intrinsics[2]
    assert K2.fx / K0.fx == pytest.approx(2.0)
    assert (K2.cx, K2.cy) == (K0.cx, K0.cy)
    np.testing.assert_allclose(rotating.translations, 0, atol=1e-15)  # the centre is the world origin
    x1, x2 = rotating.pair(0, 2, noisy=False)
    y = homogeneous(x1) @ rotating.homography(0, 2).T
    np.testing.assert_allclose(y[:, :2] / y[:, 2:], x2, atol=1e-8)
    with pytest.raises(DegenerateError, match="pure rotation"):
        rotating.fundamental(0, 1)


def test_moving_sequence_has_general_motion(moving):
    with pytest.raises(DegenerateError, match="different centres"):
        moving.homography(0, 1)
    R, t = moving.relative_motion(0, 2)
    assert np.linalg.norm(t) > 0.5  # metres: a real baseline
    angle = np.rad2deg(np.arccos((np.trace(R) - 1) / 2))
    assert 10 < angle < 90
    x1, x2 = moving.pair(0, 2, noisy=False)
    assert symmetric_epipolar(moving.fundamental(0, 2), x1, x2).max() < 1e-8


def test_translation_sequence_does_not_rotate():
    seq = translation_sequence(0, n_views=3, n_points=100)
    np.testing.assert_allclose(seq.rotations, np.repeat(seq.rotations[:1], 3, axis=0))
    assert np.linalg.norm(seq.relative_motion(0, 2)[1]) > 0.2
    x1, x2 = seq.pair(0, 1, noisy=False)
    assert len(x1) > 50
    assert symmetric_epipolar(seq.fundamental(0, 1), x1, x2).max() < 1e-8


def test_plane_sequence_is_planar():
    seq = plane_sequence(0, n_views=3, n_points=200)
    x1, x2 = seq.pair(0, 2, noisy=False)
    assert len(x1) > 100
    H, _ = cv2.findHomography(x1, x2, 0)  # plain least squares on exact points
    y = homogeneous(x1) @ H.T
    np.testing.assert_allclose(y[:, :2] / y[:, 2:], x2, atol=1e-6)
    assert np.linalg.norm(seq.relative_motion(0, 2)[1]) > 0.5  # a moving camera, not a rotation
    assert seq.scene.n_planes == 1 and seq.scene.enclosure is None


def test_pan_only_rotation_is_about_the_camera_y_axis():
    seq = rotating_sequence(0, n_views=3, n_points=50, tilt_deg=0.0, roll_deg=0.0)
    for k in (1, 2):
        w = np.array(cv2.Rodrigues(seq.relative_motion(0, k)[0])[0]).ravel()
        assert abs(w[1]) > 0.05 and np.hypot(w[0], w[2]) < 1e-12


# -------------------------------------------------------------------------------------------------- lenses
def test_polynomial_lens_matches_opencv(rng):
    lens = PolynomialLens(k1=-0.25, k2=0.08, k3=-0.01)
    K = Intrinsics(600, 610, 1000, 1000)  # cv2.projectPoints ignores skew
    d = np.column_stack([rng.uniform(-0.6, 0.6, (200, 2)), np.ones(200)])
    x = project_points(d, K, np.eye(3), np.zeros(3), (2000, 2000), lens)
    ref, _ = cv2.projectPoints(d, np.zeros(3), np.zeros(3), K.K, np.array([lens.k1, lens.k2, 0, 0, lens.k3]))
    ok = np.isfinite(x[:, 0])
    assert ok.all()
    np.testing.assert_allclose(x, ref.reshape(-1, 2), atol=1e-9)


def test_fisheye_lens_matches_opencv(rng):
    lens = FisheyeLens(k1=0.05, k2=-0.01, k3=0.002, k4=0.0, fov_deg=170)
    K = Intrinsics(300, 300, 500, 500)
    d = rng.normal(size=(300, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.2
    x = project_points(d, K, np.eye(3), np.zeros(3), (1000, 1000), lens)
    ref, _ = cv2.fisheye.projectPoints(
        d[None], np.zeros(3), np.zeros(3), K.K, np.array([0.05, -0.01, 0.002, 0.0])
    )
    ok = np.isfinite(x[:, 0])
    assert ok.sum() > 200
    np.testing.assert_allclose(x[ok], ref.reshape(-1, 2)[ok], atol=1e-7)


@pytest.mark.parametrize(
    "lens",
    [
        PolynomialLens(-0.3, 0.1),
        FisheyeLens(fov_deg=190),
        CallableLens(lambda th: 2 * np.tan(th / 2), np.deg2rad(120)),
    ],
)
def test_lens_angle_inverts_radius(lens):
    theta = np.linspace(0, lens.max_angle, 501)
    back, valid = lens.angle(lens.radius(theta))
    assert valid.all()
    np.testing.assert_allclose(back, theta, atol=1e-10)
    _, beyond = lens.angle(np.array([lens.radius(lens.max_angle) * 1.01]))
    assert not beyond.any()


def test_fisheye_sees_beyond_90_degrees_and_matches_truth(fisheye):
    lens = FisheyeLens(fov_deg=200)
    K = Intrinsics(100, 100, 320, 240)
    behind = np.array([[1.0, 0.0, -0.1]])  # 95.7 degrees off the axis
    x = project_points(behind, K, np.eye(3), np.zeros(3), (640, 480), lens)
    assert x[0, 0] == pytest.approx(320 + 100 * np.arctan2(1.0, -0.1))
    # Keypoints of the rendered fisheye views land where the true lens and depth carry them.
    x1, x2 = sift_matches(fisheye.images[0], fisheye.images[1])
    err = np.linalg.norm(fisheye.transfer(0, 1, x1) - x2, axis=1)
    ok = np.isfinite(err)
    assert ok.sum() > 100
    assert np.median(err[ok]) < 0.4
    img = fisheye.images[0]
    assert img[0, 0] == 0 and img[240, 320] > 0  # outside the 180 degree image circle: black


def test_radial_model_can_be_plugged_in():
    """A model with backproject/project (selfcal.distortion.RadialModel) renders like the equivalent lens."""
    model_mod = pytest.importorskip("selfcal.distortion.model")
    f0 = 160.0
    K = Intrinsics(f0, f0, 319.5, 239.5)
    # The equidistant lens r = f0 theta as a distortion function: f(r) = r / tan(r / f0).
    r = np.arange(0.0, 260.0)
    values = np.where(r > 0, r / np.tan(np.maximum(r, 1e-9) / f0), f0)
    model = model_mod.RadialModel.discrete((319.5, 239.5), values, step=1.0)
    scene = make_scene(0)
    R, t = look_at([0.0, 0.0, -2.0], [1.0, 0.5, 2.5])
    a = render_view(scene, K, R, t, (640, 480), FisheyeLens(fov_deg=180)).astype(float)
    b = render_view(scene, K, R, t, (640, 480), model).astype(float)
    inside = np.hypot(*np.meshgrid(np.arange(640) - 319.5, np.arange(480) - 239.5)) < 230
    assert np.mean(np.abs(a - b)[inside]) < 4.0
    X = np.array([[0.5, 0.2, 3.0], [-2.0, 0.3, 1.0]])
    np.testing.assert_allclose(
        project_points(X, K, R, t, (640, 480), model),
        project_points(X, K, R, t, (640, 480), FisheyeLens()),
        atol=0.05,
    )


# ---------------------------------------------------------------------------------------- scene and seeds
def test_scene_is_seeded_and_textured():
    a, b, c = make_scene(1), make_scene(1), make_scene(2)
    np.testing.assert_array_equal(a.atlas, b.atlas)
    assert np.mean(a.atlas[:1000] != c.atlas[:1000]) > 0.5
    assert a.n_planes >= 10 and np.std(a.atlas) > 40  # many surfaces, high contrast
    assert not a.atlas.flags.writeable


def test_sequences_are_deterministic_by_seed():
    s1 = moving_sequence(np.random.default_rng(5), n_views=2, n_points=50, noise=0.5)
    s2 = moving_sequence(np.random.default_rng(5), n_views=2, n_points=50, noise=0.5)
    s3 = moving_sequence(np.random.default_rng(6), n_views=2, n_points=50)
    np.testing.assert_array_equal(s1.images[1], s2.images[1])
    np.testing.assert_array_equal(s1.observations, s2.observations)
    assert not np.array_equal(s1.images[1], s3.images[1])
    d = s1.observations - s1.observations_true
    assert np.nanstd(d) == pytest.approx(0.5, rel=0.2)


def test_many_distinctive_features(moving):
    sift = cv2.SIFT_create()
    for img in moving.images:
        assert len(sift.detect(img, None)) > 1000


def test_supersample_and_image_noise():
    scene = make_scene(0)
    K = Intrinsics(500, 500, 319.5, 239.5)
    R, t = look_at([0.0, 0.0, -2.0], [1.0, 0.5, 2.5])
    a = render_view(scene, K, R, t).astype(float)
    b = render_view(scene, K, R, t, supersample=2).astype(float)
    assert 0 < np.mean(np.abs(a - b)) < 10  # the same picture, smoother
    n = render_view(scene, K, R, t, image_noise=3.0, rng=1).astype(float)
    assert np.std(n - a) == pytest.approx(3.0, rel=0.15)


# ------------------------------------------------------------------------------------------------ bad input
def test_bad_input_is_refused():
    scene = make_scene(0)
    K = Intrinsics(500, 500, 320, 240)
    I3, z = np.eye(3), np.zeros(3)
    with pytest.raises(InputError, match="TexturedScene"):
        render_view("room", K, I3, z)
    with pytest.raises(InputError, match="rotation"):
        render_view(scene, K, 2 * I3, z)
    with pytest.raises(InputError, match="t must"):
        render_view(scene, K, I3, [0, np.nan, 0])
    with pytest.raises(InputError, match="image_size"):
        render_view(scene, K, I3, z, (0, 480))
    with pytest.raises(InputError, match="image_size"):
        render_view(scene, K, I3, z, (640.5, 480))
    with pytest.raises(InputError, match="K"):
        render_view(scene, np.full((3, 3), np.nan), I3, z)
    with pytest.raises(InputError, match="supersample"):
        render_view(scene, K, I3, z, supersample=0)
    with pytest.raises(InputError, match="distortion"):
        render_view(scene, K, I3, z, distortion=0.1)
    with pytest.raises(InputError, match="increasing"):
        CallableLens(lambda th: np.cos(th), np.pi / 2)
    with pytest.raises(InputError, match="callable"):
        CallableLens(3.0)
    with pytest.raises(InputError, match="fov_deg"):
        FisheyeLens(fov_deg=400)
    with pytest.raises(InputError, match="folds back"):
        PolynomialLens(k1=-50.0)
    with pytest.raises(InputError, match="n_views"):
        moving_sequence(0, n_views=1)
    with pytest.raises(InputError, match="X must have shape"):
        project_points(np.zeros((3, 2)), K, I3, z)
    with pytest.raises(InputError, match="views"):
        render_sequence(scene, [K, K], np.stack([I3] * 3), np.zeros((3, 3)))
    with pytest.raises(InputError, match="kind"):
        make_scene(0, kind="forest")
    with pytest.raises(InputError, match="texels_per_metre"):
        make_scene(0, texels_per_metre=1.0)
    with pytest.raises(InputError, match="motion"):
        fisheye_sequence(0, motion="spiral")
