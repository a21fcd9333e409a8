"""A crane from its URDF: the pin.Model with the scenario's overrides applied, its inputs and limits.

The URDF is the truth (masses, inertias, damping, limits, the inputs of its transmissions); a
scenario key replaces a value only where it is given, and :attr:`CraneModel.values` records each
physical value used and where it came from. Coordinates are exposed in crane order
[carrier 1, carrier 2, hoist, swing 1, swing 2] (:mod:`crane_sim.model.roles`; the paper's
q = [φ, s, l, θ1, θ2] for the rotary crane); Pinocchio's chain order may differ, and the map between
the two is built from the joint *names*.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from crane_sim.errors import ScenarioError
from crane_sim.model.kinematics import Newton, RopeKinematics
from crane_sim.model.parameters import CraneParameters, check_override
from crane_sim.model.roles import CraneInput, CraneRoles, check_overrides, crane_roles
from crane_sim.model.system import ServoSystem, SystemEvaluator
from crane_sim.model.urdf import file_stamp

__all__ = ["DEFAULT_GRAVITY", "CraneEvaluator", "CraneModel", "JointLimits", "PhysicalValue"]

DEFAULT_GRAVITY = 9.81
"""g [m/s²] when the scenario gives none (the paper's value; a URDF has no gravity)."""


@dataclass(frozen=True)
class PhysicalValue:
    """A value the model uses, its SI unit and where it came from ("URDF", "scenario (...)", ...)."""

    value: float
    unit: str
    source: str


@dataclass(frozen=True)
class JointLimits:
    """The URDF ``<limit>`` of a joint: position range, |velocity| and |effort| bounds (SI)."""

    lower: float
    upper: float
    velocity: float
    effort: float


def _scaled_mass(mass: float, inertia: pin.Inertia) -> pin.Inertia:
    """The body inertia with its mass (and rotational inertia, proportionally) set to ``mass``."""
    scale = mass / inertia.mass if inertia.mass > 0 else 0.0
    return pin.Inertia(mass, inertia.lever.copy(), inertia.inertia * scale)


def _axis_moment(inertia: pin.Inertia, axis: np.ndarray) -> float:
    """Moment of inertia about the joint axis through the joint origin (Steiner included)."""
    lever = inertia.lever
    return float(
        axis @ inertia.inertia @ axis + inertia.mass * (lever @ lever - (axis @ lever) ** 2)
    )


def _with_axis_moment(
    moment: float, inertia: pin.Inertia, axis: np.ndarray, key: str
) -> pin.Inertia:
    """The body inertia changed along a aᵀ only, so its moment about the joint axis is ``moment``."""
    rotational = inertia.inertia + (moment - _axis_moment(inertia, axis)) * np.outer(axis, axis)
    if axis @ rotational @ axis < 0:
        share = moment - axis @ rotational @ axis
        raise ScenarioError(
            f"{key} = {moment:g} is below the body mass's own share {share:.6g} kg m^2 about the "
            "joint axis"
        )
    return pin.Inertia(inertia.mass, inertia.lever.copy(), rotational)


class _Values:
    """The physical values of a crane as they are resolved, with their sources."""

    def __init__(self, overrides: Mapping[str, tuple[float, str]]) -> None:
        self.overrides = overrides
        self.values: dict[str, PhysicalValue] = {}

    def pick(self, name: str, key: str | None, urdf_value: float, unit: str, urdf: str) -> float:
        """The scenario's ``key`` where given, else the URDF's value; recorded under ``name``."""
        if key is not None and key in self.overrides:
            value, table = self.overrides[key]
            self.values[name] = PhysicalValue(value, unit, f"scenario ({table}.{key})")
            return value
        self.values[name] = PhysicalValue(float(urdf_value), unit, urdf)
        return float(urdf_value)


def _resolved_inputs(roles: CraneRoles, values: _Values) -> tuple[CraneInput, ...]:
    """The inputs with the winch overrides applied (crane.winch_radius, crane.winch_inertia)."""
    out = []
    for item in roles.inputs:
        if item.is_winch:
            assert item.winch_radius is not None
            source = (
                item.source
                if item.source != "URDF transmission"
                else f"URDF transmission {item.name!r}"
            )
            radius = values.pick(
                f"{item.name}.winch_radius", "winch_radius", item.winch_radius, "m", source
            )
            inertia = values.pick(
                f"{item.name}.winch_inertia", "winch_inertia", item.winch_inertia, "kg m^2", source
            )
            item = replace(item, winch_radius=radius, winch_inertia=inertia)
        out.append(item)
    return tuple(out)


def _build(
    roles: CraneRoles, overrides: Mapping[str, tuple[float, str]]
) -> tuple[pin.Model, tuple[CraneInput, ...], np.ndarray, dict[str, PhysicalValue]]:
    """The pin.Model with every override applied, the inputs, the damping vector and the values."""
    model = pin.Model(roles.model)  # a copy: the structure's model is shared (cached)
    values = _Values(overrides)
    joint_id = {name: model.getJointId(name) for name in roles.coordinates}
    bridge, trolley = roles.carriers
    hoist = joint_id[roles.hoist]
    load_body = model.inertias[hoist]
    mass = values.pick("load_mass", "load_mass", load_body.mass, "kg", "URDF")
    if mass != load_body.mass:  # a point mass at the load link's origin (checked for the URDF's)
        frame = model.frames[model.getFrameId(roles.load_link)].placement.translation
        model.inertias[hoist] = pin.Inertia(mass, frame.copy(), np.zeros((3, 3)))
    for name, joint, key in (
        ("trolley_mass", trolley, "trolley_mass"),
        ("bridge_mass", bridge, "bridge_mass"),
    ):
        body = model.inertias[joint_id[joint]]
        value = values.pick(name, key, body.mass, "kg", "URDF")
        if value != body.mass:
            model.inertias[joint_id[joint]] = _scaled_mass(value, body)
    if roles.joint(bridge).type == "revolute":
        axis = np.asarray(roles.joint(bridge).axis)
        body = model.inertias[joint_id[bridge]]
        moment = values.pick(
            "bridge_inertia", "bridge_inertia", _axis_moment(body, axis), "kg m^2", "URDF"
        )
        if moment != _axis_moment(body, axis):
            model.inertias[joint_id[bridge]] = _with_axis_moment(
                moment, body, axis, f"{overrides['bridge_inertia'][1]}.bridge_inertia"
            )
    gravity = values.pick("gravity", "gravity", DEFAULT_GRAVITY, "m/s^2", "default (the paper's g)")
    model.gravity = pin.Motion(np.array([0.0, 0.0, -gravity]), np.zeros(3))
    inputs = _resolved_inputs(roles, values)
    model.armature[:] = 0.0
    for item in inputs:
        model.armature[model.joints[joint_id[item.joint]].idx_v] = item.reflected(
            item.winch_inertia
        )
    damping = np.zeros(model.nv)
    keys = {
        bridge: "bridge_damping",
        trolley: "trolley_damping",
        roles.hoist: "hoist_damping_Ns_per_m",
    }
    for name in roles.coordinates:
        unit = "N m s/rad" if roles.joint(name).type == "revolute" else "N s/m"
        value = values.pick(
            f"damping.{name}", keys.get(name), roles.joint(name).damping, unit, "URDF"
        )
        damping[model.joints[joint_id[name]].idx_v] = value
    return model, inputs, damping, values.values


@dataclass(frozen=True, eq=False)
class HangingPose:
    """The pose holding the load at γ0 with the rope straight down (along −z): a rest guess.

    A module-level callable (not a closure), so a system holding it can be pickled, e.g. to a
    figure writer's process.
    """

    kinematics: RopeKinematics

    def __call__(self, gamma: np.ndarray, newton: Newton | None = None) -> np.ndarray:
        """q (n,) for γ0 (3,), or (n, N) for (3, N); ``newton``: a compiled pose solver."""
        gamma = np.asarray(gamma, dtype=float)
        down = np.zeros_like(gamma)
        down[2] = -1.0
        return self.kinematics.find(np.concatenate([gamma, down]), "rest", newton=newton)


@functools.lru_cache(maxsize=32)
def _crane_model(
    cls: type[CraneModel],
    params: CraneParameters,
    overrides: tuple[tuple[str, float], ...],
    table: str,
    stamp: tuple[str, str],
) -> CraneModel:
    """:meth:`CraneModel.from_parameters` memoised; ``stamp`` is the URDF's resolved path (a
    relative path read from another folder is another file) and :func:`file_stamp`."""
    return cls._build_crane(params, dict(overrides), table)


@dataclass(frozen=True, eq=False)
class CraneModel:
    """A crane as a :class:`ServoSystem`, plus the crane-order view of its quantities.

    Build it with :meth:`from_parameters`. ``pin_index[i]`` is the Pinocchio index of the
    coordinate ``coordinate_names[i]``, so ``q_pin[pin_index] == q_crane``.

    Attributes:
        params: the scenario's crane; roles: the roles of the URDF's joints, checked.
        system: the servo system (Pinocchio order); inputs: the control inputs, resolved.
        values: every physical value used, with its unit and source (summary.json).
        kinematics: the flat-output kinematics K(q) = [Φ(q); e(q)].
    """

    params: CraneParameters
    roles: CraneRoles
    system: ServoSystem
    pin_index: np.ndarray
    inputs: tuple[CraneInput, ...]
    values: dict[str, PhysicalValue]
    kinematics: RopeKinematics

    @classmethod
    def from_parameters(
        cls,
        params: CraneParameters | None = None,
        overrides: Mapping[str, float] | None = None,
        table: str = "plant",
    ) -> CraneModel:
        """The crane of ``params`` (the shipped crane by default), with ``overrides`` on top.

        ``overrides`` are further keys of :data:`OVERRIDES` (the real crane's ``[plant]``), named
        ``table.key`` in messages and sources. Made once per process for the same parameters,
        overrides and URDF file (its path and the hash of its bytes): a crane is not changed once
        made, so runs of one scenario share it, and what is cached on it (its kernels' π, the
        pose search's starts).
        """
        params = params or CraneParameters()
        key = (params, tuple(sorted((overrides or {}).items())), table)
        try:
            urdf = Path(params.urdf).resolve()
            return _crane_model(cls, *key, (str(urdf), file_stamp(urdf)))
        except (OSError, TypeError):  # no file, or unhashable overrides: the checks will say
            return cls._build_crane(params, overrides, table)

    @classmethod
    def _build_crane(
        cls, params: CraneParameters, overrides: Mapping[str, float] | None, table: str
    ) -> CraneModel:
        roles = crane_roles(params.urdf, params.load_link, params.inputs)
        extra = {k: check_override(k, v, table) for k, v in (overrides or {}).items()}
        check_overrides(roles, extra, table, params.overrides())
        chosen = {k: (v, "crane") for k, v in params.overrides().items()}
        chosen.update({k: (v, table) for k, v in extra.items() if v is not None})
        model, inputs, damping, values = _build(roles, chosen)
        pin_index = np.array([model.joints[model.getJointId(n)].idx_v for n in roles.coordinates])
        actuation = np.zeros((len(inputs), model.nv))
        for row, item in enumerate(inputs):  # eq. (2.9): u on the joint, M_w / r_w for a winch
            actuation[row, model.joints[model.getJointId(item.joint)].idx_v] = item.gain
        kinematics = RopeKinematics(model, roles.load_link, roles.hoist, roles.carriers)
        system = ServoSystem(
            model=model,
            output_frame=roles.load_link,
            actuation=actuation,
            damping=damping,
            independent=tuple(int(pin_index[i]) for i in range(len(roles.carriers))),
            input_names=tuple(i.name for i in inputs),
            rest_guess_map=HangingPose(kinematics),
        )
        return cls(
            params=params, roles=roles, system=system, pin_index=pin_index,
            inputs=inputs, values=values, kinematics=kinematics,
        )  # fmt: skip

    # -- names and data ------------------------------------------------------------------------
    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Joint names in crane order (the CSV coordinate columns)."""
        return self.roles.coordinates

    @property
    def input_names(self) -> tuple[str, ...]:
        """Input names in the order of u (the CSV input columns)."""
        return self.system.input_names

    @property
    def urdf(self):
        """Path of the crane's URDF."""
        return self.roles.urdf.path

    @property
    def load_mass(self) -> float:
        """m [kg], the point-mass load."""
        return self.values["load_mass"].value

    @property
    def trolley_mass(self) -> float:
        """m_t [kg], the mass of the body the rope hangs from."""
        return self.values["trolley_mass"].value

    @property
    def gravity_vector(self) -> np.ndarray:
        """g_vec [m/s²], (0, 0, −g)."""
        return np.asarray(self.system.model.gravity.linear, dtype=float).copy()

    @property
    def joint_limits(self) -> dict[str, JointLimits]:
        """The URDF limits of every coordinate, by joint name."""
        out = {}
        for name in self.coordinate_names:
            joint = self.roles.joint(name)
            out[name] = JointLimits(joint.lower, joint.upper, joint.velocity, joint.effort)  # type: ignore[arg-type]
        return out

    @property
    def input_limits(self) -> dict[str, float]:
        """|u| bound of each input from its joint's URDF effort (a winch: effort × r_w)."""
        limits = self.joint_limits
        return {i.name: limits[i.joint].effort / i.gain for i in self.inputs}

    def rope_length(self, q: np.ndarray) -> np.ndarray:
        """Length of the rope from the suspension point to the load, for crane-order q (5, N)."""
        return np.asarray(q)[self.coordinate_names.index(self.roles.hoist)] + self.roles.rope_offset

    def describe(self) -> dict[str, Any]:
        """The model as summary.json records it: names, units, values and their sources, limits.

        A fresh copy each call, of a description made once (the crane does not change)."""
        return json.loads(self._description)

    @functools.cached_property
    def _description(self) -> str:
        return json.dumps(self._describe())

    def _describe(self) -> dict[str, Any]:
        model = self.system.model
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        coordinates = {}
        for name, limits in self.joint_limits.items():
            joint = self.roles.joint(name)
            placement = data.oMi[model.getJointId(name)]
            role = (
                "hoist" if name == self.roles.hoist
                else "swing" if name in self.roles.swings else "carrier"
            )  # fmt: skip
            coordinates[name] = {
                "role": role, "type": joint.type, "unit": "rad" if joint.type == "revolute" else "m",
                "lower": limits.lower, "upper": limits.upper, "velocity_limit": limits.velocity,
                "effort_limit": limits.effort,
                "axis": (placement.rotation @ np.asarray(joint.axis)).tolist(),
                "origin": placement.translation.tolist(),
            }  # fmt: skip
        inputs = {}
        for item in self.inputs:
            entry: dict[str, Any] = {
                "joint": item.joint, "unit": self.roles.input_unit(item),
                "limit": self.input_limits[item.name], "source": item.source,
            }  # fmt: skip
            if item.is_winch:
                entry.update(winch_radius=item.winch_radius, winch_inertia=item.winch_inertia)
            inputs[item.name] = entry
        return {
            "urdf": str(self.urdf),
            "load_link": self.roles.load_link,
            "coordinates": coordinates,
            "inputs": inputs,
            "values": {
                k: {"value": v.value, "unit": v.unit, "source": v.source}
                for k, v in self.values.items()
            },
        }

    # -- coordinate order ----------------------------------------------------------------------
    def to_pin(self, crane_order: np.ndarray) -> np.ndarray:
        """Reorder crane-order coordinates (first axis) into Pinocchio order."""
        crane_order = np.asarray(crane_order, dtype=float)
        out = np.empty_like(crane_order)
        out[self.pin_index] = crane_order
        return out

    def to_paper(self, pin_order: np.ndarray) -> np.ndarray:
        """Reorder Pinocchio-order coordinates (first axis) into crane order (the paper's)."""
        return np.asarray(pin_order, dtype=float)[self.pin_index]

    # -- numeric quantities in crane order -------------------------------------------------------
    def evaluator(self) -> CraneEvaluator:
        """A numeric evaluator (own pin.Data) working in crane order."""
        return CraneEvaluator(self)

    @property
    def actuation_matrix(self) -> np.ndarray:
        """B of eq. (2.9) in crane order (the rotary crane: rows [1,0,0,0,0], [0,1,0,0,0], [0,0,1/r_w,0,0])."""
        return self.system.actuation[:, self.pin_index]

    @property
    def damping_vector(self) -> np.ndarray:
        """Generalized damping d in crane order (rotary: [D_φ, D_s, D_α/r_w², 0, 0]), force −d ⊙ q̇."""
        return self.system.damping[self.pin_index]


class CraneEvaluator:
    """M(q), h(q, q̇), Φ(q), C(q), Ċq̇ of the crane in crane order, from Pinocchio."""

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
