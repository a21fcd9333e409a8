"""Shared timing for the benchmarks: medians of interleaved repeats, so a noisy machine hits both sides.

Every benchmark prints the project's time next to a floor or peer measured in the same process;
``interleaved`` runs them in turns (a, b, a, b, ...) after a warm-up, so load from other processes
on the 2-core machine falls on both alike, and reports medians.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def interleaved(functions: dict[str, Callable[[], object]], repeats: int = 9) -> dict[str, float]:
    """Median wall time [s] of each function, called in turns ``repeats`` times after a warm-up."""
    for function in functions.values():
        function()
    times: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeats):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in times.items()}


def report(
    title: str, project: tuple[str, float], peers: dict[str, float], target: str = ""
) -> None:
    """One line per peer: the project's time, the peer's, their ratio (and the target, if any)."""
    name, value = project
    print(title)
    print(f"  {name:48s} {value * 1e3:9.2f} ms")
    for peer, seconds in peers.items():
        print(f"  {peer:48s} {seconds * 1e3:9.2f} ms   ratio {value / seconds:6.2f}x")
    if target:
        print(f"  target: {target}")
