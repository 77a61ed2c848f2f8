"""Benchmark of ``selfcal.rotating`` (Seo & Hong 1999, a rotating and zooming camera) against the paper and OpenCV.

Tables:

- Table 1 of the paper: two views, 640x480, f0 = 1000, f1 = 1100, principal point (330, 230), aspect 1,
  10 degrees about x and y, 100 matches, 100 runs at 0.5, 0.7, 1.0 px; model ``shared-pp-known-aspect``;
  homographies from ``selfcal.twoview.homography`` (non-robust, Sampson-refined). Ours: the paper's eq. (8)
  alone (area search), the grid-transfer refinement (homography alone), the covariance-weighted fit, and the
  maximum-likelihood refinement on the matches; mean and standard deviation of f0, f1, u, v, rx, ry, rz next to
  the paper's. OpenCV in the same run on the same homography: the stitcher's
  ``cv2.detail_HomographyBasedEstimator`` (centred coordinates, as its matcher produces them; one median focal
  for every camera). Focal RMS error ours / OpenCV.
- Zoom: 12 frames, 1280x720, focal 800 -> 1600, principal point drifting 3 px per frame, 4 degree pan steps,
  0.5 px; ``track`` on frame-to-frame matches (``shared-pp-known-aspect`` and ``varying``) against OpenCV's
  ``HomographyBasedEstimator`` (consecutive pairs) and ``cv2.detail.calibrateRotatingCamera`` (constant K) on
  the same centred homographies. Per-frame focal RMS error (percent), median and spread over seeds.
- Table 1's ML standard deviations at 0.5 px on a 4x larger sample (the 10% target needs it).
- ML refinement speed: ``calibrate(..., matches=...)`` on 6 frames of a zoom, ~1100 matches, per model.
- Speed and memory: ``track`` on a streamed 1280x720 zoom (300 matches per frame, features not counted), frames
  per second (wall and CPU), and the tracemalloc peak at N and 4N frames.

Usage: ``python benchmarks/rotating.py [--quick] [--json PATH]``; seeds are pinned. BLAS is pinned to one
thread (the problems are small; on a loaded machine OpenBLAS threads slow them by 100x). Writes
``benchmarks/results/rotating.md``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.progress import Progress  # noqa: E402
from rich.table import Table  # noqa: E402

from selfcal import Intrinsics  # noqa: E402
from selfcal.errors import SelfCalError  # noqa: E402
from selfcal.records import Verdict  # noqa: E402
from selfcal.rotating import calibrate, pan_tilt_roll, rotation_from_pan_tilt_roll, track  # noqa: E402
from selfcal.simulate import (  # noqa: E402
    SH_IMAGE_SIZE,
    SH_TABLE1,
    rotating_scene,
    table1_scene,
    zoom_sequence,
    zoom_stream,
)
from selfcal.twoview import homography  # noqa: E402

console = Console()
KEYS = ("f0", "f1", "u", "v", "rx", "ry", "rz")
SPEED_RUNS = (
    ("opencv H, transfer (default)", "opencv", "transfer"),
    ("opencv H, eq. 8 only", "opencv", "none"),
    ("selfcal H, transfer", "selfcal", "transfer"),
)
ML_TARGET = {"f0": 10.0, "f1": 11.0, "u": 4.0, "v": 4.0}  # the statistical limit at 0.5 px


# ------------------------------------------------------------------------------------------------ OpenCV
def _centred(H, size):
    w, h = size
    C = np.array([[1.0, 0, -w / 2], [0, 1.0, -h / 2], [0, 0, 1.0]])
    M = C @ H @ np.linalg.inv(C)
    return M / M[2, 2]


def opencv_stitcher_focals(pair_H, n_images, size):
    """``HomographyBasedEstimator`` as the stitcher runs it: ``pair_H[(i, j)]`` maps image i to j (centred)."""
    feats = []
    for i in range(n_images):
        f = cv2.detail_ImageFeatures()
        f.img_idx = i
        f.img_size = size
        feats.append(f)
    pm = []
    for i in range(n_images):
        for j in range(n_images):
            m = cv2.detail_MatchesInfo()
            m.src_img_idx, m.dst_img_idx = (i, j) if i != j else (-1, -1)
            H = pair_H.get((i, j))
            if H is None and (j, i) in pair_H:
                H = np.linalg.inv(pair_H[(j, i)])
            if H is not None and i != j:
                m.H = H / H[2, 2]
                m.num_inliers = 100
                m.confidence = 2.0
            pm.append(m)
    ok, cams = cv2.detail_HomographyBasedEstimator().apply(feats, pm, None)
    return np.array([c.focal for c in cams]) if ok else None


def opencv_constant_focal(Hs_centred):
    ok, K = cv2.detail.calibrateRotatingCamera([np.asarray(H, np.float64) for H in Hs_centred])
    if not ok:
        return None
    K = K / K[2, 2]
    return float(np.sqrt(K[0, 0] * K[1, 1]))


# ------------------------------------------------------------------------------------------------ Table 1
def table1(n_runs, progress):
    t = SH_TABLE1["truth"]
    truth = np.array([t[k] for k in KEYS])
    methods = ("eq8", "transfer", "weighted", "ml", "opencv")
    out = {}
    for noise in (0.5, 0.7, 1.0):
        rng = np.random.default_rng(int(noise * 1000))
        est = {m: [] for m in methods}
        predicted = []  # the ML covariance's standard deviations: the first-order statistical limit
        task = progress.add_task(f"Table 1, {noise} px", total=n_runs)
        for _ in range(n_runs):
            s = table1_scene(rng, noise=noise)
            x0, x1 = s.matches(0, 1)
            fit = homography(x0, x1, robust=False, classify=False)
            runs = {
                "eq8": dict(refine="none", search="area"),
                "transfer": dict(refine="transfer"),
                "weighted": dict(covariances=[fit.covariance]),
                "ml": dict(matches=[(x0, x1)]),
            }
            for m, kw in runs.items():
                r = calibrate([fit.H], model="shared-pp-known-aspect", image_size=SH_IMAGE_SIZE, **kw)
                pan, tilt, roll = pan_tilt_roll(r.rotations[1])
                if m == "ml":
                    predicted.append([r.stddev[n] for n in ("f[0]", "f[1]", "cx", "cy")])
                est[m].append(
                    [
                        r.intrinsics[0].fx,
                        r.intrinsics[1].fx,
                        r.intrinsics[0].cx,
                        r.intrinsics[0].cy,
                        tilt,
                        pan,
                        roll,
                    ]
                )
            f = opencv_stitcher_focals({(0, 1): _centred(fit.H, SH_IMAGE_SIZE)}, 2, SH_IMAGE_SIZE)
            est["opencv"].append(
                [f[0], f[1], SH_IMAGE_SIZE[0] / 2, SH_IMAGE_SIZE[1] / 2, np.nan, np.nan, np.nan]
            )
            progress.advance(task)
        res = {"ml_predicted_std": dict(zip(KEYS[:4], np.mean(predicted, 0).tolist(), strict=True))}
        for m in methods:
            e = np.array(est[m])
            res[m] = {
                "mean": dict(zip(KEYS, np.nanmean(e, 0).tolist(), strict=True))
                if m != "opencv"
                else {k: float(v) for k, v in zip(KEYS[:4], np.mean(e[:, :4], 0), strict=True)},
                "std": dict(zip(KEYS, np.nanstd(e, 0).tolist(), strict=True))
                if m != "opencv"
                else {k: float(v) for k, v in zip(KEYS[:4], np.std(e[:, :4], 0), strict=True)},
                "focal_rms": float(np.sqrt(np.mean((e[:, :2] - truth[:2]) ** 2))),
            }
        out[noise] = res
    return out


def table1_ml_large(n_runs, progress):
    """The ML standard deviations at 0.5 px on a larger sample (another seed): with 100 runs a standard
    deviation is itself uncertain by ~7%, too coarse for a 10% target."""
    rng = np.random.default_rng(2024)
    est, pred = [], []
    task = progress.add_task("Table 1 ML, large sample", total=n_runs)
    for _ in range(n_runs):
        s = table1_scene(rng, noise=0.5)
        x0, x1 = s.matches(0, 1)
        fit = homography(x0, x1, robust=False, classify=False)
        r = calibrate([fit.H], model="shared-pp-known-aspect", image_size=SH_IMAGE_SIZE, matches=[(x0, x1)])
        est.append([r.intrinsics[0].fx, r.intrinsics[1].fx, r.intrinsics[0].cx, r.intrinsics[0].cy])
        pred.append([r.stddev[n] for n in ("f[0]", "f[1]", "cx", "cy")])
        progress.advance(task)
    e = np.array(est)
    return {
        "runs": n_runs,
        "mean": dict(zip(KEYS[:4], e.mean(0).tolist(), strict=True)),
        "std": dict(zip(KEYS[:4], e.std(0).tolist(), strict=True)),
        "std_se": dict(zip(KEYS[:4], (e.std(0) / np.sqrt(2 * n_runs)).tolist(), strict=True)),
        "predicted_std": dict(zip(KEYS[:4], np.mean(pred, 0).tolist(), strict=True)),
    }


# ------------------------------------------------------------------------------------------------ ML speed
ML_MODELS = ("shared-pp-known-aspect", "shared-pp", "varying")


def ml_speed(n_seeds, progress):
    """Wall time of ``calibrate(..., matches=...)`` (the maximum-likelihood refinement) on 6 frames of a zoom
    (focal 800 -> 1600, principal point drifting 3 px/frame, 4 degree pan steps), 170-290 matches of 0.5 px per
    homography (frame 0 -> k), BLAS not pinned by this function (``calibrate`` guards itself); focal RMS error
    (%) with and without the matches."""
    out = {m: {"wall": [], "cpu": [], "nfev_conv": [], "ml": [], "transfer": []} for m in ML_MODELS}
    task = progress.add_task("ML refinement speed", total=n_seeds)
    for seed in range(n_seeds):
        z = zoom_sequence(100 + seed, n_frames=6, n_points=50, noise=0.5)
        pairs, Hs = [], []
        for k in range(1, 6):
            ok = np.isfinite(z.observations[0, :, 0]) & np.isfinite(z.observations[k, :, 0])
            pairs.append((z.observations[0, ok], z.observations[k, ok]))
            Hs.append(homography(*pairs[-1], robust=False, classify=False).H)
        f = np.array([k.fy for k in z.intrinsics])
        for m in ML_MODELS:
            r0 = calibrate(Hs, model=m, image_size=z.image_size)
            t0, c0 = time.perf_counter(), time.process_time()
            r = calibrate(Hs, model=m, image_size=z.image_size, matches=pairs)
            out[m]["wall"].append(time.perf_counter() - t0)
            out[m]["cpu"].append(time.process_time() - c0)
            out[m]["nfev_conv"].append(r.converged)
            out[m]["ml"].append(100 * np.sqrt(np.mean((r.focal_lengths[:, 1] / f - 1) ** 2)))
            out[m]["transfer"].append(100 * np.sqrt(np.mean((r0.focal_lengths[:, 1] / f - 1) ** 2)))
        out["matches"] = sum(len(a) for a, _ in pairs)
        progress.advance(task)
    return {
        m: {
            "wall_median": float(np.median(v["wall"])),
            "wall_max": float(np.max(v["wall"])),
            "cpu_median": float(np.median(v["cpu"])),
            "cpu_max": float(np.max(v["cpu"])),
            "converged": float(np.mean(v["nfev_conv"])),
            "focal_ml_pct": float(np.median(v["ml"])),
            "focal_transfer_pct": float(np.median(v["transfer"])),
        }
        if m in ML_MODELS
        else v
        for m, v in out.items()
    }


# ------------------------------------------------------------------------------------------------ varying
VARYING_K = [
    Intrinsics((1 + 0.02 * k) * (900 + 40 * k), 900 + 40 * k, 320 + 4 * k, 240 - 3 * k) for k in range(8)
]
# pan, tilt, roll (degrees) of frames 0..7
VARYING_R = [(0, 0, 0), (8, 3, 1), (-4, 8, -1), (6, -7, 2), (-8, -4, 0), (3, 9, -2), (-7, 6, 1), (9, -2, -1)]


def varying(n_runs, progress):
    """The most general model (section 3): 8 frames, every K different, 7 homographies (4 would be minimal and
    fit exactly), 100 matches seen in all frames."""
    rng = np.random.default_rng(55)
    R = [rotation_from_pan_tilt_roll(*a) for a in VARYING_R]
    f_true = np.array([[k.fx, k.fy] for k in VARYING_K])
    pp_true = np.array([[k.cx, k.cy] for k in VARYING_K])
    errs = {m: {"f": [], "pp": []} for m in ("eq8", "transfer", "ml")}
    weak = 0
    task = progress.add_task("varying model", total=n_runs)
    for _ in range(n_runs):
        s = rotating_scene(rng, intrinsics=VARYING_K, rotations=R, n_points=100, noise=0.5)
        pairs = [s.matches(0, k) for k in range(1, len(VARYING_K))]
        Hs = [homography(a, b, robust=False, classify=False).H for a, b in pairs]
        for m, kw in (("eq8", {"refine": "none"}), ("transfer", {}), ("ml", {"matches": pairs})):
            try:
                r = calibrate(Hs, model="varying", image_size=SH_IMAGE_SIZE, **kw)
            except SelfCalError:
                errs[m]["f"].append(np.nan)
                errs[m]["pp"].append(np.nan)
                continue
            weak += m == "transfer" and r.verdict is not Verdict.GOOD
            pp = np.array([[k.cx, k.cy] for k in r.intrinsics])
            errs[m]["f"].append(100 * np.sqrt(np.mean((r.focal_lengths / f_true - 1) ** 2)))
            errs[m]["pp"].append(np.sqrt(np.mean(np.sum((pp - pp_true) ** 2, axis=1))))
        progress.advance(task)
    out = {
        m: {
            k: {"median": float(np.nanmedian(v)), "p90": float(np.nanpercentile(v, 90))} for k, v in e.items()
        }
        for m, e in errs.items()
    }
    out["flagged_transfer"] = int(weak)
    out["runs"] = n_runs
    return out


# ------------------------------------------------------------------------------------------------ zoom
def zoom(n_seeds, progress):
    rows = {
        "ours shared-pp-known-aspect": [],
        "ours varying": [],
        "OpenCV stitcher (median focal)": [],
        "OpenCV calibrateRotatingCamera": [],
    }
    task = progress.add_task("zoom sequences", total=n_seeds)
    for seed in range(n_seeds):
        seq = zoom_sequence(100 + seed, n_frames=12, zoom=2.0, pp_drift=3.0, noise=0.5)
        f_true = np.array([k.fy for k in seq.intrinsics])
        pairs = [seq.matches(k - 1, k) for k in range(1, seq.n_frames)]
        for model in ("shared-pp-known-aspect", "varying"):
            r = track(pairs, image_size=seq.image_size, model=model, rng=seed)
            f = np.where(r.reliable, r.focal_lengths[:, 1], np.nan)
            rows[f"ours {model}"].append(100 * np.sqrt(np.nanmean((f / f_true - 1) ** 2)))
        Hc = {}
        for k, (a, b) in enumerate(pairs):
            H = homography(a, b, rng=seed, classify=False).H
            Hc[(k, k + 1)] = _centred(H, seq.image_size)
        fs = opencv_stitcher_focals(Hc, seq.n_frames, seq.image_size)
        rows["OpenCV stitcher (median focal)"].append(
            100 * np.sqrt(np.mean((fs / f_true - 1) ** 2)) if fs is not None else np.nan
        )
        fc = opencv_constant_focal(list(Hc.values()))
        rows["OpenCV calibrateRotatingCamera"].append(
            100 * np.sqrt(np.mean((fc / f_true - 1) ** 2)) if fc is not None else np.nan
        )
        progress.advance(task)
    return {
        k: {
            "median": float(np.nanmedian(v)),
            "p25": float(np.nanpercentile(v, 25)),
            "p75": float(np.nanpercentile(v, 75)),
            "failures": int(np.isnan(v).sum()),
        }
        for k, v in rows.items()
    }


# ------------------------------------------------------------------------------------------------ real
def boat():
    """Oxford boat: ground-truth homographies of a zoom with mostly in-plane rotation. The zoom ratio against the
    scale of each homography's affine part, and what the models report."""
    d = Path(__file__).resolve().parents[2] / "shared" / "data" / "oxford-boat"
    if not d.is_dir():
        return None
    Hs = [np.loadtxt(d / f"H1to{k}p") for k in range(2, 7)]
    scale = np.array([np.sqrt(abs(np.linalg.det(H[:2, :2] / H[2, 2]))) for H in Hs])
    out = {"affine_scale": scale.tolist()}
    for model in ("shared-pp-known-aspect", "shared-pp", "varying"):
        try:
            r = calibrate(Hs, model=model, image_size=(850, 680))
        except SelfCalError as exc:
            out[model] = {"error": str(exc)}
            continue
        ratio = r.focal_lengths[1:, 1] / r.focal_lengths[0, 1]
        out[model] = {
            "ratio": ratio.tolist(),
            "ratio_err_pct": float(100 * np.abs(ratio / scale - 1).max()),
            "verdict": r.verdict.name,
            "f0": float(r.focal_lengths[0, 1]),
        }
    return out


# ------------------------------------------------------------------------------------------------ speed
def speed(n_frames, progress):
    out = {}
    task = progress.add_task("track speed", total=len(SPEED_RUNS) + 2)
    items = list(zoom_stream(7, n_frames=n_frames))
    f_true = np.array([1000.0] + [k.fy for k, *_ in items])
    for name, hm, ref in SPEED_RUNS:
        t0, c0 = time.perf_counter(), time.process_time()
        r = track(((a, b) for *_, a, b in items), image_size=(1280, 720), homography=hm, refine=ref, rng=0)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        out[name] = {
            "fps_wall": (n_frames - 1) / wall,
            "fps_cpu": (n_frames - 1) / cpu,
            "focal_rms_pct": float(100 * np.sqrt(np.nanmean((r.focal_lengths[:, 1] / f_true - 1) ** 2))),
            "reliable": float(r.reliable.mean()),
        }
        progress.advance(task)
    # Memory: frames streamed from a generator; the peak should not grow with the number of frames.
    for n in (n_frames // 4, n_frames):
        tracemalloc.start()
        track(
            ((a, b) for *_, a, b in zoom_stream(8, n_frames=n)), image_size=(1280, 720), homography="opencv"
        )
        out[f"peak_kib_{n}"] = tracemalloc.get_traced_memory()[1] / 1024
        tracemalloc.stop()
        progress.advance(task)
    out["n_frames"] = n_frames
    return out


# ------------------------------------------------------------------------------------------------ report
def _fmt(v, d=1):
    return "-" if v is None or not np.isfinite(v) else f"{v:.{d}f}"


def report(t1, vy, zm, sp, bt, n_runs, big, mls):
    md = [
        "# selfcal.rotating benchmark",
        "",
        f"Table 1 protocol of Seo & Hong (two views, {n_runs} runs per noise level, model shared-pp-known-aspect, "
        "H from `selfcal.twoview.homography`). Mean / standard deviation; paper's figures for comparison.",
        "",
    ]
    for noise, res in t1.items():
        tb = Table(title=f"Table 1, noise {noise} px")
        tb.add_column("method")
        for k in KEYS:
            tb.add_column(k, justify="right")
        md += [
            f"## Table 1, noise {noise} px",
            "",
            "| method | " + " | ".join(KEYS) + " | focal RMS |",
            "|---" * (len(KEYS) + 2) + "|",
        ]
        paper = SH_TABLE1[noise]
        rows = [("paper", paper["mean"], paper["std"], None)]
        rows += [(m, r["mean"], r["std"], r["focal_rms"]) for m, r in res.items() if m != "ml_predicted_std"]
        for name, mean, std, frms in rows:
            cells = [f"{_fmt(mean.get(k), 2)} ± {_fmt(std.get(k), 2)}" if k in mean else "-" for k in KEYS]
            tb.add_row(name, *cells)
            md.append(f"| {name} | " + " | ".join(cells) + f" | {_fmt(frms, 2)} |")
        console.print(tb)
        ml, tr, cv = res["ml"]["std"], res["transfer"]["std"], res["opencv"]["focal_rms"]
        pred = res["ml_predicted_std"]
        lines = [
            "- ML predicted std (mean of the ML covariance, first-order limit): "
            + ", ".join(f"{k} {pred[k]:.2f}" for k in pred),
            "- ML std / statistical limit (f0 10, f1 11, u 4, v 4): "
            + ", ".join(f"{k} {ml[k] / ML_TARGET[k]:.2f}" for k in ML_TARGET)
            if noise == 0.5
            else None,
            "- homography alone (transfer) std / paper std: "
            + ", ".join(f"{k} {tr[k] / paper['std'][k]:.2f}" for k in ("f0", "f1", "u", "v")),
            f"- focal RMS ours (ML) / OpenCV stitcher: {res['ml']['focal_rms'] / cv:.3f}; "
            f"ours (transfer) / OpenCV: {res['transfer']['focal_rms'] / cv:.3f}",
        ]
        for line in lines:
            if line:
                console.print(line)
                md.append(line)
        md.append("")
    md += [
        f"## Varying model (section 3): 8 frames, every K different, 0.5 px, {vy['runs']} runs",
        "",
        "fy 900-1180, aspect 1.00-1.14, principal point moving 4 px / 3 px per frame, rotations up to 9 degrees, "
        "100 matches per pair. Per-run RMS over the frames: focal error (%) and principal-point error (px).",
        "",
        "| method | focal % (median) | focal % (p90) | pp px (median) | pp px (p90) |",
        "|---|---|---|---|---|",
    ]
    for m in ("eq8", "transfer", "ml"):
        v = vy[m]
        row = f"| {m} | {v['f']['median']:.2f} | {v['f']['p90']:.2f} | {v['pp']['median']:.1f} | {v['pp']['p90']:.1f} |"
        md.append(row)
        console.print(f"varying {row}")
    md += ["", f"- runs flagged weak/implausible (transfer): {vy['flagged_transfer']} of {vy['runs']}", ""]
    tz = Table(title="Zoom sequence: per-frame focal RMS error (%)")
    for c in ("method", "median", "p25", "p75", "failures"):
        tz.add_column(c, justify="right")
    md += [
        "## Zoom sequence (12 frames, focal x2, principal point drift 3 px/frame, 0.5 px)",
        "",
        "| method | focal RMS % (median) | p25 | p75 | failures |",
        "|---|---|---|---|---|",
    ]
    for k, v in zm.items():
        tz.add_row(k, _fmt(v["median"], 2), _fmt(v["p25"], 2), _fmt(v["p75"], 2), str(v["failures"]))
        md.append(
            f"| {k} | {_fmt(v['median'], 2)} | {_fmt(v['p25'], 2)} | {_fmt(v['p75'], 2)} | {v['failures']} |"
        )
    console.print(tz)
    best_cv = min(
        zm["OpenCV stitcher (median focal)"]["median"], zm["OpenCV calibrateRotatingCamera"]["median"]
    )
    line = f"- ours (shared-pp-known-aspect) / best OpenCV: {zm['ours shared-pp-known-aspect']['median'] / best_cv:.3f}"
    console.print(line)
    md += ["", line, ""]
    if bt is not None:
        md += [
            "## Oxford boat (real zoom, rotation mostly about the optical axis)",
            "",
            "Zoom ratio f_k / f_1 against the scale of each ground-truth homography's affine part.",
            "",
            "| model | max zoom-ratio error % | verdict | f_1 (px) |",
            "|---|---|---|---|",
        ]
        for model, v in bt.items():
            if model == "affine_scale":
                continue
            if "error" in v:
                md.append(f"| {model} | - | DegenerateError: {v['error']} | - |")
            else:
                md.append(f"| {model} | {v['ratio_err_pct']:.2f} | {v['verdict']} | {v['f0']:.0f} |")
            console.print(f"boat {model}: {v}")
        md.append("")
    md += [
        f"## track speed ({sp['n_frames']} frames, 1280x720, 300 matches/frame, features excluded)",
        "",
        "| run | fps (wall) | fps (CPU) | focal RMS % | reliable |",
        "|---|---|---|---|---|",
    ]
    for name, *_ in SPEED_RUNS:
        s = sp[name]
        md.append(
            f"| {name} | {s['fps_wall']:.0f} | {s['fps_cpu']:.0f} | {s['focal_rms_pct']:.2f} | {s['reliable']:.2f} |"
        )
        console.print(
            f"track ({name}): {s['fps_wall']:.0f} fps wall, {s['fps_cpu']:.0f} fps CPU, "
            f"focal RMS {s['focal_rms_pct']:.2f} %"
        )
    mem = [k for k in sp if k.startswith("peak_kib_")]
    line = "- tracemalloc peak: " + ", ".join(f"{k[9:]} frames {sp[k]:.0f} KiB" for k in mem)
    console.print(line)
    md += ["", line, ""]
    md += [
        f"## Table 1 ML at 0.5 px, larger sample ({big['runs']} runs, seed 2024)",
        "",
        "| | f0 | f1 | u | v |",
        "|---|---|---|---|---|",
        "| mean | " + " | ".join(f"{big['mean'][k]:.2f}" for k in ML_TARGET) + " |",
        "| std | " + " | ".join(f"{big['std'][k]:.2f} ± {big['std_se'][k]:.2f}" for k in ML_TARGET) + " |",
        "| predicted std (ML covariance) | "
        + " | ".join(f"{big['predicted_std'][k]:.2f}" for k in ML_TARGET)
        + " |",
        "| std / target (10, 11, 4, 4) | "
        + " | ".join(f"{big['std'][k] / ML_TARGET[k]:.2f}" for k in ML_TARGET)
        + " |",
        "",
        f"## ML refinement speed: `calibrate(..., matches=...)`, 6 frames, {mls['matches']} matches (last seed)",
        "",
        "| model | wall s (median) | wall s (max) | CPU s (median) | CPU s (max) | converged | focal RMS % ML "
        "| focal RMS % H alone |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m in ML_MODELS:
        v = mls[m]
        row = (
            f"| {m} | {v['wall_median']:.3f} | {v['wall_max']:.3f} | {v['cpu_median']:.3f} | {v['cpu_max']:.3f} | "
            f"{v['converged']:.2f} | "
            f"{v['focal_ml_pct']:.2f} | {v['focal_transfer_pct']:.2f} |"
        )
        md.append(row)
        console.print(f"ML speed {row}")
    md.append("")
    return "\n".join(md[:3] + [""] + targets(t1, zm, sp, big, mls) + md[3:])


def targets(t1, zm, sp, big, mls):
    """The issue's goals, each with the measured figure and whether it is met."""
    ml, tr, paper = t1[0.5]["ml"]["std"], t1[0.5]["transfer"]["std"], SH_TABLE1[0.5]["std"]
    rows = []
    for k, lim in ML_TARGET.items():
        b = big["std"][k]
        rows.append(
            (
                f"ML std {k} at 0.5 px within 10% of {lim:g} ({big['runs']} runs; Table 1 sample in brackets)",
                f"{b:.2f} ({ml[k]:.2f})",
                abs(b / lim - 1) <= 0.1,
            )
        )
    for k in ML_TARGET:
        r = tr[k] / paper[k]
        rows.append(
            (f"H-alone std {k} at 0.5 px <= 2/3 of paper {paper[k]:g}", f"{tr[k]:.2f} ({r:.3f})", r <= 2 / 3)
        )
    for noise, res in t1.items():
        r = res["transfer"]["focal_rms"] / res["opencv"]["focal_rms"]
        rows.append((f"Table 1 {noise} px focal RMS ours (H alone) / OpenCV <= 0.5", f"{r:.3f}", r <= 0.5))
    cv = min(zm["OpenCV stitcher (median focal)"]["median"], zm["OpenCV calibrateRotatingCamera"]["median"])
    r = zm["ours shared-pp-known-aspect"]["median"] / cv
    rows.append(("zoom per-frame focal RMS ours / best OpenCV <= 0.5", f"{r:.3f}", r <= 0.5))
    d = sp[SPEED_RUNS[0][0]]
    rows.append(("track >= 100 fps (CPU time)", f"{d['fps_cpu']:.0f}", d["fps_cpu"] >= 100))
    rows.append(
        ("track >= 100 fps (wall clock, machine as loaded)", f"{d['fps_wall']:.0f}", d["fps_wall"] >= 100)
    )
    for kind in ("cpu", "wall"):
        slow = max(v[f"{kind}_max"] for k, v in mls.items() if k in ML_MODELS)
        rows.append(
            (
                f"calibrate(matches=...) 6 frames x ~300 matches < 1 s ({kind}, slowest)",
                f"{slow:.3f}",
                slow < 1.0,
            )
        )
    out = ["## Targets", "", "| goal | measured | met |", "|---|---|---|"]
    out += [f"| {g} | {m} | {'yes' if ok else 'NO'} |" for g, m, ok in rows]
    for g, m, ok in rows:
        console.print(f"{'[green]met[/]' if ok else '[red]NOT met[/]'}  {g}: {m}")
    return out + [""]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs (under ~2 minutes)")
    ap.add_argument("--json", type=Path, help="write the figures as JSON")
    args = ap.parse_args(argv)
    n_runs, n_seeds, n_frames = (30, 5, 200) if args.quick else (100, 20, 800)
    with Progress(console=console, transient=True) as progress:
        t1 = table1(n_runs, progress)
        vy = varying(n_runs, progress)
        zm = zoom(n_seeds, progress)
        sp = speed(n_frames, progress)
        big = table1_ml_large(4 * n_runs, progress)
        mls = ml_speed(n_seeds, progress)
    bt = boat()
    md = report(t1, vy, zm, sp, bt, n_runs, big, mls)
    (Path(__file__).parent / "results" / "rotating.md").write_text(md + "\n")
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "table1": {str(k): v for k, v in t1.items()},
                    "varying": vy,
                    "zoom": zm,
                    "speed": sp,
                    "boat": bt,
                    "table1_ml_large": big,
                    "ml_speed": mls,
                    "quick": args.quick,
                },
                indent=2,
            )
        )


if __name__ == "__main__":
    main()
