"""Constraint reactions λ̄ of eq. (2.10): the trolley's side and vertical reaction, the rope tension.

For the rotary crane λ̄ are the multipliers of the constraints (2.3): Φ̄1 = −x_t sin φ + y_t cos φ
(trolley on the girder line), Φ̄2 = −z_t (trolley in the girder plane), Φ̄3 = rope length. Given the
motion, Newton's law for the two point masses yields the same λ̄ as (2.10) without forming the
8×8 matrices, and in a form that holds for any crane (a gantry's trolley on its bridge alike):

    load:     λ̄3 = T = e · (m g_vec + F_ext − m γ̈)             (e: unit rope vector, trolley to load)
    trolley:  R = m_t p̈_t − m_t g_vec − T e                       (the structure's force on it)
              λ̄1 = −n · R,   λ̄2 = ẑ_up · R,   n = ẑ_up × a / ‖ẑ_up × a‖

with p̈_t the acceleration of the trolley body's centre of mass and a the direction the last
carrier moves the suspension point in (the rotary crane's girder, so n = [−sin φ, cos φ, 0]; for
a rope hanging from a slewing jib's head, the tangent of its circle).
"""

from __future__ import annotations

import numpy as np

from crane_sim.inverse.servo import RopeSupport
from crane_sim.model.crane import CraneModel
from crane_sim.model.kinematics import cross_matrix


def constraint_reactions(
    crane: CraneModel,
    support: RopeSupport,
    load_acceleration: np.ndarray,
    load_force: np.ndarray | None = None,
) -> np.ndarray:
    """λ̄ = [λ̄1, λ̄2, λ̄3] (side force, vertical force, rope tension T) [N], shape (3, N).

    ``support`` is the rope's support along the motion (:meth:`ServoEquations.rope_support`);
    ``load_acceleration`` is γ̈ (3, N); ``load_force`` the external force on the load (3, N).
    """
    gravity = crane.gravity_vector[:, None]
    load = crane.load_mass * (gravity - load_acceleration)
    if load_force is not None:
        load += load_force
    rope = support.rope
    tension = np.einsum("in,in->n", rope, load)
    reaction = crane.trolley_mass * (support.trolley_acceleration - gravity) - tension * rope
    up = -gravity[:, 0] / np.linalg.norm(gravity)
    normal = cross_matrix(up) @ support.travel  # ẑ_up × a, one 3 × 3 product for all samples
    normal /= np.sqrt(np.einsum("in,in->n", normal, normal))
    side = -np.einsum("in,in->n", normal, reaction)
    return np.array([side, up @ reaction, tension])
