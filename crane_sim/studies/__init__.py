"""Studies: many runs of one base scenario, a grid of dotted scenario keys, one CSV row per case.

Gain studies (Figs. 7 and 10) and robustness sweeps; ``crane-sim sweep`` is its command line.
"""

from crane_sim.studies.sweep import (
    CaseResult,
    Sweep,
    SweepResult,
    format_table,
    load_sweep,
    resolve_sweep,
    run_sweep,
    write_sweep,
)

__all__ = [
    "CaseResult",
    "Sweep",
    "SweepResult",
    "format_table",
    "load_sweep",
    "resolve_sweep",
    "run_sweep",
    "write_sweep",
]
