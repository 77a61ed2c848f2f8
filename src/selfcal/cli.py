"""The ``selfcal`` command line: thin. It parses arguments, calls the library and prints one-line errors;
each subcommand lives in the library and is registered here."""

from __future__ import annotations

import argparse
import os
import sys

from . import __version__
from .demo import run_demo
from .errors import SelfCalError
from .pipeline.command import add_parser as add_calibrate_parser


def _cmd_demo(args) -> int:
    return run_demo(seed=args.seed, quiet=args.quiet)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="selfcal",
        description="Calibrate a camera from ordinary images of an unknown scene (no target).",
    )
    p.add_argument("--version", action="version", version=f"selfcal {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    d = sub.add_parser(
        "demo", help="run the pipeline on rendered images of a known camera and compare with the truth"
    )
    d.add_argument("--seed", type=int, default=0, help="random seed of the simulated scene (default 0)")
    d.add_argument("--quiet", action="store_true", help="print only the summary")
    d.set_defaults(func=_cmd_demo)
    add_calibrate_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except SelfCalError as exc:
        print(f"selfcal: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (`selfcal ... | head`): not an error of ours
        try:  # point stdout at devnull so that the flush at exit does not fail a second time
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):  # stdout is not a file descriptor (captured, replaced)
            pass
        return 0
    except KeyboardInterrupt:
        print("selfcal: interrupted", file=sys.stderr)
        return 130
    except (OSError, MemoryError) as exc:
        print(f"selfcal: error: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one line for the user, and the type for the bug report
        print(f"selfcal: internal error ({type(exc).__name__}): {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    raise SystemExit(main())
