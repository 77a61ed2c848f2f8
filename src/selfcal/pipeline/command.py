"""The ``selfcal calibrate`` subcommand: its arguments (:func:`add_parser`) and what it does (:func:`run`) —
calibrate, write every output atomically (``selfcal.io.write_outputs``), print a summary (rich table, or one
JSON object with ``--json``). Errors propagate as ``SelfCalError`` for the CLI to print as one line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from ..errors import InputError
from ..io import OUTPUT_FILES, write_outputs
from .calibrate import calibrate
from .options import CalibrateOptions, leaves

__all__ = ["add_parser", "run", "COMMAND_FLAGS"]

#: The flags of the command itself (not options of ``calibrate``): where to write, what to print.
COMMAND_FLAGS = ("inputs", "out", "force", "no_report", "quiet", "json")


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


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
    c.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    c.add_argument("--force", action="store_true", help="replace existing outputs")
    c.add_argument("--no-report", action="store_true", help="do not write report.html")
    c.add_argument("--quiet", action="store_true", help="no progress bars, only the summary")
    c.add_argument(
        "--json", action="store_true", help="print one JSON object (machine-readable) and nothing else"
    )
    options = c.add_argument_group("calibration options (selfcal.pipeline.CalibrateOptions)")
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
    c.set_defaults(func=run)
    return c


def options_from_args(args) -> CalibrateOptions:
    """The :class:`CalibrateOptions` of parsed ``args`` (every option's flag, by its public name)."""
    values = {leaf.name: getattr(args, leaf.name) for leaf in leaves()}
    if values["image_size"] is not None:
        values["image_size"] = tuple(values["image_size"])
    return CalibrateOptions.from_flat(**values)


def _existing_outputs(out: Path) -> list[Path]:
    return [out / name for name in OUTPUT_FILES if (out / name).exists()]


def run(args) -> int:
    """Run ``selfcal calibrate`` for parsed ``args``; returns the exit code (0)."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if not args.force:
        clash = _existing_outputs(out)
        if clash:
            raise InputError(f"{clash[0]} already exists: use --force to replace the outputs in {out}")
    result = calibrate(args.inputs, options_from_args(args), progress=not (args.quiet or args.json))
    written = write_outputs(result, out, force=args.force, report=not args.no_report)
    if args.json:
        doc = result.summary()
        doc["outputs"] = {name: str(p) for name, p in written.items()}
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
        con.print(f"[yellow]warning:[/yellow] {w}")
    con.print(f"wrote {', '.join(sorted(written))} to {out}")
