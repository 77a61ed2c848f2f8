"""Benchmark of lines found automatically in images (``selfcal.distortion.lines_from_images``) and plumbline on
them (Tardif–Sturm–Roy 2006, section 4) on real wide-angle images, each calibrated alone (issue 12):

- ``fisheye-kalibr``: ``kalibr/image.png`` against Kalibr's Kannala–Brandt model (``KB.yml``) and
  ``OcamCalib/image.jpg`` against Scaramuzza's polynomial (``OcamCalib.yml``): the distortion centre (px) and
  f(r) (the largest difference over the radii the lines cover, after the one scale that lines cannot fix, over
  the reference's f(0)). Goal: 5 px and 1 %.
- ``opencv-chessboard``: lines found on every other image (edges of the board and of the room, no corner
  detector), held-out straightness of the other images' board rows (their corners found by OpenCV only to
  measure) after rectification, against OpenCV's own target calibration (``cv2.calibrateCamera`` on the same
  calibration images' corners) in the same run. Goal: at most 1.2x OpenCV's.

    python benchmarks/fisheye_lines.py [--quick] [--json PATH]

Seeds (plumbline's triplet choice) are pinned: 0..4, or 0..1 with ``--quick``; medians and spreads (min, max).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # small dense problems: BLAS threads only oversubscribe
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from selfcal.distortion import RadialModel, lines_from_images, plumbline, radial_from_fisheye  # noqa: E402
from selfcal.errors import SelfCalError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
MODEL = dict(model="even", degree=6)  # the plumbline model used on the chains


def _yaml_block(path: Path, block: str) -> dict:
    """``name: value`` lines of one top-level block of a Kalibr-style YAML file (lists as lists)."""
    out, inside = {}, False
    for line in path.read_text().splitlines():
        if not line.strip() or line.strip().startswith("#"):
            continue
        if not line.startswith(" "):
            inside = line.strip() == f"{block}:"
            continue
        if inside and ":" in line:
            key, val = (s.strip() for s in line.split(":", 1))
            if val.startswith("["):
                out[key] = [float(v) for v in val.strip("[]").split(",")]
            elif val:
                out[key] = float(val)
    return out


def references() -> dict:
    """``name -> (image path, reference RadialModel)``."""
    out = {}
    kb_file = DATA / "fisheye-kalibr" / "kalibr" / "KB.yml"
    if kb_file.is_file():
        p = _yaml_block(kb_file, "parameter")
        K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1.0]])
        D = np.array([p["k1"], p["k2"], p["k3"], p["k4"]])
        out["kalibr (KB)"] = (kb_file.parent / "image.png", radial_from_fisheye(K, D, image_size=(752, 480)))
    oc_file = DATA / "fisheye-kalibr" / "OcamCalib" / "OcamCalib.yml"
    if oc_file.is_file():
        p = _yaml_block(oc_file, "parameter")
        un = p["unprojection"]
        # Scaramuzza: the ray of a pixel at rho from the centre is [x, y, a0 + a1 rho + ...] (the affine c, d, e
        # is within 0.1 % of the identity, 0.3 px at the rim, and is left out); a RadialModel of the same f.
        # OcamCalib's own (xc, yc) are (row, column), 1-based; this file's cx, cy are already column, row (the
        # rim of the image circle, fitted to the dark surround, is centred at about (357, 251)), and the 1-based
        # offset, 1 px at most, is below what is measured here
        ref = RadialModel.polynomial((p["cx"], p["cy"]), un, max_radius=450.0)
        out["OcamCalib (Scaramuzza)"] = (oc_file.parent / "image.jpg", ref)
    return out


def f_error(m: RadialModel, ref: RadialModel) -> float:
    """Largest ``|k f(r) - f_ref(r)| / f_ref(0)`` over the radii the model's lines cover, ``k`` the least-squares
    scale (lines fix f only up to it, section 4.3)."""
    r = np.linspace(0.0, m.max_radius, 200)
    fm, fr = m.f(r), ref.f(r)
    k = float(fm @ fr / (fm @ fm))
    return float(np.abs(k * fm - fr).max() / ref.focal)


def fisheye_case(path: Path, ref: RadialModel, seeds, figure: Path | None = None) -> dict:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    t0 = time.process_time()
    lines = lines_from_images(img)
    t_detect = time.process_time() - t0
    runs, models = [], []
    for seed in seeds:
        t0 = time.process_time()
        try:
            m = plumbline(lines, image_size=(img.shape[1], img.shape[0]), rng=seed, **MODEL)
        except SelfCalError as exc:
            runs.append({"refused": str(exc), "code": getattr(exc, "code", None) and exc.code.name})
            continue
        models.append(m)
        sd = np.array([m.stddev.get("cx", np.nan), m.stddev.get("cy", np.nan)])
        runs.append(
            {
                "centre": m.centre.tolist(),
                "centre_error_px": float(np.hypot(*(m.centre - ref.centre))),
                # the error in units of the stated standard deviation, per coordinate: an honest answer has
                # |z| of a few at most
                "centre_z": ((m.centre - ref.centre) / sd).tolist(),
                "f_error": f_error(m, ref),
                "rms_px": m.rms,
                "stated_centre_sd_px": sd.tolist(),
                "verdict": m.verdict.name,
                "warnings": [n.code.name for n in m.warnings],
                "plumbline_s": time.process_time() - t0,
            }
        )
    ok = [r for r in runs if "centre" in r]
    if figure is not None and models:
        _figure(img, lines, models[0], ref, figure)
    return {
        "lines": len(lines),
        "points": int(sum(c.shape[0] for c in lines)),
        "detect_cpu_s": t_detect,
        "reference_centre": ref.centre.tolist(),
        "runs": runs,
        "refused": len(runs) - len(ok),
        "centre_error_px": _spread([r["centre_error_px"] for r in ok]) if ok else None,
        "max_abs_centre_z": float(np.max(np.abs([r["centre_z"] for r in ok]))) if ok else None,
        "f_error": _spread([r["f_error"] for r in ok]) if ok else None,
    }


def _figure(img, lines, m: RadialModel, ref: RadialModel, path: Path) -> None:
    """A PNG: the image with the lines found (red), the reference centre (green) and ours with its 1-sd and
    3-sd ellipses (red); below it f(r) / f(0) of both over the lines' radii (ours scaled as in :func:`f_error`)."""
    h, w = img.shape
    top = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    for c in lines:
        cv2.polylines(
            top, [np.rint(c * 4).astype(np.int32).reshape(-1, 1, 2)], False, (0, 0, 255), 2, cv2.LINE_AA, 2
        )

    def cross(p, colour):
        x, y = (int(round(v)) for v in p)
        cv2.line(top, (x - 8, y), (x + 8, y), colour, 2)
        cv2.line(top, (x, y - 8), (x, y + 8), colour, 2)

    cross(ref.centre, (0, 200, 0))
    cross(m.centre, (0, 0, 255))
    if m.covariance is not None and np.all(np.isfinite(m.covariance)):
        wv, V = np.linalg.eigh(m.covariance)
        ang = float(np.degrees(np.arctan2(V[1, 1], V[0, 1])))
        for k in (1, 3):
            axes = tuple(int(round(k * np.sqrt(max(v, 0.0)))) for v in wv[::-1])
            c = tuple(int(round(v)) for v in m.centre)
            cv2.ellipse(top, c, axes, ang, 0, 360, (0, 0, 255), 1, cv2.LINE_AA)
    plot = np.full((200, w, 3), 255, np.uint8)
    r = np.linspace(0.0, m.max_radius, 200)
    fm, fr = m.f(r), ref.f(r)
    k = float(fm @ fr / (fm @ fm))
    for f, colour in ((fr, (0, 200, 0)), (k * fm, (0, 0, 255))):
        y = f / ref.focal
        pts = np.column_stack([20 + r / r.max() * (w - 40), 190 - np.clip(y, -0.05, 1.05) * 170])
        cv2.polylines(plot, [np.rint(pts).astype(np.int32).reshape(-1, 1, 2)], False, colour, 2, cv2.LINE_AA)
    cv2.putText(
        plot,
        f"f(r)/f(0), r = 0..{m.max_radius:.0f} px: reference green, ours red",
        (20, 20),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (0, 0, 0),
        1,
        cv2.LINE_AA,
    )
    cv2.imwrite(str(path), np.vstack([top, plot]))


def _spread(a) -> dict:
    a = np.asarray(a, dtype=float)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max())}


def _straightness(rows) -> float:
    """Mean distance (px) of points to the total-least-squares line of their own row."""
    out = []
    for p in rows:
        q = p - p.mean(axis=0)
        n = np.linalg.svd(q, full_matrices=False)[2][-1]
        out.append(np.abs(q @ n))
    return float(np.concatenate(out).mean())


def chessboard(seeds, quick: bool) -> dict | None:
    folder = DATA / "opencv-chessboard"
    if not folder.is_dir():
        return None
    files = sorted(folder.glob("left*.jpg"))
    images = [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files]
    cal = images[0::2]  # the others are held out
    if quick:
        cal = cal[:4]
    corners = {}
    for k, g in enumerate(images):
        ok, c = cv2.findChessboardCorners(g, (9, 6))
        if ok:
            corners[k] = (
                cv2.cornerSubPix(g, c, (11, 11), (-1, -1), (3, 30, 1e-3)).reshape(6, 9, 2).astype(float)
            )
    held_rows = [corners[k][i] for k in range(1, len(images), 2) if k in corners for i in range(6)]
    # the peer: OpenCV's target calibration on the calibration images' corners
    obj = np.zeros((54, 3), np.float32)
    obj[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2)
    cal_idx = [k for k in range(0, 2 * len(cal), 2) if k in corners]
    _, K, dist, _, _ = cv2.calibrateCamera(
        [obj] * len(cal_idx),
        [corners[k].reshape(-1, 1, 2).astype(np.float32) for k in cal_idx],
        (640, 480),
        None,
        None,
    )
    peer = _straightness([cv2.undistortPoints(p[:, None], K, dist, P=K)[:, 0] for p in held_rows])
    t0 = time.process_time()
    lines = lines_from_images(cal)
    t_detect = time.process_time() - t0
    runs = []
    for seed in seeds:
        try:
            m = plumbline(lines, image_size=(640, 480), rng=seed, **MODEL)
        except SelfCalError as exc:
            runs.append({"refused": str(exc)})
            continue
        ours = _straightness([m.rectify_points(p) for p in held_rows])
        runs.append(
            {"straightness_px": ours, "ratio": ours / peer, "centre": m.centre.tolist(), "rms_px": m.rms}
        )
    ratios = [r["ratio"] for r in runs if "ratio" in r]
    return {
        "calibration_images": len(cal),
        "held_out_rows": len(held_rows),
        "lines": len(lines),
        "detect_cpu_s_per_image": t_detect / len(cal),
        "opencv_straightness_px": peer,
        "opencv_centre": K[:2, 2].tolist(),
        "raw_straightness_px": _straightness(held_rows),
        "runs": runs,
        "ratio": _spread(ratios) if ratios else None,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    seeds = range(2 if args.quick else 5)
    res = {"model": MODEL, "seeds": list(seeds)}
    for name, (path, ref) in references().items():
        figure = None
        if args.json:
            figure = args.json.parent / f"{args.json.stem}_{name.split()[0]}.png"
        res[name] = fisheye_case(path, ref, seeds, figure)
        r = res[name]
        if r["centre_error_px"] is None:
            print(f"{name}: {r['lines']} lines; refused: {r['runs'][0]['refused']}")
            continue
        sd = np.median([r_["stated_centre_sd_px"] for r_ in r["runs"] if "centre" in r_], axis=0)
        print(
            f"{name}: {r['lines']} lines ({r['detect_cpu_s']:.1f} s CPU); centre error median "
            f"{r['centre_error_px']['median']:.1f} px [{r['centre_error_px']['min']:.1f}, "
            f"{r['centre_error_px']['max']:.1f}] (goal 5), stated sd {sd[0]:.1f} / {sd[1]:.1f} px, max |z| "
            f"{r['max_abs_centre_z']:.2f}, verdicts {sorted({r_['verdict'] for r_ in r['runs'] if 'verdict' in r_})}; "
            f"f(r) error median {100 * r['f_error']['median']:.2f} % "
            f"[{100 * r['f_error']['min']:.2f}, {100 * r['f_error']['max']:.2f}] (goal 1 %)"
            + (f"; {r['refused']} refused" if r["refused"] else "")
        )
    cb = chessboard(seeds, args.quick)
    if cb is not None:
        res["opencv-chessboard"] = cb
        ratio = cb["ratio"]
        print(
            f"opencv-chessboard: {cb['lines']} lines from {cb['calibration_images']} images "
            f"({cb['detect_cpu_s_per_image']:.1f} s CPU each); held-out straightness: OpenCV target "
            f"{cb['opencv_straightness_px']:.3f} px, raw {cb['raw_straightness_px']:.3f} px, ours "
            + (
                f"{ratio['median']:.2f}x OpenCV [{ratio['min']:.2f}, {ratio['max']:.2f}] (goal 1.2x)"
                if ratio
                else "refused: " + "; ".join(r.get("refused", "") for r in cb["runs"])
            )
        )
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
