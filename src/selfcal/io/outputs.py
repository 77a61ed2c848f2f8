"""``write_outputs``: every output of a calibration written at once, all or nothing (see :mod:`.atomic`), in the
formats chosen by name (:data:`FORMATS`, ``--format``); and ``write_report``, the page alone
(:func:`selfcal.report.render_html`)."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..reasons import Note
from ..records import CalibrationResult
from ..report import render_html
from .atomic import write_atomically
from .calibration_json import calibration_to_json
from .colmap import colmap_text
from .formats import FormatRefused
from .hugin_pto import HUGIN_FILE, hugin_pto_text
from .kalibr_yaml import KALIBR_FILE, kalibr_yaml_text
from .nerfstudio import NERFSTUDIO_FILE, nerfstudio_json
from .opencv_yaml import opencv_writer
from .ros_yaml import ROS_FILE, ros_yaml_text

__all__ = [
    "OUTPUT_FILES",
    "ALL_OUTPUT_FILES",
    "FORMATS",
    "DEFAULT_FORMATS",
    "parse_formats",
    "output_files",
    "Written",
    "write_outputs",
    "write_report",
]

#: What :func:`write_outputs` writes, relative to its directory.
OUTPUT_FILES = (
    "calibration.json",
    "opencv.yaml",
    "colmap/cameras.txt",
    "colmap/images.txt",
    "colmap/points3D.txt",
    "report.html",
)
#: The writers by the name ``--format`` gives them -> the files each writes (relative to the output folder).
FORMATS: dict[str, tuple[str, ...]] = {
    "json": ("calibration.json",),
    "opencv": ("opencv.yaml",),
    "colmap": ("colmap/cameras.txt", "colmap/images.txt", "colmap/points3D.txt"),
    "report": ("report.html",),
    "ros": (ROS_FILE,),
    "kalibr": (KALIBR_FILE,),
    "nerfstudio": (NERFSTUDIO_FILE,),
    "hugin": (HUGIN_FILE,),
}
#: What ``--format default`` (and no ``--format``) writes: :data:`OUTPUT_FILES`.
DEFAULT_FORMATS = ("json", "opencv", "colmap", "report")
#: Every file any format writes (an output folder holds one run: under ``force`` the others are removed).
ALL_OUTPUT_FILES = tuple(name for files in FORMATS.values() for name in files)


def parse_formats(spec) -> tuple[str, ...]:
    """The formats of ``spec``: ``None`` or ``"default"`` (:data:`DEFAULT_FORMATS`), ``"all"`` (every format),
    or names of :data:`FORMATS` separated by commas (``"default,ros"`` adds one), or a sequence of them; in the
    order of :data:`FORMATS`. ``InputError`` names an unknown one.

    Examples
    --------
    >>> parse_formats("ros,kalibr"), parse_formats("default,hugin")
    (('ros', 'kalibr'), ('json', 'opencv', 'colmap', 'report', 'hugin'))
    >>> parse_formats("ros,obj")
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: unknown format 'obj'; the formats are ...
    """
    if spec is None:
        return DEFAULT_FORMATS
    names = spec.split(",") if isinstance(spec, str) else list(spec)
    chosen = set()
    for name in (str(n).strip() for n in names):
        if name == "all":
            chosen.update(FORMATS)
        elif name == "default":
            chosen.update(DEFAULT_FORMATS)
        elif name in FORMATS:
            chosen.add(name)
        else:
            raise InputError(
                f"unknown format {name!r}; the formats are {', '.join(FORMATS)}, default "
                f"({', '.join(DEFAULT_FORMATS)}) and all"
            )
    if not chosen:
        raise InputError("format names no format; the formats are " + ", ".join(FORMATS))
    return tuple(name for name in FORMATS if name in chosen)


def output_files(formats=None, *, report: bool = True) -> tuple[str, ...]:
    """The files the ``formats`` (as :func:`parse_formats` reads them) write; ``report=False`` drops the page.

    >>> output_files("ros,hugin")
    ('camera_info.yaml', 'panorama.pto')
    """
    return tuple(f for name in parse_formats(formats) if report or name != "report" for f in FORMATS[name])


class Written(dict):
    """What :func:`write_outputs` wrote: file name -> ``Path``, and ``refused``, a ``Note``
    (``Reason.UNREPRESENTABLE``) per format that ``"all"`` chose but that cannot hold the result."""

    refused: tuple[Note, ...] = ()


def _contents(result: CalibrationResult, name: str, out: Path) -> dict:
    """File name -> content of the format ``name`` (raises ``FormatRefused`` where it cannot hold ``result``)."""
    if name == "json":
        return {"calibration.json": calibration_to_json(result)}
    if name == "opencv":
        return {"opencv.yaml": opencv_writer(result)}
    if name == "colmap":
        return {f"colmap/{n}": text for n, text in colmap_text(result).items()}
    if name == "report":
        return {"report.html": render_html(result)}
    if name == "ros":
        return {ROS_FILE: ros_yaml_text(result)}
    if name == "kalibr":
        return {KALIBR_FILE: kalibr_yaml_text(result)}
    if name == "nerfstudio":
        return {NERFSTUDIO_FILE: nerfstudio_json(result, out)}
    return {HUGIN_FILE: hugin_pto_text(result)}


def write_outputs(
    result: CalibrationResult, out_dir, *, force: bool = False, report: bool = True, formats=None
) -> Written:
    """Write ``calibration.json``, ``opencv.yaml``, ``colmap/{cameras,images,points3D}.txt`` and ``report.html``
    (the default formats), or the ``formats`` chosen.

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
        Every file of :data:`ALL_OUTPUT_FILES` in the folder belongs to this run: under ``force``, an output of an
        earlier run that this one does not write (``report.html`` with ``report=False``) is removed.
    report : bool, default True
        Also write ``report.html`` (:func:`selfcal.report.render_html`) when the formats include it.
    formats : str or sequence, optional
        Writers by name (:func:`parse_formats`: ``"ros,kalibr"``, ``"default,hugin"``, ``"all"``); default
        :data:`DEFAULT_FORMATS`. A format named that cannot hold the result (:class:`~.formats.FormatRefused`,
        an ``InputError``: Kalibr's radtan and a ``k3``, a panorama of a moving camera) refuses the whole
        write; under ``"all"`` it is left out and named in ``refused``.

    Returns
    -------
    Written
        File name (as in :data:`FORMATS`) -> ``Path`` written, and ``refused`` (see :class:`Written`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from selfcal import Intrinsics
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL)
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "out"
    >>> sorted(write_outputs(r, out, report=False))
    ['calibration.json', 'colmap/cameras.txt', 'colmap/images.txt', 'colmap/points3D.txt', 'opencv.yaml']

    ``"all"`` leaves out what cannot hold the result (a panorama of a moving camera), and says why:

    >>> w = write_outputs(r, pathlib.Path(tempfile.mkdtemp()), formats="all", report=False)
    >>> sorted(w)[:3], [n.code.name for n in w.refused]
    (['calibration.json', 'camchain.yaml', 'camera_info.yaml'], ['UNREPRESENTABLE', 'UNREPRESENTABLE'])

    Nothing is replaced without ``force``:

    >>> write_outputs(r, out, report=False)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: refusing to overwrite existing output ...
    """
    if not isinstance(result, CalibrationResult):
        raise InputError(f"write_outputs needs a CalibrationResult, got {type(result).__name__}")
    out = Path(out_dir)
    every = isinstance(formats, str) and "all" in (n.strip() for n in formats.split(","))
    files, refused = {}, []
    for name in parse_formats(formats):
        if name == "report" and not report:
            continue
        try:
            files.update(_contents(result, name, out))
        except FormatRefused as exc:
            if not every:
                raise
            refused.append(Note(exc.code, f"not written: {exc}", parameters=exc.parameters))
    # the folder must hold one run: an output of an earlier run that this one does not write (report.html
    # under report=False) goes, in the same all-or-nothing step
    stale = [out / name for name in ALL_OUTPUT_FILES if name not in files]
    write_atomically({out / name: content for name, content in files.items()}, force=force, remove=stale)
    written = Written({name: out / name for name in files})
    written.refused = tuple(refused)
    return written


def write_report(result: CalibrationResult, path, *, force: bool = False) -> Path:
    """Write ``report.html`` alone, atomically (refuses to overwrite an existing file unless ``force``)."""
    return write_atomically({Path(path): render_html(result)}, force=force)[0]
