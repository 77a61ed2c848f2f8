"""Benchmark of the moving camera through real lenses: the bundle adjustment's lens ladder (issue 11).

Two sections.

**Library protocol** (default; fast enough for 30 seeds per case). Simulated observations of a moving camera
(8 views, 800x600, fx = fy, principal point off-centre) through the true lens, 0.5 px Gaussian noise. Each view
back-projects uniformly drawn pixels of its own image (corners included) to points 4-9 m along their rays, so
every view sees points up to its corners; every point is projected into all views through the lens and kept when
at least 3 views see it (about 190 points, 1350 observations). Then ``selfcal.motion.calibrate_global(obs,
image_size, lens="auto", square_pixels="auto", covariance="cluster", rng=seed)`` from its own start (Kruppa, eq. 23,
then the bundle adjustment): no perturbed-truth start. Cases: no lens; OpenCV polynomials k1 = -0.3 .. +0.1 with
a realistic k2 (f = 640, the image corner at 38 degrees); the webcam's k1, k2, k3 (OpenCV's calibration of the
chessboard camera in ../shared/data); Kannala-Brandt lenses of 90 and 120 degrees diagonal field of view
(OpenCV's fisheye model, the bundle adjustment's fisheye branch, k1 0.02, k2 -0.01, k3 0.002; for a wide lens
the field error below is dominated by the focal's: at 120 degrees a corner's displacement is ~320 px, so
0.1 % of focal is 0.3 px). Per run: the focal error %, the distortion-field
error (max over a 41x31 grid over the image of ``|delta_est(x) - delta_true(x)|``, with ``x`` the ray the true
camera images at the grid pixel and ``delta = distorted pixel - pinhole pixel`` of that ray, each camera with its
own intrinsics), the projection error (max over the grid of ``|selfcal's pixel of x - grid pixel|``: focal,
principal point and lens together), whether the stated 95 % interval of fx covers the truth, the lens and
pixel-shape chosen, the refusal's ``Reason`` code, seconds per run.

**Pipeline** (``--pipeline``): rendered images (``selfcal.simulate.moving_sequence``, 8 views, 800x600, f =
640) through no lens, a mild one (k1 -0.08, k2 0.02) and the webcam's, ``selfcal.calibrate`` on the images and,
beside it, COLMAP (pycolmap, SIMPLE_RADIAL, when installed) on the same images; slow (about 30-60 s per run, plus
COLMAP's).

    python benchmarks/lenses.py [--quick] [--budget SECONDS] [--jobs N] [--json PATH]
    python benchmarks/lenses.py --pipeline [--quick] [--json PATH] [--no-colmap]

Each section rewrites its own part of ``benchmarks/results/lenses.md`` (and of the ``--json`` file).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import re
import sys
import time
from pathlib import Path

import numpy as np

import selfcal
from selfcal import Intrinsics
from selfcal.errors import DegenerateError
from selfcal.lens import distort
from selfcal.motion import calibrate_global
from selfcal.simulate import FisheyeLens, PolynomialLens, moving_sequence, random_rotation

sys.path.insert(0, str(Path(__file__).parent))

RESULTS = Path(__file__).parent / "results" / "lenses.md"
TITLE = "benchmarks/lenses.py: the moving camera through real lenses (issue 11)"

# ------------------------------------------------------------------------------------------ library protocol
SIZE = (800, 600)
NOISE = 0.5
N_VIEWS = 8
POINTS_PER_VIEW = 25


PP = (403.0, 296.0)
#: farthest image corner from the principal point, pixels
CORNER = float(max(np.hypot(u - PP[0], v - PP[1]) for u in (0, SIZE[0] - 1) for v in (0, SIZE[1] - 1)))


def _kb(fov_deg: float) -> tuple[FisheyeLens, float]:
    """A Kannala-Brandt lens (coefficients of a typical OpenCV fisheye calibration) and the focal that puts the
    farthest image corner at ``fov_deg / 2`` from the axis (the lens itself sees 2 degrees beyond)."""
    lens = FisheyeLens(0.02, -0.01, 0.002, 0.0, fov_deg=fov_deg + 4.0)
    return lens, CORNER / float(lens.radius(np.deg2rad(fov_deg / 2)))


_KB90, _F90 = _kb(90.0)
_KB120, _F120 = _kb(120.0)
#: case -> (true lens or None, true focal fx = fy)
CASES = {
    "none": (None, 640.0),
    "k1 -0.3, k2 0.1": (PolynomialLens(-0.3, 0.1), 640.0),
    "k1 -0.2, k2 0.05": (PolynomialLens(-0.2, 0.05), 640.0),
    "k1 -0.1, k2 0.01": (PolynomialLens(-0.1, 0.01), 640.0),
    "k1 +0.1, k2 -0.01": (PolynomialLens(0.1, -0.01), 640.0),
    "webcam k1 -0.266, k2 -0.039, k3 0.238": (PolynomialLens(-0.266, -0.039, 0.238), 640.0),
    "Kannala-Brandt 90 deg": (_KB90, _F90),
    "Kannala-Brandt 120 deg": (_KB120, _F120),
}
QUICK_CASES = ("none", "k1 -0.2, k2 0.05", "webcam k1 -0.266, k2 -0.039, k3 0.238", "Kannala-Brandt 120 deg")
LIBRARY_SEEDS = tuple(range(30))
QUICK_LIBRARY_SEEDS = tuple(range(5))
#: the issue's targets
GOAL_FOCAL_PCT = 0.3
GOAL_FIELD_PX = 0.3
GOAL_COVERAGE = (0.90, 0.99)
GOAL_NONE_PINHOLE = 0.95


def true_K(case: str) -> Intrinsics:
    f = CASES[case][1]
    return Intrinsics(f, f, *PP)


def _rays(K: Intrinsics, lens, pix) -> np.ndarray:
    """Pinhole normalised coordinates ``(M, 2)`` of the rays the true camera images at ``pix``."""
    m = np.column_stack([(pix[:, 0] - K.cx) / K.fx, (pix[:, 1] - K.cy) / K.fy])
    if lens is None:
        return m
    r = np.hypot(m[:, 0], m[:, 1])
    theta, _ = lens.angle(r)
    return m * np.divide(np.tan(theta), r, out=np.ones_like(r), where=r > 0)[:, None]


def _project(K: Intrinsics, lens, R, t, X) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of world points through the true lens and which of them land in the image."""
    Xc = X @ R.T + t
    rho = np.hypot(Xc[:, 0], Xc[:, 1])
    theta = np.arctan2(rho, Xc[:, 2])
    limit = np.deg2rad(80.0) if lens is None else lens.max_angle
    ok = theta < limit
    r = np.tan(np.minimum(theta, limit)) if lens is None else lens.radius(np.minimum(theta, limit))
    m = Xc[:, :2] * np.divide(r, rho, out=np.zeros_like(r), where=rho > 0)[:, None]
    pix = np.column_stack([K.fx * m[:, 0] + K.cx, K.fy * m[:, 1] + K.cy])
    ok &= (pix[:, 0] >= 0) & (pix[:, 0] <= SIZE[0] - 1) & (pix[:, 1] >= 0) & (pix[:, 1] <= SIZE[1] - 1)
    return pix, ok


def moving_poses(rng, n_views: int = N_VIEWS) -> list:
    """The protocol's moving camera (also ``fisheye.py``'s): ``(R, t)`` of ``n_views`` views, the first at the
    origin, the others 1-2.5 m from it, each looking near a target 6 m ahead and rolled within 15 degrees."""
    target = np.array([0.0, 0.0, 6.0])
    poses = [(np.eye(3), np.zeros(3))]
    for _ in range(1, n_views):
        d = rng.normal(size=3)
        d[2] *= 0.3
        C = rng.uniform(1.0, 2.5) * d / np.linalg.norm(d)
        z = target + rng.normal(scale=0.5, size=3) - C
        z /= np.linalg.norm(z)
        x = np.cross([0.0, 1.0, 0.0], z)
        x /= np.linalg.norm(x)
        R = random_rotation(rng, rng.uniform(-15.0, 15.0), axis=[0.0, 0.0, 1.0]) @ np.vstack(
            [x, np.cross(z, x), z]
        )
        poses.append((R, -R @ C))
    return poses


def observations(case: str, seed: int) -> np.ndarray:
    """``(V, N, 2)`` noisy pixels (NaN where unseen) of the library protocol (module docstring)."""
    lens, _ = CASES[case]
    K = true_K(case)
    rng = np.random.default_rng(seed)
    poses = moving_poses(rng)
    X = []
    for R, t in poses:
        pix = rng.uniform([0.0, 0.0], [SIZE[0] - 1, SIZE[1] - 1], size=(POINTS_PER_VIEW, 2))
        Xc = np.column_stack([_rays(K, lens, pix), np.ones(POINTS_PER_VIEW)]) * rng.uniform(
            4.0, 9.0, (POINTS_PER_VIEW, 1)
        )
        X.append((Xc - t) @ R)
    X = np.vstack(X)
    obs = np.full((N_VIEWS, len(X), 2), np.nan)
    for v, (R, t) in enumerate(poses):
        pix, ok = _project(K, lens, R, t, X)
        obs[v, ok] = pix[ok]
    obs = obs[:, np.isfinite(obs[..., 0]).sum(axis=0) >= 3]
    return obs + rng.normal(scale=NOISE, size=obs.shape)


def field_errors(case: str, K: Intrinsics, k) -> tuple[float, float]:
    """``(distortion-field error, projection error)``, max over a 41x31 grid over the image, pixels (module
    docstring); ``K``, ``k`` are selfcal's intrinsics and lens (a ``selfcal.lens.LensModel``, either branch)."""
    lens, _ = CASES[case]
    Kt = true_K(case)
    u, v = np.meshgrid(np.linspace(0, SIZE[0] - 1, 41), np.linspace(0, SIZE[1] - 1, 31))
    pix = np.column_stack([u.ravel(), v.ravel()])
    x = _rays(Kt, lens, pix)
    delta_true = pix - (x @ Kt.K[:2, :2].T + Kt.K[:2, 2])
    xd = distort(x, k)
    Kl = K.K[:2, :2]
    delta_est = (xd - x) @ Kl.T
    proj = xd @ Kl.T + K.K[:2, 2]
    return (
        float(np.max(np.linalg.norm(delta_est - delta_true, axis=1))),
        float(np.max(np.linalg.norm(proj - pix, axis=1))),
    )


def run_library(case: str, seed: int) -> dict:
    obs = observations(case, seed)
    K = true_K(case)
    row = {"case": case, "seed": seed, "observations": int(np.isfinite(obs[..., 0]).sum())}
    t0 = time.perf_counter()
    try:
        r = calibrate_global(
            obs, image_size=SIZE, lens="auto", square_pixels="auto", covariance="cluster", rng=seed
        )
    except DegenerateError as exc:
        row.update(ok=False, code=exc.code.name, reason=str(exc), seconds=time.perf_counter() - t0)
        return row
    seconds = time.perf_counter() - t0
    fx, sd = r.intrinsics.fx, r.stddev.get("fx", np.nan)
    field, proj = field_errors(case, r.intrinsics, r.lens)
    row.update(
        ok=True,
        focal_pct=100 * (fx / K.fx - 1),
        sigma_pct=100 * sd / K.fx,
        covered=bool(abs(fx - K.fx) <= 1.96 * sd),
        pp_px=float(np.hypot(r.intrinsics.cx - K.cx, r.intrinsics.cy - K.cy)),
        field_px=field,
        projection_px=proj,
        lens=r.lens.model,
        k=list(r.lens.params),
        square=bool(r.square_pixels),
        init=r.init_method,
        seconds=seconds,
    )
    return row


def _median_spread(v, digits=2, sign=""):
    v = np.asarray([x for x in v if x is not None and np.isfinite(x)], dtype=float)
    if not v.size:
        return "—"
    q1, q3 = np.percentile(v, [25, 75])
    return f"{np.median(v):{sign}.{digits}f} [{q1:{sign}.{digits}f}, {q3:{sign}.{digits}f}]"


def library_summary(rows, case) -> dict:
    mine = [r for r in rows if r["case"] == case]
    ok = [r for r in mine if r["ok"]]
    codes = {}
    for r in mine:
        if not r["ok"]:
            codes[r["code"]] = codes.get(r["code"], 0) + 1
    models = {}
    for r in ok:
        models[r["lens"]] = models.get(r["lens"], 0) + 1
    abs_focal = [abs(r["focal_pct"]) for r in ok]
    field = [r["field_px"] for r in ok]
    return {
        "case": case,
        "n": len(mine),
        "refused": codes,
        "abs_focal_pct": float(np.median(abs_focal)) if ok else np.nan,
        "focal": _median_spread([r["focal_pct"] for r in ok], 2, "+"),
        "field_px": float(np.median(field)) if ok else np.nan,
        "field": _median_spread(field),
        "projection": _median_spread([r["projection_px"] for r in ok]),
        "coverage": float(np.mean([r["covered"] for r in ok])) if ok else np.nan,
        "rms_z": float(np.sqrt(np.mean([(r["focal_pct"] / r["sigma_pct"]) ** 2 for r in ok])))
        if ok
        else np.nan,
        "models": models,
        "square": float(np.mean([r["square"] for r in ok])) if ok else np.nan,
        "seconds": float(np.median([r["seconds"] for r in mine])),
    }


def _met(s) -> str:
    if not s["n"] or np.isnan(s["abs_focal_pct"]):
        return "no (all refused)"
    ok_focal = s["abs_focal_pct"] <= GOAL_FOCAL_PCT
    ok_field = s["field_px"] <= GOAL_FIELD_PX
    ok_cov = GOAL_COVERAGE[0] <= s["coverage"] <= GOAL_COVERAGE[1]
    n_ok = sum(s["models"].values())
    parts = [("focal", ok_focal), ("field", ok_field), ("coverage", ok_cov)]
    if s["case"] == "none":
        parts.append(("'none' chosen", s["models"].get("PINHOLE", 0) / n_ok >= GOAL_NONE_PINHOLE))
    if s["refused"]:
        parts.append(("no refusal", False))
    missed = [name for name, good in parts if not good]
    return "yes" if not missed else "no: " + ", ".join(missed)


def library_markdown(rows, seeds, quick, wall) -> str:
    cases = list(dict.fromkeys(r["case"] for r in rows))
    n_seeds = len(seeds)
    head = (
        f"## Library protocol ({n_seeds} seeds per case{', --quick' if quick else ''}: "
        f"seeds {seeds[0]}..{seeds[-1]}; {wall / 60:.1f} min wall)\n\n"
        f"Simulated observations, {N_VIEWS} views, {SIZE[0]}x{SIZE[1]}, {NOISE} px noise, points up to the "
        "corners; `calibrate_global(lens='auto', square_pixels='auto', covariance='cluster')` from its own (Kruppa) "
        "start. Median [q1, q3] over the seeds that were not refused. Goals (issue 11): median |focal error| "
        f"<= {GOAL_FOCAL_PCT} %, distortion field <= {GOAL_FIELD_PX} px (median over the seeds of the max over "
        f"the image), 95 % interval of fx covering the truth in {100 * GOAL_COVERAGE[0]:.0f}-"
        f"{100 * GOAL_COVERAGE[1]:.0f} % of the seeds, no distortion -> PINHOLE in >= "
        f"{100 * GOAL_NONE_PINHOLE:.0f} %. rms z: root mean square of focal error / stated sd (1 = honest; "
        f"with {n_seeds} seeds a coverage of 100 % is not distinguishable from 95 %). Projection: max over the image of "
        "|selfcal's pixel of the true ray - the pixel| (focal, principal point and lens together).\n\n"
        "| case | focal error % | distortion field, max px | projection, max px | 95 % coverage (fx) | rms z | "
        "lens chosen | fx = fy chosen | refused | s / run | goal | met? |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for case in cases:
        s = library_summary(rows, case)
        n_ok = sum(s["models"].values())
        models = ", ".join(f"{m} {c}/{n_ok}" for m, c in sorted(s["models"].items())) or "—"
        refused = ", ".join(f"{c} {n}" for c, n in sorted(s["refused"].items())) or "0"
        goal = f"median abs focal <= {GOAL_FOCAL_PCT} %, field <= {GOAL_FIELD_PX} px, coverage 90-99 %" + (
            ", PINHOLE >= 95 %" if case == "none" else ""
        )
        lines.append(
            f"| {case} | {s['focal']} | {s['field']} | {s['projection']} | "
            f"{100 * s['coverage']:.0f} % | {s['rms_z']:.2f} | {models} | {100 * s['square']:.0f} % | {refused} | "
            f"{s['seconds']:.1f} | {goal} | {_met(s)} |"
        )
    return head + "\n".join(lines) + "\n"


def _task(job):
    return run_library(*job)


def library(a) -> tuple[str, list]:
    seeds = QUICK_LIBRARY_SEEDS if a.quick else LIBRARY_SEEDS
    cases = a.cases or (QUICK_CASES if a.quick else tuple(CASES))
    jobs = [(case, seed) for seed in seeds for case in cases]  # seed-major: a budget cut keeps whole seeds
    rows = []
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(a.jobs) as pool:
        for row in pool.imap(_task, jobs):
            rows.append(row)
            print(
                json.dumps({k: v for k, v in row.items() if k not in ("reason", "k")}, default=float),
                flush=True,
            )
            if a.budget and time.perf_counter() - t0 > a.budget:
                print(f"budget of {a.budget:.0f} s reached", flush=True)
                pool.terminate()
                break
    done = [s for s in seeds if sum(r["seed"] == s for r in rows) == len(cases)]
    rows = [r for r in rows if r["seed"] in done]
    meta = {"seeds": done, "quick": a.quick, "jobs": a.jobs, "wall_s": time.perf_counter() - t0}
    return library_markdown(rows, done, a.quick, meta["wall_s"]), rows, meta


# ------------------------------------------------------------------------------------------------ pipeline
PIPELINE_LENSES = {
    "none": None,
    "mild": PolynomialLens(-0.08, 0.02, 0.0),
    "webcam": PolynomialLens(-0.266, -0.039, 0.238),
}
K_RENDER = Intrinsics(640.0, 640.0, 403.0, 296.0)
PIPELINE_SEEDS = (0, 1)
QUICK_PIPELINE_SEEDS = (0,)


def sequence(lens: str, seed: int):
    return moving_sequence(seed, n_views=8, K=K_RENDER, image_size=SIZE, distortion=PIPELINE_LENSES[lens])


def run_selfcal(seq) -> dict:
    t0 = time.perf_counter()
    try:
        r = selfcal.calibrate(list(seq.images), progress=False)
    except selfcal.SelfCalError as exc:
        code = getattr(getattr(exc, "code", None), "name", None)
        return {"ok": False, "code": code, "reason": str(exc), "s_per_image": (time.perf_counter() - t0) / 8}
    f, sd = r.intrinsics.fx, r.stddev.get("fx", np.nan)
    return {
        "ok": True,
        "focal_pct": 100 * (f / K_RENDER.fx - 1),
        "sigma_pct": 100 * sd / K_RENDER.fx,
        "z": (f - K_RENDER.fx) / sd,
        "pp_px": float(np.hypot(r.intrinsics.cx - K_RENDER.cx, r.intrinsics.cy - K_RENDER.cy)),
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


def _summary(rows, key):
    v = np.array([r[key] for r in rows if r.get("ok") and r.get(key) is not None], dtype=float)
    if not v.size:
        return "—"
    return f"{np.median(v):+.2f} ({v.min():+.2f}..{v.max():+.2f})"


def pipeline(a) -> tuple[str, list]:
    seeds = QUICK_PIPELINE_SEEDS if a.quick else PIPELINE_SEEDS
    lenses = a.lenses or list(PIPELINE_LENSES)
    runs = []
    for lens in lenses:
        for seed in seeds:
            seq = sequence(lens, seed)
            row = {"lens": lens, "seed": seed, "selfcal": run_selfcal(seq)}
            if not a.no_colmap:
                row["colmap"] = run_colmap(seq)
            runs.append(row)
            print(json.dumps(row, default=float), flush=True)
    lines = [
        f"## Pipeline, rendered images (seeds {', '.join(map(str, seeds))}; shared 2-core machine under load, "
        "so s/image is wall time and noisy)\n",
        "| lens | selfcal focal % | stated sigma % | z | lens chosen | s/image | COLMAP abs focal % | COLMAP s/image |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for lens in lenses:
        ours = [r["selfcal"] for r in runs if r["lens"] == lens]
        theirs = [r.get("colmap", {}) for r in runs if r["lens"] == lens]
        chosen = ", ".join(sorted({str(r.get("lens")) for r in ours if r.get("ok")}))
        refused = [r.get("code") or "refused" for r in ours if not r.get("ok")]
        chosen = ", ".join(filter(None, [chosen, *(f"refused ({c})" for c in refused)]))
        lines.append(
            f"| {lens} | {_summary(ours, 'focal_pct')} | {_summary(ours, 'sigma_pct')} | {_summary(ours, 'z')} | "
            f"{chosen} | {_summary(ours, 's_per_image')} | {_summary(theirs, 'focal_pct')} | "
            f"{_summary(theirs, 's_per_image')} |"
        )
    return "\n".join(lines) + "\n", runs, {"seeds": list(seeds), "quick": a.quick}


# ------------------------------------------------------------------------------------------------- output
_SECTIONS = {"library": "## Library protocol", "pipeline": "## Pipeline"}


def write_section(path: Path, title: str, sections: dict, name: str, md: str) -> None:
    """Replace section ``name`` (heading ``sections[name]``) of the results file ``path``, keeping the others
    (also ``fisheye.py``'s)."""
    old = path.read_text().split("\n\nPer-run records:")[0] if path.exists() else ""  # without the footer
    parts = {
        k: m.group(0).rstrip("\n")
        for k, h in sections.items()
        # a heading, then its run's parenthesis or the line's end ("## Rotating camera" is not the start of
        # "## Rotating camera through the pipeline"), to the next heading
        if (m := re.search(rf"{re.escape(h)}(?=[,\n]| \().*?(?=\n## |\Z)", old, re.S))
    }
    parts[name] = md.rstrip("\n")
    body = "\n\n".join(parts[k] for k in sections if k in parts)
    path.write_text(
        f"# {title}\n\n" + body + f"\n\nPer-run records: {path.with_suffix('.json').name} (`--json`).\n"
    )


def write_json(path: Path, name: str, rows: list, meta: dict) -> None:
    """Replace ``name`` and ``name_meta`` of the JSON records ``path``, keeping the other sections."""
    try:
        data = json.loads(path.read_text()) if path.exists() else {}
    except json.JSONDecodeError:
        data = {}
    if not isinstance(data, dict):
        data = {}
    data[name] = rows
    data[f"{name}_meta"] = meta
    path.write_text(json.dumps(data, indent=1, default=float))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pipeline", action="store_true", help="the rendered-image pipeline section (slow)")
    ap.add_argument("--quick", action="store_true", help="library: 5 seeds, 4 cases; pipeline: one seed")
    ap.add_argument("--budget", type=float, default=0.0, help="library: stop starting seeds after this (s)")
    ap.add_argument("--jobs", type=int, default=1, help="library: worker processes")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--no-colmap", action="store_true")
    ap.add_argument("--render", action="store_true", help="library: only re-render the table from --json")
    ap.add_argument("--cases", nargs="*", choices=list(CASES), help="library cases")
    ap.add_argument("--lenses", nargs="*", choices=list(PIPELINE_LENSES), help="pipeline lenses")
    a = ap.parse_args(argv)
    name = "pipeline" if a.pipeline else "library"
    if a.render:  # the library table again from the --json file of a run
        data = json.loads(a.json.read_text())
        meta = data["library_meta"]
        md = library_markdown(data["library"], meta["seeds"], meta["quick"], meta["wall_s"])
    else:
        md, rows, meta = pipeline(a) if a.pipeline else library(a)
        if a.json:
            write_json(a.json, name, rows, meta)
    print("\n" + md)
    write_section(RESULTS, TITLE, _SECTIONS, name, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
