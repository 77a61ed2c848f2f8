"""Benchmark of wide-angle and fisheye lenses from a moving and a rotating camera (issue 12, "Must show", row 1).

**Moving camera** (library protocol, as ``benchmarks/lenses.py``): simulated observations of a moving camera
(8 views, 800x600, fx = fy, principal point (403, 296), off-centre) through the true lens, 0.5 px Gaussian
noise, then ``selfcal.motion.calibrate_global(obs, image_size, lens="auto", square_pixels="auto",
covariance="cluster", rng=seed)`` from its own (Kruppa) start: no perturbed-truth start.

True lenses (``selfcal.simulate.CallableLens``, each scaled to unit slope at the axis, so ``f(0)`` is the focal
in pixels): equidistant ``r = theta``, equisolid ``r = 2 sin(theta / 2)``, stereographic ``r = 2 tan(theta / 2)``
and unified / catadioptric ``r = (1 + xi) sin(theta) / (xi + cos(theta))`` with ``xi = 0.8``. Full fields of
view 120, 150, 180 and 220 degrees ACROSS THE FARTHEST IMAGE CORNER (a diagonal fisheye: the corner at
``fov / 2`` off the axis; the focal is set so, ``f = corner radius / r(fov / 2)``; the lens itself sees 2 degrees
beyond). Each view back-projects uniformly drawn pixels of its own image (corners included) to UNIT camera-frame
rays times a depth of 4-9 m (a pinhole ray ``(x, y, 1)`` cannot hold rays past 90 degrees); every point is
projected into all views through the lens and kept when at least 3 views see it.

Metrics per run: focal error % (fx against the true focal ``f(0)``), centre error (principal point, px), the
f(r) error: ``f(r) = r cot(theta(r))`` (Tardif, Sturm & Roy's focal length of the radius, well defined through
90 degrees), ``r`` the pixel distance from each camera's own centre and ``theta(r)`` the angle of the ray the
camera images there (the estimate: ``K^-1`` then the fitted lens' inverse, :func:`selfcal.lens.fisheye_rays` or
:func:`selfcal.lens.undistort`; along 16 azimuths, since a free aspect is not radially symmetric), the max over
``r`` from 0 to the farthest image corner (every radius of the image) of ``|f_est(r) - f_true(r)|``, divided by
the true ``f(0)``, in %; whether the stated 95 % interval of fx covers the truth; the lens chosen; the refusal's
``Reason`` code; seconds per run. Where the fitted lens cannot image a radius (a polynomial that folds back)
the f(r) error is infinite.

**Rotating camera** (``--rotating``): a camera turning about its centre (6 frames, pan/tilt within +-25
degrees, constant intrinsics) through the 120 degree lenses; matches between neighbouring frames of scene
directions, the homographies frame 0 -> k chained from them (``cv2.findHomography``, least squares), then
``selfcal.rotating.calibrate(Hs, model="constant", matches=pairs, lens="auto")`` (its lens ladder chooses the
lens: polynomial, and the Kannala-Brandt branch through unit bearing vectors).

Peers: OpenCV has no target-free fisheye calibration (``cv2.fisheye.calibrate`` needs a known target), nor
have Kalibr or OcamCalib; COLMAP (``OPENCV_FISHEYE``) is the only target-free peer on images and is not run here
(observations, not images).

    python benchmarks/fisheye.py [--quick] [--seeds N] [--cases ...] [--rotating] [--json PATH] [--budget S]

Rewrites ``benchmarks/results/fisheye.md`` (each section its own part) and the ``--json`` file.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

import selfcal
from selfcal import Intrinsics
from selfcal.errors import SelfCalError
from selfcal.lens import FISHEYE, fisheye_rays, undistort
from selfcal.motion import calibrate_global
from selfcal.rotating import calibrate as calibrate_rotating
from selfcal.rotating import chain_from_first
from selfcal.simulate import CallableLens

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lenses import moving_poses, write_json, write_section  # noqa: E402  (the same moving camera as lenses.py's protocol)

RESULTS = Path(__file__).parent / "results" / "fisheye.md"
TITLE = "benchmarks/fisheye.py: wide-angle and fisheye lenses, moving and rotating camera (issue 12)"

SIZE = (800, 600)
PP = (403.0, 296.0)
NOISE = 0.5
N_VIEWS = 8
POINTS_PER_VIEW = 30
#: farthest image corner from the principal point, pixels
CORNER = float(max(np.hypot(u - PP[0], v - PP[1]) for u in (0, SIZE[0] - 1) for v in (0, SIZE[1] - 1)))
XI = 0.8
#: projection -> r(theta), unit slope at the axis
PROJECTIONS = {
    "equidistant": lambda t: t,
    "equisolid": lambda t: 2.0 * np.sin(t / 2.0),
    "stereographic": lambda t: 2.0 * np.tan(t / 2.0),
    "unified xi 0.8": lambda t: (1.0 + XI) * np.sin(t) / (XI + np.cos(t)),
}
FOVS = (120, 150, 180, 220)
CASES = tuple(f"{p} {fov}" for p in PROJECTIONS for fov in FOVS)
QUICK_CASES = tuple(f"{p} {fov}" for p in ("equidistant", "stereographic") for fov in (120, 180, 220))
SEEDS = tuple(range(20))
QUICK_SEEDS = tuple(range(3))
#: the issue's targets
GOAL_CENTRE_PX = 3.0
GOAL_FR_PCT = 1.0
GOAL_FOCAL_PCT = 1.0


def true_camera(case: str) -> tuple[CallableLens, Intrinsics]:
    """The case's lens and intrinsics: the farthest corner at ``fov / 2`` off the axis."""
    name, fov = case.rsplit(" ", 1)
    half = np.deg2rad(float(fov) / 2)
    lens = CallableLens(PROJECTIONS[name], max_angle=float(half + np.deg2rad(2.0)))
    f = CORNER / float(lens.radius(half))
    return lens, Intrinsics(f, f, *PP)


def _pixel_rays(K: Intrinsics, lens, pix) -> tuple[np.ndarray, np.ndarray]:
    """Unit camera-frame rays ``(M, 3)`` the true camera images at ``pix`` and which pixels see."""
    m = np.column_stack([(pix[:, 0] - K.cx) / K.fx, (pix[:, 1] - K.cy) / K.fy])
    r = np.hypot(m[:, 0], m[:, 1])
    theta, valid = lens.angle(r)
    s = np.divide(np.sin(theta), r, out=np.ones_like(r), where=r > 0)
    return np.column_stack([m * s[:, None], np.cos(theta)]), valid


def _project(K: Intrinsics, lens, d) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of camera-frame directions ``d`` through the true lens and which of them land in the image."""
    rho = np.hypot(d[:, 0], d[:, 1])
    theta = np.arctan2(rho, d[:, 2])
    ok = theta < lens.max_angle
    r = lens.radius(np.minimum(theta, lens.max_angle))
    m = d[:, :2] * np.divide(r, rho, out=np.zeros_like(r), where=rho > 0)[:, None]
    pix = np.column_stack([K.fx * m[:, 0] + K.cx, K.fy * m[:, 1] + K.cy])
    ok &= (pix[:, 0] >= 0) & (pix[:, 0] <= SIZE[0] - 1) & (pix[:, 1] >= 0) & (pix[:, 1] <= SIZE[1] - 1)
    return pix, ok


def observations(case: str, seed: int) -> np.ndarray:
    """``(V, N, 2)`` noisy pixels (NaN where unseen) of the moving-camera protocol (module docstring)."""
    lens, K = true_camera(case)
    rng = np.random.default_rng(seed)
    poses = moving_poses(rng, N_VIEWS)
    X = []
    for R, t in poses:
        pix = rng.uniform([0.0, 0.0], [SIZE[0] - 1, SIZE[1] - 1], size=(POINTS_PER_VIEW, 2))
        rays, _ = _pixel_rays(K, lens, pix)
        Xc = rays * rng.uniform(4.0, 9.0, (POINTS_PER_VIEW, 1))
        X.append((Xc - t) @ R)
    X = np.vstack(X)
    obs = np.full((N_VIEWS, len(X), 2), np.nan)
    for v, (R, t) in enumerate(poses):
        pix, ok = _project(K, lens, X @ R.T + t)
        obs[v, ok] = pix[ok]
    obs = obs[:, np.isfinite(obs[..., 0]).sum(axis=0) >= 3]
    return obs + rng.normal(scale=NOISE, size=obs.shape)


def _angles(K: Intrinsics, lens_model, pix) -> np.ndarray:
    """Angle off the axis of the ray the estimated camera images at ``pix`` (NaN where it images none)."""
    h = np.column_stack([pix, np.ones(len(pix))]) @ np.linalg.inv(K.K).T
    xd = h[:, :2]
    if lens_model.model == FISHEYE:
        rays = fisheye_rays(xd, lens_model.params)
        return np.arccos(np.clip(rays[:, 2], -1.0, 1.0))
    x = undistort(xd, lens_model.params)
    return np.arctan(np.hypot(x[:, 0], x[:, 1]))


RADII = np.linspace(1.0, CORNER, 120)
AZIMUTHS = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)


def fr_error(case: str, K: Intrinsics, lens_model) -> tuple[float, float, float]:
    """``(error, reach, error within reach)``: the max over radii 0..corner (16 azimuths) of ``|f_est(r) -
    f_true(r)| / f_true(0)``, % (module docstring), infinite where the fitted lens images no ray; the largest
    radius (px) up to which it images a ray along every azimuth; the max error over the radii below it."""
    lens, Kt = true_camera(case)
    theta_t, _ = lens.angle(RADII / Kt.fx)
    f_true = RADII / np.tan(theta_t)
    r = np.repeat(RADII, len(AZIMUTHS))
    phi = np.tile(AZIMUTHS, len(RADII))
    pix = np.column_stack([K.cx + r * np.cos(phi), K.cy + r * np.sin(phi)])
    f_est = r / np.tan(_angles(K, lens_model, pix))
    err = np.abs(f_est - np.repeat(f_true, len(AZIMUTHS))).reshape(len(RADII), len(AZIMUTHS))
    bad = ~np.all(np.isfinite(err), axis=1)
    first_bad = int(np.argmax(bad)) if bad.any() else len(RADII)
    within = float(100 * np.max(err[:first_bad]) / Kt.fx) if first_bad else float("inf")
    return (
        (within if not bad.any() else float("inf")),
        float(RADII[first_bad - 1] if first_bad else 0.0),
        within,
    )


def _scores(case: str, K: Intrinsics, Ke: Intrinsics, sd: float, lens_model) -> dict:
    """A run's accuracy against the truth ``K``: the focal errors, the stated deviation ``sd`` of fx and whether
    its 95 % interval covers the truth, the centre's error and :func:`fr_error`'s figures (inf with no lens)."""
    fr = fr_error(case, Ke, lens_model) if lens_model is not None else (float("inf"), 0.0, float("inf"))
    return dict(
        focal_pct=100 * (Ke.fx / K.fx - 1),
        fy_pct=100 * (Ke.fy / K.fy - 1),
        sigma_pct=100 * sd / K.fx,
        covered=bool(abs(Ke.fx - K.fx) <= 1.96 * sd),
        centre_px=float(np.hypot(Ke.cx - K.cx, Ke.cy - K.cy)),
        **dict(zip(("fr_pct", "fr_reach_px", "fr_within_reach_pct"), fr, strict=True)),
    )


def _refusal(row: dict, exc: Exception, t0: float) -> dict:
    """A refusal (its ``Reason`` code) or a crash (``crash: <exception type>``: a library bug, not a refusal)."""
    code = getattr(getattr(exc, "code", None), "name", None) or f"crash: {type(exc).__name__}"
    row.update(ok=False, code=code, reason=str(exc)[:300], seconds=time.perf_counter() - t0)
    return row


def run_moving(case: str, seed: int) -> dict:
    obs = observations(case, seed)
    _, K = true_camera(case)
    row = {"case": case, "seed": seed, "observations": int(np.isfinite(obs[..., 0]).sum())}
    t0 = time.perf_counter()
    try:
        r = calibrate_global(
            obs, image_size=SIZE, lens="auto", square_pixels="auto", covariance="cluster", rng=seed
        )
    except (SelfCalError, np.linalg.LinAlgError) as exc:
        return _refusal(row, exc, t0)
    seconds = time.perf_counter() - t0
    row.update(
        ok=True,
        **_scores(case, K, r.intrinsics, r.stddev.get("fx", np.nan), r.lens),
        lens=r.lens.model,
        k=list(r.lens.params),
        square=bool(r.square_pixels),
        init=r.init_method,
        rms=r.rms,
        verdict=r.verdict.name,
        seconds=seconds,
    )
    return row


# ------------------------------------------------------------------------------------------- rotating camera
ROT_FRAMES = 6
ROT_DIRECTIONS = 1500
ROT_CASES = tuple(f"{p} 120" for p in PROJECTIONS)


def rotating_observations(case: str, seed: int):
    """Matches ``{(i, j): (x_i, x_j)}`` between the frames of a camera turning about its centre."""
    lens, K = true_camera(case)
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(ROT_DIRECTIONS, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    Rs = [np.eye(3)] + [_turn(rng) for _ in range(1, ROT_FRAMES)]
    pix, seen = [], []
    for R in Rs:
        p, ok = _project(K, lens, d @ R.T)
        pix.append(p + rng.normal(scale=NOISE, size=p.shape))
        seen.append(ok)
    pairs = {}
    for i in range(ROT_FRAMES):
        for j in range(i + 1, ROT_FRAMES):
            both = seen[i] & seen[j]
            if both.sum() >= 30:
                pairs[(i, j)] = (pix[i][both], pix[j][both])
    return pairs


def _turn(rng) -> np.ndarray:
    """A rotation of pan and tilt within +-25 degrees and roll within +-10 degrees."""
    pan, tilt, roll = (
        np.deg2rad(rng.uniform(-25, 25)),
        np.deg2rad(rng.uniform(-25, 25)),
        rng.uniform(-0.17, 0.17),
    )
    cp, sp, ct, st, cr, sr = np.cos(pan), np.sin(pan), np.cos(tilt), np.sin(tilt), np.cos(roll), np.sin(roll)
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, ct, -st], [0, st, ct]])
    Rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return Rz @ Rx @ Ry


def _rotating_case(case: str, seed: int):
    """The rotating protocol's matches, the true intrinsics and the start of the run's record."""
    pairs = rotating_observations(case, seed)
    _, K = true_camera(case)
    row = {
        "case": case,
        "seed": seed,
        "pairs": len(pairs),
        "matches": int(sum(len(a) for a, _ in pairs.values())),
    }
    return pairs, K, row


def run_rotating(case: str, seed: int) -> dict:
    pairs, K, row = _rotating_case(case, seed)
    t0 = time.perf_counter()
    try:
        Hs = chain_from_first({k: cv2.findHomography(a, b, 0)[0] for k, (a, b) in pairs.items()}, ROT_FRAMES)
        r = calibrate_rotating(Hs, model="constant", image_size=SIZE, matches=pairs, lens="auto")
    except (SelfCalError, np.linalg.LinAlgError) as exc:
        return _refusal(row, exc, t0)
    seconds = time.perf_counter() - t0
    Ke = r.intrinsics[0]
    sd = r.stddev.get("fx", r.stddev.get("f", np.nan))
    row.update(
        ok=True,
        **_scores(case, K, Ke, sd, r.lens),
        lens=r.lens.model,
        k=list(r.lens.params),
        square=bool(Ke.fx == Ke.fy),
        rms=float(r.rms) if r.rms is not None else None,
        verdict=r.verdict.name,
        warnings=[w.code.name for w in r.warnings],
        lens_reasons=[str(x)[:160] for x in r.lens.reasons],
        seconds=seconds,
    )
    return row


def run_rotating_pipeline(case: str, seed: int) -> dict:
    """The rotating protocol's matches as a correspondence file through the whole pipeline, ``selfcal.calibrate``
    in auto mode (its own mode decision, homographies and lens): the path a user with a fisheye takes."""
    pairs, K, row = _rotating_case(case, seed)
    # the noise pushes a few rim points off the image, which a file may not hold
    lo, hi = -0.5, np.array(SIZE) - 0.5
    matches = []
    for (i, j), (a, b) in pairs.items():
        inside = ((a > lo) & (a < hi) & (b > lo) & (b < hi)).all(axis=1)
        matches.append({"i": i, "j": j, "x1": a[inside].tolist(), "x2": b[inside].tolist()})
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "matches.json"
        path.write_text(json.dumps({"image_size": list(SIZE), "matches": matches}))
        try:
            r = selfcal.calibrate(path, progress=False)
        except (SelfCalError, np.linalg.LinAlgError) as exc:
            return _refusal(row, exc, t0)
    seconds = time.perf_counter() - t0
    lens_model = r.lens
    row.update(
        ok=True,
        method=r.method,
        **_scores(case, K, r.intrinsics, r.stddev.get("fx", np.nan), lens_model),
        lens=f"{r.method}: {lens_model.model if lens_model is not None else 'none'}",
        verdict="GOOD" if not r.warnings else "WARNED",
        warnings=[w.code.name for w in r.warnings],
        seconds=seconds,
    )
    return row


# ------------------------------------------------------------------------------------------------- tables
def _fmt(v, digits, sign=""):
    v = np.asarray([x for x in v if x is not None], dtype=float)
    if not v.size:
        return "—"
    worst = v[np.argmax(np.abs(v))]
    return f"{np.median(v):{sign}.{digits}f} [{worst:{sign}.{digits}f}]"


def summary(rows, case) -> dict:
    mine = [r for r in rows if r["case"] == case]
    ok = [r for r in mine if r["ok"]]
    codes, models, verdicts = {}, {}, {}
    for r in mine:
        if not r["ok"]:
            codes[r["code"]] = codes.get(r["code"], 0) + 1
        else:
            models[r["lens"]] = models.get(r["lens"], 0) + 1
            verdicts[r.get("verdict", "?")] = verdicts.get(r.get("verdict", "?"), 0) + 1
    n = len(mine)

    def meets(r):
        return (
            abs(r["focal_pct"]) <= GOAL_FOCAL_PCT
            and r["centre_px"] <= GOAL_CENTRE_PX
            and r["fr_pct"] <= GOAL_FR_PCT
        )

    return {
        "case": case,
        "n": n,
        "refused": codes,
        "models": models,
        "verdicts": verdicts,
        "focal": _fmt([r["focal_pct"] for r in ok], 2, "+"),
        "centre": _fmt([r["centre_px"] for r in ok], 1),
        "fr": _fmt([r["fr_pct"] for r in ok], 2),
        "coverage": float(np.mean([r["covered"] for r in ok])) if ok else np.nan,
        "meets": sum(meets(r) for r in ok),
        "median_focal": float(np.median(np.abs([r["focal_pct"] for r in ok]))) if ok else np.nan,
        "median_centre": float(np.median([r["centre_px"] for r in ok])) if ok else np.nan,
        "median_fr": float(np.median([r["fr_pct"] for r in ok])) if ok else np.nan,
        "seconds": float(np.median([r["seconds"] for r in mine])) if mine else np.nan,
    }


def markdown(title: str, rows, meta, note: str) -> str:
    cases = list(dict.fromkeys(r["case"] for r in rows))
    seeds = meta["seeds"]
    head = (
        f"## {title} ({len(seeds)} seeds per case{', --quick' if meta['quick'] else ''}: seeds "
        f"{', '.join(map(str, seeds)) if len(seeds) <= 5 else f'{seeds[0]}..{seeds[-1]}'}; "
        f"{meta['wall_s'] / 60:.1f} min wall)\n\n{note}\n\n"
        "Cells: median [worst seed] over the seeds not refused. Goals (issue 12): centre within "
        f"{GOAL_CENTRE_PX:g} px, f(r) within {GOAL_FR_PCT:g} % of f(0) over the image, focal within "
        f"{GOAL_FOCAL_PCT:g} %. 'all three' counts the seeds meeting the three goals at once (refusals do not).\n\n"
        "| case (fov across the corner) | true f(0) px | focal error % | centre error px | f(r) error, max / f(0) % "
        "| 95 % coverage (fx) | lens chosen | verdict | refused (code) | all three | s / run | met (median)? |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for case in cases:
        s = summary(rows, case)
        n_ok = sum(s["models"].values())
        models = ", ".join(f"{m} {c}/{n_ok}" for m, c in sorted(s["models"].items())) or "—"
        refused = ", ".join(f"{c} {n}" for c, n in sorted(s["refused"].items())) or "0"
        verdicts = ", ".join(f"{v} {c}" for v, c in sorted(s["verdicts"].items())) or "—"
        if not n_ok:
            met = "no (all refused)"
        else:
            missed = [
                name
                for name, good in (
                    ("centre", s["median_centre"] <= GOAL_CENTRE_PX),
                    ("f(r)", s["median_fr"] <= GOAL_FR_PCT),
                    ("focal", s["median_focal"] <= GOAL_FOCAL_PCT),
                    ("no refusal", not s["refused"]),
                )
                if not good
            ]
            met = "yes" if not missed else "no: " + ", ".join(missed)
        cov = f"{100 * s['coverage']:.0f} %" if n_ok else "—"
        lines.append(
            f"| {case} | {true_camera(case)[1].fx:.1f} | {s['focal']} | {s['centre']} | {s['fr']} | {cov} | "
            f"{models} | {verdicts} | {refused} | {s['meets']} / {s['n']} | {s['seconds']:.1f} | {met} |"
        )
    return head + "\n".join(lines) + "\n"


MOVING_NOTE = (
    f"Moving camera: simulated observations, {N_VIEWS} views {SIZE[0]}x{SIZE[1]}, {NOISE} px noise, "
    f"{POINTS_PER_VIEW} points drawn per view over its whole image (corners included), kept where >= 3 views see "
    "them; `calibrate_global(lens='auto', square_pixels='auto', covariance='cluster')` from its own start (the "
    "Kruppa equations; where they give none or their start is refused, the best of guessed focals 1.2 / 0.6 / 0.3 "
    "max(w, h)). Field of view across the farthest image corner (the image is filled; no image circle). Peer: none "
    "exists on observations (OpenCV's `cv2.fisheye.calibrate`, Kalibr and OcamCalib need a target; COLMAP needs "
    "images, not run here)."
)
ROTATING_NOTE = (
    f"Rotating camera: {ROT_FRAMES} frames turning about the centre (pan, tilt within +-25 deg, roll +-10 deg), "
    f"{ROT_DIRECTIONS} scene directions, {NOISE} px noise, matches between every pair of frames sharing >= 30 "
    "points, homographies chained from frame 0, `selfcal.rotating.calibrate(model='constant', matches=..., "
    "lens='auto')`, the lens chosen by the rotating path's own ladder (polynomial, and the Kannala-Brandt "
    "branch through unit bearing vectors)."
)


PIPELINE_NOTE = (
    "Rotating camera through the pipeline (`--rotating --pipeline`): the rotating protocol's matches written as a "
    "correspondence file and calibrated by `selfcal.calibrate(path)` in auto mode: its own mode decision (the "
    "pinhole GRIC calls these pairs GENERAL; `selfcal.pipeline.choose.rotation_through_lens` finds the "
    "homographies through a radial lens), homographies and lens. The 'lens chosen' column gives the path taken; "
    "'verdict' is GOOD without warnings. Through a wide lens the pipeline's rotating path fits one K shared by "
    "every frame (Hartley's constant model, as the library row above); the moving path is what the pipeline "
    "falls back to when the rotating one refuses or the pairs do not show homographies through the lens."
)

# ------------------------------------------------------------------------------------------------- output
#: the script's sections, and a hand-written "## Notes" (what the figures mean) that reruns keep
_SECTIONS = {
    "moving": "## Moving camera",
    "rotating": "## Rotating camera",
    "rotating_pipeline": "## Rotating camera through the pipeline",
    "notes": "## Notes",
}


def _appended(data: dict, name: str, rows: list, meta: dict) -> tuple[list, dict]:
    """The records of section ``name`` in ``data`` with ``rows`` in place of any of the same case and seed, and
    the meta data of both runs (seeds joined, wall time summed)."""
    new = {(r["case"], r["seed"]) for r in rows}
    kept = [r for r in data.get(name, []) if (r["case"], r["seed"]) not in new]
    old = data.get(f"{name}_meta", {})
    meta = dict(
        meta,
        seeds=sorted(set(old.get("seeds", [])) | set(meta["seeds"])),
        wall_s=old.get("wall_s", 0.0) + meta["wall_s"],
        cases=sorted(set(old.get("cases", [])) | set(meta["cases"]), key=CASES.index),
    )
    return kept + rows, meta


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 seeds; equidistant, stereographic at 120/180/220")
    ap.add_argument("--rotating", action="store_true", help="the rotating camera (120 degree lenses)")
    ap.add_argument("--seeds", type=int, help="seeds 0..N-1 (default 20, --quick 3)")
    ap.add_argument("--first-seed", type=int, default=0, help="with --seeds N: seeds FIRST..FIRST+N-1")
    ap.add_argument(
        "--append", action="store_true", help="with --json: keep the section's other seeds' records"
    )
    ap.add_argument("--cases", nargs="*", help="case names, e.g. 'equidistant 180'")
    ap.add_argument("--budget", type=float, default=0.0, help="stop starting seeds after this many seconds")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--render", action="store_true", help="only re-render the table from --json")
    ap.add_argument("--pipeline", action="store_true", help="with --rotating: through selfcal.calibrate")
    a = ap.parse_args(argv)
    name = ("rotating_pipeline" if a.pipeline else "rotating") if a.rotating else "moving"
    title, note = {
        "moving": ("Moving camera", MOVING_NOTE),
        "rotating": ("Rotating camera", ROTATING_NOTE),
        "rotating_pipeline": ("Rotating camera through the pipeline", PIPELINE_NOTE),
    }[name]
    if a.render:
        data = json.loads(a.json.read_text())
        rows, meta = data[name], data[f"{name}_meta"]
    else:
        seeds = (
            tuple(range(a.first_seed, a.first_seed + a.seeds))
            if a.seeds
            else (QUICK_SEEDS if a.quick else SEEDS)
        )
        cases = a.cases or (ROT_CASES if a.rotating else (QUICK_CASES if a.quick else CASES))
        run = {"moving": run_moving, "rotating": run_rotating, "rotating_pipeline": run_rotating_pipeline}[
            name
        ]
        rows, t0 = [], time.perf_counter()
        for seed in seeds:  # seed-major: a budget cut keeps whole seeds
            if a.budget and time.perf_counter() - t0 > a.budget:
                print(f"budget of {a.budget:.0f} s reached", flush=True)
                break
            for case in cases:
                row = run(case, seed)
                rows.append(row)
                print(
                    json.dumps({k: v for k, v in row.items() if k not in ("reason", "k")}, default=float),
                    flush=True,
                )
        done = [s for s in seeds if sum(r["seed"] == s for r in rows) == len(cases)]
        rows = [r for r in rows if r["seed"] in done]
        meta = {"seeds": done, "quick": a.quick, "wall_s": time.perf_counter() - t0, "cases": list(cases)}
        if a.append and a.json and a.json.exists():
            rows, meta = _appended(json.loads(a.json.read_text()), name, rows, meta)
        if a.json:
            write_json(a.json, name, rows, meta)
    md = markdown(title, rows, meta, note)
    print("\n" + md)
    write_section(RESULTS, TITLE, _SECTIONS, name, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
