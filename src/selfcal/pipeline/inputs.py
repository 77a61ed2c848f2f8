"""Image inputs of the pipeline: files, folders, globs, in-memory arrays and videos, read one frame at a time.

Owns: resolving what the user pointed at (:func:`resolve_inputs`), reading one image with the checks a user needs
(:func:`read_image`: unreadable, truncated, over the pixel limit -> ``InputError`` naming the file), and iterating
the frames of a set or a video (:func:`iter_frames`) so that the caller keeps features, never all the images.
"""

from __future__ import annotations

import glob
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..reasons import Note, Reason

__all__ = [
    "IMAGE_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "MATCH_EXTENSIONS",
    "DEFAULT_MAX_PIXELS",
    "Source",
    "resolve_inputs",
    "read_image",
    "image_header_size",
    "iter_frames",
]

IMAGE_EXTENSIONS = frozenset(
    {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".pbm", ".pnm", ".webp", ".jp2"}
)
VIDEO_EXTENSIONS = frozenset({".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv"})
MATCH_EXTENSIONS = frozenset({".json", ".csv", ".db"})
#: Default pixel limit per image (about 100 megapixels): larger images are refused before they are decoded.
DEFAULT_MAX_PIXELS = 100_000_000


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
        """Display names: file names, or ``frame<k>`` for arrays."""
        return tuple(_name_of(it, k) for k, it in enumerate(self.items))

    def describe(self) -> dict:
        """JSON-ready description for ``CalibrationResult.input``."""
        paths = [str(it) for it in self.items if not isinstance(it, np.ndarray)]
        return {"kind": self.kind, "paths": paths, "count": len(self.items)}


def _name_of(item, k: int) -> str:
    """Display name: the file name (messages stay one short line), ``frame<k>`` for an array."""
    return f"frame{k}" if isinstance(item, np.ndarray) else Path(item).name


def _is_colmap_text(p: Path) -> bool:
    return p.is_dir() and (p / "cameras.txt").is_file() and (p / "images.txt").is_file()


def resolve_inputs(inputs) -> Source:
    """Turn ``inputs`` into a :class:`Source`.

    Parameters
    ----------
    inputs : str, Path, ndarray, or a sequence of them
        Image files, folders (their images, sorted by name), globs (``"shots/*.jpg"``), image arrays
        (``(H, W)`` or ``(H, W, 3)`` uint8/float), one video file, or one correspondence file (``.json``, ``.csv``,
        a COLMAP ``.db`` or a folder holding a COLMAP text model).

    Returns
    -------
    Source

    Raises
    ------
    InputError
        Nothing given, a path that does not exist, a folder without images, a glob matching nothing, a video or
        correspondence file mixed with other inputs.

    Examples
    --------
    >>> import numpy as np
    >>> resolve_inputs([np.zeros((4, 4), np.uint8)] * 2).kind
    'images'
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
        if _is_colmap_text(p):
            special.append(("matches", p))
        elif p.is_dir():
            imgs = sorted(q for q in p.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_EXTENSIONS)
            if not imgs:
                raise InputError(f"{s}: folder holds no image files ({', '.join(sorted(IMAGE_EXTENSIONS))})")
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


def image_header_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG or JPEG header without decoding, or ``None`` for other formats."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24:
        w, h = struct.unpack(">II", data[16:24])
        return int(w), int(h)
    if data[:2] == b"\xff\xd8":
        i = 2
        while i + 9 < len(data):
            if data[i] != 0xFF:
                return None
            marker = data[i + 1]
            if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                i += 2
                continue
            seg = struct.unpack(">H", data[i + 2 : i + 4])[0]
            if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                h, w = struct.unpack(">HH", data[i + 5 : i + 9])
                return int(w), int(h)
            i += 2 + seg
    return None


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
        Images with more pixels are refused (checked from the header for PNG/JPEG, before decoding).
    name : str, optional
        Name used in error messages (default: the path).

    Raises
    ------
    InputError
        The file cannot be read, is not an image, is truncated, or is larger than ``max_pixels``; the message
        starts with the file name.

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
        try:
            data = Path(item).read_bytes()
        except OSError as exc:
            raise InputError(f"{label}: cannot read file ({exc.strerror or exc})") from None
        if not data:
            raise InputError(f"{label}: empty file")
        size = image_header_size(data)
        if size is not None and size[0] * size[1] > max_pixels:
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
    for k, item in enumerate(source.items[::every]):
        if max_frames is not None and count >= max_frames:
            return
        name = _name_of(item, k * every)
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
