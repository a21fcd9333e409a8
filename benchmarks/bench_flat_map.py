"""`FlatMap.solve` (the planners' flatness map: q, q̇, q̈, u, tension, swing) against the closed form.

The planners evaluate the flat map on every grid they check (the profile planner's bisection, every
dense 1 ms check, the optimal planner's rounds): maneuver 1 with the 300 kg load of
benchmarks/plan_maneuver1.py on the dense 1 ms grid (20 001 samples), from the rest guess (a first
check) and from the poses of the same grid (the next check of a bisection). The peer is
`FlatnessSolver.solve` on the same grid: the compiled closed form (C flat track and RNEA) computing
the same q, q̇, q̈ and u.

    python benchmarks/bench_flat_map.py
"""

from __future__ import annotations

import numpy as np
from timing import interleaved, report

from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.model.crane import CraneModel
from crane_sim.model.parameters import CraneParameters
from crane_sim.plan.assess import grid
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.paths import make_path
from crane_sim.plan.profile_planner import DENSE_STEP


def main() -> None:
    crane = CraneModel.from_parameters(CraneParameters(load_mass=300.0))
    path = make_path("cylindrical", (5.0, 0.0, -5.0), (-2.0, 2.0, -2.0), 20.0, 5.0)
    t = grid(path.duration, DENSE_STEP)
    reference = path.reference(t)
    flat, closed_form = FlatMap(crane.system), FlatnessSolver(crane)
    warm = flat.solve(reference, t)
    exact = closed_form.solve(t, reference)
    worst = np.abs(crane.to_paper(warm.q) - exact.q).max()
    print(f"flat map against the closed form: max |Δq| {worst:.1e} on {t.size} samples")
    times = interleaved(
        {
            "cold": lambda: flat.solve(reference, t),
            "warm": lambda: flat.solve(reference, t, warm.q),
            "closed form": lambda: closed_form.solve(t, reference),
        },
        repeats=9,
    )
    for label in ("cold", "warm"):
        report(
            f"flat map at {t.size} samples (maneuver 1, 300 kg, 1 ms grid), {label} start, medians",
            (f"FlatMap.solve ({label})", times[label]),
            {"FlatnessSolver.solve (peer: compiled closed form)": times["closed form"]},
        )


if __name__ == "__main__":
    main()
