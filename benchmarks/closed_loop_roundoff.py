"""How far a closed loop's inputs move under round-off: the floor of "results unchanged to 1e-9".

For each closed-loop scenario given (default wind_gust and perturbed_offset_damping), the largest
difference of each input, as a fraction of its peak, between

- the compiled loop and the Python/Pinocchio reference loop (what compare_baseline.py sees);
- the reference loop and itself started one ulp away (q0 × (1 + 2⁻⁵²)): its own round-off floor;
- the reference loop and itself with the controller's Newton converged further (tol 1e-13):
  whether the difference is the Newton tolerance;
- the compiled loop and itself at tol 1e-13, and the two loops both at tol 1e-13.

If the first is of the size of the second, and tightening the tolerance leaves both, the compiled
loop differs from the reference by the reference's own round-off, not by a discrepancy.

    python benchmarks/closed_loop_roundoff.py [SCENARIO ...]
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

import crane_sim
from crane_sim.control import hybrid
from crane_sim.control.compiled_loop import simulate
from crane_sim.runner import make_controller, make_plant, plant_start, solve_inverse

TIGHT_TOL = 1e-13


def report(name: str) -> None:
    """Print the differences of the scenario ``name``."""
    scenario = crane_sim.load_scenario(name)
    model = crane_sim.CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, model)
    crane, plant = make_plant(scenario)
    q0 = plant_start(scenario, crane, sol.reference)

    def loop(run, tol=scenario.solver.tol, start=q0):
        tuned = replace(scenario, solver=replace(scenario.solver, tol=tol))
        controller = make_controller(tuned, model, sol)
        return run(plant, start, sol.t, sol.reference, sol.u, controller).u

    reference, compiled = loop(hybrid.simulate_reference), loop(simulate)
    peak = np.abs(reference).max(axis=1)
    runs = {
        "reference, started one ulp away": loop(
            hybrid.simulate_reference, start=q0 * (1 + 2.0**-52)
        ),
        f"reference, Newton tol {TIGHT_TOL:g}": loop(hybrid.simulate_reference, TIGHT_TOL),
    }
    compiled_tight = loop(simulate, TIGHT_TOL)
    inputs = plant.system.input_names
    print(f"{name}: largest |difference| / peak of each input ({', '.join(inputs)})")
    rows = [("compiled vs reference", compiled, reference)]
    rows += [(f"{label} vs reference", u, reference) for label, u in runs.items()]
    rows += [
        (f"compiled at tol {TIGHT_TOL:g} vs compiled", compiled_tight, compiled),
        (
            f"compiled vs reference, both at tol {TIGHT_TOL:g}",
            compiled_tight,
            runs[f"reference, Newton tol {TIGHT_TOL:g}"],
        ),
    ]
    for label, a, b in rows:
        shares = np.abs(a - b).max(axis=1) / peak
        print(f"  {label:52s} " + "  ".join(f"{x:.2e}" for x in shares))


def main(names: list[str]) -> None:
    for name in names or ["wind_gust", "perturbed_offset_damping"]:
        report(name)


if __name__ == "__main__":
    main(sys.argv[1:])
