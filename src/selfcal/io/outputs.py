"""``write_outputs``: every output of a calibration written at once, all or nothing (see :mod:`.atomic`); and
``write_report``, the page alone (:func:`selfcal.report.render_html`)."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..records import CalibrationResult
from ..report import render_html
from .atomic import write_atomically
from .calibration_json import calibration_to_json
from .colmap import colmap_text
from .opencv_yaml import opencv_writer

__all__ = ["OUTPUT_FILES", "write_outputs", "write_report"]

#: What :func:`write_outputs` writes, relative to its directory.
OUTPUT_FILES = (
    "calibration.json",
    "opencv.yaml",
    "colmap/cameras.txt",
    "colmap/images.txt",
    "colmap/points3D.txt",
    "report.html",
)


def write_outputs(result: CalibrationResult, out_dir, *, force: bool = False, report: bool = True) -> dict:
    """Write ``calibration.json``, ``opencv.yaml``, ``colmap/{cameras,images,points3D}.txt`` and ``report.html``.

    Every file is built in memory (or under a temporary name) first and renamed into place only when all of
    them succeeded, so a failure leaves the directory as it was.

    Parameters
    ----------
    result : selfcal.records.CalibrationResult
        Optional fields may be ``None``/empty.
    out_dir : path
        Created if missing (and removed again if writing fails).
    force : bool, default False
        Replace existing files; without it any existing output raises ``InputError`` and nothing is written.
    report : bool, default True
        Also write ``report.html`` (:func:`selfcal.report.render_html`).

    Returns
    -------
    dict
        File name (as in :data:`OUTPUT_FILES`) -> ``Path`` written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from selfcal import Intrinsics
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL)
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "out"
    >>> sorted(write_outputs(r, out, report=False))
    ['calibration.json', 'colmap/cameras.txt', 'colmap/images.txt', 'colmap/points3D.txt', 'opencv.yaml']

    Nothing is replaced without ``force``:

    >>> write_outputs(r, out, report=False)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: refusing to overwrite existing output ...
    """
    if not isinstance(result, CalibrationResult):
        raise InputError(f"write_outputs needs a CalibrationResult, got {type(result).__name__}")
    out = Path(out_dir)
    files = {"calibration.json": calibration_to_json(result), "opencv.yaml": opencv_writer(result)}
    files.update({f"colmap/{name}": text for name, text in colmap_text(result).items()})
    if report:
        files["report.html"] = render_html(result)
    write_atomically({out / name: content for name, content in files.items()}, force=force)
    return {name: out / name for name in files}


def write_report(result: CalibrationResult, path, *, force: bool = False) -> Path:
    """Write ``report.html`` alone, atomically (refuses to overwrite an existing file unless ``force``)."""
    return write_atomically({Path(path): render_html(result)}, force=force)[0]
