"""Every option of ``selfcal calibrate`` (each leaf of ``selfcal.pipeline.options``) reaches the library with the
value typed, and a value of it changes the run.

The table :data:`CASES` holds, per option, a command-line value other than the default and the value
``calibrate`` must receive: a new option without a row fails :func:`test_every_option_has_a_case`. Where the
effect is cheap to see without a calibration (it refuses, reads other frames, checks the size), the run itself is
compared with the default run's; the effects on the estimate (priors, mode, seed) are the pipeline's end-to-end
tests' (tests/pipeline/test_calibrate.py) and the slow real-data tests'.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from selfcal import Intrinsics, cli
from selfcal.io import OUTPUT_FILES
from selfcal.pipeline import command
from selfcal.pipeline.options import leaves
from selfcal.records import CalibrationResult, Configuration
from selfcal.simulate import multi_view

#: public name -> (arguments after the input, the value calibrate receives)
CASES = {
    "mode": (["--mode", "rotating"], "rotating"),
    "distortion": (["--distortion", "none"], "none"),
    "seed": (["--seed", "7"], 7),
    "every": (["--every", "2"], 2),
    "max_frames": (["--max-frames", "2"], 2),
    "max_pixels": (["--max-pixels", "1000"], 1000),
    "image_size": (["--image-size", "64", "48"], (64, 48)),
    "recursive": (["--recursive"], True),
    "features": (["--features", "orb"], "orb"),
    "max_features": (["--max-features", "100"], 100),
    "threshold": (["--threshold", "2.5"], 2.5),
    "focal_guess": (["--focal-guess", "800"], 800.0),
    "fix_principal_point": (["--fix-principal-point"], True),
    "zero_skew": (["--no-zero-skew"], False),
    "aspect": (["--aspect", "1.5"], 1.5),
    "use_exif": (["--use-exif"], True),
    "format": (["--format", "json,ros"], "json,ros"),
}
LEAVES = {leaf.name: leaf for leaf in leaves()}


def test_every_option_has_a_case():
    assert sorted(CASES) == sorted(LEAVES), "add a row to CASES for each new option of CalibrateOptions"


@pytest.mark.parametrize("name", sorted(LEAVES))
def test_the_flag_reaches_calibrate(name, tmp_path, monkeypatch):
    """``selfcal calibrate x --flag value``: calibrate receives the value (not the default) for that option and
    the defaults for every other."""
    seen = []

    def fake(inputs, options, progress=True):
        seen.append(options.flat())
        raise command.InputError("stop here")

    monkeypatch.setattr(command, "calibrate", fake)
    args, value = CASES[name]
    assert value != LEAVES[name].default
    code = cli.main(["calibrate", str(tmp_path / "x.png"), "--out", str(tmp_path / "o"), "--quiet", *args])
    assert code == 2 and len(seen) == 1
    assert seen[0][name] == value
    others = {k: v for k, v in seen[0].items() if k != name}
    assert others == {k: leaf.default for k, leaf in LEAVES.items() if k != name}


def _run(capsys, *argv) -> dict:
    """The CLI's JSON document (the result's summary, or the error) for ``argv``."""
    cli.main(["calibrate", *map(str, argv), "--json"])
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """Four tiny textured images (no scene in common: the run stops at the matches, quickly), one subfolder."""
    d = tmp_path_factory.mktemp("frames")
    rng = np.random.default_rng(0)
    (d / "sub").mkdir()
    for k in range(4):
        img = cv2.GaussianBlur(rng.integers(0, 256, (96, 128), dtype=np.uint8), (5, 5), 1.5)
        cv2.imwrite(str(d / f"f{k}.png"), img)
    cv2.imwrite(str(d / "sub" / "g.png"), img)
    return d


def _message(doc) -> str:
    return doc["error"]["message"] if "error" in doc else json.dumps(doc)


@pytest.mark.parametrize(
    ("name", "effect"),
    [
        ("max_pixels", "exceeds the limit of 1000"),  # every frame refused before decoding
        ("image_size", "64x48"),  # a size the images do not have
        ("every", None),
        ("max_frames", None),
        ("recursive", None),
    ],
)
def test_the_value_changes_the_run(name, effect, frames, tmp_path, capsys):
    default = _run(capsys, frames, "--out", tmp_path / "a")
    changed = _run(capsys, frames, "--out", tmp_path / "b", *CASES[name][0])
    assert _message(changed) != _message(default)
    if effect:
        assert effect in _message(changed)


def test_mode_changes_the_run_on_correspondences(tmp_path, capsys):
    """A general-motion correspondence file: ``--mode rotating`` refuses it for want of homographies (in a
    second), where auto would take the moving path."""
    rng = np.random.default_rng(0)
    scene = multi_view(rng, n_views=3, n_points=60, noise=0.3, rotation_deg=(10, 30), translation=(1.5, 3))
    obs = scene.observations
    tracks = [[None if np.isnan(p[0]) else p.tolist() for p in obs[:, n]] for n in range(obs.shape[1])]
    path = tmp_path / "m.json"
    path.write_text(json.dumps({"image_size": list(scene.image_size), "tracks": tracks}))
    doc = _run(capsys, path, "--out", tmp_path / "o", "--mode", "rotating")
    assert doc["error"]["code"] == "no-homography" or "homograph" in doc["error"]["message"]


def test_format_changes_the_files_written(tmp_path, monkeypatch):
    """``--format json,ros`` writes calibration.json and camera_info.yaml where the default writes json,
    opencv, colmap and the report (the calibration itself replaced by a fixed answer: this is the CLI's part)."""
    answer = CalibrationResult(
        Intrinsics(800, 800, 319.5, 239.5), (640, 480), "moving", Configuration.GENERAL
    )
    calls = []
    monkeypatch.setattr(
        command, "calibrate", lambda inputs, options, progress=True: calls.append(1) or answer
    )
    written = {}
    for d, args in (("a", []), ("b", CASES["format"][0])):
        assert cli.main(["calibrate", "x.png", "--out", str(tmp_path / d), "--quiet", *args]) == 0
        written[d] = sorted(
            str(q.relative_to(tmp_path / d)) for q in (tmp_path / d).rglob("*") if q.is_file()
        )
    assert written["a"] == sorted(OUTPUT_FILES)
    assert written["b"] == ["calibration.json", "camera_info.yaml"]
    # an earlier run's opencv.yaml blocks a run that would not write one, before any work, without --force
    calls.clear()
    assert cli.main(["calibrate", "x.png", "--out", str(tmp_path / "a"), "--quiet", *CASES["format"][0]]) == 2
    assert calls == []
