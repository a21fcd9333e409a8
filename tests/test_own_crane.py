"""The user's own crane (issue 11): a gantry URDF with its own names and masses, inputs mapped by name.

``tests/data/my_gantry.urdf`` knows nothing of crane_sim: joints bridge, cart, sway_along,
sway_across, hoist, a 250 kg hook, damped rail drives, a cab fixed off-centre to the girder, no
transmissions. The scenario names only the URDF, the load link and the inputs; every physical
value comes from the file. The closed form (flat) is the oracle of the DAE (bdf4) here too.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from crane_sim.inverse.servo import ServoEquations
from crane_sim.io.results import Results, trajectory_columns
from crane_sim.io.scenario import load_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.model.parameters import CraneParameters, InputSpec
from crane_sim.runner import run

DATA = Path(__file__).resolve().parent / "data"
MY_GANTRY = DATA / "my_gantry.urdf"
SHIPPED_CRANE = Path(__file__).resolve().parent.parent / "models" / "crane.urdf"
LOAD_MASS, WINCH_RADIUS, GRAVITY = 250.0, 0.15, 9.81
START, TARGET = (4.0, 3.0, -5.0), (12.0, 8.0, -2.0)

GANTRY_SCENARIO = f"""
[crane]
urdf = "{MY_GANTRY}"
load_link = "hook"
[crane.inputs]
F_x = "bridge"
F_y = "cart"
M_w = {{ joint = "hoist", winch_radius = {WINCH_RADIUS}, winch_inertia = 0.2 }}
[trajectory]
kind = "line"
start = {list(START)}
target = {list(TARGET)}
duration = 12.0
accel_time = 3.0
[solver]
dt = 0.02
"""


def write(folder: Path, text: str, name: str = "own.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Results]:
    scenario = load_scenario(write(tmp_path_factory.mktemp("own"), GANTRY_SCENARIO))
    return {m: run(scenario.with_overrides(method=m)) for m in ("flat", "bdf4")}


def reference_acceleration(results: Results) -> np.ndarray:
    return results.extra["reference"][2]


def test_columns_are_the_joint_and_input_names(runs) -> None:
    coordinates = ("bridge", "cart", "hoist", "sway_along", "sway_across")
    for results in runs.values():
        assert results.coordinate_names == coordinates
        assert results.input_names == ("F_x", "F_y", "M_w")
        assert tuple(results.columns) == trajectory_columns(coordinates, ("F_x", "F_y", "M_w"))


@pytest.mark.parametrize("method", ["flat", "bdf4"])
def test_the_load_follows_the_path(runs, method: str) -> None:
    results = runs[method]
    load = np.vstack([results[c] for c in ("x", "y", "z")])
    reference = np.vstack([results[c] for c in ("x_ref", "y_ref", "z_ref")])
    assert np.abs(load - reference).max() < 1e-8


@pytest.mark.parametrize(("method", "rtol"), [("flat", 1e-12), ("bdf4", 2e-4)])
def test_the_tension_is_the_urdf_load_times_its_acceleration_plus_g(runs, method, rtol) -> None:
    """T = m ‖γ̈ + g ẑ‖ with the URDF's 250 kg (bdf4: its BDF-4 acceleration, first order at the
    joints of profile 6.2)."""
    results = runs[method]
    acc = reference_acceleration(results) + np.array([0.0, 0.0, GRAVITY])[:, None]
    np.testing.assert_allclose(
        results["tension"], LOAD_MASS * np.linalg.norm(acc, axis=0), rtol=rtol
    )
    assert results["tension"][0] == pytest.approx(LOAD_MASS * GRAVITY, rel=1e-12)


@pytest.mark.parametrize(("method", "end_tol"), [("flat", 1e-9), ("bdf4", 1e-5)])
def test_the_winch_holds_the_load_at_rest(runs, method: str, end_tol: float) -> None:
    """M_w = −m g r_w at rest; at the end BDF-4 carries the first-order error of (6.2)'s last joint."""
    results = runs[method]
    for i, tol in ((0, 1e-12), (-1, end_tol)):
        assert results["M_w"][i] == pytest.approx(-LOAD_MASS * GRAVITY * WINCH_RADIUS, rel=tol)
        for name in ("F_x", "F_y"):
            assert abs(results[name][i]) <= tol * np.abs(results[name]).max()


def test_bdf4_agrees_with_the_closed_form_on_the_gantry(runs) -> None:
    flat, bdf4 = runs["flat"], runs["bdf4"]
    worst_q = max(np.abs(bdf4[c] - flat[c]).max() for c in flat.coordinate_names)
    assert worst_q < 1e-9
    t = flat.t
    away = np.all([np.abs(t - j) > 0.2 for j in (0.0, 3.0, 9.0, 12.0)], axis=0)  # (6.2)'s C4 joints
    for name in flat.input_names:
        scale = np.abs(flat[name]).max()
        assert np.abs(bdf4[name] - flat[name])[away].max() < 1e-5 * scale, name


def test_summary_records_each_value_and_where_it_came_from(runs, tmp_path) -> None:
    runs["flat"].write(tmp_path / "run")
    crane = json.loads((tmp_path / "run" / "summary.json").read_text())["crane"]
    values = {k: (v["value"], v["source"]) for k, v in crane["values"].items()}
    assert values["load_mass"] == (LOAD_MASS, "URDF")
    assert values["trolley_mass"] == (80.0, "URDF")
    assert values["bridge_mass"] == (1500.0, "URDF")  # girder 1200 kg + the fixed cab 300 kg
    assert values["M_w.winch_radius"] == (WINCH_RADIUS, "scenario (crane.inputs)")
    assert values["M_w.winch_inertia"] == (0.2, "scenario (crane.inputs)")
    assert values["damping.bridge"] == (50.0, "URDF") and values["damping.cart"] == (20.0, "URDF")
    assert values["gravity"][0] == GRAVITY and values["gravity"][1].startswith("default")
    assert crane["inputs"]["M_w"] == {
        "joint": "hoist", "unit": "N m", "limit": 2e4 * WINCH_RADIUS,
        "source": "scenario (crane.inputs)", "winch_radius": WINCH_RADIUS, "winch_inertia": 0.2,
    }  # fmt: skip
    assert crane["coordinates"]["cart"]["velocity_limit"] == 1.0


def test_a_scenario_value_overrides_the_urdf_and_says_so(tmp_path) -> None:
    text = GANTRY_SCENARIO.replace('load_link = "hook"', 'load_link = "hook"\nload_mass = 300.0')
    results = run(load_scenario(write(tmp_path, text)).with_overrides(method="flat"))
    assert results.summary["crane"]["values"]["load_mass"] == {
        "value": 300.0, "unit": "kg", "source": "scenario (crane.load_mass)",
    }  # fmt: skip
    assert results["tension"][0] == pytest.approx(300.0 * GRAVITY, rel=1e-12)


def test_a_250_kg_urdf_load_on_the_rotary_crane_weighs_2452_5_n(tmp_path) -> None:
    heavy = SHIPPED_CRANE.read_text().replace('<mass value="100.0"/>', '<mass value="250.0"/>')
    (tmp_path / "heavy.urdf").write_text(heavy)
    scenario = load_scenario(write(tmp_path, '[crane]\nurdf = "heavy.urdf"\n[solver]\ndt = 0.1\n'))
    for method in ("flat", "bdf1"):
        results = run(scenario.with_overrides(method=method))
        assert results["tension"][0] == pytest.approx(2452.5, rel=1e-12)
        assert results["M_w"][0] == pytest.approx(-2452.5 * 0.1, rel=1e-12)
        assert tuple(results.columns)[:6] == ("t", "phi", "s", "l", "theta1", "theta2")


def test_mujoco_agrees_with_pinocchio_on_the_users_gantry() -> None:
    """MuJoCo reads the same URDF; the cab fixed to the girder counts once (Pinocchio merges it)."""
    from crane_sim.control.mujoco_check import dynamics_agreement

    inputs = (InputSpec("F_x", "bridge"), InputSpec("F_y", "cart"), InputSpec("M_w", "hoist", 0.15))
    crane = CraneModel.from_parameters(CraneParameters(MY_GANTRY, "hook", inputs))
    agreement = dynamics_agreement(crane, count=8)
    assert agreement.mass < 1e-9 and agreement.bias < 1e-9 and agreement.acceleration < 1e-8


def test_a_hoist_driven_by_a_force_without_a_winch_holds_the_load_at_rest(tmp_path) -> None:
    """F_l straight on the hoist: the rest state's Newton started from u = 0, where the swing
    rows' Jacobian is singular, and failed for most load masses (250 kg: 'static residual inf')."""
    text = GANTRY_SCENARIO.replace(
        f'M_w = {{ joint = "hoist", winch_radius = {WINCH_RADIUS}, winch_inertia = 0.2 }}',
        'F_l = "hoist"',
    )
    scenario = load_scenario(write(tmp_path, text)).with_overrides(method="bdf2")
    results = run(scenario)
    load = np.vstack([results[c] for c in ("x", "y", "z")])
    assert np.abs(load - results.extra["reference"][0]).max() < 1e-8
    assert results["F_l"][0] == pytest.approx(-LOAD_MASS * GRAVITY, rel=1e-12)
    for mass in (900.0, 1000.0, 2000.0):
        crane = CraneModel.from_parameters(replace(scenario.crane, load_mass=mass))
        rest = ServoEquations(crane.system).rest_state(np.array(START))
        assert rest[-1] == pytest.approx(-mass * GRAVITY, rel=1e-12)


PORTAL = DATA / "portal_crane.urdf"


def test_a_portal_crane_whose_rope_hangs_from_a_slewing_jib_head(tmp_path) -> None:
    """Carriers prismatic, then revolute (portal_crane.urdf): the last carrier moves the rope's
    suspension point on a circle, so its travel direction is that circle's tangent, not its
    (vertical) axis: with the axis, the side and vertical reactions were NaN and numpy warned."""
    text = f"""
[crane]
urdf = "{PORTAL}"
load_link = "spreader"
[crane.inputs]
F_travel = "gantry_travel"
M_slew = "slewing"
M_w = {{ joint = "hoist", winch_radius = 0.4, winch_inertia = 8.0 }}
[trajectory]
kind = "line"
start = [20.0, 2.0, 3.0]
target = [10.0, 5.0, 6.0]
duration = 30.0
accel_time = 8.0
[solver]
method = "flat"
dt = 0.05
"""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        results = run(load_scenario(write(tmp_path, text)))
    reactions = results.extra["reactions"]
    assert np.isfinite(reactions).all()
    load = np.vstack([results[c] for c in ("x", "y", "z")])
    assert np.abs(load - results.extra["reference"][0]).max() < 1e-8
    side, vertical, tension = reactions[:, 0]
    assert tension == pytest.approx(3000.0 * GRAVITY, rel=1e-12)
    assert vertical == pytest.approx((2000.0 + 3000.0) * GRAVITY, rel=1e-12)  # jib + spreader
    assert side == pytest.approx(0.0, abs=1e-9)
    assert results["M_w"][0] == pytest.approx(-3000.0 * GRAVITY * 0.4, rel=1e-12)
