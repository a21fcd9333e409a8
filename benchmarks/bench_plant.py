"""The plant alone: 20 s of maneuver 1 at 10 RK4 sub-steps per 10 ms step, no wind.

The project's compiled plant (crane_sim.control.simulate, open loop: the feedforward replayed)
against the Python/Pinocchio reference plant (one pin.aba per RK4 stage) and a MuJoCo rollout of
the same crane with the same step (MuJoCo's RK4, 1 ms).

    python benchmarks/bench_plant.py
"""

from __future__ import annotations

import numpy as np
from peers import mujoco_rollout
from timing import interleaved, report

import crane_sim
from crane_sim.control import hybrid
from crane_sim.control.compiled_loop import simulate
from crane_sim.control.plant import Plant, PlantOptions
from crane_sim.runner import plant_start, solve_inverse


def print_order(crane, q0: np.ndarray) -> None:
    """The order of the plant's RK4 under zero-order hold, measured on 4 s at a 0.2 s hold."""
    t = np.arange(21) * 0.2
    u = np.tile(np.array([[60.0], [8.0], [-95.0]]), t.size)
    reference = np.zeros((5, 3, t.size))

    def final(substeps: int) -> np.ndarray:
        plant = Plant(crane.system, options=PlantOptions(substeps=substeps))
        return simulate(plant, q0, t, reference, u, None).load[:, -1]

    exact = final(256)
    errors = [np.linalg.norm(final(k) - exact) for k in (1, 2, 4, 8, 16)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    print("RK4 sub-steps per 0.2 s hold 1, 2, 4, 8, 16: load error " +
          " ".join(f"{e:.1e}" for e in errors) + " m; observed orders " +
          " ".join(f"{o:.2f}" for o in orders))  # fmt: skip


def main() -> None:
    scenario = crane_sim.load_scenario("maneuver1_cylindrical")
    crane = crane_sim.CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, crane)
    q0 = plant_start(scenario, crane, sol.reference)
    plant = Plant(crane.system)

    def loop(run):
        return run(plant, q0, sol.t, sol.reference, sol.u, None)

    compiled, reference = loop(simulate), loop(hybrid.simulate_reference)
    _, mujoco_load = mujoco_rollout(crane, sol.t, sol.u, q0)
    print(
        f"agreement of the load path: compiled vs Pinocchio "
        f"{np.abs(compiled.load - reference.load).max():.1e} m, compiled vs MuJoCo "
        f"{np.abs(compiled.load - mujoco_load).max():.1e} m"
    )
    print_order(crane, q0)
    times = interleaved(
        {
            "compiled": lambda: loop(simulate),
            "mujoco": lambda: mujoco_rollout(crane, sol.t, sol.u, q0),
            "python": lambda: loop(hybrid.simulate_reference),
        },
        repeats=5,
    )
    report(
        "plant, 20 s at 10 RK4 sub-steps (2000 steps, 80 000 dynamics evaluations), medians",
        ("compiled plant (crane_sim.control.simulate)", times["compiled"]),
        {
            "MuJoCo rollout, same crane, same step (peer)": times["mujoco"],
            "Python/Pinocchio reference plant (before)": times["python"],
        },
    )


if __name__ == "__main__":
    main()
