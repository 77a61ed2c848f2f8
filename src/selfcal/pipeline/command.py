"""The ``selfcal calibrate`` subcommand: its arguments (:func:`add_parser`) and what it does (:func:`run`) —
check that ``--out`` can be written (before any work), calibrate, write every output atomically
(``selfcal.io.write_outputs``), print a summary (rich table, or one JSON object with ``--json``). Errors propagate
as ``SelfCalError`` for the CLI to print as one line; :func:`flag_message` words them with the flags the user
typed (``--focal-guess``, not ``focal_guess``) and :func:`error_document` is their JSON form for ``--json``::

    {"error": {"code": "too-few" | "input-error" | ..., "message": "...", "parameters": ["fx", ...]}}

``code`` is the ``selfcal.reasons.Reason`` value of a ``DegenerateError``, ``"input-error"`` for bad input,
``"usage-error"`` (a flag argparse refuses), ``"os-error"``, ``"interrupted"`` or ``"internal-error"`` (a bug)
otherwise.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

from ..errors import DegenerateError, InputError, SelfCalError
from ..io import ALL_OUTPUT_FILES, OUTPUT_FILES, write_outputs
from .calibrate import calibrate
from .options import CalibrateOptions, leaves

__all__ = [
    "add_parser",
    "add_option_flags",
    "options_from_args",
    "run",
    "check_output",
    "flag_message",
    "error_document",
    "COMMAND_FLAGS",
]

#: The flags of the command itself (not options of ``calibrate``): where to write, what to print.
COMMAND_FLAGS = ("inputs", "out", "force", "no_report", "quiet", "json")


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _as_flag(leaf, value: str) -> str:
    """``name=value`` as the user would type it: ``--focal-guess 800``, ``--fix-principal-point``."""
    flag = _flag(leaf.name)
    if isinstance(leaf.default, bool):
        if value == str(not leaf.default):
            return flag if not leaf.default else "--no-" + flag[2:]
        return f"without {flag}" if not leaf.default else flag
    return f"{flag} {' '.join(value.strip('()[]').replace(',', ' ').split())}".strip()


def flag_message(message: str) -> str:
    """``message`` with the option names of Python (``focal_guess``, ``fix_principal_point=True``,
    ``image_size=(W, H)``) as the command line's flags: a ``name=value`` anywhere, a name opening the message.

    Examples
    --------
    >>> flag_message("give a focal guess (focal_guess=800) or fix_principal_point=True")
    'give a focal guess (--focal-guess 800) or --fix-principal-point'
    >>> flag_message("seed must be a non-negative integer, got -1")
    '--seed must be a non-negative integer, got -1'
    >>> flag_message("m.csv: image size unknown: pass image_size=(W, H)")
    'm.csv: image size unknown: pass --image-size W H'
    """
    by_name = {leaf.name: leaf for leaf in leaves()}
    names = "|".join(sorted(by_name, key=len, reverse=True))
    message = re.sub(
        rf"(?<![\w-])({names})=(\([^()]*\)|[^\s,;)]+)",
        lambda m: _as_flag(by_name[m.group(1)], m.group(2)),
        message,
    )
    return re.sub(rf"^({names})(?= )", lambda m: _flag(m.group(1)), message)


def _code_of(exc: BaseException) -> str:
    if isinstance(exc, DegenerateError):
        return exc.code.value
    if isinstance(exc, SelfCalError):
        return "input-error" if isinstance(exc, InputError) else "error"
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted"
    return "os-error" if isinstance(exc, (OSError, MemoryError)) else "internal-error"


def error_document(exc: BaseException, message: str | None = None, *, code: str | None = None) -> dict:
    """The JSON form of a failure (module docstring); ``message`` defaults to ``str(exc)``, ``code`` to the
    exception's.

    Examples
    --------
    >>> from selfcal import DegenerateError
    >>> from selfcal.reasons import Reason
    >>> error_document(DegenerateError("fx undetermined", code=Reason.UNDETERMINED_PARAMETER, parameters=("fx",)))
    {'error': {'code': 'undetermined-parameter', 'message': 'fx undetermined', 'parameters': ['fx']}}
    """
    code = code or _code_of(exc)
    words = str(exc) if message is None else message
    return {"error": {"code": code, "message": words, "parameters": list(getattr(exc, "parameters", ()))}}


def add_parser(sub) -> argparse.ArgumentParser:
    """Register ``calibrate`` on an ``argparse`` subparsers object: the command's own flags, then one flag per
    option of :class:`~selfcal.pipeline.options.CalibrateOptions` (help from the option's doc)."""
    c = sub.add_parser(
        "calibrate",
        help="calibrate a camera from images, a folder, a glob, a video or a correspondence file",
        description="Self-calibrate a camera from ordinary images of an unknown scene and write calibration.json, "
        "opencv.yaml, a COLMAP text model and report.html to --out.",
    )
    c.add_argument(
        "inputs", nargs="+", metavar="INPUT", help="image files, a folder, a glob, a video or matches"
    )
    c.add_argument(
        "--out", required=True, type=Path, metavar="DIR", help="output folder (checked before any work)"
    )
    c.add_argument("--force", action="store_true", help="replace existing outputs")
    c.add_argument("--no-report", action="store_true", help="do not write report.html")
    c.add_argument("--quiet", action="store_true", help="no progress bars, only the summary")
    c.add_argument(
        "--json", action="store_true", help="print one JSON object (machine-readable) and nothing else"
    )
    add_option_flags(c)
    c.set_defaults(func=run)
    return c


def add_option_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per option of :class:`~selfcal.pipeline.options.CalibrateOptions` (help from the option's doc),
    in a group of ``parser`` (``selfcal calibrate``'s, ``selfcal batch``'s); :func:`options_from_args` reads
    them back."""
    options = parser.add_argument_group("calibration options (selfcal.pipeline.CalibrateOptions)")
    for leaf in leaves():
        help_ = leaf.doc if leaf.default is None else f"{leaf.doc} (default: {leaf.default})"
        if isinstance(leaf.default, bool):
            action = argparse.BooleanOptionalAction if leaf.default else "store_true"
            options.add_argument(
                _flag(leaf.name), dest=leaf.name, action=action, default=leaf.default, help=help_
            )
            continue
        options.add_argument(
            _flag(leaf.name),
            dest=leaf.name,
            type=leaf.kind,
            default=leaf.default,
            choices=leaf.choices,
            metavar=leaf.metavar,
            nargs=leaf.nargs,
            help=help_,
        )


def options_from_args(args) -> CalibrateOptions:
    """The :class:`CalibrateOptions` of parsed ``args`` (every option's flag, by its public name)."""
    values = {leaf.name: getattr(args, leaf.name) for leaf in leaves()}
    if values["image_size"] is not None:
        values["image_size"] = tuple(values["image_size"])
    return CalibrateOptions.from_flat(**values)


def _existing_outputs(out: Path, files=OUTPUT_FILES) -> list[Path]:
    return [out / name for name in files if (out / name).exists()]


def check_output(out: Path, *, force: bool = False, files=OUTPUT_FILES) -> None:
    """Refuse, before any work, an output folder that cannot be written: a file in its place, an existing
    output without ``force``, a folder (or the nearest existing parent of a new one) where no file can be
    created. Nothing is created: the probe is an anonymous temporary file. ``files``: the outputs that block
    the run without ``force`` (``selfcal calibrate`` passes every format's, ``selfcal.io.ALL_OUTPUT_FILES``).

    Raises
    ------
    InputError
        Naming ``--out`` and what is in the way.
    """
    out = Path(out)
    if out.is_symlink() and not out.exists():
        raise InputError(f"--out {out}: a broken symbolic link")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if not force:
        clash = _existing_outputs(out, files)
        if clash:
            raise InputError(f"{clash[0]} already exists: use --force to replace the outputs in {out}")
    home = out
    while not home.exists():  # the folder that would hold the new one
        home = home.parent
    if not home.is_dir():
        raise InputError(f"--out {out}: {home} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=home):
            pass
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create files in {home} ({exc.strerror or exc})") from None


def run(args) -> int:
    """Run ``selfcal calibrate`` for parsed ``args``; returns the exit code (0)."""
    out = Path(args.out)
    options = options_from_args(args)
    formats = options.output.formats
    # without --force any earlier output blocks, not only this run's: write_outputs leaves the folder
    # holding one run (under --force it removes what this run does not write), so refuse before the work
    check_output(out, force=args.force, files=ALL_OUTPUT_FILES)
    result = calibrate(args.inputs, options, progress=not (args.quiet or args.json))
    written = write_outputs(result, out, force=args.force, report=not args.no_report, formats=formats)
    if args.json:
        doc = result.summary()
        doc["outputs"] = {name: str(p) for name, p in written.items()}
        doc["warnings"] += [note.to_dict() for note in written.refused]
        json.dump(doc, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        _print_summary(result, written, out)
    return 0


def _print_summary(result, written, out: Path) -> None:
    con = Console()
    t = Table(title=f"selfcal: {result.method} ({result.configuration})", show_edge=False)
    t.add_column("parameter")
    t.add_column("value", justify="right")
    t.add_column("± 1σ", justify="right")
    for name in ("fx", "fy", "cx", "cy", "skew"):
        sd = result.stddev.get(name)
        t.add_row(name, f"{getattr(result.intrinsics, name):.2f}", "fixed" if sd is None else f"{sd:.2f}")
    con.print(t)
    if result.frames is not None and len(result.frames) > 1:
        focals = ", ".join(f"{f.fx:.1f}" for f in result.frames)
        con.print(f"per-frame focal length: {focals}")
    if result.rms is not None:
        con.print(f"residual RMS: {result.rms:.3f}")
    for r in result.reasons:
        con.print(f"[bold]why:[/bold] {r}")
    for w in result.warnings:
        con.print(f"[yellow]warning:[/yellow] {flag_message(w)}")
    for note in written.refused:
        con.print(f"[yellow]warning:[/yellow] {note}")
    con.print(f"wrote {', '.join(sorted(written))} to {out}")
