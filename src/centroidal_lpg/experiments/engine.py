"""Batch jobs on Dask distributed: local by default, a cluster by address.

``run_tasks`` maps a function over items on a Dask cluster: a LocalCluster
of worker processes on the loopback when no address is given (nothing to
start), or the scheduler at ``address`` (``tcp://host:port``) whose workers
run on any machine. Each item is one task, whose result must depend on the
item alone (seed it from the item), so the results do not depend on which
worker ran it, nor when. Results come back to this process in completion
order through ``on_result`` (the caller appends them to its records as they
arrive, which makes a job resumable). A task that raises is retried
``retries`` times; a task whose worker dies is rescheduled by the scheduler
(``distributed.scheduler.allowed-failures`` times). Both are reported
(``EngineReport.retried``), and a task that still fails is reported in
``EngineReport.failed`` with its error, never dropped silently: its item got
no result, so a resumed job runs it again.

``workers=0`` runs the tasks in this process, in order, without Dask (the
serial reference the distributed runs are compared with).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Set to 1 in the local workers: one task per core, no oversubscription."""


@dataclass(frozen=True)
class TaskFailure:
    """A task that failed after its retries.

    Attributes:
        key: The task's key.
        error: ``repr`` of its exception (``KilledWorker`` when its workers kept dying).
    """

    key: str
    error: str


@dataclass
class EngineReport:
    """What a ``run_tasks`` call did.

    Attributes:
        engine: ``dask-local`` (a LocalCluster), ``dask`` (a cluster by
            address) or ``serial``.
        address: The scheduler's address (empty for ``serial``).
        workers: Workers the scheduler had when the tasks were submitted.
        submitted: Tasks submitted.
        completed: Tasks whose result was handed to ``on_result``.
        failed: Tasks that failed after their retries.
        retried: Per task key, the attempts beyond the first: runs on a
            worker that died (the scheduler's ``suspicious`` count) plus
            retries after an exception.
        wall_s: Wall time from the submission to the last result [s].
    """

    engine: str
    address: str
    workers: int
    submitted: int = 0
    completed: int = 0
    failed: list[TaskFailure] = field(default_factory=list)
    retried: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0

    def summary(self) -> str:
        """One line for a log."""
        return (f"{self.engine} ({self.address or 'in process'}, {self.workers} workers): {self.completed} of "
                f"{self.submitted} tasks in {self.wall_s:.0f} s, {len(self.retried)} retried, "
                f"{len(self.failed)} failed" + "".join(f"\n  failed {f.key}: {f.error}" for f in self.failed))


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` single-threaded processes on 127.0.0.1, no dashboard."""
    from distributed import LocalCluster

    for name in THREAD_VARIABLES:  # the worker processes inherit them
        os.environ.setdefault(name, "1")
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None, silence_logs=50)  # the report names the failures


def run_tasks(function: Callable[..., Any], items: Sequence[Any], keys: Sequence[str],
              on_result: Callable[[Any, Any], None], *, address: str | None = None, workers: int = 2,
              retries: int = 2, progress: bool = True, description: str = "tasks",
              **constants: Any) -> EngineReport:
    """``function(item, **constants)`` for every item, on a Dask cluster.

    Args:
        function: Module-level function (the workers import it); its result
            must be picklable.
        items: The tasks' inputs.
        keys: One unique key per item (Dask task keys: what the report names).
        on_result: Called here with (item, result) as each task finishes.
        address: Scheduler address (``tcp://host:port``); None: a LocalCluster
            of ``workers`` processes on the loopback, closed at the end.
        workers: Local worker processes (ignored with ``address``); 0 runs
            the tasks serially in this process.
        retries: Re-runs of a task that raised.
        progress: Show a tqdm bar.
        description: The bar's label.
        **constants: Keyword arguments of every call (sent once per task).

    Returns:
        The report; the failed tasks are in it, not raised.
    """
    from tqdm import tqdm

    if len(set(keys)) != len(keys) or len(keys) != len(items):
        raise ValueError("run_tasks needs one unique key per item")
    bar = tqdm(total=len(items), desc=description, unit="task", disable=not progress)
    start = time.perf_counter()
    if address is None and workers == 0:
        report = EngineReport("serial", "", 0, submitted=len(items))
        for item in items:
            on_result(item, function(item, **constants))
            report.completed += 1
            bar.update(1)
        bar.close()
        report.wall_s = time.perf_counter() - start
        return report
    from distributed import Client, as_completed

    cluster = local_cluster(workers) if address is None else None
    try:
        with Client(cluster if cluster is not None else address) as client:
            report = EngineReport("dask-local" if cluster is not None else "dask", client.scheduler.address,
                                  len(client.scheduler_info(n_workers=-1)["workers"]), submitted=len(items))
            by_key = dict(zip(keys, items))
            futures = client.map(function, items, key=list(keys), retries=retries, pure=False, **constants)
            for future in as_completed(futures):
                try:
                    # waits if the result was lost with its worker after it finished: the
                    # scheduler computes it again (seen: a worker died holding it)
                    result = future.result()
                except Exception as error:  # the task's own, or KilledWorker: reported, not raised
                    report.failed.append(TaskFailure(str(future.key), repr(error)))
                else:
                    on_result(by_key[future.key], result)
                    report.completed += 1
                bar.update(1)
            report.retried = client.run_on_scheduler(_attempts, keys=list(keys), retries=retries)
            del futures
    finally:
        bar.close()
        if cluster is not None:
            cluster.close()
    report.wall_s = time.perf_counter() - start
    return report


def _attempts(keys: list[Hashable], retries: int, dask_scheduler=None) -> dict[str, int]:
    """On the scheduler: the extra attempts of each task that had any."""
    extra = {}
    for key in keys:
        task = dask_scheduler.tasks.get(key)
        if task is None:
            continue
        count = task.suspicious + (retries - task.retries)
        if count:
            extra[str(key)] = int(count)
    return extra
