"""The courtyard walk (issue 11): 16 rendered views in a loop round four planar facades, each overlapping only its
neighbours; selfcal's path, views registered, focal error and time, with COLMAP (pycolmap) on the same images.

Usage: ``python benchmarks/courtyard.py [--quick] [--json PATH] [--no-colmap]``. ``--quick`` runs one seed (the
full run five); each selfcal run takes minutes on a loaded 2-core machine (the rotating path's attempt, the
view-by-view start, the lens ladder of a 16-view bundle adjustment).

Measured (``--quick``, seed 0, a loaded 2-core machine): selfcal falls back from the rotating path to the moving
path, registers 16/16, f +0.12 % at a stated 0.12 % (0.45 px), principal point 0.37 px off, pinhole chosen, 1352 s
wall; COLMAP 16/16 with the focal 54.8 % off in 160 s. The moving stage alone on seed 1's matches is still 4 % off
(f 368 +-12 px, a weak-parameter note: the loop's closure keeps 4-7 degrees of drift).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import selfcal
from selfcal.simulate import courtyard_sequence

sys.path.insert(0, str(Path(__file__).resolve().parent))

SEEDS = (0, 1, 2, 3, 4)
QUICK_SEEDS = (0,)


def run_selfcal(seq) -> dict:
    t0 = time.perf_counter()
    try:
        r = selfcal.calibrate(list(seq.images), progress=False, seed=0)
    except selfcal.SelfCalError as exc:
        code = getattr(getattr(exc, "code", None), "name", None)
        return {"ok": False, "code": code, "reason": str(exc), "seconds": time.perf_counter() - t0}
    K = seq.K
    return {
        "ok": True,
        "method": r.method,
        "registered": f"{len(r.diagnostics.views)}/{len(seq.images)}",
        "fx_pct": 100 * (r.intrinsics.fx / K.fx - 1),
        "fy_pct": 100 * (r.intrinsics.fy / K.fy - 1),
        "sigma_fx_pct": 100 * r.stddev.get("fx", np.nan) / K.fx,
        "pp_px": float(np.hypot(r.intrinsics.cx - K.cx, r.intrinsics.cy - K.cy)),
        "lens": None if r.lens is None else r.lens.model,
        "warnings": [w.code.name for w in r.warnings],
        "seconds": time.perf_counter() - t0,
    }


def run_colmap(seq) -> dict:
    try:
        import pycolmap  # noqa: F401
    except ImportError:
        return {"ok": False, "reason": "pycolmap not installed"}
    from pipeline import run_colmap as colmap

    t0 = time.perf_counter()
    out = colmap(seq, per_image_camera=False)  # focal_pct there is |error|
    out["seconds"] = time.perf_counter() - t0
    return out


def _median_spread(rows, key) -> str:
    v = np.array([r[key] for r in rows if r.get("ok") and r.get(key) is not None], dtype=float)
    if not v.size:
        return "—"
    return f"{np.median(v):+.2f} ({v.min():+.2f}..{v.max():+.2f})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one seed")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--no-colmap", action="store_true")
    a = ap.parse_args(argv)
    seeds = QUICK_SEEDS if a.quick else SEEDS
    rows = []
    for seed in seeds:
        seq = courtyard_sequence(seed, n_points=50)
        row = {"seed": seed, "selfcal": run_selfcal(seq)}
        if not a.no_colmap:
            row["colmap"] = run_colmap(seq)
        rows.append(row)
        print(json.dumps(row, default=float), flush=True)
    ours = [r["selfcal"] for r in rows]
    theirs = [r.get("colmap", {}) for r in rows]
    refused = [r.get("code") or "refused" for r in ours if not r.get("ok")]
    print(
        f"\n| seeds | selfcal path | views registered | fx % | stated sigma fx % | s | refused | "
        "COLMAP abs focal % | COLMAP registered | COLMAP s |\n|---|---|---|---|---|---|---|---|---|---|\n"
        f"| {', '.join(map(str, seeds))} | {', '.join(sorted({r.get('method', '') for r in ours if r.get('ok')}))} "
        f"| {', '.join(r.get('registered', '—') for r in ours)} | {_median_spread(ours, 'fx_pct')} "
        f"| {_median_spread(ours, 'sigma_fx_pct')} | {_median_spread(ours, 'seconds')} | {', '.join(refused) or '—'} "
        f"| {_median_spread(theirs, 'focal_pct')} | {', '.join(str(r.get('registered', '—')) for r in theirs)} "
        f"| {_median_spread(theirs, 'seconds')} |"
    )
    if a.json:
        a.json.write_text(
            json.dumps({"seeds": list(seeds), "quick": a.quick, "runs": rows}, indent=1, default=float)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
