"""MuJoCo vs Pinocchio cross-check: agreement figures and replay speed. Prints figures; not a test.

Maneuver 1 (bdf1, Δt = 0.01, 20 s) feedforward replayed open loop in both engines from the rest
state, 10 RK4 sub-steps per control step; M(q)/bias/acceleration agreement on 100 random states.

    python benchmarks/bench_crosscheck.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import crane_sim
from crane_sim.control import mujoco_check
from crane_sim.inverse.servo import ServoEquations
from crane_sim.model.crane import CraneModel
from crane_sim.runner import solve_inverse

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "maneuver1_cylindrical.toml"


def main() -> None:
    scenario = crane_sim.load_scenario(SCENARIO)
    crane = CraneModel.from_parameters(scenario.crane)
    start = time.perf_counter()
    model = mujoco_check.mujoco_model(crane)
    print(
        f"MuJoCo model from the URDF: {(time.perf_counter() - start) * 1e3:.1f} ms, nv {model.nv}"
    )
    print(f"dynamics agreement, 100 states: {mujoco_check.dynamics_agreement(crane, count=100)}")
    solution = solve_inverse(scenario, crane)
    q0 = ServoEquations(crane.system).rest_state(np.array(scenario.trajectory.start))
    q0 = q0[: crane.system.nv]
    reference = solution.reference[0]
    loads = {}
    for substeps in (10, 20):
        for name, replay in (
            ("mujoco", mujoco_check.replay_open_loop_mujoco),
            ("pinocchio", mujoco_check.replay_open_loop_pinocchio),
        ):
            start = time.perf_counter()
            _, load = replay(crane, solution.t, solution.u, q0, substeps=substeps)
            wall = time.perf_counter() - start
            loads[name, substeps] = load
            drift = np.linalg.norm(load - reference, axis=0)
            print(
                f"{name:9s} {substeps:2d} sub-steps: {wall:6.3f} s, drift from reference "
                f"max {drift.max() * 1e3:.4f} mm (t = {solution.t[drift.argmax()]:.2f} s), "
                f"final {drift[-1] * 1e3:.4f} mm"
            )
        gap = np.linalg.norm(loads["mujoco", substeps] - loads["pinocchio", substeps], axis=0)
        print(f"engines' load paths, {substeps} sub-steps: max difference {gap.max():.3g} m")


if __name__ == "__main__":
    main()
