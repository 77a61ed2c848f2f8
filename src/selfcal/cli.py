"""The ``selfcal`` command line: thin. It parses arguments, calls the library and prints one-line errors;
each subcommand lives in the library and is registered here.

Every failure is one line on stderr and a non-zero exit: 2 for a usage error or a ``SelfCalError`` (the
input or its refusal), 1 for the system (a disk full), 3 for a bug, 130 when interrupted. The messages name the
flags the user typed (``--focal-guess``), not the library's parameters; with ``--json`` the failure is also
printed on stdout as ``{"error": {"code", "message", "parameters"}}``
(:func:`selfcal.pipeline.command.error_document`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from . import __version__
from .batch.command import add_parser as add_batch_parser
from .demo import run_demo
from .errors import SelfCalError
from .pipeline.command import add_parser as add_calibrate_parser
from .pipeline.command import error_document, flag_message


class UsageError(Exception):
    """A command line argparse refuses (an unknown flag, a value of the wrong type); ``prog`` is the command."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog = prog


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are exceptions, so that :func:`main` prints them as one line (argparse
    prints the whole usage first); the subcommands' parsers are of this class too."""

    def error(self, message):
        raise UsageError(self.prog, f"{message} (see {self.prog} --help)")


def _cmd_demo(args) -> int:
    return run_demo(seed=args.seed, quiet=args.quiet)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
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
    add_batch_parser(sub)
    return p


def _fail(exc: BaseException, prefix: str, message: str, as_json: bool, status: int, code=None) -> int:
    """Print the failure: ``prefix: message`` on stderr and, with ``--json``, its JSON form on stdout."""
    message = " ".join(message.split())  # one line, whatever the exception's text holds
    print(f"{prefix}: {message}", file=sys.stderr)
    if as_json:
        try:
            print(json.dumps(error_document(exc, message, code=code)))
        except OSError:  # stdout closed: the line on stderr has said it
            pass
    return status


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    as_json = "--json" in argv
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        return _fail(exc, f"{exc.prog}: error", str(exc), as_json, 2, code="usage-error")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    as_json = bool(getattr(args, "json", False))
    try:
        return int(args.func(args) or 0)
    except SelfCalError as exc:
        return _fail(exc, "selfcal: error", flag_message(str(exc)), as_json, 2)
    except BrokenPipeError:  # the reader went away (`selfcal ... | head`): not an error of ours
        try:  # point stdout at devnull so that the flush at exit does not fail a second time
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):  # stdout is not a file descriptor (captured, replaced)
            pass
        return 0
    except KeyboardInterrupt as exc:
        return _fail(exc, "selfcal", "interrupted", as_json, 130)
    except (OSError, MemoryError) as exc:
        return _fail(exc, "selfcal: error", str(exc) or type(exc).__name__, as_json, 1)
    except Exception as exc:  # a bug: still one line for the user, and the type for the bug report
        return _fail(exc, f"selfcal: internal error ({type(exc).__name__})", str(exc), as_json, 3)


if __name__ == "__main__":
    raise SystemExit(main())
