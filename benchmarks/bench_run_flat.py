"""`crane_sim.run` of maneuver 1 by the closed form (flat, Δt = 0.01) against a numpy closed form.

The peer (benchmarks/peers.py) computes the same q, q̇, q̈ and u, vectorised in numpy with exact
jet derivatives and the point masses' Newton laws, and nothing else: no feasibility checks, no
diagnostics, no reactions, no results. Target (issue 13): run() <= 5x the peer.

    python benchmarks/bench_run_flat.py
"""

from __future__ import annotations

from peers import RotaryConstants, numpy_closed_form
from timing import interleaved, report

import crane_sim
from crane_sim.model.crane import CraneModel
from crane_sim.runner import reference_path


def main() -> None:
    scenario = crane_sim.load_scenario("maneuver1_cylindrical").with_overrides(method="flat")
    _, reference = reference_path(scenario)
    constants = RotaryConstants.of(CraneModel.from_parameters(scenario.crane))
    times = interleaved(
        {
            "run": lambda: crane_sim.run(scenario),
            "numpy": lambda: numpy_closed_form(reference, constants),
        },
        repeats=51,
    )
    report(
        "run() flat, maneuver 1, 2001 samples, medians",
        ("crane_sim.run(maneuver1_cylindrical, flat)", times["run"]),
        {"numpy closed form with analytic u (peer)": times["numpy"]},
        "<= 5x the numpy closed form",
    )


if __name__ == "__main__":
    main()
