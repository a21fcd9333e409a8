"""Closed-form (differential flatness) inverse dynamics of a point-mass crane: the exact oracle.

A point-mass load on a massless rope obeys m γ̈ = −T e + m g_vec + F_ext, where e is the unit
rope vector from the suspension point down to the load. Hence, from the load path alone,

    a = γ̈ − g_vec − F_ext / m,   T = m ‖a‖,   e = −a / ‖a‖           (rope tension and direction)

and ė, ë follow from γ⃛, γ⁗ (and the force's rates) by differentiating e = −a/‖a‖. The crane's
pose is the q with load position Φ(q) = γ and rope direction e(q) = e; q̇ and q̈ follow from the
kinematics by the implicit function theorem, for any crane of revolute and prismatic joints, rotary
or gantry: compiled (Newton sample after sample from the Taylor prediction off the one before,
``csrc/flat_track.c``), and in numpy (:class:`crane_sim.model.kinematics.RopeKinematics`) where
nothing is compiled or the compiled continuation finds no pose inside the joint limits (numpy then
finds one from scratch, or names the time and reason there is none). u follows from the inverse
dynamics (the compiled twin of Pinocchio's RNEA, all samples in one call), whose two unactuated
(swing) rows must vanish. For the rotary crane this is eq. (2.7) inverted:
l = γ_z / e_z, trolley p = γ − l e, φ, s its polar coordinates, θ1, θ2 from e in the girder frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from crane_sim.inverse.feasibility import check_motion, check_tension
from crane_sim.inverse.servo import ServoEquations
from crane_sim.model.crane import CraneModel
from crane_sim.model.kinematics import TrackedPoses
from crane_sim.model.system import ServoSystem, per_system


@dataclass(frozen=True)
class FlatSolution:
    """Exact crane motion and control for a prescribed load path (crane coordinate order).

    Attributes:
        t: sample times [s], shape (N,).
        q, dq, ddq: the coordinates (the rotary crane: [φ, s, l, θ1, θ2]) and their first two
            time derivatives, shape (5, N).
        u: the inputs (the rotary crane: [M_b, F, M_w]), shape (3, N).
        tension: rope tension T [N], shape (N,).
        unactuated_residual: the RNEA rows of the swing joints (zero for an exact solution), (2, N).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    tension: np.ndarray
    unactuated_residual: np.ndarray


def rope_from_load(
    gravity: np.ndarray, load_mass: float, reference: np.ndarray, force: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """e, ė, ë (3, N) and the signed tension (N,) from γ_d's derivatives (5, 3, N) and F (3, 3, N)
    (None: no force).

    The tension is negative where the rope would have to push (the load accelerating down faster
    than gravity, a slack rope).
    """
    g = np.asarray(gravity, dtype=float)[:, None]
    force = np.zeros((3, *reference.shape[1:])) if force is None else force
    acc = reference[2] - g - force[0] / load_mass
    jerk = reference[3] - force[1] / load_mass
    snap = reference[4] - force[2] / load_mass
    norm = np.linalg.norm(acc, axis=0)
    unit = acc / norm
    rate = np.einsum("in,in->n", unit, jerk)  # d‖a‖/dt
    unit_rate = (jerk - unit * rate) / norm
    rate2 = np.einsum("in,in->n", unit_rate, jerk) + np.einsum("in,in->n", unit, snap)
    unit_acc = (snap - 2.0 * unit_rate * rate - unit * rate2) / norm
    return -unit, -unit_rate, -unit_acc, _signed_tension(g, load_mass, acc, norm)


def rope_tension(gravity: np.ndarray, load_mass: float, reference: np.ndarray) -> np.ndarray:
    """The signed tension T = ±m ‖γ̈ − g‖ (N,) of :func:`rope_from_load` alone, without a force."""
    g = np.asarray(gravity, dtype=float)[:, None]
    acc = reference[2] - g
    return _signed_tension(g, load_mass, acc, np.linalg.norm(acc, axis=0))


def _signed_tension(
    g: np.ndarray, load_mass: float, acc: np.ndarray, norm: np.ndarray
) -> np.ndarray:
    """m ‖a‖, negative where a points down (the rope would have to push)."""
    up = -g[:, 0] / np.linalg.norm(g)
    return load_mass * norm * np.sign(up @ acc)


@per_system
def input_map(system: ServoSystem) -> np.ndarray:
    """(Bᵀ)⁺, the least-squares map from generalized forces to the inputs (read-only)."""
    inverse = np.linalg.pinv(system.actuation.T)
    inverse.flags.writeable = False
    return inverse


class FlatnessSolver:
    """Closed-form solver for one crane model; reuse it for many paths."""

    def __init__(self, crane: CraneModel) -> None:
        self.crane = crane

    @cached_property
    def _equations(self) -> ServoEquations:
        """The crane's compiled kernels with its π: the flat track and the inverse dynamics."""
        return ServoEquations(self.crane.system)

    def motion(
        self, t: np.ndarray, reference: np.ndarray, force: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ (5, N) and signed tension (N,) for γ_d and derivatives ``reference`` (5, 3, N).

        ``force`` is the external force on the load and its first two derivatives, (3, 3, N).
        Raises InfeasibleMotionError naming the first time of a slack rope or an unreachable pose.
        """
        crane = self.crane
        poses, tension = self.poses(t, reference, force)
        q, dq, ddq = (crane.to_paper(x) for x in (poses.q, poses.dq, poses.ddq))
        return q, dq, ddq, tension

    def poses(
        self, t: np.ndarray, reference: np.ndarray, force: np.ndarray | None = None
    ) -> tuple[TrackedPoses, np.ndarray]:
        """:meth:`motion` in Pinocchio order (the compiled kernels' own), checked the same way."""
        crane = self.crane
        t = np.asarray(t, dtype=float)
        rope, rope_rate, rope_acc, tension = rope_from_load(
            crane.gravity_vector, crane.load_mass, reference, force
        )
        check_tension(t, tension)  # e points up where the rope is slack: no pose to look for
        target = np.vstack([reference[0], rope])
        rates = np.vstack([reference[1], rope_rate])
        accelerations = np.vstack([reference[2], rope_acc])
        kinematics = crane.kinematics
        equations = self._equations
        when = f"t = {t[0]:.4g} s"
        start = kinematics.find(target[:, 0], when, float(t[0]), equations.flat_solve)
        poses = equations.kernels.track(
            t, target, rates, accelerations, start, equations.parameters
        )
        if poses is None or not kinematics.all_inside(poses.q):
            # nothing compiled, no pose or one out of reach: numpy finds it or words why
            poses = kinematics.track(t, target, rates, accelerations, start)
        check_motion(crane, t, crane.to_paper(poses.q), tension)
        return poses, tension

    def solve(
        self, t: np.ndarray, reference: np.ndarray, force: np.ndarray | None = None
    ) -> FlatSolution:
        """Exact q, q̇, q̈, u and tension at the times ``t`` for the load path ``reference``."""
        q, dq, ddq, tension = self.motion(t, reference, force)
        crane = self.crane
        q_pin, dq_pin, ddq_pin = crane.to_pin(q), crane.to_pin(dq), crane.to_pin(ddq)
        load_force = None if force is None else force[0]
        tau = self._equations.inverse_dynamics(q_pin, dq_pin, ddq_pin, load_force)
        u, residual = self.inputs(tau)
        return FlatSolution(
            t=t, q=q, dq=dq, ddq=ddq, u=u, tension=tension, unactuated_residual=residual
        )

    def inputs(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """u (n_u, N) with Bᵀu = τ (Pinocchio order (n, N)) in least squares, and the swing rows
        τ − Bᵀu that no input drives, which vanish for an exact motion (2, N)."""
        crane = self.crane
        actuation = crane.system.actuation
        u = input_map(crane.system) @ tau  # least squares: the swing rows are the residual
        swings = [crane.coordinate_names.index(s) for s in crane.roles.swings]
        return u, crane.to_paper(tau - actuation.T @ u)[swings]
