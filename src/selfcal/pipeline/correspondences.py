"""Correspondences made elsewhere, for users with their own matcher: a JSON or CSV file of matches (or tracks), read
by :func:`read_correspondences` into :class:`Correspondences` — keypoints per view plus index matches per pair, the
same layout the image path produces, so the rest of the pipeline is shared. A COLMAP database or text model is read
by ``selfcal.io``'s COLMAP reader.

JSON layout (pixels, OpenCV convention)::

    {"image_size": [W, H], "views": ["a.jpg", "b.jpg", ...],          # "views" optional
     "matches": [{"i": 0, "j": 1, "x1": [[x, y], ...], "x2": [[x, y], ...]}, ...]}
    or {"image_size": [W, H], "tracks": [[[x, y] or null for each view], ...]}   # one entry per scene point

CSV layout: a header ``i,j,x1,y1,x2,y2`` and one match per row; the image size from a comment line
``# image_size: W H`` or the ``image_size`` argument.

Every malformed file is refused with one ``InputError`` naming the file and the entry (``matches[3].x1[17]``,
``tracks[5][2]``, ``line 12``): a point outside its image (``-0.5 .. W - 0.5`` with half a pixel of slack), a view
index out of range (without a ``views`` list the views are numbered 0..n-1 without gaps), a row with another
number of columns, a non-integer view index, a file larger than :data:`MAX_FILE_BYTES`. The ``image_size``
argument is used only when the file does not state a size; where it does, the two must agree.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import read_colmap_matches, read_colmap_model
from .inputs import read_file

__all__ = [
    "Correspondences",
    "read_correspondences",
    "from_pair_coordinates",
    "from_tracks",
    "MAX_FILE_BYTES",
]

#: Correspondence files larger than this (256 MiB) are refused before they are read.
MAX_FILE_BYTES = 1 << 28
#: The longest image side accepted (pixels).
MAX_SIDE = 1 << 20
#: Points may lie this far (pixels) beyond the edges of the image's outer pixels (``-0.5`` and ``W - 0.5``).
SLACK = 0.5
CSV_COLUMNS = ("i", "j", "x1", "y1", "x2", "y2")


@dataclass(frozen=True)
class Correspondences:
    """``keypoints[v]`` (N_v, 2) pixels, ``matches[(i, j)]`` (M, 2) index pairs, ``names`` per view and
    ``image_size`` (W, H)."""

    keypoints: list
    matches: dict
    names: tuple
    image_size: tuple[int, int]

    @property
    def n_views(self) -> int:
        return len(self.keypoints)


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _size(value, where: str) -> tuple[int, int]:
    """``(W, H)`` as two integers of 8 to :data:`MAX_SIDE` pixels; ``where`` names the value in messages."""
    try:
        w, h = value
    except (TypeError, ValueError):
        raise InputError(f"{where} must be [width, height], got {value!r}") from None
    if isinstance(w, (float, np.floating)) and float(w).is_integer():
        w = int(w)
    if isinstance(h, (float, np.floating)) and float(h).is_integer():
        h = int(h)
    if not (_is_int(w) and _is_int(h)):
        raise InputError(f"{where} must be two integers [width, height], got {value!r}")
    if not (8 <= w <= MAX_SIDE and 8 <= h <= MAX_SIDE):
        raise InputError(f"{where} must be 8 to {MAX_SIDE} pixels a side, got {w}x{h}")
    return int(w), int(h)


def _agreed_size(stated, given, path, how: str) -> tuple[int, int]:
    """The image size the file ``path`` states, checked against the ``image_size`` argument (used when the
    file states none); ``how`` says how the file would state it."""
    if stated is None:
        if given is None:
            raise InputError(f"{path}: image size unknown: add {how} or pass image_size=(W, H)")
        return _size(given, "image_size")
    size = _size(stated, f"{path}: image_size")
    if given is not None and _size(given, "image_size") != size:
        w, h = _size(given, "image_size")
        raise InputError(
            f"{path}: the file gives the image size {size[0]}x{size[1]}, image_size=({w}, {h}) says {w}x{h}: "
            "correct one of them (or leave image_size out)"
        )
    return size


def _outside(x: np.ndarray, size) -> np.ndarray:
    """Rows of ``x`` (N, 2) that are not finite or lie outside the image (with :data:`SLACK`)."""
    lo = -0.5 - SLACK
    with np.errstate(invalid="ignore"):
        inside = (x[:, 0] >= lo) & (x[:, 1] >= lo) & (x[:, 0] <= size[0] - 0.5 + SLACK)
        inside &= x[:, 1] <= size[1] - 0.5 + SLACK
    return np.nonzero(~inside)[0]


def _check_inside(x: np.ndarray, size, where, rows=None) -> None:
    """Refuse the first point of ``x`` outside the image; ``where(r)`` names row ``r`` (or ``rows[r]``'s)."""
    bad = _outside(x, size)
    if len(bad):
        r = int(bad[0])
        px, py = x[r]
        raise InputError(
            f"{where(r if rows is None else rows[r])}: point ({px:.6g}, {py:.6g}) is not inside the "
            f"{size[0]}x{size[1]} image (x from -0.5 to {size[0] - 0.5:g}, y to {size[1] - 0.5:g}, pixels)"
        )


def _is_xy(p) -> bool:
    """A JSON point: a list of two finite numbers (JSON's NaN and Infinity are numbers to Python)."""
    return (
        isinstance(p, list)
        and len(p) == 2
        and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in p)
    )


def _points(a, where: str, size) -> np.ndarray:
    """A JSON list ``[[x, y], ...]`` as a finite (N, 2) array inside the image, or an error naming the row."""
    if not isinstance(a, list):
        raise InputError(f"{where}: points must be a list of [x, y], got {type(a).__name__}")
    if not a:
        return np.zeros((0, 2))
    for r, p in enumerate(a):
        if not _is_xy(p):
            raise InputError(
                f"{where}[{r}]: a point must be [x, y] (two finite numbers), got {json.dumps(p)[:40]}"
            )
    x = np.asarray(a, dtype=np.float64)
    _check_inside(x, size, lambda r: f"{where}[{r}]")
    return x


def _views(value, where: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError(f"{where}: 'views' must be a list of view names (strings)")
    return tuple(value)


def _numbered(indices, named: int | None, where: str) -> int:
    """The number of views: the length of the ``views`` list, or ``max + 1`` of indices numbered 0..n-1
    without gaps (so that an index of 10**9 cannot ask for a billion views)."""
    used = set(indices)
    if named is not None:
        return named
    n = max(used) + 1 if used else 0
    if len(used) != n:
        gap = next(k for k in range(n) if k not in used)  # within len(used) + 1 steps
        raise InputError(
            f"{where}: the views are numbered up to {n - 1} but no match names view {gap}: number them "
            "0..n-1 without gaps, or name every view in a 'views' list"
        )
    return n


def from_pair_coordinates(pairs: dict, n_views: int, image_size, names=None) -> Correspondences:
    """Build keypoints and index matches from coordinate matches ``{(i, j): (x1 (M, 2), x2 (M, 2))}``.

    Points of a view that coincide to 1e-3 px are the same keypoint, so matches chain into tracks.

    Raises
    ------
    InputError
        A pair that does not name two distinct views among ``n_views``, ``x1`` and ``x2`` of different lengths
        or shapes, a point outside the image, ``names`` of another length than ``n_views``.
    """
    size = _size(image_size, "image_size")
    if names is not None and len(names) != n_views:
        raise InputError(f"correspondences: {len(names)} view names for {n_views} views")
    coords: list[list[np.ndarray]] = [[] for _ in range(n_views)]
    for (i, j), (x1, x2) in pairs.items():
        if not (_is_int(i) and _is_int(j) and 0 <= i < n_views and 0 <= j < n_views) or i == j:
            raise InputError(f"match ({i}, {j}) does not name two distinct views among {n_views}")
        x1, x2 = np.asarray(x1, dtype=np.float64), np.asarray(x2, dtype=np.float64)
        if x1.ndim != 2 or x1.shape[1:] != (2,) or x1.shape != x2.shape:
            raise InputError(
                f"match ({i}, {j}): x1 and x2 must be (M, 2) alike, got {x1.shape} and {x2.shape}"
            )
        for name, x in (("x1", x1), ("x2", x2)):
            _check_inside(x, size, lambda r, name=name, i=i, j=j: f"match ({i}, {j}) {name}[{r}]")
        coords[i].append(x1)
        coords[j].append(x2)
    keypoints, inverse = [], []
    for v in range(n_views):
        allv = np.concatenate(coords[v]) if coords[v] else np.zeros((0, 2))
        uniq, inv = np.unique(np.round(allv * 1000.0), axis=0, return_inverse=True)
        keypoints.append(uniq / 1000.0)
        inverse.append(inv.ravel())
    used = [0] * n_views
    matches = {}
    for (i, j), (x1, _) in pairs.items():
        m = len(x1)
        a = inverse[i][used[i] : used[i] + m]
        b = inverse[j][used[j] : used[j] + m]
        used[i] += m
        used[j] += m
        key, ab = ((i, j), np.stack([a, b], 1)) if i < j else ((j, i), np.stack([b, a], 1))
        matches[key] = np.concatenate([matches[key], ab]) if key in matches else ab
    names = tuple(names) if names is not None else tuple(f"view{v}" for v in range(n_views))
    return Correspondences(keypoints, matches, names, size)


def from_tracks(tracks, image_size, names=None, *, label: str = "tracks") -> Correspondences:
    """From observations ``(V, N, 2)`` with NaN where unseen (each track is one keypoint per view).

    Raises
    ------
    InputError
        Another shape, an infinite coordinate or a point outside the image (named ``{label}[n][v]``: track n,
        view v), ``names`` of another length than V.
    """
    size = _size(image_size, "image_size")
    obs = np.asarray(tracks, dtype=np.float64)
    if obs.ndim != 3 or obs.shape[2] != 2:
        raise InputError(f"tracks must have shape (V, N, 2), got {obs.shape}")
    seen = np.all(np.isfinite(obs), axis=2)
    if np.any(~seen & ~np.any(np.isnan(obs), axis=2)):
        v, n = (int(k[0]) for k in np.nonzero(~seen & ~np.any(np.isnan(obs), axis=2)))
        raise InputError(f"{label}[{n}][{v}]: an infinite coordinate (NaN marks a point a view does not see)")
    V = obs.shape[0]
    if names is not None and len(names) != V:
        raise InputError(f"{label}: {len(names)} view names for {V} views")
    keypoints, index = [], []
    for v in range(V):
        rows = np.nonzero(seen[v])[0]
        _check_inside(obs[v][rows], size, lambda n, v=v: f"{label}[{n}][{v}]", rows)
        keypoints.append(obs[v][rows])
        idx = np.full(obs.shape[1], -1)
        idx[seen[v]] = np.arange(seen[v].sum())
        index.append(idx)
    matches = {}
    for i in range(V):
        for j in range(i + 1, V):
            both = seen[i] & seen[j]
            if both.any():
                matches[(i, j)] = np.stack([index[i][both], index[j][both]], 1)
    names = tuple(names) if names is not None else tuple(f"view{v}" for v in range(V))
    return Correspondences(keypoints, matches, names, size)


def _text(path: Path, what: str) -> str:
    data = read_file(path, limit=MAX_FILE_BYTES, label=str(path))
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a readable {what} file (not UTF-8 text at byte {exc.start})") from None


def _read_json(path: Path, image_size) -> Correspondences:
    text = _text(path, "JSON")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not a readable JSON file ({exc})") from None
    except (RecursionError, ValueError) as exc:  # nesting too deep, an integer of thousands of digits
        raise InputError(f"{path}: not a readable JSON file ({type(exc).__name__}: {exc})"[:200]) from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected a JSON object with 'matches' or 'tracks'")
    size = _agreed_size(doc.get("image_size"), image_size, path, '"image_size": [W, H]')
    names = _views(doc.get("views"), f"{path}: views")
    if "tracks" in doc:
        return _json_tracks(doc["tracks"], size, names, path)
    if "matches" not in doc or not isinstance(doc["matches"], list):
        raise InputError(f"{path}: expected a list under 'matches' (or 'tracks')")
    pairs: dict = {}
    views_used: set[int] = set()
    for k, m in enumerate(doc["matches"]):
        if not isinstance(m, dict) or not {"i", "j", "x1", "x2"} <= m.keys():
            raise InputError(f"{path}: matches[{k}] must have keys i, j, x1, x2")
        i, j = m["i"], m["j"]
        if not (_is_int(i) and _is_int(j)) or i < 0 or j < 0:
            raise InputError(f"{path}: matches[{k}]: i and j must be view indices (integers from 0)")
        if i == j:
            raise InputError(f"{path}: matches[{k}]: i and j must be two distinct views, got {i} twice")
        if names is not None and max(i, j) >= len(names):
            raise InputError(
                f"{path}: matches[{k}]: view {max(i, j)} is out of range: 'views' names {len(names)} views "
                f"(0..{len(names) - 1})"
            )
        x1 = _points(m["x1"], f"{path}: matches[{k}].x1", size)
        x2 = _points(m["x2"], f"{path}: matches[{k}].x2", size)
        if len(x1) != len(x2):
            raise InputError(f"{path}: matches[{k}]: x1 and x2 have {len(x1)} and {len(x2)} points")
        old = pairs.get((i, j))  # the same pair twice: its matches together
        pairs[(i, j)] = (
            (x1, x2) if old is None else (np.concatenate([old[0], x1]), np.concatenate([old[1], x2]))
        )
        views_used.update((i, j))
    n = _numbered(views_used, None if names is None else len(names), f"{path}: matches")
    return from_pair_coordinates(pairs, n, size, names)


def _json_tracks(tracks, size, names, path: Path) -> Correspondences:
    """``tracks``: one list per scene point of ``[x, y]`` or ``null`` per view, all of the same length."""
    if not isinstance(tracks, list) or not tracks:
        raise InputError(f"{path}: 'tracks' must be a non-empty list of [[x, y] or null per view]")
    n_views = len(names) if names is not None else None
    obs = []
    for n, tr in enumerate(tracks):
        if not isinstance(tr, list):
            raise InputError(f"{path}: tracks[{n}] must be a list of [x, y] or null per view")
        if n_views is None:
            n_views = len(tr)
        if len(tr) != n_views:
            what = "'views' names" if names is not None else "tracks[0] has"
            raise InputError(f"{path}: tracks[{n}] has {len(tr)} entries, {what} {n_views} views")
        row = []
        for v, p in enumerate(tr):
            if p is None:
                row.append((np.nan, np.nan))
            elif _is_xy(p):
                row.append(p)
            else:
                raise InputError(
                    f"{path}: tracks[{n}][{v}] must be [x, y] (finite numbers) or null, got {json.dumps(p)[:40]}"
                )
        obs.append(row)
    obs = np.asarray(obs, dtype=np.float64).reshape(len(tracks), n_views, 2)
    return from_tracks(obs.transpose(1, 0, 2), size, names, label=f"{path}: tracks")


def _csv_size(line: str):
    parts = line.split(":", 1)[-1].replace(",", " ").split()
    try:
        return tuple(int(v) for v in parts) if len(parts) == 2 else None
    except ValueError:
        return None


def _read_csv(path: Path, image_size) -> Correspondences:
    text = _text(path, "CSV")
    stated = None
    body: list[tuple[int, str]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s.startswith("#"):
            if "image_size" in s:
                stated = _csv_size(s)
                if stated is None:
                    raise InputError(f"{path}: line {number}: write the image size as '# image_size: W H'")
            continue
        if s:
            body.append((number, s))
    size = _agreed_size(stated, image_size, path, "a line '# image_size: W H'")
    if not body:
        raise InputError(f"{path}: expected a header i,j,x1,y1,x2,y2 and one match per row")
    header_line, header = body[0][0], next(csv.reader([body[0][1]]))
    header = [h.strip() for h in header]
    if sorted(header) != sorted(CSV_COLUMNS):
        extra = [h for h in header if h not in CSV_COLUMNS]
        detail = f" (unexpected: {', '.join(repr(h) for h in extra)})" if extra else ""
        raise InputError(
            f"{path}: line {header_line}: expected a header i,j,x1,y1,x2,y2 and one match per row{detail}"
        )
    order = [header.index(c) for c in CSV_COLUMNS]
    ij = np.zeros((len(body) - 1, 2), np.int64)
    xy = np.zeros((len(body) - 1, 4))
    lines = np.zeros(len(body) - 1, np.int64)
    for r, (number, s) in enumerate(body[1:]):
        fields = next(csv.reader([s]))
        if len(fields) != len(CSV_COLUMNS):
            raise InputError(f"{path}: line {number}: {len(fields)} fields, expected 6 (i,j,x1,y1,x2,y2)")
        vals = [fields[k].strip() for k in order]
        try:
            ij[r] = int(vals[0]), int(vals[1])
            xy[r] = [float(v) for v in vals[2:]]
        except (ValueError, OverflowError):
            raise InputError(
                f"{path}: line {number}: i, j must be view indices (integers) and x1, y1, x2, y2 numbers"
            ) from None
        lines[r] = number
        if ij[r, 0] < 0 or ij[r, 1] < 0 or ij[r, 0] == ij[r, 1]:
            raise InputError(f"{path}: line {number}: i and j must be two distinct view indices from 0")
    for cols in (slice(0, 2), slice(2, 4)):
        _check_inside(xy[:, cols], size, lambda number: f"{path}: line {number}", lines)
    n = _numbered(ij.ravel().tolist(), None, f"{path}: i, j")
    pairs = {}
    for i, j in np.unique(ij, axis=0):
        sel = (ij[:, 0] == i) & (ij[:, 1] == j)
        pairs[(int(i), int(j))] = (xy[sel, :2], xy[sel, 2:])
    return from_pair_coordinates(pairs, n, size)


def read_correspondences(path, *, image_size=None) -> Correspondences:
    """Read correspondences from a ``.json`` or ``.csv`` file (layouts in the module docstring), a COLMAP
    database (``.db``) or a folder with a COLMAP text model.

    Parameters
    ----------
    path : str or Path
    image_size : (W, H), optional
        Used when the file does not say; where it does, the two must agree.

    Raises
    ------
    InputError
        Unreadable file, wrong layout, a point outside the image, a view index out of range, missing or
        disagreeing image size; the message names the file and the entry.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "m.json"
    >>> _ = p.write_text(json.dumps({"image_size": [64, 48], "matches": [{"i": 0, "j": 1,
    ...     "x1": [[1, 2], [3, 4]], "x2": [[2, 2], [4, 4]]}]}))
    >>> c = read_correspondences(p)
    >>> c.n_views, c.matches[(0, 1)].shape
    (2, (2, 2))

    A point beyond the image's edge is refused, named:

    >>> _ = p.write_text(json.dumps({"image_size": [64, 48], "matches": [{"i": 0, "j": 1,
    ...     "x1": [[1, 2], [331.8, 4]], "x2": [[2, 2], [4, 4]]}]}))
    >>> read_correspondences(p)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: ...m.json: matches[0].x1[1]: point (331.8, 4) is not inside the 64x48 image ...
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".json":
        return _read_json(p, image_size)
    if suffix == ".csv":
        return _read_csv(p, image_size)
    return _read_colmap(p, image_size)


def _read_colmap(p: Path, image_size) -> Correspondences:
    """A COLMAP text model (its tracks) or database (its verified matches), through ``selfcal.io``."""
    if p.is_dir():
        model = read_colmap_model(p)
        if not model.images:
            raise InputError(f"{p}: the COLMAP model holds no image")
        cam = model.cameras[model.images[0].camera_id]
        size = _agreed_size((cam.width, cam.height), image_size, p, "a camera")
        return from_tracks(model.observations(), size, [im.name for im in model.images], label=f"{p}: tracks")
    if image_size is None:
        raise InputError(f"{p}: image size unknown for a COLMAP database: pass image_size=(W, H)")
    rows = read_colmap_matches(p)
    names = sorted({r["name1"] for r in rows} | {r["name2"] for r in rows})
    index = {n: k for k, n in enumerate(names)}
    pairs = {(index[r["name1"]], index[r["name2"]]): (r["x1"], r["x2"]) for r in rows}
    return from_pair_coordinates(pairs, len(names), image_size, names)
