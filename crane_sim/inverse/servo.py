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
the exact Jacobian of the casadi twin, generated as C and compiled once (see :mod:`crane_sim.inverse.codegen`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from crane_sim.errors import InfeasibleMotionError, SolverError
from crane_sim.inverse.codegen import NativeStepper, PythonStepper, StepOutcome, make_stepper
from crane_sim.model.symbolic import symbolic_dynamics
from crane_sim.model.system import ServoSystem

BDF_COEFFICIENTS: dict[int, tuple[float, ...]] = {
    1: (1.0, -1.0),
    2: (3 / 2, -2.0, 1 / 2),
    3: (11 / 6, -3.0, 3 / 2, -1 / 3),
    4: (25 / 12, -4.0, 3.0, -4 / 3, 1 / 4),
    5: (137 / 60, -5.0, 5.0, -10 / 3, 5 / 4, -1 / 5),
}
"""Fixed-step BDF-k coefficients α_j: Σ_j α_j y_{n+1−j} = Δt y'_{n+1}."""

OUTPUT_AXES = ("x", "y", "z")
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
    bad = np.flatnonzero(~(cond <= SINGULAR_W_CONDITION))
    if bad.size:
        i = bad[0]
        where = f"; pose {pose}" if pose else ""
        raise InfeasibleMotionError(
            f"singular partition block W of C = [U, W] (4.2) at t = {t[i]:.4g} s "
            f"(condition number {cond[i]:.3g}){where}",
            time=float(t[i]),
        )
    return float(cond.max())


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


class ServoEquations:
    """The symbolic governing equations (4.1)/(5.1) of one system, and functions derived from them.

    Residual parameters p = [a0, qh (n), vh (n), γ_d (3), γ̈_d (3), s (3)]: the BDF derivative of
    y is a0·y + yh, and s is the stabilising term of (5.2).
    """

    def __init__(self, system: ServoSystem) -> None:
        self.system = system
        twin = symbolic_dynamics(system)
        n, n_u = system.nv, len(system.input_names)
        ind, dep = list(system.independent), list(system.dependent)
        q, v = twin.q, twin.v
        u = ca.SX.sym("u", n_u)
        a0 = ca.SX.sym("a0")
        q_hist, v_hist = ca.SX.sym("qh", n), ca.SX.sym("vh", n)
        gamma, ddgamma, stab = ca.SX.sym("gamma", 3), ca.SX.sym("ddgamma", 3), ca.SX.sym("stab", 3)
        actuation = ca.DM(system.actuation)
        force = actuation.T @ u - twin.bias_forces - ca.DM(system.damping) * v
        jac = twin.output_jacobian
        w_block, u_block = jac[:, dep], jac[:, ind]
        complement = ca.SX.zeros(n, len(ind))
        complement[ind, :] = ca.SX.eye(len(ind))
        complement[dep, :] = -ca.solve(w_block, u_block)
        accel_free = ca.solve(twin.mass_matrix, force)
        dv = a0 * v + v_hist
        residual = ca.vertcat(
            a0 * q + q_hist - v,
            complement.T @ (twin.mass_matrix @ dv - force),
            jac @ accel_free - (ddgamma - twin.output_bias_acceleration) + stab,
            twin.output_position - gamma,
        )
        z = ca.vertcat(q, v, u)
        params = ca.vertcat(a0, q_hist, v_hist, gamma, ddgamma, stab)
        self.n, self.n_u = n, n_u
        self.n_z = 2 * n + n_u
        self.n_ref = 9
        self.residual_jacobian = ca.Function(
            "servo_residual", [z, params], [residual, ca.densify(ca.jacobian(residual, z))]
        )
        self.residual = ca.Function("residual", [z, params], [residual])
        self.diagnostics = ca.Function(
            "diagnostics",
            [q, v, u],
            [
                w_block,
                jac @ ca.solve(twin.mass_matrix, actuation.T),
                accel_free,
                twin.output_position,
                jac @ accel_free + twin.output_bias_acceleration,
            ],
            ["q", "v", "u"],
            ["W", "CMinvBT", "acceleration", "output", "output_acceleration"],
        )
        """(q, v, u) -> W of (4.2), C M⁻¹ Bᵀ (section 3), v̇ = M⁻¹F, Φ(q), Φ̈ = C v̇ + Ċ v."""
        # static equilibrium at rest with the output at γ: (4.1b)-(4.1d) with v = v' = 0
        rest = ca.vertcat(complement.T @ (-force), jac @ accel_free, twin.output_position - gamma)
        rest = ca.substitute(rest, v, ca.SX.zeros(n))
        self.rest_equations = ca.Function("rest", [ca.vertcat(q, u), gamma], [rest])
        names = [f"kinematics (4.1a) {c}" for c in system.coordinate_names]
        names += [f"projected dynamics (4.1b) {system.coordinate_names[i]}" for i in ind]
        names += [f"acceleration constraint b (4.1c) {a}" for a in OUTPUT_AXES]
        names += [f"servo constraint c (4.1d) {a}" for a in OUTPUT_AXES]
        self.equation_names = tuple(names)

    def evaluate_along(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """The diagnostics at every sample of a motion (arrays (n, N) in Pinocchio order).

        Returns W (N, 3, 3), CMinvBT (N, 3, n_u), its singular values (N, 3), acceleration (n, N),
        output (3, N) and output_acceleration (3, N).
        """
        count = q.shape[1]
        out = self.diagnostics.map(count)(q=q, v=v, u=u)
        n_u = self.n_u
        w_block = np.array(out["W"]).reshape(3, count, 3).transpose(1, 0, 2)
        cmb = np.array(out["CMinvBT"]).reshape(3, count, n_u).transpose(1, 0, 2)
        return {
            "W": w_block,
            "CMinvBT": cmb,
            "singular_values": np.linalg.svd(cmb, compute_uv=False),
            "acceleration": np.array(out["acceleration"]),
            "output": np.array(out["output"]),
            "output_acceleration": np.array(out["output_acceleration"]),
        }

    @cached_property
    def stepper(self) -> NativeStepper | PythonStepper:
        """The compiled stepper (or the casadi-VM fallback when no C compiler exists)."""
        return make_stepper(self.residual_jacobian, self.n, self.n_z, self.n_ref)

    def rest_state(self, gamma0: np.ndarray, tol: float = 1e-12) -> np.ndarray:
        """z0 = [q0, 0, u0]: the system at rest holding its output at γ0 (rope vertical for the crane)."""
        system = self.system
        guess_q = system.rest_guess(gamma0)
        unknown = ca.SX.sym("qu", self.n + self.n_u)
        gamma = ca.DM(gamma0)
        equations = ca.Function("rest_at", [unknown], [self.rest_equations(unknown, gamma)])
        solver = ca.rootfinder(
            "rest", "newton", equations, {"abstol": tol, "max_iter": 50, "error_on_fail": False}
        )
        solution = np.array(solver(np.concatenate([guess_q, np.zeros(self.n_u)]))).ravel()
        residual = np.abs(np.array(self.rest_equations(solution, gamma)).ravel()).max()
        if not np.all(np.isfinite(solution)) or residual > 1e-8:
            raise InfeasibleMotionError(
                f"no rest state holds the output at {list(map(float, gamma0))}: static residual "
                f"{residual:.3g}",
                time=0.0,
            )
        q0 = solution[: self.n]
        w_block = np.array(self.diagnostics(q0, np.zeros(self.n), solution[self.n :])[0])
        partition_condition(
            np.zeros(1), w_block[None], f"at rest holding {list(map(float, gamma0))}"
        )
        return np.concatenate([q0, np.zeros(self.n), solution[self.n :]])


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
        residual = np.array(eq.residual(iterate, params)).ravel()
        n = eq.n
        names = self.system.coordinate_names
        pose = ", ".join(f"{names[i]} = {iterate[i]:.4g}" for i in range(eq.n))
        model = self.system.model
        q_fail = iterate[:n]
        plausible = np.all(np.isfinite(iterate)) and np.all(
            (q_fail >= model.lowerPositionLimit) & (q_fail <= model.upperPositionLimit)
        )
        if plausible:  # a diverged iterate says nothing about W at the true solution
            w_block = np.array(eq.diagnostics(q_fail, iterate[n : 2 * n], iterate[2 * n :])[0])
            partition_condition(np.array([time_fail]), w_block[None], pose)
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
