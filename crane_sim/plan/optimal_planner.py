"""The ``optimal`` planner: minimum time over the flat output, IPOPT (plan/sampled_nlp.py).

The flat output is the load path itself, a rest-to-rest degree-9 time spline (plan/splines.py)
through K + 1 node values p_i at the fixed fractions x_i of the duration τ:

    γ^(k)(t_j) = τ^−k Σ_i L_i^(k)(x_j) p_i,    t_j = x_j τ,                (linear in the p_i)

so derivatives 1..4 vanish at both ends whatever the p_i. The start and the target (and the
waypoints of a ``waypoints`` path, at the fractions at which the ``profile`` plan passes them) are
fixed nodes; the other node values and τ are free. At N samples the crane's q, q̇, q̈ are tied to
γ by the flatness map and every limit is a constraint (the program: plan/sampled_nlp.py):

    min τ   s.t.  |u_i| ≤ U_i,  |q̇_j| ≤ V_j,  ‖a_xy‖ ≤ tan(max_swing) a_z,  m‖a‖ ≥ T_min,
                  q within the URDF's joint limits,      a = γ̈ + g ẑ.

The start is the ``profile`` plan (sampled at the nodes). After each solve the plan is checked on
a 1 ms grid; where it breaks a bound between the samples (a limit, a joint limit, a slack rope)
the worst time of each broken stretch becomes a new sample and the problem is solved again; a
bound already broken next to a sample is tightened by its overshoot instead. The result is never
slower than the ``profile`` plan: if IPOPT fails, or cannot beat it within ``refinements``
re-solves, the ``profile`` plan is returned and the statistics say why (``fallback``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_sim.plan.assess import Assessment, LoadPath, assess
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.limits import Limit, coordinates
from crane_sim.plan.profile_planner import DENSE_STEP, plan_profile
from crane_sim.plan.result import PLAN_TARGET, PlanResult
from crane_sim.plan.sampled_nlp import Bounds, SampleConstraints, SampledProblem
from crane_sim.plan.splines import TimedSpline, WaypointPath

__all__ = ["OptimalOptions", "plan_optimal"]

DENSE_ACCEPT = 1.0 - 1e-5
"""A solution is accepted when no limit's use exceeds this on the 1 ms grid. The samples aim at
PLAN_TARGET = 1 − 1e-4, so the bounds tightened by a dense check land in between at once."""
NEAR_ACTIVE = 0.98
"""After a failed dense check, every local peak of a bound used this much gets a sample."""
SMALL_OVERSHOOT = 1e-3
"""A limit broken between the samples by less than this (of its bound) is only tightened; more
adds samples there."""
JOINT_MARGIN = 1e-6
"""The samples keep this far [m or rad] inside the URDF's joint limits (IPOPT's own tolerance)."""


@dataclass(frozen=True)
class OptimalOptions:
    """Size and tolerances of the optimal-planning problem.

    Attributes:
        intervals: K, node intervals of the flat output (K + 1 nodes, waypoints added).
        samples_per_interval: collocation samples of the limits per node interval.
        refinements: at most this many re-solves with bounds tightened by the dense check.
        ipopt_tol: IPOPT's convergence tolerance.
        max_iter: IPOPT's iteration limit per solve.
    """

    intervals: int = 12
    samples_per_interval: int = 8
    refinements: int = 4
    ipopt_tol: float = 1e-9
    max_iter: int = 500


def _node_fractions(
    path: LoadPath, profile: PlanResult, intervals: int
) -> tuple[np.ndarray, np.ndarray]:
    """Node fractions x_i in [0, 1] and the mask of the fixed ones (start, target, waypoints)."""
    uniform = np.linspace(0.0, 1.0, intervals + 1)
    if isinstance(path, WaypointPath) and len(path.points) > 2:
        planned = profile.path
        assert isinstance(planned, WaypointPath)
        pinned = planned.passing_times() / planned.duration
    elif isinstance(path, TimedSpline) and path.kind == "waypoints" and len(path.points) > 2:
        pinned = np.array(path.times) / path.duration
    else:
        pinned = np.array([0.0, 1.0])
    spacing = 1.0 / intervals
    free = [x for x in uniform if np.min(np.abs(pinned - x)) > 0.3 * spacing]
    nodes = np.concatenate([pinned, free])
    order = np.argsort(nodes)
    fixed = np.zeros(nodes.size, dtype=bool)
    fixed[: pinned.size] = True
    return nodes[order], fixed[order]


def _local_maxima(series: np.ndarray, level: float) -> np.ndarray:
    """Indices of the local maxima of ``series`` above ``level``."""
    inner = (series[1:-1] >= series[:-2]) & (series[1:-1] >= series[2:]) & (series[1:-1] > level)
    return np.flatnonzero(inner) + 1


def _near_active_times(flat: FlatMap, check: Assessment) -> np.ndarray:
    """Times [s] of the local peaks of every bound the motion comes close to (a limit used
    ≥ NEAR_ACTIVE, a joint within 1 − NEAR_ACTIVE of its range from its limit): where the next
    solution, which moves a little, would break it first."""
    motion, t = check.motion, check.t
    if motion is None:
        return np.zeros(0)
    found = []
    for limit, values in zip(check.limits, check.series().values(), strict=True):
        with np.errstate(divide="ignore"):
            use = limit.bound / values if limit.is_lower else np.abs(values) / limit.bound
        found.append(t[_local_maxima(np.where(np.isfinite(use), use, 0.0), NEAR_ACTIVE)])
    model = flat.system.model
    lower = np.asarray(model.lowerPositionLimit)[:, None]
    upper = np.asarray(model.upperPositionLimit)[:, None]
    span = np.where(np.isfinite(upper - lower), upper - lower, np.inf)
    near = 1.0 - np.minimum(motion.q - lower, upper - motion.q) / span
    found += [t[_local_maxima(row, NEAR_ACTIVE)] for row in near]
    return np.concatenate(found)


def _refine(
    flat: FlatMap, check: Assessment, samples: np.ndarray, bounds: Bounds
) -> tuple[np.ndarray, dict[str, Any]]:
    """Recover from a dense check that failed: tighten every broken bound by its overshoot (so
    that the next solution, which moves the peak a little, keeps it); where a limit is broken by
    more than SMALL_OVERSHOOT, or a joint limit, the rope or the reach are, also add a sample at
    each broken stretch's peak and at every near-active peak (the problem is rebuilt).

    Returns the refined samples and what was done (for the statistics).
    """
    duration = float(check.t[-1])
    rows = {c.name: c.row for c in coordinates(flat.system)}
    close = 0.5 * DENSE_STEP / duration  # a sample this near (as a fraction of τ) already sees it
    added: list[float] = []
    candidates: list[float] = []
    if any(v.what not in bounds.scales or v.excess > SMALL_OVERSHOOT for v in check.violations):
        candidates = [v.time / duration for v in check.violations]
        candidates += list(_near_active_times(flat, check) / duration)
    for x in candidates:
        if not np.isfinite(x):  # no pose, time unknown: sample everything twice as densely
            added.extend(0.5 * (samples[1:] + samples[:-1]))
        elif np.min(np.abs(np.concatenate([samples, added]) - x)) > close:
            added.append(float(x))
    overshoot: dict[str, float] = {}
    for violation in check.violations:
        overshoot[violation.what] = max(overshoot.get(violation.what, 0.0), violation.excess)
    tightened: dict[str, float] = {}
    for what, excess in overshoot.items():
        if what in bounds.scales:
            bounds.scales[what] *= PLAN_TARGET / (DENSE_ACCEPT + excess)
            tightened[what] = bounds.scales[what]
        elif what.startswith("joints."):
            i = rows[what.removeprefix("joints.")]
            bounds.joint_margins[i] += excess
            tightened[what] = float(bounds.joint_margins[i])
    action: dict[str, Any] = {}
    if added:
        action["added_samples_s"] = sorted(round(x * duration, 4) for x in added)
    if tightened:
        action["tightened"] = tightened
    return np.unique(np.concatenate([samples, added])), action


def _polish(
    flat: FlatMap,
    limits: tuple[Limit, ...],
    problem: SampledProblem,
    bounds: Bounds,
    best: tuple[TimedSpline, Assessment],
    rounds: list[dict[str, Any]],
) -> tuple[TimedSpline, Assessment]:
    """One warm re-solve with the tightened bounds relaxed halfway back: the refinements sampled
    the peaks, so part of each tightening is often no longer needed. Kept when it is faster and
    keeps every limit on the dense grid."""
    relaxed = Bounds(
        {key: 0.5 * (scale + PLAN_TARGET) for key, scale in bounds.scales.items()},
        0.5 * (bounds.joint_margins + JOINT_MARGIN),
    )
    candidate, info = problem.solve(relaxed)
    info |= {"samples": int(problem.samples.size), "polish": True}
    rounds.append(info)
    if candidate is None or candidate.duration >= best[0].duration:
        info["dense_check"] = "not faster: kept the previous round"
        return best
    check = assess(flat, candidate, limits, DENSE_STEP, DENSE_ACCEPT)
    info["duration_s"] = candidate.duration
    info["dense_check"] = check.reason or "keeps every limit"
    return (candidate, check) if check.feasible else best


def plan_optimal(
    flat: FlatMap,
    path: LoadPath,
    limits: tuple[Limit, ...],
    options: OptimalOptions | None = None,
    profile: PlanResult | None = None,
) -> PlanResult:
    """Minimum-time rest-to-rest motion keeping every limit (use ≤ PLAN_TARGET on a 1 ms grid).

    ``profile`` is the ``profile`` plan of the same request (computed when not given): the start
    of the optimisation and the answer when the optimiser cannot beat it. ``stats["rounds"]``
    lists every solve (IPOPT's status, the duration, the dense check, the refinement that
    followed); ``stats["fallback"]`` is None or why the ``profile`` plan was kept.
    """
    options = options or OptimalOptions()
    start = time.perf_counter()
    profile = profile or plan_profile(flat, path, limits)
    nodes, fixed = _node_fractions(path, profile, options.intervals)
    planned = profile.path
    guess = TimedSpline(
        points=tuple(map(tuple, planned.reference(nodes * planned.duration)[0].T)),
        times=tuple(nodes * planned.duration),
        ceiling=math.inf,  # points of the profile plan, in reach
    )
    fixed_points = np.array(guess.points).T[:, fixed]
    samples = np.linspace(0.0, 1.0, options.intervals * options.samples_per_interval + 1)
    bounds = Bounds(
        {limit.key: PLAN_TARGET for limit in limits}, np.full(flat.system.nv, JOINT_MARGIN)
    )
    rounds: list[dict[str, Any]] = []
    best: tuple[TimedSpline, Assessment] | None = None
    problem: SampledProblem | None = None
    fallback = None
    constraints = SampleConstraints(flat, limits)
    ipopt = {"print_level": 0, "sb": "yes", "tol": options.ipopt_tol, "max_iter": options.max_iter}
    for _ in range(options.refinements + 1):
        same = problem is not None and problem.samples.size == samples.size
        if not same:
            problem = SampledProblem(constraints, nodes, fixed, fixed_points, samples, ipopt)
        assert problem is not None
        candidate, info = problem.solve(bounds, None if same else guess)
        info["samples"] = int(samples.size)
        rounds.append(info)
        if candidate is None:
            fallback = f"IPOPT did not solve the problem ({info['return_status']})"
            break
        check = assess(flat, candidate, limits, DENSE_STEP, DENSE_ACCEPT)
        info["duration_s"] = candidate.duration
        info["dense_check"] = check.reason or "keeps every limit"
        if check.feasible:
            best = (candidate, check)
            break
        samples, info["refinement"] = _refine(flat, check, samples, bounds)
        guess = candidate
    else:
        fallback = (
            f"the plan still breaks a bound between its samples after {options.refinements} "
            f"refinements: {rounds[-1]['dense_check']}"
        )
    if best is not None and problem is not None and len(rounds) > 1:
        best = _polish(flat, limits, problem, bounds, best, rounds)
    stats: dict[str, Any] = {
        "solver": "IPOPT (casadi nlpsol, exact per-sample derivatives)",
        "nodes": int(nodes.size),
        "free_nodes": int((~fixed).sum()),
        "samples": int(samples.size),
        "rounds": rounds,
        "profile_duration_s": profile.duration,
    }
    if best is not None and best[0].duration >= profile.duration:
        fallback = (
            f"the optimiser's motion ({best[0].duration:.4f} s) is not faster than the profile plan"
        )
    stats["result"] = "profile" if fallback else "optimal"
    stats["fallback"] = fallback
    stats["wall_time_s"] = time.perf_counter() - start
    if fallback:
        return PlanResult("optimal", profile.path, profile.assessment, stats)
    assert best is not None
    return PlanResult("optimal", best[0], best[1], stats)
