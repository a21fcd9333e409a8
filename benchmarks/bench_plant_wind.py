"""The wind_gust closed loop with its gust against the same loop without wind (compiled, 20 s).

The wind is a table at the RK4 stage times from one vectorised call, so it should cost little
beyond the force term; the Python reference loop, which calls the wind per RK4 stage, is shown
for comparison. (Closed loop: in open loop the gust pushes the trolley off its girder.)

    python benchmarks/bench_plant_wind.py
"""

from __future__ import annotations

from timing import interleaved, report

import crane_sim
from crane_sim.control import hybrid
from crane_sim.control.compiled_loop import simulate
from crane_sim.control.plant import Plant
from crane_sim.runner import make_controller, plant_crane, plant_start, solve_inverse


def main() -> None:
    scenario = crane_sim.load_scenario("wind_gust")
    model = crane_sim.CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, model)
    crane = plant_crane(scenario)
    q0 = plant_start(scenario, crane, sol.reference)
    windy, calm = Plant(crane.system, scenario.plant.wind.force), Plant(crane.system)

    def loop(run, plant):
        return lambda: run(
            plant, q0, sol.t, sol.reference, sol.u, make_controller(scenario, model, sol)
        )

    times = interleaved(
        {
            "wind": loop(simulate, windy),
            "calm": loop(simulate, calm),
            "python wind": loop(hybrid.simulate_reference, windy),
        },
        repeats=5,
    )
    report(
        "wind_gust closed loop, 20 s at 10 RK4 sub-steps, medians",
        ("compiled loop with the gust", times["wind"]),
        {
            "compiled loop without wind (floor)": times["calm"],
            "Python/Pinocchio loop with the gust (before)": times["python wind"],
        },
    )


if __name__ == "__main__":
    main()
