"""Run a scenario: plan the load path, solve the inverse dynamics, assemble :class:`Results`.

``run(scenario)`` is the Python entry point behind ``crane-sim run`` (DESIGN.md contract).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_sim.errors import ScenarioError
from crane_sim.feasibility import check_motion
from crane_sim.flatness import FlatnessSolver
from crane_sim.model import CraneModel
from crane_sim.reactions import constraint_reactions
from crane_sim.results import INPUT_COLUMNS, LOAD_COLUMNS, STATE_COLUMNS, Results
from crane_sim.scenario import Scenario
from crane_sim.servo import ServoEquations, ServoOptions, ServoSolver
from crane_sim.trajectory import make_path

SINGULAR_VALUE_RANK_TOL = 1e-9
"""A singular value of C M⁻¹ Bᵀ counts towards its rank above this fraction of the largest."""


@dataclass
class InverseSolution:
    """Feedforward motion and control for a scenario's load path (paper coordinate order).

    Attributes:
        t: times [s] (N,); reference: γ_d and derivatives (5, 3, N).
        q, dq, ddq: coordinates, velocities, accelerations (5, N); u: inputs (3, N).
        load: load position Φ(q) (3, N); reactions: λ̄ of (2.10) (3, N), the last row is the tension.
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
    singular_values: np.ndarray
    stats: dict[str, Any]


def time_grid(duration: float, dt: float) -> np.ndarray:
    """t_i = i Δt from 0 to the duration; the duration must be a whole number of steps."""
    steps = round(duration / dt)
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ScenarioError(
            f"solver.dt = {dt} does not divide trajectory.duration = {duration} into whole steps"
        )
    return np.arange(steps + 1) * (duration / steps)


def reference_path(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The time grid and γ_d with its derivatives (5, 3, N) of the scenario's load path."""
    spec = scenario.trajectory
    path = make_path(spec.kind, spec.start, spec.target, spec.duration, spec.accel_time)
    t = time_grid(spec.duration, scenario.solver.dt)
    return t, path.reference(t)


def preflight(scenario: Scenario, crane: CraneModel | None = None) -> None:
    """Can the crane follow the path at all? The closed form answers exactly and fast.

    Raises InfeasibleMotionError naming the first time of a slack rope, a load above the girder
    or a coordinate outside its joint limits, before any DAE solver can diverge on such a path.
    """
    crane = crane or CraneModel.from_parameters(scenario.crane)
    FlatnessSolver(crane).motion(*reference_path(scenario))


def solve_inverse(scenario: Scenario, crane: CraneModel | None = None) -> InverseSolution:
    """Feedforward q, u along the scenario's path by its solver method ("flat" or "bdf1".."bdf5")."""
    crane = crane or CraneModel.from_parameters(scenario.crane)
    solver_spec = scenario.solver
    t, reference = reference_path(scenario)
    equations = ServoEquations(crane.system)
    start = time.perf_counter()
    if solver_spec.method == "flat":
        flat = FlatnessSolver(crane).solve(t, reference)
        q, dq, ddq, u = flat.q, flat.dq, flat.ddq, flat.u
        stats: dict[str, Any] = {
            "max_unactuated_residual": float(np.abs(flat.unactuated_residual).max()),
        }
    else:
        preflight(scenario, crane)
        options = ServoOptions(
            order=solver_spec.bdf_order, dt=solver_spec.dt, tol=solver_spec.tol,
            max_iter=solver_spec.max_iter,
        )  # fmt: skip
        result = ServoSolver(crane.system, options, equations).solve(t, reference[0], reference[2])
        q, dq, u = crane.to_paper(result.q), crane.to_paper(result.v), result.u
        ddq = None
        stats = {
            "backend": result.backend,
            "newton_iterations_mean": float(result.iterations.mean()),
            "newton_iterations_max": int(result.iterations.max()),
            "stepper_wall_time_s": result.wall_time,
        }
    along = equations.evaluate_along(crane.to_pin(q), crane.to_pin(dq), u)
    if ddq is None:  # the dynamic acceleration M⁻¹(Bᵀu − h − d v) of the solver's state
        ddq = crane.to_paper(along["acceleration"])
    reactions = constraint_reactions(crane, q, dq, ddq, along["output_acceleration"])
    check_motion(crane, t, along["output"], q, reactions[2])
    solve_time = time.perf_counter() - start
    stats.update(
        method=solver_spec.method,
        dt=solver_spec.dt,
        steps=int(t.size - 1),
        solve_wall_time_s=solve_time,
    )
    return InverseSolution(
        t=t, reference=reference, q=q, dq=dq, ddq=ddq, u=u, load=along["output"],
        reactions=reactions, singular_values=along["singular_values"], stats=stats,
    )  # fmt: skip


def _summary(scenario: Scenario, sol: InverseSolution, wall: float) -> dict[str, Any]:
    violation = np.linalg.norm(sol.load - sol.reference[0], axis=0)
    sv = sol.singular_values
    rank = (sv > SINGULAR_VALUE_RANK_TOL * sv[:, :1]).sum(axis=1)
    return {
        "scenario": scenario.to_dict(),
        "solver": sol.stats,
        "wall_time_s": wall,
        "errors": {"max_constraint_violation_m": float(violation.max())},
        "inputs": {
            "peak_abs_M_b": float(np.abs(sol.u[0]).max()),
            "peak_abs_F": float(np.abs(sol.u[1]).max()),
            "M_w_min": float(sol.u[2].min()),
            "M_w_max": float(sol.u[2].max()),
        },
        "tension": {"min_N": float(sol.reactions[2].min()), "max_N": float(sol.reactions[2].max())},
        "control_singularity": {
            "rank_min": int(rank.min()),
            "rank_max": int(rank.max()),
            "largest_singular_value_range": [float(sv[:, 0].min()), float(sv[:, 0].max())],
            "second_singular_value_max": float(sv[:, 1].max()),
        },
    }


def run(scenario: Scenario) -> Results:
    """Run a scenario and return its :class:`Results` (trajectory columns and summary)."""
    if scenario.closed_loop:
        raise ScenarioError(
            "control.mode = 'hybrid' (closed loop, section 5.2) is not available in this version; "
            "allowed: 'open_loop'"
        )
    start = time.perf_counter()
    sol = solve_inverse(scenario)
    columns: dict[str, np.ndarray] = {"t": sol.t}
    columns.update(zip(STATE_COLUMNS, np.vstack([sol.q, sol.dq]), strict=True))
    columns.update(zip(INPUT_COLUMNS, sol.u, strict=True))
    load_rows = np.vstack([sol.load, sol.reference[0], sol.reactions[2:3]])
    columns.update(zip(LOAD_COLUMNS, load_rows, strict=True))
    wall = time.perf_counter() - start
    extra = {"reference": sol.reference, "ddq": sol.ddq, "reactions": sol.reactions}
    return Results(columns=columns, summary=_summary(scenario, sol, wall), extra=extra)
