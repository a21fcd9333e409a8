"""Run a scenario: plan the load path, solve the inverse dynamics, assemble :class:`Results`.

``run(scenario)`` is the Python entry point behind ``crane-sim run`` (DESIGN.md contract).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from crane_sim.checks import show
from crane_sim.control.compiled_loop import simulate
from crane_sim.control.hybrid import (
    ClosedLoopError,
    ClosedLoopResult,
    Gains,
    HybridController,
    input_limits,
    simulate_reference,
)
from crane_sim.control.plant import Plant
from crane_sim.control.start import (
    HORIZONTAL_OFFSET_TOL_M,
    StartTransient,
    across_gravity,
    start_steps,
)
from crane_sim.errors import CraneSimError, InfeasibleMotionError, ScenarioError, SolverError
from crane_sim.inverse.feasibility import check_motion, check_tension
from crane_sim.inverse.flatness import FlatnessSolver, rope_tension
from crane_sim.inverse.reactions import constraint_reactions
from crane_sim.inverse.servo import (
    RopeSupport,
    ServoEquations,
    ServoOptions,
    ServoSolver,
    check_partition,
)
from crane_sim.io.results import ERROR_COLUMNS, LOAD_COLUMNS, Results
from crane_sim.io.scenario import PlantSpec, Scenario
from crane_sim.model.crane import CraneModel
from crane_sim.plan.limits import LimitReport, check_limits, resolve_limits, swing_angle
from crane_sim.plan.splines import TablePath

if TYPE_CHECKING:
    from crane_sim.plan.result import PlanResult


class StoppedRunError(ClosedLoopError):
    """A closed-loop run that had to stop: the loop's :class:`ClosedLoopError` and its Results.

    Attributes:
        results: the samples up to the stop as :class:`Results` (the last one has no input).
    """

    def __init__(self, cause: ClosedLoopError, results: Results) -> None:
        super().__init__(str(cause), cause.time, cause.partial)
        self.results = results


SINGULAR_VALUE_RANK_TOL = 1e-9
"""A singular value of C M⁻¹ Bᵀ counts towards its rank above this fraction of the largest."""


@dataclass
class InverseSolution:
    """Feedforward motion and control for a scenario's load path (crane coordinate order).

    Attributes:
        t: times [s] (N,); reference: γ_d and derivatives (5, 3, N).
        q, dq, ddq: coordinates, velocities, accelerations (5, N); u: inputs (3, N).
        crane: the control model the motion is computed for.
        load: load position Φ(q) (3, N); reactions: λ̄ of (2.10) (3, N), the last row is the tension.
        support: the rope's suspension point, trolley acceleration, travel and direction.
        singular_values: of C M⁻¹ Bᵀ per sample (N, 3).
        stats: solver statistics for summary.json.
    """

    t: np.ndarray
    reference: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    load: np.ndarray
    reactions: np.ndarray
    support: RopeSupport
    singular_values: np.ndarray
    stats: dict[str, Any]
    crane: CraneModel


def reference_path(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The time grid and γ_d with its derivatives (5, 3, N) of the scenario's load path."""
    return scenario.trajectory.sampled(scenario.solver.dt)


def _path_summary(scenario: Scenario) -> dict[str, Any]:
    """The path's waypoints and, for a table, how far its C⁴ fit is from the table."""
    path = scenario.trajectory.path()
    out: dict[str, Any] = {"kind": path.kind, "waypoints": path.waypoints.tolist()}
    if isinstance(path, TablePath):
        out["fit_max_residual_m"] = path.max_residual
        out["fit_rms_residual_m"] = path.rms_residual
    return out


def limit_report(
    scenario: Scenario, crane: CraneModel, t: np.ndarray, dq: np.ndarray, u: np.ndarray,
    swing: np.ndarray, tension: np.ndarray,
) -> LimitReport:  # fmt: skip
    """Use of every limit (scenario's [limits], URDF defaults) along a motion (q̇ in paper order)."""
    limits = resolve_limits(scenario.limits, crane.system)
    return check_limits(limits, t, u, crane.to_pin(dq), swing, tension)


def preflight(
    scenario: Scenario,
    crane: CraneModel | None = None,
    path: tuple[np.ndarray, np.ndarray] | None = None,
) -> None:
    """Can the crane follow the path at all? The closed form answers exactly, at every sample.

    ``path`` is the scenario's (t, reference) when the caller has it already. ``crane-sim
    validate`` asks it; a DAE run checks the same up front where no pose is needed and asks the
    closed form only when its solve or the check of its motion fails, so that the message names
    what the closed form finds (a DAE only says where its Newton stopped), and a run that
    succeeds does not pay for it.
    Raises InfeasibleMotionError naming the first time of a slack rope, a load above the girder
    or a coordinate outside its joint limits, or a plant starting outside its joint limits.
    """
    crane = crane or CraneModel.from_parameters(scenario.crane)
    resolve_limits(scenario.limits, crane.system)  # the limits name the crane's inputs and joints
    t, reference = path if path is not None else reference_path(scenario)
    check_plant_start(scenario, reference)  # first, as a DAE run checks it
    FlatnessSolver(crane).motion(t, reference)


def check_plant_start(scenario: Scenario, reference: np.ndarray) -> None:
    """Raise InfeasibleMotionError if the plant's rest state at γ_d(0) + plant.initial_offset
    is outside its joint limits (nothing to check without a [plant])."""
    if scenario.plant is None:
        return
    real = plant_crane(scenario)
    q0 = plant_start(scenario, real, reference)
    model = real.system.model
    outside = np.flatnonzero((q0 < model.lowerPositionLimit) | (q0 > model.upperPositionLimit))
    if outside.size:
        i = outside[0]
        raise InfeasibleMotionError(
            f"the plant starts outside its joint limits (plant.initial_offset = "
            f"{list(scenario.plant.initial_offset)}): {real.system.coordinate_names[i]} = "
            f"{q0[i]:.4g} outside [{model.lowerPositionLimit[i]:.4g}, "
            f"{model.upperPositionLimit[i]:.4g}]",
            time=0.0,
        )


def plant_start(scenario: Scenario, crane: CraneModel, reference: np.ndarray) -> np.ndarray:
    """The real crane at rest with its load at γ_d(0) + plant.initial_offset (Pinocchio order)."""
    spec = scenario.plant or PlantSpec()
    start_point = reference[0][:, 0] + np.asarray(spec.initial_offset)
    return ServoEquations(crane.system).rest_state(start_point)[: crane.system.nv]


def solve_inverse(scenario: Scenario, crane: CraneModel | None = None) -> InverseSolution:
    """Feedforward q, u along the scenario's path by its solver method ("flat" or "bdf1".."bdf5").

    A DAE run checks up front what needs no poses (a slack rope, the plant's start, the names in
    [limits]); where its solve or the check of its motion fails, the closed form, as in
    :func:`preflight`, names what it finds (the first time out of reach, ...).
    """
    crane = crane or CraneModel.from_parameters(scenario.crane)
    t, reference = reference_path(scenario)
    start = time.perf_counter()
    if scenario.solver.method == "flat":
        motion = _closed_form_motion(crane, t, reference)
        reactions = _checked_reactions(crane, t, motion)
    else:
        resolve_limits(scenario.limits, crane.system)  # the limits name its inputs and joints
        check_tension(t, rope_tension(crane.gravity_vector, crane.load_mass, reference))
        check_plant_start(scenario, reference)
        try:
            motion = _dae_motion(scenario, crane, t, reference)
            reactions = _checked_reactions(crane, t, motion)
        except (SolverError, InfeasibleMotionError) as failure:
            try:
                FlatnessSolver(crane).motion(t, reference)
            except InfeasibleMotionError as reason:  # what the closed form finds, at every sample
                raise reason from failure
            raise
    motion.stats.update(
        method=scenario.solver.method,
        dt=scenario.solver.dt,
        steps=int(t.size - 1),
        solve_wall_time_s=time.perf_counter() - start,
    )
    return InverseSolution(
        t=t, reference=reference, q=motion.q, dq=motion.dq, ddq=motion.ddq, u=motion.u,
        load=motion.along["output"], reactions=reactions, support=motion.support,
        singular_values=motion.along["singular_values"], stats=motion.stats, crane=crane,
    )  # fmt: skip


@dataclass
class _Motion:
    """A solver's motion (crane order), its diagnostics (evaluate_along's keys), rope support and
    statistics, before the checks of :func:`_checked_reactions`."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    along: dict[str, np.ndarray]
    support: RopeSupport
    stats: dict[str, Any]


def _closed_form_motion(crane: CraneModel, t: np.ndarray, reference: np.ndarray) -> _Motion:
    """The closed form's motion and u, its diagnostics from one compiled pass."""
    flat = FlatnessSolver(crane)
    poses, _ = flat.poses(t, reference)
    tau, along, support = ServoEquations(crane.system).motion_report(poses.q, poses.dq, poses.ddq)
    u, unactuated = flat.inputs(tau)
    stats = {"max_unactuated_residual": float(np.abs(unactuated).max())}
    q, dq, ddq = (crane.to_paper(x) for x in (poses.q, poses.dq, poses.ddq))
    return _Motion(q, dq, ddq, u, along, support, stats)


def _dae_motion(
    scenario: Scenario, crane: CraneModel, t: np.ndarray, reference: np.ndarray
) -> _Motion:
    """The BDF solution of (5.1) and its diagnostics, q̈ the dynamic M⁻¹(Bᵀu − h − d v)."""
    spec = scenario.solver
    options = ServoOptions(order=spec.bdf_order, dt=spec.dt, tol=spec.tol, max_iter=spec.max_iter)
    equations = ServoEquations(crane.system)
    result = ServoSolver(crane.system, options, equations).solve(t, reference[0], reference[2])
    along = equations.evaluate_along(result.q, result.v, result.u)
    support = equations.rope_support(result.q, result.v, along["acceleration"])
    stats = {
        "backend": result.backend,
        "newton_iterations_mean": float(result.iterations.mean()),
        "newton_iterations_max": int(result.iterations.max()),
        "stepper_wall_time_s": result.wall_time,
    }
    q, dq, ddq = (crane.to_paper(x) for x in (result.q, result.v, along["acceleration"]))
    return _Motion(q, dq, ddq, result.u, along, support, stats)


def _checked_reactions(crane: CraneModel, t: np.ndarray, motion: _Motion) -> np.ndarray:
    """λ̄ of (2.10) along the motion; raises where the motion is impossible (slack rope, out of
    reach) or W singular, and records W's largest condition number."""
    reactions = constraint_reactions(crane, motion.support, motion.along["output_acceleration"])
    check_motion(crane, t, motion.q, reactions[2])
    motion.stats["partition_condition_max"] = check_partition(t, motion.along["W_condition"])
    return reactions


def _finite_extreme(values: np.ndarray, extreme) -> float | None:
    """``extreme`` (np.min / np.max) of the finite values, None if there are none.

    NaN marks the stopped sample of a closed loop, which had no input applied.
    """
    finite = values[np.isfinite(values)]
    return float(extreme(finite)) if finite.size else None


def _input_figures(names: tuple[str, ...], u: np.ndarray) -> dict[str, float | None]:
    """Per input: peak |u|, and its range (M_w's range shows the load the winch holds), of the
    finite samples (None for an input without any)."""
    finite = np.isfinite(u)
    low = np.where(finite, u, np.inf).min(axis=1)
    high = np.where(finite, u, -np.inf).max(axis=1)
    out: dict[str, float | None] = {}
    for name, seen, lo, hi in zip(names, finite.any(axis=1), low, high, strict=True):
        out[f"peak_abs_{name}"] = float(max(hi, -lo)) if seen else None
        out[f"{name}_min"] = float(lo) if seen else None
        out[f"{name}_max"] = float(hi) if seen else None
    return out


def _summary(
    scenario: Scenario, sol: InverseSolution, wall: float, limits: LimitReport
) -> dict[str, Any]:
    violation = np.linalg.norm(sol.load - sol.reference[0], axis=0)
    sv = sol.singular_values
    rank = (sv > SINGULAR_VALUE_RANK_TOL * sv[:, :1]).sum(axis=1)
    return {
        "scenario": scenario.to_dict(),
        "crane": sol.crane.describe(),
        "path": _path_summary(scenario),
        "limits": limits.to_dict(),
        "solver": sol.stats,
        "wall_time_s": wall,
        "errors": {"max_constraint_violation_m": float(violation.max())},
        "inputs": _input_figures(sol.crane.input_names, sol.u),
        "tension": {"min_N": float(sol.reactions[2].min()), "max_N": float(sol.reactions[2].max())},
        "control_singularity": {
            "rank_min": int(rank.min()),
            "rank_max": int(rank.max()),
            "largest_singular_value_range": [float(sv[:, 0].min()), float(sv[:, 0].max())],
            "second_singular_value_max": float(sv[:, 1].max()),
        },
    }


def _columns(
    crane: CraneModel,
    t: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    u: np.ndarray,
    load_rows: np.ndarray,
) -> dict[str, np.ndarray]:
    """t, the coordinates and their rates by joint name, the inputs by name, load and tension."""
    names = crane.coordinate_names
    columns: dict[str, np.ndarray] = {"t": t}
    columns.update(zip(names, q, strict=True))
    columns.update(zip((f"d{n}" for n in names), dq, strict=True))
    columns.update(zip(crane.input_names, u, strict=True))
    columns.update(zip(LOAD_COLUMNS, load_rows, strict=True))
    return columns


def _open_loop_results(
    scenario: Scenario, sol: InverseSolution, crane: CraneModel, wall: float
) -> Results:
    swing = swing_angle(sol.support.rope)
    limits = limit_report(scenario, crane, sol.t, sol.dq, sol.u, swing, sol.reactions[2])
    load_rows = np.vstack([sol.load, sol.reference[0], sol.reactions[2:3]])
    columns = _columns(crane, sol.t, sol.q, sol.dq, sol.u, load_rows)
    extra = {
        "reference": sol.reference, "ddq": sol.ddq, "reactions": sol.reactions,
        "swing": swing, "suspension": sol.support.suspension,
    }  # fmt: skip
    return Results(columns=columns, summary=_summary(scenario, sol, wall, limits), extra=extra)


def plant_crane(scenario: Scenario) -> CraneModel:
    """The real crane of a scenario: the [crane] model with [plant]'s overrides on top."""
    plant = scenario.plant or PlantSpec()
    return CraneModel.from_parameters(scenario.crane, plant.overrides(), "plant")


def _plant_reactions(
    crane: CraneModel, loop: ClosedLoopResult, wind: np.ndarray
) -> tuple[np.ndarray, RopeSupport]:
    """λ̄ of (2.10) along the plant's motion under the wind, and the rope's support."""
    equations = ServoEquations(crane.system)
    load_acc = equations.output_motion(loop.q, loop.v, loop.acceleration)[2]
    support = equations.rope_support(loop.q, loop.v, loop.acceleration)
    return constraint_reactions(crane, support, load_acc, wind), support


def _closed_loop_results(
    scenario: Scenario, sol: InverseSolution, crane: CraneModel, loop: ClosedLoopResult, wall: float
) -> Results:
    plant = scenario.plant or PlantSpec()
    count = loop.t.size
    wind = plant.wind_force(loop.t)
    reactions, support = _plant_reactions(crane, loop, wind)
    load_rows = np.vstack([loop.load, sol.reference[0][:, :count], reactions[2:3]])
    states_q, states_dq = crane.to_paper(loop.q), crane.to_paper(loop.v)
    columns = _columns(crane, loop.t, states_q, states_dq, loop.u, load_rows)
    columns.update(zip((f"{n}_ff" for n in crane.input_names), loop.u_ff, strict=True))
    columns.update(zip(ERROR_COLUMNS, loop.error, strict=True))
    swing = swing_angle(support.rope)
    limits = limit_report(scenario, crane, loop.t, states_dq, loop.u, swing, reactions[2])
    summary = _summary(scenario, sol, wall, limits)
    summary["plant_crane"] = crane.describe()
    summary["errors"] = {
        "max_constraint_violation_m": float(np.linalg.norm(loop.error, axis=0).max()),
        "feedforward_max_constraint_violation_m": summary["errors"]["max_constraint_violation_m"],
    }
    summary["feedforward_inputs"] = summary["inputs"]
    summary["inputs"] = _input_figures(crane.input_names, loop.u)  # what the plant received
    summary["tension"] = {
        "min_N": _finite_extreme(reactions[2], np.min),
        "max_N": _finite_extreme(reactions[2], np.max),
    }
    abs_error = np.abs(loop.error)
    summary["closed_loop"] = {
        "mode": scenario.control.mode if scenario.control else "open_loop",
        "status": "ok" if loop.failure is None else f"failed: {loop.failure}",
        "samples": int(count),
        "max_abs_error_m": dict(zip(("x", "y", "z"), abs_error.max(axis=1).tolist(), strict=True)),
        "final_error_m": dict(zip(("x", "y", "z"), loop.error[:, -1].tolist(), strict=True)),
        "max_error_norm_m": float(np.linalg.norm(loop.error, axis=0).max()),
        "loop_wall_time_s": loop.wall_time,
    }
    if loop.step_times.size:
        summary["closed_loop"]["controller_step_us"] = {
            "p50": float(np.percentile(loop.step_times, 50) * 1e6),
            "p99": float(np.percentile(loop.step_times, 99) * 1e6),
        }
    extra = {
        "reference": sol.reference, "reactions": reactions, "feedforward": sol,
        "swing": swing, "suspension": support.suspension,
    }  # fmt: skip
    return Results(columns=columns, summary=summary, extra=extra)


def make_plant(scenario: Scenario) -> tuple[CraneModel, Plant]:
    """The real crane of a scenario and its :class:`Plant` (own damping, the wind on the load)."""
    crane = plant_crane(scenario)
    wind = (scenario.plant or PlantSpec()).wind
    return crane, Plant(crane.system, wind.force if wind else None)


def make_controller(
    scenario: Scenario, model: CraneModel, sol: InverseSolution
) -> HybridController | None:
    """The hybrid controller (5.2) of a closed-loop scenario on its control model, else None."""
    if not scenario.closed_loop:
        return None
    solver = scenario.solver
    options = ServoOptions(
        order=solver.bdf_order, dt=solver.dt, tol=solver.tol, max_iter=solver.max_iter
    )
    return HybridController(
        ServoSolver(model.system, options), sol.t, sol.reference, Gains(*scenario.control.gains)
    )


def check_start_transient(
    scenario: Scenario,
    crane: CraneModel,
    plant: Plant,
    q0: np.ndarray,
    sol: InverseSolution,
    controller: HybridController,
) -> StartTransient | None:
    """The start window of a load that starts off its path across gravity (None if it does not):
    the hybrid loop's first steps, an impulse ∝ β|c_h|/Δt² (:mod:`crane_sim.control.start`),
    run up front on a fresh controller, and how much of the real crane's limits they use.

    Raises InfeasibleMotionError when the loop could not get through that window at all: the
    impulse exceeds its input guard (:func:`~crane_sim.control.hybrid.input_limits`), or the
    window stops (non-finite, Newton, the joint limits). A window that only exceeds the crane's
    limits ([limits] or the URDF's) is not refused: the run goes on and its limit report names
    the violation, with :meth:`StartTransient.cause` as its cause.
    """
    load = plant.output(q0, np.zeros_like(q0))[0]
    size = float(np.linalg.norm(across_gravity(plant, load - sol.reference[0][:, 0])))
    if size <= HORIZONTAL_OFFSET_TOL_M:
        return None
    window, stop = _start_window(plant, q0, sol, controller)
    most, exceeded, (guard_use, guard_words) = _start_uses(scenario, crane, window, sol)
    use, limit, peak, bound, unit = most
    gains, opts = controller.gains, controller.solver.options
    transient = StartTransient(
        offset=tuple(scenario.plant.initial_offset), size=size, beta=gains.beta, dt=opts.dt,
        order=opts.order, end=float(window.t[-1]), limit=limit, peak=peak, bound=bound,
        unit=unit, use=use, guard_use=guard_use, exceeded=exceeded,
    )  # fmt: skip
    if stop is None and guard_use <= 1.0:
        return transient
    demand = gains.beta * size + gains.gamma * size * opts.dt  # |β c + γ ∫c| at t_0, ċ = 0
    if stop is not None and stop.startswith("controller: "):
        allowed = (
            "; this is the controller's Newton failing inside the start window, not an offset "
            "too large for the input guard (its Newton can jump to a mirror root, the rope "
            "flipped, at some sideways offsets): try a vertical offset, another sideways one, "
            f"β or Δt (β = {gains.beta:g}, Δt = {opts.dt:g} s)"
        )
    else:
        within = (
            f"a horizontal one below about {size / guard_use * 1e3:.2g} mm"
            if stop is None
            else "a smaller horizontal one"
        )
        allowed = (
            f"; allowed: a vertical offset (the hoist takes it at once) or {within} at "
            f"β = {gains.beta:g}, Δt = {opts.dt:g} s (the impulse grows with β and as 1/Δt²)"
        )
    raise InfeasibleMotionError(
        "the load's horizontal start offset cannot be followed from rest (plant.initial_offset = "
        f"{list(scenario.plant.initial_offset)}: {size * 1e3:.3g} mm across gravity off the "
        f"path's start): the hybrid law (5.2) asks the controller's model, at rest with its rope "
        f"vertical, for a load acceleration of {demand:.3g} m/s² across it at once, which only "
        f"a jump of the unactuated swing gives, so the inputs of its first "
        f"{start_steps(opts.order)} steps (bdf{opts.order}) are an impulse ∝ β|c|/Δt²: "
        f"{stop or guard_words}{allowed}",
        time=0.0,
    )


def _start_window(
    plant: Plant, q0: np.ndarray, sol: InverseSolution, controller: HybridController
) -> tuple[ClosedLoopResult, str | None]:
    """The loop's first :func:`~crane_sim.control.start.start_steps` steps on a fresh copy of
    ``controller`` (left untouched), the input guard lifted so that the whole impulse shows:
    the samples and why the loop stopped in them (None if it did not)."""
    fresh = HybridController(
        controller.solver, controller.t, controller.reference, controller.gains
    )
    samples = start_steps(controller.solver.options.order) + 1
    unguarded = np.full(sol.u.shape[0], np.inf)
    try:
        args = (plant, q0, sol.t, sol.reference, sol.u, fresh, samples, unguarded)
        return simulate_reference(*args), None
    except ClosedLoopError as stop:
        return stop.partial, str(stop)


def _start_uses(
    scenario: Scenario, crane: CraneModel, window: ClosedLoopResult, sol: InverseSolution
) -> tuple[
    tuple[float, str | None, float | None, float | None, str], tuple[str, ...], tuple[float, str]
]:
    """What the loop's first samples use of the real crane's limits and of its input guard.

    The crane's: the limit used most, as its use, key, peak, bound and unit (0, None, None,
    None, "" without any limit). A slack rope against a minimum tension is an unbounded use
    (inf). A limit the feedforward itself already exceeds on those samples is left out: the
    offset does not cause it, and the run reports it as any other limit violation. Then the
    keys of the crane's limits they exceed. The guard's (:func:`~crane_sim.control.hybrid.input_limits` of the feedforward ``sol.u``):
    its largest use and its words ("F_y (the input guard) peaks at ... N, 32x its limit ... N").
    """
    wind = (scenario.plant or PlantSpec()).wind_force(window.t)
    reactions, support = _plant_reactions(crane, window, wind)
    dq = crane.to_paper(window.v)
    swing = swing_angle(support.rope)
    report = limit_report(scenario, crane, window.t, dq, window.u, swing, reactions[2])
    count = window.t.size
    path = limit_report(
        scenario, crane, sol.t[:count], sol.dq[:, :count], sol.u[:, :count],
        swing_angle(sol.support.rope[:, :count]), sol.reactions[2, :count],
    ).checks  # fmt: skip
    uses = [
        (_use_of(c), key, c["peak"], c["limit"], c["unit"])
        for key, c in report.checks.items()
        if key not in path or _use_of(path[key]) <= 1.0
    ]
    most = max(uses, key=lambda item: item[0], default=(0.0, None, None, None, ""))
    exceeded = tuple(key for use, key, *_ in uses if use > 1.0)
    peaks = np.nanmax(np.abs(window.u), axis=1)
    guard = input_limits(sol.u)
    k = int(np.argmax(peaks / guard))
    name, use = crane.system.input_names[k], float(peaks[k] / guard[k])
    unit = report.checks.get(f"inputs.{name}", {}).get("unit", "")
    unit = f" {unit}" if unit else ""
    words = f"{name} (the input guard) peaks at {peaks[k]:.4g}{unit}, {use:.3g}x its limit "
    return most, exceeded, (use, f"{words}{guard[k]:.4g}{unit}")


def _use_of(check: dict[str, Any]) -> float:
    """A limit check's use; inf for a lower bound not met at all (a slack rope's tension <= 0)."""
    return np.inf if check["use"] is None else float(check["use"])


def _run_with_plant(scenario: Scenario, start: float) -> Results:
    model = CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, model)
    crane, plant = make_plant(scenario)
    q0 = plant_start(scenario, crane, sol.reference)
    controller = make_controller(scenario, model, sol)
    transient = None
    if controller is not None:
        transient = check_start_transient(scenario, crane, plant, q0, sol, controller)
    try:
        loop = simulate(plant, q0, sol.t, sol.reference, sol.u, controller)
    except ClosedLoopError as exc:
        partial = _closed_loop_results(
            scenario, sol, crane, exc.partial, time.perf_counter() - start
        )
        _record_start(partial.summary, transient)
        raise StoppedRunError(exc, partial) from exc
    results = _closed_loop_results(scenario, sol, crane, loop, time.perf_counter() - start)
    _record_start(results.summary, transient)
    return results


def _record_start(summary: dict[str, Any], transient: StartTransient | None) -> None:
    """summary.json's "start_transient", and its cause on the limit report's first violation
    when that is the start impulse's (what the CLI's one line then says)."""
    if transient is None:
        return
    summary["start_transient"] = transient.to_dict()
    first = summary["limits"]["first_violation"]
    if transient.caused(first):
        first["cause"] = transient.cause()


def run(scenario: Scenario) -> Results:
    """Run a scenario and return its :class:`Results` (trajectory columns and summary).

    Without [control] and [plant] tables this is the inverse dynamics alone; otherwise the
    feedforward (open loop) or the hybrid controller (5.2) drives the plant (the "real crane").
    A loop that has to stop raises :class:`StoppedRunError` whose ``results`` hold the samples
    up to then.

    Raises:
        ScenarioError: ``scenario`` is not a :class:`Scenario`.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            "run() needs a Scenario, e.g. crane_sim.run(crane_sim.load_scenario(path)); got "
            f"{show(scenario)} ({type(scenario).__name__})"
        )
    start = time.perf_counter()
    if scenario.control is not None or scenario.plant is not None:
        return _run_with_plant(scenario, start)
    crane = CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, crane)
    return _open_loop_results(scenario, sol, crane, time.perf_counter() - start)


PLAN_METHODS = ("profile", "optimal")
"""``crane-sim plan --method``: the planners of crane_sim.plan."""


@dataclass(frozen=True)
class PlanOutcome:
    """A plan and the check run of its planned scenario.

    Attributes:
        result: the planner's :class:`PlanResult`; planned: the runnable planned scenario;
        verification: the planned scenario run with its own solver: method, worst limit use,
            first violation, max path error (plan.json's "verification").
        closed_loop: with [control] or [plant], the planned scenario run as it is, closed loop
            and real crane included (plan.json's "closed_loop"); else None.
    """

    result: PlanResult
    planned: Scenario
    verification: dict[str, Any]
    closed_loop: dict[str, Any] | None = None


CLOSED_LOOP_NOTE = (
    "planned: the feedforward of the control model ([crane]); [control] and [plant] are kept in "
    "planned.toml, and their closed-loop run (the real crane, its offset and wind) may use the "
    "limits differently"
)
"""What plan.json and the CLI say when the scenario has a [control] or [plant] table."""


def verify_plan(planned: Scenario, closed_loop: bool = False) -> dict[str, Any]:
    """A check run of a planned scenario with its own solver: the feedforward alone (no plant),
    or with ``closed_loop`` the scenario as it is ([control] and [plant]).

    Returns plan.json's "verification" (or "closed_loop"): method, Δt, worst limit use, first
    violation, max path error and every limit's use; or, when the run fails, method, Δt and the
    "error" (the plan is still written: the planning work is not lost)."""
    out: dict[str, Any] = {"method": planned.solver.method, "dt": planned.solver.dt}
    try:
        check = run(planned if closed_loop else replace(planned, control=None, plant=None))
    except CraneSimError as exc:
        return out | {"error": str(exc)}
    summary = check.summary
    report = summary["limits"]
    uses = [c["use"] for c in report["checks"].values() if c["use"] is not None]
    out |= {"worst_use": max(uses, default=0.0), "first_violation": report["first_violation"]}
    if not closed_loop:
        out["max_constraint_violation_m"] = summary["errors"]["max_constraint_violation_m"]
    return out | {"uses": {key: c["use"] for key, c in report["checks"].items()}}


def plan_scenario(
    scenario: Scenario,
    method: str,
    folder: Path | str | None = None,
    figures: bool = True,
    *,
    titles: bool = False,
    figure_format: str = "png",
) -> PlanOutcome:
    """Plan the fastest maneuver of ``scenario`` by ``method``, check it by a run, write it.

    The check runs the planned scenario with the scenario's solver (without its plant: the
    feedforward the plan is about). With ``folder`` the plan is written there (planned.toml,
    plan.json, figures/limits.png), all or nothing; ``titles``, ``figure_format``: of the figure.

    Raises:
        InfeasibleMotionError: no duration keeps the limits (the message names the limit and why).
    """
    from crane_sim.io.planned import planned_scenario, write_plan
    from crane_sim.plan.flat_map import FlatMap
    from crane_sim.plan.optimal_planner import plan_optimal
    from crane_sim.plan.profile_planner import plan_profile

    if method not in PLAN_METHODS:
        raise ScenarioError(f"plan method must be one of {', '.join(PLAN_METHODS)}, got {method!r}")
    crane = CraneModel.from_parameters(scenario.crane)
    flat = FlatMap(crane.system)
    limits = resolve_limits(scenario.limits, crane.system)
    path = scenario.trajectory.path()
    result = (
        plan_optimal(flat, path, limits)
        if method == "optimal"
        else plan_profile(flat, path, limits)
    )
    planned = planned_scenario(scenario, result)
    verification = verify_plan(planned)
    closed_loop = None
    if scenario.control is not None or scenario.plant is not None:
        closed_loop = {"note": CLOSED_LOOP_NOTE, **verify_plan(planned, closed_loop=True)}
    if folder is not None:
        style = {"titles": titles, "figure_format": figure_format}
        write_plan(folder, planned, result, verification, closed_loop, figures=figures, **style)
    return PlanOutcome(result, planned, verification, closed_loop)
