"""COLMAP text models: pycolmap reads what we write (cameras, poses, points, tracks, the 0.5 px shift, the real
webcam lens as RADIAL / SIMPLE_RADIAL / OPENCV projecting as selfcal does); our reader reads what pycolmap writes;
matches come out of a COLMAP database."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.distortion.sampling import model_from_samples
from selfcal.errors import InputError
from selfcal.io import (
    colmap_camera,
    colmap_text,
    read_calibration,
    read_colmap_matches,
    read_colmap_model,
    write_calibration,
    write_colmap,
)
from selfcal.lens import LensModel, distort_pixels, undistort_pixels
from selfcal.pipeline.inputs import Source

try:  # COLMAP itself is the judge of what we write; it is the "bench" extra (pip install -e ".[test,bench]")
    import pycolmap
except ImportError:
    pycolmap = None
needs_pycolmap = pytest.mark.skipif(
    pycolmap is None, reason="pycolmap is not installed (pip install pycolmap)"
)


def _posed_observations(r):
    """The rows of the real result's tracks that belong to its poses (a view left out has no pose)."""
    obs = r.diagnostics.observations
    return obs[np.isfinite(r.diagnostics.rms_per_view)] if len(obs) != len(r.poses) else obs


@needs_pycolmap
def test_pycolmap_reads_cameras_poses_points(moving_result, tmp_path):
    r = moving_result
    write_colmap(r, tmp_path)
    rec = pycolmap.Reconstruction(str(tmp_path))
    assert rec.num_cameras() == 1 and rec.num_images() == len(r.poses)
    cam = rec.cameras[1]
    assert cam.model_name == "PINHOLE"
    i = r.intrinsics
    np.testing.assert_allclose(cam.params, [i.fx, i.fy, i.cx + 0.5, i.cy + 0.5], rtol=0, atol=1e-12)
    # COLMAP's projection of a camera-frame point is ours plus half a pixel.
    Xc = np.array([[0.3, -0.2, 2.0], [-1.0, 0.5, 4.0]])
    np.testing.assert_allclose(cam.img_from_cam(Xc), i.project(Xc) + 0.5, atol=1e-9)
    by_name = {im.name: im for im in rec.images.values()}
    assert set(by_name) <= set(r.diagnostics.names)
    obs = _posed_observations(r)
    good = np.all(np.isfinite(r.points), axis=1)
    assert rec.num_points3D() == good.sum() > 100
    for j in np.flatnonzero(good)[:20]:
        p = rec.points3D[int(j) + 1]
        np.testing.assert_allclose(p.xyz, r.points[j], atol=1e-12)
        assert p.track.length() == np.all(np.isfinite(obs[:, j]), axis=1).sum()
    # COLMAP's own projection of the real points, against its keypoints, is our reprojection error: points,
    # keypoints and the principal point were shifted alike
    ours, theirs = [], []
    for j in np.flatnonzero(good)[:50]:
        p = rec.points3D[int(j) + 1]
        for el in p.track.elements:
            im = rec.images[el.image_id]
            xc = im.cam_from_world().matrix() @ np.r_[p.xyz, 1.0]
            theirs.append(np.hypot(*(cam.img_from_cam(xc[None])[0] - im.points2D[el.point2D_idx].xy)))
            R, t = r.poses[el.image_id - 1]
            ours.append(np.hypot(*(i.project((R @ r.points[j] + t)[None])[0] - obs[el.image_id - 1, j])))
    np.testing.assert_allclose(theirs, ours, rtol=1e-9, atol=1e-9)
    assert 0 < np.mean(ours) < 1.0  # pixels: a real calibration's residuals


@needs_pycolmap
def test_one_camera_per_zoom_frame(zoom_result, tmp_path):
    write_colmap(zoom_result, tmp_path)
    rec = pycolmap.Reconstruction(str(tmp_path))
    assert rec.num_cameras() == len(zoom_result.frames) == 6
    for k, f in enumerate(zoom_result.frames):
        np.testing.assert_allclose(rec.cameras[k + 1].params[:2], [f.fx, f.fy])
    assert {im.camera_id for im in rec.images.values()} == set(range(1, 7))
    assert rec.num_points3D() == 0


@needs_pycolmap
def test_minimal_result_is_a_valid_model(minimal_result, tmp_path):
    write_colmap(minimal_result, tmp_path)
    rec = pycolmap.Reconstruction(str(tmp_path))
    assert rec.num_cameras() == 1 and rec.num_images() == 0
    assert "skew" in (tmp_path / "cameras.txt").read_text()  # the dropped skew is said


def _radial(k1, k2=0.0, fx=800.0, c=(320.0, 240.0)):
    ru = np.linspace(1e-6, 1.0, 2000)
    r = fx * ru * (1 + k1 * ru**2 + k2 * ru**4)
    return model_from_samples(np.array(c), np.r_[0.0, r], np.r_[fx, r / ru])


@needs_pycolmap
@pytest.mark.parametrize(
    ("intr", "dist", "model", "tol"),
    [
        (Intrinsics(800, 800, 320, 240), None, "PINHOLE", 1e-9),
        (Intrinsics(800, 800, 320, 240), _radial(-0.1, 0.02), "FULL_OPENCV", 1e-3),
        # OpenCV distorts in (x / fx, y / fy), the radial model in square pixels: alike for fy/fx = 0.9975
        (Intrinsics(800, 798, 320, 240), _radial(-0.1, 0.02), "FULL_OPENCV", 0.02),
    ],
)
def test_camera_model_projects_like_the_radial_model(intr, dist, model, tol):
    name, params = colmap_camera(intr, dist)
    assert name == model
    cam = pycolmap.Camera(model=name, width=640, height=480, params=params)
    rng = np.random.default_rng(1)
    Xc = np.column_stack([rng.uniform(-0.35, 0.35, (50, 2)), np.ones(50)])
    ours = intr.project(Xc)
    if dist is not None:
        # the pixel at radius r sees the ray of undistorted radius fx r / f(r) (f scaled to f(0) = fx)
        r = np.linspace(0, 420, 4000)
        rho = intr.fx * r / (dist.f(r) * intr.fx / dist.focal)
        d = ours - dist.centre
        ours = dist.centre + d * (np.interp(np.hypot(*d.T), rho, r) / np.hypot(*d.T))[:, None]
    np.testing.assert_allclose(cam.img_from_cam(Xc) - 0.5, ours, atol=tol)


@needs_pycolmap
def test_fisheye_camera_model(tmp_path, minimal_result):
    th = np.linspace(1e-6, 1.5, 2000)
    fish = model_from_samples(
        np.array([320.0, 240.0]), np.r_[0.0, 260 * th], np.r_[260.0, 260 * th / np.tan(th)]
    )
    name, params = colmap_camera(Intrinsics(260, 260, 320, 240), fish)
    assert name == "OPENCV_FISHEYE" and len(params) == 8
    r = dataclasses.replace(minimal_result, intrinsics=Intrinsics(260, 260, 320, 240), distortion=fish)
    write_colmap(r, tmp_path)
    assert pycolmap.Reconstruction(str(tmp_path)).cameras[1].model_name == "OPENCV_FISHEYE"


@needs_pycolmap
def test_our_reader_reads_pycolmaps_own_text(moving_result, tmp_path):
    r = moving_result
    a, b = tmp_path / "ours", tmp_path / "theirs"
    write_colmap(r, a)
    b.mkdir()
    pycolmap.Reconstruction(str(a)).write_text(str(b))  # COLMAP 4's layout, with rigs.txt and frames.txt
    m = read_colmap_model(b)
    assert m.cameras[1].intrinsics == r.intrinsics
    assert m.cameras[1].model == colmap_camera(r.intrinsics, r.distortion)[0]
    posed = [
        n for n, e in zip(r.diagnostics.names, r.diagnostics.rms_per_view, strict=True) if np.isfinite(e)
    ]
    order = [posed.index(im.name) for im in m.images]
    for im, v in zip(m.images, order, strict=True):
        np.testing.assert_allclose(im.R, r.poses[v][0], atol=1e-12)
        np.testing.assert_allclose(im.t, r.poses[v][1], atol=1e-12)
    obs = m.observations()
    cols = m.point_ids - 1
    np.testing.assert_allclose(m.points, r.points[cols], atol=1e-12)
    np.testing.assert_allclose(obs, _posed_observations(r)[order][:, cols], atol=1e-9)


def _model_dir(tmp_path, cameras="1 PINHOLE 64 48 50 50 32.5 24.5\n", images="", points=""):
    for n, text in (("cameras.txt", cameras), ("images.txt", images), ("points3D.txt", points)):
        (tmp_path / n).write_text(text)
    return tmp_path


@pytest.mark.parametrize(
    ("files", "match"),
    [
        ({"cameras": "1 WEIRD 64 48 1 2 3\n"}, "unknown camera model 'WEIRD'"),
        ({"cameras": "1 PINHOLE 64 48 50 x 32 24\n"}, "cameras.txt data line 1: expected numbers"),
        ({"cameras": "1 PINHOLE 64 48 50\n"}, "needs more parameters"),
        ({"images": "1 1 0 0 0 0 0 0 2 a.png\n\n"}, "camera 2 is not in cameras.txt"),
        ({"images": "1 1 0 0 0 0 0 0 1 a.png\n1 2\n"}, "expected triples"),
        ({"images": "1 0 0 0 0 0 0 0 1 a.png\n\n"}, "quaternion is zero"),
        ({"points": "1 0 0 1 128 128\n"}, "points3D.txt data line 1"),
    ],
)
def test_reader_errors(tmp_path, files, match):
    with pytest.raises(InputError, match=match):
        read_colmap_model(_model_dir(tmp_path, **files))


def test_reader_missing_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_colmap_model(tmp_path / "none")
    (tmp_path / "cameras.bin").write_bytes(b"\0")
    with pytest.raises(InputError, match="lacks cameras.txt.*model_converter"):
        read_colmap_model(tmp_path)


def test_reader_image_without_keypoints(tmp_path):
    m = read_colmap_model(_model_dir(tmp_path, images="7 1 0 0 0 1 2 3 1 my image.png\n\n"))
    assert m.images[0].name == "my image.png" and m.images[0].xy.shape == (0, 2)
    np.testing.assert_array_equal(m.images[0].t, [1, 2, 3])
    assert m.cameras[1].intrinsics == Intrinsics(50, 50, 32, 24)


def _database(path, verified):
    db = pycolmap.Database.open(str(path))
    cid = db.write_camera(pycolmap.Camera(model="PINHOLE", width=64, height=48, params=[50, 50, 32, 24]))
    ids = [db.write_image(pycolmap.Image(name=n, camera_id=cid)) for n in ("a.png", "b.png", "c.png")]
    kp = [
        np.array([[1.5, 2.5], [3.5, 4.5], [7.5, 8.5]], np.float32),
        np.array([[10.5, 20.5], [30.5, 40.5]], np.float32),
    ]
    db.write_keypoints(ids[0], kp[0])
    db.write_keypoints(ids[1], kp[1])
    db.write_keypoints(ids[2], kp[1])
    db.write_matches(ids[0], ids[1], np.array([[0, 1], [2, 0]], np.uint32))
    if verified:
        tvg = pycolmap.TwoViewGeometry()
        tvg.inlier_matches = np.array([[2, 0]], np.uint32)
        tvg.config = pycolmap.TwoViewGeometryConfiguration.CALIBRATED
        db.write_two_view_geometry(ids[0], ids[1], tvg)
    db.close()
    return path


@needs_pycolmap
def test_database_matches(tmp_path):
    db = _database(tmp_path / "database.db", verified=False)
    (pair,) = read_colmap_matches(db)
    assert (pair["name1"], pair["name2"]) == ("a.png", "b.png")
    np.testing.assert_array_equal(pair["x1"], [[1, 2], [7, 8]])  # COLMAP's (0.5, 0.5) pixel centre removed
    np.testing.assert_array_equal(pair["x2"], [[30, 40], [10, 20]])


@needs_pycolmap
def test_database_verified_matches(tmp_path):
    db = _database(tmp_path / "database.db", verified=True)
    (pair,) = read_colmap_matches(db)
    np.testing.assert_array_equal(pair["x1"], [[7, 8]])
    assert len(read_colmap_matches(db, verified=False)[0]["x1"]) == 2


def test_database_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_colmap_matches(tmp_path / "none.db")
    (tmp_path / "x.db").write_bytes(b"not a database at all, just bytes" * 10)
    with pytest.raises(InputError, match="is not a COLMAP database"):
        read_colmap_matches(tmp_path / "x.db")


def _lens_variant(result, variant):
    """The real lens result as written (``RADIAL3``: k1, k2, k3, fx = fy: ``FULL_OPENCV``), its k1, k2 alone
    (``RADIAL``), those with a free fy (``OPENCV``), or its k1 alone (``SIMPLE_RADIAL``)."""
    k = result.lens.params
    if variant == "OPENCV":
        i = result.intrinsics
        return dataclasses.replace(
            result, intrinsics=Intrinsics(i.fx, i.fy * 1.004, i.cx, i.cy), lens=LensModel("RADIAL", k[:2])
        )
    if variant == "RADIAL":
        return dataclasses.replace(result, lens=LensModel("RADIAL", k[:2]))
    if variant == "SIMPLE_RADIAL":
        return dataclasses.replace(result, lens=LensModel("SIMPLE_RADIAL", k[:1]))
    return result


@needs_pycolmap
@pytest.mark.parametrize("variant", ["FULL_OPENCV", "RADIAL", "OPENCV", "SIMPLE_RADIAL"])
def test_pycolmap_projects_through_the_lens(webcam_result, variant, tmp_path):
    r = _lens_variant(webcam_result, variant)
    i, k = r.intrinsics, r.lens.params
    write_colmap(r, tmp_path)
    cam = pycolmap.Reconstruction(str(tmp_path)).cameras[1]
    assert cam.model_name == variant
    expected = {
        "RADIAL": [i.fx, i.cx + 0.5, i.cy + 0.5, *k],
        "SIMPLE_RADIAL": [i.fx, i.cx + 0.5, i.cy + 0.5, *k],
        "OPENCV": [i.fx, i.fy, i.cx + 0.5, i.cy + 0.5, *k, 0.0, 0.0],
        "FULL_OPENCV": [i.fx, i.fy, i.cx + 0.5, i.cy + 0.5, *k[:2], 0.0, 0.0, k[-1], 0.0, 0.0, 0.0],
    }[variant]
    np.testing.assert_array_equal(cam.params, expected)
    # the rays of pixels all over the image (corners included), at random depths
    w, h = r.image_size
    grid = np.stack(np.meshgrid(np.linspace(0, w - 1, 21), np.linspace(0, h - 1, 15)), -1).reshape(-1, 2)
    pinhole = undistort_pixels(grid, i.K, k)
    # the lens as estimated reaches every corner; its truncations (k1 alone, k1 and k2) fold back before them
    seen = np.all(np.isfinite(pinhole), axis=1)
    assert seen.mean() > 0.9 and (seen.all() or variant != "FULL_OPENCV")
    grid = grid[seen]
    rays = np.column_stack([pinhole[seen], np.ones(len(grid))]) @ np.linalg.inv(i.K).T
    Xc = rays * np.random.default_rng(2).uniform(1.0, 9.0, (len(grid), 1))
    ours = distort_pixels(i.project(Xc), i.K, k)
    np.testing.assert_allclose(ours, grid, atol=1e-6)
    np.testing.assert_allclose(cam.img_from_cam(Xc) - 0.5, ours, rtol=0, atol=1e-6)  # pixels
    back = read_colmap_model(tmp_path).cameras[1]
    assert back.intrinsics == i and back.lens.params == k
    assert back.lens.model == {"OPENCV": "RADIAL", "FULL_OPENCV": "RADIAL3"}.get(variant, variant)


@needs_pycolmap
def test_pycolmap_reprojects_the_real_tracks_through_the_lens(webcam_result, tmp_path):
    r = webcam_result
    write_colmap(r, tmp_path)
    rec = pycolmap.Reconstruction(str(tmp_path))
    assert rec.num_images() == len(r.poses) == 8 and rec.num_points3D() > 100
    written = np.array([p.error for p in rec.points3D.values()])  # our per-point errors, through the lens
    rec.update_point_3d_errors()  # COLMAP's own, through its RADIAL camera
    theirs = np.array([p.error for p in rec.points3D.values()])
    np.testing.assert_allclose(theirs, written, rtol=1e-9, atol=1e-9)
    assert 0 < rec.compute_mean_reprojection_error() < 0.5  # pixels: the lens explains the tracks
    # the same tracks through a pinhole miss by pixels: the lens is needed
    pinhole = dataclasses.replace(r, lens=LensModel("PINHOLE"))
    write_colmap(pinhole, tmp_path / "pinhole")
    assert pycolmap.Reconstruction(str(tmp_path / "pinhole")).compute_mean_reprojection_error() > 5


def _named(result, names):
    """The real result with its posed views renamed (as the pipeline names files from several folders)."""
    views = [v for v, e in enumerate(result.diagnostics.rms_per_view) if np.isfinite(e)]
    all_names = list(result.diagnostics.names)
    for v, n in zip(views, names, strict=False):
        all_names[v] = n
    used = [all_names[v] for v in views]  # what calibrate records as the views it used
    diagnostics = dataclasses.replace(result.diagnostics, names=tuple(all_names))
    return dataclasses.replace(result, diagnostics=diagnostics, input={**result.input, "used": used})


@needs_pycolmap
def test_names_with_spaces_survive_pycolmap(moving_result, tmp_path):
    # COLMAP reads a name up to its first space: written as-is, all three would be read back as "holiday"
    spaced = ["holiday 1.jpg", "holiday  2.jpg", "holiday\t3 100%.jpg", "holiday%201.jpg"]
    r = _named(moving_result, spaced)
    n = min(len(r.poses), len(spaced))
    write_colmap(r, tmp_path / "ours")
    assert "percent-encoded" in (tmp_path / "ours" / "images.txt").read_text()
    rec = pycolmap.Reconstruction(str(tmp_path / "ours"))
    theirs = sorted(im.name for im in rec.images.values())
    assert len(set(theirs)) == rec.num_images() == len(r.poses)
    assert "holiday%201.jpg" in theirs and "holiday%25201.jpg" in theirs  # a literal %20 stays itself
    # through COLMAP's own writer and back to our reader: the names as they were
    (tmp_path / "theirs").mkdir()
    rec.write_text(str(tmp_path / "theirs"))
    back = [im.name for im in read_colmap_model(tmp_path / "theirs").images]
    assert set(spaced[:n]) <= set(back) and len(set(back)) == len(back)


@needs_pycolmap
def test_same_file_name_in_two_folders(moving_result, tmp_path):
    """Two folders each holding IMG_0001.jpg: the pipeline's names (Source.names) tell them apart, and so do
    images.txt, pycolmap and calibration.json's poses."""
    paths = [tmp_path / f"day{d}" / f"IMG_000{k}.jpg" for d in (1, 2) for k in (1, 2, 3)]
    names = Source("images", tuple(paths)).names
    assert names[:2] == ("day1/IMG_0001.jpg", "day1/IMG_0002.jpg") and names[3] == "day2/IMG_0001.jpg"
    r = _named(moving_result, [names[0], names[3], names[1], names[4]])
    write_colmap(r, tmp_path / "colmap")
    rec = pycolmap.Reconstruction(str(tmp_path / "colmap"))
    got = {im.image_id: im.name for im in rec.images.values()}
    assert (
        got[1] == "day1/IMG_0001.jpg" and got[2] == "day2/IMG_0001.jpg" and len(set(got.values())) == len(got)
    )
    path = write_calibration(r, tmp_path / "calibration.json")
    poses = [p["image"] for p in json.loads(path.read_text())["poses"]]
    assert poses[:2] == ["day1/IMG_0001.jpg", "day2/IMG_0001.jpg"] and len(set(poses)) == len(poses)
    # read back (names from the poses), written again: still apart
    again = colmap_text(read_calibration(path))["images.txt"]
    assert "day1/IMG_0001.jpg" in again and "day2/IMG_0001.jpg" in again


def test_reader_refuses_a_repeated_name(tmp_path):
    images = "1 1 0 0 0 0 0 0 1 a b.png\n\n2 1 0 0 0 0 0 1 1 a%20b.png\n\n"
    with pytest.raises(InputError, match=r"image line 2: image name 'a b.png' repeats image line 1"):
        read_colmap_model(_model_dir(tmp_path, images=images))
