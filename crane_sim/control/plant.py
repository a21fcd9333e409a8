"""The "real crane": forward dynamics of the URDF (Pinocchio ABA) with its own damping and wind.

    M(q) v̇ + h(q, v) = Bᵀu − d ⊙ v + Jᵀ(q) F_wind(t)        (2.8 with the perturbations of 6.3)

integrated under zero-order-hold control by classical RK4 with sub-steps. Generic over
:class:`~crane_sim.model.system.ServoSystem` (Pinocchio coordinate order).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from crane_sim.model.system import ServoSystem, mass_matrix

ForceFunction = Callable[[np.ndarray | float], np.ndarray]
"""Time(s) [s], scalar or (N,) -> force on the output point [N], shape (3, N) (world frame), as
:meth:`crane_sim.control.wind.GustWind.force` and :meth:`~crane_sim.control.wind.TableWind.force`."""


@dataclass(frozen=True)
class PlantOptions:
    """Integration settings: RK4 sub-steps per control step (Δt / substeps is the RK4 step)."""

    substeps: int = 10


class Plant:
    """Forward dynamics of a :class:`ServoSystem` with damping and an external force on its output."""

    def __init__(
        self,
        system: ServoSystem,
        output_force: ForceFunction | None = None,
        options: PlantOptions | None = None,
    ) -> None:
        self.system = system
        self.output_force = output_force
        self.options = options or PlantOptions()
        self._model = system.model
        self._data = system.model.createData()
        self._frame = system.output_frame_id
        self._actuation_t = system.actuation.T.copy()

    def generalized_force(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray
    ) -> np.ndarray:
        """Bᵀu − d ⊙ v + Jᵀ F_ext(t): every force on the system except inertia, Coriolis, gravity."""
        tau = self._actuation_t @ u - self.system.damping * v
        if self.output_force is not None:
            jac = pin.computeFrameJacobian(
                self._model, self._data, q, self._frame, pin.LOCAL_WORLD_ALIGNED
            )
            tau += jac[:3].T @ self.output_force(t)[:, 0]
        return tau

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """v̇ of (2.8) at (t, q, v) under the input u (Pinocchio ABA)."""
        return pin.aba(self._model, self._data, q, v, self.generalized_force(t, q, v, u)).copy()

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """State at t + dt with u held constant (zero-order hold), by RK4 sub-steps."""
        h = dt / self.options.substeps
        accel = self.acceleration
        for k in range(self.options.substeps):
            s = t + k * h
            a1 = accel(s, q, v, u)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = accel(s + 0.5 * h, q2, v2, u)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = accel(s + 0.5 * h, q3, v3, u)
            q4, v4 = q + h * v3, v + h * a3
            a4 = accel(s + h, q4, v4, u)
            q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        return q, v

    def output(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured output position Φ(q) and velocity C(q) v (the load's, for the crane)."""
        pin.forwardKinematics(self._model, self._data, q, v)
        placement = pin.updateFramePlacement(self._model, self._data, self._frame)
        velocity = pin.getFrameVelocity(
            self._model, self._data, self._frame, pin.LOCAL_WORLD_ALIGNED
        )
        return placement.translation.copy(), velocity.linear.copy()

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic (armature included) plus gravitational potential energy [J]."""
        mass = mass_matrix(self._model, self._data, q)
        return 0.5 * v @ mass @ v + pin.computePotentialEnergy(self._model, self._data, q)
