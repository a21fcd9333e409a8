"""A Pinocchio model with one output point and an actuation map: what the servo solver needs.

Nothing here knows about cranes. Coordinates are in Pinocchio's order (``model.names[1:]``); the
equations of motion are, in the DESIGN.md sign convention (generalized control force +Bᵀu),

    M(q) v̇ + h(q, v) = Bᵀ u − diag(d) v + Jᵀ(q) F_ext                      (2.8)

with h = C(q, v) v + g(q) Pinocchio's nonlinear effects, d the generalized viscous damping and
F_ext a force on the output point. The output is the point's world position Φ(q) (3.1).
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import pinocchio as pin

from crane_sim.errors import CraneSimError


@dataclass(frozen=True, eq=False)
class ServoSystem:
    """An underactuated multibody system whose output point must follow a prescribed path.

    Attributes:
        model: Pinocchio model with all parameters applied (masses, armature, gravity).
        output_frame: name of the frame whose origin is the controlled output γ = Φ(q).
        actuation: B, shape (n_u, nv): the generalized control force is Bᵀ u (eq. 2.9).
        damping: generalized viscous damping coefficients d, shape (nv,): force −d ⊙ v.
        independent: indices (Pinocchio order) of the independent coordinates of the coordinate
            partitioning (4.2); the others are the dependent ones, whose block W must be regular.
        input_names: names of the entries of u.
        rest_guess_map: maps output positions γ0, (3,) or (3, N), and a pose solver or None to
            starting guesses of q for the rest state, (nv,) or (nv, N) (Pinocchio order); by
            default the midpoint of the joint limits.
    """

    model: pin.Model
    output_frame: str
    actuation: np.ndarray
    damping: np.ndarray
    independent: tuple[int, ...]
    input_names: tuple[str, ...]
    rest_guess_map: Callable[[np.ndarray, Callable | None], np.ndarray] | None = None

    def __post_init__(self) -> None:
        nv = self.model.nv
        if self.model.nq != nv:
            raise CraneSimError(
                f"model has nq = {self.model.nq} != nv = {nv}: only revolute and prismatic "
                "joints (one coordinate each) are supported"
            )
        if not self.model.existFrame(self.output_frame):
            raise CraneSimError(f"output frame {self.output_frame!r} is not in the model")
        if self.actuation.shape != (len(self.input_names), nv):
            raise CraneSimError(
                f"actuation map has shape {self.actuation.shape}, expected "
                f"({len(self.input_names)}, {nv})"
            )
        if self.damping.shape != (nv,):
            raise CraneSimError(f"damping has shape {self.damping.shape}, expected ({nv},)")
        n_out = 3
        if len(self.independent) != nv - n_out:
            raise CraneSimError(
                f"{len(self.independent)} independent coordinates given, expected "
                f"nv - 3 = {nv - n_out}"
            )

    @property
    def nv(self) -> int:
        """Number of generalized coordinates n."""
        return self.model.nv

    @functools.cached_property
    def coordinate_names(self) -> tuple[str, ...]:
        """Joint (= coordinate) names in Pinocchio order."""
        return tuple(self.model.names[1:])

    @property
    def dependent(self) -> tuple[int, ...]:
        """Indices of the dependent coordinates of (4.2), in Pinocchio order."""
        return tuple(i for i in range(self.nv) if i not in self.independent)

    def rest_guess(self, gamma0: np.ndarray, newton: Callable | None = None) -> np.ndarray:
        """Starting guess of q for the rest state holding the output at ``gamma0``.

        ``gamma0`` is one position (3,) or several (3, N); the guess is (nv,) or (nv, N).
        ``newton`` is passed to ``rest_guess_map`` (a compiled pose solver it may use).
        """
        gamma0 = np.asarray(gamma0, dtype=float)
        if self.rest_guess_map is not None:
            return np.asarray(self.rest_guess_map(gamma0, newton), dtype=float)
        lower, upper = self.model.lowerPositionLimit, self.model.upperPositionLimit
        middle = np.where(np.isfinite(lower) & np.isfinite(upper), 0.5 * (lower + upper), 0.0)
        return middle if gamma0.ndim == 1 else np.repeat(middle[:, None], gamma0.shape[1], axis=1)

    @property
    def output_frame_id(self) -> int:
        """Pinocchio frame index of the output point."""
        return self.model.getFrameId(self.output_frame)


Value = TypeVar("Value")


def per_system(function: Callable[[ServoSystem], Value]) -> Callable[[ServoSystem], Value]:
    """``function(system)`` memoised per system, weakly (an entry goes with its system).

    For what follows from a system alone (its structure, π, its coordinates): a system's model
    must not change once it has been used.
    """
    cache: weakref.WeakKeyDictionary[ServoSystem, Value] = weakref.WeakKeyDictionary()

    @functools.wraps(function)
    def memoised(system: ServoSystem) -> Value:
        try:
            return cache[system]
        except KeyError:
            value = cache[system] = function(system)
            return value

    return memoised


def mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """M(q), armature included: Pinocchio's CRBA fills the upper triangle, mirrored here."""
    mass = pin.crba(model, data, q)
    return np.triu(mass) + np.triu(mass, 1).T


class SystemEvaluator:
    """Numeric M, h, Φ, C = ∂Φ/∂q and Ċq̇ of a :class:`ServoSystem` from Pinocchio.

    Holds one ``pin.Data``; not thread-safe. All arrays in Pinocchio coordinate order.
    """

    def __init__(self, system: ServoSystem) -> None:
        self.system = system
        self._data = system.model.createData()
        self._frame = system.output_frame_id

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) of (2.8), armature included (Pinocchio CRBA, symmetrised)."""
        return mass_matrix(self.system.model, self._data, q)

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """h(q, v) = C(q, v) v + g(q): Coriolis, centrifugal and gravity forces (d − f of 2.8)."""
        return pin.nonLinearEffects(self.system.model, self._data, q, v).copy()

    def output_position(self, q: np.ndarray) -> np.ndarray:
        """Φ(q): world position of the output point (eq. 2.7 for the crane's load)."""
        pin.framesForwardKinematics(self.system.model, self._data, q)
        return self._data.oMf[self._frame].translation.copy()

    def output_jacobian(self, q: np.ndarray) -> np.ndarray:
        """C(q) = ∂Φ/∂q, shape (3, nv) (eq. 3.2)."""
        model, data = self.system.model, self._data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, self._frame, pin.LOCAL_WORLD_ALIGNED)
        return jac[:3].copy()

    def output_bias_acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Ċ(q, v) q̇: the output acceleration at zero q̈ (so ξ = γ̈_d − Ċq̇ in 3.2)."""
        model, data = self.system.model, self._data
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        acc = pin.getFrameClassicalAcceleration(model, data, self._frame, pin.LOCAL_WORLD_ALIGNED)
        return acc.linear.copy()

    def inverse_dynamics(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, output_force: np.ndarray | None = None
    ) -> np.ndarray:
        """Generalized force Bᵀu needed for (q, v, a): M a + h + d ⊙ v − Cᵀ F_ext (Pinocchio RNEA)."""
        tau = pin.rnea(self.system.model, self._data, q, v, a) + self.system.damping * v
        if output_force is not None:
            tau -= self.output_jacobian(q).T @ output_force
        return tau
