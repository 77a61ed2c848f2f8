"""Which view of ``Diagnostics.names`` each pose (and each frame of a zoom) is: the one mapping the report's
figures and the COLMAP / calibration.json writers share (``selfcal.io`` imports it from here); which lens the
files and the page show (:func:`radial_lens`); and the names views go by (:func:`unique_names`: COLMAP needs them
unique, and two folders may each hold an ``IMG_0001.jpg``).

``CalibrationResult.poses`` holds one entry per POSED view; a view the refinement left out has no pose, an all-NaN
row of ``Diagnostics.observations`` and a NaN ``rms_per_view``.

Examples
--------
>>> import numpy as np
>>> from selfcal import Intrinsics
>>> from selfcal.records import CalibrationResult, Configuration, Diagnostics
>>> d = Diagnostics(names=("a.png", "b.png", "c.png"), rms_per_view=np.array([0.3, np.nan, 0.4]))
>>> pose = (np.eye(3), np.zeros(3))
>>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL,
...                       poses=(pose, pose), diagnostics=d)
>>> posed_views(r)
[0, 2]
"""

from __future__ import annotations

import os
from pathlib import PurePath

import numpy as np

from ..lens import LensModel
from ..records import CalibrationResult

__all__ = ["posed_views", "radial_lens", "unique_names"]


def radial_lens(result: CalibrationResult) -> LensModel | None:
    """``result.lens`` when it distorts (not ``PINHOLE``), else ``None``: the lens the moving camera's bundle
    adjustment refined with the intrinsics, which ``opencv.yaml``, ``cameras.txt`` and the report carry.

    >>> from selfcal import Intrinsics
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL,
    ...                       lens=LensModel("PINHOLE"))
    >>> radial_lens(r) is None
    True
    """
    lens = result.lens
    return None if lens is None or lens.model == "PINHOLE" else lens


def posed_views(result: CalibrationResult) -> list[int] | None:
    """The index into ``result.diagnostics.names`` of each pose (of each frame when there are no poses):
    ``Diagnostics.views`` as the pipeline records it; for a record without it (read from an old file), every view
    when the counts agree, else the views with a finite ``rms_per_view``, else ``None``."""
    n = len(result.poses) if result.poses is not None else len(result.frames or ())
    d = result.diagnostics
    if d.views and len(d.views) == n:
        return [int(v) for v in d.views]
    if n == len(d.names):
        return list(range(n))
    if d.rms_per_view is not None and len(d.rms_per_view) == len(d.names):
        seen = np.flatnonzero(np.isfinite(np.asarray(d.rms_per_view, dtype=np.float64)))
        if len(seen) == n:
            return [int(v) for v in seen]
    return None


def unique_names(paths) -> list[str]:
    """Names for the files ``paths`` that tell them apart: the file names where those are unique (the usual case),
    else each path relative to the folder they share, with ``/`` (as COLMAP names images under its image folder);
    a path given twice gets ``#2``, ``#3``... on its repeats. Idempotent: unique names map to themselves.

    Examples
    --------
    >>> unique_names(["photos/a.jpg", "photos/b.jpg"])
    ['a.jpg', 'b.jpg']
    >>> unique_names(["trip/day1/IMG_1.jpg", "trip/day2/IMG_1.jpg", "trip/day2/IMG_2.jpg"])
    ['day1/IMG_1.jpg', 'day2/IMG_1.jpg', 'day2/IMG_2.jpg']
    >>> unique_names(["a.jpg", "a.jpg"])
    ['a.jpg', 'a.jpg#2']
    """
    paths = [os.fspath(p) for p in paths]
    names = [PurePath(p).name for p in paths]
    if len(set(names)) < len(names):
        parts = [PurePath(os.path.abspath(p)).parts for p in paths]
        common = 0
        while all(len(q) > common + 1 and q[common] == parts[0][common] for q in parts):
            common += 1
        names = ["/".join(q[common:]) for q in parts]
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return out
