"""Closed-form (differential flatness) inverse dynamics of the point-mass crane: the exact oracle.

A point-mass load on a massless rope obeys m γ̈ = −T e + m g_vec + F_ext, where e is the unit
rope vector from the trolley down to the load. Hence, from the load path alone,

    a = γ̈ + g ẑ − F_ext / m,   T = m ‖a‖,   e = −a / ‖a‖           (rope tension and direction)
    l = γ_z / e_z,   trolley p = γ − l e   (p_z = 0: the girder plane)
    φ = atan2(p_y, p_x),  s = ‖p_xy‖,  R_z(−φ) e = [sin θ2, −sin θ1 cos θ2, −cos θ1 cos θ2]  (2.7)

q̇ and q̈ are exact time derivatives of these expressions (casadi forward AD, using γ⃛ and γ⁗);
u follows from the inverse dynamics (the compiled twin of Pinocchio's RNEA, all samples in one
call), whose two unactuated rows must vanish.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from crane_sim.inverse.feasibility import check_motion
from crane_sim.inverse.servo import ServoEquations
from crane_sim.model.crane import CraneModel


@dataclass(frozen=True)
class FlatSolution:
    """Exact crane motion and control for a prescribed load path (paper coordinate order).

    Attributes:
        t: sample times [s], shape (N,).
        q, dq, ddq: [φ, s, l, θ1, θ2] and their first two time derivatives, shape (5, N).
        u: [M_b, F, M_w], shape (3, N).
        tension: rope tension T [N], shape (N,).
        unactuated_residual: the RNEA rows of θ1, θ2 (zero for an exact solution), shape (2, N).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    tension: np.ndarray
    unactuated_residual: np.ndarray


@functools.cache
def _flat_map(gravity: float, load_mass: float) -> ca.Function:
    """casadi Function (γ, γ̇, γ̈, γ⃛, γ⁗, F, Ḟ, F̈) -> (q, q̇, q̈, signed tension) in paper order."""
    g = [ca.SX.sym(f"gamma{k}", 3) for k in range(5)]
    f = [ca.SX.sym(f"force{k}", 3) for k in range(3)]
    acc = g[2] + ca.vertcat(0, 0, gravity) - f[0] / load_mass
    norm = ca.norm_2(acc)
    rope = -acc / norm
    length = g[0][2] / rope[2]
    trolley = g[0] - length * rope
    phi = ca.atan2(trolley[1], trolley[0])
    s = ca.sqrt(trolley[0] ** 2 + trolley[1] ** 2)
    rope_x = ca.cos(phi) * rope[0] + ca.sin(phi) * rope[1]
    rope_y = -ca.sin(phi) * rope[0] + ca.cos(phi) * rope[1]
    theta2 = ca.asin(rope_x)
    theta1 = ca.atan2(-rope_y, -rope[2])
    q = ca.vertcat(phi, s, length, theta1, theta2)
    state = ca.vertcat(g[0], g[1], g[2], g[3], f[0], f[1])
    rate = ca.vertcat(g[1], g[2], g[3], g[4], f[1], f[2])
    dq = ca.jtimes(q, state, rate)
    ddq = ca.jtimes(dq, state, rate)
    # signed tension: negative when the rope would have to push (a_z <= 0, slack rope)
    tension = load_mass * norm * ca.sign(acc[2])
    return ca.Function("flat_map", [*g, *f], [q, dq, ddq, tension])


@dataclass(frozen=True, eq=False)
class FlatnessSolver:
    """Closed-form solver for one crane model; reuse it for many paths (the casadi map is cached)."""

    crane: CraneModel

    @cached_property
    def _map(self) -> ca.Function:
        return _flat_map(self.crane.params.gravity, self.crane.params.load_mass)

    def motion(
        self, t: np.ndarray, reference: np.ndarray, force: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ (5, N) and signed tension (N,) for γ_d and derivatives ``reference`` (5, 3, N).

        ``force`` is the external force on the load and its first two derivatives, (3, 3, N).
        Raises InfeasibleMotionError naming the first time of a slack rope or an unreachable pose.
        """
        n = reference.shape[-1]
        force = np.zeros((3, 3, n)) if force is None else force
        q, dq, ddq, tension = (np.array(x) for x in self._map.map(n)(*reference, *force))
        q[0] = np.unwrap(q[0])
        check_motion(self.crane, t, reference[0], q, tension.ravel())
        return q, dq, ddq, tension.ravel()

    def solve(
        self, t: np.ndarray, reference: np.ndarray, force: np.ndarray | None = None
    ) -> FlatSolution:
        """Exact q, q̇, q̈, u and tension at the times ``t`` for the load path ``reference``."""
        q, dq, ddq, tension = self.motion(t, reference, force)
        crane = self.crane
        numeric = crane.system
        q_pin, dq_pin, ddq_pin = crane.to_pin(q), crane.to_pin(dq), crane.to_pin(ddq)
        load_force = None if force is None else force[0]
        tau = ServoEquations(numeric).inverse_dynamics(q_pin, dq_pin, ddq_pin, load_force)
        actuation = numeric.actuation
        u, *_ = np.linalg.lstsq(actuation.T, tau, rcond=None)
        residual = crane.to_paper(tau - actuation.T @ u)[3:]
        return FlatSolution(
            t=t, q=q, dq=dq, ddq=ddq, u=u, tension=tension, unactuated_residual=residual
        )
