"""Benchmark of ``selfcal.calibrate`` on the real images of ``../shared/data``, COLMAP in the same run (issue 11).

Sets (see ``../shared/data/README.md`` for where they come from and what their references are worth):

- ``strecha-entry-P10``: 10 photos, 3072x2048, a moving camera, reference K from a target calibration (about
  +-0.1 % on the focal). Goal: fx and fy each within 0.3 % (a single f compared with both when square pixels are
  chosen), principal point within 1 % of the width, every reference inside the stated 3 sigma, no refusal, time
  per image no worse than COLMAP's in the same run.
- ``middlebury-temple-ring``: 16 views on a ring, 640x480, close to a critical motion: right within 1 % or refused
  naming the parameter.
- ``oxford-boat``: 6 images of a rotating and zooming camera; no intrinsics are known, so the absolute focal must be
  refused or marked weak, and the zoom ratios are compared with those of the reference homographies
  (``sqrt(det H1toK)`` of the normalised H).
- ``opencv-chessboard``: 13 views of a plane by a fixed camera (the background is static): the camera matrix of
  OpenCV's target calibration as the reference, right within 1 % or refused.

COLMAP: pycolmap's extraction, exhaustive matching and incremental mapping, one shared camera
(SIMPLE_RADIAL, its default, from its default focal guess), on the same files; its time per image beside ours
(both wall time on this shared 2-core machine, measured back to back).

    python benchmarks/real.py [--quick] [--sets NAME ...] [--no-colmap] [--json PATH]

``--quick`` runs strecha-entry-P10 only. Writes ``benchmarks/results/real.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

import selfcal

sys.path.insert(0, str(Path(__file__).parent))
os.environ.setdefault("GLOG_minloglevel", "2")

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
RESULTS = ROOT / "benchmarks" / "results" / "real.md"


def _reference_boat() -> list[float]:
    ratios = [1.0]
    for k in range(2, 7):
        H = np.loadtxt(DATA / "oxford-boat" / f"H1to{k}p")
        ratios.append(float(np.sqrt(abs(np.linalg.det(H / H[2, 2])))))
    return ratios


SETS = {
    "strecha-entry-P10": {
        "files": lambda: sorted((DATA / "strecha-entry-P10" / "images").glob("*.jpg")),
        "K": lambda: np.loadtxt(DATA / "strecha-entry-P10" / "K.txt"),
        "goal": "fx, fy within 0.3 %; pp within 1 % of width; |z| <= 3; no refusal; s/image <= COLMAP's",
    },
    "middlebury-temple-ring": {
        "files": lambda: sorted((DATA / "middlebury-temple-ring").glob("*.png")),
        "K": lambda: np.array([[1520.4, 0, 302.32], [0, 1525.9, 246.87], [0, 0, 1]]),
        "goal": "within 1 % or refused naming the parameter",
    },
    "oxford-boat": {
        "files": lambda: sorted((DATA / "oxford-boat").glob("img*.pgm")),
        "K": lambda: None,
        "goal": "absolute focal refused or weak; zoom ratios as the reference homographies'",
    },
    "opencv-chessboard": {
        "files": lambda: sorted((DATA / "opencv-chessboard").glob("left*.jpg")),
        "K": lambda: np.array([[535.92, 0, 342.28], [0, 535.92, 235.57], [0, 0, 1]]),
        "goal": "within 1 % or refused",
    },
}


def run_selfcal(name: str, files: list[Path], K) -> dict:
    t0 = time.perf_counter()
    try:
        r = selfcal.calibrate(files, progress=False)
    except selfcal.SelfCalError as exc:
        code = getattr(getattr(exc, "code", None), "name", None)
        return {
            "ok": False,
            "code": code,
            "reason": str(exc),
            "s_per_image": (time.perf_counter() - t0) / len(files),
        }
    out = {
        "ok": True,
        "method": r.method,
        "fx": r.intrinsics.fx,
        "fy": r.intrinsics.fy,
        "cx": r.intrinsics.cx,
        "cy": r.intrinsics.cy,
        "stddev": dict(r.stddev),
        "lens": None if r.lens is None else r.lens.model,
        "warnings": [str(w) for w in r.warnings],
        "determinacy": {k: v.name for k, v in r.determinacy.items()},
        "s_per_image": (time.perf_counter() - t0) / len(files),
    }
    if r.frames is not None:
        out["zoom_ratios"] = [f.fx / r.frames[0].fx for f in r.frames]
    if K is not None:
        ref = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
        out["error_pct"] = {k: 100 * (out[k] / ref[k] - 1) for k in ("fx", "fy")}
        out["pp_pct_width"] = (
            100 * float(np.hypot(out["cx"] - ref["cx"], out["cy"] - ref["cy"])) / _width(files)
        )
        out["z"] = {k: (out[k] - ref[k]) / r.stddev[k] for k in ref if r.stddev.get(k)}
    return out


def _width(files) -> int:
    return cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED).shape[1]


def run_colmap(files: list[Path], K) -> dict:
    try:
        import pycolmap  # noqa: F401
    except ImportError:
        return {"ok": False, "reason": "pycolmap not installed"}
    from pipeline import colmap_cameras

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "images").mkdir()
        for f in files:
            (tmp / "images" / f.name).symlink_to(f.resolve())
        cams, seconds, reason = colmap_cameras(tmp / "images", tmp, per_image_camera=False)
    out = {"s_per_image": seconds / len(files)}
    if cams is None:
        return {**out, "ok": False, "reason": reason}
    cam = next(iter(cams.values()))
    out.update(ok=True, registered=f"{len(cams)}/{len(files)}", fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy)
    if K is not None:
        out["error_pct"] = {"fx": 100 * (cam.fx / K[0, 0] - 1), "fy": 100 * (cam.fy / K[1, 1] - 1)}
        out["pp_pct_width"] = 100 * float(np.hypot(cam.cx - K[0, 2], cam.cy - K[1, 2])) / _width(files)
    return out


def _fmt_result(r: dict) -> str:
    if not r.get("ok"):
        return f"refused ({r.get('code') or 'error'}): {r.get('reason', '')}"
    parts = [
        f"{r.get('method', 'colmap')}: fx {r['fx']:.1f}, fy {r['fy']:.1f}, cx {r['cx']:.1f}, cy {r['cy']:.1f}"
    ]
    if "error_pct" in r:
        e = r["error_pct"]
        parts.append(f"error fx {e['fx']:+.2f} %, fy {e['fy']:+.2f} %, pp {r['pp_pct_width']:.2f} % of width")
    if r.get("z"):
        parts.append("z " + ", ".join(f"{k} {v:+.2f}" for k, v in r["z"].items()))
    if r.get("stddev"):
        parts.append(
            "sd " + ", ".join(f"{k} {v:.1f}" for k, v in r["stddev"].items() if k in ("fx", "fy", "cx", "cy"))
        )
    if r.get("lens"):
        parts.append(f"lens {r['lens']}")
    if "zoom_ratios" in r:
        parts.append("zoom ratios " + ", ".join(f"{z:.3f}" for z in r["zoom_ratios"]))
    if r.get("registered"):
        parts.append(f"registered {r['registered']}")
    weak = [k for k, v in r.get("determinacy", {}).items() if v != "DETERMINED"]
    if weak:
        parts.append("not determined: " + ", ".join(weak))
    return "; ".join(parts)


def markdown(rows: list[dict], quick: bool) -> str:
    lines = [
        "# benchmarks/real.py: the real images of ../shared/data (issue 11)" + (" --quick" if quick else ""),
        "",
        "Wall time per image on this shared 2-core machine; selfcal and COLMAP back to back in the same run "
        "(time ratio < 1: selfcal faster).",
        "",
        "| set | images | goal | selfcal | s / image | COLMAP | s / image | time ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        ours, theirs = row["selfcal"], row.get("colmap", {})
        ratio = (
            f"{ours['s_per_image'] / theirs['s_per_image']:.2f}"
            if theirs.get("ok") and theirs.get("s_per_image")
            else "—"
        )
        extra = ""
        if "reference_zoom_ratios" in row:
            extra = (
                " (reference zoom ratios " + ", ".join(f"{z:.3f}" for z in row["reference_zoom_ratios"]) + ")"
            )
        lines.append(
            f"| {row['set']} | {row['images']} | {row['goal']} | {_fmt_result(ours)}{extra} | "
            f"{ours['s_per_image']:.2f} | {_fmt_result(theirs) if theirs else '—'} | "
            f"{theirs.get('s_per_image', float('nan')):.2f} | {ratio} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="strecha-entry-P10 only")
    ap.add_argument("--sets", nargs="*", choices=list(SETS))
    ap.add_argument("--no-colmap", action="store_true")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if not DATA.is_dir():
        print(f"{DATA} is absent: nothing to run", file=sys.stderr)
        return 1
    names = a.sets or (["strecha-entry-P10"] if a.quick else list(SETS))
    rows = []
    for name in names:
        spec = SETS[name]
        files, K = spec["files"](), spec["K"]()
        row = {
            "set": name,
            "images": len(files),
            "goal": spec["goal"],
            "selfcal": run_selfcal(name, files, K),
        }
        if name == "oxford-boat":
            row["reference_zoom_ratios"] = _reference_boat()
        if not a.no_colmap and K is not None:
            row["colmap"] = run_colmap(files, K)
        rows.append(row)
        print(json.dumps(row, default=float), flush=True)
    RESULTS.write_text(markdown(rows, a.quick))
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1, default=float))
    print(RESULTS.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
