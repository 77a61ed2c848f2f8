"""Correspondences made elsewhere, for users with their own matcher: a JSON or CSV file of matches (or tracks), read
by :func:`read_correspondences` into :class:`Correspondences` — keypoints per view plus index matches per pair, the
same layout the image path produces, so the rest of the pipeline is shared. A COLMAP database or text model is read
by ``selfcal.io``'s COLMAP reader when it is available.

JSON layout (pixels, OpenCV convention)::

    {"image_size": [W, H], "views": ["a.jpg", "b.jpg", ...],          # "views" optional
     "matches": [{"i": 0, "j": 1, "x1": [[x, y], ...], "x2": [[x, y], ...]}, ...]}
    or {"image_size": [W, H], "tracks": [[[x, y] or null for each view], ...]}   # one entry per scene point

CSV layout: a header ``i,j,x1,y1,x2,y2`` and one match per row; the image size from a comment line
``# image_size: W H`` or the ``image_size`` argument.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import read_colmap_matches, read_colmap_model

__all__ = ["Correspondences", "read_correspondences", "from_pair_coordinates", "from_tracks"]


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


def _size(value, where: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: image_size must be [width, height], got {value!r}") from None
    if w < 8 or h < 8:
        raise InputError(f"{where}: image_size must be at least 8x8, got {w}x{h}")
    return w, h


def _points(a, where: str) -> np.ndarray:
    try:
        x = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: points must be [[x, y], ...] numbers") from None
    if x.ndim != 2 or x.shape[1] != 2 or not np.all(np.isfinite(x)):
        raise InputError(f"{where}: points must be a finite (N, 2) list, got shape {x.shape}")
    return x


def from_pair_coordinates(pairs: dict, n_views: int, image_size, names=None) -> Correspondences:
    """Build keypoints and index matches from coordinate matches ``{(i, j): (x1 (M, 2), x2 (M, 2))}``.

    Points of a view that coincide to 1e-3 px are the same keypoint, so matches chain into tracks.
    """
    coords: list[list[np.ndarray]] = [[] for _ in range(n_views)]
    for (i, j), (x1, x2) in pairs.items():
        if not (0 <= i < n_views and 0 <= j < n_views) or i == j:
            raise InputError(f"match ({i}, {j}) does not name two distinct views among {n_views}")
        if len(x1) != len(x2):
            raise InputError(f"match ({i}, {j}): x1 and x2 have {len(x1)} and {len(x2)} points")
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
    return Correspondences(keypoints, matches, names, _size(image_size, "correspondences"))


def from_tracks(tracks, image_size, names=None) -> Correspondences:
    """From observations ``(V, N, 2)`` with NaN where unseen (each track is one keypoint per view)."""
    obs = np.asarray(tracks, dtype=np.float64)
    if obs.ndim != 3 or obs.shape[2] != 2:
        raise InputError(f"tracks must have shape (V, N, 2), got {obs.shape}")
    seen = np.all(np.isfinite(obs), axis=2)
    V = obs.shape[0]
    keypoints, index = [], []
    for v in range(V):
        keypoints.append(obs[v][seen[v]])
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
    return Correspondences(keypoints, matches, names, _size(image_size, "tracks"))


def _read_json(path: Path, image_size) -> Correspondences:
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a readable JSON file ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected a JSON object with 'matches' or 'tracks'")
    size = doc.get("image_size", image_size)
    if size is None:
        raise InputError(f'{path}: image size unknown: add "image_size": [W, H] or pass image_size=(W, H)')
    names = doc.get("views")
    if "tracks" in doc:
        try:
            t = [[[np.nan, np.nan] if p is None else p for p in tr] for tr in doc["tracks"]]
            obs = np.asarray(t, dtype=np.float64).transpose(1, 0, 2)
        except (TypeError, ValueError):
            raise InputError(f"{path}: 'tracks' must be a list of [[x, y] or null per view]") from None
        return from_tracks(obs, size, names)
    if "matches" not in doc or not isinstance(doc["matches"], list):
        raise InputError(f"{path}: expected a list under 'matches' (or 'tracks')")
    pairs = {}
    for k, m in enumerate(doc["matches"]):
        if not isinstance(m, dict) or not {"i", "j", "x1", "x2"} <= m.keys():
            raise InputError(f"{path}: matches[{k}] must have keys i, j, x1, x2")
        try:
            i, j = int(m["i"]), int(m["j"])
        except (TypeError, ValueError):
            raise InputError(f"{path}: matches[{k}]: i and j must be view indices") from None
        pairs[(i, j)] = (
            _points(m["x1"], f"{path}: matches[{k}].x1"),
            _points(m["x2"], f"{path}: matches[{k}].x2"),
        )
    n = max([max(i, j) for i, j in pairs] + [-1]) + 1
    if names is not None and len(names) >= n:
        n = len(names)
    return from_pair_coordinates(pairs, n, size, names)


def _read_csv(path: Path, image_size) -> Correspondences:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV file ({exc})") from None
    size = image_size
    body = []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#"):
            if "image_size" in s:
                parts = s.split(":", 1)[-1].replace(",", " ").split()
                size = parts[:2]
            continue
        if s:
            body.append(s)
    if size is None:
        raise InputError(
            f"{path}: image size unknown: add a line '# image_size: W H' or pass image_size=(W, H)"
        )
    rows = list(csv.DictReader(io.StringIO("\n".join(body))))
    need = {"i", "j", "x1", "y1", "x2", "y2"}
    if not rows or not need <= set(rows[0].keys()):
        raise InputError(f"{path}: expected a header i,j,x1,y1,x2,y2 and one match per row")
    try:
        a = np.array([[float(r[c]) for c in ("i", "j", "x1", "y1", "x2", "y2")] for r in rows])
    except (TypeError, ValueError):
        raise InputError(f"{path}: every row must hold six numbers i,j,x1,y1,x2,y2") from None
    if not np.all(np.isfinite(a)):
        raise InputError(f"{path}: NaN or infinite values")
    pairs = {}
    ij = a[:, :2].astype(np.int64)
    for i, j in np.unique(ij, axis=0):
        sel = (ij[:, 0] == i) & (ij[:, 1] == j)
        pairs[(int(i), int(j))] = (a[sel, 2:4], a[sel, 4:6])
    return from_pair_coordinates(pairs, int(ij.max()) + 1, size)


def read_correspondences(path, *, image_size=None) -> Correspondences:
    """Read correspondences from a ``.json`` or ``.csv`` file (layouts in the module docstring), a COLMAP
    database (``.db``) or a folder with a COLMAP text model.

    Parameters
    ----------
    path : str or Path
    image_size : (W, H), optional
        Used when the file does not say.

    Raises
    ------
    InputError
        Unreadable file, wrong layout, missing image size; the message names the file.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "m.json"
    >>> _ = p.write_text(json.dumps({"image_size": [64, 48], "matches": [{"i": 0, "j": 1,
    ...     "x1": [[1, 2], [3, 4]], "x2": [[2, 2], [4, 4]]}]}))
    >>> c = read_correspondences(p)
    >>> c.n_views, c.matches[(0, 1)].shape
    (2, (2, 2))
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
        size = image_size or (cam.width, cam.height)
        return from_tracks(model.observations(), size, [im.name for im in model.images])
    if image_size is None:
        raise InputError(f"{p}: image size unknown for a COLMAP database: pass image_size=(W, H)")
    rows = read_colmap_matches(p)
    names = sorted({r["name1"] for r in rows} | {r["name2"] for r in rows})
    index = {n: k for k, n in enumerate(names)}
    pairs = {(index[r["name1"]], index[r["name2"]]): (r["x1"], r["x2"]) for r in rows}
    return from_pair_coordinates(pairs, len(names), image_size, names)
