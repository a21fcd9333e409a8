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
        force = self._force_at(np.array([t]))
        return self._generalized_force(q, v, u, None if force is None else force[:, 0])

    def _force_at(self, times: np.ndarray) -> np.ndarray | None:
        """F_ext at each of ``times`` (3, N), or None without an external force."""
        return None if self.output_force is None else self.output_force(times)

    def _generalized_force(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray, force: np.ndarray | None
    ) -> np.ndarray:
        """:meth:`generalized_force` with F_ext (3,) given (None: none)."""
        tau = self._actuation_t @ u - self.system.damping * v
        if force is not None:
            jac = pin.computeFrameJacobian(
                self._model, self._data, q, self._frame, pin.LOCAL_WORLD_ALIGNED
            )
            tau += jac[:3].T @ force
        return tau

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """v̇ of (2.8) at (t, q, v) under the input u (Pinocchio ABA)."""
        return pin.aba(self._model, self._data, q, v, self.generalized_force(t, q, v, u)).copy()

    def _aba(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray, force: np.ndarray | None
    ) -> np.ndarray:
        """:meth:`acceleration` with the external force F_ext (3,) given (None: none)."""
        tau = self._generalized_force(q, v, u, force)
        return pin.aba(self._model, self._data, q, v, tau).copy()

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """State at t + dt with u held constant (zero-order hold), by RK4 sub-steps.

        The external force is evaluated once per step at every stage time (the sub-steps' starts
        s, midpoints s + h/2 and ends s + h), in one vectorised call.
        """
        substeps = self.options.substeps
        h = dt / substeps
        starts = t + np.arange(substeps) * h
        forces = self._force_at(np.concatenate([starts, starts + 0.5 * h, starts + h]))
        accel = self._aba
        for k in range(substeps):
            begin, middle, end = (
                (None, None, None)
                if forces is None
                else (forces[:, k], forces[:, substeps + k], forces[:, 2 * substeps + k])
            )
            a1 = accel(q, v, u, begin)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = accel(q2, v2, u, middle)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = accel(q3, v3, u, middle)
            q4, v4 = q + h * v3, v + h * a3
            a4 = accel(q4, v4, u, end)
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
