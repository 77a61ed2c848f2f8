"""Benchmark of the image pipeline, ``selfcal.calibrate``, against COLMAP (pycolmap) and OpenCV's stitcher.

Rendered sequences with a known camera (``selfcal.simulate``): a moving camera, a rotating camera zooming 1x to
2x, and a fisheye camera. For each: focal error (%), principal-point error (px) and wall time per image, for
selfcal and, in the same run on the same images, for pycolmap's feature extraction + exhaustive matching +
incremental mapping from its default focal guess (and OpenCV's stitcher, ``cv2.Stitcher`` in panorama mode, for
the rotating sequence). Optionally peak memory on many large images (``--memory N``). The real images of
``../shared/data`` are ``benchmarks/real.py``.

Usage: ``python benchmarks/pipeline.py [--quick] [--json PATH] [--memory N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

import selfcal
from selfcal.simulate import fisheye_sequence, moving_sequence, rotating_sequence

os.environ.setdefault("GLOG_minloglevel", "2")  # COLMAP's per-image log lines would drown the table
ROOT = Path(__file__).resolve().parents[1]
console = Console(stderr=True)


# ------------------------------------------------------------------------------------------------ sequences
def make_sequences(seeds):
    for s in seeds:
        yield "moving", s, moving_sequence(100 + s, n_views=6)
        yield "zooming", s, rotating_sequence(200 + s, n_views=6, zoom=(1.0, 2.0))
        yield "fisheye", s, fisheye_sequence(300 + s, n_views=4)


def errors(intr, truth) -> dict:
    return {
        "focal_pct": 100.0 * abs(0.5 * (intr.fx + intr.fy) / (0.5 * (truth.fx + truth.fy)) - 1.0),
        "pp_px": float(np.hypot(intr.cx - truth.cx, intr.cy - truth.cy)),
    }


def frame_errors(frames, truths) -> dict:
    """Per-frame focal errors of a zoom: the worst frame's and the RMS, percent."""
    e = np.array(
        [
            100.0 * (0.5 * (f.fx + f.fy) / (0.5 * (t.fx + t.fy)) - 1.0)
            for f, t in zip(frames, truths, strict=True)
        ]
    )
    return {"focal_pct": float(np.sqrt(np.mean(e**2))), "focal_worst_pct": float(np.abs(e).max())}


# --------------------------------------------------------------------------------------------------- selfcal
def run_selfcal(seq) -> dict:
    t0 = time.perf_counter()
    try:
        r = selfcal.calibrate(list(seq.images), progress=False)
    except selfcal.SelfCalError as exc:
        return {"ok": False, "reason": str(exc), "s_per_image": (time.perf_counter() - t0) / len(seq.images)}
    out = {"ok": True, "method": r.method, "s_per_image": (time.perf_counter() - t0) / len(seq.images)}
    out.update(errors(r.intrinsics, seq.intrinsics[0]))
    if r.frames is not None:
        out.update(frame_errors(r.frames, seq.intrinsics))
    return out


# ---------------------------------------------------------------------------------------------------- COLMAP
def colmap_cameras(image_dir: Path, work: Path, per_image_camera: bool) -> tuple[dict | None, float, str]:
    """pycolmap's extraction + exhaustive matching + incremental mapping on ``image_dir``: (cameras by image
    name, in OpenCV's pixel convention, or None; seconds; the failure's reason or "")."""
    import pycolmap

    t0 = time.perf_counter()
    mode = pycolmap.CameraMode.PER_IMAGE if per_image_camera else pycolmap.CameraMode.SINGLE
    try:
        pycolmap.extract_features(work / "db.db", image_dir, camera_mode=mode, device=pycolmap.Device.cpu)
        pycolmap.match_exhaustive(work / "db.db", device=pycolmap.Device.cpu)
        recs = pycolmap.incremental_mapping(work / "db.db", image_dir, work / "sparse")
    except Exception as exc:  # a peer's failure is a result, not a crash of the benchmark
        return None, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}"
    seconds = time.perf_counter() - t0
    if not recs:
        return None, seconds, "no reconstruction"
    rec = max(recs.values(), key=lambda r: r.num_reg_images())
    cams = {}
    for im in rec.images.values():
        cam = rec.cameras[im.camera_id]
        # COLMAP puts pixel centres at 0.5: shift its principal point to OpenCV's convention
        cx, cy = cam.principal_point_x - 0.5, cam.principal_point_y - 0.5
        cams[im.name] = selfcal.Intrinsics(cam.focal_length_x, cam.focal_length_y, cx, cy)
    return cams, seconds, ""


def run_colmap(seq, per_image_camera: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "images").mkdir()
        names = []
        for k, img in enumerate(seq.images):
            names.append(f"im{k:03d}.png")
            cv2.imwrite(str(tmp / "images" / names[-1]), img)
        cams, seconds, reason = colmap_cameras(tmp / "images", tmp, per_image_camera)
    dt = seconds / len(seq.images)
    if cams is None:
        return {"ok": False, "reason": reason, "s_per_image": dt}
    cams = {names.index(name): c for name, c in cams.items()}
    out = {"ok": True, "registered": f"{len(cams)}/{len(seq.images)}", "s_per_image": dt}
    first = min(cams)
    out.update(errors(cams[first], seq.intrinsics[first]))
    if per_image_camera:
        frames = [cams[k] for k in sorted(cams)]
        out.update(frame_errors(frames, [seq.intrinsics[k] for k in sorted(cams)]))
    return out


# ------------------------------------------------------------------------------------------ OpenCV stitcher
def run_stitcher(seq) -> dict:
    st = cv2.Stitcher_create(cv2.Stitcher_PANORAMA)
    imgs = [cv2.cvtColor(im, cv2.COLOR_GRAY2BGR) for im in seq.images]
    t0 = time.perf_counter()
    status = st.estimateTransform(imgs)
    dt = (time.perf_counter() - t0) / len(imgs)
    if status != cv2.Stitcher_OK:
        return {"ok": False, "reason": f"status {status}", "s_per_image": dt}
    scale = st.workScale()
    cams = st.cameras()
    comp = list(st.component())
    frames = []
    for c in cams:
        K = c.K()
        f = float(c.focal) / scale
        frames.append(
            selfcal.Intrinsics(
                f, f * float(c.aspect), float(K[0, 2]) / scale - 0.5, float(K[1, 2]) / scale - 0.5
            )
        )
    truths = [seq.intrinsics[k] for k in comp]
    out = {"ok": True, "registered": f"{len(comp)}/{len(imgs)}", "s_per_image": dt}
    out.update(errors(frames[0], truths[0]))
    out.update(frame_errors(frames, truths))
    return out


# ---------------------------------------------------------------------------------------------------- memory
def memory_child(n: int, megapixels: float) -> None:
    """Write n large images (upscaled renders), calibrate them, print peak RSS in MB (run in a subprocess)."""
    seq = moving_sequence(7, n_views=min(n, 12))
    w = int(round(np.sqrt(megapixels * 1e6 * 4 / 3)))
    h = int(round(w * 3 / 4))
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(n):
            big = cv2.resize(seq.images[k % len(seq.images)], (w, h), interpolation=cv2.INTER_CUBIC)
            cv2.imwrite(str(Path(tmp) / f"im{k:03d}.jpg"), big, [cv2.IMWRITE_JPEG_QUALITY, 90])
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        t0 = time.perf_counter()
        try:
            selfcal.calibrate(tmp, progress=False)
            status = "ok"
        except selfcal.SelfCalError as exc:
            status = f"refused: {exc}"
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"n": n, "megapixels": megapixels, "peak_mb": peak, "before_mb": base, "status": status,
                      "seconds": time.perf_counter() - t0}))  # fmt: skip


def run_memory(n: int) -> dict:
    cmd = [sys.executable, __file__, "--memory-child", str(n)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    try:
        return json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {"n": n, "error": out.stderr.strip().splitlines()[-1:] or "no output"}


# ------------------------------------------------------------------------------------------------- reporting
def summarise(rows: list[dict]) -> dict:
    out = {}
    for seq in sorted({r["sequence"] for r in rows}):
        for tool in sorted({r["tool"] for r in rows if r["sequence"] == seq}):
            rs = [r for r in rows if r["sequence"] == seq and r["tool"] == tool]
            ok = [r for r in rs if r["ok"]]
            entry = {"runs": len(rs), "failures": len(rs) - len(ok)}
            for key in ("focal_pct", "pp_px", "s_per_image", "focal_worst_pct"):
                vals = np.array([r[key] for r in ok if key in r and np.isfinite(r[key])])
                if len(vals):
                    entry[key] = {
                        "median": float(np.median(vals)),
                        "min": float(vals.min()),
                        "max": float(vals.max()),
                    }
            entry["reasons"] = sorted({r.get("reason", "") for r in rs if not r["ok"]})
            out[f"{seq}/{tool}"] = entry
    return out


def fmt(entry, key, digits=2):
    v = entry.get(key)
    if v is None:
        return "—"
    return f"{v['median']:.{digits}f} [{v['min']:.{digits}f}, {v['max']:.{digits}f}]"


def ratio(a, b, key):
    if key not in a or key not in b or b[key]["median"] == 0:
        return "—"
    return f"{a[key]['median'] / b[key]['median']:.2f}"


def markdown(summary, memory, quick) -> str:
    lines = [
        "## Pipeline (`benchmarks/pipeline.py`" + (" --quick" if quick else "") + ")",
        "",
        "Worked example: `selfcal calibrate photos/ --out calib/` (or `selfcal calibrate clip.mp4 --every 5 "
        "--out calib/`, or `selfcal calibrate matches.json --out calib/`) writes `calib/calibration.json`, "
        "`opencv.yaml`, `colmap/*.txt` and `report.html`; in Python `selfcal.calibrate(paths)` returns a "
        "`CalibrationResult` (intrinsics, stddev, covariance, frames of a zoom, poses, method, reasons, "
        "warnings). The real images of `../shared/data`: `benchmarks/real.py` (results/real.md).",
        "",
        "Rendered sequences with a known camera (640x480). Median [min, max] over seeds; focal error is of the "
        "mean of fx and fy (for the zoom: RMS over the frames); time is wall time per image including feature "
        "extraction and matching, on this 2-core machine shared with other jobs. Ratio = selfcal / peer "
        "(< 1 is better for selfcal).",
        "",
        "| sequence | tool | runs | failures | focal error % | principal point error px | s / image | "
        "focal ratio | time ratio |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for key, e in summary.items():
        seq, tool = key.split("/")
        ours = summary.get(f"{seq}/selfcal", {})
        r_f = ratio(ours, e, "focal_pct") if tool != "selfcal" else ""
        r_t = ratio(ours, e, "s_per_image") if tool != "selfcal" else ""
        lines.append(
            f"| {seq} | {tool} | {e['runs']} | {e['failures']} | {fmt(e, 'focal_pct')} | {fmt(e, 'pp_px', 1)} | "
            f"{fmt(e, 's_per_image')} | {r_f} | {r_t} |"
        )
    reasons = {k: e["reasons"] for k, e in summary.items() if e["reasons"]}
    if reasons:
        lines += ["", "Failures and refusals:", ""]
        lines += [f"- {k}: {'; '.join(v)}" for k, v in reasons.items()]
    if memory:
        lines += ["", f"Peak memory: {json.dumps(memory)}"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="one seed per sequence (about 2 minutes)")
    p.add_argument("--json", type=Path, help="write the raw rows and the summary here")
    p.add_argument(
        "--memory", type=int, metavar="N", help="also measure peak memory on N 12-megapixel images"
    )
    p.add_argument("--memory-child", type=int, help=argparse.SUPPRESS)
    p.add_argument("--no-peers", action="store_true", help="skip COLMAP and the stitcher")
    p.add_argument("--markdown", type=Path, default=ROOT / "benchmarks" / "results" / "pipeline.md")
    args = p.parse_args(argv)
    if args.memory_child:
        memory_child(args.memory_child, 12.0)
        return 0
    seeds = [0] if args.quick else [0, 1, 2]
    rows = []
    jobs = list(make_sequences(seeds))
    with Progress(console=console) as bar:
        task = bar.add_task("sequences", total=len(jobs))
        for name, seed, seq in jobs:
            rows.append({"sequence": name, "seed": seed, "tool": "selfcal", **run_selfcal(seq)})
            if not args.no_peers:
                rows.append({"sequence": name, "seed": seed, "tool": "colmap",
                             **run_colmap(seq, per_image_camera=name == "zooming")})  # fmt: skip
                if name == "zooming":
                    rows.append(
                        {"sequence": name, "seed": seed, "tool": "opencv-stitcher", **run_stitcher(seq)}
                    )
            bar.advance(task)
    summary = summarise(rows)
    memory = run_memory(args.memory) if args.memory else None
    t = Table(title="selfcal pipeline vs peers")
    for c in ("sequence/tool", "runs", "fail", "focal %", "pp px", "s/image"):
        t.add_column(c)
    for k, e in summary.items():
        t.add_row(
            k,
            str(e["runs"]),
            str(e["failures"]),
            fmt(e, "focal_pct"),
            fmt(e, "pp_px", 1),
            fmt(e, "s_per_image"),
        )
    Console().print(t)
    md = markdown(summary, memory, args.quick)
    args.markdown.write_text(md)
    print(md)
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "summary": summary, "memory": memory},
                                        indent=2, default=float))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
