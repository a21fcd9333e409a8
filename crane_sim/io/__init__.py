"""Input and output: the scenario schema (TOML), Results (CSV/JSON), figures and the Rerun recording.

``plots`` (matplotlib) and ``rerun_log`` (rerun-sdk) are imported on their own, only where they are used;
the scenario schema (which loads the crane model) and Results (numpy) on first use of their names
(:mod:`crane_sim.lazy`), so the command line's start imports neither.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crane_sim.lazy import lazy_exports

if TYPE_CHECKING:
    from crane_sim.io.results import Results
    from crane_sim.io.scenario import (
        ControlSpec,
        PlantSpec,
        Scenario,
        SolverSpec,
        TrajectorySpec,
        load_scenario,
        parse_scenario,
    )

_EXPORTS = {
    "ControlSpec": "crane_sim.io.scenario",
    "PlantSpec": "crane_sim.io.scenario",
    "Results": "crane_sim.io.results",
    "Scenario": "crane_sim.io.scenario",
    "SolverSpec": "crane_sim.io.scenario",
    "TrajectorySpec": "crane_sim.io.scenario",
    "load_scenario": "crane_sim.io.scenario",
    "parse_scenario": "crane_sim.io.scenario",
}
__all__ = [
    "ControlSpec",
    "PlantSpec",
    "Results",
    "Scenario",
    "SolverSpec",
    "TrajectorySpec",
    "load_scenario",
    "parse_scenario",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
