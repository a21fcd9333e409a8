"""Studies: many runs of one base scenario on Dask — grids, Monte Carlo samples, their statistics.

- :mod:`.spec`: the sweep file (base, [grid], [sample]) -> :class:`Sweep`; :func:`load_sweep`
- :mod:`.sample`: the [sample] distributions, drawn reproducibly from the seed
- :mod:`.cases`: grid points × samples, counted before any is built, each validated
- :mod:`.worker`: one case on a worker, a failure as a result
- :mod:`.engine`: the Dask cluster (embedded LocalCluster or the user's scheduler)
- :mod:`.store`: each finished case on disk as it finishes; resume
- :mod:`.report`, :mod:`.figures`: percentiles, failures by reason, the worst case, the CDFs
- :mod:`.sweep`: :func:`run_sweep` and :func:`write_sweep`, what ``crane-sim sweep`` calls

The names below are imported on first use (:mod:`crane_sim.lazy`): the command line reads
:data:`MAX_CASES` for its help without loading the Dask side.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crane_sim.lazy import lazy_exports

if TYPE_CHECKING:
    from crane_sim.studies.cases import MAX_CASES
    from crane_sim.studies.engine import ClusterError
    from crane_sim.studies.spec import Sweep, load_sweep, resolve_sweep
    from crane_sim.studies.sweep import (
        CaseResult,
        SweepInterrupted,
        SweepResult,
        check_sweep_folder,
        format_report,
        run_sweep,
        write_sweep,
    )

_EXPORTS = {
    "MAX_CASES": "crane_sim.studies.cases",
    "CaseResult": "crane_sim.studies.sweep",
    "ClusterError": "crane_sim.studies.engine",
    "Sweep": "crane_sim.studies.spec",
    "SweepInterrupted": "crane_sim.studies.sweep",
    "SweepResult": "crane_sim.studies.sweep",
    "check_sweep_folder": "crane_sim.studies.sweep",
    "format_report": "crane_sim.studies.sweep",
    "load_sweep": "crane_sim.studies.spec",
    "resolve_sweep": "crane_sim.studies.spec",
    "run_sweep": "crane_sim.studies.sweep",
    "write_sweep": "crane_sim.studies.sweep",
}
__all__ = [
    "MAX_CASES",
    "CaseResult",
    "ClusterError",
    "Sweep",
    "SweepInterrupted",
    "SweepResult",
    "check_sweep_folder",
    "format_report",
    "load_sweep",
    "resolve_sweep",
    "run_sweep",
    "write_sweep",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
