"""crane_sim: inverse dynamics and control of rotary cranes executing a prescribed load motion.

The entry points of DESIGN.md: ``load_scenario(path)``, ``run(scenario) -> Results`` and
``Results.write(dir)``. The pipeline, one wing per stage (a lower wing never imports a higher one):
model ← inverse ← plan ← control ← io ← runner ← studies ← cli.

The names below are imported on first use (PEP 562, :mod:`crane_sim.lazy`), so ``import crane_sim`` (and the command
line's start) costs nothing until a name is needed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crane_sim.lazy import lazy_exports

_EXPORTS = {
    "CraneModel": "crane_sim.model",
    "CraneParameters": "crane_sim.model",
    "FlatnessSolver": "crane_sim.inverse",
    "HybridController": "crane_sim.control",
    "Plant": "crane_sim.control",
    "Results": "crane_sim.io",
    "Scenario": "crane_sim.io",
    "ServoOptions": "crane_sim.inverse",
    "ServoSolver": "crane_sim.inverse",
    "ServoSystem": "crane_sim.model",
    "load_scenario": "crane_sim.io",
    "run": "crane_sim.runner",
    "simulate": "crane_sim.control",
}
__all__ = [
    "CraneModel",
    "CraneParameters",
    "FlatnessSolver",
    "HybridController",
    "Plant",
    "Results",
    "Scenario",
    "ServoOptions",
    "ServoSolver",
    "ServoSystem",
    "load_scenario",
    "run",
    "simulate",
]

if TYPE_CHECKING:
    from crane_sim.control import HybridController, Plant, simulate
    from crane_sim.inverse import FlatnessSolver, ServoOptions, ServoSolver
    from crane_sim.io import Results, Scenario, load_scenario
    from crane_sim.model import CraneModel, CraneParameters, ServoSystem
    from crane_sim.runner import run


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
