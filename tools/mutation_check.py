"""Mutation check: does the test suite fail when a core function is wrong? (issue 17; not part of the test suite)

Each mutant flips one operator or constant in a core function (the Kruppa equations, the BIC choice of the lens,
the residual check of the verdict, the COLMAP and OpenCV writers, the focal length at the pipeline's exit). For
each, the script copies ``src/`` to a temporary folder, applies the mutant there (the working tree is never
touched: other people may be importing it), and runs the tests that should catch it with that copy first on
``PYTHONPATH``. A mutant is *killed* when the tests fail, *survived* when they pass; a mutant whose original text
is no longer in the file is *stale* (the code moved: update the table).

Usage::

    python tools/mutation_check.py [--quick] [--only NAME ...] [--json PATH] [--timeout S]

``--quick`` runs the mutants whose tests take seconds (not the pipeline's exit, whose tests calibrate rendered
images). The exit status is 1 when a mutant survived.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str  # under src/selfcal
    old: str
    new: str
    tests: tuple[str, ...]
    quick: bool = True
    select: str = ""  # pytest -k expression: the tests of those files that concern the mutant
    marker: str = ""  # pytest -m expression (``"slow"`` for the tests kept out of the default run)


#: calibrate's last line, and mutants of its result (a frozen dataclass, so ``dataclasses.replace``)
_EXIT = "return exif_cross_check(result, prior)"
_SCALE = "(lambda k: k.__class__(k.fx * 1.05, k.fy * 1.05, k.cx, k.cy, k.skew))"
_EXIT_FOCAL = (
    f"return exif_cross_check(__import__('dataclasses').replace(result, intrinsics={_SCALE}(result.intrinsics),"
    f" frames=None if result.frames is None else tuple(map({_SCALE}, result.frames))), prior)"
)
_EXIT_SIGMA = (
    "return exif_cross_check(__import__('dataclasses').replace(result, stddev={k: 2 * v for k, v in"
    " result.stddev.items()}, covariance=None if result.covariance is None else 4 * result.covariance,"
    " diagnostics=__import__('dataclasses').replace(result.diagnostics, frame_stddev=None if"
    " result.diagnostics.frame_stddev is None else tuple({k: 2 * v for k, v in sd.items()} for sd in"
    " result.diagnostics.frame_stddev))), prior)"
)
#: the paths whose tests must each catch a focal 5 % off at the exit: (what, test files, -k, -m)
_EXIT_TESTS = (
    ("moving", ("tests/pipeline/test_calibrate.py",), "moving", ""),
    ("rotating and zooming", ("tests/pipeline/test_calibrate.py",), "rotating_zooming", ""),
    ("video", ("tests/pipeline/test_calibrate.py", "tests/pipeline/test_video.py"), "video", ""),
    ("lens", ("tests/pipeline/test_lens_path.py",), "", ""),
    ("distortion path", ("tests/pipeline/test_distortion_mode.py",), "", ""),
    ("correspondence file", ("tests/pipeline/test_calibrate.py",), "correspondence", ""),
    ("real images", ("tests/pipeline/test_real_data.py",), "strecha", "slow"),
)


MUTANTS = (
    Mutant(
        "kruppa: minus -> plus in the Kruppa equations",
        "kruppa/equations.py",
        "k[a] * kp[b] - kp[a] * k[b]",
        "k[a] * kp[b] + kp[a] * k[b]",
        ("tests/kruppa/test_equations.py",),
    ),
    Mutant(
        "lens: BIC keeps the most complex candidate within the margin",
        "lens.py",
        "return min(within, key=lambda i: rank[i]), scores",
        "return max(within, key=lambda i: rank[i]), scores",
        ("tests/test_lens.py", "tests/rotating/test_lens.py"),
    ),
    Mutant(
        "lens: BIC margin doubled",
        "lens.py",
        "scores[i] <= scores.min() + margin",
        "scores[i] <= scores.min() + 2 * margin",
        ("tests/test_lens.py", "tests/rotating/test_lens.py"),
    ),
    Mutant(
        "verdict: residual check allows 10x the noise",
        "pipeline/stages/verdict.py",
        "if not ratio <= RESIDUAL_FACTOR:",
        "if not ratio <= 10 * RESIDUAL_FACTOR:",
        ("tests/pipeline/test_verdict.py",),
    ),
    Mutant(
        "colmap: no half-pixel shift",
        "io/colmap.py",
        "_SHIFT = 0.5",
        "_SHIFT = 0.0",
        ("tests/io/test_colmap.py",),
    ),
    Mutant(
        "colmap: names with spaces written as-is",
        "io/colmap.py",
        '_UNSAFE = re.compile(r"[%\\s]")',
        '_UNSAFE = re.compile(r"[%]")',
        ("tests/io/test_colmap.py",),
        select="names or folders or repeated",
    ),
    Mutant(
        "opencv.yaml: camera matrix transposed",
        "io/opencv_yaml.py",
        'fs.write("camera_matrix", result.intrinsics.K)',
        'fs.write("camera_matrix", result.intrinsics.K.T)',
        ("tests/io/test_opencv_yaml.py",),
    ),
    *(
        Mutant(
            f"pipeline: every focal length 5 % high at calibrate's exit ({what})",
            "pipeline/calibrate.py",
            _EXIT,
            _EXIT_FOCAL,
            tests,
            quick=False,
            select=select,
            marker=marker,
        )
        for what, tests, select, marker in _EXIT_TESTS
    ),
    Mutant(
        "pipeline: every stated standard deviation doubled at calibrate's exit",
        "pipeline/calibrate.py",
        _EXIT,
        _EXIT_SIGMA,
        ("tests/pipeline/test_uncertainty.py",),
        quick=False,
        marker="slow",  # one scene cannot tell an inflated sigma from a lucky draw: 16 scenes, 80 s
    ),
    Mutant(
        "bundle: the covariance inflated 4x (sigma 2x)",
        "motion/bundle.py",
        "cov = cov[:nk, :nk] * (scale2 / sigma2 if sigma2 > 0 else 1.0)",
        "cov = 4 * cov[:nk, :nk] * (scale2 / sigma2 if sigma2 > 0 else 1.0)",
        ("tests/motion/test_bundle.py",),
    ),
)


def run_mutant(m: Mutant, src: Path, timeout: float) -> dict:
    """Apply ``m`` in the copy ``src``, run its tests against it, restore the file."""
    target = src / "selfcal" / m.path
    original = target.read_text(encoding="utf-8")
    if original.count(m.old) != 1:
        return {"name": m.name, "status": "stale", "seconds": 0.0}
    target.write_text(original.replace(m.old, m.new), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(src), "OPENBLAS_NUM_THREADS": "1"}
    tests = [t for t in m.tests if (ROOT / t).exists()]  # a test file may be new or gone
    cmd = [sys.executable, "-m", "pytest", *tests, "-q", "-x", "-p", "no:cacheprovider", "--no-header"]
    if m.select:
        cmd += ["-k", m.select]
    if m.marker:
        cmd += ["-m", m.marker]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
        status = {0: "survived", 1: "killed"}.get(proc.returncode, f"error (pytest exit {proc.returncode})")
        tail = (proc.stdout.strip().splitlines() or [""])[-1]
    except subprocess.TimeoutExpired:
        status, tail = "timeout", f"over {timeout:.0f} s"
    finally:
        target.write_text(original, encoding="utf-8")
    return {"name": m.name, "status": status, "seconds": round(time.perf_counter() - t0, 1), "pytest": tail}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="only the mutants whose tests take seconds")
    p.add_argument("--only", nargs="+", metavar="WORD", help="only the mutants whose name contains a WORD")
    p.add_argument("--json", type=Path, metavar="PATH", help="write the outcomes as JSON")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant (default 900)")
    args = p.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.quick or m.quick]
    if args.only:
        chosen = [m for m in chosen if any(w in m.name for w in args.only)]
    with tempfile.TemporaryDirectory(prefix="selfcal-mutants-") as tmp:
        src = Path(tmp) / "src"
        shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        check = subprocess.run(
            [sys.executable, "-c", "import selfcal; print(selfcal.__file__)"],
            env={**os.environ, "PYTHONPATH": str(src)},
            capture_output=True,
            text=True,
            cwd=tmp,
        )
        if not check.stdout.startswith(str(src)):
            print(
                f"the copy is not imported first ({check.stdout.strip()}): cannot check mutants",
                file=sys.stderr,
            )
            return 2
        results = []
        for m in chosen:
            r = run_mutant(m, src, args.timeout)
            results.append(r)
            print(f"{r['status']:>9}  {r['seconds']:7.1f} s  {m.name}", flush=True)
    killed = sum(r["status"] == "killed" for r in results)
    survived = [r["name"] for r in results if r["status"] == "survived"]
    print(f"{killed} of {len(results)} mutants killed; survived: {', '.join(survived) or 'none'}")
    if args.json:
        args.json.write_text(
            json.dumps({"results": results, "killed": killed, "total": len(results)}, indent=2)
        )
    return 1 if survived else 0


if __name__ == "__main__":
    raise SystemExit(main())
