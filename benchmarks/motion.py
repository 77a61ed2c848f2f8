"""Benchmark of ``selfcal.motion`` (Luong–Faugeras sections 4 and 5.3) against the paper and the peers.

Tables:

- Figs. 4–7: relative motion error against pixel noise for FACTOR, MIN-LIN and MIN-DIST, the iterative
  criteria started from the exact motion (1), from FACTOR (2) and from an arbitrary motion (3); exact intrinsics.
- Fig. 8: FACTOR and MIN-DIST with a principal point shifted by 20–200 px.
- Figs. 9–11: FACTOR and MIN-DIST with scale factors off by 2.5–25 %, and the single-displacement joint
  refinement of the motion with alpha_u, alpha_v (section 4.3): its motion error and final scale error.
- Fig. 12: KRUPPA, MOUV (eq. 23 from 800, 800, 255, 255) and MOUV-KRUPPA, mean scale-factor error against
  noise, 4 and 2 intrinsic parameters, independent displacements.
- Peers: multi-view scenes of a square-pixel camera, 1 px noise: ``calibrate_global`` against PoseLib's
  ``estimate_shared_focal_relative_pose`` (two views) and pycolmap bundle adjustment from COLMAP's default focal
  guess 1.2 max(w, h) (principal point fixed at the centre as COLMAP does by default, and refined). Median and
  spread of the focal and principal-point errors, the ratio to the best peer, and the coverage of our 95 %
  interval of the focal.

Usage: ``python benchmarks/motion.py [--quick] [--json PATH]``; seeds are pinned. Writes
``benchmarks/results/motion.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from selfcal.camera import Intrinsics
from selfcal.determinacy import Determinacy, parameters_at
from selfcal.errors import SelfCalError
from selfcal.linalg import rotation_from_rotvec, rotvec_from_rotation
from selfcal.motion import (
    calibrate_global,
    factor,
    incremental_poses,
    refine_epipolar,
    refine_motion,
    refine_motion_and_scales,
)
from selfcal.simulate import displacements, lf_intrinsics, multi_view, two_view
from selfcal.twoview import fundamental

console = Console()
ARBITRARY = (rotation_from_rotvec([0.5, 0.5, 0.5]), np.array([0.0, 0.0, 1.0]))  # the paper's start (3)


def motion_errors(R, t, R_true, t_true):
    """The paper's relative errors ``|dr| / |r|`` and ``|dt| / |t|`` (unit translations)."""
    r, r0 = rotvec_from_rotation(R), rotvec_from_rotation(R_true)
    u0 = t_true / np.linalg.norm(t_true)
    return np.linalg.norm(r - r0) / np.linalg.norm(r0), np.linalg.norm(t / np.linalg.norm(t) - u0)


def stats(values):
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {
            "mean": float("nan"),
            "median": float("nan"),
            "q25": float("nan"),
            "q75": float("nan"),
            "n": 0,
        }
    return {
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "q25": float(np.percentile(v, 25)),
        "q75": float(np.percentile(v, 75)),
        "n": int(v.size),
    }


def F_of(s, rng):
    return fundamental(s.x1, s.x2, rng=rng).F


# ----------------------------------------------------------------------------------------------- Figs. 4–7
def figs_4_7(trials, noises, progress):
    task = progress.add_task("Figs. 4-7 (motion vs noise)", total=trials * len(noises))
    out = {}
    for noise in noises:
        rng = np.random.default_rng(4000 + int(noise * 10))
        acc = {}
        for _ in range(trials):
            s = two_view(rng, n_points=100, noise=noise)
            F = F_of(s, rng)
            m = factor(F, s.K, s.x1, s.x2)
            acc.setdefault("FACTOR", []).append(motion_errors(m.R, m.t, s.R, s.t))
            for crit, name in (("min-lin", "MIN-LIN"), ("min-dist", "MIN-DIST")):
                for label, start in (("1", (s.R, s.t)), ("2", (m.R, m.t)), ("3", ARBITRARY)):
                    try:
                        mm = refine_motion(s.x1, s.x2, s.K, *start, criterion=crit)
                        e = motion_errors(mm.R, mm.t, s.R, s.t)
                    except SelfCalError:
                        e = (np.nan, np.nan)
                    acc.setdefault(f"{name}-{label}", []).append(e)
            progress.advance(task)
        out[noise] = {
            k: {"rotation": stats([a for a, _ in v]), "translation": stats([b for _, b in v])}
            for k, v in acc.items()
        }
    return out


# ---------------------------------------------------------------------------------------------- Figs. 8–11
def figs_8_11(trials, shifts, scales, noises, progress):
    task = progress.add_task(
        "Figs. 8-11 (wrong intrinsics)", total=trials * len(noises) * (len(shifts) + len(scales))
    )
    fig8, fig9 = {}, {}
    for noise in noises:
        for shift in shifts:
            rng = np.random.default_rng(8000 + shift + int(10 * noise))
            acc = {"FACTOR": [], "MIN-DIST": []}
            for _ in range(trials):
                s = two_view(rng, n_points=100, noise=noise)
                d = rng.normal(size=2)
                d *= shift / np.linalg.norm(d)
                Kw = Intrinsics(s.K.fx, s.K.fy, s.K.cx + d[0], s.K.cy + d[1])
                acc_pair(acc, s, Kw, rng)
                progress.advance(task)
            fig8[(noise, shift)] = summarise(acc)
        for scale in scales:
            rng = np.random.default_rng(9000 + int(10 * scale) + int(10 * noise))
            acc = {"FACTOR": [], "MIN-DIST": [], "JOINT": [], "JOINT-scale": []}
            for _ in range(trials):
                s = two_view(rng, n_points=100, noise=noise)
                sg = rng.choice([-1.0, 1.0], size=2)
                Kw = Intrinsics(
                    s.K.fx * (1 + sg[0] * scale / 100), s.K.fy * (1 + sg[1] * scale / 100), s.K.cx, s.K.cy
                )
                m = acc_pair(acc, s, Kw, rng)
                try:
                    fit = refine_motion_and_scales(s.x1, s.x2, Kw, m.R, m.t)
                    mm = fit.motions[0]
                    acc["JOINT"].append(motion_errors(mm.R, mm.t, s.R, s.t))
                    e = fit.intrinsics.relative_error(s.K)
                    acc["JOINT-scale"].append(((e["fx"] + e["fy"]) / 2, np.nan))
                except SelfCalError:
                    acc["JOINT"].append((np.nan, np.nan))
                    acc["JOINT-scale"].append((np.nan, np.nan))
                progress.advance(task)
            fig9[(noise, scale)] = summarise(acc)
    return fig8, fig9


def acc_pair(acc, s, Kw, rng):
    F = F_of(s, rng)
    try:
        m = factor(F, Kw, s.x1, s.x2)
        acc["FACTOR"].append(motion_errors(m.R, m.t, s.R, s.t))
        mm = refine_motion(s.x1, s.x2, Kw, m.R, m.t)
        acc["MIN-DIST"].append(motion_errors(mm.R, mm.t, s.R, s.t))
        return m
    except SelfCalError:
        acc["FACTOR"].append((np.nan, np.nan))
        acc["MIN-DIST"].append((np.nan, np.nan))
        return factor(F, s.K, s.x1, s.x2)


def summarise(acc):
    return {
        k: {"rotation": stats([a for a, _ in v]), "translation": stats([b for _, b in v])}
        for k, v in acc.items()
    }


# --------------------------------------------------------------------------------------------------- Fig. 12
def fig_12(trials, noises, n_disp, progress):
    from selfcal.kruppa import calibrate as kruppa

    task = progress.add_task("Fig. 12 (KRUPPA/MOUV)", total=trials * len(noises) * 2)
    out = {}
    mouv_start = Intrinsics(800.0, 800.0, 255.0, 255.0)
    for n_par in (4, 2):
        free = ("fx", "fy", "cx", "cy") if n_par == 4 else ("fx", "fy")
        for noise in noises:
            rng = np.random.default_rng(12000 + n_par + int(10 * noise))
            acc = {"KRUPPA": [], "MOUV": [], "MOUV-KRUPPA": []}
            for _ in range(trials):
                # "varying the intrinsic parameters and the camera motions"
                K0 = lf_intrinsics()
                g = rng.uniform(0.8, 1.2)
                K = Intrinsics(
                    K0.fx * g,
                    K0.fy * g * rng.uniform(0.95, 1.05),
                    K0.cx + rng.normal(0, 10),
                    K0.cy + rng.normal(0, 10),
                )
                ds = displacements(rng, n=n_disp, n_points=100, noise=noise, K=K)
                Fs = [F_of(s, rng) for s in ds]
                pp = (255.0, 255.0) if n_par == 2 else None
                kr = None
                try:
                    kr = kruppa(Fs, zero_skew=True, image_size=(512, 512), principal_point=pp).intrinsics
                    acc["KRUPPA"].append(scale_error(kr, K))
                except SelfCalError:
                    acc["KRUPPA"].append(np.nan)
                for name, start in (("MOUV", mouv_start), ("MOUV-KRUPPA", kr)):
                    if start is None:
                        acc[name].append(np.nan)
                        continue
                    if n_par == 2:
                        start = Intrinsics(start.fx, start.fy, 255.0, 255.0)
                    acc[name].append(mouv(ds, Fs, start, free))
                progress.advance(task)
            out[(n_par, noise)] = {k: stats(v) for k, v in acc.items()}
    return out


def scale_error(Ke, K):
    e = Ke.relative_error(K)
    return (e["fx"] + e["fy"]) / 2


def mouv(ds, Fs, start, free):
    try:
        ms = [factor(F, start, s.x1, s.x2) for s, F in zip(ds, Fs, strict=True)]
        fit = refine_epipolar([(s.x1, s.x2) for s in ds], start, [(m.R, m.t) for m in ms], free=free)
        return scale_error(fit.intrinsics, ds[0].K)
    except SelfCalError:
        return np.nan


# ----------------------------------------------------------------------------------------------------- peers
PEER_K = Intrinsics(800.0, 800.0, 331.0, 228.0)
PEER_SIZE = (640, 480)


def peer_scene(rng, n_views):
    return multi_view(
        rng, n_views=n_views, n_points=200, noise=1.0, K=PEER_K, image_size=PEER_SIZE, translation=(1.5, 3.0)
    )


def run_poselib(s):
    """PoseLib shared-focal relative pose on each view pair (principal point at the image centre)."""
    import poselib

    w, h = s.image_size
    pp = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    focals = {}
    for i in range(s.n_views):
        for j in range(i + 1, s.n_views):
            x1, x2 = s.pair(i, j)
            if len(x1) < 8:
                continue
            img_pair, info = poselib.estimate_shared_focal_relative_pose(
                x1, x2, pp, {"max_epipolar_error": 1.0}, {}
            )
            focals[(i, j)] = float(img_pair.camera1.focal())
    first = focals.get((0, 1), np.nan)
    return first, float(np.median(list(focals.values()))) if focals else np.nan


def run_colmap(s, refine_pp):
    """pycolmap bundle adjustment from COLMAP's default focal 1.2 max(w, h) (SIMPLE_PINHOLE, centre pp)."""
    import pycolmap

    w, h = s.image_size
    f0 = 1.2 * max(w, h)
    Kg = Intrinsics(f0, f0, (w - 1) / 2.0, (h - 1) / 2.0)
    obs = s.observations
    # COLMAP's start: the pair with most matches, its essential matrix at the guessed focal, then PnP.
    seen = np.isfinite(obs[..., 0])
    pairs = [
        (int((seen[a] & seen[b]).sum()), a, b) for a in range(s.n_views) for b in range(a + 1, s.n_views)
    ]
    _, i, j = max(pairs)
    x1, x2 = s.pair(i, j)
    E, mask = cv2.findEssentialMat(x1, x2, Kg.K, cv2.RANSAC, 0.999, 1.0)
    _, R, t, _ = cv2.recoverPose(E[:3], x1, x2, Kg.K, mask=mask)
    Rs, ts, X = incremental_poses(obs, Kg, (i, j), R, t.ravel())
    rec = pycolmap.Reconstruction()
    # COLMAP's pixel centres are at +0.5 of OpenCV's.
    cam = pycolmap.Camera(
        model="SIMPLE_PINHOLE", width=w, height=h, params=[f0, Kg.cx + 0.5, Kg.cy + 0.5], camera_id=1
    )
    rec.add_camera_with_trivial_rig(cam)
    for v in range(s.n_views):
        kp = np.where(seen[v][:, None], obs[v], 0.0) + 0.5
        img = pycolmap.Image(name=str(v), keypoints=kp, camera_id=1, image_id=v + 1)
        rec.add_image_with_trivial_frame(img, pycolmap.Rigid3d(np.hstack([Rs[v], ts[v][:, None]])))
    for p in range(obs.shape[1]):
        if np.isfinite(X[p]).all():
            rec.add_point3D(
                X[p],
                pycolmap.Track([pycolmap.TrackElement(v + 1, p) for v in range(s.n_views) if seen[v, p]]),
            )
    opts = pycolmap.BundleAdjustmentOptions(refine_principal_point=refine_pp, print_summary=False)
    pycolmap.bundle_adjustment(rec, opts)
    f, cx, cy = rec.cameras[1].params
    return float(f), float(cx - 0.5), float(cy - 0.5)


def peers(trials, views, progress):
    task = progress.add_task("Peers (multi-view, 1 px)", total=trials * len(views))
    out = {}
    for V in views:
        rng = np.random.default_rng(20000 + V)
        rows = {
            k: []
            for k in (
                "ours",
                "ours_fy",
                "ours_pp",
                "poselib_01",
                "poselib_med",
                "colmap",
                "colmap_pp",
                "colmap_pp_pp",
            )
        }
        cover, cover_fy, times = [], [], {"ours": [], "poselib": [], "colmap": []}
        failures = 0
        for _ in range(trials):
            s = peer_scene(rng, V)
            f_true = PEER_K.fx
            t0 = time.perf_counter()
            try:
                r = calibrate_global(s.observations, image_size=s.image_size, rng=rng)
                rows["ours"].append(abs(r.intrinsics.fx - f_true) / f_true)
                rows["ours_fy"].append(abs(r.intrinsics.fy - f_true) / f_true)
                rows["ours_pp"].append(
                    max(abs(r.intrinsics.cx - PEER_K.cx), abs(r.intrinsics.cy - PEER_K.cy)) / PEER_SIZE[0]
                )
                lo, hi = r.interval95("fx")
                cover.append(lo <= f_true <= hi)
                lo, hi = r.interval95("fy")
                cover_fy.append(lo <= f_true <= hi)
            except SelfCalError:
                failures += 1
                for k in ("ours", "ours_fy", "ours_pp"):
                    rows[k].append(np.inf)
            times["ours"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            f01, fmed = run_poselib(s)
            times["poselib"].append(time.perf_counter() - t0)
            rows["poselib_01"].append(abs(f01 - f_true) / f_true)
            rows["poselib_med"].append(abs(fmed - f_true) / f_true)
            t0 = time.perf_counter()
            f, _, _ = run_colmap(s, False)
            times["colmap"].append(time.perf_counter() - t0)
            rows["colmap"].append(abs(f - f_true) / f_true)
            f, cx, cy = run_colmap(s, True)
            rows["colmap_pp"].append(abs(f - f_true) / f_true)
            rows["colmap_pp_pp"].append(max(abs(cx - PEER_K.cx), abs(cy - PEER_K.cy)) / PEER_SIZE[0])
            progress.advance(task)
        med = {k: float(np.median(v)) for k, v in rows.items()}
        best_peer = min(med["poselib_01"], med["poselib_med"], med["colmap"], med["colmap_pp"])
        out[V] = {
            "errors": {k: stats(np.minimum(v, 1e9)) for k, v in rows.items()},
            "ratio_to_best_peer": med["ours"] / best_peer,
            "coverage_fx": float(np.mean(cover)) if cover else float("nan"),
            "coverage_fy": float(np.mean(cover_fy)) if cover_fy else float("nan"),
            "failures": failures,
            "seconds": {k: float(np.median(v)) for k, v in times.items()},
        }
    return out


def ring(trials, progress, n_views=8, jitter_deg=2.0, noise=0.5):
    """A ring of cameras turning about the world vertical on a tilted mount (close to the planar critical
    motion: each rotation and height jittered by ``jitter_deg`` degrees / ``jitter_deg / 10`` m): the reported
    configuration, the parameters named weak, and per parameter the median error and 95 % coverage."""
    task = progress.add_task("Ring (close to critical)", total=trials)
    K = lf_intrinsics()
    rng = np.random.default_rng(31)
    configs, weak = {}, {}
    err, cover = {n: [] for n in err_names}, {n: [] for n in err_names}
    for _ in range(trials):
        mount = rotation_from_rotvec([0.2, 0.0, 0.0])
        Rs, Cs = [], []
        for a in np.deg2rad(np.linspace(0.0, 150.0, n_views)):
            Q = rotation_from_rotvec([0.0, a, 0.0])
            Rs.append(mount @ Q @ rotation_from_rotvec(rng.normal(scale=np.deg2rad(jitter_deg), size=3)))
            Cs.append(Q.T @ [0.0, 0.0, -8.0] + [0.0, rng.normal(scale=0.1 * jitter_deg), 8.0])
        X = np.array([0.0, 0.0, 8.0]) + rng.uniform(-3, 3, size=(150, 3))
        obs = np.array([K.project((X - C) @ R.T) for R, C in zip(Rs, Cs, strict=True)])
        obs += rng.normal(scale=noise, size=obs.shape)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = calibrate_global(obs, image_size=(512, 512), init=Intrinsics(700.0, 700.0, 256.0, 256.0))
        except SelfCalError as exc:
            configs[f"raised: {str(exc)[:40]}"] = configs.get(f"raised: {str(exc)[:40]}", 0) + 1
            progress.advance(task)
            continue
        configs[r.layout] = configs.get(r.layout, 0) + 1
        for n in parameters_at(r.determinacy, Determinacy.WEAK):
            weak[n] = weak.get(n, 0) + 1
        for n in err_names:
            e = getattr(r.intrinsics, n) - getattr(K, n)
            err[n].append(abs(e))
            cover[n].append(abs(e) <= 1.96 * r.stddev[n])
        progress.advance(task)
    return {
        "trials": trials,
        "configurations": configs,
        "weak": weak,
        "median_error_px": {n: float(np.median(v)) for n, v in err.items()},
        "coverage": {n: float(np.mean(v)) for n, v in cover.items()},
    }


err_names = ("fx", "fy", "cx", "cy")


# ---------------------------------------------------------------------------------------------- reporting
def pct(x):
    return f"{100 * x:.2f}" if np.isfinite(x) else "—"


def md_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def show(title, header, rows):
    t = Table(title=title)
    for h in header:
        t.add_column(h)
    for r in rows:
        t.add_row(*[str(c) for c in r])
    console.print(t)
    return f"### {title}\n\n" + md_table(header, rows) + "\n"


def _goal_lines(pr):
    """The issue's goals, each with the measured figure and whether it is met."""
    lines = []
    for V, v in pr.items():
        e = v["errors"]
        f = e["ours"]["median"]
        pp = e["ours_pp"]["median"]
        cov = v["coverage_fx"]
        checks = [
            (f"median focal error {pct(f)} % < 1 %", f < 0.01),
            (f"ours / best peer = {v['ratio_to_best_peer']:.2f} < 1/3", v["ratio_to_best_peer"] < 1 / 3),
            (f"principal point error {pct(pp)} % of the width < 1 %", pp < 0.01),
            (f"coverage of the 95 % focal interval {100 * cov:.0f} % in 90–99 %", 0.90 <= cov <= 0.99),
        ]
        lines.append(
            f"- {V} views: " + "; ".join(f"{t} — {'met' if ok else '**not met**'}" for t, ok in checks)
        )
    n = sum(v["errors"]["ours"]["n"] for v in pr.values())
    hits = sum(round(v["coverage_fx"] * v["errors"]["ours"]["n"]) for v in pr.values())
    if len(pr) > 1 and n:
        ok = 0.90 <= hits / n <= 0.99
        lines.append(
            f"- all {n} trials together: coverage of the 95 % focal interval {100 * hits / n:.0f} % "
            f"({hits}/{n}) — {'met' if ok else '**not met**'}"
        )
    return lines


def render(res, quick):
    """Markdown (and rich tables) of the results dict ``res``."""
    f47, f8, f9, f12, pr = res["figs_4_7"], res["fig_8"], res["fig_9_11"], res["fig_12"], res["peers"]
    md = [
        "## Motion, global self-calibration (`benchmarks/motion.py" + (" --quick" if quick else "") + "`)\n",
        f"Run time {res['seconds']:.0f} s (a loaded 2-core machine). Errors in %, mean [median] unless stated; "
        "seeds pinned. The paper gives Figs. 4–12 as plots without numbers, so each table is followed by the "
        "paper's stated finding, to compare with ours.\n",
    ]
    methods = ["FACTOR", "MIN-LIN-1", "MIN-DIST-1", "MIN-LIN-2", "MIN-DIST-2", "MIN-LIN-3", "MIN-DIST-3"]
    for part, fig in (("rotation", "Figs. 4, 6"), ("translation", "Figs. 5, 7")):
        rows = [
            [n] + [f"{pct(f47[n][m][part]['mean'])} [{pct(f47[n][m][part]['median'])}]" for m in methods]
            for n in f47
        ]
        title = (
            f"{fig}: relative {part} error vs noise (exact intrinsics; start 1 exact, 2 FACTOR, 3 arbitrary)"
        )
        md.append(show(title, ["noise px"] + methods, rows))
    md.append(
        "Paper (4.2): rotation more precise than translation; MIN-DIST the most precise but the most sensitive to "
        "its start; MIN-DIST-2 and FACTOR very close.\n"
    )
    rows = [
        list(k) + [pct(v[m][p]["mean"]) for m in ("FACTOR", "MIN-DIST") for p in ("rotation", "translation")]
        for k, v in f8.items()
    ]
    header = ["noise", "shift px", "FACTOR rot", "FACTOR trans", "MIN-DIST rot", "MIN-DIST trans"]
    md.append(show("Fig. 8: mean motion error (%) with the principal point shifted", header, rows))
    rows = [
        list(k)
        + [pct(v[m][p]["mean"]) for m in ("FACTOR", "MIN-DIST", "JOINT") for p in ("rotation", "translation")]
        + [pct(v["JOINT-scale"]["rotation"]["mean"])]
        for k, v in f9.items()
    ]
    header = ["noise", "scale err %", "FACTOR rot", "FACTOR trans", "MIN-DIST rot", "MIN-DIST trans"]
    header += ["JOINT rot", "JOINT trans", "JOINT final scale err"]
    title = "Figs. 9–11: mean motion error (%) with scale factors off; JOINT = one displacement with alpha_u, alpha_v"
    md.append(show(title, header, rows))
    md.append(
        "Paper (4.2–4.3): FACTOR is less sensitive than MIN-DIST to wrong intrinsics; the scale factors matter more "
        "than the principal point; re-estimating alpha_u, alpha_v makes the motion much less sensitive to their "
        "initial error (Fig. 10) and the final scale error depends mainly on the noise (Fig. 11).\n"
    )
    rows = [
        list(k) + [f"{pct(v[m]['mean'])} [{pct(v[m]['median'])}]" for m in ("KRUPPA", "MOUV", "MOUV-KRUPPA")]
        for k, v in f12.items()
    ]
    title = "Fig. 12: scale-factor error (%), 3 displacements"
    md.append(show(title, ["params", "noise", "KRUPPA", "MOUV", "MOUV-KRUPPA"], rows))
    md.append("Paper (4.3): the global method (MOUV, MOUV-KRUPPA) significantly improves on KRUPPA.\n")
    rows = []
    for V, v in pr.items():
        e = v["errors"]
        rows.append(
            [
                V,
                f"{pct(e['ours']['median'])} ({pct(e['ours']['q25'])}–{pct(e['ours']['q75'])})",
                pct(e["ours_fy"]["median"]),
                pct(e["ours_pp"]["median"]),
                f"{pct(e['poselib_01']['median'])} / {pct(e['poselib_med']['median'])}",
                pct(e["colmap"]["median"]),
                f"{pct(e['colmap_pp']['median'])} (pp {pct(e['colmap_pp_pp']['median'])})",
                f"{v['ratio_to_best_peer']:.2f}",
                f"{100 * v['coverage_fx']:.0f} / {100 * v['coverage_fy']:.0f}",
                v["failures"],
                f"{v['seconds']['ours']:.1f} / {v['seconds']['poselib']:.2f} / {v['seconds']['colmap']:.2f}",
            ]
        )
    header = ["views", "ours fx (IQR)", "ours fy", "ours pp / w", "PoseLib pair 0-1 / median of pairs"]
    header += ["COLMAP BA (pp fixed)", "COLMAP BA (pp refined)", "ours / best peer", "95% coverage fx / fy"]
    header += ["failures", "s: ours / PoseLib / COLMAP"]
    title = "Peers: median focal error (%) at 1 px noise; 640x480 square-pixel camera, f = 800, pp (331, 228)"
    md.append(show(title, header, rows))
    md.append(
        "Same scenes for all (`multi_view`, 200 points, translations 1.5–3 m around a cloud 8 m away). Ours: "
        "`calibrate_global` with its defaults (Kruppa start, eq. 23, bundle adjustment; fx and fy free, zero skew). "
        "PoseLib: `estimate_shared_focal_relative_pose` with the principal point at the image centre, on pair 0-1 "
        "and the median over all pairs. COLMAP: pycolmap `bundle_adjustment` of a SIMPLE_PINHOLE camera (fx = fy) "
        "from f = 1.2 max(w, h), principal point at the centre, poses from the essential matrix of the best pair "
        "and PnP; COLMAP keeps the principal point fixed by default, the last column refines it. 'Best peer' is the "
        "lowest median among the peer columns.\n"
    )
    md.append("Goals of the issue:\n")
    md += _goal_lines(pr)
    rg = res.get("ring")
    if rg:
        md.append(
            f"\nRing of cameras, close to critical ({rg['trials']} trials; 8 views over 150 degrees about a "
            "vertical axis on a mount tilted 11.5 degrees, rotations and heights jittered 2 degrees / 0.2 m, "
            "0.5 px noise):\n"
        )
        rows = [
            [
                n,
                f"{rg['median_error_px'][n]:.2f}",
                f"{100 * rg['coverage'][n]:.0f}",
                str(rg["weak"].get(n, 0)),
            ]
            for n in err_names
        ]
        md.append(
            show("Ring: per parameter", ["param", "median abs. error px", "95% coverage", "named weak"], rows)
        )
        md.append(
            "Configurations reported: "
            + ", ".join(f"{k} ({v})" for k, v in rg["configurations"].items())
            + ". The exactly planar ring raises `DegenerateError` naming fx, fy, cy (tests); close to it the "
            "result carries a `WEAK_PARAMETER` note naming the weak parameters with their deviations.\n"
        )
    return "\n".join(md) + "\n"


def _unkey(d):
    import ast

    out = {}
    for k, v in d.items():
        try:
            out[ast.literal_eval(k)] = v
        except (ValueError, SyntaxError):
            out[k] = v
    return out


PARTS = ("figs_4_7", "fig_8_11", "fig_12", "peers", "ring")


def main(argv=None):
    import pycolmap

    pycolmap.logging.minloglevel = 2
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials (under ~2 minutes)")
    ap.add_argument("--json", type=Path, help="write all figures as JSON here")
    ap.add_argument(
        "--render",
        type=Path,
        nargs="+",
        help="only re-render results/motion.md from JSON files written by --json",
    )
    ap.add_argument(
        "--parts", default=",".join(PARTS), help=f"comma-separated subset of {PARTS} (default all)"
    )
    ap.add_argument(
        "--views", default=None, help="comma-separated view counts of the peer comparison (default 5,8)"
    )
    args = ap.parse_args(argv)
    out = Path(__file__).parent / "results" / "motion.md"
    if args.render:
        res = {"seconds": 0.0, "quick": False}
        for path in args.render:
            raw = json.loads(path.read_text())
            res["seconds"] = max(res["seconds"], raw.pop("seconds", 0.0))
            res["quick"] = res["quick"] or raw.pop("quick", False)
            for k, v in raw.items():
                res.setdefault(k, {}).update(_unkey(v))  # e.g. peers of 5 and 8 views from two runs
        out.write_text(render(res, res["quick"]))
        console.print(f"wrote {out}")
        return 0
    parts = args.parts.split(",")
    if not set(parts) <= set(PARTS):
        ap.error(f"--parts must be a subset of {PARTS}")
    q = args.quick
    noises = [0.2, 1.0, 1.8] if q else [0.2, 0.6, 1.0, 1.4, 1.8]
    t_start = time.perf_counter()
    res = {}
    with Progress(console=console, transient=True) as progress:
        if "figs_4_7" in parts:
            res["figs_4_7"] = figs_4_7(8 if q else 60, noises, progress)
        if "fig_8_11" in parts:
            res["fig_8"], res["fig_9_11"] = figs_8_11(
                6 if q else 20,
                [20, 100, 200] if q else [20, 50, 100, 150, 200],
                [2.5, 10, 25] if q else [2.5, 5, 10, 15, 20, 25],
                [0.2, 1.8] if q else [0.2, 1.0, 1.8],
                progress,
            )
        if "fig_12" in parts:
            res["fig_12"] = fig_12(
                5 if q else 20, [0.2, 1.0] if q else [0.2, 0.6, 1.0, 1.4, 1.8], 3, progress
            )
        if "peers" in parts:
            views = [int(v) for v in args.views.split(",")] if args.views else ([5] if q else [5, 8])
            res["peers"] = peers(6 if q else 60, views, progress)
        if "ring" in parts:
            res["ring"] = ring(6 if q else 30, progress)
    res["seconds"] = time.perf_counter() - t_start
    res["quick"] = q
    if set(parts) == set(PARTS):
        out.write_text(render(res, q))
        console.print(f"wrote {out} in {res['seconds']:.0f} s")
    if args.json:
        keyed = {
            k: ({str(kk): vv for kk, vv in v.items()} if isinstance(v, dict) else v) for k, v in res.items()
        }
        args.json.write_text(json.dumps(keyed, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
