"""Batches on a real dask.distributed ``LocalCluster`` of 2 worker processes, started once for the module
(``selfcal.batch.local_cluster``, as ``selfcal batch`` starts it) and passed as ``scheduler=``: 8 sequences
(conftest: 6 calibrate, a corrupt file fails, a still camera is refused); a worker killed mid-run; an
interrupted batch and its rerun; the command line; and one calibration's features and matches on the
cluster's executor, the same as serial.
"""

from __future__ import annotations

import _thread
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytest.importorskip("distributed")

import selfcal  # noqa: E402
from selfcal import cli  # noqa: E402
from selfcal.batch import local_cluster  # noqa: E402
from selfcal.pipeline.inputs import resolve_inputs  # noqa: E402
from selfcal.pipeline.options import CalibrateOptions  # noqa: E402
from selfcal.pipeline.progress import Progress  # noqa: E402
from selfcal.pipeline.stages import features  # noqa: E402

from .conftest import TRUE_FX  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    with local_cluster(2, dashboard_address=":0") as c:
        yield c


@pytest.fixture(scope="module")
def client(cluster):
    distributed = pytest.importorskip("distributed")
    with distributed.Client(cluster) as c:
        c.wait_for_workers(2, timeout=60)
        yield c


def _check(result, inputs):
    statuses = {r.name: r.status for r in result.records}
    assert statuses == inputs.expected
    for r in result.records:
        if r.status == "ok":
            assert r.method == "rotating" and r.fx == pytest.approx(TRUE_FX, rel=0.02), r
        else:
            assert r.reason and r.code, r


def test_batch_records_every_sequence(cluster, inputs, tmp_path):
    out = tmp_path / "out"
    result = selfcal.batch(inputs.all, out, scheduler=cluster.scheduler_address, progress=False)
    assert result.finished and not result.ok
    _check(result, inputs)
    assert result.counts == {"ok": 6, "refused": 1, "failed": 1}
    bad = next(r for r in result.records if r.name == "corrupt")
    assert bad.code == "input-error" and "corrupt.json" in bad.reason
    doc = json.loads((out / "summary.json").read_text())
    assert doc["finished"] and doc["counts"] == result.counts and len(doc["sequences"]) == 8
    assert len((out / "summary.csv").read_text().splitlines()) == 9
    page = (out / "index.html").read_text()
    assert page.count('/report.html">') == 6 and 'href="pan0/report.html"' in page
    assert all((out / name / "report.html").is_file() for name, s in inputs.expected.items() if s == "ok")


def _kill_a_busy_worker(client, killed: list) -> None:
    """Kill (SIGKILL) the process of the first worker seen running a sequence."""
    pids = client.run(os.getpid)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        busy = [w for w, tasks in client.processing().items() if tasks and w in pids]
        if busy:
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(pids[busy[0]])
            return
        time.sleep(0.02)


@pytest.mark.slow  # a batch of 8 sequences and a worker's restart: 24 s here (load ~13 on 2 cores)
def test_a_killed_worker_is_replaced_and_the_batch_finishes(cluster, client, inputs, tmp_path):
    killed: list = []
    watcher = threading.Thread(target=_kill_a_busy_worker, args=(client, killed), daemon=True)
    watcher.start()
    result = selfcal.batch(
        inputs.all, tmp_path / "out", scheduler=cluster.scheduler_address, progress=False, report=False
    )
    watcher.join(5)
    assert killed, "no worker was seen busy"
    assert result.finished
    _check(result, inputs)  # the killed worker's sequence was run again elsewhere
    client.wait_for_workers(2, timeout=60)  # the nanny started a new process
    assert killed[0] not in client.run(os.getpid).values()


def _interrupt_after_first(out, stop: threading.Event) -> None:
    """Ctrl-C (``interrupt_main``) once the summary lists a finished sequence."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not stop.is_set():
        try:
            if json.loads((out / "summary.json").read_text())["sequences"]:
                _thread.interrupt_main()
                return
        except (OSError, ValueError):  # not yet written
            pass
        time.sleep(0.01)


@pytest.mark.slow  # a batch and its rerun: 12 s here (load ~13 on 2 cores)
def test_an_interrupted_batch_reruns_what_is_left(cluster, client, inputs, tmp_path):
    out = tmp_path / "out"
    stop = threading.Event()
    watcher = threading.Thread(target=_interrupt_after_first, args=(out, stop), daemon=True)
    watcher.start()
    with pytest.raises(KeyboardInterrupt):
        selfcal.batch(inputs.all, out, scheduler=cluster.scheduler_address, progress=False, report=False)
    stop.set()
    first = json.loads((out / "summary.json").read_text())
    assert not first["finished"] and 1 <= len(first["sequences"]) < 8
    deadline = time.monotonic() + 60  # a cancelled sequence already running finishes on its worker
    while any(client.processing().values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    rerun = selfcal.batch(inputs.all, out, scheduler=cluster.scheduler_address, progress=False, report=False)
    assert rerun.finished
    _check(rerun, inputs)
    skipped = {r.name for r in rerun.records if r.skipped}
    finished_first = {r["name"] for r in first["sequences"] if r["status"] != "failed"}
    assert finished_first <= skipped  # complete: not run again
    assert len(skipped) < 7  # the rest was run (7 complete ones at most: the corrupt file always runs)


def test_command_line_with_a_manifest(cluster, inputs, tmp_path, capsys):
    m = tmp_path / "m.csv"
    m.write_text(f"input,name,threshold\n{inputs['pan1']},left,1.5\n{inputs['still']},,\n")
    code = cli.main(
        [
            "batch",
            str(m),
            "--out",
            str(tmp_path / "out"),
            "--scheduler",
            cluster.scheduler_address,
            "--json",
            "--no-report",
        ]
    )
    doc = json.loads(capsys.readouterr().out)
    assert code == 2  # one sequence refused
    assert [(s["name"], s["status"]) for s in doc["sequences"]] == [("left", "ok"), ("still", "refused")]
    assert doc["sequences"][0]["options"] == {"threshold": 1.5}


def test_features_and_matches_on_an_executor_are_the_serial_ones(client, inputs):
    source = resolve_inputs(inputs["imgs"])
    options = CalibrateOptions()
    serial = features.run(source, options, np.random.default_rng(0), Progress(False))
    parallel = features.run(source, options, np.random.default_rng(0), Progress(False), client.get_executor())
    assert len(serial.correspondences.keypoints) == 3
    for a, b in zip(serial.correspondences.keypoints, parallel.correspondences.keypoints, strict=True):
        np.testing.assert_array_equal(a, b)
    assert serial.matches.keys() == parallel.matches.keys() and len(serial.matches) == 3
    for key, m in serial.matches.items():
        assert len(m) > 50
        np.testing.assert_array_equal(m, parallel.matches[key])
    a = selfcal.calibrate(inputs["imgs"], progress=False)
    b = selfcal.calibrate(inputs["imgs"], progress=False, executor=client.get_executor())
    assert a.intrinsics == b.intrinsics and a.stddev == b.stddev


@pytest.mark.slow  # two command lines, each starting its own cluster: 126 s here (load ~13)
def test_ctrl_c_on_the_command_line_then_rerun(inputs, tmp_path):
    """Ctrl-C as a terminal sends it (SIGINT to every process of the command): exit 130, the cluster closed,
    the summary of what finished written; the same command again skips those and does the rest."""
    out = tmp_path / "out"
    argv = [
        sys.executable,
        "-m",
        "selfcal",
        "batch",
        *map(str, inputs.all),
        "--out",
        str(out),
        "--workers",
        "2",
    ]
    proc = subprocess.Popen(
        [*argv, "--quiet"], start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + 120
    while not (out / "summary.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "selfcal: interrupted" in err.decode() and "Traceback" not in err.decode()
    first = json.loads((out / "summary.json").read_text())
    assert not first["finished"] and first["sequences"]
    rerun = subprocess.run([*argv, "--json"], capture_output=True, timeout=300)
    assert rerun.returncode == 2  # the corrupt file fails, the still camera is refused
    doc = json.loads(rerun.stdout)
    assert doc["finished"] and {s["name"]: s["status"] for s in doc["sequences"]} == inputs.expected
    done_first = {s["name"] for s in first["sequences"] if s["status"] != "failed"}
    assert done_first <= {s["name"] for s in doc["sequences"] if s["skipped"]}
