"""``write_outputs``: every output of a calibration written at once, all or nothing (see :mod:`.atomic`)."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..pipeline.result import CalibrationResult
from .atomic import write_atomically
from .calibration_json import calibration_to_json
from .colmap import colmap_text
from .opencv_yaml import opencv_writer

__all__ = ["OUTPUT_FILES", "write_outputs"]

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
    result : CalibrationResult
        Optional fields may be ``None``/empty; see :class:`selfcal.pipeline.CalibrationResult`.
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
    >>> from selfcal.pipeline import CalibrationResult
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving: kruppa", "GENERAL")
    >>> sorted(write_outputs(r, pathlib.Path(tempfile.mkdtemp()) / "out", report=False))
    ['calibration.json', 'colmap/cameras.txt', 'colmap/images.txt', 'colmap/points3D.txt', 'opencv.yaml']
    """
    if not isinstance(result, CalibrationResult):
        raise InputError(f"write_outputs needs a CalibrationResult, got {type(result).__name__}")
    out = Path(out_dir)
    files = {"calibration.json": calibration_to_json(result), "opencv.yaml": opencv_writer(result)}
    files.update({f"colmap/{name}": text for name, text in colmap_text(result).items()})
    if report:
        from ..report import render_html

        files["report.html"] = render_html(result)
    write_atomically({out / name: content for name, content in files.items()}, force=force)
    return {name: out / name for name in files}
