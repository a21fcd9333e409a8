"""Fuzzing the scenario loader (issue 10): whatever a file holds, the answer is a valid scenario or
exit 2 with one line, never a traceback, never a hang.

Documents are generated from the schema (the tables and keys of crane_sim.io.scenario, values of
every TOML type and size: huge, tiny, subnormal, non-finite, nested, wrongly typed), plus raw text
and bytes. Each case gets a time limit; the examples are derandomised, so the suite is repeatable.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import math
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import one_error_line
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crane_sim.cli import main
from crane_sim.control.wind import GUST_KEYS, TABLE_KEYS
from crane_sim.errors import ScenarioError
from crane_sim.io import scenario as schema
from crane_sim.io.scenario import Scenario, load_scenario

SECONDS_PER_CASE = 10.0
"""A case that takes longer is a hang (a load takes about 1 ms)."""

TABLES: dict[str, tuple[str, ...]] = {
    "crane": schema.CRANE_KEYS,
    "trajectory": schema.TRAJECTORY_KEYS,
    "solver": schema.SOLVER_KEYS,
    "control": schema.CONTROL_KEYS,
    "plant": schema.PLANT_KEYS,
    "limits": schema.LIMITS_KEYS,
}
WORDS = (
    *schema.TRAJECTORY_KINDS, *schema.SOLVER_METHODS, *schema.CONTROL_MODES, "gust", "table",
    "phi", "s", "l", "M_b", "F", "M_w", "../models/crane.urdf", "/dev/null", ".", "",
)  # fmt: skip
NUMBERS = (0, 1, -1, 2, 0.5, 0.01, 5, -5, 20, 1e-320, 5e-324, 1e300, -1e300, 1e308, 2**63 - 1)


class Hang(Exception):
    """A case ran past SECONDS_PER_CASE."""


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    def expire(signum: int, frame: Any) -> None:
        raise Hang(f"a case took longer than {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


# --------------------------------------------------------------------------------------------------
# generated documents
# --------------------------------------------------------------------------------------------------

leaves = st.one_of(
    st.sampled_from(NUMBERS),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.sampled_from(WORDS),
    st.text(max_size=6),
)
points = st.lists(st.one_of(st.sampled_from(NUMBERS), st.floats(-20, 20)), min_size=3, max_size=3)
values = st.one_of(
    leaves,
    points,
    st.lists(leaves, max_size=4),
    st.lists(points, max_size=4),
    st.dictionaries(st.sampled_from(WORDS), leaves, max_size=3),
)
KEYS = (
    *(f"{table}.{key}" for table, keys in TABLES.items() for key in keys),
    *(f"plant.wind.{key}" for key in sorted({*GUST_KEYS, *TABLE_KEYS})),
    "limits.inputs.M_b", "limits.speeds.phi", "name", "description", "unknown.key",
)  # fmt: skip
WAYPOINTS = {
    "trajectory": {
        "kind": "waypoints",
        "points": [[5.0, 0.0, -5.0], [2.0, 3.0, -4.0], [-2.0, 2.0, -2.0]],
        "duration": 20.0,
        "accel_time": 5.0,
    }
}


def plain(value: Any) -> Any:
    """A scenario dict as TOML can hold it: None (the default) dropped."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value


@functools.cache
def bases() -> list[dict[str, Any]]:
    """Valid documents to mutate: the shipped scenarios, the empty one, a waypoint path."""
    out: list[dict[str, Any]] = [{}, WAYPOINTS]
    for path in sorted(schema.SCENARIOS_DIR.glob("*.toml")):
        data = load_scenario(path).to_dict()
        data.pop("source")
        out.append(plain(data))
    return out


@st.composite
def documents(draw: st.DrawFn) -> dict[str, Any]:
    """A valid document with one to three keys set to a generated value or removed."""
    doc = json.loads(json.dumps(draw(st.sampled_from(bases()))))
    for _ in range(draw(st.integers(1, 3))):
        *tables, last = draw(st.sampled_from(KEYS)).split(".")
        node = doc
        for table in tables:
            if not isinstance(node.get(table), dict):
                node[table] = {}
            node = node[table]
        if draw(st.integers(0, 7)) == 0:
            node.pop(last, None)
        else:
            node[last] = draw(values)
    return doc


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)  # inf, -inf, 1e-320 are TOML
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string (\uXXXX escapes)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def toml_text(doc: dict[str, Any]) -> str:
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in doc.items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------------
# the property
# --------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def case_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz") / "case.toml"


def loads_or_says_one_line(path: Path) -> None:
    """The loader gives a valid scenario, or a ScenarioError of one line that the CLI prints
    alone with exit 2."""
    with time_limit(SECONDS_PER_CASE):
        try:
            scenario = load_scenario(path)
        except ScenarioError as exc:
            message = str(exc)
            assert "\n" not in message and message.startswith(str(path)), message
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = main(["validate", str(path)])
            assert code == 2, err.getvalue()
            assert one_error_line(err.getvalue()) == f"error: {message}"
            return
    assert isinstance(scenario, Scenario)
    json.dumps(scenario.to_dict(), allow_nan=False)  # plain, finite numbers only


FUZZ = settings(
    max_examples=300,
    deadline=None,  # the time limit is SECONDS_PER_CASE, enforced by an alarm
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


@FUZZ
@given(doc=documents())
def test_generated_scenarios_load_or_fail_in_one_line(case_file: Path, doc: dict[str, Any]) -> None:
    case_file.write_text(toml_text(doc), encoding="utf-8")
    loads_or_says_one_line(case_file)


@settings(FUZZ, max_examples=80)
@given(data=st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode)))
def test_raw_bytes_load_or_fail_in_one_line(case_file: Path, data: bytes) -> None:
    case_file.write_bytes(data)
    loads_or_says_one_line(case_file)


def test_the_generator_reaches_valid_scenarios_and_deep_checks(case_file: Path) -> None:
    """The fuzzing is not all TOML syntax errors: some generated files are valid scenarios, and
    others fail in the value checks."""
    outcomes: list[str] = []

    @settings(FUZZ, max_examples=150)
    @given(doc=documents())
    def collect(doc: dict[str, Any]) -> None:
        case_file.write_text(toml_text(doc), encoding="utf-8")
        try:
            load_scenario(case_file)
            outcomes.append("valid")
        except ScenarioError as exc:
            outcomes.append("range" if " must be >" in str(exc) else "other")

    collect()
    assert outcomes.count("valid") >= 10 and outcomes.count("range") >= 5, outcomes
