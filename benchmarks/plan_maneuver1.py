"""Planning on maneuver 1's geometry with a 300 kg load (issue 14's Done-when figures).

Limits |M_b| ≤ 900 N·m, |F| ≤ 60 N, swing ≤ 0.06 rad, tension ≥ 100 N, |φ̇| ≤ 0.4 rad/s (and the
URDF's effort and velocity limits). Prints: the profile plan against a brute-force sweep of
durations, the optimal plan and how much faster it is, the bdf4 run of its planned.toml (limit
use, path tracking), a check on a 0.2 ms grid, and both planners' wall times.

    python benchmarks/plan_maneuver1.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

import crane_sim
from crane_sim.io.scenario import load_scenario, parse_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.plan.assess import assess
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.limits import resolve_limits
from crane_sim.runner import plan_scenario

SCENARIO = {
    "name": "maneuver1_300kg",
    "crane": {"load_mass": 300.0},
    "trajectory": {"kind": "cylindrical", "start": [5.0, 0.0, -5.0], "target": [-2.0, 2.0, -2.0],
                   "duration": 20.0, "accel_time": 5.0},
    "solver": {"method": "bdf4", "dt": 0.01},
    "limits": {"max_swing": 0.06, "min_tension": 100.0, "inputs": {"M_b": 900.0, "F": 60.0},
               "speeds": {"phi": 0.4}},
}  # fmt: skip


def brute_force(scenario, coarse: float = 0.01, fine: float = 1e-3) -> float:
    """The shortest feasible duration of a sweep (coarse over 14..18 s, then 1 ms), 1 ms grids."""
    crane = CraneModel.from_parameters(scenario.crane)
    flat, limits = FlatMap(crane.system), resolve_limits(scenario.limits, crane.system)
    path = scenario.trajectory.path()

    def feasible(duration: float) -> bool:
        return assess(flat, path.with_duration(duration), limits, 1e-3).feasible

    durations = np.arange(14.0, 18.0 + coarse / 2, coarse)
    first = next(d for d in durations if feasible(d))
    return next(d for d in np.arange(first - coarse, first + fine / 2, fine) if feasible(d))


def main() -> None:
    scenario = parse_scenario(SCENARIO, Path.cwd(), "maneuver1_300kg")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        profile = plan_scenario(scenario, "profile", Path(tmp) / "profile", figures=False)
        profile_wall = time.perf_counter() - start
        start = time.perf_counter()
        optimal = plan_scenario(scenario, "optimal", Path(tmp) / "optimal", figures=False)
        optimal_wall = time.perf_counter() - start
        planned = load_scenario(Path(tmp) / "optimal" / "planned.toml")
    start = time.perf_counter()
    sweep = brute_force(scenario)
    sweep_wall = time.perf_counter() - start
    t_profile, t_optimal = profile.result.duration, optimal.result.duration
    print(
        f"profile plan        {t_profile:.4f} s  (active: {profile.result.to_dict()['active_limits']})"
    )
    print(f"brute-force sweep   {sweep:.4f} s  (1 ms, {sweep_wall:.1f} s); "
          f"difference {100 * abs(t_profile - sweep) / sweep:.3f} %")  # fmt: skip
    print(f"optimal plan        {t_optimal:.4f} s  {100 * (1 - t_optimal / t_profile):.1f} % faster "
          f"(active: {optimal.result.to_dict()['active_limits']})")  # fmt: skip
    results = crane_sim.run(planned.with_overrides(method="bdf4"))
    checks = results.summary["limits"]["checks"]
    worst = max(checks.items(), key=lambda kv: kv[1]["use"])
    print(f"bdf4 run of planned.toml: worst use {100 * worst[1]['use']:.3f} % ({worst[0]}), "
          f"first violation {results.summary['limits']['first_violation']}, path error "
          f"{results.summary['errors']['max_constraint_violation_m']:.2e} m")  # fmt: skip
    crane = CraneModel.from_parameters(planned.crane)
    limits = resolve_limits(planned.limits, crane.system)
    dense = assess(FlatMap(crane.system), planned.trajectory.path(), limits, 2e-4)
    print(f"0.2 ms grid check of the optimal plan: worst use {100 * dense.worst_use:.4f} %")
    print(f"wall time: profile {profile_wall:.1f} s, optimal {optimal_wall:.1f} s "
          f"(each with its check run of planned.toml)")  # fmt: skip


if __name__ == "__main__":
    main()
