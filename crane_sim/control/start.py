"""The start transient of the hybrid loop (5.2) when the load starts off its path horizontally.

The controller's inverse model starts at rest on γ_d(0) (rope vertical). If the plant's load
starts a distance c_h across gravity off γ_d(0), (5.2) asks that model at t_0 for the load
acceleration −β c_h across the rope (ċ = 0 at rest). That acceleration is g' tanθ of the rope's
swing θ, g' = g − β c_z the vertical pull left to the rope of a load also asked to fall at β c_z
(c_z its height off γ_d(0); 0.5 m at β = 10 halves g'), a state the inputs reach only through θ̈
(the swing is not actuated: across the rope the load is a flat output of relative degree 4): so
θ has to jump to atan(β|c_h|/g') within a step, and the carriers' inputs answer with an impulse
≈ m_c l β|c_h| / (g' (a₀ Δt)²) (m_c the carrier's mass, l the model's rope, a₀ the BDF-k leading
coefficient; γ ∫c adds γ c Δt to each β c), a doublet that rings over the 2k steps of BDF-k's
second difference of a step. It grows without bound as Δt → 0: the discretisation's answer to an
inconsistent start, not a divergence of the loop. A vertical offset has none: the hoist acts
along the rope (section 6.3 answers its 0.5 m with "an abrupt change in M_w").
"""

from __future__ import annotations

import numpy as np

from crane_sim.control.plant import Plant

HORIZONTAL_OFFSET_TOL_M = 1e-9
"""A start offset across gravity below this [m] is round-off (the plant's rest state on γ_d(0))."""


def across_gravity(plant: Plant, vector: np.ndarray) -> np.ndarray:
    """The part of ``vector`` (3,) perpendicular to the plant's gravity."""
    down = np.asarray(plant.system.model.gravity.linear, dtype=float)
    down = down / np.linalg.norm(down)
    return vector - (vector @ down) * down


def start_steps(order: int) -> int:
    """Control steps of the start impulse under BDF-``order``: 2k (the support of BDF-k's second
    difference of a step in the swing angle) + 1 (the plant's answer to the last of them)."""
    return 2 * order + 1


def start_offset(plant: Plant, order: int | None, error: np.ndarray, i: int) -> float:
    """|c_h| [m] of the first sample's load ``error`` if step ``i`` of a loop whose controller
    runs BDF-``order`` (None: open loop, no impulse) is within its start impulse, else 0."""
    if order is None or i >= start_steps(order):
        return 0.0
    size = float(np.linalg.norm(across_gravity(plant, error)))
    return size if size > HORIZONTAL_OFFSET_TOL_M else 0.0
