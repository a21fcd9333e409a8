"""Bad values an attacker tried (issue 10): each is refused with one line naming key, value and rule.

Extreme finite numbers, derived gains, runs too big to fit, wind directions whose norm over- or
underflows, deeply nested TOML, numpy scalars, and Python API calls with the wrong types.
"""

from __future__ import annotations

import dataclasses
import json
import os
import typing
from pathlib import Path

import numpy as np
import pytest
from conftest import one_error_line

import crane_sim
from crane_sim.checks import BOUNDS, bounds_of
from crane_sim.cli import main
from crane_sim.control.wind import GustWind, TableWind
from crane_sim.errors import CraneSimError, ScenarioError
from crane_sim.io import size
from crane_sim.io.scenario import (
    SITE_KEYS,
    ControlSpec,
    PlantSpec,
    Scenario,
    SolverSpec,
    TrajectorySpec,
    load_scenario,
    parse_scenario,
)
from crane_sim.model.parameters import CraneParameters
from crane_sim.plan.limits import Limits
from crane_sim.studies import load_sweep

GUST = (
    'plant.wind = {{ kind = "gust", peak = {peak}, direction = {direction}, start = 5, end = 15 }}'
)


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text + "\n", encoding="utf-8")
    return path


def refused(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> str:
    """`crane-sim run` and `validate` of ``text``: exit 2, one error line, nothing written."""
    path, out = write(tmp_path, text), tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--no-rerun"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert not out.exists()
    assert main(["validate", str(path)]) == 2
    assert one_error_line(capsys.readouterr().err) == line
    return line


# --------------------------------------------------------------------------------------------------
# ranges (crane_sim.checks.BOUNDS)
# --------------------------------------------------------------------------------------------------

EXTREMES = {
    # issue 10, item 6: each passed validation, then crashed or gave inf/NaN
    "[crane]\nwinch_radius = 1e300": ("crane.winch_radius", "1e+300", ">= 0.001 and <= 10 m"),
    "[crane]\nwinch_radius = 1e-300": ("crane.winch_radius", "1e-300", ">= 0.001 and <= 10 m"),
    '[control]\nmode = "hybrid"\nbeta = 1e300': ("control.beta", "1e+300", "> 0 and <= 10000"),
    "[crane]\nbridge_damping = 1e300": ("crane.bridge_damping", "1e+300", "<= 1e+06 N·m·s"),
    "[plant]\ntrolley_damping = 1e300": ("plant.trolley_damping", "1e+300", "<= 1e+06 N·s/m"),
    'plant.wind = { kind = "table", times = [0, 1], forces = [[0, 0, 0], [0, -1e300, 0]] }': (
        "plant.wind.forces[1][1]",
        "-1e+300",
        ">= -1e+06 and <= 1e+06 N",
    ),
    GUST.format(peak="1e300", direction="[1, 0, 0]"): ("plant.wind.peak", "1e+300", "<= 1e+06 N"),
    "[trajectory]\nstart = [5, 1e300, -5]": ("trajectory.start[1]", "1e+300", "<= 10000 m"),
    "[trajectory]\nduration = 1e9": ("trajectory.duration", "1000000000.0", "<= 1e+06 s"),
    "[solver]\ntol = 1e-300": ("solver.tol", "1e-300", ">= 1e-14"),
    "[crane]\nload_mass = 1" + "0" * 400: ("crane.load_mass", "must be a finite number", ""),
}


@pytest.mark.parametrize("text", EXTREMES)
def test_extreme_values_are_refused_with_their_range(tmp_path: Path, capsys, text: str) -> None:
    key, value, rule = EXTREMES[text]
    line = refused(tmp_path, text, capsys)
    assert f"{key} must be" in line and value in line and rule in line, line


def _numeric_keys() -> list[str]:
    """Every numeric field of the scenario's dataclasses as a dotted key (``table.name.*`` for a
    table of names such as [limits.inputs])."""
    tables = {
        "crane": CraneParameters,
        "trajectory": TrajectorySpec,
        "solver": SolverSpec,
        "control": ControlSpec,
        "plant": PlantSpec,
        "plant.wind": GustWind,
        "plant.wind ": TableWind,
        "limits": Limits,
    }
    keys = []
    for table, cls in tables.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if table == "trajectory" and f.name in SITE_KEYS:
                continue  # the crane's (TrajectorySpec.on_crane), no key of the file
            hint = str(hints[f.name])
            if any(kind in hint for kind in ("float", "int")):
                star = ".*" if "Mapping" in hint else ""
                keys.append(f"{table.strip()}.{f.name}{star}")
    return keys


def test_every_numeric_key_has_a_range() -> None:
    keys = _numeric_keys()
    assert {"crane.winch_radius", "control.gamma", "plant.wind.forces", "limits.inputs.*"} <= set(
        keys
    )
    assert [key for key in keys if bounds_of(key.replace("*", "M_b")) is None] == []
    assert bounds_of("plant.wind.times[7]") is BOUNDS["plant.wind.times"]


def test_a_star_stands_for_one_name_anywhere_in_a_key(monkeypatch) -> None:
    from crane_sim.checks import Bounds

    radius = Bounds(1e-3, 10.0, "m")
    monkeypatch.setitem(BOUNDS, "crane.inputs.*.winch_radius", radius)
    assert bounds_of("crane.inputs.M_w.winch_radius") is radius
    assert bounds_of("crane.inputs.M_w.joint") is None
    assert bounds_of("crane.inputs.winch_radius") is None  # a * is exactly one name
    assert bounds_of("limits.inputs.F") is BOUNDS["limits.inputs.*"]


def test_a_table_of_names_takes_its_range_from_a_star_entry(monkeypatch) -> None:
    from crane_sim.checks import Bounds, number

    monkeypatch.setitem(BOUNDS, "limits.inputs.*", Bounds(0.0, 5e3, "N or N·m", low_open=True))
    assert number(250, "limits.inputs.F") == 250.0
    with pytest.raises(
        ScenarioError, match=r"limits\.inputs\.M_b must be > 0 and <= 5000 N or N·m"
    ):
        number(-1, "limits.inputs.M_b")


def test_derived_gains_are_checked(tmp_path: Path, capsys) -> None:
    # γ = α β / 32 from two values in range, but itself beyond control.gamma's range
    line = refused(tmp_path, '[control]\nmode = "hybrid"\nalpha = 1000\nbeta = 1e4', capsys)
    assert "control.gamma = 312500 (from α β / 32, α = 1000, β = 10000)" in line
    assert "<= 100000 1/s³" in line
    # γ > α β: the error dynamics c''' + α c'' + β c' + γ c = 0 are unstable (Routh-Hurwitz)
    line = refused(tmp_path, '[control]\nmode = "hybrid"\nalpha = 1\nbeta = 10\ngamma = 11', capsys)
    assert "control.gamma = 11 must be <= control.alpha × control.beta = 10" in line
    assert ControlSpec(beta=10, alpha=1, gamma=10).gains == (1.0, 10.0, 10.0)  # marginal: allowed
    assert ControlSpec(beta=10, alpha=0, gamma=0).gains == (0.0, 10.0, 0.0)


def test_the_winch_on_the_hoist_is_checked(tmp_path: Path, capsys) -> None:
    """J_w / r_w² is what the hoist coordinate l feels, bounded; the damping of l is given on l."""
    line = refused(tmp_path, "[crane]\nwinch_radius = 0.001\nwinch_inertia = 100", capsys)
    assert "crane.winch_inertia / crane.winch_radius² = 1e+08" in line and "<= 1e+07 kg" in line
    line = refused(tmp_path, "[plant]\nhoist_damping_Ns_per_m = 1e8", capsys)
    assert "plant.hoist_damping_Ns_per_m must be >= 0 and <= 1e+07 N·s/m, got 100000000.0" in line


@pytest.mark.parametrize("table", ["crane", "plant"])
def test_the_ambiguous_winch_damping_key_names_its_successor(
    tmp_path: Path, table: str, capsys
) -> None:
    line = refused(tmp_path, f"[{table}]\nwinch_damping = 15", capsys)
    assert f"{table}.winch_damping (= 15) is no longer a key" in line
    assert f"{table}.hoist_damping_Ns_per_m in N·s/m" in line and "1500 N·s/m" in line


EDGES = {
    "crane.winch_radius": (0.001, "flat"),
    "crane.load_mass": (1e6, "flat"),
    "crane.gravity": (0.1, "flat"),
    "control.beta": (1e4, "bdf1"),
    "plant.bridge_damping": (1e6, "bdf1"),
}


@pytest.mark.parametrize("key", EDGES)
def test_values_at_the_edge_of_a_range_run_or_fail_with_a_message(key: str) -> None:
    """Inside the range the run ends in Results with a finite summary, or one CraneSimError."""
    value, method = EDGES[key]
    table, name = key.split(".")
    data: dict[str, typing.Any] = {table: {name: value}, "solver": {"method": method, "dt": 0.1}}
    if table in ("control", "plant"):
        data["control"] = {"mode": "hybrid", **data.get("control", {})}
    scenario = parse_scenario(data, Path.cwd(), "edge")
    try:
        results = crane_sim.run(scenario)
    except CraneSimError as exc:
        assert "\n" not in str(exc)
        return
    json.dumps(results.summary, allow_nan=False)
    assert np.isfinite(results.table()).all()


# --------------------------------------------------------------------------------------------------
# runs that cannot fit (issue 10, item 3)
# --------------------------------------------------------------------------------------------------

TOO_BIG = {
    "[solver]\ndt = 1e-7": ("2e+08 time steps", "about 763 GiB"),
    "[trajectory]\nduration = 1e6\naccel_time = 5": ("1e+08 time steps", "about 381 GiB"),
    "[solver]\ndt = 1e-300": ("2e+301 time steps", "EiB"),
    "[solver]\ndt = 5e-324": ("more than 1e308 time steps", "more memory than any machine has"),
    '[solver]\ndt = 1e-5\n[control]\nmode = "hybrid"': ("2000000 time steps", "9.54 GiB"),
}


@pytest.mark.parametrize("text", TOO_BIG)
def test_runs_that_cannot_fit_are_refused_up_front(tmp_path: Path, capsys, text: str) -> None:
    steps, memory = TOO_BIG[text]
    line = refused(tmp_path, text, capsys)
    assert "trajectory.duration = " in line and "solver.dt = " in line
    assert steps in line and memory in line and "memory budget of 4 GiB" in line


def test_the_step_override_is_checked_too(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    scenario = Path(crane_sim.__file__).parents[1] / "scenarios" / "maneuver2_line.toml"
    assert main(["run", str(scenario), "--dt", "1e-7", "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "with --dt 1e-07" in line and "2e+08 time steps" in line
    assert not out.exists()


def test_the_memory_budget_can_be_set(monkeypatch) -> None:
    paper = 2000 * size.BYTES_PER_STEP_INVERSE  # maneuver 1: 2000 steps
    monkeypatch.setenv(size.BUDGET_VARIABLE, str(paper - 1))
    with pytest.raises(ScenarioError, match=r"2000 time steps .* budget of 7.81 MiB"):
        Scenario()
    monkeypatch.setenv(size.BUDGET_VARIABLE, f"{paper / 2**20}MiB")
    assert Scenario().solver.dt == 0.01
    monkeypatch.setenv(size.BUDGET_VARIABLE, "32 GiB")
    assert Scenario(solver=SolverSpec(dt=1e-5)).solver.dt == 1e-5  # 2e6 steps, 7.6 GiB
    monkeypatch.setenv(size.BUDGET_VARIABLE, "lots")
    with pytest.raises(ScenarioError, match="CRANE_SIM_MEMORY_BUDGET = 'lots' is not a memory"):
        Scenario()


# --------------------------------------------------------------------------------------------------
# wind direction (issue 10, item 4)
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("direction", "unit"),
    [
        ([1e308, 1e308, 0], [2**-0.5, 2**-0.5, 0]),  # the norm overflowed: no wind at all
        ([1e-320, 0, 0], [1, 0, 0]),  # the norm underflowed: NaN wind, JSON traceback
        ([-3e-310, 4e-310, 0], [-0.6, 0.8, 0]),
    ],
)
def test_a_wind_direction_is_normalised_without_over_or_underflow(direction, unit) -> None:
    gust = GustWind(peak=100.0, direction=direction, start=5.0, end=15.0)
    np.testing.assert_allclose(gust.unit, unit, rtol=1e-15, atol=1e-16)
    np.testing.assert_allclose(gust.force(10.0)[:, 0], 100.0 * np.asarray(unit), rtol=1e-14)


def test_a_run_with_a_huge_or_tiny_direction_equals_the_unit_one() -> None:
    def loop(direction: str) -> crane_sim.Results:
        text = f'{GUST.format(peak=10, direction=direction)}\n[solver]\nmethod = "flat"\ndt = 0.1'
        return crane_sim.run(parse_scenario(_toml(text), Path.cwd(), "wind"))

    unit = loop("[-1, 0, 0]")
    assert np.abs(unit["ex"]).max() > 1e-3  # the wind moves the load
    for direction in ("[-1e308, 0, 0]", "[-1e-320, 0, 0]"):
        np.testing.assert_array_equal(loop(direction).table(), unit.table())
    diagonal = loop("[1e308, 1e308, 0]")
    assert np.abs(diagonal["ey"]).max() > 1e-3


def _toml(text: str) -> dict[str, typing.Any]:
    import tomllib

    return tomllib.loads(text)


# --------------------------------------------------------------------------------------------------
# deeply nested TOML (issue 10, item 10)
# --------------------------------------------------------------------------------------------------

NESTED = {
    "5000 nested arrays": "x = " + "[" * 5000 + "]" * 5000,
    "2000 nested inline tables": "x = " + "{a = " * 2000 + "1" + "}" * 2000,
    "300 nested arrays as a key's value": "[trajectory]\nstart = " + "[" * 300 + "]" * 300,
    "5000 dotted keys": ".".join(["a"] * 5000) + " = 1",
}


@pytest.mark.parametrize("case", NESTED)
def test_deeply_nested_toml_is_one_line(tmp_path: Path, capsys, case: str) -> None:
    line = refused(tmp_path, NESTED[case], capsys)
    assert "nest at most 16 levels" in line and len(line) < 300


def test_a_deeply_nested_sweep_file_is_one_line(tmp_path: Path) -> None:
    path = write(tmp_path, "[grid]\n" + '"control.beta" = ' + "[" * 3000 + "]" * 3000, "s.toml")
    with pytest.raises(ScenarioError, match="nest at most 16 levels"):
        load_sweep(path)


# --------------------------------------------------------------------------------------------------
# the Python API: numpy scalars, wrong types
# --------------------------------------------------------------------------------------------------


def test_numpy_scalars_are_numbers() -> None:
    def scenario(f, i) -> Scenario:
        return Scenario(
            crane=CraneParameters(load_mass=f(50), winch_radius=f(0.1)),
            trajectory=TrajectorySpec(duration=i(20), start=np.array([5, 0, -5], dtype=f)),
            solver=SolverSpec(dt=f(0.01), max_iter=i(30)),
            control=ControlSpec(mode="hybrid", beta=f(10)),
            plant=PlantSpec(
                trolley_damping=i(75),
                wind=TableWind(times=np.array([0, 1], dtype=f), forces=[[f(1), 0, 0]] * 2),
            ),
        )

    plain = scenario(float, int).to_dict()
    for f, i in ((np.float32, np.int64), (np.float64, np.int32), (np.float16, np.uint8)):
        assert scenario(f, i).to_dict() == plain
        json.dumps(scenario(f, i).to_dict())
    assert Scenario().with_overrides(dt=np.float32(0.005)).solver.dt == 0.005
    with pytest.raises(ScenarioError, match=r"solver\.max_iter must be an integer"):
        SolverSpec(max_iter=np.bool_(True))
    with pytest.raises(ScenarioError, match=r"crane\.load_mass must be a number"):
        CraneParameters(load_mass=np.bool_(True))


@pytest.mark.parametrize(
    ("part", "value"),
    [("crane", "x"), ("trajectory", None), ("solver", {"dt": 0.01}), ("control", 3), ("plant", [])],
)
def test_scenario_parts_must_have_their_types(part: str, value: typing.Any) -> None:
    with pytest.raises(ScenarioError, match=rf"Scenario\({part}=\.\.\.\) must be a "):
        Scenario(**{part: value})


def test_run_needs_a_scenario() -> None:
    for value in (None, "scenarios/maneuver1_cylindrical.toml", {}):
        with pytest.raises(ScenarioError, match=r"run\(\) needs a Scenario.*load_scenario"):
            crane_sim.run(value)  # type: ignore[arg-type]


def test_a_scenario_file_that_is_not_a_file_is_named_for_what_it_is(tmp_path: Path, capsys) -> None:
    """/dev/null was 'scenario file not found'; a named pipe must not block the reader."""
    pipe = tmp_path / "pipe.toml"
    os.mkfifo(pipe)
    for path, kind in (("/dev/null", "a character device"), (pipe, "a named pipe")):
        assert main(["validate", str(path)]) == 2
        assert f"{path} is {kind}, not a scenario file" in one_error_line(capsys.readouterr().err)
    for value in (None, 42):
        with pytest.raises(ScenarioError, match="a scenario is a file's path or a shipped"):
            load_scenario(value)  # type: ignore[arg-type]


def test_loader_messages_start_with_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, "[crane]\nwinch_radius = 1e300")
    with pytest.raises(ScenarioError, match=rf"^{tmp_path}/case.toml: crane.winch_radius"):
        load_scenario(path)
