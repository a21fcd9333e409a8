"""The ``optimal`` planner: minimum time over the flat output, casadi Opti + IPOPT.

The flat output is the load path itself, a rest-to-rest degree-9 time spline (plan/splines.py)
through K + 1 node values p_i at the fixed fractions x_i of the duration τ:

    γ^(k)(t_j) = τ^−k Σ_i L_i^(k)(x_j) p_i,    t_j = x_j τ,                (linear in the p_i)

so derivatives 1..4 vanish at both ends whatever the p_i. The start and the target (and the
waypoints of a ``waypoints`` path, at the fractions at which the ``profile`` plan passes them) are
fixed nodes; the other node values and τ are free. At N samples the crane's q, q̇, q̈ are decision
variables tied to γ by the flatness map of plan/flat_map.py (G = Ġ = G̈ = 0, the twin's
kinematics), u(q, q̇, q̈) comes from the twin's M and h, and every limit is a constraint:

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

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_sim.plan.assess import Assessment, LoadPath, assess
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.limits import Limit
from crane_sim.plan.profile_planner import DENSE_STEP, plan_profile
from crane_sim.plan.result import PLAN_TARGET, PlanResult
from crane_sim.plan.splines import TimedSpline, WaypointPath, spline_basis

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


class _Problem:
    """The Opti problem for fixed node fractions, samples and bounds."""

    def __init__(
        self,
        flat: FlatMap,
        nodes: np.ndarray,
        fixed: np.ndarray,
        fixed_points: np.ndarray,
        samples: np.ndarray,
        limits: tuple[Limit, ...],
        options: OptimalOptions,
    ) -> None:
        self.flat, self.nodes, self.fixed, self.samples = flat, nodes, fixed, samples
        self.fixed_points = fixed_points
        system = flat.system
        nv, count = system.nv, samples.size
        basis = spline_basis(nodes, samples)  # (5, N, nodes)
        opti = ca.Opti()
        self.opti = opti
        self.duration = opti.variable()
        self.free = opti.variable(3, int((~fixed).sum()))
        columns, k_free, k_fixed = [], 0, 0
        for is_fixed in fixed:
            if is_fixed:
                columns.append(ca.DM(fixed_points[:, k_fixed]))
                k_fixed += 1
            else:
                columns.append(self.free[:, k_free])
                k_free += 1
        points = ca.horzcat(*columns)  # (3, nodes)
        self.q, self.v, self.a = (opti.variable(nv, count) for _ in range(3))
        gammas = [points @ ca.DM(basis[k].T) / self.duration**k for k in range(5)]
        functions = flat.functions
        residual, rate, accel = functions["kinematics"].map(count)(self.q, self.v, self.a, *gammas)
        opti.subject_to(ca.vec(residual) == 0)
        opti.subject_to(ca.vec(rate) == 0)
        opti.subject_to(ca.vec(accel) == 0)
        u, _ = functions["inputs"].map(count)(self.q, self.v, self.a)
        acc = gammas[2] + ca.DM([0.0, 0.0, flat.gravity])
        self.bounds: dict[str, Any] = {}
        for limit in limits:
            bound = opti.parameter()
            self.bounds[limit.key] = (bound, limit.bound)
            if limit.key.startswith("inputs."):
                row = u[limit.index, :] / limit.bound
                opti.subject_to(opti.bounded(-bound, row, bound))
            elif limit.key.startswith("speeds."):
                row = self.v[limit.index, :] / limit.bound
                opti.subject_to(opti.bounded(-bound, row, bound))
            elif limit.key == "max_swing":
                horizontal = acc[0, :] ** 2 + acc[1, :] ** 2
                slope = ca.tan(bound * limit.bound)
                opti.subject_to(horizontal <= slope**2 * acc[2, :] ** 2)
            else:  # min_tension: m‖a‖ ≥ T_min
                weight = flat.load_mass * flat.gravity
                norm2 = ca.sum1(acc**2) * (flat.load_mass / weight) ** 2
                opti.subject_to(norm2 >= (limit.bound / (bound * weight)) ** 2)
        opti.subject_to(acc[2, :] > 0)  # the rope pulls
        model = system.model
        lower, upper = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
        self.joint_margin = opti.parameter(nv)  # tightened when a joint limit breaks at a sample
        for i in range(nv):
            if np.isfinite(lower[i]):
                opti.subject_to(self.q[i, :] >= lower[i] + self.joint_margin[i])
            if np.isfinite(upper[i]):
                opti.subject_to(self.q[i, :] <= upper[i] - self.joint_margin[i])
        opti.subject_to(self.duration >= 1e-2)
        opti.minimize(self.duration)
        self.options = options
        self._solution: Any = None
        self._warm = False
        self._set_solver(warm=False)

    def _set_solver(self, warm: bool) -> None:
        """IPOPT, cold or warm (from the last solution and its multipliers, small barrier)."""
        options = self.options
        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "tol": options.ipopt_tol,
            "max_iter": options.max_iter,
        }
        if warm:
            ipopt |= {"warm_start_init_point": "yes", "mu_init": 1e-6,
                      "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9}  # fmt: skip
        self.opti.solver("ipopt", {"print_time": False}, ipopt)
        self._warm = warm

    def warm_start(self, path: TimedSpline) -> None:
        """Initial values from a node path: τ, free node values and the flat map at the samples."""
        opti = self.opti
        opti.set_initial(self.duration, path.duration)
        values = np.array(path.points).T
        opti.set_initial(self.free, values[:, ~self.fixed])
        motion = self.flat.solve(path.reference(self.samples * path.duration))
        opti.set_initial(self.q, motion.q)
        opti.set_initial(self.v, motion.dq)
        opti.set_initial(self.a, motion.ddq)

    def set_bounds(self, bounds: _Bounds) -> None:
        """Each limit as a fraction of its value and the joint margins (tightened by refinement)."""
        for key, (parameter, _) in self.bounds.items():
            self.opti.set_value(parameter, bounds.scales[key])
        self.opti.set_value(self.joint_margin, bounds.joint_margins)

    def solve(self, warm: bool = False) -> tuple[TimedSpline | None, dict[str, Any]]:
        """Solve; the node path and IPOPT's statistics (None when IPOPT did not succeed).

        ``warm``: start from this problem's last solution, multipliers included (after its
        bounds were tightened a little); a warm start that fails is retried cold once.
        """
        warm = warm and self._solution is not None
        if warm:
            opti, last = self.opti, self._solution
            opti.set_initial(last.value_variables())
            opti.set_initial(opti.lam_g, last.value(opti.lam_g))
        if warm != self._warm:
            self._set_solver(warm)
        try:
            solution = self.opti.solve()
            ok = True
        except RuntimeError:
            solution, ok = self.opti.debug, False
        stats = self.opti.stats()
        info = {
            "return_status": stats.get("return_status"),
            "iterations": int(stats.get("iter_count", 0)),
            "success": ok,
            "warm_start": warm,
        }
        if not ok:
            if warm:
                self._solution = None
                return self.solve(warm=False)
            return None, info
        self._solution = solution
        duration = float(solution.value(self.duration))
        free = np.atleast_2d(np.array(solution.value(self.free))).reshape(3, -1)
        return self._path(duration, free), info

    def _path(self, duration: float, free: np.ndarray) -> TimedSpline:
        points = np.empty((3, self.nodes.size))
        points[:, ~self.fixed] = free
        points[:, self.fixed] = self.fixed_points
        return TimedSpline(points=tuple(map(tuple, points.T)), times=tuple(self.nodes * duration))


@dataclass
class _Bounds:
    """What the samples are held to: limit fractions (of each bound) and joint-limit margins."""

    scales: dict[str, float]
    joint_margins: np.ndarray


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
    flat: FlatMap, check: Assessment, samples: np.ndarray, bounds: _Bounds
) -> tuple[np.ndarray, dict[str, Any]]:
    """Recover from a dense check that failed: tighten every broken bound by its overshoot (so
    that the next solution, which moves the peak a little, keeps it); where a limit is broken by
    more than SMALL_OVERSHOOT, or a joint limit, the rope or the reach are, also add a sample at
    each broken stretch's peak and at every near-active peak (the problem is rebuilt).

    Returns the refined samples and what was done (for the statistics).
    """
    duration, names = float(check.t[-1]), flat.system.coordinate_names
    close = 0.5 * DENSE_STEP / duration  # a sample this near (as a fraction of τ) already sees it
    added: list[float] = []
    overshoot: dict[str, float] = {}
    if any(v.what not in bounds.scales or v.excess > SMALL_OVERSHOOT for v in check.violations):
        candidates = [v.time / duration for v in check.violations]
        candidates += list(_near_active_times(flat, check) / duration)
    else:
        candidates = []
    for x in candidates:
        if not np.isfinite(x):  # no pose, time unknown: sample everything twice as densely
            added.extend(0.5 * (samples[1:] + samples[:-1]))
        elif np.min(np.abs(np.concatenate([samples, added]) - x)) > close:
            added.append(float(x))
    for violation in check.violations:
        overshoot[violation.what] = max(overshoot.get(violation.what, 0.0), violation.excess)
    tightened: dict[str, float] = {}
    for what, excess in overshoot.items():
        if what in bounds.scales:
            bounds.scales[what] *= PLAN_TARGET / (DENSE_ACCEPT + excess)
            tightened[what] = bounds.scales[what]
        elif what.startswith("joints."):
            i = names.index(what.removeprefix("joints."))
            bounds.joint_margins[i] += excess
            tightened[what] = float(bounds.joint_margins[i])
    action: dict[str, Any] = {}
    if added:
        action["added_samples_s"] = sorted(round(x * duration, 4) for x in added)
    if tightened:
        action["tightened"] = tightened
    return np.unique(np.concatenate([samples, added])), action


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
    )
    fixed_points = np.array(guess.points).T[:, fixed]
    samples = np.linspace(0.0, 1.0, options.intervals * options.samples_per_interval + 1)
    bounds = _Bounds(
        {limit.key: PLAN_TARGET for limit in limits}, np.full(flat.system.nv, JOINT_MARGIN)
    )
    rounds: list[dict[str, Any]] = []
    best: tuple[TimedSpline, Assessment] | None = None
    problem: _Problem | None = None
    fallback = None
    for _ in range(options.refinements + 1):
        same = problem is not None and problem.samples.size == samples.size
        if not same:
            problem = _Problem(flat, nodes, fixed, fixed_points, samples, limits, options)
            problem.warm_start(guess)
        assert problem is not None
        problem.set_bounds(bounds)
        candidate, info = problem.solve(warm=same)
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
    stats: dict[str, Any] = {
        "solver": "casadi Opti + IPOPT",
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
