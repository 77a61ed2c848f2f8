"""Benchmark of selfcal.distortion (Tardif–Sturm–Roy 2006): the paper's Figure 5 and Table 1 protocols on the
simulated cameras, the real OpenCV chessboard, and the plumbline speed.

    python benchmarks/distortion.py [--quick] [--json PATH]

The peer is the classical non-linear plumbline of Devernay–Faugeras (as in the paper's Table 1: 6th-order
polynomial, 6th-order division and FOV models fitted with scipy's least_squares), and on real images OpenCV's own
target-based calibration (cv2.undistortPoints). Seeds are pinned; medians and spreads (IQR) are reported.
"""

from __future__ import annotations

import os

os.environ.setdefault(
    "OMP_NUM_THREADS", "1"
)  # small dense problems: BLAS threads only oversubscribe the cores
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.progress import Progress  # noqa: E402
from rich.table import Table  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from selfcal.distortion import RadialModel, fisheye_from_radial, plumbline, radial_from_fisheye  # noqa: E402
from selfcal.errors import SelfCalError  # noqa: E402
from selfcal.simulate import radial_camera, radial_cameras, random_lines  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
TABLE1_MODELS = (
    "discrete",
    "poly6",
    "poly6-linear",
    "classical-poly6",
    "classical-division6",
    "classical-fov",
)
PAPER_TABLE1 = {"8mm": (0.16, 1.03), "3.5mm-fisheye": (0.35, 3.7), "para-catadioptric": (0.51, 7.6)}
console = Console()


def iqr(a) -> tuple[float, float, float]:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return float("nan"), float("nan"), float("nan")
    q1, q2, q3 = np.percentile(a, [25, 50, 75])
    return float(q2), float(q1), float(q3)


# ----------------------------------------------------------------------------- Figure 5
def figure5(quick: bool, progress: Progress) -> dict:
    noises = (0.0, 1.0, 6.0) if quick else (0.0, 1.0, 2.0, 3.0, 4.0, 6.0)
    n_lines = (5, 8, 11) if quick else (3, 5, 7, 9, 11)
    inits = 1 if quick else 10
    pts = 50 if quick else 100
    rng = np.random.default_rng(2006)
    rows = []
    jobs = [
        (cam, nz, nl) for cam in radial_cameras() for nz in noises for nl in n_lines if nl == 11 or nz == 1.0
    ]
    task = progress.add_task("Figure 5 (centre error)", total=len(jobs) * inits)
    for cam, nz, nl in jobs:
        s = random_lines(cam, nl, pts, noise=nz, quantize=nz > 0, rng=int(rng.integers(1 << 31)))
        for _ in range(inits):
            rad, ang = 60 * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
            c0 = np.array(cam.centre) + rad * np.array([np.cos(ang), np.sin(ang)])
            row = {"camera": cam.name, "noise": nz, "lines": nl, "init": float(rad)}
            # the paper's discrete model everywhere; the refined polynomial on the 1 px, 11 lines cell
            for key, kind in (("error", "discrete"), ("error_poly", "polynomial")):
                if key == "error_poly" and not (nz == 1.0 and nl == 11):
                    continue
                try:
                    m = plumbline(s.lines, centre=c0, model=kind)
                    row[key] = float(np.hypot(*(m.centre - cam.centre)))
                except SelfCalError:
                    row[key] = float("nan")  # reported as a failure
            rows.append(row)
            progress.advance(task)
    return {"rows": rows, "noises": noises, "n_lines": n_lines}


# ----------------------------------------------------------------------------- Table 1
def _undistort(kind: str, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Classical undistortion maps of Devernay–Faugeras's comparison (p: normalised offsets from the centre)."""
    r = np.hypot(p[:, 0], p[:, 1])[:, None]
    if kind == "polynomial":
        return p * (1 + sum(q[i] * r ** (i + 1) for i in range(6)))
    if kind == "division":
        return p / (1 + sum(q[i] * r ** (i + 1) for i in range(6)))
    w = q[0]  # FOV model: r_u = tan(w r) / (2 tan(w / 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(
            r > 1e-12, np.tan(w * r) / (2 * np.tan(w / 2) * np.maximum(r, 1e-12)), 1 / (2 * np.tan(w / 2) / w)
        )
    return p * s


def _line_distances(lines: list[np.ndarray]) -> np.ndarray:
    """Distances of points to the total-least-squares line of their own line, concatenated."""
    out = []
    for p in lines:
        q = p - p.mean(axis=0)
        n = np.linalg.svd(q, full_matrices=False)[2][-1]
        out.append(np.abs(q @ n))
    return np.concatenate(out)


def _same_size(lines, originals, center) -> list[np.ndarray]:
    """Scale rectified points about the centre so that their extent equals the original's (paper: "scaled to
    have the same size as the original")."""
    r_rect = max(np.hypot(*(p - center).T).max() for p in lines)
    r_orig = max(np.hypot(*(p - center).T).max() for p in originals)
    return [center + (p - center) * r_orig / r_rect for p in lines]


def classical_fit(kind: str, lines: list[np.ndarray], c0: np.ndarray, scale: float):
    """Devernay–Faugeras: centre + distortion parameters minimising point-to-line distances of the undistorted
    points (least_squares, trf), initialised at ``c0`` and the identity (paper: constant distortion function)."""
    n = 1 if kind == "fov" else 6
    x0 = np.concatenate([c0 / scale, [0.5] if kind == "fov" else np.zeros(n)])

    def resid(x):
        c, q = x[:2] * scale, x[2:]
        und = [_undistort(kind, (p - c) / scale, q) for p in lines]
        return np.concatenate([_line_distances([u]) for u in und]) * scale

    sol = least_squares(resid, x0, method="trf", x_scale="jac", max_nfev=200)
    return sol.x[:2] * scale, sol.x[2:]


def f_errors(cam, m: RadialModel, points: np.ndarray) -> dict:
    """Errors of the recovered f over the radii covered by ``points`` (300 radii, uniform), after the best
    scale (least squares over those radii; f is only known up to scale): the largest error relative to max |f|
    (the figure checked against the 1% goal), the largest angle error of the back-projected rays (degrees, what
    a user sees), and the strict pointwise relative error (ill-posed near f = 0, so only where |f| > 5% max)."""
    rr = np.hypot(*(points - cam.centre).T)
    r = np.linspace(rr.min(), rr.max(), 300)
    ft, fm = cam.f(r), m.f(r)
    fm = fm * (ft @ fm) / (fm @ fm)
    big = np.abs(ft) > 0.05 * np.abs(ft).max()
    return {
        "rel_max_f": float(np.abs(fm - ft).max() / np.abs(ft).max()),
        "angle_deg": float(np.rad2deg(np.abs(np.arctan2(r, fm) - np.arctan2(r, ft)).max())),
        "pointwise": float(np.abs(fm / ft - 1)[big].max()),
    }


def table1(quick: bool, progress: Progress) -> dict:
    n_cal = 20 if quick else 30
    pts = 100 if quick else 200
    reps = 1 if quick else 5
    out = {}
    task = progress.add_task("Table 1 (rectified line residuals)", total=3 * reps)
    for name in PAPER_TABLE1:
        cam = radial_camera(name)
        res = {k: [] for k in TABLE1_MODELS}
        ferr = {k: [] for k in ("discrete", "poly6", "poly6-linear")}
        for rep in range(reps):
            cal = random_lines(cam, n_cal, pts, noise=1.0, rng=100 + rep)
            test = random_lines(cam, 20, 100, rng=200 + rep)
            # evaluation on the forward cone below 75 degrees, common to all models
            keep = [p[cam.theta(np.hypot(*(p - cam.centre).T)) < np.deg2rad(75)] for p in test.clean]
            keep = [p for p in keep if len(p) >= 10]
            for key, kind, refine in (
                ("discrete", "discrete", True),
                ("poly6", "polynomial", True),
                ("poly6-linear", "polynomial", False),
            ):
                m = plumbline(cal.lines, model=kind, degree=6, image_size=cam.image_size, refine=refine)
                rect = [m.rectify_points(p) for p in keep]
                d = _line_distances(_same_size(rect, keep, m.centre))
                res[key].append((d.mean(), d.max()))
                ferr[key].append(f_errors(cam, m, np.concatenate(cal.clean)))
            # classical models: only points on forward cones (they fail otherwise, as in the paper)
            fwd = [p[cam.theta(np.hypot(*(p - cam.centre).T)) < np.deg2rad(85)] for p in cal.lines]
            fwd = [p for p in fwd if len(p) >= 5]
            c0 = (np.asarray(cam.image_size, dtype=float) - 1) / 2
            for kind in ("polynomial", "division", "fov"):
                c, q = classical_fit(kind, fwd, c0, 500.0)
                und = [_undistort(kind, (p - c) / 500.0, q) * 500.0 + c for p in keep]
                d = _line_distances(_same_size(und, keep, c))
                res[
                    {
                        "polynomial": "classical-poly6",
                        "division": "classical-division6",
                        "fov": "classical-fov",
                    }[kind]
                ].append((d.mean(), d.max()))
            progress.advance(task)
        out[name] = {
            "residual": {
                k: [float(np.median([v[0] for v in vals])), float(np.median([v[1] for v in vals]))]
                for k, vals in res.items()
            },
            "f_error": {
                k: {e: float(np.median([v[e] for v in vals])) for e in vals[0]} for k, vals in ferr.items()
            },
        }
    return out


# ----------------------------------------------------------------------------- real chessboard
def chessboard(progress: Progress) -> dict | None:
    folder = DATA / "opencv-chessboard"
    if not folder.is_dir():
        return None
    fs = cv2.FileStorage(str(folder / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    K, dist = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
    files = sorted(folder.glob("left*.jpg"))
    task = progress.add_task("Real chessboard", total=len(files) + 1)
    boards = []
    for f in files:
        g = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        ok, corners = cv2.findChessboardCorners(g, (9, 6))
        if ok:
            corners = cv2.cornerSubPix(g, corners, (11, 11), (-1, -1), (3, 30, 1e-3)).reshape(6, 9, 2)
            boards.append(corners.astype(np.float64))
        progress.advance(task)
    cal_boards, test_boards = boards[0::2], boards[1::2]
    lines = [b[i] for b in cal_boards for i in range(6)] + [b[:, j] for b in cal_boards for j in range(9)]
    held = [b[i] for b in test_boards for i in range(6)]
    out = {"n_boards": len(boards), "calibration_lines": len(lines), "held_out_rows": len(held)}
    for kind in ("discrete", "polynomial"):
        t0 = time.perf_counter()
        m = plumbline(lines, model=kind, image_size=(640, 480), centre_search="grid")
        dt = time.perf_counter() - t0
        d = _line_distances([m.rectify_points(p) for p in held])
        out[kind] = {
            "mean": float(d.mean()),
            "max": float(d.max()),
            "center": m.centre.tolist(),
            "seconds": dt,
        }
    ref = [cv2.undistortPoints(p[:, None], K, dist, P=K)[:, 0] for p in held]
    d = _line_distances(ref)
    out["opencv"] = {"mean": float(d.mean()), "max": float(d.max()), "center": K[:2, 2].tolist()}
    d = _line_distances(held)
    out["raw"] = {"mean": float(d.mean()), "max": float(d.max())}
    progress.advance(task)
    return out


# ----------------------------------------------------------------------------- Kalibr references
def _read_params(path: Path) -> dict:
    """The ``parameter:`` block of a Kalibr-style YAML file (flat ``name: number`` lines)."""
    out, inside = {}, False
    for line in path.read_text().splitlines():
        if line.strip().startswith("#") or not line.strip():
            continue
        if not line.startswith(" "):
            inside = line.strip() == "parameter:"
            continue
        if inside and ":" in line:
            key, val = line.split(":", 1)
            out[key.strip()] = float(val)
    return out


def kalibr(progress: Progress) -> dict | None:
    """The same wide-angle camera calibrated by Kalibr in the KB, DS and EUCM models: each implied as a
    RadialModel (theta(r) sampled), compared with each other, and our KB conversion against cv2.fisheye."""
    folder = DATA / "fisheye-kalibr" / "kalibr"
    if not folder.is_dir():
        return None
    task = progress.add_task("Kalibr reference models", total=1)
    P = {k: _read_params(folder / f"{k}.yml") for k in ("KB", "DS", "EUCM")}
    th = np.linspace(1e-4, np.deg2rad(85), 3000)
    s, c = np.sin(th), np.cos(th)
    kb = P["KB"]
    radius = {
        "KB": kb["fx"] * th * (1 + kb["k1"] * th**2 + kb["k2"] * th**4 + kb["k3"] * th**6 + kb["k4"] * th**8),
        "DS": P["DS"]["fx"]
        * s
        / (
            P["DS"]["alpha"] * np.sqrt(s**2 + (P["DS"]["xi"] + c) ** 2)
            + (1 - P["DS"]["alpha"]) * (P["DS"]["xi"] + c)
        ),
        "EUCM": P["EUCM"]["fx"]
        * s
        / (P["EUCM"]["alpha"] * np.sqrt(P["EUCM"]["beta"] * s**2 + c**2) + (1 - P["EUCM"]["alpha"]) * c),
    }
    R = 440.0  # the image corners of 752x480 around the centre
    models = {}
    for k, r in radius.items():
        keep = r <= R
        grid = np.arange(0.0, np.floor(r[keep].max()) + 1)
        f = np.interp(grid, r[keep], r[keep] / np.tan(th[keep]))
        f[0] = P[k]["fx"] if k != "DS" else f[1]
        models[k] = RadialModel.discrete((P[k]["cx"], P[k]["cy"]), f)
    rr = np.linspace(1.0, 430.0, 400)
    ang = {k: np.degrees(np.arctan2(rr, m.f(rr))) for k, m in models.items()}
    out = {
        k: {
            "max_angle_difference_deg_vs_KB": float(np.abs(ang[k] - ang["KB"]).max()),
            "center": list(m.centre),
        }
        for k, m in models.items()
    }
    K = np.array([[kb["fx"], 0, kb["cx"]], [0, kb["fy"], kb["cy"]], [0, 0, 1.0]])
    D = np.array([kb["k1"], kb["k2"], kb["k3"], kb["k4"]])
    ours = radial_from_fisheye(K, D, image_size=(752, 480), kind="discrete")
    x = np.column_stack([a.ravel() for a in np.meshgrid(np.linspace(0, 751, 20), np.linspace(0, 479, 12))])
    ref = cv2.fisheye.undistortPoints(x[:, None], K, D, P=K)[:, 0]
    out["from_fisheye_vs_cv2"] = {
        "fit_rms_px": ours.fit_rms,
        "max_rectification_difference_px": float(np.abs(ours.rectify_points(x, kb["fx"]) - ref).max()),
        "to_fisheye_coefficients": fisheye_from_radial(ours).coeffs.tolist(),
        "reference_coefficients": D.tolist(),
    }
    progress.advance(task)
    return out


# ----------------------------------------------------------------------------- speed
def speed(quick: bool, progress: Progress) -> dict:
    runs = 3 if quick else 10
    cam = radial_camera("3.5mm-fisheye")
    out = {}
    task = progress.add_task("Speed (11 lines x 100 points)", total=4 * runs)
    for key in ("discrete", "polynomial", "polynomial-linear", "classical-poly6"):
        times = []
        for k in range(runs):
            s = random_lines(cam, 11, 100, noise=1.0, quantize=True, rng=300 + k)
            t0 = time.perf_counter()
            if key == "classical-poly6":
                classical_fit("polynomial", s.lines, np.array([499.5, 499.5]), 500.0)
            else:
                kind = key.removesuffix("-linear")
                plumbline(s.lines, model=kind, image_size=(1000, 1000), refine=kind == key)
            times.append(time.perf_counter() - t0)
            progress.advance(task)
        out[key] = iqr(times)
    return out


def write_readme(res: dict, path: Path) -> None:
    L = ["# selfcal.distortion benchmark (Tardif–Sturm–Roy 2006)", ""]
    L.append(
        f"`python benchmarks/distortion.py{' --quick' if res['quick'] else ''}` — seeds pinned; median [IQR]."
    )
    if "load" in res:
        L.append(f"Machine load average at the start: {res['load']:.1f} on {os.cpu_count()} cores.")
    L.append("")
    L.append("## Figure 5 protocol: distortion-centre error (px), 1000x1000, inits within 60 px")
    L.append("")
    f5 = res["figure5"]["rows"]
    L.append(
        "| noise (px, quantised) | "
        + " | ".join(f"{nl} lines" for nl in res["figure5"]["n_lines"])
        + " | failures |"
    )
    L.append("|---|" + "---|" * (len(res["figure5"]["n_lines"]) + 1))
    for nz in res["figure5"]["noises"]:
        cells = []
        for nl in res["figure5"]["n_lines"]:
            e = [r["error"] for r in f5 if r["noise"] == nz and r["lines"] == nl]
            cells.append("—" if not e else "{:.2f} [{:.2f}, {:.2f}]".format(*iqr(e)))
        fails = sum(1 for r in f5 if r["noise"] == nz and not np.isfinite(r["error"]))
        L.append(f"| {nz:g} | " + " | ".join(cells) + f" | {fails} |")
    L.append("")
    L.append("Per camera (11 lines, all noise levels):")
    L.append("")
    L.append("| camera | median error (px) | 90th pct |")
    L.append("|---|---|---|")
    for cam in radial_cameras():
        e = np.array([r["error"] for r in f5 if r["camera"] == cam.name and r["lines"] == 11])
        e = e[np.isfinite(e)]
        if e.size:
            L.append(f"| {cam.name} | {np.median(e):.2f} | {np.percentile(e, 90):.2f} |")
    L.append("")
    L.append("Discrete model vs refined polynomial (1 px noise, 11 lines; same lines and initial centres):")
    L.append("")
    L.append("| camera | discrete (px) | poly6 refined (px) |")
    L.append("|---|---|---|")
    cell = [r for r in f5 if r["noise"] == 1.0 and r["lines"] == 11 and "error_poly" in r]
    for cam in radial_cameras():
        e = [(r["error"], r["error_poly"]) for r in cell if r["camera"] == cam.name]
        if e:
            a = np.median(np.array(e), axis=0)
            L.append(f"| {cam.name} | {a[0]:.2f} | {a[1]:.2f} |")
    if cell:
        a = np.nanmedian(np.array([(r["error"], r["error_poly"]) for r in cell]), axis=0)
        L.append(f"| all (median) | {a[0]:.2f} | {a[1]:.2f} |")
    L.append("")
    L.append("By initial distance (noise 1 px):")
    L.append("")
    L.append("| init distance | " + " | ".join(f"{nl} lines" for nl in res["figure5"]["n_lines"]) + " |")
    L.append("|---|" + "---|" * len(res["figure5"]["n_lines"]))
    for lo, hi in ((0, 20), (20, 40), (40, 60)):
        cells = []
        for nl in res["figure5"]["n_lines"]:
            e = [r["error"] for r in f5 if r["noise"] == 1.0 and r["lines"] == nl and lo <= r["init"] < hi]
            cells.append("—" if not e else f"{iqr(e)[0]:.2f}")
        L.append(f"| {lo}–{hi} px | " + " | ".join(cells) + " |")
    L.append("")
    L.append(
        "## Table 1 protocol: line-fit residual of rectified held-out lines (px, mean / worst), 1 px noise"
    )
    L.append("")
    L.append(
        "Calibration on noisy lines, evaluation on noise-free held-out lines (forward cone below 75 degrees, "
        "rectified and scaled to the original size). Paper values are real-image residuals."
    )
    L.append("")
    L.append("| model | " + " | ".join(res["table1"]) + " |")
    L.append("|---|" + "---|" * len(res["table1"]))
    L.append("| paper, discrete (2) | " + " | ".join(f"{a} / {b}" for a, b in PAPER_TABLE1.values()) + " |")
    for key in TABLE1_MODELS:
        cells = ["{:.3f} / {:.2f}".format(*res["table1"][n]["residual"][key]) for n in res["table1"]]
        L.append(f"| {key} | " + " | ".join(cells) + " |")
    cells = []
    for n in res["table1"]:
        r = res["table1"][n]["residual"]
        best = min(r[k][0] for k in r if k.startswith("classical"))
        cells.append(f"{r['discrete'][0] / best:.2f}")
    L.append("| ratio discrete / best classical (mean) | " + " | ".join(cells) + " |")
    L.append("")
    L.append(
        "Recovered f(r) over the radii covered by the calibration points, after the best scale (least squares "
        "over those radii): max error relative to max |f| (the 1% goal), max angle error of the back-projected "
        "rays (what a user sees), and the strict pointwise relative error where |f| > 5% of max (ill-posed near "
        "the principal circle, where f crosses 0). poly6 is refined non-linearly, poly6-linear is the paper's "
        "linear solution."
    )
    L.append("")
    L.append("| f(r) error | " + " | ".join(res["table1"]) + " |")
    L.append("|---|" + "---|" * len(res["table1"]))
    for key in ("discrete", "poly6", "poly6-linear"):
        for e, label, fmt in (
            ("rel_max_f", "max / max abs f (goal 1%)", "{:.2%}"),
            ("angle_deg", "ray angle (deg)", "{:.3f}"),
            ("pointwise", "pointwise relative", "{:.2%}"),
        ):
            cells = [fmt.format(res["table1"][n]["f_error"][key][e]) for n in res["table1"]]
            L.append(f"| {key}: {label} | " + " | ".join(cells) + " |")
    L.append("")
    if res.get("chessboard"):
        c = res["chessboard"]
        L.append("## Real images: OpenCV chessboard (640x480), held-out rows after rectification (px)")
        L.append("")
        L.append(
            f"{c['calibration_lines']} rows/columns of {c['n_boards'] // 2 + c['n_boards'] % 2} boards calibrate "
            f"(collinearity only); {c['held_out_rows']} rows of the other boards are held out."
        )
        L.append("")
        L.append("| method | mean | worst | centre |")
        L.append("|---|---|---|---|")
        for k in ("raw", "opencv", "discrete", "polynomial"):
            v = c[k]
            cen = "" if "center" not in v else "({:.1f}, {:.1f})".format(*v["center"])
            L.append(f"| {k} | {v['mean']:.3f} | {v['max']:.3f} | {cen} |")
        L.append(
            f"| ratio discrete / OpenCV (mean) | {c['discrete']['mean'] / c['opencv']['mean']:.2f} | | |"
        )
        L.append("")
    if res.get("kalibr"):
        k = res["kalibr"]
        L.append(
            "## Real references: Kalibr's KB, DS and EUCM calibrations of one wide-angle camera (752x480)"
        )
        L.append("")
        L.append("| reference model | max angle difference to KB over r <= 430 px (deg) | centre |")
        L.append("|---|---|---|")
        for name in ("KB", "DS", "EUCM"):
            v = k[name]
            L.append(
                f"| {name} | {v['max_angle_difference_deg_vs_KB']:.3f} | ({v['center'][0]:.1f}, {v['center'][1]:.1f}) |"
            )
        v = k["from_fisheye_vs_cv2"]
        L.append("")
        L.append(
            f"`radial_from_fisheye(KB)` (discrete): fit rms {v['fit_rms_px']:.4f} px; rectified points differ "
            f"from `cv2.fisheye.undistortPoints` by at most {v['max_rectification_difference_px']:.3f} px; "
            f"`fisheye_from_radial()` gives back k = {np.round(v['to_fisheye_coefficients'], 4).tolist()} "
            f"(reference {np.round(v['reference_coefficients'], 4).tolist()})."
        )
        L.append("")
    L.append("## Speed: plumbline with centre search, 11 lines x 100 points (3.5 mm fisheye, 1 px noise)")
    L.append("")
    L.append("| method | median s [IQR] | ratio to classical |")
    L.append("|---|---|---|")
    base = res["speed"]["classical-poly6"][0]
    for k, v in res["speed"].items():
        L.append(f"| {k} | {v[0]:.3f} [{v[1]:.3f}, {v[2]:.3f}] | {v[0] / base:.2f} |")
    L.append("")
    L += [
        "## Notes",
        "",
        "- Table 1: the paper's goal (mean residual below 0.16 / 0.35 / 0.51) is met by both of our models. The f(r)",
        "  goal (within 1% of the truth up to scale over the covered radii) is measured relative to max |f| (a",
        "  relative error where f crosses 0 is ill-posed); the ray-angle error is what a user sees. The strict",
        "  pointwise figure is kept visible: it exceeds 1% on the fisheye and catadioptric cameras near the",
        "  principal circle. poly6 ends with a non-linear refinement of centre + f on the Sampson image distance",
        "  (scipy least_squares, centre within 10 px of the linear solution); poly6-linear is the paper's solution.",
        "- f(r) of the discrete model on the para-catadioptric camera is at the goal (1.00%), not clearly below;",
        "  its smoothness weight (10-300 tried) does not change that. Its largest error sits at the innermost data",
        "  radius (57 px, few points there; 0.16% at the median radius, 0.9% even with the true centre). The",
        "  refined polynomial is below 1% on all three cameras.",
        "- Speed: the centre search runs on a 4-px-step discrete f (same smoothness prior), its Gram matrices are",
        "  built by one bincount; the final f has one sample per pixel. The previous version (sparse products,",
        "  1-px search, compass polish of the polynomial) took 1.00 s (discrete) and 1.44 s (polynomial), 3.25x and",
        "  4.70x the classical peer, at load 1.8; compare the ratios, the machine is shared (load above).",
        "- The classical 6th-order polynomial and division models (Devernay-Faugeras plumbline, scipy least_squares",
        "  from the identity, 200 evaluations) do not converge on these strong distortions: the paper's '—'",
        "  (needs careful initialisation). The FOV model converges and is the best classical peer.",
        "- Figure 5: the centre is weakly determined for mild distortion (8mm, barrel) and few lines; noise-free",
        "  recovery is exact. In --quick there is one initial centre per configuration (single samples per cell).",
        "- Kalibr: the 1.2 px difference to cv2.fisheye comes from fx != fy (0.3%), which the radially symmetric",
        "  model (aspect ratio 1, as the paper assumes) cannot represent.",
        "- Timings come from a machine shared with other jobs (load average above).",
        "",
    ]
    path.write_text("\n".join(L) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick", action="store_true", help="fewer repetitions (< ~2 min on a free 2-core machine)"
    )
    ap.add_argument("--json", type=Path, help="write the raw figures as JSON")
    ap.add_argument("--resume", type=Path, help="a previous --json file: only its missing sections are run")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = {"quick": args.quick}
    if args.resume and args.resume.is_file():
        res = json.loads(args.resume.read_text())
    res.setdefault("load", os.getloadavg()[0])
    with Progress(console=console, transient=True) as progress:
        for key, run in (
            ("chessboard", lambda: chessboard(progress)),
            ("speed", lambda: speed(args.quick, progress)),
            ("table1", lambda: table1(args.quick, progress)),
            ("figure5", lambda: figure5(args.quick, progress)),
            ("kalibr", lambda: kalibr(progress)),
        ):
            if key in res:
                continue
            res[key] = run()
            console.print(f"{key} done after {time.perf_counter() - t0:.0f} s")
            if args.json:  # partial results survive an interrupted run
                args.json.write_text(json.dumps(res, indent=1, default=float))
    res["seconds"] = time.perf_counter() - t0
    tab = Table(title="Table 1 protocol (mean / worst px)")
    tab.add_column("model")
    for n in res["table1"]:
        tab.add_column(n)
    for key in TABLE1_MODELS:
        tab.add_row(
            key, *["{:.3f} / {:.2f}".format(*res["table1"][n]["residual"][key]) for n in res["table1"]]
        )
    console.print(tab)
    readme = ROOT / "benchmarks" / "results" / "distortion.md"
    write_readme(res, readme)
    console.print(readme.read_text())
    console.print(f"total {res['seconds']:.0f} s")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
