"""crane_sim: inverse dynamics and control of rotary cranes executing a prescribed load motion."""

from crane_sim.scenario import Scenario, load_scenario  # noqa: F401
