"""Which joint of a URDF does what: the crane's structure, read from the file, never from names.

A crane here is one chain of revolute and prismatic joints from the root link to the load link
(fixed joints anywhere; decorations on fixed branches):

    carrier 1, carrier 2        where the rope hangs from (the rotary crane's φ and s, a gantry's
                                bridge and trolley); both driven
    swing 1, swing 2            two revolute joints that turn the rope; free (undriven, undamped,
                                massless links), their axes across the rope
    hoist                       the prismatic joint carrying the load along the rope (l); driven

The load link is a point mass on the hoist's axis; the swing joints and the hoist share one origin,
the rope's suspension point, and at q = 0 the rope hangs down along gravity. Coordinates are named
after their joints and ordered [carrier 1, carrier 2, hoist, swing 1, swing 2] (the paper's
[φ, s, l, θ1, θ2] for the rotary crane). :func:`crane_roles` checks all this once per file and
input map (cached) and names what does not fit in one line.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from crane_sim.checks import derived, show, suggest
from crane_sim.errors import ScenarioError
from crane_sim.model.parameters import InputSpec, ParameterError, check_name
from crane_sim.model.urdf import (
    MOVABLE_TYPES,
    UrdfFile,
    UrdfJoint,
    file_stamp,
    pinocchio_model,
    read_urdf,
)

__all__ = ["RESERVED_COLUMNS", "CraneInput", "CraneRoles", "check_overrides", "crane_roles"]

RESERVED_COLUMNS = (
    "t", "x", "y", "z", "x_ref", "y_ref", "z_ref", "tension", "ex", "ey", "ez",
)  # fmt: skip
"""trajectory.csv columns that no coordinate or input may be named."""
GEOMETRY_TOL = 1e-9
"""[m] or [-]: how far the URDF's rope geometry may be off (shared origin, axes across the rope)."""


@dataclass(frozen=True)
class CraneInput:
    """A control input resolved against the URDF.

    Attributes:
        name: the input's name; joint: the joint it drives.
        winch_radius: r_w [m] of a winch (the joint feels u / r_w), None for a direct drive.
        winch_inertia: J_w [kg m^2] of the winch drum (0 without a winch).
        source: where the map came from ("URDF transmission" or "scenario (crane.inputs)").
    """

    name: str
    joint: str
    winch_radius: float | None
    winch_inertia: float
    source: str

    @property
    def is_winch(self) -> bool:
        return self.winch_radius is not None

    @property
    def gain(self) -> float:
        """The generalized force on the joint per unit input: 1 / r_w for a winch, else 1."""
        return 1.0 if self.winch_radius is None else 1.0 / self.winch_radius

    def reflected(self, value: float) -> float:
        """A drum-side inertia or damping as the joint feels it: value / r_w² (value without a winch)."""
        return value if self.winch_radius is None else value / self.winch_radius**2


@dataclass(frozen=True, eq=False)
class CraneRoles:
    """The roles of a crane URDF's joints and its checked rope geometry.

    Attributes:
        urdf: the checked file; model: its raw pin.Model (no parameter applied; do not mutate).
        load_link: the output point's link.
        carriers, swings: the two carrier and the two swing joints, root first; hoist: the hoist.
        inputs: the control inputs, in order.
        rope_offset: the load's distance from the suspension point at hoist = 0 [m], so the rope
            is hoist + rope_offset long.
        suspension_height: z of the rope's suspension point [m] where the carriers keep it at
            one height (each moves it horizontally: a prismatic joint along a horizontal axis, a
            revolute one about a vertical axis: the rotary crane's girder plane z = 0, a gantry's
            rails), else None.
        tower: True when the first carrier turns about the world z axis (the rotary crane's
            tower), which a load path must keep clear of.
    """

    urdf: UrdfFile
    model: pin.Model
    load_link: str
    carriers: tuple[str, str]
    swings: tuple[str, str]
    hoist: str
    inputs: tuple[CraneInput, ...]
    rope_offset: float
    suspension_height: float | None
    tower: bool

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Coordinate names in crane order [carriers, hoist, swings] (paper: φ, s, l, θ1, θ2)."""
        return (*self.carriers, self.hoist, *self.swings)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(i.name for i in self.inputs)

    def joint(self, name: str) -> UrdfJoint:
        return self.urdf.joints[name]

    def input_unit(self, item: CraneInput) -> str:
        """The SI unit of an input: "N m" for a torque (a revolute joint's, a winch's), else "N"."""
        return "N m" if item.is_winch or self.joint(item.joint).type == "revolute" else "N"

    def winch(self) -> CraneInput | None:
        """The one winch input, None without a winch (several winches: see check_overrides)."""
        winches = [i for i in self.inputs if i.is_winch]
        return winches[0] if len(winches) == 1 else None


def _chain_roles(urdf: UrdfFile, load_link: str) -> tuple[list[UrdfJoint], str]:
    where = f"crane.urdf: {urdf.path}"
    if load_link not in urdf.links:
        raise ScenarioError(
            f"crane.load_link = {load_link!r}: no link of that name in {urdf.path} (links: "
            f"{urdf.link_names()}){suggest(load_link, urdf.links)}"
        )
    chain = urdf.chain(load_link)
    for joint in chain:
        if joint.type not in (*MOVABLE_TYPES, "fixed"):
            raise ScenarioError(
                f"{where}: joint {joint.name!r} is {joint.type}; a crane moves on revolute and "
                "prismatic joints with limits (give a continuous joint type revolute and limits)"
            )
    on_chain = {j.name for j in chain}
    for joint in urdf.joints.values():
        if joint.type != "fixed" and joint.name not in on_chain:
            raise ScenarioError(
                f"{where}: joint {joint.name!r} ({joint.type}) is not on the chain from "
                f"{urdf.root!r} to the load link {load_link!r}; only fixed joints may branch off"
            )
    movable = [j for j in chain if j.type in MOVABLE_TYPES]
    names = ", ".join(f"{j.name} ({j.type})" for j in movable) or "none"
    if len(movable) != 5:
        raise ScenarioError(
            f"{where}: the chain from {urdf.root!r} to the load link {load_link!r} has "
            f"{len(movable)} movable joints ({names}); a crane has 5: two carrier joints, two "
            "revolute swing joints and a prismatic hoist, in this order"
        )
    hoist, swings = movable[4], movable[2:4]
    if hoist.type != "prismatic":
        raise ScenarioError(
            f"{where}: joint {hoist.name!r} carries the load link {load_link!r}, so it must be "
            f"the prismatic hoist (the rope length); it is {hoist.type}"
        )
    for swing in swings:
        if swing.type != "revolute":
            raise ScenarioError(
                f"{where}: joint {swing.name!r} must be a revolute swing joint of the rope (the "
                f"two joints above the hoist {hoist.name!r}); it is {swing.type}"
            )
    return movable, where


def _check_limits(movable: list[UrdfJoint], where: str) -> None:
    for joint in movable:
        missing = [k for k in ("lower", "upper", "effort", "velocity") if getattr(joint, k) is None]
        if missing:
            raise ScenarioError(
                f"{where}: joint {joint.name!r} has no {', '.join(missing)} limit; give it "
                '<limit lower="..." upper="..." effort="..." velocity="..."/>'
            )
        assert joint.lower is not None and joint.upper is not None
        if not joint.lower < joint.upper:
            raise ScenarioError(
                f"{where}: joint {joint.name!r} has no range: <limit lower = {joint.lower:g} "
                f"upper = {joint.upper:g}> must have lower < upper"
            )
        for k in ("effort", "velocity"):
            if getattr(joint, k) < 0:
                raise ScenarioError(
                    f"{where}: joint {joint.name!r} has {k} limit {getattr(joint, k):g} < 0"
                )


def _resolve_inputs(
    urdf: UrdfFile, specs: tuple[InputSpec, ...] | None, roles: dict[str, str]
) -> tuple[CraneInput, ...]:
    """The inputs of ``[crane.inputs]`` (or the URDF's transmissions), checked against the joints."""
    where = f"crane.urdf: {urdf.path}"
    if specs is None:
        if not urdf.transmissions:
            raise ScenarioError(
                f"crane.inputs is missing and {urdf.path} has no <transmission>: name the joint "
                'each input drives, e.g. [crane.inputs] F_x = "bridge"'
            )
        inputs = []
        for t in urdf.transmissions:
            check_name(t.name, f"{where}: transmission of joint {t.joint!r}")
            winch = t.reduction is not None and t.reduction != 1.0
            if t.reduction is not None and not t.reduction > 0:
                raise ScenarioError(
                    f"{where}: the mechanicalReduction of {t.name!r} must be > 0, got "
                    f"{t.reduction:g}"
                )
            if t.rotor_inertia is not None and t.rotor_inertia < 0:
                raise ScenarioError(
                    f"{where}: the rotorInertia of {t.name!r} must be >= 0, got {t.rotor_inertia:g}"
                )
            inputs.append(
                CraneInput(
                    name=t.name,
                    joint=t.joint,
                    winch_radius=1.0 / t.reduction if winch else None,  # type: ignore[operator]
                    winch_inertia=t.rotor_inertia or 0.0,
                    source="URDF transmission",
                )
            )
        key = "transmission"
    else:
        inputs = [
            CraneInput(
                name=s.name,
                joint=s.joint,
                winch_radius=s.winch_radius,
                winch_inertia=s.winch_inertia or 0.0,
                source="scenario (crane.inputs)",
            )
            for s in specs
        ]
        key = "crane.inputs"
    names = [i.name for i in inputs]
    seen: dict[str, str] = {}
    for item in inputs:
        here = (
            f"crane.inputs.{item.name} = {item.joint!r}"
            if specs
            else f"{where}: {key} {item.name!r}"
        )
        if names.count(item.name) > 1:
            raise ScenarioError(f"{here}: two inputs are named {item.name!r}")
        if item.joint not in urdf.joints:
            raise ScenarioError(
                f"{here}: no joint of that name in {urdf.path} (joints: "
                f"{', '.join(urdf.joints)}){suggest(item.joint, list(urdf.joints))}"
            )
        role = roles.get(item.joint)
        if role is None:
            raise ScenarioError(
                f"{here}: the joint is {urdf.joints[item.joint].type}; inputs drive the carrier "
                f"joints and the hoist ({', '.join(r for r in roles if roles[r] != 'swing')})"
            )
        if role == "swing":
            raise ScenarioError(
                f"{here}: {item.joint!r} is a swing joint of the rope, which turns freely; inputs "
                f"drive the carrier joints and the hoist "
                f"({', '.join(r for r in roles if roles[r] != 'swing')})"
            )
        if item.joint in seen:
            raise ScenarioError(f"{here}: the joint is driven by {seen[item.joint]!r} already")
        if item.is_winch and urdf.joints[item.joint].type != "prismatic":
            raise ScenarioError(
                f"{here}: a winch (winch_radius) pays out a rope, so it drives a prismatic "
                f"joint; {item.joint!r} is revolute"
            )
        seen[item.joint] = item.name
    undriven = [j for j, role in roles.items() if role != "swing" and j not in seen]
    if undriven:
        source = "[crane.inputs]" if specs is not None else f"the transmissions of {urdf.path}"
        raise ScenarioError(
            f"joint {undriven[0]!r} is driven by no input of {source}: the servo-constraint "
            f"method needs one input on each carrier joint and on the hoist "
            f"({', '.join(r for r in roles if roles[r] != 'swing')})"
        )
    return tuple(inputs)


def _check_columns(
    coordinates: tuple[str, ...], inputs: tuple[CraneInput, ...], where: str
) -> None:
    """Coordinate, rate and input columns must be distinct from each other and the fixed ones."""
    for name in coordinates:
        check_name(name, f"{where}: joint")
    columns: dict[str, str] = {c: "a trajectory.csv column" for c in RESERVED_COLUMNS}
    for kind, names in (
        ("coordinate", coordinates),
        ("rate", tuple(f"d{c}" for c in coordinates)),
        ("input", tuple(i.name for i in inputs)),
        ("feedforward input", tuple(f"{i.name}_ff" for i in inputs)),
    ):
        for name in names:
            if name in columns:
                raise ScenarioError(
                    f"{where}: the {kind} column {name!r} would clash with {columns[name]}; "
                    "rename the input or the joint"
                )
            columns[name] = f"the {kind} column {name!r}"


def _world_axis(model: pin.Model, data: pin.Data, joint: UrdfJoint) -> np.ndarray:
    return data.oMi[model.getJointId(joint.name)].rotation @ np.asarray(joint.axis)


def _check_geometry(urdf: UrdfFile, model: pin.Model, movable: list[UrdfJoint], load_link: str):
    """The rope at q = 0: shared origin, hanging along gravity, free massless swing links.

    Returns the rope offset (the load's distance from the suspension point at hoist = 0).
    """
    where = f"crane.urdf: {urdf.path}"
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    swing1, swing2, hoist = movable[2:]
    origin = data.oMi[model.getJointId(hoist.name)].translation
    for swing in (swing1, swing2):
        gap = float(np.linalg.norm(data.oMi[model.getJointId(swing.name)].translation - origin))
        if gap > GEOMETRY_TOL:
            raise ScenarioError(
                f"{where}: the swing joint {swing.name!r} and the hoist {hoist.name!r} must share "
                f"one origin, the rope's suspension point; they are {gap:.3g} m apart at q = 0"
            )
    rope = _world_axis(model, data, hoist)
    down = np.asarray(model.gravity.linear) / np.linalg.norm(model.gravity.linear)
    load = data.oMf[model.getFrameId(load_link)].translation - origin
    offset = float(load @ rope)
    off_axis = float(np.linalg.norm(load - offset * rope))
    if rope @ down < 1.0 - GEOMETRY_TOL:
        hint = ""
        if rope @ down < -1.0 + GEOMETRY_TOL:  # along the rope, but from the load up
            assert hoist.lower is not None and hoist.upper is not None
            axis = " ".join(f"{0.0 - a:g}" for a in hoist.axis)
            hint = (
                f"; write its axis down the rope, from the suspension point to the load: "
                f'<axis xyz="{axis}"/> with <limit lower="{-hoist.upper:g}" '
                f'upper="{-hoist.lower:g}">, the rope length'
            )
        raise ScenarioError(
            f"{where}: the load link {load_link!r} is not below its suspension point: the hoist "
            f"{hoist.name!r} moves it along {show(np.round(rope, 6).tolist())} (world), not down "
            f"along gravity [0, 0, -1]{hint}"
        )
    if off_axis > GEOMETRY_TOL:
        raise ScenarioError(
            f"{where}: the load link {load_link!r} must lie on the hoist's axis (the rope); it is "
            f"{off_axis:.3g} m off it at q = 0"
        )
    axes = [_world_axis(model, data, s) for s in (swing1, swing2)]
    for swing, axis in zip((swing1, swing2), axes, strict=True):
        if abs(axis @ rope) > GEOMETRY_TOL:
            raise ScenarioError(
                f"{where}: the swing joint {swing.name!r} must turn the rope: its axis "
                f"{show(np.round(axis, 6).tolist())} must be across the rope at q = 0"
            )
    if np.linalg.norm(np.cross(*axes)) < 1e-6:
        raise ScenarioError(
            f"{where}: the swing joints {swing1.name!r} and {swing2.name!r} have parallel axes; "
            "the rope needs two different swing directions"
        )
    for swing in (swing1, swing2):
        inertia = model.inertias[model.getJointId(swing.name)]
        if inertia.mass != 0 or np.any(inertia.inertia != 0):
            raise ScenarioError(
                f"{where}: the links of the swing joint {swing.name!r} must be massless (a "
                f"massless rope); they have {inertia.mass:g} kg"
            )
        if swing.damping != 0:
            raise ScenarioError(
                f"{where}: the swing joint {swing.name!r} has damping {swing.damping:g}; the rope's "
                "swing joints must turn freely"
            )
    body = model.inertias[model.getJointId(hoist.name)]
    if body.mass > 0:
        frame = model.frames[model.getFrameId(load_link)].placement.translation
        off = float(np.linalg.norm(body.lever - frame))
        spin = float(np.abs(body.inertia).max())
        if off > GEOMETRY_TOL or spin > GEOMETRY_TOL * body.mass:
            raise ScenarioError(
                f"{where}: the load must be a point mass at the load link {load_link!r}'s origin "
                f"(the paper's model); the body on the hoist {hoist.name!r} has its centre of mass "
                f"{off:.3g} m from it and rotational inertia up to {spin:.3g} kg m^2"
            )
    return offset


def _site(
    model: pin.Model, carriers: list[UrdfJoint], hoist: UrdfJoint
) -> tuple[float | None, bool]:
    """(suspension_height, tower) of :class:`CraneRoles`, from the carriers' axes at q = 0."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    vertical = [abs(float(_world_axis(model, data, joint)[2])) for joint in carriers]
    level = all(
        v >= 1.0 - GEOMETRY_TOL if joint.type == "revolute" else v <= GEOMETRY_TOL
        for joint, v in zip(carriers, vertical, strict=True)
    )
    origin = data.oMi[model.getJointId(carriers[0].name)].translation
    tower = (
        carriers[0].type == "revolute"
        and vertical[0] >= 1.0 - GEOMETRY_TOL
        and float(np.hypot(origin[0], origin[1])) <= GEOMETRY_TOL
    )
    height = float(data.oMi[model.getJointId(hoist.name)].translation[2])
    return (height if level else None), tower


@lru_cache(maxsize=64)
def _roles(
    urdf_path: Path, stamp: str, load_link: str, specs: tuple[InputSpec, ...] | None
) -> CraneRoles:
    urdf = read_urdf(urdf_path)
    movable, where = _chain_roles(urdf, load_link)
    _check_limits(movable, where)
    roles = {
        j.name: role
        for j, role in zip(movable, ("carrier",) * 2 + ("swing",) * 2 + ("hoist",), strict=True)
    }
    inputs = _resolve_inputs(urdf, specs, roles)
    carriers = (movable[0].name, movable[1].name)
    swings = (movable[2].name, movable[3].name)
    coordinates = (*carriers, movable[4].name, *swings)
    _check_columns(coordinates, inputs, where)
    model = pinocchio_model(urdf)
    offset = _check_geometry(urdf, model, movable, load_link)
    height, tower = _site(model, movable[:2], movable[4])
    return CraneRoles(
        urdf=urdf, model=model, load_link=load_link, carriers=carriers, swings=swings,
        hoist=movable[4].name, inputs=inputs, rope_offset=offset, suspension_height=height,
        tower=tower,
    )  # fmt: skip


def crane_roles(
    urdf: Path, load_link: str = "load", inputs: tuple[InputSpec, ...] | None = None
) -> CraneRoles:
    """The checked structure of the crane in ``urdf`` with ``load_link`` and ``inputs``.

    Raises:
        ScenarioError: the file (see :func:`crane_sim.model.urdf.read_urdf`), the load link, the
            chain of joints, the limits, the inputs or the rope geometry do not make a crane; one
            line names the key, the file and the element.
    """
    path = Path(urdf)
    read_urdf(path)  # the file's own checks, with their messages
    return _roles(path.resolve(), file_stamp(path), load_link, inputs)


def check_overrides(
    roles: CraneRoles,
    overrides: Mapping[str, float],
    table: str,
    model_overrides: Mapping[str, float] | None = None,
) -> None:
    """Every override of ``table`` must apply to this crane, and what it makes must be in range.

    ``model_overrides`` are the [crane] values under a [plant] table's (its winch radius, ...).
    A massless URDF load needs a load_mass; the winch's J_w / r_w² on its joint is held to its
    :data:`~crane_sim.checks.BOUNDS`.
    """
    below = dict(model_overrides or {})
    model = roles.model
    load = model.inertias[model.getJointId(roles.hoist)]
    if load.mass <= 0 and "load_mass" not in {**below, **overrides}:
        raise ScenarioError(
            f"crane.urdf: the load link {roles.load_link!r} has no mass in "
            f"{roles.urdf.path} (the body on the hoist {roles.hoist!r}); give the link an "
            "<inertial><mass value=.../></inertial> or set crane.load_mass"
        )
    bridge = roles.joint(roles.carriers[0])
    if "bridge_inertia" in overrides and bridge.type != "revolute":
        raise ParameterError(
            f"{table}.bridge_inertia applies to a revolute first carrier joint; "
            f"{bridge.name!r} of {roles.urdf.path.name} is prismatic (set {table}.bridge_mass)"
        )
    winches = [i for i in roles.inputs if i.is_winch]
    keys = [k for k in ("winch_radius", "winch_inertia") if k in overrides]
    for key in keys:
        if len(winches) != 1:
            have = f"several ({', '.join(i.name for i in winches)})" if winches else "none"
            raise ParameterError(
                f"{table}.{key} = {show(overrides[key])} applies to the crane's one winch input; "
                f"it has {have} (set winch_radius in [crane.inputs] instead)"
            )
    if keys:
        _check_winch(winches[0], {**below, **overrides}, overrides, table)


def _check_winch(
    winch: CraneInput, values: Mapping[str, float], own: Mapping[str, float], table: str
) -> None:
    """J_w / r_w², what the winch's joint feels, within its BOUNDS."""
    radius = values.get("winch_radius", winch.winch_radius)
    assert radius is not None
    source = f"{table if 'winch_radius' in own else 'crane'}.winch_radius = {radius:g}"
    inertia = values.get("winch_inertia", winch.winch_inertia)
    where = table if "winch_inertia" in own else "crane"
    derived(inertia / radius**2, f"{where}.winch_inertia / crane.winch_radius²",
            f"{where}.winch_inertia = {inertia:g}, {source}")  # fmt: skip
