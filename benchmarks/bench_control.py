"""Latency of one hybrid-controller step (5.2) over a whole maneuver (issue 5). Prints figures.

The controller advances its inverse model one BDF step per control period; the target is
p99 <= 200 µs (2 % of the 10 ms period). Measured over maneuver 1 with the plant's measured
errors of the perturbed scenario (section 6.3), and, as a baseline in the same process, the cost
per step of the open-loop inverse solve of the same maneuver.

    python benchmarks/bench_control.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from crane_sim.inverse.servo import ServoOptions, ServoSolver
from crane_sim.io.scenario import load_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.plan.paths import make_path
from crane_sim.runner import run

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def main() -> None:
    crane = CraneModel.from_parameters()
    t = np.arange(2001) * 0.01
    reference = make_path("cylindrical", (5, 0, -5), (-2, 2, -2), 20.0, 5.0).reference(t)
    solver = ServoSolver(crane.system, ServoOptions(order=1))
    solver.solve(t, reference[0], reference[2])
    batch = min(solver.solve(t, reference[0], reference[2]).wall_time for _ in range(10))
    print(f"open-loop inverse, bdf1: {batch / 2000 * 1e6:6.1f} µs per step (baseline)")
    for name in ("perturbed_offset_damping", "wind_gust"):
        scenario = load_scenario(SCENARIOS / f"{name}.toml")
        run(scenario)  # warm: compile cache, imports
        start = time.perf_counter()
        results = run(scenario)
        wall = time.perf_counter() - start
        loop = results.summary["closed_loop"]
        step = loop["controller_step_us"]
        print(
            f"{name} (bdf{scenario.solver.bdf_order}, beta = {scenario.control.beta:g}): "
            f"controller step p50 {step['p50']:6.1f} µs, p99 {step['p99']:6.1f} µs "
            f"(p99 = {step['p99'] / 10_000 * 100:.2f} % of the 10 ms period; "
            f"{step['p50'] / (batch / 2000 * 1e6):.1f}x the batch step); "
            f"whole closed-loop run {wall:.2f} s, plant+loop {loop['loop_wall_time_s']:.2f} s"
        )


if __name__ == "__main__":
    main()
