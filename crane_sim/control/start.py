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

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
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


START_IMPULSE_CAUSE = "the start impulse of the sideways initial offset"
"""How a limit violation inside the start window is named (the message, the sweeps' reason)."""


@dataclass(frozen=True)
class StartTransient:
    """The start window of a hybrid loop (5.2) whose load starts off its path across gravity.

    Attributes:
        offset: plant.initial_offset as given [m]; size: its |c_h| across gravity [m].
        beta: the gain β; dt: the control step Δt [s]; order: BDF-k's k.
        end: the window's last time [s] (its :func:`start_steps`).
        limit: the crane's limit (a [limits] key) the window uses most, leaving out those the
            feedforward already exceeds there; None when the crane has no other.
        peak, bound, unit: that limit's peak in the window, its bound and unit.
        use: peak / bound (bound / least tension for min_tension; inf: a slack rope).
        guard_use: the largest |u| / the input guard (CONTROL_DIVERGENCE_FACTOR × the
            feedforward's peak) in the window.
        exceeded: every such limit the window exceeds (the impulse's, not the feedforward's).
    """

    offset: tuple[float, ...]
    size: float
    beta: float
    dt: float
    order: int
    end: float
    limit: str | None
    peak: float | None
    bound: float | None
    unit: str
    use: float
    guard_use: float
    exceeded: tuple[str, ...] = ()

    @property
    def exceeds_limits(self) -> bool:
        """True when the impulse breaks a limit of the crane (the run goes on, and says so)."""
        return self.use > 1.0

    def caused(self, violation: dict[str, Any] | None) -> bool:
        """Whether a limit report's first ``violation`` is this impulse's: one of the limits it
        exceeds, first exceeded within the window."""
        return (
            violation is not None
            and violation["limit"] in self.exceeded
            and violation["time_s"] <= self.end
        )

    @property
    def allowed(self) -> float | None:
        """The largest |c_h| [m] within the crane's limits (the impulse is ∝ |c_h|), or None."""
        if self.limit is None or not math.isfinite(self.use) or self.use <= 0.0:
            return None
        return self.size / self.use

    def cause(self) -> str:
        """What a limit violation inside the window is: the words the run's message appends."""
        allowed = self.allowed
        within = (
            f"below about {allowed * 1e3:.2g} mm sideways it stays within the limits"
            if allowed is not None
            else "a smaller sideways offset keeps the rope taut"
        )
        return (
            f"{START_IMPULSE_CAUSE} (plant.initial_offset = {list(self.offset)}: "
            f"{self.size * 1e3:.3g} mm across gravity), which (5.2) answers from rest with an "
            f"impulse ∝ β|c|/Δt² over its first {start_steps(self.order)} steps (bdf{self.order}); "
            f"{within} at β = {self.beta:g}, Δt = {self.dt:g} s"
        )

    def to_dict(self) -> dict[str, Any]:
        """summary.json's "start_transient" (the use inf of a slack rope as None)."""
        allowed = self.allowed
        return {
            "offset_across_gravity_m": self.size,
            "window_end_s": self.end,
            "steps": start_steps(self.order),
            "limit": self.limit,
            "peak": self.peak,
            "bound": self.bound,
            "unit": self.unit,
            "use": self.use if math.isfinite(self.use) else None,
            "exceeds_limits": self.exceeds_limits,
            "allowed_offset_m": allowed,
            "guard_use": self.guard_use,
            "exceeded": list(self.exceeded),
        }
