"""Accuracy of the servo-constraint solver against the closed form (issue 3). Prints figures.

For both paper maneuvers and bdf1..bdf4 on a Δt sweep: the max relative error of u, over the
whole run and away from the phase joints of profile (6.2) (the 0.5 s after t = 0, τ0, τ − τ0
excluded), and the observed orders log2(e(Δt) / e(Δt/2)); also the max error of q.

    python benchmarks/accuracy_inverse.py
"""

from __future__ import annotations

import numpy as np

from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.inverse.servo import ServoOptions, ServoSolver
from crane_sim.model.crane import CraneModel
from crane_sim.plan.paths import make_path

STEPS = (0.04, 0.02, 0.01, 0.005)
JOINTS = (0.0, 5.0, 15.0)


def main() -> None:
    crane = CraneModel.from_parameters()
    flat = FlatnessSolver(crane)
    for kind in ("cylindrical", "line"):
        path = make_path(kind, (5, 0, -5), (-2, 2, -2), 20.0, 5.0)
        for order in (1, 2, 3, 4):
            interior, overall, q_error = [], [], 0.0
            for dt in STEPS:
                t = np.arange(round(20.0 / dt) + 1) * dt
                reference = path.reference(t)
                exact = flat.solve(t, reference)
                result = ServoSolver(crane.system, ServoOptions(order=order, dt=dt)).solve(
                    t, reference[0], reference[2]
                )
                scale = np.abs(exact.u).max(axis=1, keepdims=True)
                error = np.max(np.abs(result.u - exact.u) / scale, axis=0)
                away = np.ones(t.size, dtype=bool)
                for joint in JOINTS:
                    away &= ~((t >= joint) & (t < joint + 0.5))
                interior.append(error[away].max())
                overall.append(error.max())
                q_error = max(q_error, np.abs(crane.to_paper(result.q) - exact.q).max())
            interior_order = np.log2(np.array(interior[:-1]) / np.array(interior[1:]))
            overall_order = np.log2(np.array(overall[:-1]) / np.array(overall[1:]))
            print(
                f"{kind:11s} bdf{order}: u error away from joints "
                + " ".join(f"{e:.2e}" for e in interior)
                + f" (orders {' '.join(f'{o:.2f}' for o in interior_order)}); overall "
                + " ".join(f"{e:.2e}" for e in overall)
                + f" (orders {' '.join(f'{o:.2f}' for o in overall_order)}); max |q - q_exact| "
                f"{q_error:.1e}"
            )
    print(f"Δt sweep: {STEPS}")


if __name__ == "__main__":
    main()
