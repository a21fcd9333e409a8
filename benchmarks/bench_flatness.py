"""`FlatnessSolver.motion` (q, q̇, q̈ of the closed form at 2001 samples) against numpy.

The peer is the same closed form in numpy with exact jet derivatives (benchmarks/peers.py).

    python benchmarks/bench_flatness.py
"""

from __future__ import annotations

from peers import RotaryConstants, numpy_closed_form
from timing import interleaved, report

import crane_sim
from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.model.crane import CraneModel
from crane_sim.runner import reference_path


def main() -> None:
    scenario = crane_sim.load_scenario("maneuver1_cylindrical")
    t, reference = reference_path(scenario)
    crane = CraneModel.from_parameters(scenario.crane)
    solver = FlatnessSolver(crane)
    constants = RotaryConstants.of(crane)
    times = interleaved(
        {
            "motion": lambda: solver.motion(t, reference),
            "numpy": lambda: numpy_closed_form(reference, constants),
        },
        repeats=15,
    )
    report(
        "closed form q, dq, ddq at 2001 samples (maneuver 1), medians",
        ("FlatnessSolver.motion", times["motion"]),
        {"numpy closed form, jets (peer; also computes u)": times["numpy"]},
    )


if __name__ == "__main__":
    main()
