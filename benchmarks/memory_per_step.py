"""Memory a run takes per time step, against the estimate crane_sim.io.size refuses runs by.

Each case runs `crane-sim run` in a fresh process (its peak RSS, figures and recording included), once at a short and once at a long time step; the difference over the difference in
steps is the marginal cost per step, the figure the estimate must cover. Prints figures; not a
test.

    python benchmarks/memory_per_step.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

from crane_sim.io.size import BYTES_PER_STEP_INVERSE, BYTES_PER_STEP_PLANT

CASES = {
    # scenario, (coarse dt, fine dt), estimate per step
    "maneuver1_cylindrical": ((0.01, 0.0002), BYTES_PER_STEP_INVERSE),
    "wind_gust": ((0.01, 0.0002), BYTES_PER_STEP_PLANT),
}


CHILD = (
    "import resource, sys\n"
    "from crane_sim.cli import main\n"
    "code = main(sys.argv[1:])\n"
    "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
    "sys.exit(code)"
)


def peak_rss_kib(scenario: str, dt: float, out: Path) -> float:
    """Peak resident memory [KiB] of `crane-sim run SCENARIO --dt DT` in a fresh process."""
    command = [sys.executable, "-c", CHILD, "run", scenario, "--dt", str(dt), "-q"]
    child = subprocess.run([*command, "--out", str(out)], check=True, capture_output=True)
    return float(child.stderr.decode().split()[-1])


def main() -> None:
    print(f"{'scenario':<24} {'steps':>15} {'peak MiB':>17} {'KiB/step':>9} {'estimate':>9}")
    with tempfile.TemporaryDirectory() as folder:
        for scenario, ((coarse, fine), estimate) in CASES.items():
            steps = (round(20 / coarse), round(20 / fine))
            peaks = [
                peak_rss_kib(scenario, dt, Path(folder) / f"{scenario}_{dt}")
                for dt in (coarse, fine)
            ]
            per_step = (peaks[1] - peaks[0]) / (steps[1] - steps[0])
            print(
                f"{scenario:<24} {steps[0]:>6} / {steps[1]:>6} "
                f"{peaks[0] / 1024:>7.0f} / {peaks[1] / 1024:>7.0f} {per_step:>9.2f} "
                f"{estimate / 1024:>9.0f}  ({per_step * 1024 / estimate:.0%} of the estimate)"
            )


if __name__ == "__main__":
    main()
