"""`crane_sim.run` of maneuver 1 by backward Euler (bdf1, Δt = 0.01) against the stepper alone.

The stepper alone is the floor: the compiled BDF Newton loop over the same 2000 steps, started
from the same rest state (ServoSolver.solve minus nothing but the run's own bookkeeping).
Target (issue 13): run() <= 1.5x the stepper alone.

    python benchmarks/bench_run_bdf.py
"""

from __future__ import annotations

from timing import interleaved, report

import crane_sim
from crane_sim.inverse.servo import BDF_COEFFICIENTS, ServoOptions, ServoSolver
from crane_sim.model.crane import CraneModel
from crane_sim.runner import reference_path


def main() -> None:
    scenario = crane_sim.load_scenario("maneuver1_cylindrical")
    crane = CraneModel.from_parameters(scenario.crane)
    t, reference = reference_path(scenario)
    solver = ServoSolver(crane.system, ServoOptions(order=1, dt=scenario.solver.dt))
    z0 = solver.equations.rest_state(reference[0][:, 0])

    def stepper_alone() -> None:
        import numpy as np

        eq = solver.equations
        z = np.empty((t.size, eq.n_z))
        z[0] = z0
        ref = np.zeros((t.size - 1, eq.n_ref))
        ref[:, 0:3], ref[:, 3:6] = reference[0][:, 1:].T, reference[2][:, 1:].T
        hist = np.tile(z0[: eq.n], (1, 1)), np.tile(z0[eq.n : 2 * eq.n], (1, 1))
        eq.stepper.run(BDF_COEFFICIENTS[1], solver.options.dt, ref, solver.newton_weights,
                       solver.options.tol, solver.options.max_iter, None, z, *hist)  # fmt: skip

    times = interleaved(
        {"run": lambda: crane_sim.run(scenario), "stepper": stepper_alone}, repeats=31
    )
    report(
        "run() bdf1, maneuver 1, dt = 0.01 (2000 steps), medians",
        ("crane_sim.run(maneuver1_cylindrical)", times["run"]),
        {"the stepper alone (floor)": times["stepper"]},
        "<= 1.5x the stepper alone",
    )


if __name__ == "__main__":
    main()
