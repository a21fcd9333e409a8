"""Constraint reactions λ̄ of eq. (2.10) for the crane: trolley side and vertical force, rope tension.

λ̄ are the multipliers of the constraints (2.3): Φ̄1 = −x_t sin φ + y_t cos φ (trolley on the girder
line), Φ̄2 = −z_t (trolley in the girder plane), Φ̄3 = rope length. The reaction force −C̄ᵀλ̄ acts on
the trolley as −λ̄1 n + λ̄2 ẑ + λ̄3 e and on the load as −λ̄3 e (n = [−sin φ, cos φ, 0], e the unit
rope vector from trolley to load). Given the motion, Newton's law for the two point masses yields
the same λ̄ as (2.10) without forming the 8×8 matrices:

    load:     λ̄3 = T = e · (m g_vec + F_ext − m γ̈)
    trolley:  λ̄1 = −n · (m_t p̈_t − T e),   λ̄2 = ẑ · (m_t p̈_t − m_t g_vec − T e)
"""

from __future__ import annotations

import numpy as np

from crane_sim.model.crane import CraneModel


def trolley_acceleration(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """p̈_t of the trolley at (s cos φ, s sin φ, 0), shape (3, N); q, dq, ddq in paper order."""
    phi, s = q[0], q[1]
    dphi, ds = dq[0], dq[1]
    ddphi, dds = ddq[0], ddq[1]
    radial = dds - s * dphi**2
    tangential = s * ddphi + 2 * ds * dphi
    return np.array(
        [
            radial * np.cos(phi) - tangential * np.sin(phi),
            radial * np.sin(phi) + tangential * np.cos(phi),
            np.zeros_like(phi),
        ]
    )


def rope_direction(q: np.ndarray) -> np.ndarray:
    """Unit rope vector e from trolley to load in world axes (eq. 2.7 divided by l), shape (3, N)."""
    phi, t1, t2 = q[0], q[3], q[4]
    along, across = np.sin(t2), -np.sin(t1) * np.cos(t2)
    return np.array(
        [
            along * np.cos(phi) - across * np.sin(phi),
            along * np.sin(phi) + across * np.cos(phi),
            -np.cos(t1) * np.cos(t2),
        ]
    )


def constraint_reactions(
    crane: CraneModel,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    load_acceleration: np.ndarray,
    load_force: np.ndarray | None = None,
) -> np.ndarray:
    """λ̄ = [λ̄1, λ̄2, λ̄3] (side force, vertical force, rope tension T) [N], shape (3, N).

    ``load_acceleration`` is γ̈ (3, N); ``load_force`` the external force on the load (3, N).
    """
    params = crane.params
    gravity = np.array([0.0, 0.0, -params.gravity])[:, None]
    force = np.zeros_like(load_acceleration) if load_force is None else load_force
    rope = rope_direction(q)
    tension = np.einsum(
        "in,in->n", rope, params.load_mass * gravity + force - params.load_mass * load_acceleration
    )
    trolley = params.trolley_mass * trolley_acceleration(q, dq, ddq)
    normal = np.array([-np.sin(q[0]), np.cos(q[0]), np.zeros_like(q[0])])
    side = -np.einsum("in,in->n", normal, trolley - tension * rope)
    vertical = trolley[2] - params.trolley_mass * gravity[2] - tension * rope[2]
    return np.array([side, vertical, tension])
