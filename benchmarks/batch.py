"""Benchmark of ``selfcal.batch`` (many sequences on dask.distributed) and of one calibration's features and
matching on an executor.

1. Sequences rendered by ``selfcal.simulate.rotating_sequence`` (3 views of 320x240 of a panning camera zooming
   1x -> 1.3x, seeds 0, 1, ..., written as folders of PNGs): the wall time of ``selfcal.batch`` on a
   ``LocalCluster`` of 1 and of 2 worker processes (goal: 2 workers >= 1.7x faster), and the plain serial loop
   the batch replaces (``calibrate`` + ``write_outputs`` per sequence, in this process, as ``selfcal calibrate``
   does it): the overhead per sequence of the 1-worker batch over it (goal < 5 %).
2. One calibration's features + matching, rendered views of 640x480 (``rotating_sequence``, seed 100): every
   image read and SIFT-detected, every pair matched (190 for 20 views), through the feature stage's own
   functions (``image_features``, ``match_in_blocks``) as ``calibrate(..., executor=...)`` runs them, here
   (serial) and on a dask ``Client.get_executor()`` of 1 and of 2 workers (goal: 2 workers >= 1.6x faster);
   the whole feature stage (with the pairs' robust fits, which stay in this process) is reported too.

Both clusters are started, and each worker warmed by one calibration, before any clock starts (the start is a
cost per batch, reported apart). Each repeat runs the three settings back to back (plain or serial, 1 worker,
2 workers) so that they share the machine's load; the figures are the medians over the repeats, with their
range. Every calibration runs with one OpenCV thread, here as on the workers (``selfcal.batch.WORKER_ENV``).

The machine is a shared 2-core box. Linux groups the processes of a session (``sched_autogroup``) and shares
the cores fairly between the groups, so while other sessions keep the cores busy, this benchmark's processes
together get one group's share however many workers it runs: the wall-time speedups then say nothing. The load
average and the autogroup setting are recorded with the results, and each speedup is given twice: in wall time,
and CPU-bound (the 1-worker run's worker CPU over the busiest worker's in the 2-worker run: what an idle machine
would show were the workers never left waiting), which the load barely moves. The overhead is given in CPU time
too (this process, which holds the scheduler and the nannies, plus the workers, against the plain loop's).

Usage: ``python benchmarks/batch.py [--quick] [--json PATH]`` (``--quick``: 12 sequences, 10 views, one
repeat, ~3 min on a quiet machine; the full run: 24 sequences, 20 views, 3 repeats, ~17 min quiet);
``--part batch`` or ``--part features`` runs one half, ``--views``/``--repeats`` override the counts.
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
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

import selfcal
from selfcal.batch import Sequence, local_cluster, run_sequence
from selfcal.io import write_outputs
from selfcal.pipeline.geometry import candidate_pairs
from selfcal.pipeline.inputs import resolve_inputs
from selfcal.pipeline.options import CalibrateOptions
from selfcal.pipeline.progress import Progress
from selfcal.pipeline.stages import features
from selfcal.simulate import rotating_sequence

ROOT = Path(__file__).resolve().parents[1]
console = Console(stderr=True)
distributed = importlib.import_module("distributed")
SETTINGS = ("serial", "1", "2")


def render(folder: Path, seed: int, n_views: int, size) -> Path:
    seq = rotating_sequence(seed, n_views=n_views, n_points=150, zoom=(1.0, 1.3), image_size=size)
    folder.mkdir(parents=True)
    for k, img in enumerate(seq.images):
        cv2.imwrite(str(folder / f"{k:03d}.png"), img)
    return folder


def _cpu() -> float:
    t = os.times()
    return t.user + t.system


def _autogroup() -> str:
    try:
        return "on" if Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1" else "off"
    except OSError:
        return "unknown"


def measured(client, fn, *args) -> dict:
    """Run ``fn(*args)``: its wall seconds, this process's CPU seconds and each worker's of ``client``."""
    w0 = client.run(_cpu) if client else {}
    t0, c0 = time.perf_counter(), _cpu()
    fn(*args)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    w1 = client.run(_cpu) if client else {}
    return {"wall": wall, "cpu": cpu, "workers": sorted(w1[w] - w0[w] for w in w0)}


def plain(folders, out: Path) -> None:
    """The serial loop: calibrate and write each sequence, as ``selfcal calibrate`` does."""
    for f in folders:
        try:
            write_outputs(selfcal.calibrate(f, progress=False), out / f.name, force=True)
        except selfcal.SelfCalError:
            pass


def _warm(folder: str, out: str) -> None:
    """One calibration in a worker: its imports and caches, as the plain loop's are warmed here."""
    run_sequence(Sequence("warm", (folder,)), out, force=True)


def start_cluster(n_workers: int, folder: Path, out: Path):
    t0 = time.perf_counter()
    cluster = local_cluster(n_workers, dashboard_address=":0")
    client = distributed.Client(cluster)
    client.wait_for_workers(n_workers)
    start = time.perf_counter() - t0
    client.run(_warm, str(folder), str(out))  # every worker, here once each
    return cluster, client, start


def batch_once(folders, out: Path, client, address: str) -> None:
    shutil.rmtree(out, ignore_errors=True)
    result = selfcal.batch(folders, out, scheduler=address, progress=False)
    assert sum(result.counts.values()) == len(folders), result.counts


def features_and_matching(source, executor) -> None:
    """Every image read and detected, every pair matched: the stage's own functions, as ``calibrate`` runs them."""
    _, feats, _, _ = features.image_features(source, CalibrateOptions(), Progress(False), [], executor)
    pairs = candidate_pairs(len(feats))
    assert sum(1 for _ in features.match_in_blocks(feats, pairs, executor)) == len(pairs)


def whole_stage(source, executor) -> None:
    features.run(source, CalibrateOptions(), np.random.default_rng(0), Progress(False), executor)


def summary(values) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "runs": list(values)}


def figures(runs: dict) -> dict:
    """Per setting the medians (wall, CPU of this process, CPU of all workers), then the speedups."""
    out: dict = {}
    for name, rs in runs.items():
        out[name] = {
            "wall_s": summary([r["wall"] for r in rs]),
            "cpu_s": summary([r["cpu"] + sum(r["workers"]) for r in rs]),
            "busiest_worker_cpu_s": summary([max(r["workers"], default=r["cpu"]) for r in rs]),
        }
    out["speedup"] = out["1"]["wall_s"]["median"] / out["2"]["wall_s"]["median"]
    out["speedup_cpu_bound"] = (
        out["1"]["busiest_worker_cpu_s"]["median"] / out["2"]["busiest_worker_cpu_s"]["median"]
    )
    return out


def fmt(v: dict, unit: str = "s") -> str:
    """A median with its range over the repeats."""
    if len(v["runs"]) == 1:
        return f"{v['median']:.2f} {unit}"
    return f"{v['median']:.2f} {unit} [{v['min']:.2f}, {v['max']:.2f}]"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 sequences, 10 views, one repeat")
    ap.add_argument("--part", choices=("all", "batch", "features"), default="all", help="run one half only")
    ap.add_argument(
        "--views", type=int, help="views of the features calibration (default 20; 10 with --quick)"
    )
    ap.add_argument("--repeats", type=int, help="repeats (default 3; 1 with --quick)")
    ap.add_argument("--json", type=Path, help="write the figures as JSON here")
    args = ap.parse_args()
    n_seq, n_views, repeats = (12, 10, 1) if args.quick else (24, 20, 3)
    n_views, repeats = args.views or n_views, args.repeats or repeats
    t_start, load0 = time.perf_counter(), os.getloadavg()
    cv2.setNumThreads(1)  # one thread per calibration, as on the workers
    work = Path(tempfile.mkdtemp(prefix="selfcal-bench-batch-"))
    res: dict = {"sequences": n_seq, "views": n_views, "repeats": repeats, "autogroup": _autogroup()}
    clusters: dict = {}
    try:
        console.print(f"rendering {n_seq} sequences and one of {n_views} views ...")
        folders = [render(work / "in" / f"seq{s:02d}", s, 3, (320, 240)) for s in range(n_seq)]
        big = resolve_inputs(render(work / "big", 100, n_views, (640, 480)))
        plain(folders[:1], work / "warm")  # this process's imports and caches, as the workers' are warmed
        for n in (1, 2):
            clusters[str(n)] = start_cluster(n, folders[0], work / f"warm{n}")
            res[f"cluster_{n}_start_s"] = clusters[str(n)][2]
        batch_runs: dict = {s: [] for s in SETTINGS}
        stage_runs: dict = {s: [] for s in SETTINGS}
        whole_runs: dict = {s: [] for s in SETTINGS}
        for r in range(repeats):
            console.print(f"repeat {r + 1} of {repeats} ...")
            for s in SETTINGS:
                client = clusters[s][1] if s in clusters else None
                if args.part in ("all", "batch"):
                    if client is None:
                        run = measured(None, plain, folders, work / "plain")
                    else:
                        address = clusters[s][0].scheduler_address
                        run = measured(client, batch_once, folders, work / f"out{s}", client, address)
                    batch_runs[s].append(run)
                if args.part in ("all", "features"):
                    ex = client.get_executor() if client else None
                    stage_runs[s].append(measured(client, features_and_matching, big, ex))
                    whole_runs[s].append(measured(client, whole_stage, big, ex))
    finally:
        for cluster, client, _ in clusters.values():
            client.close()
            cluster.close()
        shutil.rmtree(work, ignore_errors=True)
    res["load_average"] = {"start": load0[0], "end": os.getloadavg()[0]}
    res["total_s"] = time.perf_counter() - t_start

    lines = [
        "# batch",
        "",
        f"`python benchmarks/batch.py{' --quick' if args.quick else ''}"
        f"{'' if args.part == 'all' else ' --part ' + args.part}`: {n_seq} sequences, {n_views} views, "
        f"{repeats} repeat(s), medians [range]; load average {load0[0]:.1f} -> {res['load_average']['end']:.1f} "
        f"on 2 cores, autogroup {res['autogroup']}; {res['total_s']:.0f} s in all.",
        "",
        "| measure | serial | 1 worker | 2 workers | speedup 1 -> 2 (CPU-bound) | goal |",
        "|---|---|---|---|---|---|",
    ]
    t = Table(title=lines[2], show_edge=False)
    for col in ("measure", "serial", "1 worker", "2 workers", "speedup 1 -> 2 (CPU-bound)", "goal"):
        t.add_column(col)

    def row(*cells) -> None:
        t.add_row(*cells)
        lines.append("| " + " | ".join(cells) + " |")

    if args.part in ("all", "batch"):
        b = res["batch"] = figures(batch_runs)
        p, p_cpu = b["serial"]["wall_s"]["median"], b["serial"]["cpu_s"]["median"]
        res["overhead_per_sequence_pct"] = 100.0 * (b["1"]["wall_s"]["median"] - p) / p
        res["overhead_per_sequence_cpu_pct"] = 100.0 * (b["1"]["cpu_s"]["median"] - p_cpu) / p_cpu
        speed = f"{b['speedup']:.2f}x ({b['speedup_cpu_bound']:.2f}x)"
        row(f"batch of {n_seq}, wall", *(fmt(b[s]["wall_s"]) for s in SETTINGS), speed, ">= 1.7x")
        row("batch, CPU (all processes)", *(fmt(b[s]["cpu_s"]) for s in SETTINGS), "", "")
        row(
            "overhead per sequence, 1 worker vs serial: wall, CPU",
            "",
            f"{res['overhead_per_sequence_pct']:+.1f} %, {res['overhead_per_sequence_cpu_pct']:+.1f} %",
            "",
            "",
            "< 5 %",
        )
    if args.part in ("all", "features"):
        f = res["features_matching"] = figures(stage_runs)
        w = res["feature_stage"] = figures(whole_runs)
        speed = f"{f['speedup']:.2f}x ({f['speedup_cpu_bound']:.2f}x)"
        row(
            f"features + matching, {n_views} views, wall",
            *(fmt(f[s]["wall_s"]) for s in SETTINGS),
            speed,
            ">= 1.6x",
        )
        row("features + matching, CPU (all processes)", *(fmt(f[s]["cpu_s"]) for s in SETTINGS), "", "")
        speed = f"{w['speedup']:.2f}x ({w['speedup_cpu_bound']:.2f}x)"
        row("whole feature stage (serial fits), wall", *(fmt(w[s]["wall_s"]) for s in SETTINGS), speed, "—")
    lines.append("")
    console.print(t)
    console.print(
        f"cluster start {res['cluster_1_start_s']:.1f} / {res['cluster_2_start_s']:.1f} s (not counted); "
        f"load average {load0[0]:.1f} -> {res['load_average']['end']:.1f} on 2 cores, autogroup {res['autogroup']}"
    )
    (ROOT / "benchmarks" / "results" / "batch.md").write_text("\n".join(lines))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
