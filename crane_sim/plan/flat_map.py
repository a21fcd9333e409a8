"""The flatness map of any crane whose load hangs on a hoisted rope, built on the casadi twin.

A point-mass load on a massless rope obeys m γ̈ = −T e + m g_vec, so the rope direction is
e = −a/‖a‖ with a = γ̈ + g ẑ, and the tension T = m‖a‖ (the closed form of inverse/flatness.py,
without its rotary-crane formulas). Whatever the joints, the crane's coordinates q then satisfy five
equations, written with the twin's forward kinematics only:

    G(q; γ, γ̈) = [ Φ(q) − γ ;  e_xy(q) + a_xy/‖a‖ ] = 0,      e(q) = ∂Φ/∂q_hoist     (3.1), (2.7)

(e is the hoist's unit axis, i.e. the rope direction, for a prismatic hoist carrying the load).
Differentiating in time, Ġ = G_q q̇ + G_γ γ̇ + G_γ̈ γ⃛ = 0 and G̈ = G_q q̈ + … + G_γ̈ γ⁗ = 0 are
linear in q̇ and q̈; then Bᵀu = M(q) q̈ + h(q, q̇) + d ⊙ q̇ (2.8), whose unactuated rows vanish.
With K(q) = [Φ(q); e(q)] and J = ∂K/∂q, the first five rows of J are ∂G/∂q, and

    J₅ q̇ = [γ̇; ė_xy],     J₅ q̈ = [γ̈; ë_xy] − (J̇ q̇)₅,      e_xy = −a_xy/‖a‖ and its rates,

so :meth:`FlatMap.solve` (vectorised Newton, then q̇ and q̈) evaluates K, J, J̇q̇ and the inverse
dynamics with the crane structure's compiled kernels (:mod:`crane_sim.inverse.kernels`), and the
optimal planner uses the casadi Functions of G, Ġ, G̈ and u (q, q̇, q̈ at the samples as decision
variables tied by G, Ġ, G̈).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from crane_sim.errors import CraneSimError, InfeasibleMotionError
from crane_sim.inverse.flatness import input_map, rope_from_load
from crane_sim.inverse.servo import ServoEquations
from crane_sim.model.structure import joint_kind_and_axis
from crane_sim.model.symbolic import symbolic_dynamics
from crane_sim.model.system import ServoSystem

__all__ = ["FlatMap", "FlatMotion"]

NEWTON_TOL = 1e-11
"""Newton on G(q) = 0 stops when max |G| is below this [m]."""
NEWTON_MAX_ITER = 30


@dataclass(frozen=True)
class FlatMotion:
    """Crane motion and control along a load path, Pinocchio coordinate order.

    Attributes:
        q, dq, ddq: coordinates and their first two time derivatives, shape (nv, N).
        u: inputs in the system's input order, shape (n_u, N).
        tension: signed rope tension m‖a‖ sign(a_z) [N], shape (N,) (≤ 0: slack rope).
        swing: angle of the rope from the vertical, atan2(‖a_xy‖, a_z) [rad], shape (N,).
        unactuated_residual: the part of M q̈ + h + d q̇ that Bᵀu cannot supply (≈ 0), (nv, N).
    """

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    tension: np.ndarray
    swing: np.ndarray
    unactuated_residual: np.ndarray


@dataclass(frozen=True, eq=False)
class FlatMap:
    """G, Ġ, G̈ and u(q, q̇, q̈) of one :class:`ServoSystem` whose output hangs on a hoist."""

    system: ServoSystem

    def __post_init__(self) -> None:
        model = self.system.model
        if model.nv != 5:
            raise CraneSimError(
                f"the flatness map needs 3 load coordinates and 2 rope angles (nv = 5), got "
                f"nv = {model.nv}"
            )
        joint = model.joints[self.hoist_joint]
        kind, _ = joint_kind_and_axis(joint)
        if kind != "prismatic":
            raise CraneSimError(
                f"the load must be carried by a prismatic hoist joint; "
                f"{model.names[self.hoist_joint]!r} is {kind}"
            )

    @property
    def hoist_joint(self) -> int:
        """Pinocchio joint id of the hoist (the joint that carries the output frame)."""
        model = self.system.model
        return model.frames[self.system.output_frame_id].parentJoint

    @property
    def load_mass(self) -> float:
        """m: the mass carried by the hoist (the point-mass load) [kg]."""
        return float(self.system.model.inertias[self.hoist_joint].mass)

    @property
    def gravity(self) -> float:
        """g [m/s²], acting along −z (the model's gravity must point down)."""
        g = np.asarray(self.system.model.gravity.linear, dtype=float)
        if abs(g[0]) > 0 or abs(g[1]) > 0 or not g[2] < 0:
            raise CraneSimError(f"the flatness map needs gravity along −z, got {g.tolist()}")
        return float(-g[2])

    @cached_property
    def functions(self) -> dict[str, ca.Function]:
        """casadi Functions of the optimal planner: ``kinematics`` (q, v, a, γ..γ⁗) -> (G, Ġ,
        G̈) and ``inputs`` (q, v, a) -> (u, unactuated residual)."""
        system = self.system
        twin = symbolic_dynamics(system)
        q, v = twin.q, twin.v
        nv = system.nv
        a = ca.SX.sym("a", nv)
        g = [ca.SX.sym(f"gamma{k}", 3) for k in range(5)]
        hoist_v = system.model.joints[self.hoist_joint].idx_v
        rope = twin.output_jacobian[:, hoist_v]
        acc = g[2] + ca.vertcat(0, 0, self.gravity)
        norm = ca.norm_2(acc)
        residual = ca.vertcat(twin.output_position - g[0], rope[:2] + acc[:2] / norm)
        first = ca.jtimes(residual, ca.vertcat(q, g[0], g[2]), ca.vertcat(v, g[1], g[3]))
        second = ca.jtimes(
            first,
            ca.vertcat(q, v, g[0], g[1], g[2], g[3]),
            ca.vertcat(v, a, g[1], g[2], g[3], g[4]),
        )
        kinematics = ca.Function("flat_kinematics", [q, v, a, *g], [residual, first, second])
        tau = twin.mass_matrix @ a + twin.bias_forces + ca.DM(system.damping) * v
        actuation_t = np.asarray(system.actuation, dtype=float).T  # (nv, n_u)
        u = ca.DM(input_map(system)) @ tau
        inputs = ca.Function("flat_inputs", [q, v, a], [u, tau - ca.DM(actuation_t) @ u])
        return {"kinematics": kinematics, "inputs": inputs}

    @cached_property
    def _equations(self) -> ServoEquations:
        """The compiled kernels of the system's structure with its π: K, J, J̇q̇, RNEA."""
        return ServoEquations(self.system)

    def _newton(
        self, target: np.ndarray, q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Newton on G(q) = K₅(q) − ``target`` (5, N) = 0 from ``q``: the poses, J₅ = ∂G/∂q
        (N, 5, nv) and max |G| per sample."""
        equations = self._equations
        for _ in range(NEWTON_MAX_ITER):
            pose, jac = equations.rope_pose(q)
            g_val, jac = pose[:5] - target, jac[:, :5]
            worst = np.abs(g_val).max(axis=0)
            if worst.max() < NEWTON_TOL:
                break
            step = np.linalg.solve(jac, g_val.T[:, :, None])[:, :, 0].T
            q = q - np.where(np.isfinite(step), step, np.inf)
        return q, jac, worst

    def solve(
        self,
        reference: np.ndarray,
        times: np.ndarray | None = None,
        guess: np.ndarray | None = None,
    ) -> FlatMotion:
        """q, q̇, q̈, u, tension and swing for γ_d and its derivatives ``reference`` (5, 3, N).

        q by Newton on G(q) = 0 at every sample at once (started from ``guess``, the poses of a
        nearby motion (nv, N), else from the system's rest guess; revolute coordinates unwrapped
        along the samples); q̇ and q̈ from the linear Ġ = 0, G̈ = 0.

        Raises:
            InfeasibleMotionError: Newton finds no pose at some sample (the load out of reach);
                the message names the time when ``times`` is given.
        """
        n = reference.shape[-1]
        system = self.system
        nv = system.nv
        gravity = np.array([0.0, 0.0, -self.gravity])
        rope, rope_rate, rope_acc, tension = rope_from_load(gravity, self.load_mass, reference)
        target = np.vstack([reference[0], rope[:2]])  # G = K₅(q) − target
        worst = np.full(n, np.inf)
        if guess is not None and guess.shape == (nv, n):
            q, jac, worst = self._newton(target, guess)
        if not worst.max() < NEWTON_TOL:
            rest = system.rest_guess(reference[0], self._equations.flat_solve)
            q, jac, worst = self._newton(target, rest)
        if not worst.max() < NEWTON_TOL:
            bad = np.flatnonzero(~(worst < NEWTON_TOL))
            j = int(bad[0]) if bad.size else 0
            when = f" at t = {times[j]:.4g} s" if times is not None else f" at sample {j}"
            raise InfeasibleMotionError(
                f"no crane pose puts the load at {reference[0][:, j].round(6).tolist()} m with "
                f"the rope along the required direction{when}: the load is out of reach",
                time=None if times is None else float(times[j]),
            )
        for i in range(1, system.model.njoints):
            if joint_kind_and_axis(system.model.joints[i])[0] == "revolute":
                idx = system.model.joints[i].idx_v
                q[idx] = np.unwrap(q[idx])
        rates = np.vstack([reference[1], rope_rate[:2]])
        dq = np.linalg.solve(jac, rates.T[:, :, None])[:, :, 0].T
        accelerations = np.vstack([reference[2], rope_acc[:2]])
        bias = self._equations.rope_bias(q, dq)[:5]
        ddq = np.linalg.solve(jac, (accelerations - bias).T[:, :, None])[:, :, 0].T
        tau = self._equations.inverse_dynamics(q, dq, ddq)
        u = input_map(system) @ tau
        acc = reference[2] - gravity[:, None]
        swing = np.arctan2(np.sqrt(acc[0] ** 2 + acc[1] ** 2), acc[2])
        return FlatMotion(
            q=q, dq=dq, ddq=ddq, u=u, tension=tension, swing=swing,
            unactuated_residual=tau - system.actuation.T @ u,
        )  # fmt: skip
