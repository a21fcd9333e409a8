"""Speed of the servo-constraint inverse dynamics (issue 3). Prints figures; not a test.

Maneuver 1, Δt = 0.01 (2000 steps), warm: wall time of the BDF stepper (bdf1, bdf4) and its ratio to
the closed form evaluated at the same 2001 samples in the same process; cost linear in the number
of steps (Δt = 0.001 vs 0.01); peak memory of a 200 000-step run.

    python benchmarks/bench_inverse.py
"""

from __future__ import annotations

import resource
import time

import numpy as np

from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.inverse.servo import ServoOptions, ServoSolver
from crane_sim.model.crane import CraneModel
from crane_sim.plan.paths import make_path

REPEATS = 15


def best_of(func, repeats: int = REPEATS) -> float:
    """Minimum wall time of ``repeats`` calls (after one warm-up call)."""
    func()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    crane = CraneModel.from_parameters()
    path = make_path("cylindrical", (5, 0, -5), (-2, 2, -2), 20.0, 5.0)
    flat = FlatnessSolver(crane)

    def grid(dt: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.arange(round(20.0 / dt) + 1) * dt
        return t, path.reference(t)

    t, reference = grid(0.01)
    t_fine, ref_fine = grid(0.001)
    flat_time = best_of(lambda: flat.solve(t, reference))
    print(f"closed form, 2001 samples (q, dq, ddq + RNEA):   {flat_time * 1e3:8.2f} ms  (baseline)")
    for order in (1, 4):
        solver = ServoSolver(crane.system, ServoOptions(order=order, dt=0.01))
        solve = lambda s=solver: s.solve(t, reference[0], reference[2])  # noqa: E731
        total = best_of(solve)
        result = solve()
        stepper = min(solve().wall_time for _ in range(REPEATS))
        print(
            f"bdf{order}, 2000 steps: stepper {stepper * 1e3:6.2f} ms, with rest state "
            f"{total * 1e3:6.2f} ms, ratio to closed form {total / flat_time:5.2f}x, "
            f"Newton iterations mean {result.iterations.mean():.2f} max {result.iterations.max()}"
        )
        fine = ServoSolver(crane.system, ServoOptions(order=order, dt=0.001))
        fine_time = best_of(lambda f=fine: f.solve(t_fine, ref_fine[0], ref_fine[2]), repeats=3)
        print(
            f"bdf{order}, 20000 steps (dt = 0.001): {fine_time * 1e3:7.2f} ms = "
            f"{fine_time / total:5.2f}x the 2000-step run (linear: 10x)"
        )
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t_huge, ref_huge = grid(1e-4)
    huge = ServoSolver(crane.system, ServoOptions(order=1, dt=1e-4))
    start = time.perf_counter()
    result = huge.solve(t_huge, ref_huge[0], ref_huge[2])
    elapsed = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"bdf1, {t_huge.size - 1} steps (dt = 1e-4): {elapsed:.2f} s, peak RSS {peak:.0f} MB "
        f"(before the run {before:.0f} MB); Newton iterations max {result.iterations.max()}"
    )


if __name__ == "__main__":
    main()
