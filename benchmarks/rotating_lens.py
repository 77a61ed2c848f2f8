"""Benchmark of the radial lens of a rotating and zooming camera (issues 11 and 15): ``selfcal.rotating.calibrate``
with ``lens="auto"`` (the ladder PINHOLE -> SIMPLE_RADIAL -> RADIAL -> RADIAL3, ``k1`` shared, following the zoom as
``a + b / f`` or per frame, chosen by BIC) on the matches of ``selfcal.simulate.lens_zoom_sequence``.

Geometry: the sweep of a broadcast / PTZ camera. 1024x768, focal 900 -> 900 * zoom (zoom 2x-4x), 0.5 px, a steady
pan of 40 degrees over the sequence plus a back-and-forth pan/tilt of 5 degrees, the principal point drifting
3 px per frame; model ``"varying-known-aspect"`` (per-frame focal and principal point, square pixels). The
matches are those a sequence matcher links: neighbours and next neighbours (frames k-1, k-2 -> k), all of them
in the maximum-likelihood refinement; its start, the homographies frame 0 -> k, are chained from the pairs'
(OpenCV's DLT on the distorted matches, what a user has). Why this geometry and model, measured on the pinhole
(k1 = 0, 8 frames, 40 points per frame, zoom 3x): the earlier protocol (pan/tilt only within 6 degrees about
frame 0, homographies and matches frame 0 -> k only, model ``"varying"``) gave the per-frame focal 1.4 % off
(seeds 0-2: 1.9, 1.0, 0.2 %) at a stated 1.8-3.1 %, z = 0.97, 0.32, 0.11: not a bias or a convergence failure
but the Cramér-Rao level of that geometry. ``"varying"`` frees each frame's aspect, which leaves a homography
one constraint on the cameras (zero skew), and the fy then rests on the small tilts: with the 30-degree sweep and
3-degree tilts it stayed at 1.2-2.1 % stated; square pixels add the second constraint (0.35 % stated), the
40-degree sweep with 100 points per frame and the next-neighbour links bring it to 0.15 %. The principal point of
the long-end frames is the weak parameter of any rotating camera (a shift of it is nearly a rotation over a
narrow field): its stated standard deviation grows to about 1 % of the width at 2700 px (pinhole) and 3 % with
a strong lens; the table gives it for the worst frame and for the wide half of the zoom.

Cases: no distortion; fixed lenses k1 -0.3 / -0.1 / +0.1 with k2 (+0.1 / +0.02 / -0.02); k1 varying along the
zoom from -0.2 (wide) to 0 (long end), linear in 1/f. Protocol (issue 15: 30 seeds, 8-12 frames, zoom 2x-4x):
30 seeds per case, seed s zooming (2x, 3x, 4x)[s % 3] over (8, 10, 12)[(s // 3) % 3] frames, so each zoom has 10
seeds and meets every length; 60 points drawn per frame (``--points``); the table gives all 30 seeds and the zoom
2x and 4x subsets (the two ends). ``--quick``: 2 seeds, zoom 3x, 8 frames. Per case, median over seeds (and the worst seed): per-frame
focal error (median and worst over the frames, %), principal point error (worst frame and worst frame of the
wide half, % of the width), the distortion field error (the largest difference, over a grid of the image and
every frame, of the undistortion displacement ``undistort(x) - x``, px; also about the true camera, the
coefficients' error alone: the field is centred on the principal point, whose error dominates), the coverage of the stated 95 %
intervals of the per-frame focal lengths and principal points (over seeds and frames), the focal errors in stated
standard deviations (z; RMS over seeds and frames, 1 for an honest covariance, and the largest: a seed's frames
move together, so the coverage counts about one trial per seed), and the model chosen.
The same run's pinhole (``lens="none"``) is the reference.

COLMAP beside (``--no-colmap`` skips it): one seed of the fixed k1 -0.1 lens rendered as images
(``selfcal.simulate.render_sequence`` of the same cameras about one centre), pycolmap's extraction, exhaustive
matching and incremental mapping with a camera per image (zoom): its mappers triangulate, and a camera rotating
about its centre gives no baseline, so a failure to register is the expected figure.

Real photo (``--no-photo`` skips it; absent ``../shared/data``, it says so): frames made from
``strecha-entry-P10/images/0000.jpg`` (3072x2048) by exact homographies and the lens
(``selfcal.simulate.photo_zoom_sequence``: 8 frames of 1024x768, focal 1400 -> 2800, a 35-degree pan with a
3-degree tilt, k1 -0.12 -> -0.02 linear in 1/f, remapped through ``selfcal.lens``'s undistortion), through the
whole pipeline ``selfcal.calibrate`` (features, matching, auto mode): with the lens and ``distortion="auto"`` /
``"none"``, and the same frames without the lens. Per run: the path, per-frame focal error (median, worst),
principal point error (worst frame, % of the width), the lens chosen, the worst ``k1`` error over the frames,
CPU seconds; a refusal gives its code.

Usage: ``python benchmarks/rotating_lens.py [--quick] [--json PATH] [--no-colmap] [--no-photo] [--points N]
[--case TEXT] [--seeds N]``; seeds pinned; BLAS pinned to one thread. Writes ``benchmarks/results/rotating_lens.md`` (the
default full run; ``--quick``, ``--points``, ``--case``, ``--seeds`` write ``rotating_lens_quick.md`` etc.). The full run costs
5-15 s of CPU per seed and case (lens ``"auto"``, the ladder's ten candidates; the pinhole reference 0.5 s).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("GLOG_minloglevel", "2")  # COLMAP's progress log

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import selfcal  # noqa: E402
from selfcal.errors import SelfCalError  # noqa: E402
from selfcal.lens import undistort_pixels  # noqa: E402
from selfcal.rotating import calibrate, chain_from_first  # noqa: E402
from selfcal.simulate import (  # noqa: E402
    PolynomialLens,
    lens_zoom_sequence,
    make_scene,
    photo_zoom_sequence,
    render_sequence,
)

CASES = {
    "none": dict(k1=0.0),
    "fixed k1 -0.3, k2 +0.1": dict(k1=-0.3, k2=0.1),
    "fixed k1 -0.1, k2 +0.02": dict(k1=-0.1, k2=0.02),
    "fixed k1 +0.1, k2 -0.02": dict(k1=0.1, k2=-0.02),
    "k1 -0.2 -> 0 along the zoom": dict(k1=-0.2, k1_tele=0.0),
}
MODEL = "varying-known-aspect"
#: the sweep (degrees over the sequence), the back-and-forth pan/tilt (degrees), and the frames a match links
SWEEP, WOBBLE, HOPS = 40.0, 5.0, 2


def scene(kw, seed, n_frames, zoom, n_points):
    return lens_zoom_sequence(
        seed,
        n_frames=n_frames,
        zoom=zoom,
        n_points=n_points,
        noise=0.5,
        rotation_deg=WOBBLE,
        sweep_deg=SWEEP,
        **kw,
    )


def _field_error(res, z, true_k: bool = False) -> float:
    """Largest difference over a 9x7 grid of every frame of the undistortion displacement, px; ``true_k``:
    both about the true camera (the coefficients' error alone, without the principal point's, the centre of
    the distortion)."""
    w, h = z.image_size
    g = np.stack(np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 7)), -1).reshape(-1, 2)
    worst = 0.0
    for K, L, Kt, Ct in zip(res.intrinsics, res.frame_lenses, z.intrinsics, z.coefficients, strict=True):
        K = Kt if true_k else K
        d_est = undistort_pixels(g, K, L.params) - g if L.params else np.zeros_like(g)
        d_true = undistort_pixels(g, Kt, Ct) - g
        e = np.linalg.norm(d_est - d_true, axis=1)
        worst = max(worst, float(np.nanmax(e)))
    return worst


def _figures(res, z) -> dict:
    f_true = np.array([k.fy for k in z.intrinsics])
    f = np.array([k.fy for k in res.intrinsics])
    err = f / f_true - 1
    sd = np.array([res.stddev.get(f"f[{k}]", res.stddev.get(f"fy[{k}]", np.nan)) for k in range(z.n_frames)])
    d = np.array([[k.cx - t.cx, k.cy - t.cy] for k, t in zip(res.intrinsics, z.intrinsics, strict=True)])
    sd_pp = np.array([[res.stddev.get(f"{n}[{k}]", np.nan) for n in ("cx", "cy")] for k in range(z.n_frames)])
    pp = np.hypot(*d.T) / z.image_size[0]
    wide = pp[: (z.n_frames + 1) // 2]
    return {
        "focal_median_pct": float(100 * np.median(np.abs(err))),
        "focal_worst_pct": float(100 * np.abs(err).max()),
        "pp_pct_width": float(100 * pp.max()),
        "pp_wide_pct_width": float(100 * wide.max()),
        "field_px": _field_error(res, z),
        "field_coeff_px": _field_error(res, z, true_k=True),
        "covered": float(np.mean(np.abs(f - f_true) <= 1.96 * sd)),
        "z_focal": ((f - f_true) / sd).round(3).tolist(),
        "pp_covered": float(np.mean(np.abs(d) <= 1.96 * sd_pp)),
        "model": res.lens.model + ("" if res.lens_variation == "shared" else f" ({res.lens_variation})"),
    }


def run_case(kw, seed, n_frames, zoom, n_points, pinhole=True):
    """One seed of one case: ``lens="auto"`` and, with ``pinhole``, the same matches with ``lens="none"``."""
    z = scene(kw, seed, n_frames, zoom, n_points)
    pairs = z.linked_matches(HOPS)
    Hs = chain_from_first({k: cv2.findHomography(a, b, 0)[0] for k, (a, b) in pairs.items()}, z.n_frames)
    out = {"seed": seed, "zoom": zoom, "frames": n_frames}
    for lens in ("auto", "none") if pinhole else ("auto",):
        t0 = time.process_time()
        try:
            res = calibrate(Hs, model=MODEL, image_size=z.image_size, matches=pairs, lens=lens)
        except SelfCalError as exc:
            out[lens] = {"refused": f"{exc.code.name}: {str(exc)[:80]}"}
            continue
        out[lens] = {**_figures(res, z), "cpu_s": time.process_time() - t0}
    return out


def protocol(seed: int, quick: bool) -> tuple[float, int]:
    """The zoom and the number of frames of one seed: quick, zoom 3x and 8 frames; else the zoom 2x, 3x, 4x in
    turn and 8, 10, 12 frames in turn every third seed (so every zoom meets every length)."""
    if quick:
        return 3.0, 8
    return (2.0, 3.0, 4.0)[seed % 3], (8, 10, 12)[(seed // 3) % 3]


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if "refused" not in r]
    if not rows:
        return {}
    if not ok:
        return {"refused": len(rows)}
    s = {"refused": len(rows) - len(ok)}
    keys = (
        "focal_median_pct",
        "focal_worst_pct",
        "pp_pct_width",
        "pp_wide_pct_width",
        "field_px",
        "field_coeff_px",
        "cpu_s",
    )
    for key in keys:
        v = np.array([r[key] for r in ok])
        s[key] = {"median": float(np.median(v)), "worst": float(v.max())}
    for key in ("covered", "pp_covered"):  # over every seed and frame
        s[key] = float(np.mean([r[key] for r in ok]))
    # the focal errors in stated standard deviations: their RMS is 1 for an honest covariance; a seed's frames
    # move together, so the per-seed mean z (its RMS also 1 at most) shows how many independent trials there are
    z = [np.asarray(r["z_focal"]) for r in ok]
    s["z_rms"] = float(np.sqrt(np.mean(np.concatenate(z) ** 2)))
    s["z_seed_max"] = float(max(np.abs(v).max() for v in z))
    models: dict[str, int] = {}
    for r in ok:
        models[r["model"]] = models.get(r["model"], 0) + 1
    s["models"] = models
    return s


def run_colmap(seed: int, n_frames: int, zoom: float) -> dict:
    """COLMAP (pycolmap) on one seed's fixed k1 -0.1 lens rendered as images; its per-image focal errors."""
    try:
        import pycolmap  # noqa: F401
    except ImportError:
        return {"ok": False, "reason": "pycolmap not installed"}
    sys.path.insert(0, str(Path(__file__).parent))
    from pipeline import colmap_cameras

    kw = CASES["fixed k1 -0.1, k2 +0.02"]
    z = scene(kw, seed, n_frames, zoom, 20)
    t0 = time.perf_counter()
    seq = render_sequence(
        make_scene(seed),
        list(z.intrinsics),
        z.rotations,
        np.zeros((z.n_frames, 3)),
        z.image_size,
        PolynomialLens(k1=kw["k1"], k2=kw["k2"]),
        rng=seed,
        n_points=0,
    )
    render_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "images").mkdir()
        names = [f"im{k:03d}.png" for k in range(z.n_frames)]
        for name, img in zip(names, seq.images, strict=True):
            cv2.imwrite(str(tmp / "images" / name), img)
        cams, seconds, reason = colmap_cameras(tmp / "images", tmp, per_image_camera=True)
    out = {"render_s": render_s, "colmap_s": seconds, "frames": z.n_frames}
    if cams is None:
        return {**out, "ok": False, "reason": reason}
    err = {n: 100 * (cams[n].fy / z.intrinsics[names.index(n)].fy - 1) for n in sorted(cams)}
    a = np.abs(list(err.values()))
    summary = {"median_abs_pct": float(np.median(a)), "worst_abs_pct": float(a.max())}
    return {**out, "ok": True, "registered": len(cams), **summary, "focal_err_pct": err}


PHOTO = (
    Path(__file__).resolve().parents[1]
    / ".."
    / "shared"
    / "data"
    / "strecha-entry-P10"
    / "images"
    / "0000.jpg"
)


def photo_figures(res, seq) -> dict:
    """The pipeline's answer on a :func:`selfcal.simulate.photo_zoom_sequence` against its truth."""
    frames = res.frames or (res.intrinsics,)
    if res.method != "rotating" or len(frames) != seq.n_frames:
        return {"path": res.method, "frames": len(frames)}
    err = np.array([k.fy / t.fy - 1 for k, t in zip(frames, seq.intrinsics, strict=True)])
    pp = [
        np.hypot(k.cx - t.cx, k.cy - t.cy) / seq.image_size[0]
        for k, t in zip(frames, seq.intrinsics, strict=True)
    ]
    lenses = res.frame_lenses or ()
    k1 = np.array([L.params[0] if L.params else 0.0 for L in lenses]) if lenses else np.zeros(seq.n_frames)
    return {
        "path": res.method,
        "focal_median_pct": float(100 * np.median(np.abs(err))),
        "focal_worst_pct": float(100 * np.abs(err).max()),
        "pp_pct_width": float(100 * max(pp)),
        "lens": "none (not estimated)" if res.lens is None else res.lens.model,
        "k1": k1.round(4).tolist(),
        "k1_true": seq.coefficients[:, 0].round(4).tolist(),
        "k1_worst_error": float(np.abs(k1 - seq.coefficients[:, 0]).max()),
        "rms_px": res.rms,
    }


def run_photo(seed: int = 0) -> dict:
    """The real-photo zoom through ``selfcal.calibrate``: with the lens (auto / none) and without it (auto)."""
    if not PHOTO.exists():
        return {"skipped": f"{PHOTO} absent (no ../shared/data)"}
    photo = cv2.imread(str(PHOTO))
    lensed = photo_zoom_sequence(photo, seed)
    pinhole = photo_zoom_sequence(photo, seed, k1=0.0, k1_tele=0.0, photo_focal=lensed.photo_intrinsics.fx)
    out = {"photo_focal": lensed.photo_intrinsics.fx}
    for name, seq, distortion in (
        ("lens, distortion auto", lensed, "auto"),
        ("lens, distortion none", lensed, "none"),
        ("no lens, distortion auto", pinhole, "auto"),
    ):
        t0 = time.process_time()
        try:
            res = selfcal.calibrate(list(seq.images), progress=False, seed=0, distortion=distortion)
            out[name] = photo_figures(res, seq)
        except SelfCalError as exc:
            out[name] = {"refused": f"{exc.code.name}: {str(exc)[:160]}"}
        out[name]["cpu_s"] = time.process_time() - t0
        print(f"photo, {name}: {json.dumps(out[name], default=float)}", flush=True)
    return out


def photo_lines(photo: dict) -> list[str]:
    lines = [
        "",
        "Real photo (strecha-entry-P10 0000.jpg), 8 frames 1024x768 by exact homographies, focal 1400 -> "
        "2800, pan 35 + tilt 3 degrees, k1 -0.12 -> -0.02 (linear in 1/f), through `selfcal.calibrate`:",
        "",
    ]
    if "skipped" in photo:
        return [*lines, f"skipped: {photo['skipped']}"]
    lines += [
        f"(virtual camera of the photo: focal {photo['photo_focal']:.0f} px)",
        "",
        "| run | path | focal median % | focal worst % | pp % width | lens | k1 worst error | CPU s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in photo.items():
        if not isinstance(r, dict):
            continue
        if "refused" in r:
            lines.append(f"| {name} | refused: {r['refused']} | | | | | | {r['cpu_s']:.0f} |")
        elif "focal_median_pct" not in r:
            lines.append(f"| {name} | {r['path']} ({r['frames']} frames) | | | | | | {r['cpu_s']:.0f} |")
        else:
            lines.append(
                f"| {name} | {r['path']} | {r['focal_median_pct']:.3f} | {r['focal_worst_pct']:.3f} | "
                f"{r['pp_pct_width']:.3f} | {r['lens']} | {r['k1_worst_error']:.4f} | {r['cpu_s']:.0f} |"
            )
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds, 8 frames, zoom 3x (a few minutes)")
    ap.add_argument("--json", type=Path, help="write the figures as JSON")
    ap.add_argument("--no-colmap", action="store_true", help="skip COLMAP on the rendered images")
    ap.add_argument("--no-photo", action="store_true", help="skip the zoom made from a real photo")
    ap.add_argument("--points", type=int, default=60, help="points drawn per frame (default 60)")
    ap.add_argument("--seeds", type=int, default=30, help="seeds per case of the full run (default 30)")
    ap.add_argument(
        "--case", action="append", help="only the cases whose name holds this text (repeatable; default all)"
    )
    args = ap.parse_args(argv)
    seeds = range(2) if args.quick else range(args.seeds)
    n_points = args.points
    cases = {n: kw for n, kw in CASES.items() if not args.case or any(c in n for c in args.case)}
    results, raw = {}, {}
    for name, kw in cases.items():
        runs = []
        for s in seeds:
            zoom, n_frames = protocol(s, args.quick)
            runs.append(run_case(kw, s, n_frames, zoom, n_points, pinhole=True))
            print(
                f"  {name} seed {s} (zoom {zoom:g}x, {n_frames} frames): {json.dumps(runs[-1], default=float)}",
                flush=True,
            )
        raw[name] = runs
        subsets = (
            {"all": runs}
            if args.quick
            else {"all": runs, **{f"zoom {z:g}x": [r for r in runs if r["zoom"] == z] for z in (2.0, 4.0)}}
        )
        for sub, rs in subsets.items():
            key = f"{name}, {sub}" if not args.quick else f"{name}, zoom 3x"
            results[key] = {lens: summarise([r[lens] for r in rs if lens in r]) for lens in ("auto", "none")}
            a = results[key]["auto"]
            if "focal_median_pct" in a:
                print(
                    f"{key}: focal median {a['focal_median_pct']['median']:.3f}% worst "
                    f"{a['focal_worst_pct']['median']:.3f}% (worst seed {a['focal_worst_pct']['worst']:.3f}%), pp "
                    f"{a['pp_pct_width']['median']:.3f}% w (wide half {a['pp_wide_pct_width']['median']:.3f}), "
                    f"field {a['field_px']['median']:.3f} px (coefficients {a['field_coeff_px']['median']:.3f}), "
                    f"coverage {a['covered']:.2f} / pp {a['pp_covered']:.2f}, z RMS {a['z_rms']:.2f}, models {a['models']}, "
                    f"refused {a['refused']}, {a['cpu_s']['median']:.1f} s",
                    flush=True,
                )
            else:
                print(f"{key}: refused {a}", flush=True)
    photo = None if args.no_photo else run_photo(0)
    colmap = None if args.no_colmap else run_colmap(0, 8, 3.0)
    if colmap is not None:
        print("COLMAP:", json.dumps(colmap, default=float), flush=True)
    lines = [
        "# rotating_lens.py",
        "",
        f"{'quick: ' if args.quick else ''}{len(seeds)} seeds per case, "
        + (
            "8 frames, zoom 3x"
            if args.quick
            else "zoom 2x / 3x / 4x in turn, 8 / 10 / 12 frames in turn every third seed"
        )
        + f", {n_points} points per frame, 0.5 px, sweep {SWEEP:g} + {WOBBLE:g} degrees, model {MODEL!r}; "
        "median over seeds [worst seed]; coverage of the 95 % intervals over seeds and frames; z: the focal errors in "
        "stated standard deviations, RMS over seeds and frames [largest]",
        "",
        "| case | focal median % | focal worst % | pp % width (worst frame) | pp, wide half | field px | "
        "field px, true K | coverage f / pp | z RMS [max] | models | CPU s | pinhole focal median % |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        a, p = r["auto"], r["none"]
        if "focal_median_pct" not in a:
            lines.append(f"| {key} | refused {a['refused']} | | | | | | | | | | |")
            continue

        def cell(k, a=a):
            return f"{a[k]['median']:.3f} [{a[k]['worst']:.3f}]"

        pin = p.get("focal_median_pct", {}).get("median", float("nan")) if p else float("nan")
        lines.append(
            f"| {key} | {cell('focal_median_pct')} | {cell('focal_worst_pct')} | {cell('pp_pct_width')} | "
            f"{cell('pp_wide_pct_width')} | {cell('field_px')} | {cell('field_coeff_px')} | {a['covered']:.2f} / {a['pp_covered']:.2f} | "
            f"{a['z_rms']:.2f} [{a['z_seed_max']:.1f}] | {a['models']} | {a['cpu_s']['median']:.1f} | {pin:.2f} |"
        )
    if colmap is not None:
        lines += [
            "",
            "COLMAP (pycolmap, a camera per image, SIMPLE_RADIAL) on seed 0's k1 -0.1 lens rendered (per-image "
            f"focal error, median and worst of the registered frames): {json.dumps(colmap, default=float)}",
        ]
    if photo is not None:
        lines += photo_lines(photo)
    # the default full run writes rotating_lens.md; --quick, --points and --case their own table
    tag = "_quick" if args.quick else ""
    tag += "" if n_points == 60 else f"_points{n_points}"
    tag += "" if args.quick or args.seeds == 30 else f"_seeds{args.seeds}"
    tag += "" if not args.case else "_" + "_".join("".join(ch for ch in c if ch.isalnum()) for c in args.case)
    out = Path(__file__).parent / "results" / f"rotating_lens{tag}.md"
    out.write_text("\n".join(lines) + "\n")
    if args.json:
        args.json.write_text(
            json.dumps(
                {"results": results, "runs": raw, "colmap": colmap, "photo": photo}, indent=1, default=float
            )
        )


if __name__ == "__main__":
    main()
