"""How big a run is, estimated before anything is allocated: time steps and memory.

A run keeps every sample of its time grid t_i = i Δt (states, inputs, load path, reactions, the
CSV table, figures and recording), so its memory grows with the number of steps
N = trajectory.duration / solver.dt. A run whose estimate exceeds the memory budget is refused up
front (exit 2) instead of climbing for minutes towards an out-of-memory kill.

The per-step figures cover the measured marginal cost with margin (``python
benchmarks/memory_per_step.py``: peak RSS of `crane-sim run` with figures and recording at 2000
and 100 000 steps): 2.5 KiB per step for the inverse dynamics alone (maneuver 1), 2.8 KiB per
step with a plant under hybrid control (the wind gust), on top of about 300 MiB that any run
takes. The budget defaults to 4 GiB and is set with the environment variable
``CRANE_SIM_MEMORY_BUDGET`` (bytes, or with a unit: ``16GiB``, ``500MB``).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass

from crane_sim.errors import ScenarioError

BYTES_PER_STEP_INVERSE = 4 * 2**10
"""Memory estimate per time step of a run without a plant (inverse dynamics only) [bytes]."""
BYTES_PER_STEP_PLANT = 5 * 2**10
"""Memory estimate per time step of a run with a plant (open or closed loop) [bytes]."""
DEFAULT_MEMORY_BUDGET = 4 * 2**30
"""Largest memory estimate a run may have unless ``CRANE_SIM_MEMORY_BUDGET`` says otherwise."""
BUDGET_VARIABLE = "CRANE_SIM_MEMORY_BUDGET"

_UNITS = {
    "": 1,
    "b": 1,
    "k": 10**3,
    "kb": 10**3,
    "kib": 2**10,
    "m": 10**6,
    "mb": 10**6,
    "mib": 2**20,
    "g": 10**9,
    "gb": 10**9,
    "gib": 2**30,
    "t": 10**12,
    "tb": 10**12,
    "tib": 2**40,
}


@dataclass(frozen=True)
class RunSize:
    """The estimated size of a run.

    Attributes:
        steps: N = duration / Δt (a float: it may be far beyond any integer worth allocating).
        bytes: the memory estimate N × bytes per step.
    """

    steps: float
    bytes: float


def memory_budget() -> float:
    """The memory budget [bytes]: ``CRANE_SIM_MEMORY_BUDGET`` if set, else 4 GiB."""
    text = os.environ.get(BUDGET_VARIABLE, "").strip()
    if not text:
        return DEFAULT_MEMORY_BUDGET
    match = re.fullmatch(r"([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]*)", text)
    unit = match and _UNITS.get(match.group(2).lower())
    budget = float(match.group(1)) * unit if match and unit else math.nan
    if not (budget > 0 and math.isfinite(budget)):
        raise ScenarioError(
            f"{BUDGET_VARIABLE} = {text!r} is not a memory size: give bytes or a number with a "
            "unit (KiB, MiB, GiB, TiB or kB, MB, GB, TB), e.g. 16GiB"
        )
    return budget


def estimate(duration: float, dt: float, with_plant: bool) -> RunSize:
    """Steps and memory of a run over ``duration`` with step ``dt`` (both > 0, finite)."""
    steps = duration / dt  # inf for a dt near the smallest float: refused below
    per_step = BYTES_PER_STEP_PLANT if with_plant else BYTES_PER_STEP_INVERSE
    return RunSize(steps=steps, bytes=steps * per_step)


def human_bytes(size: float) -> str:
    """``size`` in B, KiB, MiB, GiB, TiB, PiB or EiB (3 significant digits)."""
    for power, unit in enumerate(("B", "KiB", "MiB", "GiB", "TiB", "PiB")):
        if size < 1024.0 ** (power + 1):
            return f"{size / 1024.0**power:.3g} {unit}"
    return f"{size / 1024.0**6:.3g} EiB"


def check_size(duration: float, dt: float, with_plant: bool) -> RunSize:
    """The run's :class:`RunSize`; ScenarioError naming both keys if it exceeds the budget."""
    size = estimate(duration, dt, with_plant)
    budget = memory_budget()
    if size.bytes <= budget:
        return size
    if not math.isfinite(size.steps):
        steps = "more than 1e308"
    else:
        steps = f"{size.steps:.0f}" if size.steps < 1e7 else f"{size.steps:.3g}"
    need = (
        f"needs about {human_bytes(size.bytes)} of memory"
        if math.isfinite(size.bytes)
        else "needs more memory than any machine has"
    )
    per_step = BYTES_PER_STEP_PLANT if with_plant else BYTES_PER_STEP_INVERSE
    raise ScenarioError(
        f"trajectory.duration = {duration:g} s with solver.dt = {dt:g} s is {steps} time steps and "
        f"{need} ({per_step // 1024} KiB per step), above the memory budget of "
        f"{human_bytes(budget)}: use a larger solver.dt or a shorter trajectory.duration "
        f"(the budget is set with {BUDGET_VARIABLE}, e.g. {BUDGET_VARIABLE}=16GiB)"
    )
