"""Cross-check of the Pinocchio crane against an independent engine, MuJoCo (DESIGN.md, "Plant").

The MuJoCo model is compiled from the *same* URDF through :class:`mujoco.MjSpec`; nothing about
the crane is written twice. What the URDF does not say (or MuJoCo reads differently) is applied to
the spec programmatically, from the :class:`~crane_sim.model.crane.CraneModel` — its ``pin.Model`` is the
single source of truth for masses, centres of mass, rotational inertias, armature and gravity, its
:class:`~crane_sim.model.system.ServoSystem` for the damping and the actuation map:

- body inertial data from ``model.inertias`` (the URDF's own values are overridden by the
  crane parameters in Pinocchio, so they are copied from there, not from the file); links fixed to
  a moving one (merged into it by Pinocchio) get :data:`TINY_MASS`;
- massless bodies (the rope's swing links) and zero rotational inertias (the point-mass trolley
  and load) get :data:`TINY_MASS` / :data:`TINY_INERTIA`, since MuJoCo refuses moving bodies with
  mass or inertia below ``mjMINVAL``; their effect on M(q) is ~1e-11 relative;
- a rotational inertia violating the triangle inequality (the bridge with J_b > 480 kg m²: its
  URDF moments about x and y are 10 and 470 kg m²) is completed by k (1 − a aᵀ) when the body can
  only spin about one axis a — the moments about the other axes then do not enter the dynamics;
- rotor inertia (the winch, J_w / r_w² on l) as joint ``armature``, viscous damping as joint
  ``damping``, gravity as ``opt.gravity``;
- no joint limits, no contacts, no constraints (so both engines integrate the same ODE (2.8)),
  the RK4 integrator.

The control force Bᵀu is applied as ``qfrc_applied`` under the same zero-order hold as
:func:`crane_sim.control.hybrid.simulate`: u[:, i+1] is held on [t_i, t_{i+1}]. mujoco is a test-only
dependency (``dev`` extra) and is imported inside the functions, so ``import crane_sim`` never needs it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from crane_sim.control.plant import Plant, PlantOptions
from crane_sim.model.crane import CraneModel
from crane_sim.model.system import mass_matrix

if TYPE_CHECKING:
    import mujoco

TINY_MASS = 1e-9
"""Mass [kg] given to massless moving bodies (MuJoCo rejects mass below mjMINVAL = 1e-15)."""
TINY_INERTIA = 1e-12
"""Isotropic rotational inertia floor [kg m²] for bodies whose inertia is (nearly) singular."""
DEFAULT_TIMESTEP = 1e-3
"""MuJoCo timestep [s] when none is given: Δt = 0.01 s over 10 RK4 sub-steps, as the Plant."""


# -- model ---------------------------------------------------------------------------------------
def _spin_axis(model: pin.Model, joint_id: int) -> np.ndarray | None:
    """The body's fixed spin axis (body frame) if exactly one revolute joint supports it, else None.

    Prismatic joints do not rotate frames, so with one hinge in the chain the body's angular
    velocity is always q̇_hinge times a constant axis: the hinge's column of the local angular
    Jacobian.
    """
    data = model.createData()
    jac = pin.computeJointJacobian(model, data, pin.neutral(model), joint_id)[3:]
    spinning = [col for col in jac.T if np.linalg.norm(col) > 1e-12]
    if len(spinning) != 1:
        return None
    return spinning[0] / np.linalg.norm(spinning[0])


def _triangle_ok(moments: np.ndarray) -> bool:
    a, b, c = moments
    scale = max(float(np.abs(moments).max()), TINY_INERTIA)
    slack = -1e-12 * scale
    return a + b - c >= slack and a + c - b >= slack and b + c - a >= slack


def _mujoco_inertia(
    name: str, inertia: pin.Inertia, spin_axis: np.ndarray | None
) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, 3×3 rotational inertia about it) acceptable to MuJoCo.

    Same dynamics as Pinocchio's up to the tiny floors: see the module docstring.
    """
    mass = max(float(inertia.mass), TINY_MASS)
    rotational = np.array(inertia.inertia, dtype=float)
    rotational = 0.5 * (rotational + rotational.T)
    if np.linalg.eigvalsh(rotational).min() < TINY_INERTIA:
        rotational = rotational + TINY_INERTIA * np.eye(3)
    moments = np.linalg.eigvalsh(rotational)
    if not _triangle_ok(moments):
        if spin_axis is None:
            raise ValueError(
                f"body {name!r}: principal moments {moments} violate the triangle inequality, "
                "which MuJoCo rejects, and the body can spin about more than one axis"
            )
        # k (1 - a aᵀ) leaves aᵀ I a, the only moment that enters the dynamics, unchanged; it
        # raises the two moments perpendicular to a by k. Grow k until the inequality holds.
        perpendicular = np.eye(3) - np.outer(spin_axis, spin_axis)
        k = float(np.trace(rotational))
        while not _triangle_ok(np.linalg.eigvalsh(rotational + k * perpendicular)):
            k *= 2.0
        rotational = rotational + k * perpendicular
    return mass, np.array(inertia.lever, dtype=float), rotational


def mujoco_spec(crane: CraneModel, timestep: float = DEFAULT_TIMESTEP) -> mujoco.MjSpec:
    """The crane's URDF as a :class:`mujoco.MjSpec` with the CraneModel's parameters applied."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(crane.urdf))
    model = crane.system.model
    spec.compiler.discardvisual = True  # the URDF's visuals are not needed (and have no collisions)
    spec.compiler.balanceinertia = False  # never let MuJoCo average moments silently
    spec.compiler.boundmass = 0.0
    spec.compiler.boundinertia = 0.0

    names = set(model.names[1:])
    mj_joints = {joint.name: joint for joint in spec.joints}
    if set(mj_joints) != names:
        raise ValueError(
            f"MuJoCo reads the joints {sorted(mj_joints)} from {crane.urdf}, Pinocchio "
            f"{sorted(names)}"
        )
    for joint_id in range(1, model.njoints):
        name = model.names[joint_id]
        joint = mj_joints[name]
        idx_v = model.joints[joint_id].idx_v
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.armature = float(model.armature[idx_v])
        damping = np.zeros_like(np.asarray(joint.damping, dtype=float))
        damping[0] = crane.system.damping[idx_v]  # linear coefficient; the rest are polynomial
        joint.damping = damping
        joint.frictionloss = 0.0
        joint.stiffness = np.zeros_like(np.asarray(joint.stiffness, dtype=float))

        # The URDF link carried by this joint is the MuJoCo body that owns the joint.
        body = joint.parent
        mass, com, rotational = _mujoco_inertia(
            body.name, model.inertias[joint_id], _spin_axis(model, joint_id)
        )
        body.explicitinertial = True
        body.mass = mass
        body.ipos = com
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        body.fullinertia = [
            rotational[0, 0], rotational[1, 1], rotational[2, 2],
            rotational[0, 1], rotational[0, 2], rotational[1, 2],
        ]  # fmt: skip

    # Links fixed to another (a cab on the girder, a payload on the hook) own no joint: Pinocchio
    # merged their inertia into the moving body above, so here they carry nothing.
    moving = {mj_joints[name].parent.name for name in names}
    for body in spec.bodies:
        if body.name not in moving and body.name != "world":
            body.explicitinertial = True
            body.mass = TINY_MASS
            body.ipos = [0.0, 0.0, 0.0]
            body.iquat = [1.0, 0.0, 0.0, 0.0]
            body.fullinertia = [TINY_INERTIA, TINY_INERTIA, TINY_INERTIA, 0.0, 0.0, 0.0]

    spec.option.gravity = np.array(model.gravity.linear, dtype=float)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.timestep = float(timestep)
    disable = mujoco.mjtDisableBit
    spec.option.disableflags |= int(
        disable.mjDSBL_CONSTRAINT | disable.mjDSBL_CONTACT | disable.mjDSBL_LIMIT
    )
    return spec


def mujoco_model(crane: CraneModel, timestep: float = DEFAULT_TIMESTEP) -> mujoco.MjModel:
    """MuJoCo model compiled from the crane's URDF with the CraneModel's parameters applied."""
    return mujoco_spec(crane, timestep).compile()


@dataclass(frozen=True)
class CoordinateMap:
    """Where each Pinocchio coordinate (``crane.system.coordinate_names``) lives in MuJoCo.

    ``qpos[qpos_index[i]]`` and ``qvel[dof_index[i]]`` are Pinocchio's q[i], v[i].
    """

    qpos_index: np.ndarray
    dof_index: np.ndarray
    load_body: int


def coordinate_map(crane: CraneModel, mj_model: mujoco.MjModel) -> CoordinateMap:
    """Map the coordinates by joint *name* and find the load body."""
    import mujoco

    qpos, dof = [], []
    for name in crane.system.coordinate_names:
        joint_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint_id < 0:
            raise ValueError(f"joint {name!r} is not in the MuJoCo model")
        qpos.append(int(mj_model.jnt_qposadr[joint_id]))
        dof.append(int(mj_model.jnt_dofadr[joint_id]))
    load_link = crane.roles.load_link
    load = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, load_link)
    if load < 0:
        raise ValueError(f"body {load_link!r} is not in the MuJoCo model")
    return CoordinateMap(np.array(qpos), np.array(dof), int(load))


class MujocoCrane:
    """A compiled MuJoCo crane with its own MjData, read and written in Pinocchio's order."""

    def __init__(self, crane: CraneModel, timestep: float = DEFAULT_TIMESTEP) -> None:
        import mujoco

        self.crane = crane
        self.model = mujoco_model(crane, timestep)
        self.data = mujoco.MjData(self.model)
        self.map = coordinate_map(crane, self.model)

    def set_state(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Write q, v (Pinocchio order) into MjData and zero the applied forces."""
        self.data.qpos[self.map.qpos_index] = q
        self.data.qvel[:] = 0.0
        if v is not None:
            self.data.qvel[self.map.dof_index] = v
        self.data.qfrc_applied[:] = 0.0
        self.data.xfrc_applied[:] = 0.0

    def forward(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """``mj_forward`` at (q, v) with no applied force."""
        import mujoco

        self.set_state(q, v)
        mujoco.mj_forward(self.model, self.data)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (armature included) by ``mj_fullM`` after ``mj_forward``, Pinocchio order."""
        import mujoco

        self.forward(q)
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        return full[np.ix_(self.map.dof_index, self.map.dof_index)]

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """h(q, v) = C(q, v) v + g(q): ``qfrc_bias`` (damping is not in it), Pinocchio order."""
        self.forward(q, v)
        return self.data.qfrc_bias[self.map.dof_index].copy()

    def passive_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``qfrc_passive`` (the viscous damping −d ⊙ v here), Pinocchio order."""
        self.forward(q, v)
        return self.data.qfrc_passive[self.map.dof_index].copy()

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """v̇ under the applied generalized force ``tau`` (Pinocchio order)."""
        import mujoco

        self.set_state(q, v)
        self.data.qfrc_applied[self.map.dof_index] = tau
        mujoco.mj_forward(self.model, self.data)
        return self.data.qacc[self.map.dof_index].copy()

    def load_position(self) -> np.ndarray:
        """World position of the load body for the current qpos (runs the kinematics)."""
        import mujoco

        mujoco.mj_kinematics(self.model, self.data)
        return self.data.xpos[self.map.load_body].copy()


# -- agreement of the two engines' dynamics -------------------------------------------------------
@dataclass(frozen=True)
class DynamicsAgreement:
    """Worst relative differences MuJoCo vs Pinocchio over a set of states.

    mass: max ‖M_mj − M_pin‖_F / ‖M_pin‖_F; bias: max ‖h_mj − h_pin‖ / ‖h_pin‖;
    acceleration: max ‖v̇_mj − v̇_pin‖ / ‖v̇_pin‖ under random Bᵀu and the crane's damping.
    """

    mass: float
    bias: float
    acceleration: float
    states: int


def random_states(
    crane: CraneModel, count: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``count`` random (q, v, u) inside the joint limits (angles |θ| ≤ 1 rad), Pinocchio order."""
    rng = np.random.default_rng(seed)
    model = crane.system.model
    lower = np.maximum(model.lowerPositionLimit, -np.pi)
    upper = np.minimum(model.upperPositionLimit, np.pi)
    swing = [model.joints[model.getJointId(n)].idx_v for n in crane.roles.swings]
    lower[swing], upper[swing] = -1.0, 1.0
    q = rng.uniform(lower, upper, size=(count, model.nv))
    v = rng.normal(0.0, 0.5, size=(count, model.nv))
    u = rng.normal(0.0, 1.0, size=(count, crane.system.actuation.shape[0])) * np.array(
        [200.0, 20.0, 100.0]
    )
    return q, v, u


def dynamics_agreement(crane: CraneModel, count: int = 20, seed: int = 0) -> DynamicsAgreement:
    """Compare M(q), h(q, v) and the forward dynamics of both engines on random states."""
    engine = MujocoCrane(crane)
    model = crane.system.model
    data = model.createData()
    plant = Plant(crane.system)
    worst = np.zeros(3)
    for q, v, u in zip(*random_states(crane, count, seed), strict=True):
        mass = mass_matrix(model, data, q)
        bias = pin.nonLinearEffects(model, data, q, v)
        accel = plant.acceleration(0.0, q, v, u)
        tau = crane.system.actuation.T @ u
        diffs = (
            np.linalg.norm(engine.mass_matrix(q) - mass) / np.linalg.norm(mass),
            np.linalg.norm(engine.bias_forces(q, v) - bias) / np.linalg.norm(bias),
            np.linalg.norm(engine.acceleration(q, v, tau) - accel) / np.linalg.norm(accel),
        )
        worst = np.maximum(worst, diffs)
    return DynamicsAgreement(*map(float, worst), states=count)


# -- open-loop replay -----------------------------------------------------------------------------
def _check_replay_inputs(
    crane: CraneModel, t: np.ndarray, u: np.ndarray, q0: np.ndarray, substeps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    q0 = np.asarray(q0, dtype=float)
    n_u, nv = crane.system.actuation.shape
    if t.ndim != 1 or t.size < 1 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be a strictly increasing 1-D grid")
    if u.shape != (n_u, t.size):
        raise ValueError(f"u has shape {u.shape}, expected ({n_u}, {t.size})")
    if q0.shape != (nv,):
        raise ValueError(f"q0 has shape {q0.shape}, expected ({nv},) in Pinocchio order")
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    return t, u, q0


def replay_open_loop_mujoco(
    crane: CraneModel, t: np.ndarray, u: np.ndarray, q0: np.ndarray, substeps: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """Drive the MuJoCo crane from rest at q0 with u under ZOH (u[:, i+1] held on [t_i, t_{i+1}]).

    MuJoCo's RK4 with timestep (t_{i+1} − t_i) / substeps; the control force Bᵀu through
    ``qfrc_applied``. Returns q (nv, N) in Pinocchio order and the load body's position (3, N)
    at the samples t_i.
    """
    import mujoco

    t, u, q0 = _check_replay_inputs(crane, t, u, q0, substeps)
    engine = MujocoCrane(crane)
    model, data, index = engine.model, engine.data, engine.map.dof_index
    force = crane.system.actuation.T @ u  # (nv, N), Pinocchio order
    q_out = np.zeros((crane.system.nv, t.size))
    load = np.zeros((3, t.size))
    engine.set_state(q0)
    data.time = t[0]
    for i in range(t.size):
        q_out[:, i] = data.qpos[engine.map.qpos_index]
        load[:, i] = engine.load_position()
        if i == t.size - 1:
            break
        model.opt.timestep = (t[i + 1] - t[i]) / substeps
        data.qfrc_applied[:] = 0.0
        data.qfrc_applied[index] = force[:, i + 1]
        for _ in range(substeps):
            mujoco.mj_step(model, data)
    return q_out, load


def replay_open_loop_pinocchio(
    crane: CraneModel, t: np.ndarray, u: np.ndarray, q0: np.ndarray, substeps: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """The same replay on :class:`crane_sim.control.plant.Plant` (Pinocchio ABA, RK4 sub-steps).

    No wind and no joint-limit checks (unlike :func:`crane_sim.control.hybrid.simulate`), so both
    engines integrate the same ODE. Returns q (nv, N) in Pinocchio order and the load (3, N).
    """
    t, u, q0 = _check_replay_inputs(crane, t, u, q0, substeps)
    plant = Plant(crane.system, options=PlantOptions(substeps=substeps))
    q, v = q0.copy(), np.zeros(crane.system.nv)
    q_out = np.zeros((crane.system.nv, t.size))
    load = np.zeros((3, t.size))
    for i in range(t.size):
        q_out[:, i] = q
        load[:, i] = plant.output(q, v)[0]
        if i < t.size - 1:
            q, v = plant.step(float(t[i]), q, v, u[:, i + 1], float(t[i + 1] - t[i]))
    return q_out, load
