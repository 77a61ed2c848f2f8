"""Tests of ``selfcal demo`` (:func:`selfcal.demo.run_demo`) and of the command line's ``--version``/``--help``."""

import os
import re
import subprocess
import sys

import pytest
from rich.console import Console

import selfcal
from selfcal import demo
from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason


def run(**kwargs):
    console = Console(record=True, width=200)
    rc = demo.run_demo(console=console, **kwargs)
    return rc, console.export_text()


def cli(*args, timeout=600, env=None):
    return subprocess.run(
        [sys.executable, "-m", "selfcal", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        env=env,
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


def refuse(*args):
    raise DegenerateError(
        "pure translation: the motion does not determine the focal length", code=Reason.PURE_TRANSLATION
    )


def test_a_refusal_is_printed_and_the_demo_goes_on(monkeypatch):
    monkeypatch.setattr(demo, "_moving", refuse)
    rc, out = run(seed=0, stages=("two-view", "moving"))
    assert rc == 2  # the moving scene is one the demo states an accuracy for
    assert "refused" in out and "does not determine the focal length" in out
    assert "moving camera: no answer, the demo states 1%" in out
    assert "Two-view geometry" in out  # the stage before still ran


def test_every_scene_refused_is_a_failure(monkeypatch):
    for stage in ("_moving", "_rotating", "_fisheye"):
        monkeypatch.setattr(demo, stage, refuse)
    rc, out = run(seed=0, quiet=True, stages=("moving", "rotating", "fisheye"))
    assert rc == 2
    assert out.count("refused (DegenerateError") == 3 and "outside the stated accuracy" in out


def test_a_refused_fisheye_alone_does_not_fail(monkeypatch):
    monkeypatch.setattr(demo, "_fisheye", refuse)
    rc, out = run(seed=0, quiet=True, stages=("fisheye",))
    assert rc == 0 and "refused" in out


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


def _summary(out: str) -> dict[str, list[tuple[float, float]]]:
    """``{scene: [(focal error %, principal point error px), ...]}`` from the demo's summary table."""
    figures, scene = {}, ""
    for line in out.splitlines():
        cells = [c.strip() for c in line.split("│")[1:-1]]
        if len(cells) != 7 or cells[0] == "scene":
            continue
        scene = cells[0] or scene
        if cells[4].endswith("%"):
            figures.setdefault(scene, []).append((float(cells[4][:-1]), float(cells[5].removesuffix(" px"))))
    return figures


def test_selfcal_demo_runs_end_to_end():
    """``python -m selfcal demo`` renders the four scenes, calibrates each within the stated accuracy."""
    res = cli("demo", "--quiet", env={**os.environ, "COLUMNS": "200"})
    assert res.returncode == 0, res.stdout + res.stderr
    out = res.stdout
    assert "estimate against truth" in out and "demo finished" in out
    for scene in ("two-view", "moving", "rotating", "fisheye"):
        assert scene in out
    assert "internal error" not in out and "Traceback" not in res.stderr
    figures = _summary(out)
    # Seed 0 (README): moving 0.05 %, 0.8 px; rotating 0.02 % and 0.05 % (frames 0 and 5), 0.2 and 0.2 px.
    assert len(figures["moving camera"]) == 1 and len(figures["rotating + zoom"]) == 2
    for scene in ("moving camera", "rotating + zoom"):
        for focal, pp in figures[scene]:
            assert focal < 1.0 and pp < 5.0  # percent, pixels
    # the 180 degree fisheye through the bundle adjustment's fisheye branch: 0.47 %, 2.7 px (OPENCV_FISHEYE)
    assert len(figures["fisheye"]) == 1, out
    for focal, pp in figures["fisheye"]:
        assert focal < 1.5 and pp < 6.0


def test_version_and_help():
    res = cli("--version", timeout=60)
    assert res.returncode == 0
    assert res.stdout.strip() == f"selfcal {selfcal.__version__}"
    res = cli("--help", timeout=60)
    assert res.returncode == 0
    assert "usage: selfcal" in res.stdout and "demo" in res.stdout
    res = cli("demo", "--help", timeout=60)
    assert res.returncode == 0 and "--seed" in res.stdout
