"""The Dask engine of a sweep: a cluster to run on, cases streamed to it, outcomes as they finish.

:func:`dask_cluster` opens either an embedded ``LocalCluster`` of ``workers`` processes (one thread
each) or a client of a cluster the user started (``dask scheduler``; ``dask worker tcp://H:P
--nthreads 1``). :func:`run_cases` keeps a bounded window of cases submitted (so a sweep of a million
cases never sits in memory at once) and hands every outcome to a callback the moment it arrives.

Lost workers: Dask moves the cases of a dead worker to the others. A case whose worker dies every
time is given up after :data:`ALLOWED_FAILURES` deaths (the embedded cluster's setting; a user's
scheduler has its own ``distributed.scheduler.allowed-failures``, 3 by default) and becomes a
failed outcome ("worker died"), not an endless retry.

Same numbers either way: a case is the same scenario run by the same code, and the workers of a
user's cluster must run the same crane_sim as the client (:func:`check_workers`).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import signal
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.errors import CraneSimError
from crane_sim.studies.worker import CaseOutcome, CaseTask, case_figures, run_case

__all__ = ["ALLOWED_FAILURES", "Cluster", "ClusterError", "dask_cluster", "run_cases"]

ALLOWED_FAILURES = 2
"""Deaths of a worker while running a case after which the embedded cluster gives it up."""
SINGLE_THREADED = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""The workers' BLAS/OpenMP run single-threaded: N workers on N cores, each with a multi-threaded
BLAS, oversubscribe the cores (measured on 2 cores: every case ran twice as slowly as alone)."""
CONNECT_TIMEOUT_S = 10


class ClusterError(CraneSimError):
    """The Dask cluster cannot be reached or used (or its workers run another crane_sim)."""


@dataclass(frozen=True)
class Cluster:
    """An open Dask client and what the report says about it.

    Attributes:
        client: the ``distributed.Client``.
        workers: number of worker threads when the sweep started.
        address: the scheduler's address.
        dashboard: the dashboard's URL, or None (no bokeh, or the scheduler has none).
        embedded: True for the LocalCluster started for this sweep.
    """

    client: Any
    workers: int
    address: str
    dashboard: str | None
    embedded: bool


def code_identity() -> str:
    """A hash of the crane_sim sources this process runs (compared between client and workers)."""
    import crane_sim

    package = Path(crane_sim.__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(p for p in package.rglob("*") if p.suffix in (".py", ".c")):
        digest.update(str(path.relative_to(package)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def check_workers(client: Any) -> None:
    """Every worker must run the client's crane_sim, else the results could differ."""
    mine = code_identity()
    try:
        theirs = client.run(code_identity)
    except Exception as exc:  # ImportError on the worker: crane_sim not installed there
        raise ClusterError(f"the Dask workers cannot run crane_sim: {exc}") from exc
    other = sorted(address for address, identity in theirs.items() if identity != mine)
    if other:
        raise ClusterError(
            f"Dask worker {other[0]} runs other crane_sim sources than this client "
            f"({len(other)} of {len(theirs)} workers): install the same crane_sim on every worker"
        )


def _dashboard(client: Any) -> str | None:
    with contextlib.suppress(Exception):
        import bokeh  # noqa: F401  (the dashboard needs it)

        return client.dashboard_link
    return None


@contextlib.contextmanager
def dask_cluster(workers: int | None = None, scheduler: str | None = None) -> Iterator[Cluster]:
    """A Dask client: of a new LocalCluster of ``workers`` processes, or of ``scheduler``.

    Closing it stops the embedded cluster's workers (within about a second, running cases or not).

    Raises:
        ClusterError: the scheduler cannot be reached, has no workers, or its workers run
            another crane_sim.
    """
    import dask
    from distributed import Client, LocalCluster

    quiet = {"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc
        try:
            nthreads = sum(client.nthreads().values())
            if nthreads == 0:
                raise ClusterError(
                    f"the Dask scheduler at {scheduler} has no workers: start some with "
                    f"'dask worker {scheduler} --nthreads 1'"
                )
            check_workers(client)
            yield Cluster(client, nthreads, scheduler, _dashboard(client), embedded=False)
        finally:
            client.close(timeout=2)
        return
    count = workers or os.cpu_count() or 1
    with dask.config.set(quiet):
        cluster = LocalCluster(
            n_workers=count,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.CRITICAL,
            env=SINGLE_THREADED,
            preload=["crane_sim.studies.worker"],  # its dask_setup: workers ignore Ctrl-C
        )
    try:
        client = Client(cluster)
        address = cluster.scheduler_address
        yield Cluster(client, count, address, _dashboard(client), embedded=True)
    except BaseException:
        _stop_now(cluster)  # Ctrl-C, an error: do not wait for the running cases
        raise
    finally:
        client.close(timeout=1)
        with contextlib.suppress(TimeoutError, OSError, RuntimeError):
            cluster.close(timeout=2)


def _stop_now(cluster: Any) -> None:
    """Kill the embedded cluster's worker processes (a running case may take seconds to end)."""
    for nanny in list(cluster.workers.values()):
        with contextlib.suppress(Exception):
            nanny.close_gracefully()  # the nanny must not start a new worker in its place
            if nanny.pid:
                os.kill(nanny.pid, signal.SIGKILL)


def _killed(task: CaseTask, exc: BaseException) -> CaseOutcome:
    return CaseOutcome(
        index=task.index,
        case_id=task.case_id,
        status=(
            "failed: worker died: every worker process that ran this case died "
            f"({type(exc).__name__}; Dask gave it up after its allowed failures)"
        ),
        failure_time=None,
        figures=case_figures({}),
        samples=0,
        controller_step_us=None,
        wall_time=0.0,
    )


def run_cases(
    cluster: Cluster,
    tasks: Iterator[CaseTask],
    on_done: Callable[[CaseOutcome], None],
    key_prefix: str,
) -> None:
    """Run ``tasks`` on the cluster, calling ``on_done`` with each outcome as it arrives.

    At most about two cases per worker thread are submitted at a time; the next one is submitted
    as each finishes. A KeyboardInterrupt cancels what is submitted and propagates.
    """
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    client = cluster.client
    window = max(2 * cluster.workers, 2)
    submitted: dict[str, CaseTask] = {}
    running = as_completed()

    def submit_next() -> None:
        task = next(tasks, None)
        if task is not None:
            key = f"{key_prefix}-{task.index}"
            submitted[key] = task
            running.add(client.submit(run_case, task, key=key, retries=0))

    try:
        for _ in range(window):
            submit_next()
        for future in running:
            task = submitted.pop(future.key)
            try:
                outcome = future.result()
            except KilledWorker as exc:
                outcome = _killed(task, exc)
            except Exception as exc:  # the cluster went away: cancelled, lost connection
                raise ClusterError(
                    f"case {task.case_id} did not come back from the cluster: "
                    f"{type(exc).__name__}: {exc}"
                ) from exc
            future.release()
            on_done(outcome)
            submit_next()
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(list(running.futures), force=True)
        raise
