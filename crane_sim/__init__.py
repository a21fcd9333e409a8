"""crane_sim: inverse dynamics and control of rotary cranes executing a prescribed load motion.

The entry points of DESIGN.md: ``load_scenario(path)``, ``run(scenario) -> Results`` and
``Results.write(dir)``. The pipeline, one wing per stage (a lower wing never imports a higher one):
model ← inverse ← plan ← control ← io ← runner ← studies ← cli.
"""

from crane_sim.control import HybridController, Plant, simulate
from crane_sim.inverse import FlatnessSolver, ServoOptions, ServoSolver
from crane_sim.io import Results, Scenario, load_scenario
from crane_sim.model import CraneModel, CraneParameters, ServoSystem
from crane_sim.runner import run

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
