"""The Dask engine of the batch jobs: a real cluster of separate processes on
the loopback gives the serial run's records; dead workers and failing tasks
are retried and reported."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import pytest

from centroidal_lpg.experiments.debris import DebrisTiming
from centroidal_lpg.experiments.debris_run import DebrisConfig, read_records, run_debris
from centroidal_lpg.experiments.engine import EngineReport, run_tasks

SHORT = DebrisConfig(stones=2, intervals_per_second=5.0, with_ik=False,
                     timing=DebrisTiming(swing=0.8, support=0.4, initial=0.4, final=0.6))
"""Centroidal only: the whole-body IK's numbers are not bitwise reproducible
across processes (one of the 12 plans of this sweep had its CoM RMS 1e-13
apart between the cluster and the serial run), the OCP's are."""
TIMING_FIELDS = ("solve_s", "setup_s", "check_s")
"""Wall times: the only fields of a record that depend on the machine's load."""
DASK = Path(sys.executable).with_name("dask")


def _without_timings(record: dict) -> dict:
    results = {name: {key: value for key, value in result.items() if key not in TIMING_FIELDS}
               for name, result in record["results"].items()}
    return {**record, "results": results}


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[str]:
    """A scheduler and two single-threaded workers, each its own process on 127.0.0.1."""
    scheduler_file = tmp_path / "scheduler.json"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    common = ["--no-dashboard", "--host", "127.0.0.1", "--scheduler-file", str(scheduler_file)]
    processes = [subprocess.Popen([str(DASK), "scheduler", "--port", "0", *common], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60.0
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        for name in ("worker-a", "worker-b"):
            processes.append(subprocess.Popen([str(DASK), "worker", "--nthreads", "1", "--name", name, *common],
                                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            process.wait(timeout=30)


@pytest.mark.slow
def test_a_four_crossing_sweep_on_a_cluster_gives_the_serial_records(tmp_path, cluster):
    assert cluster.startswith("tcp://127.0.0.1:")
    reports: list[EngineReport] = []
    distributed = run_debris(2, tmp_path / "cluster" / "records.jsonl", SHORT, address=cluster, progress=False,
                             on_report=reports.append)
    serial = run_debris(2, tmp_path / "serial" / "records.jsonl", SHORT, workers=0, progress=False)
    assert reports[0].engine == "dask" and reports[0].workers == 2
    assert reports[0].completed == 4 and not reports[0].failed
    assert [(r["set"], r["seed"]) for r in distributed] == [(r["set"], r["seed"]) for r in serial]
    assert any(result["ocp_success"] for r in serial for result in r["results"].values())
    assert [_without_timings(r) for r in distributed] == [_without_timings(r) for r in serial]
    # the solutions were written by this process, whichever worker solved them
    names = sorted(p.name for p in (tmp_path / "cluster" / "debris_solutions").rglob("*.npz"))
    assert names and names == sorted(p.name for p in (tmp_path / "serial" / "debris_solutions").rglob("*.npz"))
    # resumable: a second run on the same records file has nothing to do
    again: list[EngineReport] = []
    run_debris(2, tmp_path / "cluster" / "records.jsonl", SHORT, address=cluster, progress=False,
               on_report=again.append)
    assert again[0].submitted == 0 and len(read_records(tmp_path / "cluster" / "records.jsonl")) == 4


@pytest.mark.slow
def test_a_dead_worker_is_retried_and_a_failing_task_reported(tmp_path):
    marker = tmp_path / "died"

    def task(item: int, marker: str) -> int:
        if item == 3 and not Path(marker).exists():  # this worker dies, once
            Path(marker).write_text("died")
            os._exit(1)
        if item == 5:
            raise RuntimeError("always fails")
        return item * item

    results: dict[int, int] = {}
    report = run_tasks(task, list(range(8)), [f"square-{i}" for i in range(8)], results.__setitem__, workers=2,
                       retries=2, progress=False, marker=str(marker))
    assert marker.is_file()
    assert results == {i: i * i for i in range(8) if i != 5}
    assert report.engine == "dask-local" and report.completed == 7 and report.submitted == 8
    assert [f.key for f in report.failed] == ["square-5"] and "always fails" in report.failed[0].error
    assert report.retried["square-3"] >= 1 and report.retried["square-5"] >= 2


def test_the_serial_engine_runs_in_order_in_this_process():
    seen: list[tuple[int, int]] = []
    report = run_tasks(lambda item, offset: item + offset, [1, 2, 3], ["a", "b", "c"],
                       lambda item, result: seen.append((item, result)), workers=0, progress=False, offset=10)
    assert seen == [(1, 11), (2, 12), (3, 13)] and report.engine == "serial" and report.completed == 3
    with pytest.raises(ValueError):
        run_tasks(abs, [1, 2], ["same", "same"], lambda item, result: None, workers=0, progress=False)
