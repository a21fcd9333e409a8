"""Planning other cranes than the rotary one: the shipped gantry within its URDF's own limits, and
the user's gantry of tests/data/my_gantry.urdf with limits named by its own joints and inputs.

Each plan is run as planned.toml with the DAE solver (bdf4): the run keeps every limit (the
planner's active one at its ceiling), and the load follows the planned path to 1e-8 m.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_own_crane import GANTRY_SCENARIO, MY_GANTRY
from test_planners import COARSE

from crane_sim.cli import main
from crane_sim.errors import ScenarioError
from crane_sim.io.planned import planned_scenario
from crane_sim.io.results import Results
from crane_sim.io.scenario import Scenario, load_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.limits import resolve_limits
from crane_sim.plan.optimal_planner import plan_optimal
from crane_sim.plan.profile_planner import plan_profile
from crane_sim.runner import run

OWN_LIMITS = """
[limits]
max_swing = 0.08
[limits.inputs]
F_y = 600.0
[limits.speeds]
cart = 0.6
"""
"""Limits of the user's gantry by its names: its cart's speed, its F_y drive, the swing."""


@pytest.fixture(scope="module")
def own_scenario(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("own") / "own.toml"
    path.write_text(GANTRY_SCENARIO + OWN_LIMITS, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def scenarios(own_scenario) -> dict[str, Scenario]:
    return {"gantry_line": load_scenario("gantry_line"), "my_gantry": load_scenario(own_scenario)}


def check_planned_run(results: Results, ceiling: float = 0.999) -> dict[str, float]:
    """The bdf4 run of a plan keeps every limit, one at least at ``ceiling`` (the profile plan's
    bisection ends within 1 ms of the limit; the coarse optimal plan within 1 %), and follows the
    path to 1e-8 m; every limit's use."""
    report = results.summary["limits"]
    uses = {key: check["use"] for key, check in report["checks"].items()}
    assert report["first_violation"] is None
    assert ceiling <= max(uses.values()) <= 1.0
    load = np.vstack([results[c] for c in ("x", "y", "z")])
    reference = np.vstack([results[c] for c in ("x_ref", "y_ref", "z_ref")])
    assert np.abs(load - reference).max() < 1e-8
    return uses


def test_the_gantry_is_planned_within_its_urdf_limits(scenarios) -> None:
    scenario = scenarios["gantry_line"]  # no [limits]: the URDF's efforts and velocities
    crane = CraneModel.from_parameters(scenario.crane)
    limits = resolve_limits(scenario.limits, crane.system)
    urdf = {c.name: c for c in (crane.roles.joint(n) for n in crane.coordinate_names)}
    assert {(lim.key, lim.bound, lim.source) for lim in limits} == {
        ("inputs.F_x", urdf["bridge"].effort, "urdf"),
        ("inputs.F_y", urdf["trolley"].effort, "urdf"),
        ("inputs.M_w", urdf["hoist"].effort * 0.1, "urdf"),  # effort on the rope × r_w
        *((f"speeds.{name}", joint.velocity, "urdf") for name, joint in urdf.items()),
    }
    flat, path = FlatMap(crane.system), scenario.trajectory.path()
    profile = plan_profile(flat, path, limits)
    uses = check_planned_run(run(planned_scenario(scenario, profile)))
    assert max(uses, key=uses.get) == "speeds.bridge"  # 1.5 m/s along the 15 m runway
    assert profile.duration < scenario.trajectory.duration
    optimal = plan_optimal(flat, path, limits, COARSE, profile=profile)
    assert optimal.stats["result"] == "optimal" and optimal.duration < 0.9 * profile.duration
    check_planned_run(run(planned_scenario(scenario, optimal)), ceiling=0.99)


def test_the_users_gantry_is_planned_by_its_own_names(own_scenario, tmp_path, capsys) -> None:
    out = tmp_path / "plan"
    assert main(["plan", str(own_scenario), "--method", "profile", "--out", str(out),
                 "--no-figures"]) == 0  # fmt: skip
    report = capsys.readouterr().out
    for key in ("inputs.F_y", "speeds.cart", "speeds.sway_along", "speeds.hoist", "max_swing"):
        assert f"limit {key} " in report
    plan = json.loads((out / "plan.json").read_text())
    assert plan["active_limits"] == ["max_swing"]
    assert plan["verification"]["first_violation"] is None
    assert plan["verification"]["max_constraint_violation_m"] < 1e-8
    planned = load_scenario(out / "planned.toml").with_overrides(method="bdf4")
    uses = check_planned_run(run(planned))
    assert uses["max_swing"] == pytest.approx(plan["verification"]["uses"]["max_swing"], abs=2e-4)
    # the optimal plan of the same request: faster, the cart's own speed limit at its ceiling
    crane = CraneModel.from_parameters(planned.crane)
    limits = resolve_limits(planned.limits, crane.system)
    flat, path = FlatMap(crane.system), load_scenario(own_scenario).trajectory.path()
    optimal = plan_optimal(flat, path, limits, COARSE)
    assert optimal.duration < 0.9 * plan["duration"]
    uses = check_planned_run(run(planned_scenario(planned, optimal)), ceiling=0.99)
    assert uses["speeds.cart"] > 0.99


def test_a_gantry_whose_rails_are_8_m_up_plans_below_them(own_scenario, tmp_path) -> None:
    """The user's gantry with its world frame on the floor (the rails 8 m up): the load path must
    lie below the rails, not below z = 0, and is planned and followed there."""
    urdf = tmp_path / "lifted.urdf"
    text = MY_GANTRY.read_text(encoding="utf-8")
    joint = '<joint name="bridge" type="prismatic">'
    urdf.write_text(text.replace(joint, joint + '<origin xyz="0 0 8"/>'), encoding="utf-8")
    lifted = load_scenario(own_scenario).with_overrides(
        **{"crane.urdf": str(urdf), "trajectory.start": [4.0, 3.0, 3.0],
           "trajectory.target": [12.0, 8.0, 6.0], "solver.method": "bdf4"}
    )  # fmt: skip
    assert (lifted.trajectory.ceiling, lifted.trajectory.min_radius) == (8.0, 0.0)
    with pytest.raises(
        ScenarioError, match=r"trajectory.target must lie strictly below .* z = 8 m"
    ):
        lifted.with_overrides(**{"trajectory.target": [12.0, 8.0, 8.0]})
    crane = CraneModel.from_parameters(lifted.crane)
    limits = resolve_limits(lifted.limits, crane.system)
    plan = plan_profile(FlatMap(crane.system), lifted.trajectory.path(), limits)
    results = run(planned_scenario(lifted, plan))
    check_planned_run(results)
    assert results["hoist"][0] == pytest.approx(5.0, abs=1e-12)  # 8 m rails, load at z = 3 m
    weight = 250.0 * 9.81  # the URDF's hook load, held at rest by M_w = -m g r_w
    assert results["tension"][0] == pytest.approx(weight, rel=1e-12)
    assert results["M_w"][0] == pytest.approx(-weight * 0.15, rel=1e-12)


def test_only_the_rotary_crane_keeps_its_load_off_the_tower_axis() -> None:
    near_axis = {"trajectory.start": [0.3, 0.2, -5.0], "trajectory.target": [6.0, 4.0, -3.0]}
    gantry = load_scenario("gantry_line").with_overrides(**near_axis)  # no tower: no clearance
    assert gantry.trajectory.start == (0.3, 0.2, -5.0)
    rotary = load_scenario("maneuver2_line")
    with pytest.raises(ScenarioError, match=r"0\.36.* m from the tower axis .* min_radius = 0\.5"):
        rotary.with_overrides(**near_axis)
