"""Input and output: the scenario schema (TOML), Results (CSV/JSON), figures and the Rerun recording.

``plots`` (matplotlib) and ``rerun_log`` (rerun-sdk) are imported on their own, only where they are used.
"""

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
