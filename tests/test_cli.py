"""The CLI shell: errors reach the user as one line and a non-zero exit, never a traceback."""

import pytest

from selfcal import DegenerateError, cli


def test_no_command_prints_help(capsys):
    assert cli.main([]) == 0
    assert "usage: selfcal" in capsys.readouterr().out


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("selfcal ")


@pytest.mark.parametrize(
    "error, code, text",
    [
        (DegenerateError("pure rotation: no epipolar geometry"), 2, "selfcal: error: pure rotation"),
        (OSError("disk full"), 1, "selfcal: error: disk full"),
        (RuntimeError("boom"), 3, "internal error (RuntimeError): boom"),
    ],
)
def test_errors_are_one_line(monkeypatch, capsys, error, code, text):
    def fail(_args):
        raise error

    parser = cli.build_parser()
    args = parser.parse_args(["demo"])
    args.func = fail
    monkeypatch.setattr(cli, "build_parser", lambda: _FixedParser(args))
    assert cli.main(["demo"]) == code
    err = capsys.readouterr().err
    assert text in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_broken_pipe_is_quiet(monkeypatch, capsys):
    def fail(_args):
        raise BrokenPipeError(32, "Broken pipe")

    args = cli.build_parser().parse_args(["demo"])
    args.func = fail
    monkeypatch.setattr(cli, "build_parser", lambda: _FixedParser(args))
    assert cli.main(["demo"]) == 0
    assert capsys.readouterr().err == ""


class _FixedParser:
    def __init__(self, args):
        self._args = args

    def parse_args(self, argv):
        return self._args

    def print_help(self):  # pragma: no cover - not reached
        pass
