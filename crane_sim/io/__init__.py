"""Input and output: the scenario schema (TOML), Results (CSV/JSON), figures and the Rerun recording.

``plots`` (matplotlib) and ``rerun_log`` (rerun-sdk) are imported on their own, only where they are used;
the scenario schema (which loads the crane model) and Results (numpy) on first use of their names, so
the command line's start imports neither.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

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


def __getattr__(name: str) -> Any:
    if name not in __all__:
        raise AttributeError(f"module 'crane_sim.io' has no attribute {name!r}")
    if name == "Results":
        from crane_sim.io.results import Results

        return Results
    from crane_sim.io import scenario

    return getattr(scenario, name)
