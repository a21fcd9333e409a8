"""Scenario schema: shipped files, paper defaults, wind models and one test per user mistake."""

from __future__ import annotations

import json
import math
from dataclasses import FrozenInstanceError
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crane_sim.control.wind import GustWind, TableWind
from crane_sim.errors import CraneSimError, ScenarioError
from crane_sim.io.scenario import (
    ControlSpec,
    PlantSpec,
    Scenario,
    SolverSpec,
    TrajectorySpec,
    load_scenario,
    parse_scenario,
)
from crane_sim.model.crane import CraneModel
from crane_sim.model.parameters import DEFAULT_URDF, CraneParameters

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def error_of(tmp_path: Path, text: str) -> str:
    """Load ``text`` as a scenario file; return the (one-line) ScenarioError message."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(tmp_path / "case.toml"))
    return message


# --------------------------------------------------------------------------------------------------
# shipped scenarios and paper defaults
# --------------------------------------------------------------------------------------------------


def test_the_four_paper_scenarios_are_shipped() -> None:
    names = {p.stem for p in SCENARIOS}
    assert {
        "maneuver1_cylindrical",
        "maneuver2_line",
        "perturbed_offset_damping",
        "wind_gust",
    } <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_shipped_scenario_loads(path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.name == path.stem
    assert scenario.description and "\n" not in scenario.description
    assert "section" in scenario.description.lower()
    assert scenario.source == path.resolve()
    assert scenario.crane.urdf.parent.samefile(DEFAULT_URDF.parent)  # a shipped crane
    json.dumps(scenario.to_dict())


def test_shipped_scenarios_hold_the_paper_data() -> None:
    m1 = load_scenario(REPO / "scenarios" / "maneuver1_cylindrical.toml")
    m2 = load_scenario(REPO / "scenarios" / "maneuver2_line.toml")
    paper = CraneParameters()
    for s in (m1, m2):
        assert s.crane == paper
        assert s.solver == SolverSpec(method="bdf1", dt=0.01)
        assert s.control is None and s.plant is None
    assert m1.trajectory == TrajectorySpec()
    assert m2.trajectory == TrajectorySpec(kind="line")

    perturbed = load_scenario(REPO / "scenarios" / "perturbed_offset_damping.toml")
    assert perturbed.trajectory == TrajectorySpec()
    assert perturbed.control == ControlSpec(mode="hybrid", beta=10.0)
    assert perturbed.closed_loop
    assert perturbed.plant is not None
    assert perturbed.plant.initial_offset == (0.0, 0.0, 0.5)
    assert perturbed.plant.overrides() == {"trolley_damping": 75.0, "hoist_damping_Ns_per_m": 15.0}
    assert perturbed.plant.wind is None

    wind = load_scenario(REPO / "scenarios" / "wind_gust.toml")
    assert wind.trajectory.kind == "line"
    assert wind.control == ControlSpec(mode="hybrid", beta=30.0)
    assert wind.plant is not None
    assert wind.plant.wind == GustWind(peak=100.0, direction=(-1, 0, 0), start=5, end=15)


def test_empty_file_is_the_paper_maneuver_1(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, "", "my_case.toml"))
    assert scenario.name == "my_case"
    assert scenario.description == ""
    assert scenario.crane == CraneParameters()
    assert scenario.crane.urdf == DEFAULT_URDF
    assert scenario.trajectory == TrajectorySpec()
    assert scenario.solver == SolverSpec()
    assert scenario.control is None
    assert scenario.plant is None
    assert not scenario.closed_loop


def test_defaults_equal_the_paper_data() -> None:
    """The crane's data come from the URDF (models/crane.urdf holds the paper's), g by default."""
    c = CraneParameters()
    assert c.overrides() == {} and c.inputs is None and c.load_link == "load"
    values = CraneModel.from_parameters(c).values
    got = {k: (v.value, v.source) for k, v in values.items()}
    assert [got[k][0] for k in ("load_mass", "trolley_mass", "bridge_inertia")] == [100, 10, 480]
    assert [got[k][0] for k in ("M_w.winch_inertia", "M_w.winch_radius", "gravity")] == [
        0.1,
        0.1,
        9.81,
    ]
    assert {got[k][1] for k in ("load_mass", "trolley_mass", "bridge_inertia")} == {"URDF"}
    assert got["M_w.winch_radius"][1] == "URDF transmission 'M_w'"
    assert got["gravity"][1].startswith("default")
    assert [got[f"damping.{j}"][0] for j in ("phi", "s", "l", "theta1", "theta2")] == [0.0] * 5
    t = TrajectorySpec()
    assert t.kind == "cylindrical"
    assert t.start == (5.0, 0.0, -5.0)
    assert t.target == (-2.0, 2.0, -2.0)
    assert (t.duration, t.accel_time) == (20.0, 5.0)
    s = SolverSpec()
    assert (s.method, s.dt, s.tol, s.max_iter) == ("bdf1", 0.01, 1e-10, 25)
    assert s.bdf_order == 1 and SolverSpec(method="flat").bdf_order is None
    ctl = ControlSpec()
    assert (ctl.mode, ctl.beta) == ("open_loop", 10.0)


def test_alpha_gamma_defaults_are_critical_damping() -> None:
    ctl = ControlSpec(mode="hybrid", beta=10)
    assert ctl.alpha == pytest.approx(math.sqrt(80.0), rel=1e-15)
    assert ctl.gamma == pytest.approx(math.sqrt(80.0) * 10 / 32, rel=1e-15)
    assert ctl.alpha**2 == pytest.approx(8 * ctl.beta)
    assert 32 * ctl.gamma == pytest.approx(ctl.alpha * ctl.beta)
    # an explicit alpha feeds the gamma default; explicit values are kept
    assert ControlSpec(beta=10, alpha=4).gamma == pytest.approx(4 * 10 / 32)
    assert ControlSpec(beta=10, alpha=1, gamma=0).gains == (1.0, 10.0, 0.0)


def test_control_table_from_toml(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, '[control]\nmode = "hybrid"\nbeta = 30\n'))
    assert s.control is not None
    assert s.control.alpha == pytest.approx(math.sqrt(240.0))
    assert s.control.gamma == pytest.approx(math.sqrt(240.0) * 30 / 32)
    assert isinstance(s.control.beta, float)


def test_specs_are_frozen() -> None:
    with pytest.raises(FrozenInstanceError):
        SolverSpec().dt = 1.0  # type: ignore[misc]


# --------------------------------------------------------------------------------------------------
# wind
# --------------------------------------------------------------------------------------------------


def test_gust_peaks_at_mid_time_along_minus_x_and_is_zero_outside() -> None:
    gust = GustWind(peak=100.0, direction=(-1.0, 0.0, 0.0), start=5.0, end=15.0)
    f = gust.force(np.array([0.0, 4.999, 5.0, 7.5, 10.0, 15.0, 15.001, 20.0]))
    assert f.shape == (3, 8)
    np.testing.assert_allclose(f[:, 4], [-100.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(f[:, 3], [-50.0, 0.0, 0.0], atol=1e-12)  # sin²(π/4) = 1/2
    np.testing.assert_allclose(f[:, [0, 1, 2, 5, 6, 7]], 0.0, atol=1e-12)
    assert gust.force(10.0).shape == (3, 1)


def test_gust_direction_is_normalised() -> None:
    gust = GustWind(peak=10.0, direction=(3.0, 4.0, 0.0), start=0.0, end=2.0)
    np.testing.assert_allclose(gust.force(1.0)[:, 0], [6.0, 8.0, 0.0])


def test_table_wind_interpolates_and_holds_end_values() -> None:
    wind = TableWind(times=(1.0, 3.0, 4.0), forces=((0, 0, 0), (-20, 10, 0), (0, 0, 2)))
    f = wind.force([0.0, 1.0, 2.0, 3.0, 3.5, 4.0, 9.0])
    assert f.shape == (3, 7)
    expected = np.array(
        [
            [0, 0, -10, -20, -10, 0, 0],
            [0, 0, 5, 10, 5, 0, 0],
            [0, 0, 0, 0, 1, 2, 2],
        ],
        dtype=float,
    )
    np.testing.assert_allclose(f, expected)
    held = TableWind(times=(0.0, 1.0), forces=((1, 2, 3), (4, 5, 6)))
    np.testing.assert_allclose(held.force([-5.0, 50.0]), [[1, 4], [2, 5], [3, 6]])


def test_wind_table_from_toml(tmp_path: Path) -> None:
    s = load_scenario(
        write(
            tmp_path,
            "[plant]\n"
            'wind = { kind = "table", times = [0, 10], forces = [[0, 0, 0], [-50, 0, 0]] }\n',
        )
    )
    assert s.plant is not None and isinstance(s.plant.wind, TableWind)
    np.testing.assert_allclose(s.plant.wind_force(5.0)[:, 0], [-25.0, 0.0, 0.0])
    np.testing.assert_allclose(PlantSpec().wind_force([1.0, 2.0]), np.zeros((3, 2)))


@settings(max_examples=60, deadline=None)
@given(
    peak=st.floats(0, 1e4),
    start=st.floats(-100, 100),
    length=st.floats(1e-3, 100),
    frac=st.lists(st.floats(-1, 2), min_size=1, max_size=20),
)
def test_gust_magnitude_is_bounded_and_vanishes_outside(
    peak: float, start: float, length: float, frac: list[float]
) -> None:
    gust = GustWind(peak=peak, direction=(0.0, 2.0, -1.0), start=start, end=start + length)
    t = start + length * np.asarray(frac)
    mag = np.linalg.norm(gust.force(t), axis=0)
    assert np.all(mag <= peak * (1 + 1e-12) + 1e-12)
    outside = (t < gust.start) | (t > gust.end)
    assert np.all(mag[outside] == 0.0)


# --------------------------------------------------------------------------------------------------
# paths, overrides, serialisation
# --------------------------------------------------------------------------------------------------


def test_relative_urdf_resolves_against_the_scenario_folder(tmp_path: Path) -> None:
    (tmp_path / "models").mkdir()
    urdf = tmp_path / "models" / "my.urdf"
    urdf.write_text(DEFAULT_URDF.read_text())
    sub = tmp_path / "cases"
    sub.mkdir()
    path = write(sub, '[crane]\nurdf = "../models/my.urdf"\n')
    scenario = load_scenario(path)
    assert scenario.crane.urdf == urdf.resolve()
    # the same relative path from another folder is not found, naming the folder it looked in
    with pytest.raises(ScenarioError, match=r"crane\.urdf.*'\.\./models/my\.urdf'.*not found"):
        load_scenario(write(tmp_path, '[crane]\nurdf = "../models/my.urdf"\n'))


def test_absolute_urdf_path(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, f'[crane]\nurdf = "{DEFAULT_URDF}"\n'))
    assert s.crane.urdf == DEFAULT_URDF


def test_ints_are_accepted_for_floats(tmp_path: Path) -> None:
    s = load_scenario(
        write(tmp_path, "[crane]\nload_mass = 200\n[trajectory]\nduration = 30\naccel_time = 6\n")
    )
    assert s.crane.load_mass == 200.0 and isinstance(s.crane.load_mass, float)
    assert isinstance(s.trajectory.duration, float)


def test_with_overrides_revalidates() -> None:
    base = Scenario()
    s = base.with_overrides(dt=0.005, method="bdf3")
    assert (s.solver.dt, s.solver.method, s.solver.bdf_order) == (0.005, "bdf3", 3)
    assert base.solver == SolverSpec()
    assert base.with_overrides() is base
    with pytest.raises(ScenarioError, match=r"solver\.method.*'rk4'.*bdf5"):
        base.with_overrides(method="rk4")
    with pytest.raises(ScenarioError, match=r"solver\.dt.*5.*trajectory\.duration / 10 = 2"):
        base.with_overrides(dt=5.0)
    with pytest.raises(ScenarioError, match=r"solver\.dt.*-0\.1"):
        base.with_overrides(dt=-0.1)


def test_with_overrides_takes_every_dotted_key_a_sweep_takes() -> None:
    base = load_scenario("perturbed_offset_damping")  # a shipped name
    assert base.source == (REPO / "scenarios" / "perturbed_offset_damping.toml").resolve()
    s = base.with_overrides(
        **{"crane.load_mass": 250, "trajectory.duration": 30.0, "control.beta": 40.0,
           "plant.wind": {"kind": "gust", "peak": 50.0, "direction": [0, 1, 0], "start": 1.0,
                          "end": 2.0}}
    )  # fmt: skip
    assert s.crane.load_mass == 250.0 and s.trajectory.duration == 30.0
    assert s.control.gains == pytest.approx((math.sqrt(320.0), 40.0, math.sqrt(320.0) * 40 / 32))
    assert s.plant.wind == GustWind(peak=50.0, direction=(0, 1, 0), start=1.0, end=2.0)
    assert s.plant.trolley_damping == 75.0  # the rest is the base's
    assert s.with_overrides(**{"crane.load_mass": None}).crane == base.crane  # None: the default
    with pytest.raises(ScenarioError, match=r"unknown key control\.bta.*did you mean 'beta'"):
        base.with_overrides(**{"control.bta": 5})
    with pytest.raises(
        ScenarioError, match=r"crane\.load_mass must be >= 0.001 and <= 1e\+06 kg, got -1"
    ):
        base.with_overrides(**{"crane.load_mass": -1})
    with pytest.raises(ScenarioError, match=r'"beta" is not a dotted scenario key'):
        base.with_overrides(beta=5)
    with pytest.raises(ScenarioError, match=r"solver\.dt = 0\.013 does not divide"):
        base.with_overrides(**{"solver.dt": 0.013})


def test_to_dict_is_json_and_parses_back() -> None:
    for path in SCENARIOS:
        scenario = load_scenario(path)
        data = json.loads(json.dumps(scenario.to_dict()))
        assert data["source"] == str(path.resolve())
        assert isinstance(data["crane"]["urdf"], str)
        data.pop("source")
        again = parse_scenario(data, Path("/nonexistent"), "ignored", source=scenario.source)
        assert again == scenario
    d = load_scenario(REPO / "scenarios" / "wind_gust.toml").to_dict()
    assert d["plant"]["wind"] == {
        "kind": "gust",
        "peak": 100.0,
        "direction": [-1.0, 0.0, 0.0],
        "start": 5.0,
        "end": 15.0,
    }
    assert d["control"]["alpha"] == pytest.approx(math.sqrt(240.0))


def test_the_plant_is_the_model_with_its_own_overrides() -> None:
    crane = CraneParameters(bridge_damping=1.0, trolley_damping=2.0, hoist_damping_Ns_per_m=3.0)
    plant = PlantSpec(hoist_damping_Ns_per_m=0.0, bridge_damping=7, load_mass=120.0)
    assert plant.overrides() == {
        "hoist_damping_Ns_per_m": 0.0,
        "bridge_damping": 7.0,
        "load_mass": 120.0,
    }
    real = CraneModel.from_parameters(crane, plant.overrides(), "plant")
    np.testing.assert_allclose(real.damping_vector, [7.0, 2.0, 0.0, 0.0, 0.0])
    assert real.load_mass == 120.0
    assert real.values["load_mass"].source == "scenario (plant.load_mass)"
    assert real.values["damping.s"].source == "scenario (crane.trolley_damping)"
    model = CraneModel.from_parameters(crane)
    np.testing.assert_allclose(model.damping_vector, [1.0, 2.0, 3.0, 0.0, 0.0])  # N·s/m on l
    assert model.load_mass == 100.0


# --------------------------------------------------------------------------------------------------
# one test per user mistake: the message names the key (with its table) and the bad value
# --------------------------------------------------------------------------------------------------


def test_file_not_found(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError, match="not found") as info:
        load_scenario(missing)
    assert str(missing) in str(info.value)
    assert isinstance(info.value, CraneSimError)
    with pytest.raises(ScenarioError, match="folder"):
        load_scenario(tmp_path)


def test_malformed_toml_reports_file_line_and_column(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "[crane]\nload_mass = 100\ngravity 9.81\n")
    assert "malformed TOML" in msg
    assert "case.toml" in msg
    assert "line 3" in msg and "column" in msg


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "case.toml"
    path.write_bytes(b'name = "\xff\xfe"\n')
    with pytest.raises(ScenarioError, match=r"case\.toml"):
        load_scenario(path)


def test_unknown_key_lists_allowed_keys_and_suggests(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "[crane]\nload_mas = 50\n")
    assert "crane.load_mas" in msg and "50" in msg
    assert "trolley_mass" in msg and "hoist_damping_Ns_per_m" in msg  # the allowed keys of [crane]
    assert "did you mean 'load_mass'" in msg


def test_unknown_key_in_each_table(tmp_path: Path) -> None:
    cases = {
        "[trajectory]\ndurration = 20\n": ("trajectory.durration", "'duration'"),
        '[solver]\nmethdo = "bdf2"\n': ("solver.methdo", "'method'"),
        "[control]\nbetta = 3\n": ("control.betta", "'beta'"),
        "[plant]\ninitial_ofset = [0, 0, 1]\n": ("plant.initial_ofset", "'initial_offset'"),
        'plant.wind = { kind = "gust", peak = 1, direction = [1, 0, 0], start = 0, end = 1, '
        "peek = 3 }\n": ("plant.wind.peek", "'peak'"),
        "cranes = {}\n": ("cranes", "'crane'"),
    }
    for text, (key, suggestion) in cases.items():
        msg = error_of(tmp_path, text)
        assert key in msg, msg
        assert f"did you mean {suggestion}" in msg, msg


def test_wrong_type_string_for_number(tmp_path: Path) -> None:
    msg = error_of(tmp_path, '[crane]\nload_mass = "heavy"\n')
    assert "crane.load_mass" in msg and "'heavy'" in msg and "number" in msg


def test_bool_is_not_a_number(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "[trajectory]\nduration = true\n")
    assert "trajectory.duration" in msg and "True" in msg and "number" in msg
    msg = error_of(tmp_path, "[solver]\nmax_iter = 2.5\n")
    assert "solver.max_iter" in msg and "2.5" in msg and "integer" in msg


def test_table_must_be_a_table(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "solver = 3\n")
    assert "solver" in msg and "3" in msg and "table" in msg
    msg = error_of(tmp_path, "name = 5\n")
    assert "name" in msg and "5" in msg and "string" in msg


@pytest.mark.parametrize("value", ["-5", "0"])
def test_non_positive_mass(tmp_path: Path, value: str) -> None:
    msg = error_of(tmp_path, f"[crane]\nload_mass = {value}\n")
    assert "crane.load_mass" in msg and value in msg and ">= 0.001 and <= 1e+06 kg" in msg


def test_urdf_not_found(tmp_path: Path) -> None:
    msg = error_of(tmp_path, '[crane]\nurdf = "missing.urdf"\n')
    assert "crane.urdf" in msg and "'missing.urdf'" in msg and "not found" in msg
    assert str(tmp_path / "missing.urdf") in msg


def test_wrong_vector_length(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "[trajectory]\nstart = [5, 0]\n")
    assert "trajectory.start" in msg and "[5, 0]" in msg and "3 numbers" in msg
    msg = error_of(tmp_path, "[plant]\ninitial_offset = [0, 0, 0.5, 1]\n")
    assert "plant.initial_offset" in msg and "[0, 0, 0.5, 1]" in msg and "3 numbers" in msg
    msg = error_of(tmp_path, '[trajectory]\ntarget = [1, "a", 3]\n')
    assert "trajectory.target" in msg and "'a'" in msg


def test_unknown_method(tmp_path: Path) -> None:
    msg = error_of(tmp_path, '[solver]\nmethod = "rk4"\n')
    assert "solver.method" in msg and "'rk4'" in msg
    for allowed in ("flat", "bdf1", "bdf5"):
        assert f'"{allowed}"' in msg


def test_unknown_mode(tmp_path: Path) -> None:
    msg = error_of(tmp_path, '[control]\nmode = "closed_loop"\n')
    assert "control.mode" in msg and "'closed_loop'" in msg
    assert '"open_loop"' in msg and '"hybrid"' in msg


def test_unknown_trajectory_kind(tmp_path: Path) -> None:
    msg = error_of(tmp_path, '[trajectory]\nkind = "spline"\n')
    assert "trajectory.kind" in msg and "'spline'" in msg
    assert '"line"' in msg and '"cylindrical"' in msg


def test_unknown_wind_kind(tmp_path: Path) -> None:
    msg = error_of(tmp_path, 'plant.wind = { kind = "storm", peak = 1 }\n')
    assert "plant.wind.kind" in msg and "'storm'" in msg
    assert '"gust"' in msg and '"table"' in msg


def test_wind_missing_keys(tmp_path: Path) -> None:
    msg = error_of(tmp_path, 'plant.wind = { kind = "gust", peak = 100 }\n')
    assert "plant.wind.direction" in msg and "plant.wind.start" in msg and "100" in msg
    msg = error_of(tmp_path, "plant.wind = { peak = 100 }\n")
    assert "plant.wind.kind" in msg and "100" in msg
    msg = error_of(tmp_path, "[plant]\nwind = 3\n")
    assert "plant.wind" in msg and "3" in msg and "table" in msg


def test_wind_table_shape_errors(tmp_path: Path) -> None:
    def wind(times: str, forces: str) -> str:
        return error_of(
            tmp_path, f'plant.wind = {{ kind = "table", times = {times}, forces = {forces} }}\n'
        )

    msg = wind("[0, 1, 2]", "[[0, 0, 0], [1, 0, 0]]")
    assert "plant.wind.forces" in msg and "2 forces for 3 times" in msg
    msg = wind("[0, 1]", "[[0, 0, 0], [1, 0]]")
    assert "plant.wind.forces[1]" in msg and "[1, 0]" in msg
    msg = wind("[0, 2, 1]", "[[0, 0, 0], [1, 0, 0], [2, 0, 0]]")
    assert "plant.wind.times" in msg and "strictly increasing" in msg and "1" in msg
    msg = wind("[]", "[]")
    assert "plant.wind.times" in msg and "[]" in msg
    msg = wind('[0, "x"]', "[[0, 0, 0], [1, 0, 0]]")
    assert "plant.wind.times[1]" in msg and "'x'" in msg


def test_gust_value_errors(tmp_path: Path) -> None:
    gust = 'plant.wind = {{ kind = "gust", peak = {p}, direction = {d}, start = {s}, end = {e} }}\n'
    msg = error_of(tmp_path, gust.format(p=100, d="[0, 0, 0]", s=5, e=15))
    assert "plant.wind.direction" in msg and "[0.0, 0.0, 0.0]" in msg and "non-zero" in msg
    msg = error_of(tmp_path, gust.format(p=100, d="[-1, 0, 0]", s=15, e=5))
    assert "plant.wind.end" in msg and "5" in msg and "plant.wind.start" in msg
    msg = error_of(tmp_path, gust.format(p=-3, d="[-1, 0, 0]", s=5, e=15))
    assert "plant.wind.peak" in msg and "-3" in msg


@pytest.mark.parametrize("key", ["bridge_damping", "trolley_damping", "hoist_damping_Ns_per_m"])
def test_negative_plant_damping(tmp_path: Path, key: str) -> None:
    msg = error_of(tmp_path, f"[plant]\n{key} = -75\n")
    assert f"plant.{key}" in msg and "-75" in msg and ">= 0" in msg


def test_negative_crane_damping(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "[crane]\nhoist_damping_Ns_per_m = -1.5\n")
    assert "crane.hoist_damping_Ns_per_m" in msg and "-1.5" in msg


def test_solver_value_errors(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "[solver]\ndt = 0\n")
    assert "solver.dt" in msg and "0" in msg and "> 0" in msg
    msg = error_of(tmp_path, "[solver]\ndt = 3\n")
    assert "solver.dt = 3" in msg and "trajectory.duration / 10 = 2" in msg
    msg = error_of(tmp_path, "[solver]\ntol = -1e-9\n")
    assert "solver.tol" in msg and "-1e-09" in msg
    msg = error_of(tmp_path, "[solver]\nmax_iter = 0\n")
    assert "solver.max_iter" in msg and "0" in msg


def test_control_value_errors(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "[control]\nbeta = 0\n")
    assert "control.beta" in msg and "0" in msg and "> 0" in msg
    msg = error_of(tmp_path, "[control]\nalpha = -2\n")
    assert "control.alpha" in msg and "-2" in msg and ">= 0" in msg
    msg = error_of(tmp_path, "[control]\ngamma = -0.5\n")
    assert "control.gamma" in msg and "-0.5" in msg


def test_trajectory_errors_from_the_path_module(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "[trajectory]\naccel_time = 12\n")
    assert "trajectory.accel_time" in msg and "12" in msg
    # a cylindrical path needs start and target away from the tower axis (crane_sim.plan.paths)
    msg = error_of(tmp_path, "[trajectory]\nstart = [0, 0, -5]\n")
    assert "trajectory.start" in msg and "[0.0, 0.0, -5.0]" in msg
    # a straight line through the tower is refused
    msg = error_of(tmp_path, '[trajectory]\nkind = "line"\ntarget = [-5, 0, -5]\n')
    assert "trajectory" in msg and "line" in msg


def test_a_pickled_scenario_leaves_its_samples_behind() -> None:
    """A trajectory's path and samples are made once and shared read-only; a pickled scenario (a
    sweep's task, a writer process) carries its fields only and makes them anew, read-only."""
    import pickle

    scenario = load_scenario(REPO / "scenarios" / "maneuver1_cylindrical.toml")
    fresh = len(pickle.dumps(scenario))
    t, reference = scenario.trajectory.sampled(scenario.solver.dt)
    assert not reference.flags.writeable and not t.flags.writeable
    assert scenario.trajectory.sampled(scenario.solver.dt)[1] is reference
    copy = pickle.loads(pickle.dumps(scenario))
    assert len(pickle.dumps(scenario)) == fresh  # about 1 kB, not the 240 kB of the samples
    again = copy.trajectory.sampled(scenario.solver.dt)[1]
    assert not again.flags.writeable
    np.testing.assert_array_equal(again, reference)
