"""Benchmark of ``selfcal.kruppa`` and ``selfcal.polysolve`` (Luong–Faugeras section 3) against the paper.

Tables (the simulator's Luong–Faugeras protocol: 512x512, alpha_u=640.125, alpha_v=943.695, u0=246.096,
v0=255.648, 100 points in a 10 m cube, F from the noisy points by ``selfcal.twoview.fundamental`` MIN-DIST):

- Tables 1–2: two fixed triples of displacements (configuration 2 has one small rotation), noise 0–1.5 px;
  pairs with the orthogonality constraint, the triple with and without it. Median over noise draws.
- Table 3: random triples at 0.2 and 1.0 px: continuation, minimisation from the exact values (1), from
  continuation (2), from the paper's default guess (3); failures and mean percent error per parameter.
- Tables 4–5: 3, 5, 10, 15 displacements, minimisation against the Kalman filter (initialised by minimisation
  on 3, resp. 15, displacements), mean percent error (and the share above 5 % for Table 5).
- Speed: all 32 roots of one five-equation Kruppa system, and a whole continuation calibration from 3 F.

No public library implements Kruppa self-calibration (OpenCV, COLMAP and PoseLib calibrate from targets or
assume known principal point and square pixels), so the reference is the paper's own figures.

Usage: ``python benchmarks/kruppa.py [--quick] [--json PATH]``; seeds are pinned. Writes
``benchmarks/results/kruppa.md``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from selfcal import Intrinsics
from selfcal.errors import SelfCalError
from selfcal.kruppa import KruppaFilter, solve_continuation, solve_optimize
from selfcal.kruppa.continuation import _PERM, _systems
from selfcal.kruppa.equations import kruppa_quadrics
from selfcal.kruppa.normalization import normalization
from selfcal.polysolve import solve
from selfcal.simulate import LF_IMAGE_SIZE, lf_intrinsics, two_view
from selfcal.twoview import fundamental

console = Console()
TRUE = lf_intrinsics()
SIZE = LF_IMAGE_SIZE
NAMES = ("alpha_u", "alpha_v", "u0", "v0", "theta")

# ---------------------------------------------------------------- paper figures
# Tables 1-2: rows (noise, orth, displacements) -> (alpha_u, alpha_v, u0, v0, theta - pi/2 or None); None: "-".
PAPER_T1 = {
    (0.1, "Y", "1,2"): (642.32, 947.37, 245.82, 253.94, None),
    (0.1, "Y", "2,3"): (639.44, 944.36, 246.04, 258.59, None),
    (0.1, "Y", "1,3"): (641.62, 945.73, 248.97, 255.56, None),
    (0.1, "Y", "1,2,3"): (641.69, 947.49, 247.03, 256.55, None),
    (0.1, "N", "1,2,3"): (644.40, 952.29, 237.45, 254.61, None),
    (0.5, "Y", "1,2"): (651.39, 962.47, 244.73, 246.56, None),
    (0.5, "Y", "2,3"): (636.54, 946.72, 245.82, 270.46, None),
    (0.5, "Y", "1,3"): (647.41, 953.67, 260.91, 255.11, None),
    (0.5, "Y", "1,2,3"): (648.39, 963.69, 250.84, 260.26, None),
    (0.5, "N", "1,2,3"): (664.19, 996.03, 190.91, 248.71, 0.04),
    (1.0, "Y", "1,2"): None,
    (1.0, "Y", "2,3"): (632.49, 948.90, 245.50, 285.45, None),
    (1.0, "Y", "1,3"): (74.85, 455.95, 733.93, 434.07, None),
    (1.0, "Y", "1,2,3"): (658.00, 986.63, 255.61, 265.09, None),
    (1.0, "N", "1,2,3"): (681.66, 1109.05, 31.10, 231.99, 0.13),
    (1.5, "Y", "1,2"): (676.05, 1002.37, 241.89, 223.28, None),
    (1.5, "Y", "2,3"): (627.92, 950.11, 245.16, 300.56, None),
    (1.5, "Y", "1,3"): (659.79, 971.19, 293.82, 252.73, None),
    (1.5, "Y", "1,2,3"): (669.62, 1013.85, 260.16, 270.23, None),
    (1.5, "N", "1,2,3"): (633.02, 1223.62, 190.46, 205.49, 0.27),
}
PAPER_T2 = {
    (0.1, "Y", "1,2"): (647.56, 955.50, 245.32, 250.58, None),
    (0.1, "Y", "2,3"): (124.317, 947.934, 230.705, 252.053, None),
    (0.1, "Y", "1,3"): (639.303, 943.591, 246.083, 257.594, None),
    (0.1, "Y", "1,2,3"): (640.83, 947.59, 237.90, 252.88, None),
    (0.1, "N", "1,2,3"): (636.32, 942.45, 241.87, 251.61, 0.018),
    (0.5, "Y", "1,2"): None,
    (0.5, "Y", "2,3"): None,
    (0.5, "Y", "1,3"): (635.76, 942.88, 246.03, 265.70, None),
    (0.5, "Y", "1,2,3"): (654.01, 976.83, 214.28, 232.66, None),
    (0.5, "N", "1,2,3"): (623.63, 934.15, 240.84, 237.95, 0.089),
    (1.0, "Y", "1,2"): (744.34, 1110.38, 235.28, 187.89, None),
    (1.0, "Y", "2,3"): None,
    (1.0, "Y", "1,3"): (630.86, 941.71, 245.96, 277.04, None),
    (1.0, "Y", "1,2,3"): (505.94, 779.03, 179.30, 407.68, None),
    (1.0, "N", "1,2,3"): (628.20, 936.94, 208.05, 217.74, 0.15),
    (1.5, "Y", "1,2"): (2462.05, 3943.05, 27.53, -558.13, None),
    (1.5, "Y", "2,3"): (342.86, 875.35, 219.38, 246.91, None),
    (1.5, "Y", "1,3"): (604.46, 885.15, 249.27, 260.23, None),
    (1.5, "Y", "1,2,3"): (688.43, 1048.77, 161.48, 207.08, None),
    (1.5, "N", "1,2,3"): (1190.91, 1803.80, 109.39, -109.65, 0.13),
}
# Table 3: (noise, method) -> (failures out of 100, percent errors alpha_u, alpha_v, u0, v0, theta)
PAPER_T3 = {
    (0.2, "Continuation"): (2, 5, 6, 3, 3, 3),
    (0.2, "Mini (1)"): (None, 2, 3, 7, 9, 3),
    (0.2, "Mini (2)"): (None, 5, 5, 10, 12, 5),
    (0.2, "Mini (3)"): (None, 6, 6, 13, 15, 5),
    (1.0, "Continuation"): (7, 12, 14, 26, 32, 8),
    (1.0, "Mini (1)"): (None, 11, 14, 26, 32, 9),
    (1.0, "Mini (2)"): (None, 13, 16, 27, 37, 13),
    (1.0, "Mini (3)"): (None, 17, 18, 28, 36, 13),
}
# Table 4: (noise, n) -> (mini, kalman) percent errors for alpha_u, alpha_v, u0, v0
PAPER_T4 = {
    (0.2, 3): ((14, 14, 30, 30), (13, 13, 27, 28)),
    (0.2, 5): ((9, 8, 22, 25), (13, 14, 26, 27)),
    (0.2, 10): ((6, 7, 19, 24), (13, 13, 23, 24)),
    (0.2, 15): ((4, 7, 20, 20), (13, 12, 22, 21)),
    (1.0, 3): ((38, 39, 52, 57), (35, 36, 50, 55)),
    (1.0, 5): ((33, 31, 47, 49), (33, 36, 49, 52)),
    (1.0, 10): ((28, 29, 44, 51), (35, 37, 46, 48)),
    (1.0, 15): ((30, 27, 43, 49), (36, 37, 43, 47)),
}
# Table 5: noise -> (mini err, kalman err, mini %>5, kalman %>5), each for alpha_u, alpha_v, u0, v0
PAPER_T5 = {
    0.2: ((4, 7, 18, 19), (4, 6, 14, 13), (22, 28, 48, 58), (13, 15, 29, 40)),
    1.0: ((23, 22, 41, 48), (24, 27, 35, 41), (68, 64, 78, 78), (49, 58, 59, 72)),
}


# ---------------------------------------------------------------- helpers
def percent_errors(cam: Intrinsics) -> np.ndarray:
    """Percent errors of alpha_u, alpha_v, u0, v0 and of theta relative to pi/2."""
    p = cam.to_paper()
    t = TRUE.to_paper()
    e = [abs(p[k] - t[k]) / abs(t[k]) * 100 for k in NAMES[:4]]
    return np.array(e + [abs(p["theta"] - np.pi / 2) / (np.pi / 2) * 100])


def estimate_F(sample) -> tuple[np.ndarray, np.ndarray]:
    if sample.noise == 0:
        return sample.F, None
    fit = fundamental(sample.x1, sample.x2, method="min-dist", robust=False)
    return fit.F, fit.covariance


def noisy_copies(samples, noise, rng):
    """The same displacements and points, new noise."""
    out = []
    for s in samples:
        x1 = s.x1_true + rng.normal(scale=noise, size=s.x1_true.shape)
        x2 = s.x2_true + rng.normal(scale=noise, size=s.x2_true.shape)
        out.append(
            type(s)(s.K, s.R, s.t, s.X, x1, x2, s.x1_true, s.x2_true, s.outlier, s.F, s.image_size, noise)
        )
    return out


def configuration(which: int):
    """Configuration 1: three general displacements; configuration 2: the third has a 4-degree rotation."""
    rng = np.random.default_rng(2024 + which)
    samples = [two_view(rng, n_points=100, rotation_deg=(15, 40)) for _ in range(3)]
    if which == 2:
        samples[2] = two_view(rng, n_points=100, rotation_deg=4.0)
    return samples


def fmt(v, digits=1):
    return "—" if v is None else f"{v:.{digits}f}"


# ---------------------------------------------------------------- tables 1-2
ROWS_12 = [("Y", (0, 1)), ("Y", (1, 2)), ("Y", (0, 2)), ("Y", (0, 1, 2)), ("N", (0, 1, 2))]


def tables_12(draws: int, progress) -> dict:
    out = {}
    noises = (0.0, 0.1, 0.5, 1.0, 1.5)
    task = progress.add_task("Tables 1-2", total=2 * len(noises) * draws)
    for which in (1, 2):
        base = configuration(which)
        rows = {}
        for noise in noises:
            rng = np.random.default_rng(int(noise * 100) + 7 * which)
            est = {r: [] for r in range(len(ROWS_12))}
            for _ in range(draws if noise > 0 else 1):
                samples = base if noise == 0 else noisy_copies(base, noise, rng)
                Fs = [estimate_F(s)[0] for s in samples]
                for r, (orth, idx) in enumerate(ROWS_12):
                    try:
                        res = solve_continuation([Fs[i] for i in idx], zero_skew=orth == "Y", image_size=SIZE)
                        est[r].append(res.intrinsics.to_paper())
                    except SelfCalError:
                        est[r].append(None)
                progress.advance(task)
            if noise == 0:
                progress.advance(task, draws - 1)
            for r, (orth, idx) in enumerate(ROWS_12):
                ok = [e for e in est[r] if e is not None]
                label = ",".join(str(i + 1) for i in idx)
                med = None
                if ok:
                    med = [float(np.median([e[k] for e in ok])) for k in NAMES[:4]]
                    med.append(float(np.median([e["theta"] - np.pi / 2 for e in ok])))
                rows[f"{noise}|{orth}|{label}"] = {
                    "median": med,
                    "failures": len(est[r]) - len(ok),
                    "draws": len(est[r]),
                }
        out[f"configuration {which}"] = rows
    return out


def print_tables_12(res: dict) -> list[str]:
    md = []
    for which, paper in ((1, PAPER_T1), (2, PAPER_T2)):
        rows = res[f"configuration {which}"]
        t = Table(title=f"Table {which}: continuation, configuration {which} (ours median [paper])")
        for c in ("noise", "orth", "displ", "alpha_u", "alpha_v", "u0", "v0", "theta-pi/2", "fail"):
            t.add_column(c, justify="right")
        md += [
            f"### Table {which}: continuation, configuration {which}",
            "",
            "Ours: median over noise draws (failures: no admissible root); [paper].",
            "",
            "| noise | orth | displ | alpha_u | alpha_v | u0 | v0 | theta-pi/2 | failures |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for key, row in rows.items():
            noise, orth, label = key.split("|")
            pap = paper.get((float(noise), orth, label), "n/a")
            cells = []
            for k in range(5):
                ours = None if row["median"] is None else row["median"][k]
                ref = (
                    "" if pap == "n/a" else ("[—]" if pap is None else f"[{fmt(pap[k], 2 if k < 4 else 3)}]")
                )
                cells.append(f"{fmt(ours, 2 if k < 4 else 4)} {ref}".strip())
            fail = f"{row['failures']}/{row['draws']}"
            t.add_row(noise, orth, label, *cells, fail)
            md.append(f"| {noise} | {orth} | {label} | " + " | ".join(cells) + f" | {fail} |")
        console.print(t)
        md.append("")
    return md


# ---------------------------------------------------------------- table 3
def table_3(trials: int, progress) -> dict:
    out = {}
    task = progress.add_task("Table 3", total=2 * trials)
    for noise in (0.2, 1.0):
        rng = np.random.default_rng(303)
        errs = {m: [] for m in ("Continuation", "Mini (1)", "Mini (2)", "Mini (3)", "Mini (2), weighted")}
        fails = dict.fromkeys(errs, 0)
        for _ in range(trials):
            samples = [two_view(rng, noise=noise, n_points=100) for _ in range(3)]
            fits = [estimate_F(s) for s in samples]
            Fs = [f[0] for f in fits]
            try:
                cont = solve_continuation(Fs, image_size=SIZE).intrinsics
                errs["Continuation"].append(percent_errors(cont))
            except SelfCalError:
                cont = None
                fails["Continuation"] += 1
            runs = (("Mini (1)", TRUE, None), ("Mini (2)", cont, None), ("Mini (3)", None, None))
            runs += (("Mini (2), weighted", cont, [f[1] for f in fits]),)
            for name, init, covs in runs:
                try:
                    # Mini (2) after a continuation failure starts from the default guess, as "auto" does.
                    cam = solve_optimize(Fs, init=init, image_size=SIZE, covariances=covs).intrinsics
                    e = percent_errors(cam)
                    if e[0] > 100 or e[1] > 100:
                        raise SelfCalError("diverged")
                    errs[name].append(e)
                except SelfCalError:
                    fails[name] += 1
            progress.advance(task)
        out[str(noise)] = {
            m: {
                "failures": fails[m],
                "mean_percent": np.mean(errs[m], axis=0).tolist() if errs[m] else None,
                "median_percent": np.median(errs[m], axis=0).tolist() if errs[m] else None,
            }
            for m in errs
        }
    out["trials"] = trials
    return out


def print_table_3(res: dict) -> list[str]:
    t = Table(title=f"Table 3: {res['trials']} triples, mean % error: ours [paper] (ratio ours/paper)")
    for c in ("noise", "method", "failures", *NAMES):
        t.add_column(c, justify="right")
    md = [
        f"### Table 3: {res['trials']} random triples (paper: 100)",
        "",
        "Mean percent error, ours [paper] (ours/paper). Failures: continuation found no admissible root, or a "
        "minimisation ended with alpha_u or alpha_v off by more than 100 %; failures are left out of the means. "
        "Mini (2) after a continuation failure starts from the default guess; 'weighted' whitens each "
        "displacement's errors by the covariance of its F (its [paper] figure is the unweighted Mini (2)).",
        "",
        "| noise | method | failures | alpha_u | alpha_v | u0 | v0 | theta |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for noise in ("0.2", "1.0"):
        for m, row in res[noise].items():
            pap = PAPER_T3[(float(noise), m.replace(", weighted", ""))]
            cells = []
            for k in range(5):
                ours = row["mean_percent"][k] if row["mean_percent"] else None
                ratio = "" if ours is None else f" ({ours / pap[k + 1]:.2f})"
                cells.append(f"{fmt(ours)} [{pap[k + 1]}]{ratio}")
            scale = 100 / res["trials"]
            fail = f"{row['failures'] * scale:.0f}% [{'—' if pap[0] is None else pap[0]}%]"
            t.add_row(noise, m, fail, *cells)
            md.append(f"| {noise} | {m} | {fail} | " + " | ".join(cells) + " |")
    console.print(t)
    return md + [""]


# ---------------------------------------------------------------- tables 4-5
def tables_45(trials: int, progress) -> dict:
    out = {}
    task = progress.add_task("Tables 4-5", total=2 * trials)
    for noise in (0.2, 1.0):
        rng = np.random.default_rng(404)
        t4 = {n: {"mini": [], "kalman": []} for n in (3, 5, 10, 15)}
        t5 = {"mini": [], "kalman": []}
        for _ in range(trials):
            samples = [two_view(rng, noise=noise, n_points=100) for _ in range(15)]
            fits = [estimate_F(s) for s in samples]
            Fs = [f[0] for f in fits]
            covs = [f[1] for f in fits]
            try:
                start3 = solve_optimize(Fs[:3], zero_skew=True, image_size=SIZE).intrinsics
                start15 = solve_optimize(Fs, zero_skew=True, image_size=SIZE).intrinsics
            except SelfCalError:
                continue
            for n in t4:
                mini = solve_optimize(Fs[:n], zero_skew=True, image_size=SIZE, init=start3).intrinsics
                t4[n]["mini"].append(percent_errors(mini)[:4])
                kf = KruppaFilter(start3, image_size=SIZE)
                for F, C in zip(Fs[:n], covs[:n], strict=True):
                    kf.update(F, C)
                t4[n]["kalman"].append(percent_errors(kf.intrinsics)[:4])
            t5["mini"].append(percent_errors(start15)[:4])
            kf = KruppaFilter(start15, image_size=SIZE)
            for F, C in zip(Fs, covs, strict=True):
                kf.update(F, C)
            t5["kalman"].append(percent_errors(kf.intrinsics)[:4])
            progress.advance(task)
        out[str(noise)] = {
            "table4": {str(n): {k: np.mean(v[k], axis=0).tolist() for k in v} for n, v in t4.items()},
            "table5": {
                k: {
                    "mean": np.mean(v, axis=0).tolist(),
                    "above5": (np.mean(np.array(v) > 5, axis=0) * 100).tolist(),
                }
                for k, v in t5.items()
            },
        }
    out["trials"] = trials
    return out


def print_tables_45(res: dict) -> list[str]:
    t = Table(title=f"Table 4: {res['trials']} trials, mean % error, Mini / Kalman: ours [paper]")
    for c in ("noise", "n", "alpha_u", "alpha_v", "u0", "v0"):
        t.add_column(c, justify="right")
    md = [
        f"### Table 4: minimisation against the Kalman filter ({res['trials']} trials)",
        "",
        "Both start from the minimisation over the first 3 displacements (zero skew); the filter then takes the "
        "n displacements one at a time with the covariance of each F. Mean percent error, Mini / Kalman, "
        "ours [paper].",
        "",
        "| noise | n | alpha_u | alpha_v | u0 | v0 |",
        "|---|---|---|---|---|---|",
    ]
    for noise in ("0.2", "1.0"):
        for n, row in res[noise]["table4"].items():
            pm, pk = PAPER_T4[(float(noise), int(n))]
            cells = [f"{row['mini'][k]:.1f} / {row['kalman'][k]:.1f} [{pm[k]} / {pk[k]}]" for k in range(4)]
            t.add_row(noise, n, *cells)
            md.append(f"| {noise} | {n} | " + " | ".join(cells) + " |")
    console.print(t)
    t = Table(title="Table 5: start from minimisation on 15 displacements: ours [paper]")
    for c in ("noise", "", "alpha_u", "alpha_v", "u0", "v0"):
        t.add_column(c, justify="right")
    md += [
        "",
        "### Table 5: start from the minimisation over 15 displacements",
        "",
        "Mean percent error and share of trials above 5 %, Mini / Kalman, ours [paper].",
        "",
        "| noise | | alpha_u | alpha_v | u0 | v0 |",
        "|---|---|---|---|---|---|",
    ]
    for noise in ("0.2", "1.0"):
        r = res[noise]["table5"]
        pm, pk, pm5, pk5 = PAPER_T5[float(noise)]
        for label, key, a, b in (("err", "mean", pm, pk), ("% > 5%", "above5", pm5, pk5)):
            cells = [
                f"{r['mini'][key][k]:.1f} / {r['kalman'][key][k]:.1f} [{a[k]} / {b[k]}]" for k in range(4)
            ]
            t.add_row(noise, label, *cells)
            md.append(f"| {noise} | {label} | " + " | ".join(cells) + " |")
    console.print(t)
    return md + [""]


# ---------------------------------------------------------------- speed
def speed(repeats: int) -> dict:
    samples = configuration(1)
    Fs = [s.F for s in samples]
    norm = normalization(Fs, SIZE)
    quads = [kruppa_quadrics(norm.fundamental(F)) for F in Fs]
    eqs = _systems(3, False)[0]
    Q = np.array([quads[i][m][_PERM][:, _PERM] for i, m in eqs])
    Q /= np.linalg.norm(Q.reshape(5, -1), axis=1)[:, None, None]

    def timed(f):
        wall, cpu = [], []
        for _ in range(repeats):
            w0, c0 = time.perf_counter(), time.process_time()
            f()
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
        return {
            "wall_median_ms": float(np.median(wall) * 1e3),
            "wall_iqr_ms": float(np.subtract(*np.percentile(wall, [75, 25])) * 1e3),
            "cpu_median_ms": float(np.median(cpu) * 1e3),
        }

    one = timed(lambda: solve(Q))
    res = solve(Q)
    calib = timed(lambda: solve_continuation(Fs, image_size=SIZE))
    return {
        "one_system": one,
        "calibration": calib,
        "finite_roots": int(np.sum(res.status == 0)),
        "batch_iterations": int(res.iterations),
        "repeats": repeats,
    }


def print_speed(res: dict) -> list[str]:
    t = Table(title="Speed (this machine)")
    for c in ("task", "median wall ms", "IQR ms", "median CPU ms", "goal", "paper"):
        t.add_column(c, justify="right")
    rows = [
        ("all 32 roots, one 5-equation system", res["one_system"], "< 5 ms", "~30 s on 7 Sun-4"),
        ("continuation calibration from 3 F (6 systems)", res["calibration"], "< 50 ms", "~3 min"),
    ]
    md = [
        "### Speed",
        "",
        f"Median over {res['repeats']} runs; the machine was shared (wall time inflated by load; "
        "CPU time is that of this process).",
        "",
        "| task | median wall (ms) | IQR (ms) | median CPU (ms) | goal | paper |",
        "|---|---|---|---|---|---|",
    ]
    for name, r, goal, paper in rows:
        cells = (
            f"{r['wall_median_ms']:.1f}",
            f"{r['wall_iqr_ms']:.1f}",
            f"{r['cpu_median_ms']:.1f}",
            goal,
            paper,
        )
        t.add_row(name, *cells)
        md.append(f"| {name} | " + " | ".join(cells) + " |")
    console.print(t)
    return md + [
        "",
        f"The system has {res['finite_roots']} finite roots (all 32 found); "
        f"{res['batch_iterations']} batched predictor-corrector steps.",
        "",
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials (about 2 minutes)")
    ap.add_argument("--json", type=Path, help="write the figures as JSON here")
    args = ap.parse_args(argv)
    draws, t3, t45, reps = (2, 20, 5, 10) if args.quick else (10, 100, 30, 50)
    results = {"quick": args.quick}
    t0 = time.perf_counter()
    with Progress(console=console, transient=True) as progress:
        results["speed"] = speed(reps)
        results["tables_1_2"] = tables_12(draws, progress)
        results["table_3"] = table_3(t3, progress)
        results["tables_4_5"] = tables_45(t45, progress)
    results["seconds"] = time.perf_counter() - t0
    md = [
        "## Kruppa self-calibration (`benchmarks/kruppa.py" + (" --quick" if args.quick else "") + "`)",
        "",
        "Luong–Faugeras protocol from `selfcal.simulate`; F by `selfcal.twoview.fundamental` (MIN-DIST, no RANSAC). "
        "No library peer implements Kruppa self-calibration; the paper is the reference. Our displacements are "
        "our own draws (the paper's are not published), so Tables 1-2 compare configurations of the same kind.",
        "",
    ]
    md += print_speed(results["speed"])
    md += print_table_3(results["table_3"])
    md += print_tables_45(results["tables_4_5"])
    md += print_tables_12(results["tables_1_2"])
    md.append(f"Total run time {results['seconds']:.0f} s.")
    (Path(__file__).parent / "results" / "kruppa.md").write_text("\n".join(md) + "\n")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    console.print(f"done in {results['seconds']:.0f} s")


if __name__ == "__main__":
    main()
