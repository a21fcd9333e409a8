"""Servo-constraint inverse dynamics: the index-3 DAE (4.1) and its BDF-k Newton stepper (5.1).

Generic: it takes a :class:`~crane_sim.model.system.ServoSystem` (a Pinocchio model, an output frame and an
actuation map), never crane formulas. With n coordinates, m = 3 outputs and k = n − m independent
coordinates, the unknowns of one step are z = [q, v, u] (2n + m) and the equations (5.1) are

    (4.1a)  q' − v = 0                                         n rows
    (4.1b)  Dᵀ (M v' − F) = 0,   F = Bᵀu − h − d ⊙ v          k rows
    (4.1c)  b = C M⁻¹ F − ξ + s = 0,   ξ = γ̈_d − Ċ v           m rows
    (4.1d)  c = Φ(q) − γ_d = 0                                 m rows

where ' is the BDF-k derivative at t_{n+1}, D = [I; −W⁻¹U] from the partitioning C = [U, W] (4.2),
and s is the stabilising term αċ + βc + γ∫c of (5.2) (zero for pure inverse dynamics). Newton uses
the exact Jacobian of the casadi twin, generated as C and compiled once per model structure (see
:mod:`crane_sim.inverse.kernels`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from crane_sim.checks import BOUNDS
from crane_sim.errors import InfeasibleMotionError, SolverError
from crane_sim.inverse.kernels import OUTPUT_AXES, model_kernels
from crane_sim.inverse.stepper import StepOutcome, Stepper
from crane_sim.model.structure import parameter_values
from crane_sim.model.system import ServoSystem

BDF_COEFFICIENTS: dict[int, tuple[float, ...]] = {
    1: (1.0, -1.0),
    2: (3 / 2, -2.0, 1 / 2),
    3: (11 / 6, -3.0, 3 / 2, -1 / 3),
    4: (25 / 12, -4.0, 3.0, -4 / 3, 1 / 4),
    5: (137 / 60, -5.0, 5.0, -10 / 3, 5 / 4, -1 / 5),
}
"""Fixed-step BDF-k coefficients α_j: Σ_j α_j y_{n+1−j} = Δt y'_{n+1}."""

MAX_NEWTON_ITERATIONS = int(BOUNDS["solver.max_iter"].high)
"""Upper bound of Newton iterations per step (the compiled stepper counts in a C int)."""
SINGULAR_W_CONDITION = 1e12
"""The partition block W of (4.2) counts as singular above this condition number."""


def partition_condition(t: np.ndarray, w_blocks: np.ndarray, pose: str | None = None) -> float:
    """Largest condition number of W (4.2) over the samples (N, m, m); raise where it is singular.

    Raises InfeasibleMotionError naming the first time W is singular (or not finite): there the
    dependent coordinates cannot be solved for, e.g. a zero rope length or θ2 = ±90° for the crane.
    """
    finite = np.isfinite(w_blocks).all(axis=(1, 2))
    cond = np.full(len(w_blocks), np.inf)
    if finite.any():
        cond[finite] = np.linalg.cond(w_blocks[finite])
    return check_partition(t, cond, pose)


def check_partition(t: np.ndarray, condition: np.ndarray, pose: str | None = None) -> float:
    """Largest of the condition numbers of W (4.2) at the times ``t``; raise where W is singular.

    Raises InfeasibleMotionError naming the first time the condition number exceeds
    SINGULAR_W_CONDITION (or is not finite).
    """
    bad = np.flatnonzero(~(condition <= SINGULAR_W_CONDITION))
    if bad.size:
        i = bad[0]
        where = f"; pose {pose}" if pose else ""
        raise InfeasibleMotionError(
            f"singular partition block W of C = [U, W] (4.2) at t = {t[i]:.4g} s "
            f"(condition number {condition[i]:.3g}){where}",
            time=float(t[i]),
        )
    return float(condition.max())


@dataclass(frozen=True)
class ServoOptions:
    """Stepper settings: BDF order k (1 = backward Euler of the paper), Δt [s], Newton settings.

    ``tol`` bounds the last Newton update, component-wise relative to (1 + |z_i|) and weighted by
    1 for q, Δt for v and Δt² for u (the scaling of index-2 and index-3 variables).
    """

    order: int = 1
    dt: float = 0.01
    tol: float = 1e-10
    max_iter: int = 25

    def __post_init__(self) -> None:
        if self.order not in BDF_COEFFICIENTS:
            raise ValueError(
                f"BDF order must be one of {sorted(BDF_COEFFICIENTS)}, got {self.order}"
            )
        if not 1 <= self.max_iter <= MAX_NEWTON_ITERATIONS:
            raise ValueError(
                f"max_iter must be within [1, {MAX_NEWTON_ITERATIONS}], got {self.max_iter}"
            )


@dataclass(frozen=True)
class RopeSupport:
    """Where and how the rope hangs along a motion, each (3, N) in world axes.

    Attributes:
        suspension: the suspension point p_s (the hoist joint's origin).
        trolley_acceleration: p̈_t, the acceleration of the trolley body's centre of mass.
        travel: the unit direction the last carrier moves p_s in (a trolley's rail, or the
            tangent of the circle a slewing jib's head runs on).
        rope: e, the unit rope vector from the suspension point to the load.
    """

    suspension: np.ndarray
    trolley_acceleration: np.ndarray
    travel: np.ndarray
    rope: np.ndarray


class ServoEquations:
    """The governing equations (4.1)/(5.1) of one system: its compiled kernels with its π bound.

    Cheap to make: the kernels (:mod:`crane_sim.inverse.kernels`) are shared by every system of the
    same structure and built once per process. Residual parameters p = [a0, qh (n), vh (n),
    γ_d (3), γ̈_d (3), s (3), π]: the BDF derivative of y is a0·y + yh, s is the stabilising term of
    (5.2) and π the model's parameters (:mod:`crane_sim.model.structure`).
    """

    def __init__(self, system: ServoSystem) -> None:
        self.system = system
        self.kernels = model_kernels(system)
        self.parameters = parameter_values(system)
        self.n, self.n_u = self.kernels.n, self.kernels.n_u
        self.n_z, self.n_ref = self.kernels.n_z, self.kernels.n_ref

    @property
    def equation_names(self) -> tuple[str, ...]:
        """Name of each row of the residual r of (5.1), for failure messages."""
        names = self.system.coordinate_names
        rows = [f"kinematics (4.1a) {c}" for c in names]
        rows += [f"projected dynamics (4.1b) {names[i]}" for i in self.system.independent]
        rows += [f"acceleration constraint b (4.1c) {a}" for a in OUTPUT_AXES]
        rows += [f"servo constraint c (4.1d) {a}" for a in OUTPUT_AXES]
        return tuple(rows)

    def residual(self, z: np.ndarray, step_params: np.ndarray) -> np.ndarray:
        """r(z; p) of (5.1) for the step parameters [a0, qh, vh, ref] (π appended here)."""
        return self.kernels.residual(z, np.concatenate([step_params, self.parameters]))

    def evaluate_along(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """The diagnostics at every sample of a motion (arrays (n, N) in Pinocchio order).

        Returns W (N, 3, 3) of (4.2) and its condition numbers W_condition (N,), CMinvBT
        (N, 3, n_u) and its singular values (N, 3) (section 3), acceleration v̇ = M⁻¹F (n, N),
        output Φ (3, N) and output_acceleration Φ̈ = C v̇ + Ċ v (3, N).
        """
        w_block, cmb, accel, output, output_acc = self.kernels.evaluate(
            "servo_along", [q.T, v.T, u.T, self.parameters]
        )
        return self._pose_diagnostics(w_block, cmb) | {
            "acceleration": accel[:, :, 0].T,
            "output": output[:, :, 0].T,
            "output_acceleration": output_acc[:, :, 0].T,
        }

    def motion_report(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, output_force: np.ndarray | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray], RopeSupport]:
        """τ of :meth:`inverse_dynamics`, the diagnostics of :meth:`evaluate_along` (without its
        acceleration key) and the :meth:`rope_support` of a motion whose acceleration ``a`` is
        known (the closed form's), from one compiled pass over the samples (arrays (n, N))."""
        force = np.zeros(3) if output_force is None else np.asarray(output_force).T
        tau, w_block, cmb, output, output_acc, *support = self.kernels.evaluate(
            "motion_report", [q.T, v.T, a.T, force, self.parameters]
        )
        along = self._pose_diagnostics(w_block, cmb) | {
            "output": output[:, :, 0].T,
            "output_acceleration": output_acc[:, :, 0].T,
        }
        return tau[:, :, 0].T, along, RopeSupport(*(x[:, :, 0].T for x in support))

    def _pose_diagnostics(self, w_block: np.ndarray, cmb: np.ndarray) -> dict[str, np.ndarray]:
        """W, its condition numbers, C M⁻¹ Bᵀ and its singular values (see evaluate_along)."""
        w_values = self.kernels.singular_values(w_block)
        with np.errstate(divide="ignore", invalid="ignore"):
            condition = w_values[:, 0] / w_values[:, -1]
        return {
            "W": w_block,
            "W_condition": np.where(np.isfinite(w_block).all(axis=(1, 2)), condition, np.inf),
            "CMinvBT": cmb,
            "singular_values": self.kernels.singular_values(cmb),
        }

    def inverse_dynamics(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, output_force: np.ndarray | None = None
    ) -> np.ndarray:
        """The generalized force Bᵀu each sample needs: M a + h + d ⊙ v − Cᵀ F (2.8), (n, N).

        q, v, a are (n, N); ``output_force`` F on the output point is (3, N), or None for none.
        """
        force = np.zeros(3) if output_force is None else np.asarray(output_force).T
        (tau,) = self.kernels.evaluate("inverse_dynamics", [q.T, v.T, a.T, force, self.parameters])
        return tau[:, :, 0].T

    def output_motion(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Φ(q), Φ̇ = C v and Φ̈ = C a + Ċ v at every sample (arrays (n, N) in; (3, N) each out)."""
        position, velocity, acceleration = self.kernels.evaluate(
            "output_motion", [q.T, v.T, a.T, self.parameters]
        )
        return position[:, :, 0].T, velocity[:, :, 0].T, acceleration[:, :, 0].T

    def rope_support(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> RopeSupport:
        """p_s, p̈_t, the travel and e at every sample of a motion (q, v, a (n, N) in Pinocchio
        order), compiled: what the reactions (2.10) and the figures need."""
        rows = self.kernels.evaluate("rope_support", [q.T, v.T, a.T, self.parameters])
        return RopeSupport(*(x[:, :, 0].T for x in rows))

    def rope_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """K(q) = [Φ(q); e(q)] (6, N) and J = ∂K/∂q (N, 6, n) at the poses q (n, N), compiled:
        the output and the rope direction e = ∂Φ/∂q_hoist (:class:`RopeKinematics`' map)."""
        pose, jac = self.kernels.evaluate("flat_pose", [q.T, self.parameters])
        return pose[:, :, 0].T, jac

    def rope_bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J̇(q, v) v (6, N): K̈ at zero q̈, at the states q, v (n, N), compiled."""
        (bias,) = self.kernels.evaluate("flat_bias", [q.T, v.T, self.parameters])
        return bias[:, :, 0].T

    def flat_solve(
        self, target: np.ndarray, guess: np.ndarray, max_iter: int
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Newton to K(q) = [Φ(q); e(q)] = ``target`` (6, N) from ``guess`` (n, N), compiled:
        (q, converged), or None where it cannot be (see :meth:`ModelKernels.flat_solve`)."""
        return self.kernels.flat_solve(target, guess, max_iter, self.parameters)

    @cached_property
    def stepper(self) -> Stepper:
        """The compiled stepper (or the casadi-VM fallback when no C compiler exists), π bound."""
        return self.kernels.stepper(self.parameters)

    def rest_state(self, gamma0: np.ndarray, tol: float = 1e-12) -> np.ndarray:
        """z0 = [q0, 0, u0]: the system at rest holding its output at γ0 (rope vertical for the crane)."""
        system = self.system
        q_guess = system.rest_guess(gamma0, self.flat_solve)
        # u from the static forces at the guess (least squares on Bᵀu = g(q)): Newton from u = 0
        # starts where the rope holds nothing, and there the swing rows' Jacobian is singular
        weight = self.inverse_dynamics(q_guess[:, None], *np.zeros((2, self.n, 1)))[:, 0]
        u_guess = np.linalg.lstsq(system.actuation.T, weight, rcond=None)[0]
        guess = np.concatenate([q_guess, u_guess])
        solution, residual = self.kernels.rest(guess, gamma0, self.parameters, tol)
        q0, u0 = solution[: self.n], solution[self.n :]
        where = f"at rest holding {list(map(float, gamma0))}"
        if np.all(np.isfinite(solution)):  # a singular W is the reason to name, if it is one
            along = self.evaluate_along(q0[:, None], np.zeros((self.n, 1)), u0[:, None])
            check_partition(np.zeros(1), along["W_condition"], where)
        if not np.all(np.isfinite(solution)) or not residual <= 1e-8:
            raise InfeasibleMotionError(
                f"no rest state holds the output at {list(map(float, gamma0))}: static residual "
                f"{residual:.3g}",
                time=0.0,
            )
        return np.concatenate([q0, np.zeros(self.n), u0])


@dataclass
class ServoResult:
    """Solution of the servo-constraint DAE on a time grid (Pinocchio coordinate order).

    Attributes:
        t: times [s], shape (N + 1,), t[0] = t0.
        q, v: coordinates and velocities, shape (n, N + 1).
        u: control inputs (feedforward), shape (n_u, N + 1); u[:, 0] is the rest control.
        iterations: Newton iterations per step, shape (N,).
        residual_norm: max |r| per step, evaluated before the last Newton update, shape (N,).
        wall_time: seconds spent in the stepper.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    iterations: np.ndarray
    residual_norm: np.ndarray
    wall_time: float
    backend: str = field(default="native")


class ServoSolver:
    """Inverse dynamics of a :class:`ServoSystem` along a prescribed output path, by BDF-k (5.1)."""

    def __init__(
        self,
        system: ServoSystem,
        options: ServoOptions | None = None,
        equations: ServoEquations | None = None,
    ) -> None:
        self.system = system
        self.options = options or ServoOptions()
        self.equations = equations or ServoEquations(system)

    @cached_property
    def newton_weights(self) -> np.ndarray:
        """Weights of the Newton update in the convergence test: 1 (q), Δt (v), Δt² (u)."""
        eq, dt = self.equations, self.options.dt
        return np.concatenate([np.ones(eq.n), np.full(eq.n, dt), np.full(eq.n_u, dt**2)])

    def solve(self, t: np.ndarray, gamma: np.ndarray, ddgamma: np.ndarray) -> ServoResult:
        """Advance (5.1) over the grid ``t`` (uniform, step options.dt) for γ_d, γ̈_d of shape (3, N+1).

        The motion starts from the consistent rest state under γ_d(t0); the BDF history before t0
        is that rest state (exact for a rest-to-rest path starting at rest).
        """
        opts, eq = self.options, self.equations
        steps = np.diff(t)
        if t.size < 2 or not np.allclose(steps, opts.dt, rtol=1e-9, atol=0.0):
            raise ValueError(
                f"the time grid must be uniform with step options.dt = {opts.dt} s; got steps "
                f"between {steps.min() if steps.size else 'none'} and "
                f"{steps.max() if steps.size else 'none'} s"
            )
        n_steps = t.size - 1
        z = np.empty((n_steps + 1, eq.n_z))
        z[0] = eq.rest_state(gamma[:, 0])
        ref = np.zeros((n_steps, eq.n_ref))
        ref[:, 0:3] = gamma[:, 1:].T
        ref[:, 3:6] = ddgamma[:, 1:].T
        q_hist = np.tile(z[0, : eq.n], (opts.order, 1))
        v_hist = np.tile(z[0, eq.n : 2 * eq.n], (opts.order, 1))
        stepper = eq.stepper
        start = time.perf_counter()
        outcome = stepper.run(
            BDF_COEFFICIENTS[opts.order], opts.dt, ref, self.newton_weights, opts.tol,
            opts.max_iter, None, z, q_hist, v_hist,
        )  # fmt: skip
        wall = time.perf_counter() - start
        if outcome.failed_step >= 0:
            self.raise_step_failure(t, z, ref, q_hist, v_hist, outcome)
        n = eq.n
        return ServoResult(
            t=t,
            q=z[:, :n].T.copy(),
            v=z[:, n : 2 * n].T.copy(),
            u=z[:, 2 * n :].T.copy(),
            iterations=outcome.iterations,
            residual_norm=outcome.residual_norm,
            wall_time=wall,
            backend=stepper.backend,
        )

    def raise_step_failure(
        self,
        t: np.ndarray,
        z: np.ndarray,
        ref: np.ndarray,
        q_hist: np.ndarray,
        v_hist: np.ndarray,
        outcome: StepOutcome,
    ) -> None:
        """Raise SolverError (or InfeasibleMotionError for a singular W) for the failed step."""
        eq, opts = self.equations, self.options
        step = outcome.failed_step
        time_fail = float(t[step + 1])
        iterate = z[step + 1]
        alpha = BDF_COEFFICIENTS[opts.order]
        params = np.concatenate(
            [
                [alpha[0] / opts.dt],
                alpha[1:] @ q_hist / opts.dt,
                alpha[1:] @ v_hist / opts.dt,
                ref[step],
            ]
        )
        residual = eq.residual(iterate, params)
        n = eq.n
        names = self.system.coordinate_names
        pose = ", ".join(f"{names[i]} = {iterate[i]:.4g}" for i in range(eq.n))
        model = self.system.model
        q_fail = iterate[:n]
        plausible = np.all(np.isfinite(iterate)) and np.all(
            (q_fail >= model.lowerPositionLimit) & (q_fail <= model.upperPositionLimit)
        )
        if plausible:  # a diverged iterate says nothing about W at the true solution
            along = eq.evaluate_along(
                q_fail[:, None], iterate[n : 2 * n, None], iterate[2 * n :, None]
            )
            check_partition(np.array([time_fail]), along["W_condition"], pose)
        finite = np.where(np.isfinite(residual), np.abs(residual), np.inf)
        worst = np.argsort(-finite)[:3]
        failing = "; ".join(f"{eq.equation_names[i]}: {residual[i]:.3g}" for i in worst)
        reason = {
            1: f"no convergence in {opts.max_iter} iterations",
            2: "singular Jacobian",
            3: "non-finite residual",
        }[int(outcome.status)]
        raise SolverError(
            f"Newton failed at t = {time_fail:.4g} s ({reason}); residual norm "
            f"{np.max(finite):.3g}; largest residuals: {failing}; pose {pose}",
            time=time_fail,
        )
