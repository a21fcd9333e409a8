"""Hybrid control (section 5, eq. 5.2): feedforward inverse model + feedback of measured load errors.

The controller advances its own inverse model — the DAE (4.1) with (4.1c) replaced by

    b_stab = C M⁻¹ F − ξ + α ċ + β c + γ ∫c dt = 0                                   (5.2)

— one step (5.1) per control period, in step with the plant; c, ċ and ∫c are the *measured* errors
of the plant's load (actual − reference). Its u_{n+1} is held on the plant over [t_n, t_{n+1}].
``simulate_reference`` runs that loop (or, in open-loop mode, replays the feedforward) on a
:class:`Plant` in Python; :mod:`crane_sim.control.compiled_loop` runs the same loop compiled.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from crane_sim.control.plant import Plant
from crane_sim.control.start import start_offset
from crane_sim.errors import CraneSimError, InfeasibleMotionError, SolverError
from crane_sim.inverse.servo import BDF_COEFFICIENTS, ServoSolver
from crane_sim.inverse.stepper import PreparedStep, StepOutcome

DIVERGENCE_LIMIT_M = 2.0
"""A load error larger than this [m] means the loop has diverged."""
CONTROL_DIVERGENCE_FACTOR = 1000.0
"""An input beyond this many times the feedforward's peak of that input means the loop diverged
(each peak floored at 1 % of the largest, for inputs the feedforward hardly uses). Large enough
for the brief torque peaks of a high-gain loop that recovers (about 200x at β = 50)."""


@dataclass(frozen=True)
class Gains:
    """Feedback gains of (5.2): α [1/s], β [1/s²], γ [1/s³].

    The paper's critically damped choice (section 6.3, after Ostermayer) is α² = 8β, 32γ = αβ.
    """

    alpha: float
    beta: float
    gamma: float

    @classmethod
    def critically_damped(cls, beta: float) -> Gains:
        """α = sqrt(8 β), γ = α β / 32."""
        alpha = float(np.sqrt(8 * beta))
        return cls(alpha, beta, alpha * beta / 32)


class HybridController:
    """The inverse model of (5.2) advanced one step per call (Pinocchio coordinate order).

    :attr:`buffers` hold its state: z (current and next [q, v, u]), z_before, the BDF history
    q_hist, v_hist and the step's ref = [γ_d, γ̈_d, s]; :attr:`integral` is ∫c dt.

    Args:
        solver: the servo solver of the *control model* (its BDF order, Δt and Newton settings).
        t: the control grid t_0..t_N; reference: γ_d and derivatives on it, shape (5, 3, N + 1).
        gains: α, β, γ of (5.2).
    """

    def __init__(
        self, solver: ServoSolver, t: np.ndarray, reference: np.ndarray, gains: Gains
    ) -> None:
        eq = solver.equations
        opts = solver.options
        self.solver, self.t, self.reference, self.gains = solver, t, reference, gains
        z0 = eq.rest_state(reference[0][:, 0])
        self.buffers = {
            "z": np.tile(z0, (2, 1)),
            "z_before": z0.copy(),
            "q_hist": np.tile(z0[: eq.n], (opts.order, 1)),
            "v_hist": np.tile(z0[eq.n : 2 * eq.n], (opts.order, 1)),
            "ref": np.zeros((1, eq.n_ref)),
        }
        self._step = PreparedStep(
            eq.stepper, BDF_COEFFICIENTS[opts.order], opts.dt, solver.newton_weights, opts.tol,
            opts.max_iter, self.buffers,
        )  # fmt: skip
        self._started = False
        self._n = eq.n
        self.integral = np.zeros(3)

    def step(self, n: int, error: np.ndarray, error_rate: np.ndarray) -> np.ndarray:
        """u_{n+1}, to hold on [t_n, t_{n+1}], from the errors c, ċ measured at t_n."""
        b, g = self.buffers, self.gains
        self.integral += error * self.solver.options.dt
        ref = b["ref"][0]
        ref[0:3] = self.reference[0][:, n + 1]
        ref[3:6] = self.reference[2][:, n + 1]
        ref[6:9] = g.alpha * error_rate + g.beta * error + g.gamma * self.integral
        outcome = self._step(self._started)
        z = b["z"]
        if outcome.failed_step >= 0:
            self.raise_failure(n, outcome)
        b["z_before"][:] = z[0]
        z[0] = z[1]
        self._started = True
        return z[1, 2 * self._n :].copy()

    def raise_failure(self, n: int, outcome: StepOutcome) -> None:
        """Raise the SolverError (or InfeasibleMotionError) of a failed step from t_n, as
        :meth:`ServoSolver.raise_step_failure` words it, from the state in :attr:`buffers`."""
        b = self.buffers
        self.solver.raise_step_failure(
            self.t[n : n + 2], b["z"], b["ref"], b["q_hist"], b["v_hist"], outcome
        )


@dataclass
class ClosedLoopResult:
    """A plant run under feedforward (+ feedback) control, Pinocchio coordinate order.

    Attributes:
        t: sample times (N,); q, v: plant state (n, N); acceleration: plant v̇ (n, N).
        u: input held on [t_i, t_{i+1}] (n_u, N) (last column: the final input); u_ff: the same
            samples of the feedforward alone.
        load, load_velocity: measured load position and velocity (3, N); error: load − reference.
        step_times: wall time of each controller step [s] (N − 1,) (empty in open loop).
        wall_time: seconds for the whole loop.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    acceleration: np.ndarray
    u: np.ndarray
    u_ff: np.ndarray
    load: np.ndarray
    load_velocity: np.ndarray
    error: np.ndarray
    step_times: np.ndarray
    wall_time: float
    failure: str | None = field(default=None)

    def truncated(self, count: int, failure: str) -> ClosedLoopResult:
        """The first ``count`` samples, marked with the failure that stopped the run."""
        cut = slice(0, count)
        return ClosedLoopResult(
            t=self.t[cut], q=self.q[:, cut], v=self.v[:, cut],
            acceleration=self.acceleration[:, cut], u=self.u[:, cut], u_ff=self.u_ff[:, cut],
            load=self.load[:, cut], load_velocity=self.load_velocity[:, cut],
            error=self.error[:, cut], step_times=self.step_times[: max(count - 1, 0)],
            wall_time=self.wall_time, failure=failure,
        )  # fmt: skip


class ClosedLoopError(CraneSimError):
    """The loop stopped (diverged, non-finite control, joint limit, Newton).

    Attributes:
        time: when it stopped [s].
        partial: the samples up to then; the last one has its state and error but no input (NaN).
    """

    def __init__(self, message: str, time: float, partial: ClosedLoopResult) -> None:
        super().__init__(message)
        self.time = time
        self.partial = partial


def sample_stop_reason(
    plant: Plant, t: float, q: np.ndarray, error: np.ndarray, closed_loop: bool
) -> str | None:
    """Why the run must stop at this sample, or None (divergence is checked in closed loop only)."""
    names = plant.system.coordinate_names
    if not np.all(np.isfinite(q)):
        return f"non-finite plant state at t = {t:.4g} s"
    lower, upper = plant.system.model.lowerPositionLimit, plant.system.model.upperPositionLimit
    outside = np.flatnonzero((q < lower) | (q > upper))
    if outside.size:
        i = outside[0]
        return (
            f"plant state left its joint limits at t = {t:.4g} s: {names[i]} = {q[i]:.4g} "
            f"outside [{lower[i]:.4g}, {upper[i]:.4g}]"
        )
    size = float(np.linalg.norm(error))
    if closed_loop and size > DIVERGENCE_LIMIT_M:
        return (
            f"loop diverged at t = {t:.4g} s: load error |e| = {size:.3g} m exceeds "
            f"{DIVERGENCE_LIMIT_M} m (gains too large or too small for this Δt?)"
        )
    return None


def input_limits(feedforward: np.ndarray) -> np.ndarray:
    """|u_k| beyond which the loop counts as diverged: CONTROL_DIVERGENCE_FACTOR × feedforward peak."""
    peaks = np.abs(feedforward).max(axis=1)
    return CONTROL_DIVERGENCE_FACTOR * np.maximum(peaks, 0.01 * peaks.max())


def input_stop_reason(
    plant: Plant, t: float, u: np.ndarray, limits: np.ndarray, offset: float = 0.0
) -> str | None:
    """Why the input ``u`` must not be applied at time ``t`` (non-finite, diverged), or None.

    ``offset``: |c_h| [m] when ``t`` is within the start impulse of a load that started off its
    path across gravity (:func:`crane_sim.control.start.start_offset`): an input beyond the
    guard there is that impulse, not a divergence, and is named so.
    """
    names = plant.system.input_names
    if not np.all(np.isfinite(u)):
        bad = [name for name, value in zip(names, u, strict=True) if not np.isfinite(value)]
        return f"non-finite control at t = {t:.4g} s: {', '.join(bad)}"
    if np.any(np.abs(u) > limits):
        k = int(np.argmax(np.abs(u) / limits))
        head = "start impulse too large" if offset else "control diverged"
        reason = (
            f"{head} at t = {t:.4g} s: {names[k]} = {u[k]:.4g} exceeds "
            f"{CONTROL_DIVERGENCE_FACTOR:g}x the feedforward's peak "
            f"({limits[k] / CONTROL_DIVERGENCE_FACTOR:.4g})"
        )
        if offset:
            reason += (
                f": the load started {offset * 1e3:.3g} mm off its path across gravity, at rest, "
                "which (5.2) answers with an impulse ∝ β|c|/Δt² (crane_sim.control.start)"
            )
        return reason
    return None


def empty_result(t: np.ndarray, n: int, n_u: int, closed_loop: bool) -> ClosedLoopResult:
    """A result of ``t.size`` samples to fill (n coordinates, n_u inputs)."""
    count = t.size
    return ClosedLoopResult(
        t=t, q=np.zeros((n, count)), v=np.zeros((n, count)), acceleration=np.zeros((n, count)),
        u=np.zeros((n_u, count)), u_ff=np.zeros((n_u, count)), load=np.zeros((3, count)),
        load_velocity=np.zeros((3, count)), error=np.zeros((3, count)),
        step_times=np.zeros(max(count - 1, 0) if closed_loop else 0), wall_time=0.0,
    )  # fmt: skip


def simulate_reference(
    plant: Plant,
    q0: np.ndarray,
    t: np.ndarray,
    reference: np.ndarray,
    feedforward: np.ndarray,
    controller: HybridController | None,
    samples: int | None = None,
    limits: np.ndarray | None = None,
) -> ClosedLoopResult:
    """Run the plant from rest at q0 over the grid ``t`` under ZOH control, in Python.

    The reference implementation (Pinocchio plant, one Python call per RK4 stage) of
    :func:`crane_sim.control.compiled_loop.simulate`, which runs the same loop compiled.
    ``feedforward`` is the inverse-dynamics u on the grid (n_u, N); u[:, i+1] is held on
    [t_i, t_{i+1}]. With a controller, its u (feedforward + feedback, 5.2) is applied instead.
    ``samples``: only the first ones of ``t`` (the start of the loop); ``limits``: the input
    guard's bounds (default :func:`input_limits` of ``feedforward``; inf lifts it). Raises
    ClosedLoopError with the partial result when the loop cannot go on.
    """
    count, n = t.size if samples is None else min(samples, t.size), q0.size
    dt = t[1] - t[0]
    result = empty_result(t[:count], n, feedforward.shape[0], controller is not None)
    q, v = q0.copy(), np.zeros(n)
    limits = input_limits(feedforward) if limits is None else limits
    order = None if controller is None else controller.solver.options.order
    start = time.perf_counter()
    for i in range(count):
        load, load_velocity = plant.output(q, v)
        error = load - reference[0][:, i]
        result.q[:, i], result.v[:, i] = q, v
        result.load[:, i], result.load_velocity[:, i], result.error[:, i] = (
            load,
            load_velocity,
            error,
        )
        last = i == count - 1
        u_ff = feedforward[:, i if last else i + 1]
        reason = sample_stop_reason(plant, float(t[i]), q, error, controller is not None)
        u = u_ff
        if reason is None and controller is not None and not last:
            tick = time.perf_counter()
            try:
                u = controller.step(i, error, load_velocity - reference[1][:, i])
            except (SolverError, InfeasibleMotionError) as exc:
                reason = f"controller: {exc}"
            result.step_times[i] = time.perf_counter() - tick
        elif reason is None and controller is not None:
            u = result.u[:, i - 1]
        if reason is None:
            offset = start_offset(plant, order, result.error[:, 0], i)
            reason = input_stop_reason(plant, float(t[i]), u, limits, offset)
        if reason is not None:
            result.wall_time = time.perf_counter() - start
            raise stopped_at(result, i, u_ff, reason)
        result.u[:, i], result.u_ff[:, i] = u, u_ff
        result.acceleration[:, i] = plant.acceleration(float(t[i]), q, v, u)
        if not last:
            q, v = plant.step(float(t[i]), q, v, u, dt)
    result.wall_time = time.perf_counter() - start
    return result


def stopped_at(result: ClosedLoopResult, i: int, u_ff: np.ndarray, reason: str) -> ClosedLoopError:
    """The error of a loop stopped at sample ``i``: it keeps its measured state and error, no input."""
    result.u_ff[:, i] = u_ff
    result.u[:, i] = np.nan
    result.acceleration[:, i] = np.nan
    return ClosedLoopError(reason, float(result.t[i]), result.truncated(i + 1, reason))
