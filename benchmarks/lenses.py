"""Benchmark of the moving camera through real lenses: the bundle adjustment's lens ladder (issue 11).

Rendered moving camera (8 views, 800x600, f = 640, square pixels) through three lenses: none, a mild one
(OpenCV k1 -0.08, k2 0.02) and a webcam's (k1 -0.266, k2 -0.039, k3 0.238: OpenCV's calibration of the
chessboard camera in ../shared/data). For each pinned seed: ``selfcal.calibrate`` (focal error %, stated sigma,
z-score, the lens chosen, seconds per image) and, beside it, COLMAP (pycolmap, SIMPLE_RADIAL, when installed) on
the same images. Prints the median and spread (min..max) per lens; ``--json PATH`` writes every run.

    python benchmarks/lenses.py [--quick] [--json PATH] [--no-colmap]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import selfcal
from selfcal import Intrinsics
from selfcal.simulate import moving_sequence
from selfcal.simulate.render import PolynomialLens

sys.path.insert(0, str(Path(__file__).parent))

LENSES = {
    "none": None,
    "mild": PolynomialLens(-0.08, 0.02, 0.0),
    "webcam": PolynomialLens(-0.266, -0.039, 0.238),
}
K_TRUE = Intrinsics(640.0, 640.0, 403.0, 296.0)
SEEDS = (0, 1, 2)
QUICK_SEEDS = (0,)


def sequence(lens: str, seed: int):
    return moving_sequence(seed, n_views=8, K=K_TRUE, image_size=(800, 600), distortion=LENSES[lens])


def run_selfcal(seq) -> dict:
    t0 = time.perf_counter()
    try:
        r = selfcal.calibrate(list(seq.images), progress=False)
    except selfcal.SelfCalError as exc:
        return {"ok": False, "reason": str(exc), "s_per_image": (time.perf_counter() - t0) / len(seq.images)}
    f, sd = r.intrinsics.fx, r.stddev.get("fx", np.nan)
    return {
        "ok": True,
        "focal_pct": 100 * (f / K_TRUE.fx - 1),
        "sigma_pct": 100 * sd / K_TRUE.fx,
        "z": (f - K_TRUE.fx) / sd,
        "pp_px": float(np.hypot(r.intrinsics.cx - K_TRUE.cx, r.intrinsics.cy - K_TRUE.cy)),
        "lens": None if r.lens is None else r.lens.model,
        "k": None if r.lens is None else list(r.lens.params),
        "square": bool(r.intrinsics.fx == r.intrinsics.fy),
        "s_per_image": (time.perf_counter() - t0) / len(seq.images),
    }


def run_colmap(seq) -> dict:
    try:
        import pycolmap  # noqa: F401
    except ImportError:
        return {"ok": False, "reason": "pycolmap not installed"}
    from pipeline import run_colmap as colmap

    return colmap(seq, per_image_camera=False)  # focal_pct there is |error|


def summary(rows, key):
    v = np.array([r[key] for r in rows if r.get("ok") and r.get(key) is not None], dtype=float)
    if not v.size:
        return "—"
    return f"{np.median(v):+.2f} ({v.min():+.2f}..{v.max():+.2f})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one seed")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--no-colmap", action="store_true")
    ap.add_argument("--lenses", nargs="*", default=list(LENSES))
    a = ap.parse_args(argv)
    seeds = QUICK_SEEDS if a.quick else SEEDS
    runs = []
    for lens in a.lenses:
        for seed in seeds:
            seq = sequence(lens, seed)
            row = {"lens": lens, "seed": seed, "selfcal": run_selfcal(seq)}
            if not a.no_colmap:
                row["colmap"] = run_colmap(seq)
            runs.append(row)
            print(json.dumps(row, default=float), flush=True)
    print("\n| lens | selfcal focal % | stated sigma % | z | lens chosen | s/image | COLMAP abs focal % |")
    print("|---|---|---|---|---|---|---|")
    for lens in a.lenses:
        ours = [r["selfcal"] for r in runs if r["lens"] == lens]
        theirs = [r.get("colmap", {}) for r in runs if r["lens"] == lens]
        chosen = ", ".join(sorted({str(r.get("lens")) for r in ours if r.get("ok")})) or "refused"
        print(
            f"| {lens} | {summary(ours, 'focal_pct')} | {summary(ours, 'sigma_pct')} | {summary(ours, 'z')} | "
            f"{chosen} | {summary(ours, 's_per_image')} | {summary(theirs, 'focal_pct')} |"
        )
    if a.json:
        a.json.write_text(json.dumps(runs, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
