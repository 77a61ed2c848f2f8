"""Benchmark of the radial lens of a rotating and zooming camera (issues 11 and 15): ``selfcal.rotating.calibrate``
with ``lens="auto"`` (the ladder PINHOLE -> SIMPLE_RADIAL -> RADIAL -> RADIAL3, ``k1`` shared, following the zoom as
``a + b / f`` or per frame, chosen by BIC) on the matches of ``selfcal.simulate.lens_zoom_sequence``.

Cases (1024x768, focal 900 -> 900 * zoom, zoom 2x-4x, 0.5 px, pan/tilt up to 6 degrees about frame 0's
direction, the principal point drifting 3 px per frame): no distortion; fixed lenses k1 -0.3 / -0.1 / +0.1
with k2 (+0.1 / +0.02 / -0.02); k1 varying along the zoom from -0.2 (wide) to 0 (long end), linear in 1/f.
Homographies frame 0 -> k by OpenCV's DLT on the distorted matches (what a user has), model ``"varying"``.

Per case, median over seeds (and the worst seed): per-frame focal error (median and worst over the frames, %),
principal point error (worst frame, % of the width), the distortion field error (the largest difference, over a
grid of the image and every frame, of the undistortion displacement ``undistort(x) - x``, px), the coverage of
the stated 95 % interval of the per-frame focal lengths, and the model chosen. The same run's pinhole
(``lens="none"``) is the reference. COLMAP is not run: its mappers triangulate, and a camera rotating about its
centre gives no baseline (it cannot register such a sequence); OpenCV's stitcher has no lens model.

Usage: ``python benchmarks/rotating_lens.py [--quick] [--json PATH]``; seeds pinned; BLAS pinned to one thread.
Writes ``benchmarks/results/rotating_lens.md``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from selfcal.errors import SelfCalError  # noqa: E402
from selfcal.lens import undistort_pixels  # noqa: E402
from selfcal.rotating import calibrate  # noqa: E402
from selfcal.simulate import lens_zoom_sequence  # noqa: E402

CASES = {
    "none": dict(k1=0.0),
    "fixed k1 -0.3, k2 +0.1": dict(k1=-0.3, k2=0.1),
    "fixed k1 -0.1, k2 +0.02": dict(k1=-0.1, k2=0.02),
    "fixed k1 +0.1, k2 -0.02": dict(k1=0.1, k2=-0.02),
    "k1 -0.2 -> 0 along the zoom": dict(k1=-0.2, k1_tele=0.0),
}


def _field_error(res, z) -> float:
    """Largest difference over a 9x7 grid of every frame of the undistortion displacement, px."""
    w, h = z.image_size
    g = np.stack(np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 7)), -1).reshape(-1, 2)
    worst = 0.0
    for K, L, Kt, Ct in zip(res.intrinsics, res.frame_lenses, z.intrinsics, z.coefficients, strict=True):
        d_est = undistort_pixels(g, K, L.params) - g if L.params else np.zeros_like(g)
        d_true = undistort_pixels(g, Kt, Ct) - g
        e = np.linalg.norm(d_est - d_true, axis=1)
        worst = max(worst, float(np.nanmax(e)))
    return worst


def _figures(res, z) -> dict:
    f_true = np.array([k.fy for k in z.intrinsics])
    f = np.array([k.fy for k in res.intrinsics])
    err = f / f_true - 1
    sd = np.array([res.stddev.get(f"fy[{k}]", np.nan) for k in range(z.n_frames)])
    pp = max(np.hypot(k.cx - t.cx, k.cy - t.cy) for k, t in zip(res.intrinsics, z.intrinsics, strict=True))
    return {
        "focal_median_pct": float(100 * np.median(np.abs(err))),
        "focal_worst_pct": float(100 * np.abs(err).max()),
        "pp_pct_width": float(100 * pp / z.image_size[0]),
        "field_px": _field_error(res, z),
        "covered": float(np.mean(np.abs(f - f_true) <= 1.96 * sd)),
        "model": res.lens.model + ("" if res.lens_variation == "shared" else f" ({res.lens_variation})"),
    }


def run_case(kw, seed, n_frames, zoom, n_points):
    z = lens_zoom_sequence(
        seed, n_frames=n_frames, zoom=zoom, n_points=n_points, noise=0.5, rotation_deg=6.0, **kw
    )
    pairs = [z.matches(0, k) for k in range(1, z.n_frames)]
    Hs = [cv2.findHomography(a, b, 0)[0] for a, b in pairs]
    out = {}
    for lens in ("auto", "none"):
        t0 = time.process_time()
        try:
            res = calibrate(Hs, model="varying", image_size=z.image_size, matches=pairs, lens=lens)
        except SelfCalError as exc:
            out[lens] = {"refused": f"{exc.code.name}: {str(exc)[:80]}"}
            continue
        out[lens] = {**_figures(res, z), "cpu_s": time.process_time() - t0}
    return out


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if "refused" not in r]
    if not ok:
        return {"refused": len(rows)}
    s = {"refused": len(rows) - len(ok)}
    for key in ("focal_median_pct", "focal_worst_pct", "pp_pct_width", "field_px", "covered", "cpu_s"):
        v = np.array([r[key] for r in ok])
        s[key] = {"median": float(np.median(v)), "worst": float(v.max() if key != "covered" else v.min())}
    models: dict[str, int] = {}
    for r in ok:
        models[r["model"]] = models.get(r["model"], 0) + 1
    s["models"] = models
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds, 8 frames (a few minutes)")
    ap.add_argument("--json", type=Path, help="write the figures as JSON")
    args = ap.parse_args(argv)
    seeds = range(2) if args.quick else range(30)
    n_frames, n_points = (8, 40) if args.quick else (10, 60)
    zooms = (3.0,) if args.quick else (2.0, 3.0, 4.0)
    results = {}
    for name, kw in CASES.items():
        for zoom in zooms:
            runs = [run_case(kw, s, n_frames, zoom, n_points) for s in seeds]
            key = f"{name}, zoom {zoom:g}x"
            results[key] = {lens: summarise([r[lens] for r in runs]) for lens in ("auto", "none")}
            a = results[key]["auto"]
            if "focal_median_pct" in a:
                print(
                    f"{key}: focal median {a['focal_median_pct']['median']:.3f}% worst "
                    f"{a['focal_worst_pct']['median']:.3f}% (worst seed {a['focal_worst_pct']['worst']:.3f}%), pp "
                    f"{a['pp_pct_width']['median']:.3f}% w, field {a['field_px']['median']:.3f} px, coverage "
                    f"{a['covered']['median']:.2f}, models {a['models']}, refused {a['refused']}; pinhole focal "
                    f"median {results[key]['none'].get('focal_median_pct', {}).get('median', float('nan')):.2f}%",
                    flush=True,
                )
            else:
                print(f"{key}: refused {a}", flush=True)
    lines = [
        "# rotating_lens.py",
        "",
        f"{'quick: ' if args.quick else ''}{len(seeds)} seeds, {n_frames} frames, 0.5 px; median over seeds "
        "[worst seed]",
        "",
        "| case | focal median % | focal worst % | pp % width | field px | coverage 95 % | models | pinhole "
        "focal median % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        a, p = r["auto"], r["none"]
        if "focal_median_pct" not in a:
            lines.append(f"| {key} | refused {a['refused']} | | | | | | |")
            continue

        def cell(k, a=a):
            return f"{a[k]['median']:.3f} [{a[k]['worst']:.3f}]"

        pin = p.get("focal_median_pct", {}).get("median", float("nan"))
        lines.append(
            f"| {key} | {cell('focal_median_pct')} | {cell('focal_worst_pct')} | {cell('pp_pct_width')} | "
            f"{cell('field_px')} | {cell('covered')} | {a['models']} | {pin:.2f} |"
        )
    out = Path(__file__).parent / "results" / "rotating_lens.md"
    out.write_text("\n".join(lines) + "\n")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
