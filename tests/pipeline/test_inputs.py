"""Reading inputs: files, folders, globs, arrays, video; bad files named in the error or skipped with a warning."""

from __future__ import annotations

import os
import struct
import time

import cv2
import numpy as np
import pytest

from selfcal import InputError
from selfcal.pipeline import iter_frames, read_image, resolve_inputs
from selfcal.pipeline.inputs import HEADER_BYTES, image_format, image_header_size, read_file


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


def _encoded(ext, rng, params=()):
    img = (rng.random((20, 30, 3)) * 255).astype(np.uint8)
    if ext in (".pgm", ".pbm"):
        img = img[..., 0]
    if ext == ".pfm":
        img = img.astype(np.float32) / 255
    ok, buf = cv2.imencode(ext, img, list(params))
    assert ok
    return bytes(buf)


@pytest.mark.parametrize(
    "ext, params, kind",
    [
        (".bmp", (), "BMP"),
        (".tif", (), "TIFF"),
        (".webp", (), "WebP"),
        (".webp", (cv2.IMWRITE_WEBP_QUALITY, 101), "WebP"),  # lossless: VP8L
        (".pgm", (), "PNM"),
        (".ppm", (), "PNM"),
        (".pbm", (), "PNM"),
        (".pam", (), "PNM"),
        (".pfm", (), "PNM"),
        (".gif", (), "GIF"),
        (".hdr", (), "HDR"),
        (".sr", (), "Sun raster"),
        (".avif", (), "AVIF"),
        (".jpg", (cv2.IMWRITE_JPEG_PROGRESSIVE, 1), "JPEG"),
    ],
)
def test_header_size_of_every_format_opencv_writes(tmp_path, rng, ext, params, kind):
    data = _encoded(ext, rng, params)
    assert image_format(data) == (kind, (30, 20))
    p = tmp_path / f"x{ext}"
    p.write_bytes(data)
    assert read_image(p).shape == (20, 30)


def test_header_size_jpeg2000(rng):
    img = (rng.random((200, 300)) * 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jp2", img)
    assert ok and image_format(bytes(buf)) == ("JPEG 2000", (300, 200))


def _bombs():
    """Tiny files whose headers claim 30000 x 30000 pixels (WebP's VP8 and VP8L: their 14-bit maximum)."""
    n = 30000
    rle8 = struct.pack("<IiiHHIIiiII", 40, n, n, 1, 8, 1, 2, 2835, 2835, 256, 0)
    bmp = b"BM" + struct.pack("<IHHI", 1080, 0, 0, 1078) + rle8 + bytes(1024) + b"\x00\x01"
    ifd = struct.pack("<H", 2) + struct.pack("<HHII", 256, 4, 1, n) + struct.pack("<HHII", 257, 4, 1, n)
    ifd_be = (
        struct.pack(">H", 2) + struct.pack(">HHIHH", 256, 3, 1, n, 0) + struct.pack(">HHIHH", 257, 3, 1, n, 0)
    )
    big = struct.pack("<Q", 2) + struct.pack("<HHQQ", 256, 16, 1, n) + struct.pack("<HHQQ", 257, 16, 1, n)
    vp8x = b"VP8X" + struct.pack("<I", 10) + bytes(4) + (n - 1).to_bytes(3, "little") * 2
    vp8l = b"VP8L" + struct.pack("<I", 5) + b"\x2f" + struct.pack("<I", 16383 | 16383 << 14)
    vp8 = b"VP8 " + struct.pack("<I", 10) + b"\x00\x00\x00\x9d\x01\x2a" + struct.pack("<HH", 16383, 16383)
    jp2 = b"\x00\x00\x00\x0cjP  \r\n\x87\n" + b"\x00\x00\x00\x14ftypjp2 " + bytes(4) + b"jp2 "
    jp2 += b"\x00\x00\x00\x2djp2h\x00\x00\x00\x16ihdr" + struct.pack(">IIHBBBB", n, n, 1, 7, 7, 0, 0)
    return {
        "PNG": b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + struct.pack(">II", n, n) + b"\x08\x00\x00\x00\x00",
        "JPEG": b"\xff\xd8\xff\xc0\x00\x11\x08" + struct.pack(">HH", n, n) + bytes(12),
        "BMP (RLE8, 1 KB)": bmp,
        "TIFF": b"II*\x00" + struct.pack("<I", 8) + ifd + bytes(4),
        "TIFF (big-endian, SHORT)": b"MM\x00*" + struct.pack(">I", 8) + ifd_be + bytes(4),
        "BigTIFF": b"II+\x00" + struct.pack("<HHQ", 8, 0, 16) + big + bytes(8),
        "WebP VP8X": b"RIFF" + struct.pack("<I", 30) + b"WEBP" + vp8x,
        "WebP VP8L": b"RIFF" + struct.pack("<I", 30) + b"WEBP" + vp8l,
        "WebP VP8": b"RIFF" + struct.pack("<I", 30) + b"WEBP" + vp8,
        "PGM": b"P5\n# made by hand\n30000 30000\n255\n" + bytes(64),
        "PAM": b"P7\nWIDTH 30000\nHEIGHT 30000\nDEPTH 1\nMAXVAL 255\nENDHDR\n" + bytes(64),
        "PFM": b"Pf\n30000 30000\n-1\n" + bytes(64),
        "GIF": b"GIF89a" + struct.pack("<HH", n, n) + b"\xf7\x00\x00" + bytes(64),
        "HDR": b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 30000 +X 30000\n" + bytes(64),
        "Sun raster": b"\x59\xa6\x6a\x95" + struct.pack(">IIII", n, n, 8, 0) + bytes(64),
        "JPEG 2000": jp2,
        "JPEG 2000 codestream": b"\xff\x4f\xff\x51" + struct.pack(">HHIIII", 41, 0, n, n, 0, 0) + bytes(32),
        "AVIF": b"\x00\x00\x00\x1cftypavif"
        + bytes(16)
        + b"\x00\x00\x00\x14ispe"
        + bytes(4)
        + struct.pack(">II", n, n),
        "OpenEXR": b"\x76\x2f\x31\x01\x02\x00\x00\x00dataWindow\x00box2i\x00"
        + struct.pack("<Iiiii", 16, 0, 0, n - 1, n - 1),
    }


@pytest.mark.parametrize("kind", sorted(_bombs()))
def test_crafted_header_is_refused_before_decoding(tmp_path, monkeypatch, kind):
    data = _bombs()[kind]
    p = tmp_path / "bomb.img"
    p.write_bytes(data)

    def never(*_a, **_k):  # pragma: no cover - the point of the test is that it is not reached
        raise AssertionError("decoded before the size was checked")

    monkeypatch.setattr(cv2, "imdecode", never)
    with pytest.raises(
        InputError,
        match=r"bomb\.img: (30000x30000 = 900000000|16383x16383 = 268402689|16384x16384 = 268435456) pixels exceeds the limit of 100000000",
    ):
        read_image(p)


def test_unknown_format_and_cut_header_are_refused(tmp_path):
    p = tmp_path / "x.png"
    p.write_bytes(b"\x00\x01 some format selfcal does not read")
    with pytest.raises(
        InputError, match=r"x\.png: not a readable image \(unknown format; read: PNG, JPEG, BMP"
    ):
        read_image(p)
    p.write_bytes(b"BM\x00")
    with pytest.raises(InputError, match=r"x\.png: not a readable image \(BMP header cut short"):
        read_image(p)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_fifo_and_devices_are_refused_without_reading(tmp_path):
    fifo = tmp_path / "frame.jpg"
    os.mkfifo(fifo)  # no writer: reading it would block for ever
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=r"frame\.jpg: not a regular file \(a FIFO"):
        read_image(fifo)
    with pytest.raises(InputError, match=r"frame\.jpg: not a regular file or folder"):
        resolve_inputs([fifo, tmp_path / "other.png"])
    with pytest.raises(InputError, match=r"zero: not a regular file \(a device\)"):
        read_image("/dev/zero")  # endless: read until memory runs out, before
    (tmp_path / "sub").mkdir()
    with pytest.raises(InputError, match=r"sub: not a regular file \(a folder\)"):
        read_file(tmp_path / "sub", limit=10)
    assert time.perf_counter() - t0 < 5


def test_file_size_limit(tmp_path):
    p = tmp_path / "big.bin"
    p.write_bytes(bytes(2000))
    assert len(read_file(p, limit=2000)) == 2000
    with pytest.raises(InputError, match=r"big\.bin: 2000 bytes exceeds the limit of 1999 bytes"):
        read_file(p, limit=1999)
    # an image file larger than 16 bytes a pixel allowed (plus room for metadata) is not read
    p.write_bytes(bytes(HEADER_BYTES + 17))
    with pytest.raises(
        InputError, match=rf"big\.bin: {HEADER_BYTES + 17} bytes exceeds the limit of {HEADER_BYTES + 16}"
    ):
        read_image(p, max_pixels=1)


def test_subfolders_are_read_with_recursive(tmp_path, rng):
    for sub in ("cam0", "cam1/deeper"):
        (tmp_path / sub).mkdir(parents=True)
        for k in range(2):
            cv2.imwrite(str(tmp_path / sub / f"im{k}.png"), (rng.random((20, 20)) * 255).astype(np.uint8))
    with pytest.raises(
        InputError,
        match=r"holds no image files, its subfolders do \(cam0, cam1/deeper\): pass recursive=True",
    ):
        resolve_inputs(tmp_path)
    s = resolve_inputs(tmp_path, recursive=True)
    assert [str(p.relative_to(tmp_path)) for p in s.items] == [
        "cam0/im0.png",
        "cam0/im1.png",
        "cam1/deeper/im0.png",
        "cam1/deeper/im1.png",
    ]
