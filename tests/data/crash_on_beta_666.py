"""Worker preload of the cluster tests (dask worker --preload): a case with β = 666 kills its worker.

It stands for a case that crashes the process every time (a segfault in a native library, the
kernel's OOM killer): Dask retries it on another worker, and the sweep must report it as failed
instead of retrying it forever.
"""

import os

import crane_sim.studies.worker as worker

KILLER_BETA = 666.0
# dask imports a preload file twice (nanny and worker): keep the first, unpatched function
_run_case = getattr(worker, "unpatched_run_case", worker.run_case)
worker.unpatched_run_case = _run_case


def run_case(task):
    control = task.scenario.control
    if control is not None and control.beta == KILLER_BETA:
        os._exit(17)
    return _run_case(task)


worker.run_case = run_case
