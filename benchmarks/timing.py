"""Shared timing for the benchmarks: medians of interleaved repeats, so a noisy machine hits both sides.

Every benchmark prints the project's time next to a floor or peer measured in the same process;
``interleaved`` runs them in turns (a, b, a, b, ...) after a warm-up, so load from other processes
on the 2-core machine falls on both alike, and reports medians of the wall time and of this
process's CPU time. Under load the wall time of a call longer than a scheduler slice (a few ms)
grows more than that of a short one (it is preempted more often), so the CPU ratio is the one
that compares like with like on a shared machine; both are printed.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


class Timing(float):
    """A median wall time [s], with the median CPU time [s] of this process as ``cpu``."""

    cpu: float

    def __new__(cls, wall: float, cpu: float) -> Timing:
        value = super().__new__(cls, wall)
        value.cpu = cpu
        return value


def interleaved(functions: dict[str, Callable[[], object]], repeats: int = 9) -> dict[str, Timing]:
    """Median wall (and CPU) time [s] of each function, called in turns ``repeats`` times after a
    warm-up."""
    for function in functions.values():
        function()
    walls: dict[str, list[float]] = {name: [] for name in functions}
    cpus: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeats):
        for name, function in functions.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            function()
            walls[name].append(time.perf_counter() - start)
            cpus[name].append(time.process_time() - start_cpu)
    return {
        name: Timing(statistics.median(walls[name]), statistics.median(cpus[name]))
        for name in functions
    }


def _cpu(value: float) -> str:
    cpu = getattr(value, "cpu", None)
    return "" if cpu is None else f"  CPU {cpu * 1e3:9.2f} ms"


def _cpu_ratio(value: float, peer: float) -> str:
    cpu, peer_cpu = getattr(value, "cpu", None), getattr(peer, "cpu", None)
    return "" if cpu is None or not peer_cpu else f"  CPU ratio {cpu / peer_cpu:6.2f}x"


def report(
    title: str, project: tuple[str, float], peers: dict[str, float], target: str = ""
) -> None:
    """One line per peer: the project's time, the peer's, their ratio (and the target, if any)."""
    name, value = project
    print(title)
    print(f"  {name:48s} {value * 1e3:9.2f} ms{_cpu(value)}")
    for peer, seconds in peers.items():
        print(
            f"  {peer:48s} {seconds * 1e3:9.2f} ms{_cpu(seconds)}   ratio {value / seconds:6.2f}x"
            f"{_cpu_ratio(value, seconds)}"
        )
    if target:
        print(f"  target: {target}")
