"""The rotary crane of Fig. 1: URDF -> Pinocchio model with the paper's parameters applied.

Coordinates are exposed in the paper's order q = [φ, s, l, θ1, θ2] (DESIGN.md); Pinocchio's chain
order is [φ, s, θ1, θ2, l]. The map between the two is built from the joint *names*.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from crane_sim.errors import ScenarioError
from crane_sim.model.parameters import CraneParameters
from crane_sim.model.system import ServoSystem, SystemEvaluator

PAPER_COORDINATES = ("phi", "s", "l", "theta1", "theta2")
"""Coordinate names in the paper's order (section 2); they are also the URDF joint names."""
INPUT_NAMES = ("M_b", "F", "M_w")
"""Control inputs u = [M_b, F, M_w] (section 2)."""
INDEPENDENT_COORDINATES = ("phi", "s")
"""Independent coordinates of the partitioning (4.2); l, θ1, θ2 are the dependent ones."""
LOAD_FRAME = "load"
TROLLEY_FRAME = "trolley"
BRIDGE_JOINT, TROLLEY_JOINT, HOIST_JOINT = "phi", "s", "l"


def _point_mass_inertia(mass: float, inertia: pin.Inertia) -> pin.Inertia:
    """The body inertia with its mass (and rotational inertia, proportionally) set to ``mass``."""
    scale = mass / inertia.mass if inertia.mass > 0 else 0.0
    return pin.Inertia(mass, inertia.lever.copy(), inertia.inertia * scale)


def _with_axis_inertia(axis_inertia: float, inertia: pin.Inertia) -> pin.Inertia:
    """The body inertia rescaled so its moment of inertia about the joint's z axis is ``axis_inertia``."""
    lever = inertia.lever
    steiner = inertia.mass * (lever[0] ** 2 + lever[1] ** 2)
    rotational = inertia.inertia.copy()
    rotational[2, 2] = axis_inertia - steiner
    if rotational[2, 2] < 0:
        raise ScenarioError(
            f"crane.bridge_inertia = {axis_inertia} is below the bridge mass's own share "
            f"{steiner:.6g} kg m^2 about the slewing axis"
        )
    return pin.Inertia(inertia.mass, lever.copy(), rotational)


def _build_model(params: CraneParameters) -> pin.Model:
    """Load the URDF and apply the parameter overrides; the single path from file to model."""
    try:
        model = pin.buildModelFromUrdf(str(params.urdf))
    except (RuntimeError, ValueError) as exc:
        raise ScenarioError(f"crane.urdf: cannot load {params.urdf}: {exc}") from exc
    missing = [name for name in PAPER_COORDINATES if not model.existJointName(name)]
    if missing or model.nv != len(PAPER_COORDINATES) or not model.existFrame(LOAD_FRAME):
        raise ScenarioError(
            f"crane.urdf: {params.urdf} must have exactly the joints {PAPER_COORDINATES} and a "
            f"link {LOAD_FRAME!r}; missing {missing}, nv = {model.nv}"
        )
    load_joint = model.frames[model.getFrameId(LOAD_FRAME)].parentJoint
    trolley_joint = model.getJointId(TROLLEY_JOINT)
    bridge_joint = model.getJointId(BRIDGE_JOINT)
    if load_joint != model.getJointId(HOIST_JOINT):
        raise ScenarioError(
            f"crane.urdf: the load link must be carried by the joint {HOIST_JOINT!r}"
        )
    model.inertias[load_joint] = _point_mass_inertia(params.load_mass, model.inertias[load_joint])
    model.inertias[trolley_joint] = _point_mass_inertia(
        params.trolley_mass, model.inertias[trolley_joint]
    )
    model.inertias[bridge_joint] = _with_axis_inertia(
        params.bridge_inertia, model.inertias[bridge_joint]
    )
    hoist_v = model.joints[model.getJointId(HOIST_JOINT)].idx_v
    model.armature[:] = 0.0
    model.armature[hoist_v] = params.winch_inertia / params.winch_radius**2
    model.gravity = pin.Motion(np.array([0.0, 0.0, -params.gravity]), np.zeros(3))
    return model


def _rest_guess(gamma0: np.ndarray, pin_index: np.ndarray) -> np.ndarray:
    """Rope vertical under the load: φ = atan2(y, x), s = r, l = −z, θ1 = θ2 = 0 (Pinocchio order)."""
    paper = np.array(
        [np.arctan2(gamma0[1], gamma0[0]), np.hypot(gamma0[0], gamma0[1]), -gamma0[2], 0, 0]
    )
    guess = np.empty(5)
    guess[pin_index] = paper
    return guess


@dataclass(frozen=True, eq=False)
class CraneModel:
    """The crane of Fig. 1 as a :class:`ServoSystem`, plus the paper-order view of its quantities.

    Build it with :meth:`from_parameters`. ``pin_index[i]`` is the Pinocchio index of the paper
    coordinate ``PAPER_COORDINATES[i]``, so ``q_pin[pin_index] == q_paper``.
    """

    params: CraneParameters
    system: ServoSystem
    pin_index: np.ndarray

    @classmethod
    def from_parameters(cls, params: CraneParameters | None = None) -> CraneModel:
        """Crane model from the URDF with ``params`` (paper data by default) applied."""
        params = params or CraneParameters()
        model = _build_model(params)
        pin_index = np.array([model.joints[model.getJointId(n)].idx_v for n in PAPER_COORDINATES])
        actuation = np.zeros((len(INPUT_NAMES), model.nv))
        actuation[0, pin_index[0]] = 1.0  # M_b on φ
        actuation[1, pin_index[1]] = 1.0  # F on s
        actuation[2, pin_index[2]] = 1.0 / params.winch_radius  # M_w / r_w on l, eq. (2.9)
        damping = np.zeros(model.nv)
        damping[pin_index[0]] = params.bridge_damping
        damping[pin_index[1]] = params.trolley_damping
        damping[pin_index[2]] = params.winch_damping / params.winch_radius**2
        system = ServoSystem(
            model=model,
            output_frame=LOAD_FRAME,
            actuation=actuation,
            damping=damping,
            independent=tuple(
                int(pin_index[PAPER_COORDINATES.index(n)]) for n in INDEPENDENT_COORDINATES
            ),
            input_names=INPUT_NAMES,
            rest_guess_map=lambda gamma: _rest_guess(gamma, pin_index),
        )
        return cls(params=params, system=system, pin_index=pin_index)

    # -- coordinate order ------------------------------------------------------------------------
    def to_pin(self, paper: np.ndarray) -> np.ndarray:
        """Reorder paper-order coordinates (first axis) into Pinocchio order."""
        paper = np.asarray(paper, dtype=float)
        out = np.empty_like(paper)
        out[self.pin_index] = paper
        return out

    def to_paper(self, pin_order: np.ndarray) -> np.ndarray:
        """Reorder Pinocchio-order coordinates (first axis) into the paper's order."""
        return np.asarray(pin_order, dtype=float)[self.pin_index]

    # -- numeric quantities in the paper's order -------------------------------------------------
    def evaluator(self) -> CraneEvaluator:
        """A numeric evaluator (own pin.Data) working in the paper's coordinate order."""
        return CraneEvaluator(self)

    @property
    def actuation_matrix(self) -> np.ndarray:
        """B of eq. (2.9) in paper order: [[1,0,0,0,0],[0,1,0,0,0],[0,0,1/r_w,0,0]]."""
        return self.system.actuation[:, self.pin_index]

    @property
    def damping_vector(self) -> np.ndarray:
        """Generalized damping [D_φ, D_s, D_α/r_w², 0, 0] (paper order), force −d ⊙ q̇ (2.1)."""
        return self.system.damping[self.pin_index]


class CraneEvaluator:
    """M(q), h(q, q̇), Φ(q), C(q), Ċq̇ of the crane in the paper's order, from Pinocchio."""

    def __init__(self, crane: CraneModel) -> None:
        self.crane = crane
        self._numeric = SystemEvaluator(crane.system)
        self._idx = crane.pin_index

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Generalized mass matrix M(q) of (2.8), winch rotor inertia included."""
        mass = self._numeric.mass_matrix(self.crane.to_pin(q))
        return mass[np.ix_(self._idx, self._idx)]

    def bias_forces(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """h(q, q̇) = d − f_gravity of (2.8): Coriolis, centrifugal and gravity forces."""
        return self._numeric.bias_forces(self.crane.to_pin(q), self.crane.to_pin(dq))[self._idx]

    def load_position(self, q: np.ndarray) -> np.ndarray:
        """Φ(q) = [x, y, z] of the load, eq. (2.7)."""
        return self._numeric.output_position(self.crane.to_pin(q))

    def load_jacobian(self, q: np.ndarray) -> np.ndarray:
        """C(q) = ∂Φ/∂q of eq. (3.2)/(3.3), shape (3, 5)."""
        return self._numeric.output_jacobian(self.crane.to_pin(q))[:, self._idx]

    def load_bias_acceleration(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Ċ q̇, so that the load acceleration is C q̈ + Ċ q̇ (eq. 3.2)."""
        return self._numeric.output_bias_acceleration(self.crane.to_pin(q), self.crane.to_pin(dq))
