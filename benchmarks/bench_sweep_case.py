"""One closed-loop case of a study: crane_sim.run of a perturbed scenario in a warm worker.

A worker of a sweep or Monte Carlo (crane_sim.studies) calls run() once per case. The project:
run() of perturbed_offset_damping with the case's plant.trolley_damping drawn anew each time (the
compiled kernels take the model's data as parameters, so no case compiles anything). The floor:
the compiled closed loop of that case alone. Each case's figures are the sweep's business, not
timed here.

    python benchmarks/bench_sweep_case.py
"""

from __future__ import annotations

import itertools

import numpy as np
from timing import interleaved, report

import crane_sim
from crane_sim.control.compiled_loop import simulate
from crane_sim.runner import make_controller, make_plant, plant_start, solve_inverse


def main() -> None:
    base = crane_sim.load_scenario("perturbed_offset_damping")
    dampings = itertools.cycle(np.random.default_rng(7).uniform(0.0, 150.0, 64))

    def case() -> crane_sim.Scenario:
        return base.with_overrides(**{"plant.trolley_damping": float(next(dampings))})

    scenario = case()
    model = crane_sim.CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, model)
    crane, plant = make_plant(scenario)
    q0 = plant_start(scenario, crane, sol.reference)

    def loop_alone() -> None:
        simulate(plant, q0, sol.t, sol.reference, sol.u, make_controller(scenario, model, sol))

    times = interleaved({"run": lambda: crane_sim.run(case()), "loop": loop_alone}, repeats=9)
    report(
        "one closed-loop case (perturbed_offset_damping, a new plant damping each), medians",
        ("crane_sim.run(case)", times["run"]),
        {"its compiled closed loop alone (floor)": times["loop"]},
        "a 1 000-case sweep <= 3 min on 2 cores, i.e. <= 0.36 s per case per worker",
    )


if __name__ == "__main__":
    main()
