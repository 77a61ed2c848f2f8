"""Reading inputs: files, folders, globs, arrays, video; bad files named in the error or skipped with a warning."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal import InputError
from selfcal.pipeline import iter_frames, read_image, resolve_inputs
from selfcal.pipeline.inputs import image_header_size


@pytest.fixture
def folder(tmp_path, rng):
    for k in range(3):
        img = (rng.random((40, 60, 3)) * 255).astype(np.uint8)
        assert cv2.imwrite(str(tmp_path / f"im{k}.png"), img)
    cv2.imwrite(str(tmp_path / "im3.jpg"), (rng.random((40, 60)) * 255).astype(np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    return tmp_path


def test_folder_glob_and_files_resolve_in_order(folder):
    s = resolve_inputs(folder)
    assert s.kind == "images"
    assert [p.name for p in s.items] == ["im0.png", "im1.png", "im2.png", "im3.jpg"]
    g = resolve_inputs(str(folder / "im*.png"))
    assert [p.name for p in g.items] == ["im0.png", "im1.png", "im2.png"]
    f = resolve_inputs([folder / "im2.png", folder / "im0.png"])
    assert [p.name for p in f.items] == ["im2.png", "im0.png"]


def test_read_image_matches_opencv(folder):
    img = read_image(folder / "im1.png")
    ref = cv2.imread(str(folder / "im1.png"), cv2.IMREAD_GRAYSCALE)
    assert img.dtype == np.uint8 and np.array_equal(img, ref)


def test_float_array_is_scaled_to_uint8():
    a = np.linspace(0, 1, 64 * 64).reshape(64, 64)
    img = read_image(a)
    assert img.dtype == np.uint8 and img.min() == 0 and img.max() == 255


def test_header_size_png_and_jpeg(folder):
    assert image_header_size((folder / "im0.png").read_bytes()) == (60, 40)
    assert image_header_size((folder / "im3.jpg").read_bytes()) == (60, 40)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "empty file"),
        (b"hello, not an image at all", "not a readable image"),
    ],
)
def test_unreadable_file_names_it(tmp_path, content, message):
    p = tmp_path / "bad.png"
    p.write_bytes(content)
    with pytest.raises(InputError, match=rf"bad\.png: {message}"):
        read_image(p)


@pytest.mark.parametrize("name", ["im0.png", "im3.jpg"])
def test_truncated_file_is_refused(folder, tmp_path, name):
    data = (folder / name).read_bytes()
    p = tmp_path / f"cut_{name}"
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=rf"cut_{name}.*truncated"):
        read_image(p)


def test_pixel_limit_checked_from_header(folder):
    with pytest.raises(InputError, match=r"im0\.png: 60x40 = 2400 pixels exceeds the limit of 1000"):
        read_image(folder / "im0.png", max_pixels=1000)


def test_bad_files_skipped_with_warning(folder):
    (folder / "im1.png").write_bytes(b"garbage")
    warnings = []
    frames = list(iter_frames(resolve_inputs(folder), warnings=warnings))
    assert [n.rsplit("/", 1)[-1] for n, _ in frames] == ["im0.png", "im2.png", "im3.jpg"]
    assert len(warnings) == 1 and "im1.png" in warnings[0]
    with pytest.raises(InputError, match="im1.png"):
        list(iter_frames(resolve_inputs(folder), skip_bad=False))


def test_every_and_max_frames(folder):
    names = [n for n, _ in iter_frames(resolve_inputs(folder), every=2)]
    assert [n.rsplit("/", 1)[-1] for n in names] == ["im0.png", "im2.png"]
    assert len(list(iter_frames(resolve_inputs(folder), max_frames=3))) == 3
    with pytest.raises(InputError, match="every"):
        list(iter_frames(resolve_inputs(folder), every=0))


def test_video_frames(tmp_path, rng):
    path = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    assert vw.isOpened()
    for _ in range(7):
        vw.write((rng.random((48, 64, 3)) * 255).astype(np.uint8))
    vw.release()
    s = resolve_inputs(path)
    assert s.kind == "video"
    frames = list(iter_frames(s, every=2, max_frames=3))
    assert [n for n, _ in frames] == ["clip.avi#0", "clip.avi#2", "clip.avi#4"]
    assert frames[0][1].shape == (48, 64)


def test_video_that_will_not_open(tmp_path):
    p = tmp_path / "broken.mp4"
    p.write_bytes(b"\x00" * 100)
    with pytest.raises(InputError, match=r"broken\.mp4: video will not open"):
        list(iter_frames(resolve_inputs(p)))


def test_resolve_errors(tmp_path):
    with pytest.raises(InputError, match="no input"):
        resolve_inputs([])
    with pytest.raises(InputError, match="no such file"):
        resolve_inputs(tmp_path / "missing.png")
    with pytest.raises(InputError, match="matches no file"):
        resolve_inputs(str(tmp_path / "*.png"))
    with pytest.raises(InputError, match="holds no image"):
        resolve_inputs(tmp_path)
    (tmp_path / "m.json").write_text("{}")
    (tmp_path / "a.png").write_bytes(b"x")
    with pytest.raises(InputError, match="must be the only input"):
        resolve_inputs([tmp_path / "m.json", tmp_path / "a.png"])
    with pytest.raises(InputError, match="neither a path nor an image"):
        resolve_inputs([3.5])
