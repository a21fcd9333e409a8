"""`crane-sim run scenarios/maneuver1_cylindrical.toml`, warm, with all its outputs, wall time.

Each run is a fresh process (as a user runs it), the compile cache warm. The project: the full
command (trajectory.csv, summary.json, figures/*.png, recording.rrd). The floor: the same command
with --no-figures --no-rerun (start-up, imports, solve, CSV and JSON). CPU time of each (user +
system of the process and its writer children) is printed too: on a 2-core machine shared with
other work, wall time depends on what else runs. Target (issue 13): <= 1.0 s wall.

    python benchmarks/bench_cli.py
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "maneuver1_cylindrical.toml"
REPEATS = 7


def timed(args: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one ``crane-sim`` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "crane_sim", *args], check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        variants = {
            "full": ["run", str(SCENARIO), "--out", f"{tmp}/full", "-q"],
            "bare": ["run", str(SCENARIO), "--out", f"{tmp}/bare", "-q", "--no-figures",
                     "--no-rerun"],
        }  # fmt: skip
        for args in variants.values():
            timed(args)  # warm: compile cache, file cache
        samples: dict[str, list[tuple[float, float]]] = {name: [] for name in variants}
        for _ in range(REPEATS):
            for name, args in variants.items():
                samples[name].append(timed(args))
    wall = {name: statistics.median(w for w, _ in runs) for name, runs in samples.items()}
    cpu = {name: statistics.median(c for _, c in runs) for name, runs in samples.items()}
    print(f"crane-sim run maneuver1_cylindrical, warm, medians of {REPEATS}")
    print(
        f"  all outputs                          {wall['full']:6.2f} s wall  {cpu['full']:6.2f} s CPU"
    )
    print(
        f"  --no-figures --no-rerun (floor)      {wall['bare']:6.2f} s wall  {cpu['bare']:6.2f} s CPU"
        f"   ratio {wall['full'] / wall['bare']:.2f}x"
    )
    print("  target: <= 1.0 s wall with all outputs")


if __name__ == "__main__":
    main()
