"""The wind force on the load of a run, at its samples, from the scenario its summary holds.

The paper's Fig. 8 draws this force profile; the figures and the Rerun recording take it from
here, so a run folder read back (``crane-sim compare``) has it too, without a CSV column.
"""

from __future__ import annotations

import numpy as np

from crane_sim.control.wind import parse_wind
from crane_sim.io.results import Results

__all__ = ["wind_force"]


def wind_force(results: Results) -> np.ndarray | None:
    """F_ext(t_i) [N] on the load at every sample, shape (3, N), world frame; None without wind."""
    plant = (results.summary.get("scenario") or {}).get("plant") or {}
    if not plant.get("wind"):
        return None
    return parse_wind(plant["wind"]).force(results.t)
