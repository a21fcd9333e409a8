"""The cases of a sweep: grid points × samples, counted before any is built, each one validated.

Case ``g * count + s`` is grid point g (the grid's product in file order, last key fastest) with
sample s. Its id names the grid values and the sample: ``control.beta=10``, ``sample=17``,
``control.beta=10,sample=17``. Its scenario is the base scenario's
with the case's keys replaced by :func:`~crane_sim.io.scenario.override_scenario`, parsed again,
so every value meets the usual checks and messages.

A sweep above :data:`MAX_CASES` is refused before anything is built (a 1000 × 1000 grid would
otherwise build a million scenarios first) unless the caller raises the limit.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.checks import one_line
from crane_sim.errors import ScenarioError
from crane_sim.io.scenario import Scenario, override_scenario
from crane_sim.studies.spec import Sweep, format_value
from crane_sim.studies.worker import InputFigures

__all__ = [
    "MAX_CASES",
    "Case",
    "case_scenario",
    "check_size",
    "iter_cases",
    "sweep_inputs",
    "validate_cases",
]

MAX_CASES = 10_000
"""Sweeps with more cases are refused unless ``--max-cases`` (``max_cases``) allows them: about
15 minutes of closed-loop cases on 2 cores, and every case is validated before the first runs."""


@dataclass(frozen=True)
class Case:
    """One case of a sweep.

    Attributes:
        index: position in the sweep (grid_index * sample count + sample_index).
        case_id: e.g. ``control.beta=10,sample=3``.
        values: dotted key -> value for the grid keys, then the sampled keys.
        grid_index, sample_index: the grid point and the sample (None without [sample]).
    """

    index: int
    case_id: str
    values: dict[str, Any]
    grid_index: int
    sample_index: int | None


def check_size(sweep: Sweep, max_cases: int | None = None) -> int:
    """The number of cases; ScenarioError above ``max_cases`` (default MAX_CASES), nothing built."""
    limit = MAX_CASES if max_cases is None else max_cases
    count = len(sweep)
    if count > limit:
        parts = [f"{len(values)} values of {key}" for key, values in sweep.grid]
        if sweep.sample is not None:
            parts.append(f"sample.count = {sweep.sample.count}")
        raise ScenarioError(
            f"the sweep has {count:,} cases ({' × '.join(parts)}), more than the limit of "
            f"{limit:,}; pass --max-cases {count} (max_cases={count}) to run it anyway"
        )
    return count


def iter_cases(sweep: Sweep) -> Iterator[Case]:
    """Every case in order, built one at a time (the sample is drawn once, up front)."""
    samples = sweep.sample.draw() if sweep.sample is not None else [None]
    grid_keys = sweep.grid_keys
    index = 0
    for grid_index, point in enumerate(itertools.product(*(v for _, v in sweep.grid))):
        grid_part = [f"{k}={format_value(v)}" for k, v in zip(grid_keys, point, strict=True)]
        for sample_index, drawn in enumerate(samples):
            values = dict(zip(grid_keys, point, strict=True))
            parts = list(grid_part)
            if drawn is not None:
                values.update(drawn)
                parts.append(f"sample={sample_index}")
            yield Case(
                index=index,
                case_id=",".join(parts),
                values=values,
                grid_index=grid_index,
                sample_index=None if drawn is None else sample_index,
            )
            index += 1


def case_scenario(sweep: Sweep, case: Case) -> Scenario:
    """The validated scenario of ``case``.

    Raises:
        ScenarioError: a value is not allowed; the message names the case and the key
            (``case control.bta=5: unknown key control.bta ...``).
    """
    try:
        scenario = override_scenario(sweep.base, case.values, sweep.derived)
    except ScenarioError as exc:
        raise ScenarioError(f"case {case.case_id}: {one_line(str(exc))}") from exc
    return scenario


def validate_cases(sweep: Sweep, max_cases: int | None = None) -> int:
    """Check the size, then every case's scenario, and load each distinct URDF once.

    A path that exists but is no URDF (``"crane.urdf" = ["/etc/passwd"]``) is found here, not
    when its case runs. Returns the number of cases.

    Raises:
        ScenarioError: too many cases, or the first case whose values are not allowed.
    """
    from crane_sim.model.crane import CraneModel

    count = check_size(sweep, max_cases)
    first_use: dict[Path, tuple[str, Scenario]] = {}
    for case in iter_cases(sweep):
        scenario = case_scenario(sweep, case)
        first_use.setdefault(Path(scenario.crane.urdf), (case.case_id, scenario))
    for case_id, scenario in first_use.values():
        try:
            CraneModel.from_parameters(scenario.crane)
        except ScenarioError as exc:
            raise ScenarioError(f"case {case_id}: {one_line(str(exc))}") from exc
    return count


def sweep_inputs(sweep: Sweep) -> tuple[InputFigures, ...]:
    """The inputs of every crane the sweep's cases run, in order of first use (sweep.csv's input
    columns): the base scenario's crane and each one a [grid] of ``crane.*`` keys makes (the
    URDF, the load link, the input map). A [sample] draws numbers, which name no other input.

    Raises:
        ScenarioError: a crane of the grid is not valid (the message names the grid's values).
    """
    from crane_sim.model.roles import crane_roles

    keys = [key for key in sweep.grid_keys if key.startswith("crane.")]
    values = [dict(sweep.grid)[key] for key in keys]
    found: dict[InputFigures, None] = {}
    for point in itertools.product(*values):
        crane = sweep.base.crane
        if keys:
            chosen = dict(zip(keys, point, strict=True))
            try:
                crane = override_scenario(sweep.base, chosen, sweep.derived).crane
            except ScenarioError as exc:
                where = ",".join(f"{k}={format_value(v)}" for k, v in chosen.items())
                raise ScenarioError(f"grid {where}: {one_line(str(exc))}") from exc
        roles = crane_roles(crane.urdf, crane.load_link, crane.inputs)
        found.update(dict.fromkeys(InputFigures(i.name, roles.input_unit(i)) for i in roles.inputs))
    return tuple(found)
