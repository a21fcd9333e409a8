"""Casadi twin of a Pinocchio model: M, h, Φ, C, Ċq̇ as exact symbolic expressions.

pip's Pinocchio has no casadi bindings, so the twin is rebuilt here by walking the pin.Model's
joints, placements, inertias, armature and gravity. Supported: revolute and prismatic joints with any
axis (one coordinate each). The dynamics are each body's Newton–Euler equations projected on the
coordinates (equal to Lagrange's equations of L = T − V):

    M(q) = Σ_b m_b J_cᵀ J_c + J_ωᵀ I_w J_ω + diag(armature),          I_w = R I_c Rᵀ
    h(q, v) = Σ_b J_cᵀ m_b (J̇_c v − g) + J_ωᵀ (I_w J̇_ω v + ω × I_w ω)   (Coriolis, centrifugal,
                                                                          gravity of 2.8)

which is what Pinocchio's CRBA and nonLinearEffects compute, so the two check each other. (Written
so rather than by differentiating T and V: h costs a quarter of the operations, 292 instead of
1 087 for the rotary crane, in every generated function that holds it.)

The model's data enter as symbols π (:mod:`crane_sim.model.structure`): the expressions, and the C
code generated from them, depend only on the system's structure, and any values of its masses,
inertias, armature, gravity, damping and input gains can be plugged in at run time.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from crane_sim.model.kinematics import cross_matrix
from crane_sim.model.structure import (
    ModelStructure,
    joint_kind_and_axis,
    model_structure,
    parameter_values,
)
from crane_sim.model.system import ServoSystem


@dataclass(frozen=True)
class SymbolicDynamics:
    """Symbolic (casadi SX) quantities of a :class:`ServoSystem` in Pinocchio coordinate order.

    Attributes:
        q, v: the coordinate and velocity symbols (nv each).
        parameters: the parameter symbols π (see :mod:`crane_sim.model.structure`); the
            expressions hold them only when built with ``parametric=True``.
        parameter_values: π of the system the twin was built from.
        structure: the structure the expressions depend on.
        mass_matrix: M(q; π), (nv × nv).
        bias_forces: h(q, v; π) = C(q, v) v + g(q).
        damping: d(π), the generalized viscous damping (nv,): force −d ⊙ v.
        actuation: B(π) of eq. (2.9), (n_u × nv): generalized control force Bᵀu.
        output_position: Φ(q), the output point's world position (3.1; eq. 2.7 for the crane).
        output_jacobian: C(q) = ∂Φ/∂q (3.2).
        output_bias_acceleration: Ċ(q, v) v.
        joint_origins: world position of each joint's origin, before its own motion (the
            suspension point of a rope is the hoist's), indexed by Pinocchio joint id (0: world).
        body_centres: world position of each body's centre of mass c(q; π), same indexing.
    """

    q: ca.SX
    v: ca.SX
    parameters: ca.SX
    parameter_values: np.ndarray
    structure: ModelStructure
    mass_matrix: ca.SX
    bias_forces: ca.SX
    damping: ca.SX
    actuation: ca.SX
    output_position: ca.SX
    output_jacobian: ca.SX
    output_bias_acceleration: ca.SX
    joint_origins: tuple[ca.SX, ...]
    body_centres: tuple[ca.SX, ...]

    def functions(self) -> dict[str, ca.Function]:
        """Numeric casadi Functions of every quantity (π fixed to the system's), for checks and notebooks."""
        q, v = self.q, self.v

        def fixed(expression: ca.SX) -> ca.SX:
            return ca.substitute(expression, self.parameters, ca.DM(self.parameter_values))

        return {
            "mass_matrix": ca.Function("mass_matrix", [q], [fixed(self.mass_matrix)]),
            "bias_forces": ca.Function("bias_forces", [q, v], [fixed(self.bias_forces)]),
            "output_position": ca.Function("output_position", [q], [self.output_position]),
            "output_jacobian": ca.Function("output_jacobian", [q], [self.output_jacobian]),
            "output_bias_acceleration": ca.Function(
                "output_bias_acceleration", [q, v], [self.output_bias_acceleration]
            ),
        }


def symbolic_dynamics(system: ServoSystem, parametric: bool = False) -> SymbolicDynamics:
    """Build the casadi twin of ``system.model`` (the same pin.Model the numeric side uses).

    With ``parametric`` the expressions keep the parameter symbols π (for code that serves every
    system of the structure); otherwise π is replaced by this system's values.
    """
    model = system.model
    nv = model.nv
    structure = model_structure(system)
    q = ca.SX.sym("q", nv)
    v = ca.SX.sym("v", nv)
    pi = ca.SX.sym("pi", len(structure.parameter_names))

    def par(name: str) -> ca.SX:
        """The symbol of datum ``name``, or 0 where it is a structural zero."""
        index = structure.index(name)
        return ca.SX(0) if index is None else pi[index]

    rotations: list[ca.SX] = [ca.SX.eye(3)]
    positions: list[ca.SX] = [ca.SX.zeros(3)]
    origins: list[ca.SX] = [ca.SX.zeros(3)]
    centres: list[ca.SX] = [ca.SX.zeros(3)]
    # angular-velocity Jacobian of each joint frame, built up along the chain
    angular_jacobians: list[ca.SX] = [ca.SX.zeros(3, nv)]
    mass_matrix = ca.SX.zeros(nv, nv)
    bias = ca.SX.zeros(nv)
    gravity = ca.vertcat(*(par(f"gravity_{a}") for a in "xyz"))
    for i in range(1, model.njoints):
        joint = model.joints[i]
        kind, axis = joint_kind_and_axis(joint)
        parent = model.parents[i]
        placement = model.jointPlacements[i]
        rot = rotations[parent] @ ca.SX(placement.rotation)
        pos = positions[parent] + rotations[parent] @ ca.SX(placement.translation)
        origins.append(pos)
        qi = q[joint.idx_q]
        jac_w = ca.SX(angular_jacobians[parent])
        if kind == "revolute":
            skew = cross_matrix(axis)
            rot = rot @ (ca.SX.eye(3) + ca.sin(qi) * skew + (1 - ca.cos(qi)) * (skew @ skew))
            jac_w[:, joint.idx_v] = jac_w[:, joint.idx_v] + rot @ axis
        else:
            pos = pos + rot @ (axis * qi)
        rotations.append(rot)
        positions.append(pos)
        angular_jacobians.append(jac_w)
        mass = par(f"body{i}.mass")
        lever = ca.vertcat(*(par(f"body{i}.com_{a}") for a in "xyz"))
        centres.append(pos + rot @ lever)
        rotational = ca.SX.zeros(3, 3)
        for r in range(3):
            for c in range(r, 3):
                rotational[r, c] = rotational[c, r] = par(f"body{i}.I{r}{c}")
        if not (mass.is_zero() and rotational.is_zero()):
            com = centres[i]
            jac_c = ca.jacobian(com, q)
            omega = jac_w @ v
            inertia = rot @ rotational @ rot.T  # about the centre of mass, world frame
            mass_matrix += mass * (jac_c.T @ jac_c) + jac_w.T @ inertia @ jac_w
            com_bias = ca.jtimes(jac_c @ v, q, v)  # J̇_c v
            spin_bias = inertia @ ca.jtimes(omega, q, v) + ca.cross(omega, inertia @ omega)
            bias += jac_c.T @ (mass * (com_bias - gravity)) + jac_w.T @ spin_bias
    mass_matrix += ca.diag(ca.vertcat(*(par(f"armature{k}") for k in range(nv))))
    n_u = system.actuation.shape[0]
    actuation = ca.SX.zeros(n_u, nv)
    for r in range(n_u):
        for c in range(nv):
            actuation[r, c] = par(f"B{r}{c}")

    frame = model.frames[system.output_frame_id]
    joint_id = frame.parentJoint
    out_pos = positions[joint_id] + rotations[joint_id] @ ca.SX(frame.placement.translation)
    out_jac = ca.jacobian(out_pos, q)
    out_bias = ca.jtimes(out_jac @ v, q, v)
    values = parameter_values(system)
    damping = ca.vertcat(*(par(f"damping{k}") for k in range(nv)))
    dynamics = [mass_matrix, bias, damping, actuation, *centres]
    if not parametric:
        dynamics = ca.substitute(dynamics, [pi], [ca.DM(values)])
    return SymbolicDynamics(
        q=q,
        v=v,
        parameters=pi,
        parameter_values=values,
        structure=structure,
        mass_matrix=dynamics[0],
        bias_forces=dynamics[1],
        damping=dynamics[2],
        actuation=dynamics[3],
        output_position=out_pos,
        output_jacobian=out_jac,
        output_bias_acceleration=out_bias,
        joint_origins=tuple(origins),
        body_centres=tuple(dynamics[4:]),
    )
