"""What a batch calibrates: the :class:`Sequence` records (a name, its input, its own options) made from the
command line's inputs (:func:`sequences`): each a folder, a video, a correspondence file, a glob, or a manifest
that lists many (:func:`read_manifest`).

A manifest is a JSON or CSV file, one sequence per row: ``input`` (required; a path, relative to the
manifest's folder, or in JSON a list of image paths), ``name`` (optional: the sequence's folder under
``--out``) and any option of ``selfcal calibrate`` by its name (``focal_guess`` or ``focal-guess``), which
replaces the command line's for that row::

    {"sequences": [{"input": "cam1/", "focal_guess": 800}, {"input": "clip.mp4", "every": 5}]}

    input,name,every,focal_guess
    cam1/,front,,800
    clip.mp4,,5,

An empty CSV cell leaves the option as the command line sets it. Every row is checked before any work: a
missing input, an unknown field or a bad value is an ``InputError`` naming the manifest, the row (1 is the
first sequence) and the field. A JSON file is a manifest when it holds a list or a ``"sequences"`` key; a CSV
file when its header has an ``input`` column (a correspondence file's is ``i,j,x1,y1,x2,y2``).

Names are unique: the input's folder or file name (``cam1``, ``clip``), prefixed by its parent folders where
two inputs share one (``north_clip``, ``south_clip``), then numbered.

Examples
--------
>>> import json, tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> for cam in ("north", "south"):
...     (d / cam).mkdir()
...     _ = (d / cam / "clip.json").write_text("{}")
>>> [s.name for s in sequences([d / "north" / "clip.json", d / "south" / "clip.json"])]
['north_clip', 'south_clip']
>>> _ = (d / "m.json").write_text(json.dumps([{"input": "north/clip.json", "focal_guess": -3}]))
>>> sequences([d / "m.json"])
Traceback (most recent call last):
...
selfcal.errors.InputError: ...m.json: row 1, focal_guess: focal_guess must be a positive number, got -3
"""

from __future__ import annotations

import csv
import glob
import json
import os
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from ..pipeline.options import CalibrateOptions, leaves

__all__ = ["Sequence", "sequences", "read_manifest", "is_manifest", "RESERVED_NAMES"]

#: The batch's own files in ``--out``: no sequence is given their names.
RESERVED_NAMES = frozenset({"summary.csv", "summary.json", "index.html"})
_BOOLEAN = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}


@dataclass(frozen=True)
class Sequence:
    """One sequence of a batch: its ``name`` (its folder under ``--out``), ``inputs`` (what ``calibrate``
    reads: one path, or image paths) and ``options`` (public option names -> values; they replace the batch's
    own for this sequence). ``origin`` says where it was listed (``m.csv: row 3``), for messages."""

    name: str
    inputs: tuple[str, ...]
    options: dict = field(default_factory=dict)
    origin: str = ""


def _has_wildcard(s: str) -> bool:
    return any(c in s for c in "*?[")


def is_manifest(path) -> bool:
    """True when ``path`` is a manifest (the module's docstring), not a correspondence file or media."""
    p = Path(path)
    suffix = p.suffix.lower()
    if not p.is_file() or suffix not in (".json", ".csv"):
        return False
    try:
        with p.open(encoding="utf-8", newline="") as fh:
            if suffix == ".csv":
                header = next((row for row in csv.reader(fh) if row and not row[0].startswith("#")), [])
                return "input" in (h.strip().lower() for h in header)
            doc = json.load(fh)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, csv.Error):
        return False  # not a readable manifest: calibrate will say what is wrong with the file
    return isinstance(doc, list) or (isinstance(doc, dict) and "sequences" in doc)


def _value(leaf, raw, where: str):
    """A manifest's value for ``leaf``: typed JSON as it is, CSV text converted by the option's kind."""
    if not isinstance(raw, str):
        return tuple(raw) if isinstance(raw, list) else raw
    text = raw.strip()
    if leaf.nargs:
        parts = text.replace("x", " ").replace(",", " ").split()
        try:
            return tuple(leaf.kind(v) for v in parts)
        except ValueError:
            raise InputError(f"{where}: {leaf.name} must be {leaf.nargs} numbers, got {raw!r}") from None
    if leaf.kind is bool:
        if text.lower() not in _BOOLEAN:
            raise InputError(f"{where}: {leaf.name} must be true or false, got {raw!r}")
        return _BOOLEAN[text.lower()]
    if leaf.kind in (int, float):
        try:
            return leaf.kind(text)
        except ValueError:
            what = "an integer" if leaf.kind is int else "a number"
            raise InputError(f"{where}: {leaf.name} must be {what}, got {raw!r}") from None
    return text


def _row(entry, number: int, manifest: Path) -> Sequence:
    where = f"{manifest}: row {number}"
    if not isinstance(entry, dict):
        raise InputError(f"{where}: a sequence must be an object with an 'input', got {type(entry).__name__}")
    by_name = {leaf.name: leaf for leaf in leaves()}
    fields = {str(k).strip().replace("-", "_"): v for k, v in entry.items()}
    raw = fields.pop("input", None)
    if raw is None or raw == "" or raw == []:
        raise InputError(f"{where}, input: missing (the sequence's folder, video or file)")
    paths = raw if isinstance(raw, list) else [raw]
    if not all(isinstance(p, str) and p.strip() for p in paths):
        raise InputError(f"{where}, input: must be a path or a list of paths, got {raw!r}")
    inputs = []
    for p in paths:
        full = Path(p.strip()).expanduser()
        full = full if full.is_absolute() else manifest.parent / full
        if not (full.exists() or (_has_wildcard(str(full)) and glob.glob(str(full)))):
            raise InputError(f"{where}, input: {p!r} does not exist")
        inputs.append(os.path.abspath(full))
    name = fields.pop("name", None)
    if name is not None and not isinstance(name, str):
        raise InputError(f"{where}, name: must be text, got {name!r}")
    options = {}
    for key, v in fields.items():
        if key not in by_name:
            known = ", ".join(["input", "name", *sorted(by_name)])
            raise InputError(f"{where}, {key}: unknown field; the fields are {known}")
        if v is None or (isinstance(v, str) and not v.strip()):
            continue  # an empty cell: the batch's own value
        value = _value(by_name[key], v, f"{where}, {key}")
        try:
            CalibrateOptions.from_flat(**{key: value}).check()
        except InputError as exc:
            raise InputError(f"{where}, {key}: {exc}") from None
        options[key] = value
    return Sequence(name.strip() if name and name.strip() else "", tuple(inputs), options, where)


def read_manifest(path) -> list[Sequence]:
    """The sequences a manifest lists (the module's docstring), every row checked; names not yet unique
    (:func:`sequences` makes them so).

    Raises
    ------
    InputError
        An unreadable or malformed file, no sequence, or a row naming a missing input, an unknown field or a
        bad value (the row and the field named).
    """
    p = Path(path)
    try:
        with p.open(encoding="utf-8", newline="") as fh:
            if p.suffix.lower() == ".csv":
                rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
            else:
                doc = json.load(fh)
                rows = doc if isinstance(doc, list) else doc.get("sequences")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read the manifest ({exc})") from None
    except (json.JSONDecodeError, csv.Error) as exc:
        raise InputError(f"{p}: not a valid manifest ({exc})") from None
    if not isinstance(rows, list) or not rows:
        raise InputError(f"{p}: the manifest lists no sequence")
    for number, row in enumerate(rows, 1):
        if isinstance(row, dict) and None in row:  # csv: more cells than the header has columns
            raise InputError(f"{p}: row {number}: more cells than the header's {len(row) - 1} columns")
    return [_row(row, number, p) for number, row in enumerate(rows, 1)]


def _clean(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "sequence"
    return f"{name}_seq" if name in RESERVED_NAMES else name


def _parts(inputs: tuple[str, ...]) -> list[str]:
    """The path components naming a sequence, innermost first: a file's stem, then its folders."""
    first = Path(inputs[0])
    if len(inputs) > 1 or _has_wildcard(inputs[0]):
        first = first.parent  # several images, a glob: the folder holding them
    resolved = Path(os.path.abspath(first))
    return [resolved.stem if resolved.is_file() else resolved.name, *(q.name for q in resolved.parents)]


def sequences(inputs, options: dict | None = None) -> list[Sequence]:
    """The sequences of a batch: one per input (manifests expanded), with unique names (the module's
    docstring); ``options`` (public names -> values) are under each manifest row's own.

    Raises
    ------
    InputError
        No input, an input that does not exist, a bad manifest, or two sequences given the same name.
    """
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    found: list[Sequence] = []
    for it in inputs:
        s = os.fspath(it)
        if is_manifest(s):
            found.extend(read_manifest(s))
        elif Path(s).exists() or (_has_wildcard(s) and glob.glob(s)):
            found.append(Sequence("", (os.path.abspath(s),), {}, s))
        else:
            raise InputError(f"{s}: no such file or folder")
    if not found:
        raise InputError("no input given: pass folders, videos, correspondence files or a manifest")
    given = {}
    for seq in found:
        if seq.name:
            clean = _clean(seq.name)
            if clean in given:
                raise InputError(f"{seq.origin}: the name {seq.name!r} is taken by {given[clean]}")
            given[clean] = seq.origin
    parts = [_parts(seq.inputs) for seq in found]
    repeated = Counter(tuple(p) for p in parts)  # the same input twice: numbered, not prefixed
    depth = [1] * len(found)
    names = [_clean(seq.name) if seq.name else "" for seq in found]
    while True:  # prefix clashing names by one more folder each round, while that tells them apart
        auto = [_clean("_".join(reversed(p[:d]))) for p, d in zip(parts, depth, strict=True)]
        taken = [n or a for n, a in zip(names, auto, strict=True)]
        clash = {n for n in taken if taken.count(n) > 1}
        grow = [
            not names[k] and taken[k] in clash and repeated[tuple(parts[k])] == 1 and depth[k] < len(parts[k])
            for k in range(len(found))
        ]
        if not any(grow):
            break
        depth = [d + g for d, g in zip(depth, grow, strict=True)]
    unique: list[str] = []
    for name in taken:
        base, k = name, 2
        while name in unique:
            name, k = f"{base}-{k}", k + 1
        unique.append(name)
    base_options = dict(options or {})
    return [
        Sequence(name, seq.inputs, {**base_options, **seq.options}, seq.origin)
        for name, seq in zip(unique, found, strict=True)
    ]
