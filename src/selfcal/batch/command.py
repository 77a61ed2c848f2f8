"""The ``selfcal batch`` subcommand: its arguments (:func:`add_parser`: the batch's own flags, then every
option of ``selfcal calibrate``, applied to each sequence under a manifest row's own) and what it does
(:func:`run`: :func:`selfcal.batch.batch`, then a table of the sequences, or the summary's JSON with ``--json``).

The exit status is 0 when every sequence calibrated, 2 when one refused or failed (the summary says which and
why), 130 when interrupted (the summary of what finished is written first).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from ..pipeline.command import add_option_flags, flag_message, options_from_args
from .runner import batch

__all__ = ["add_parser", "run", "COMMAND_FLAGS"]

#: The flags of the command itself (not options of ``calibrate``).
COMMAND_FLAGS = (
    "inputs",
    "out",
    "scheduler",
    "workers",
    "memory_limit",
    "force",
    "no_report",
    "quiet",
    "json",
)


def add_parser(sub) -> argparse.ArgumentParser:
    """Register ``batch`` on an ``argparse`` subparsers object."""
    b = sub.add_parser(
        "batch",
        help="calibrate many sequences (folders, videos, correspondence files, a manifest) on dask",
        description="Calibrate each INPUT as a sequence on dask.distributed (a local cluster, or --scheduler): "
        "its outputs in DIR/<name>/, the summary in DIR/summary.csv, summary.json and index.html. A rerun "
        "skips the sequences complete from an earlier one. Exit status 0 when every sequence calibrated, 2 "
        "when one refused or failed.",
    )
    b.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="a sequence each (a folder, a video, a correspondence file, a glob) or a manifest (JSON/CSV, one "
        "sequence per row with its own options)",
    )
    b.add_argument("--out", required=True, type=Path, metavar="DIR", help="the batch's output folder")
    b.add_argument(
        "--scheduler", metavar="ADDRESS", help="a running dask scheduler (default: a local cluster)"
    )
    b.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the cores)")
    b.add_argument(
        "--memory-limit", default="auto", metavar="BYTES", help="per local worker, e.g. 4GB (default: auto)"
    )
    b.add_argument("--force", action="store_true", help="run every sequence again, replacing its outputs")
    b.add_argument("--no-report", action="store_true", help="do not write the sequences' report.html")
    b.add_argument("--quiet", action="store_true", help="no progress bar, only the table")
    b.add_argument(
        "--json", action="store_true", help="print the summary as JSON (summary.json) and nothing else"
    )
    add_option_flags(b)
    b.set_defaults(func=run)
    return b


def run(args) -> int:
    """Run ``selfcal batch`` for parsed ``args``; returns the exit code (the module's docstring)."""
    result = batch(
        args.inputs,
        args.out,
        options_from_args(args),
        scheduler=args.scheduler,
        n_workers=args.workers,
        memory_limit=args.memory_limit,
        force=args.force,
        report=not args.no_report,
        progress=not (args.quiet or args.json),
    )
    if args.json:
        sys.stdout.write((Path(args.out) / "summary.json").read_text(encoding="utf-8"))
    else:
        _print_table(result)
    return 0 if result.ok else 2


def _print_table(result) -> None:
    con = Console()
    t = Table(title=f"selfcal batch: {result.out}", show_edge=False)
    for name, justify in (
        ("sequence", "left"),
        ("status", "left"),
        ("method", "left"),
        ("fx ± 1σ", "right"),
        ("s", "right"),
        ("reason / warnings", "left"),
    ):
        t.add_column(name, justify=justify)
    for r in result.records:
        focal = "" if r.fx is None else f"{r.fx:.1f}" + ("" if r.fx_sd is None else f" ± {r.fx_sd:.1f}")
        note = flag_message(r.reason) if r.reason else (f"{len(r.warnings)} warnings" if r.warnings else "")
        status = f"{r.status} (earlier run)" if r.skipped else r.status
        t.add_row(r.name, status, r.method or "", focal, f"{r.seconds:.1f}", note)
    con.print(t)
    counts = ", ".join(f"{result.counts.get(s, 0)} {s}" for s in ("ok", "refused", "failed"))
    con.print(f"{counts}; summary in {result.out / 'index.html'}")
