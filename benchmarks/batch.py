"""Benchmark of ``selfcal.batch`` (many sequences on dask.distributed) and of one calibration's features and
matching on an executor.

1. 24 rendered sequences (``selfcal.simulate.rotating_sequence``: 3 views of 320x240 of a panning camera
   zooming 1x -> 1.3x, seeds 0..23, written as folders of PNGs): the wall time of ``selfcal.batch`` on a
   ``LocalCluster`` of 1 and of 2 worker processes (goal: 2 workers >= 1.7x faster), and, in the same run, the
   plain serial loop the batch replaces (``calibrate`` + ``write_outputs`` per sequence, in this process, as
   ``selfcal calibrate`` does it): the overhead per sequence of the 1-worker batch over it (goal < 5 %). The
   clusters are started and warmed (selfcal imported on the workers) before the clock starts; their start
   is reported apart (a fixed cost per batch, not per sequence).
2. One calibration's features + matching, 20 rendered views of 640x480 (``rotating_sequence``, seed 100):
   SIFT detection of every image and the descriptor matching of every pair (190), through the functions and
   the executor path ``calibrate(..., executor=...)`` uses, on a dask ``Client.get_executor()`` of 1 and of 2
   workers (goal: 2 workers >= 1.6x faster), beside serial; the whole feature stage (with the pairs' robust
   fits, which stay serial) is reported too.

Every calibration runs with one OpenCV thread, here as on the workers (``selfcal.batch.WORKER_ENV``), so that
the serial figures are one core's. The machine is a shared 2-core box: other work on it depresses the wall
times and the 2-worker speedups (a second core busy elsewhere gives none); the load average is recorded with
the results, and the overhead is given in CPU time too (this process, which holds the scheduler, plus the
workers' processes, against the plain loop's), which the load does not inflate.

Usage: ``python benchmarks/batch.py [--quick] [--json PATH]`` (``--quick``: 12 sequences, 10 views, one
repeat; the full run: 24 sequences, 20 views, the median of 3 repeats with its range).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shutil
import statistics
import tempfile
import time
from functools import partial
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

import selfcal
from selfcal.batch import local_cluster
from selfcal.io import write_outputs
from selfcal.pipeline.features import detect
from selfcal.pipeline.geometry import candidate_pairs
from selfcal.pipeline.inputs import read_image, resolve_inputs
from selfcal.pipeline.options import CalibrateOptions
from selfcal.pipeline.progress import Progress
from selfcal.pipeline.stages import features
from selfcal.simulate import rotating_sequence

ROOT = Path(__file__).resolve().parents[1]
console = Console(stderr=True)
distributed = importlib.import_module("distributed")


def render(folder: Path, seed: int, n_views: int, size) -> Path:
    seq = rotating_sequence(seed, n_views=n_views, n_points=150, zoom=(1.0, 1.3), image_size=size)
    folder.mkdir(parents=True)
    for k, img in enumerate(seq.images):
        cv2.imwrite(str(folder / f"{k:03d}.png"), img)
    return folder


def _cpu() -> float:
    t = os.times()
    return t.user + t.system


def plain(folders, out: Path) -> tuple[float, float]:
    """The serial loop: calibrate and write each sequence, as ``selfcal calibrate`` does (wall, CPU seconds)."""
    t0, c0 = time.perf_counter(), _cpu()
    for f in folders:
        try:
            write_outputs(selfcal.calibrate(f, progress=False), out / f.name, force=True)
        except selfcal.SelfCalError:
            pass
    return time.perf_counter() - t0, _cpu() - c0


def warm_cluster(n_workers: int):
    t0 = time.perf_counter()
    cluster = local_cluster(n_workers, dashboard_address=":0")
    client = distributed.Client(cluster)
    client.wait_for_workers(n_workers)
    client.run(importlib.import_module, "selfcal.batch.job")  # the imports a first task would pay
    return cluster, client, time.perf_counter() - t0


def timed_batch(folders, out: Path, client, address: str) -> tuple[float, float, dict]:
    """(wall, CPU of this process and of the workers, counts) of one batch."""
    shutil.rmtree(out, ignore_errors=True)
    w0, t0, c0 = sum(client.run(_cpu).values()), time.perf_counter(), _cpu()
    result = selfcal.batch(folders, out, scheduler=address, progress=False)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    return wall, cpu + sum(client.run(_cpu).values()) - w0, result.counts


def features_and_matching(images: list, executor) -> float:
    """Detection of every image and matching of every pair through ``in_order`` (the stage's path), seconds."""
    o = CalibrateOptions()
    t0 = time.perf_counter()
    detector = partial(detect, method=o.features.method, max_features=o.features.max_features)
    feats = list(features.in_order(executor, detector, images))
    todo = candidate_pairs(len(feats))
    matches = list(features.in_order(executor, features._match_pair, ((feats[i], feats[j]) for i, j in todo)))
    assert len(matches) == len(todo)
    return time.perf_counter() - t0


def whole_stage(folder: Path, executor) -> float:
    source = resolve_inputs(folder)
    t0 = time.perf_counter()
    features.run(source, CalibrateOptions(), np.random.default_rng(0), Progress(False), executor)
    return time.perf_counter() - t0


def summary(values) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "runs": list(values)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 sequences, 10 views, one repeat")
    ap.add_argument("--json", type=Path, help="write the figures as JSON here")
    args = ap.parse_args()
    n_seq, n_views, repeats = (12, 10, 1) if args.quick else (24, 20, 3)
    load0 = os.getloadavg()
    cv2.setNumThreads(1)  # one thread per calibration, as on the workers
    work = Path(tempfile.mkdtemp(prefix="selfcal-bench-batch-"))
    try:
        console.print(f"rendering {n_seq} sequences and one of {n_views} views ...")
        folders = [render(work / "in" / f"seq{s:02d}", s, 3, (320, 240)) for s in range(n_seq)]
        big = render(work / "big", 100, n_views, (640, 480))
        images = [read_image(p) for p in sorted(big.iterdir())]
        plain(folders[:1], work / "warm")  # this process's imports and caches, as the workers' are warmed
        res: dict = {"sequences": n_seq, "views": n_views, "repeats": repeats}
        t_plain = [plain(folders, work / "plain") for _ in range(repeats)]
        res["plain_s"] = summary([w for w, _ in t_plain])
        res["plain_cpu_s"] = summary([c for _, c in t_plain])
        stage: dict = {"serial": [features_and_matching(images, None) for _ in range(repeats)]}
        stage_whole: dict = {"serial": [whole_stage(big, None) for _ in range(repeats)]}
        for n in (1, 2):
            console.print(f"{n} worker(s) ...")
            cluster, client, start = warm_cluster(n)
            try:
                address = cluster.scheduler_address
                runs = [timed_batch(folders, work / f"out{n}", client, address) for _ in range(repeats)]
                res[f"batch_{n}_s"] = summary([t for t, _, _ in runs])
                res[f"batch_{n}_cpu_s"] = summary([c for _, c, _ in runs])
                res[f"batch_{n}_counts"] = runs[-1][2]
                res[f"cluster_{n}_start_s"] = start
                ex = client.get_executor()
                stage[n] = [features_and_matching(images, ex) for _ in range(repeats)]
                stage_whole[n] = [whole_stage(big, ex) for _ in range(repeats)]
            finally:
                client.close()
                cluster.close()
        b1, b2, p = res["batch_1_s"]["median"], res["batch_2_s"]["median"], res["plain_s"]["median"]
        res["batch_speedup"] = b1 / b2
        res["overhead_per_sequence_pct"] = 100.0 * (b1 - p) / p
        pc, bc = res["plain_cpu_s"]["median"], res["batch_1_cpu_s"]["median"]
        res["overhead_per_sequence_cpu_pct"] = 100.0 * (bc - pc) / pc
        res["features_matching_s"] = {str(k): summary(v) for k, v in stage.items()}
        res["feature_stage_s"] = {str(k): summary(v) for k, v in stage_whole.items()}
        f1, f2 = res["features_matching_s"]["1"]["median"], res["features_matching_s"]["2"]["median"]
        res["features_matching_speedup"] = f1 / f2
        res["feature_stage_speedup"] = (
            res["feature_stage_s"]["1"]["median"] / res["feature_stage_s"]["2"]["median"]
        )
        res["load_average"] = {"start": load0[0], "end": os.getloadavg()[0]}
    finally:
        shutil.rmtree(work, ignore_errors=True)

    t = Table(title=f"selfcal batch ({n_seq} sequences; {n_views} views for the features)", show_edge=False)
    for col in ("measure", "1 worker", "2 workers", "ratio", "goal"):
        t.add_column(col)
    t.add_row("batch wall (s)", f"{b1:.2f}", f"{b2:.2f}", f"{res['batch_speedup']:.2f}x", ">= 1.7x")
    t.add_row(
        "overhead / sequence vs plain loop",
        f"{res['overhead_per_sequence_pct']:+.1f} %",
        "",
        f"plain {p:.2f} s",
        "< 5 %",
    )
    t.add_row(
        "CPU overhead / sequence vs plain loop",
        f"{res['overhead_per_sequence_cpu_pct']:+.1f} %",
        "",
        f"plain {pc:.2f} s CPU",
        "< 5 %",
    )
    t.add_row(
        "features + matching (s)",
        f"{f1:.2f}",
        f"{f2:.2f}",
        f"{res['features_matching_speedup']:.2f}x",
        ">= 1.6x",
    )
    s1, s2 = res["feature_stage_s"]["1"]["median"], res["feature_stage_s"]["2"]["median"]
    t.add_row(
        "whole feature stage (s)", f"{s1:.2f}", f"{s2:.2f}", f"{res['feature_stage_speedup']:.2f}x", "—"
    )
    console.print(t)
    console.print(
        f"serial features + matching {res['features_matching_s']['serial']['median']:.2f} s; cluster start "
        f"{res['cluster_1_start_s']:.1f} / {res['cluster_2_start_s']:.1f} s; load average "
        f"{res['load_average']['start']:.1f} -> {res['load_average']['end']:.1f} on 2 cores"
    )
    lines = [
        "# batch",
        "",
        f"`python benchmarks/batch.py{' --quick' if args.quick else ''}`: {n_seq} sequences, {n_views} views; "
        f"load average {res['load_average']['start']:.1f} -> {res['load_average']['end']:.1f} on 2 cores.",
        "",
        "| measure | 1 worker | 2 workers | ratio | goal |",
        "|---|---|---|---|---|",
        f"| batch wall | {b1:.2f} s | {b2:.2f} s | {res['batch_speedup']:.2f}x | >= 1.7x |",
        f"| overhead per sequence vs the plain loop ({p:.2f} s) | {res['overhead_per_sequence_pct']:+.1f} % "
        "| | | < 5 % |",
        f"| CPU overhead per sequence (plain loop {pc:.2f} s CPU) | {res['overhead_per_sequence_cpu_pct']:+.1f} % "
        "| | | < 5 % |",
        f"| features + matching | {f1:.2f} s | {f2:.2f} s | {res['features_matching_speedup']:.2f}x | >= 1.6x |",
        f"| whole feature stage | {s1:.2f} s | {s2:.2f} s | {res['feature_stage_speedup']:.2f}x | — |",
        "",
    ]
    (ROOT / "benchmarks" / "results" / "batch.md").write_text("\n".join(lines))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
