"""crane_sim: inverse dynamics and control of rotary cranes executing a prescribed load motion.

The entry points of DESIGN.md: ``load_scenario(path)``, ``run(scenario) -> Results`` and
``Results.write(dir)``.
"""

from crane_sim.results import Results
from crane_sim.runner import run
from crane_sim.scenario import Scenario, load_scenario

__all__ = ["Results", "Scenario", "load_scenario", "run"]
