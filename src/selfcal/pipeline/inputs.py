"""Image inputs of the pipeline: files, folders, globs, in-memory arrays and videos, read one frame at a time.

Owns: resolving what the user pointed at (:func:`resolve_inputs`), reading a file safely (:func:`read_file`: regular
files only, with a size limit), reading one image with the checks a user needs (:func:`read_image`: unreadable,
truncated, over the pixel limit from its header -> ``InputError`` naming the file; :func:`image_format` reads the
size from the header of every format OpenCV decodes), and iterating the frames of a set or a video
(:func:`iter_frames`) so that the caller keeps features, never all the images.
"""

from __future__ import annotations

import glob
import os
import re
import stat
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..reasons import Note, Reason
from ..report.views import unique_names

__all__ = [
    "IMAGE_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "MATCH_EXTENSIONS",
    "DEFAULT_MAX_PIXELS",
    "Source",
    "resolve_inputs",
    "read_image",
    "read_file",
    "image_format",
    "image_header_size",
    "FORMAT_NAMES",
    "iter_frames",
]

IMAGE_EXTENSIONS = frozenset(
    {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".pbm", ".pnm", ".webp", ".jp2"}
)
VIDEO_EXTENSIONS = frozenset({".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv"})
MATCH_EXTENSIONS = frozenset({".json", ".csv", ".db"})
#: Default pixel limit per image (about 100 megapixels): larger images are refused before they are decoded.
DEFAULT_MAX_PIXELS = 100_000_000
#: Bytes a pixel may take in an image file (four channels of 32-bit floats, uncompressed): a file larger than
#: this many bytes per allowed pixel (plus :data:`HEADER_BYTES`) is refused before it is read.
MAX_BYTES_PER_PIXEL = 16
#: Room for the metadata of an image file (EXIF, ICC profiles, thumbnails).
HEADER_BYTES = 1 << 24


@dataclass(frozen=True)
class Source:
    """What the user pointed at, resolved.

    ``kind`` is ``"images"`` (``items``: paths or arrays, in order), ``"video"`` (``items``: one path) or
    ``"matches"`` (``items``: one path to a JSON/CSV of correspondences or a COLMAP database/text model).
    """

    kind: str
    items: tuple

    @property
    def names(self) -> tuple[str, ...]:
        """Display names: file names (relative to their shared folder where two folders hold the same
        file name: :func:`selfcal.report.views.unique_names`), or ``frame<k>`` for arrays."""
        unique = iter(unique_names(it for it in self.items if not isinstance(it, np.ndarray)))
        return tuple(
            _name_of(it, k) if isinstance(it, np.ndarray) else next(unique) for k, it in enumerate(self.items)
        )

    def describe(self) -> dict:
        """JSON-ready description for ``CalibrationResult.input``."""
        paths = [str(it) for it in self.items if not isinstance(it, np.ndarray)]
        return {"kind": self.kind, "paths": paths, "count": len(self.items)}


def _name_of(item, k: int) -> str:
    """Display name: the file name (messages stay one short line), ``frame<k>`` for an array."""
    return f"frame{k}" if isinstance(item, np.ndarray) else Path(item).name


_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def _not_regular(mode: int) -> str:
    """What a file that is not a regular file is, in words."""
    return next((what for test, what in _KINDS if test(mode)), "a device")


def read_file(path, *, limit: int, label: str | None = None) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    A FIFO, a device (``/dev/zero``), a socket or a folder is refused without reading from it (the file is
    opened without blocking, so a FIFO with no writer does not hang), and so is a file larger than ``limit``.

    Raises
    ------
    InputError
        The file cannot be opened, is not a regular file or is too large; the message starts with ``label``
        (default: the path).

    Examples
    --------
    >>> read_file("/dev/zero", limit=1000)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: /dev/zero: not a regular file (a device): only files are read
    """
    label = label or os.fspath(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except OSError as exc:
        raise InputError(f"{label}: cannot read file ({exc.strerror or exc})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise InputError(
                f"{label}: not a regular file ({_not_regular(info.st_mode)}): only files are read"
            )
        if info.st_size > limit:
            raise InputError(f"{label}: {info.st_size} bytes exceeds the limit of {limit} bytes")
        chunks, size = [], 0
        while size <= limit:  # the file may grow while it is read: never more than limit + 1 bytes
            chunk = os.read(fd, min(1 << 24, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise InputError(f"{label}: cannot read file ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if size > limit:
        raise InputError(f"{label}: more than {limit} bytes (the file grew while it was read)")
    return b"".join(chunks)


def _is_colmap_text(p: Path) -> bool:
    return p.is_dir() and (p / "cameras.txt").is_file() and (p / "images.txt").is_file()


def _images_in(folder: Path, recursive: bool) -> list[Path]:
    """The image files of ``folder`` sorted by path (its subfolders' too with ``recursive``)."""
    files = folder.rglob("*") if recursive else folder.iterdir()
    return sorted(q for q in files if q.suffix.lower() in IMAGE_EXTENSIONS and q.is_file())


def _no_images(folder: Path, shown: str) -> InputError:
    """The refusal of a folder without images, pointing at ``--recursive`` when its subfolders hold some."""
    inner: set[Path] = set()
    for q in folder.rglob("*"):  # stop at four subfolders: a hint, not an inventory of a large tree
        if q.suffix.lower() in IMAGE_EXTENSIONS and q.is_file():
            inner.add(q.parent)
            if len(inner) > 3:
                break
    if inner:
        shown_inner = sorted(inner)[:3]
        where = ", ".join(str(q.relative_to(folder)) for q in shown_inner) + (
            ", ..." if len(inner) > 3 else ""
        )
        return InputError(
            f"{shown}: folder holds no image files, its subfolders do ({where}): pass recursive=True to read them"
        )
    return InputError(f"{shown}: folder holds no image files ({', '.join(sorted(IMAGE_EXTENSIONS))})")


def resolve_inputs(inputs, *, recursive: bool = False) -> Source:
    """Turn ``inputs`` into a :class:`Source`.

    Parameters
    ----------
    inputs : str, Path, ndarray, or a sequence of them
        Image files, folders (their images, sorted by name), globs (``"shots/*.jpg"``), image arrays
        (``(H, W)`` or ``(H, W, 3)`` uint8/float), one video file, or one correspondence file (``.json``, ``.csv``,
        a COLMAP ``.db`` or a folder holding a COLMAP text model).
    recursive : bool, default False
        Folders give the images of their subfolders too (sorted by path).

    Returns
    -------
    Source

    Raises
    ------
    InputError
        Nothing given, a path that does not exist or is not a regular file or folder (a FIFO, a device), a
        folder without images (the message says so when its subfolders hold some), a glob matching nothing, a
        video or correspondence file mixed with other inputs.

    Examples
    --------
    >>> import numpy as np
    >>> resolve_inputs([np.zeros((4, 4), np.uint8)] * 2).kind
    'images'
    >>> resolve_inputs("/dev/null")
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: /dev/null: not a regular file or folder: only files and folders are read
    """
    if isinstance(inputs, (str, os.PathLike, np.ndarray)):
        inputs = [inputs]
    try:
        inputs = list(inputs)
    except TypeError:
        raise InputError(
            f"images must be paths, a folder, a glob or arrays, got {type(inputs).__name__}"
        ) from None
    if not inputs:
        raise InputError(
            "no input given: pass image files, a folder, a glob, a video or a correspondence file"
        )
    items: list = []
    special: list[tuple[str, Path]] = []
    for it in inputs:
        if isinstance(it, np.ndarray):
            items.append(it)
            continue
        if not isinstance(it, (str, os.PathLike)):
            raise InputError(f"input {it!r} is neither a path nor an image array")
        s = os.fspath(it)
        p = Path(s)
        if any(c in s for c in "*?[") and not p.exists():
            hits = sorted(glob.glob(s, recursive=True))
            if not hits:
                raise InputError(f"glob {s!r} matches no file")
            items.extend(Path(h) for h in hits if Path(h).suffix.lower() in IMAGE_EXTENSIONS)
            continue
        if not p.exists():
            raise InputError(f"{s}: no such file or folder")
        if not (p.is_dir() or p.is_file()):  # a FIFO would block its reader, a device never ends
            raise InputError(f"{s}: not a regular file or folder: only files and folders are read")
        if _is_colmap_text(p):
            special.append(("matches", p))
        elif p.is_dir():
            imgs = _images_in(p, recursive)
            if not imgs:
                raise _no_images(p, s)
            items.extend(imgs)
        elif p.suffix.lower() in VIDEO_EXTENSIONS:
            special.append(("video", p))
        elif p.suffix.lower() in MATCH_EXTENSIONS:
            special.append(("matches", p))
        else:
            items.append(p)  # read_image says plainly if it is not an image
    if special:
        if len(special) > 1 or items:
            raise InputError(
                f"{special[0][1]}: a video or correspondence file must be the only input, got {len(inputs)} inputs"
            )
        return Source(special[0][0], (special[0][1],))
    if not items:
        raise InputError("the inputs hold no image files")
    return Source("images", tuple(items))


def _u(data: bytes, fmt: str, at: int) -> tuple:
    """``struct.unpack_from`` that reads past the end as a short header (``None``), not an exception."""
    try:
        return struct.unpack_from(fmt, data, at)
    except struct.error:
        return None


def _png(data: bytes):
    return _u(data, ">II", 16) if data[12:16] == b"IHDR" else None


def _jpeg(data: bytes):
    i = 2
    while i + 9 < len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker in (0xD8, 0x01, 0xFF) or 0xD0 <= marker <= 0xD7:
            i += 1 if marker == 0xFF else 2  # fill bytes, markers without a length
            continue
        (seg,) = _u(data, ">H", i + 2)
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # a start of frame: SOF0..SOF15
            h, w = _u(data, ">HH", i + 5)
            return w, h
        i += 2 + seg
    return None


def _bmp(data: bytes):
    head = _u(data, "<I", 14)
    if head is None:
        return None
    if head[0] == 12:  # BITMAPCOREHEADER: 16-bit sizes
        return _u(data, "<HH", 18)
    wh = _u(data, "<ii", 18)  # BITMAPINFOHEADER and later: a negative height is a top-down image
    return None if wh is None else (abs(wh[0]), abs(wh[1]))


def _tiff(data: bytes):
    """The first IFD's ImageWidth (256) and ImageLength (257): the page OpenCV decodes (TIFF and BigTIFF)."""
    e = "<" if data[:2] == b"II" else ">"
    big = _u(data, e + "H", 2) == (43,)
    if big:
        at = _u(data, e + "Q", 8)
        entry, count_fmt, cell = 20, "Q", 12
    else:
        at = _u(data, e + "I", 4)
        entry, count_fmt, cell = 12, "H", 8
    if at is None:
        return None
    n = _u(data, e + count_fmt, at[0])
    if n is None:
        return None
    sizes = {}
    start = at[0] + (8 if big else 2)
    for k in range(min(n[0], 4096)):
        tag = _u(data, e + "HH", start + k * entry)
        if tag is None:
            return None
        if tag[0] in (256, 257):
            fmt = {3: "H", 4: "I", 16: "Q"}.get(tag[1])
            value = None if fmt is None else _u(data, e + fmt, start + k * entry + cell)
            if value is None:
                return None
            sizes[tag[0]] = value[0]
    return (sizes[256], sizes[257]) if len(sizes) == 2 else None


def _webp(data: bytes):
    chunk = data[12:16]
    if chunk == b"VP8 ":  # lossy: 14-bit sizes after the frame tag and start code
        wh = _u(data, "<HH", 26)
        return None if wh is None else (wh[0] & 0x3FFF, wh[1] & 0x3FFF)
    if chunk == b"VP8L":  # lossless: 14 bits each of width - 1 and height - 1
        bits = _u(data, "<I", 21)
        return None if bits is None else ((bits[0] & 0x3FFF) + 1, ((bits[0] >> 14) & 0x3FFF) + 1)
    if chunk == b"VP8X":  # extended: 24 bits each of the canvas width - 1 and height - 1
        if len(data) < 30:
            return None
        return int.from_bytes(data[24:27], "little") + 1, int.from_bytes(data[27:30], "little") + 1
    return None


def _netpbm(data: bytes):
    """PBM/PGM/PPM (P1-P6) and PFM: width and height are the first two numbers, comments skipped; PAM (P7):
    the WIDTH and HEIGHT lines."""
    head = data[2:4096]
    if data[:2] == b"P7":
        found = dict(re.findall(rb"^\s*(WIDTH|HEIGHT)\s+(\d+)", head, re.M))
        return (int(found[b"WIDTH"]), int(found[b"HEIGHT"])) if len(found) == 2 else None
    numbers = re.findall(rb"\d+", re.sub(rb"#[^\n\r]*", b" ", head))
    return (int(numbers[0]), int(numbers[1])) if len(numbers) >= 2 else None


def _hdr(data: bytes):
    """Radiance HDR: the resolution line after the header's empty line, e.g. ``-Y 480 +X 640``."""
    m = re.search(rb"\n\n([-+])([XY]) (\d+) ([-+])([XY]) (\d+)", data[:65536])
    if m is None:
        return None
    first, second = int(m.group(3)), int(m.group(6))
    return (second, first) if m.group(2) == b"Y" else (first, second)


def _gif(data: bytes):
    return _u(data, "<HH", 6)  # the logical screen, the canvas every frame is drawn on


def _sun(data: bytes):
    return _u(data, ">II", 4)


def _jp2(data: bytes):
    """JPEG 2000: the ``ihdr`` box of a JP2 file (height, then width) or the SIZ marker of a raw codestream."""
    if data[:4] == b"\xff\x4f\xff\x51":
        siz = _u(data, ">IIII", 8)  # Xsiz, Ysiz, XOsiz, YOsiz
        return None if siz is None else (siz[0] - siz[2], siz[1] - siz[3])
    at = data.find(b"ihdr", 0, 65536)
    hw = None if at < 0 else _u(data, ">II", at + 4)
    return None if hw is None else (hw[1], hw[0])


def _avif(data: bytes):
    """AVIF (ISO BMFF): the largest ``ispe`` (image spatial extent) property, a grid's full size included."""
    sizes = [_u(data, ">II", m.start() + 8) for m in re.finditer(rb"ispe", data[: 1 << 20])]
    sizes = [s for s in sizes if s is not None]
    return max(sizes, key=lambda s: s[0] * s[1]) if sizes else None


def _exr(data: bytes):
    """OpenEXR: the ``dataWindow`` attribute (a box2i: xMin, yMin, xMax, yMax)."""
    at = data.find(b"dataWindow\x00box2i\x00", 0, 65536)
    box = None if at < 0 else _u(data, "<iiii", at + 21)
    return None if box is None else (box[2] - box[0] + 1, box[3] - box[1] + 1)


#: Each format OpenCV decodes, by its leading bytes: its name and how its header gives (width, height).
_FORMATS = (
    (b"\x89PNG\r\n\x1a\n", "PNG", _png),
    (b"\xff\xd8", "JPEG", _jpeg),
    (b"BM", "BMP", _bmp),
    (b"II*\x00", "TIFF", _tiff),
    (b"MM\x00*", "TIFF", _tiff),
    (b"II+\x00", "TIFF", _tiff),
    (b"MM\x00+", "TIFF", _tiff),
    (re.compile(rb"RIFF....WEBP", re.S), "WebP", _webp),
    (re.compile(rb"P[1-7Ff]\s"), "PNM", _netpbm),
    (re.compile(rb"#\?(RADIANCE|RGBE)"), "HDR", _hdr),
    (re.compile(rb"GIF8[79]a"), "GIF", _gif),
    (b"\x59\xa6\x6a\x95", "Sun raster", _sun),
    (b"\x00\x00\x00\x0cjP  \r\n\x87\n", "JPEG 2000", _jp2),
    (b"\xff\x4f\xff\x51", "JPEG 2000", _jp2),
    (re.compile(rb"....ftyp(avif|avis)", re.S), "AVIF", _avif),
    (b"\x76\x2f\x31\x01", "OpenEXR", _exr),
)
#: The formats whose size selfcal reads from the header (the only ones it decodes), for messages.
FORMAT_NAMES = tuple(dict.fromkeys(name for _, name, _ in _FORMATS))


def image_format(data: bytes) -> tuple[str, tuple[int, int] | None] | None:
    """``(format name, (width, height) or None)`` from the leading bytes, without decoding; ``None`` for a
    format selfcal does not read. The size is ``None`` when the header is cut short or malformed.

    Examples
    --------
    >>> image_format(b"BM" + bytes(12) + (40).to_bytes(4, "little") + (640).to_bytes(4, "little")
    ...              + (-480).to_bytes(4, "little", signed=True))
    ('BMP', (640, 480))
    >>> image_format(b"P5 30 20 255 ")
    ('PNM', (30, 20))
    """
    for magic, name, size_of in _FORMATS:
        if magic.match(data) if isinstance(magic, re.Pattern) else data.startswith(magic):
            size = size_of(data)
            if size is None:
                return name, None
            return name, (int(size[0]), int(size[1]))
    return None


def image_header_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from the header of any format :func:`read_image` decodes (:data:`FORMAT_NAMES`)
    without decoding, or ``None`` for another format or a header cut short."""
    found = image_format(data)
    return None if found is None else found[1]


def _truncation(data: bytes) -> str | None:
    """Why a PNG/JPEG byte string is incomplete (decoders fill missing rows with grey instead of failing)."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and b"IEND" not in data[-16:]:
        return "truncated PNG (no IEND chunk)"
    if data[:2] == b"\xff\xd8" and b"\xff\xd9" not in data[-32:]:
        return "truncated JPEG (no end-of-image marker)"
    return None


def _to_gray(img: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = (
            cv2.cvtColor(np.ascontiguousarray(a[..., :3]), cv2.COLOR_BGR2GRAY)
            if a.dtype == np.uint8
            else a.mean(2)
        )
    if a.ndim != 2 or min(a.shape) < 8:
        raise InputError(f"{name}: not an image of at least 8x8 pixels (array shape {a.shape})")
    if a.dtype != np.uint8:
        a = np.asarray(a, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise InputError(f"{name}: image contains NaN or infinite values")
        hi = 1.0 if a.max() <= 1.0 else (255.0 if a.max() <= 255.0 else float(a.max()))
        a = np.clip(np.rint(a * (255.0 / hi)), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(a)


def read_image(item, *, max_pixels: int = DEFAULT_MAX_PIXELS, name: str | None = None) -> np.ndarray:
    """Read one image as a grayscale ``(H, W)`` uint8 array.

    Parameters
    ----------
    item : str, Path or ndarray
        A file path (any format OpenCV decodes) or an image array (uint8, or float in [0, 1] or [0, 255]).
    max_pixels : int, default :data:`DEFAULT_MAX_PIXELS`
        Images with more pixels are refused, from the header, before they are decoded; so is a file larger
        than :data:`MAX_BYTES_PER_PIXEL` bytes per allowed pixel. Only the formats whose header gives the size
        are decoded (:data:`FORMAT_NAMES`: every format OpenCV reads).
    name : str, optional
        Name used in error messages (default: the path).

    Raises
    ------
    InputError
        The file cannot be read, is not a regular file (a FIFO, a device), is not an image, is truncated, or
        is larger than ``max_pixels``; the message starts with the file name.

    Examples
    --------
    >>> import numpy as np
    >>> read_image(np.full((16, 16, 3), 200, np.uint8)).shape
    (16, 16)
    """
    label = name or (_name_of(item, 0) if not isinstance(item, np.ndarray) else "image array")
    if isinstance(item, np.ndarray):
        img = _to_gray(item, label)
    else:
        data = read_file(item, limit=MAX_BYTES_PER_PIXEL * max_pixels + HEADER_BYTES, label=label)
        if not data:
            raise InputError(f"{label}: empty file")
        found = image_format(data)
        if found is None:
            raise InputError(
                f"{label}: not a readable image (unknown format; read: {', '.join(FORMAT_NAMES)})"
            )
        kind, size = found
        if size is None:
            raise InputError(f"{label}: not a readable image ({kind} header cut short or malformed)")
        if size[0] < 1 or size[1] < 1:
            raise InputError(
                f"{label}: not a readable image ({kind} header gives {size[0]}x{size[1]} pixels)"
            )
        if size[0] * size[1] > max_pixels:
            raise InputError(
                f"{label}: {size[0]}x{size[1]} = {size[0] * size[1]} pixels exceeds the limit of {max_pixels}"
            )
        why = _truncation(data)
        if why:
            raise InputError(f"{label}: {why}")
        try:
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
        except cv2.error as exc:
            raise InputError(f"{label}: not a readable image ({str(exc).strip().splitlines()[-1]})") from None
        if img is None or img.size == 0:
            raise InputError(f"{label}: not a readable image (unknown format or corrupt data)")
        img = _to_gray(img, label)
    if img.shape[0] * img.shape[1] > max_pixels:
        raise InputError(f"{label}: {img.shape[1]}x{img.shape[0]} pixels exceeds the limit of {max_pixels}")
    return img


def iter_frames(
    source: Source,
    *,
    every: int = 1,
    max_frames: int | None = None,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    skip_bad: bool = True,
    warnings: list | None = None,
) -> Iterator[tuple[str, np.ndarray]]:
    """Yield ``(name, gray uint8 image)`` for each frame, one at a time.

    Parameters
    ----------
    source : Source
        From :func:`resolve_inputs` (kind ``"images"`` or ``"video"``).
    every : int, default 1
        Keep one frame (or image) in ``every``.
    max_frames : int, optional
        Stop after this many frames.
    max_pixels : int
        Pixel limit per image (see :func:`read_image`).
    skip_bad : bool, default True
        Skip unreadable images with a message appended to ``warnings``; ``False`` raises on the first.
    warnings : list, optional
        Receives one :class:`~selfcal.reasons.Note` (``Reason.SKIPPED_INPUT``) per skipped file.

    Raises
    ------
    InputError
        Bad ``every``/``max_frames``, a video that will not open, or a bad image with ``skip_bad=False``.
    """
    if not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"every must be a positive integer, got {every!r}")
    if max_frames is not None and (not isinstance(max_frames, (int, np.integer)) or max_frames < 1):
        raise InputError(f"max_frames must be a positive integer, got {max_frames!r}")
    if source.kind == "video":
        yield from _iter_video(source.items[0], every, max_frames, max_pixels)
        return
    if source.kind != "images":
        raise InputError(f"{source.items[0]}: a correspondence file has no frames to read")
    count = 0
    names = source.names
    for k, item in enumerate(source.items[::every]):
        if max_frames is not None and count >= max_frames:
            return
        name = names[k * every]
        try:
            img = read_image(item, max_pixels=max_pixels, name=name)
        except InputError as exc:
            if not skip_bad:
                raise
            if warnings is not None:
                warnings.append(Note(Reason.SKIPPED_INPUT, f"skipped {exc}"))
            continue
        count += 1
        yield name, img


def _iter_video(path: Path, every: int, max_frames: int | None, max_pixels: int):
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise InputError(f"{path}: video will not open (unknown codec or not a video)")
        k = count = 0
        while max_frames is None or count < max_frames:
            ok, frame = cap.read()
            if not ok or frame is None:
                break
            if k % every == 0:
                img = read_image(frame, max_pixels=max_pixels, name=f"{path.name}#{k}")
                count += 1
                yield f"{path.name}#{k}", img
            k += 1
        if count == 0:
            raise InputError(f"{path}: video holds no readable frame")
    finally:
        cap.release()
