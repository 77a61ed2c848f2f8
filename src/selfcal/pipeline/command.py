"""The ``selfcal calibrate`` subcommand: its arguments (:func:`add_parser`) and what it does (:func:`run`) —
calibrate, write every output atomically (``selfcal.io.write_outputs``), print a summary (rich table, or one
JSON object with ``--json``). Errors propagate as ``SelfCalError`` for the CLI to print as one line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import InputError
from .calibrate import DISTORTION_CHOICES, calibrate
from .choose import MODES
from .features import METHODS
from .inputs import DEFAULT_MAX_PIXELS

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Register ``calibrate`` on an ``argparse`` subparsers object."""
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
    c.add_argument(
        "--mode", choices=MODES, default="auto", help="calibration path (default: decided from the data)"
    )
    c.add_argument(
        "--distortion", choices=DISTORTION_CHOICES, default="auto", help="radial distortion (default auto)"
    )
    c.add_argument("--focal-guess", type=float, metavar="F", help="prior focal length, pixels")
    c.add_argument(
        "--fix-principal-point", action="store_true", help="hold the principal point at the image centre"
    )
    c.add_argument(
        "--zero-skew",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="assume zero skew (default yes)",
    )
    c.add_argument("--aspect", type=float, metavar="A", help="known aspect ratio fx/fy")
    c.add_argument("--features", choices=METHODS, default="sift", help="sift (default) or orb (fast)")
    c.add_argument("--every", type=int, default=1, metavar="N", help="use one frame in N (default 1)")
    c.add_argument("--max-frames", type=int, metavar="M", help="use at most M frames")
    c.add_argument("--max-pixels", type=int, default=DEFAULT_MAX_PIXELS, help="refuse larger images")
    c.add_argument("--image-size", type=int, nargs=2, metavar=("W", "H"), help="for correspondence files")
    c.add_argument("--force", action="store_true", help="replace existing outputs")
    c.add_argument("--no-report", action="store_true", help="do not write report.html")
    c.add_argument("--quiet", action="store_true", help="no progress bars, only the summary")
    c.add_argument(
        "--json", action="store_true", help="print one JSON object (machine-readable) and nothing else"
    )
    c.add_argument("--seed", type=int, default=0, help="random seed of the robust estimators (default 0)")
    c.set_defaults(func=run)
    return c


def _existing_outputs(out: Path) -> list[Path]:
    from ..io import OUTPUT_FILES

    return [out / name for name in OUTPUT_FILES if (out / name).exists()]


def run(args) -> int:
    """Run ``selfcal calibrate`` for parsed ``args``; returns the exit code (0)."""
    from ..io import write_outputs

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if not args.force:
        clash = _existing_outputs(out)
        if clash:
            raise InputError(f"{clash[0]} already exists: use --force to replace the outputs in {out}")
    result = calibrate(
        args.inputs,
        mode=args.mode,
        distortion=args.distortion,
        focal_guess=args.focal_guess,
        fix_principal_point=args.fix_principal_point,
        zero_skew=args.zero_skew,
        aspect=args.aspect,
        features=args.features,
        every=args.every,
        max_frames=args.max_frames,
        max_pixels=args.max_pixels,
        image_size=tuple(args.image_size) if args.image_size else None,
        rng=args.seed,
        progress=not (args.quiet or args.json),
    )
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
    from rich.console import Console
    from rich.table import Table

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
