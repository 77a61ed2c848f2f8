"""Tests of ``selfcal demo`` (:func:`selfcal.demo.run_demo`) and of the command line's ``--version``/``--help``."""

import re
import subprocess
import sys

import pytest
from rich.console import Console

import selfcal
from selfcal import demo
from selfcal.errors import DegenerateError, InputError


def run(**kwargs):
    console = Console(record=True, width=200)
    rc = demo.run_demo(console=console, **kwargs)
    return rc, console.export_text()


def cli(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "selfcal", *args], capture_output=True, text=True, timeout=timeout, check=False
    )


def test_two_view_stage_recovers_the_true_geometry():
    rc, out = run(seed=0, stages=("two-view",))
    assert rc == 0
    assert "Two-view geometry" in out and "estimate against truth" in out
    rows = re.findall(
        r"│\s+(\d)-(\d) │\s+(\d+) │\s+(\d+) │\s+(\d+)% │\s+([\d.]+) │\s+([\d.]+) │\s+(\w+) │", out
    )
    assert len(rows) >= 4
    for _, _, matches, inliers, correct, rms_est, rms_true, _ in rows:
        assert int(inliers) >= 100 and int(inliers) <= int(matches)
        assert int(correct) >= 95  # inliers that the true depth carries onto their match
        assert float(rms_est) < 0.6 and float(rms_true) < 1.0  # px
    # A non-planar scene: model selection finds general two-view geometry (a wide pair may see mostly one wall).
    configs = [r[-1] for r in rows]
    assert configs.count("GENERAL") >= len(rows) - 1 or set(configs) == {"n/a"}
    angles = re.findall(r"│\s+([\d.]+) / ([\d.]+) │\s+([\d.]+) │", out)
    assert angles
    for est, true, t_err in angles:
        assert abs(float(est) - float(true)) < 1.5 and float(t_err) < 3.0  # degrees
    assert re.search(r"inliers to true F <= 0\.\d\d px", out)


def test_quiet_prints_only_the_summary():
    rc, out = run(seed=0, quiet=True, stages=("two-view",))
    assert rc == 0
    assert "Two-view geometry" not in out and "estimate against truth" in out
    assert "demo finished" in out


def test_a_refusal_is_printed_and_the_demo_goes_on(monkeypatch):
    def refuse(*args):
        raise DegenerateError("pure translation: the motion does not determine the focal length")

    monkeypatch.setattr(demo, "_moving", refuse)
    rc, out = run(seed=0, stages=("two-view", "moving"))
    assert rc == 0
    assert "refused" in out and "does not determine the focal length" in out
    assert "Two-view geometry" in out  # the stage before still ran


def test_an_internal_error_is_reported_with_a_nonzero_exit(monkeypatch):
    def bug(*args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(demo, "_moving", bug)
    rc, out = run(seed=0, quiet=True, stages=("moving",))
    assert rc == 1
    assert "internal error" in out and "ZeroDivisionError" in out and "with errors" in out


def test_unknown_stage_is_refused():
    with pytest.raises(InputError, match="unknown demo stages"):
        demo.run_demo(stages=("everything",))


def test_selfcal_demo_runs_end_to_end():
    """``python -m selfcal demo`` renders the three scenes, calibrates each and exits 0."""
    res = cli("demo", "--quiet")
    assert res.returncode == 0, res.stdout + res.stderr
    out = res.stdout
    assert "estimate against truth" in out and "demo finished" in out
    for scene in ("two-view", "moving", "rotating", "fisheye"):
        assert scene in out
    assert "internal error" not in out and "Traceback" not in res.stderr


def test_version_and_help():
    res = cli("--version", timeout=60)
    assert res.returncode == 0
    assert res.stdout.strip() == f"selfcal {selfcal.__version__}"
    res = cli("--help", timeout=60)
    assert res.returncode == 0
    assert "usage: selfcal" in res.stdout and "demo" in res.stdout
    res = cli("demo", "--help", timeout=60)
    assert res.returncode == 0 and "--seed" in res.stdout
