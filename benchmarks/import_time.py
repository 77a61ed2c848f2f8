"""Benchmark of ``import selfcal``: CPU and wall time of a cold import in fresh interpreters (goal: under 0.2 s;
issue 10). The best of N runs is reported beside the median (load only adds to a timing), with numpy's own
import in the same run as the peer: selfcal's core imports numpy, which is most of the cost.

    python benchmarks/import_time.py [--quick] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

PROBE = """
import time
t0, w0 = time.process_time(), time.perf_counter()
import {module}
print(time.process_time() - t0, time.perf_counter() - w0)
"""
GOAL = 0.2


def measure(module: str, n: int) -> dict:
    cpu, wall = [], []
    for _ in range(n):
        out = subprocess.run(
            [sys.executable, "-c", PROBE.format(module=module)], capture_output=True, text=True, check=True
        ).stdout.split()
        cpu.append(float(out[0]))
        wall.append(float(out[1]))
    return {
        "cpu_best": min(cpu),
        "cpu_median": statistics.median(cpu),
        "wall_best": min(wall),
        "wall_median": statistics.median(wall),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 interpreters instead of 15")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    n = 5 if a.quick else 15
    rows = {m: measure(m, n) for m in ("numpy", "selfcal")}
    print("| import | CPU best (s) | CPU median | wall best | wall median |")
    print("|---|---|---|---|---|")
    for m, r in rows.items():
        print(
            f"| {m} | {r['cpu_best']:.3f} | {r['cpu_median']:.3f} | {r['wall_best']:.3f} | {r['wall_median']:.3f} |"
        )
    ok = rows["selfcal"]["cpu_best"] < GOAL
    print(
        f"goal: selfcal under {GOAL} s CPU (best of {n}): {'met' if ok else 'not met'}; "
        f"selfcal / numpy = {rows['selfcal']['cpu_best'] / rows['numpy']['cpu_best']:.2f}"
    )
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
