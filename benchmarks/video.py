"""Benchmark of a moving camera's video (mp4) at ``--every`` 1 to 6: right (within 1 %) or refused, never wrong.

Issue 11. Per seed: a rendered walk (``selfcal.simulate``: the boxes scene, 640x480, f = 576, principal point off
the centre) along a smooth arc of ``ARC_DEG`` degrees in ``FRAMES`` frames, the camera looking at the boxes with a
slowly varying aim, written as an mp4 (OpenCV's ``mp4v`` codec: lossy, as a phone's clip is); then
``selfcal.calibrate(clip, every=k)`` for k = 1..6. A run is *right* when fx and fy are within 1 % of the truth,
*refused* on a ``SelfCalError``, else *wrong* (the only outcome that fails the goal). The stated |z| of fx is
reported beside.

    python benchmarks/video.py [--quick] [--json PATH] [--seeds S ...] [--every K ...]

``--quick``: one seed. Writes ``benchmarks/results/video.md``. The seconds are wall time and the calibrating
process's CPU time (the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

import selfcal
from selfcal import Intrinsics
from selfcal.pipeline.tracks import MAX_KEYFRAMES
from selfcal.simulate import look_at, make_scene, render_sequence

RESULTS = Path(__file__).parent / "results" / "video.md"
SIZE = (640, 480)
K_TRUE = Intrinsics(576.0, 576.0, 332.3, 232.3)
FRAMES = 48
ARC_DEG = 50.0
EVERY = (1, 2, 3, 4, 5, 6)
SEEDS = (0, 1, 2)
TARGET = np.array([0.0, 0.4, 3.0])


def clip(seed: int, path: Path, *, size=SIZE, K: Intrinsics = K_TRUE, frames: int = FRAMES) -> None:
    """Render the walk (``frames`` frames of ``size`` through ``K``) and write it to ``path`` (mp4v)."""
    rng = np.random.default_rng(seed)
    scene = make_scene(rng)
    phase = rng.uniform(0, 2 * np.pi, 3)
    Rs, ts = [], []
    for s in np.linspace(0.0, 1.0, frames):
        ang = np.deg2rad(ARC_DEG * (s - 0.5))
        C = TARGET + np.array(
            [4.2 * np.sin(ang), -0.2 + 0.3 * np.sin(2 * np.pi * s + phase[0]), -4.2 * np.cos(ang)]
        )
        aim = TARGET + 0.3 * np.array([np.sin(2 * np.pi * s + phase[1]), 0.5 * np.sin(np.pi * s), 0.0])
        R, t = look_at(C, aim, roll_deg=4 * np.sin(2 * np.pi * s + phase[2]))
        Rs.append(R)
        ts.append(t)
    seq = render_sequence(scene, K, np.array(Rs), np.array(ts), size, rng=rng, n_points=0)
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 24, size)
    for im in seq.images:
        vw.write(cv2.cvtColor(im, cv2.COLOR_GRAY2BGR))
    vw.release()


def run(path: Path, every: int) -> dict:
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        r = selfcal.calibrate(path, every=every, progress=False)
    except selfcal.SelfCalError as exc:
        code = getattr(getattr(exc, "code", None), "name", None)
        return {
            "outcome": "refused",
            "code": code,
            "reason": str(exc),
            "seconds": time.perf_counter() - t0,
            "cpu_seconds": time.process_time() - c0,
        }
    e = {k: 100 * (getattr(r.intrinsics, k) / getattr(K_TRUE, k) - 1) for k in ("fx", "fy")}
    sd = r.stddev.get("fx")
    return {
        "outcome": "right" if max(abs(v) for v in e.values()) <= 1.0 else "wrong",
        "method": r.method,
        "error_pct": e,
        "z_fx": (r.intrinsics.fx - K_TRUE.fx) / sd if sd else None,
        "frames": len(r.input.get("used", [])),
        "lens": None if r.lens is None else r.lens.model,
        "seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - c0,
    }


def markdown(rows, seeds) -> str:
    lines = [
        "# benchmarks/video.py: a moving camera's mp4 at --every 1..6 (issue 11)",
        "",
        f"Seeds {', '.join(map(str, seeds))}; {FRAMES} frames, 640x480, f 576, mp4v. Goal: right (fx, fy within "
        "1 %) or refused at every --every, never wrong. Every frame read is tracked (KLT) to measure the motion; "
        f"about {MAX_KEYFRAMES} keyframes along it are calibrated (their features matched between neighbours). "
        "Wall seconds on a shared 2-core machine; CPU seconds of the calibrating process beside.",
        "",
        "| every | right | refused | wrong | fx error % | fy error % | abs z fx | frames read | keyframes used "
        "| s / run | CPU s / run |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k in sorted({r["every"] for r in rows}):
        rs = [r for r in rows if r["every"] == k]
        n = {o: sum(r["outcome"] == o for r in rs) for o in ("right", "refused", "wrong")}
        answered = [r for r in rs if r["outcome"] != "refused"]
        err = {c: ", ".join(f"{r['error_pct'][c]:+.2f}" for r in answered) or "—" for c in ("fx", "fy")}
        z = ", ".join(f"{abs(r['z_fx']):.1f}" for r in answered if r.get("z_fx") is not None) or "—"
        frames = ", ".join(str(r["frames"]) for r in answered) or "—"
        lines.append(
            f"| {k} | {n['right']} | {n['refused']} | {n['wrong']} | {err['fx']} | {err['fy']} | {z} | "
            f"{len(range(0, FRAMES, k))} | {frames} | {np.median([r['seconds'] for r in rs]):.1f} | "
            f"{np.median([r['cpu_seconds'] for r in rs]):.1f} |"
        )
    refusals = sorted({f"every {r['every']}: {r['reason']}" for r in rows if r["outcome"] == "refused"})
    if refusals:
        lines += ["", "Refusals:", ""] + [f"- {r}" for r in refusals]
    wrong = sum(r["outcome"] == "wrong" for r in rows)
    lines += ["", f"Goal met: {'yes' if wrong == 0 else f'no ({wrong} wrong)'}."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one seed")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", help=f"seeds (default {SEEDS})")
    ap.add_argument(
        "--every", type=int, nargs="+", default=list(EVERY), help=f"values of --every (default {EVERY})"
    )
    a = ap.parse_args(argv)
    seeds = tuple(a.seeds) if a.seeds else SEEDS[:1] if a.quick else SEEDS
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            path = Path(tmp) / f"walk{seed}.mp4"
            clip(seed, path)
            for k in a.every:
                row = {"seed": seed, "every": k, **run(path, k)}
                rows.append(row)
                print(json.dumps(row, default=float), flush=True)
    RESULTS.write_text(markdown(rows, seeds))
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1, default=float))
    print(RESULTS.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
