"""Limits: URDF defaults, the use of each limit along a run, the CLI's exit code, the flat map."""

from __future__ import annotations

import json
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pytest
from conftest import one_error_line, paper_path, time_grid
from test_generic import gantry_closed_form, gantry_system

from crane_sim.cli import main
from crane_sim.errors import ScenarioError
from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.inverse.servo import ServoEquations
from crane_sim.io.scenario import load_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.model.system import ServoSystem, SystemEvaluator
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.limits import (
    Limit,
    LimitReport,
    Limits,
    check_limits,
    resolve_limits,
    swing_angle,
)
from crane_sim.plan.paths import make_path

FAST = ["--method", "flat", "--no-rerun", "--no-figures"]


@dataclass(frozen=True, eq=False)
class PaperOrderSystem(ServoSystem):
    """The rotary crane listing its coordinates in the paper's order [φ, s, l, θ1, θ2], not in
    Pinocchio's [φ, s, θ1, θ2, l] (as a generic model may): limits must follow the names."""

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return ("phi", "s", "l", "theta1", "theta2")


def test_speed_limits_follow_the_joint_names_not_the_list_order(crane: CraneModel) -> None:
    system = PaperOrderSystem(
        **{f.name: getattr(crane.system, f.name) for f in fields(ServoSystem)}
    )
    limits = {lim.key: lim for lim in resolve_limits(Limits(speeds={"l": 1.5}), system)}
    model = system.model
    hoist = model.joints[model.getJointId("l")].idx_v  # 4 in Pinocchio's order
    assert limits["speeds.l"] == Limit("speeds.l", 1.5, "m/s", "scenario", hoist)
    swing = model.joints[model.getJointId("theta1")].idx_v
    assert limits["speeds.theta1"] == Limit("speeds.theta1", 5.0, "rad/s", "urdf", swing)
    assert limits["inputs.M_w"].unit == "N·m" and limits["inputs.F"].unit == "N"
    # a motion whose only speed is the hoist's: only speeds.l sees it
    dq = np.zeros((5, 3))
    dq[hoist] = [0.0, 1.2, 0.0]
    report = check_limits(tuple(limits.values()), np.arange(3.0), np.zeros((3, 3)), dq,
                          np.zeros(3), np.full(3, 1e3))  # fmt: skip
    assert report.checks["speeds.l"]["peak"] == 1.2 and report.checks["speeds.theta1"]["peak"] == 0


def test_urdf_effort_and_velocity_limits_are_the_defaults(crane: CraneModel) -> None:
    limits = {lim.key: lim for lim in resolve_limits(None, crane.system)}
    # effort of the hoist joint l (1e4 N) times r_w = 0.1 m: the winch torque's bound
    assert limits["inputs.M_w"].bound == pytest.approx(1e4 * crane.inputs[2].winch_radius)
    assert limits["inputs.M_w"].unit == "N·m" and limits["inputs.F"].unit == "N"
    assert (limits["inputs.M_b"].bound, limits["inputs.F"].bound) == (1e5, 1e4)
    assert limits["speeds.phi"].bound == 2.0 and limits["speeds.theta1"].bound == 5.0
    assert {lim.source for lim in limits.values()} == {"urdf"}
    given = Limits(max_swing=0.1, inputs={"F": 60.0}, speeds={"phi": 0.4})
    resolved = {lim.key: lim for lim in resolve_limits(given, crane.system)}
    assert resolved["inputs.F"] == Limit("inputs.F", 60.0, "N", "scenario", 1)
    assert resolved["max_swing"].bound == 0.1 and "min_tension" not in resolved


@pytest.mark.parametrize(
    ("limits", "message"),
    [
        (Limits(inputs={"Mb": 1.0}), "limits.inputs.Mb: the crane has no input named 'Mb'.*M_b"),
        (Limits(speeds={"theta": 1.0}), "limits.speeds.theta: the crane has no coordinate"),
    ],
)
def test_unknown_names_are_refused(crane: CraneModel, limits: Limits, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        resolve_limits(limits, crane.system)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_swing": 2.0}, "limits.max_swing must be > 0 and <= 1.5708 rad"),
        ({"min_tension": -1.0}, "limits.min_tension must be > 0"),
        ({"inputs": {"F": "x"}}, "limits.inputs.F must be a number"),
    ],
)
def test_bad_bounds_name_the_key(kwargs: dict, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        Limits(**kwargs)


def test_check_limits_reports_use_and_first_exceedance() -> None:
    t = np.linspace(0.0, 1.0, 11)
    u = np.vstack([np.linspace(0, 10, 11), np.zeros(11), np.full(11, np.nan)])
    dq = np.zeros((5, 11))
    dq[0] = -0.1 * np.arange(11)
    tension = np.full(11, 50.0)
    tension[7] = 20.0
    limits = (
        Limit("inputs.a", 8.0, "N", "scenario", 0),
        Limit("inputs.c", 1.0, "N", "scenario", 2),  # all NaN: nothing to report
        Limit("speeds.p", 2.0, "rad/s", "urdf", 0),
        Limit("min_tension", 25.0, "N", "scenario"),
    )
    report = check_limits(limits, t, u, dq, np.zeros(11), tension)
    assert report.checks["inputs.a"]["use"] == pytest.approx(10 / 8)
    assert report.checks["inputs.a"]["first_exceeded_s"] == pytest.approx(0.9)
    assert "inputs.c" not in report.checks
    assert report.checks["speeds.p"]["use"] == pytest.approx(0.5)
    assert report.checks["speeds.p"]["first_exceeded_s"] is None
    assert report.checks["min_tension"]["use"] == pytest.approx(25 / 20)
    assert report.first_violation["limit"] == "min_tension"
    assert report.first_violation["time_s"] == pytest.approx(0.7)
    assert "min_tension = 20 N is below its bound 25 N" in report.message()
    barely = LimitReport({}, {"limit": "inputs.F", "time_s": 7.491, "value": 40.0031,
                              "bound": 40.0, "unit": "N"})  # fmt: skip
    assert "inputs.F = 40.003 N is above its bound 40 N" in barely.message()  # not "40 ... 40"


def test_flat_map_equals_the_closed_form_on_the_rotary_crane(crane, flat: FlatnessSolver) -> None:
    t = time_grid(0.05)
    reference = paper_path("cylindrical").reference(t)
    exact = flat.solve(t, reference)
    motion = FlatMap(crane.system).solve(reference, t)
    np.testing.assert_allclose(crane.to_paper(motion.q), exact.q, atol=1e-11)
    np.testing.assert_allclose(crane.to_paper(motion.dq), exact.dq, atol=1e-11)
    np.testing.assert_allclose(crane.to_paper(motion.ddq), exact.ddq, atol=1e-11)
    np.testing.assert_allclose(motion.u, exact.u, atol=1e-9 * np.abs(exact.u).max())
    np.testing.assert_allclose(motion.tension, exact.tension, rtol=1e-12)
    q = exact.q
    np.testing.assert_allclose(motion.swing, np.arccos(np.cos(q[3]) * np.cos(q[4])), atol=1e-9)
    still = np.zeros_like(motion.q)
    rope = ServoEquations(crane.system).rope_support(motion.q, still, still).rope
    np.testing.assert_allclose(swing_angle(rope), motion.swing, atol=1e-9)


def test_flat_map_works_on_the_gantry_crane() -> None:
    """No rotary formula inside: the gantry's q from its own closed form, u checked by RNEA."""
    system = gantry_system()
    path = make_path("line", (1.0, -2.0, -6.0), (8.0, 3.0, -2.5), 9.0, 2.5)
    t = np.linspace(0.0, 9.0, 91)
    reference = path.reference(t)
    motion = FlatMap(system).solve(reference, t)
    np.testing.assert_allclose(motion.q, gantry_closed_form(reference), atol=1e-10)
    evaluator = SystemEvaluator(system)
    for j in range(0, t.size, 9):
        tau = evaluator.inverse_dynamics(motion.q[:, j], motion.dq[:, j], motion.ddq[:, j])
        np.testing.assert_allclose(system.actuation.T @ motion.u[:, j], tau, atol=1e-8)
    assert motion.u[2, 0] == pytest.approx(-200.0 * 9.81)


SCENARIO = """
[crane]
load_mass = 300.0
[trajectory]
kind = "line"
start = [5.0, 0.0, -5.0]
target = [5.0, 4.0, -3.0]
duration = 8.0
accel_time = 2.0
[solver]
dt = 0.04
[limits]
max_swing = 0.03
[limits.inputs]
F = 5000.0
"""


def test_a_run_that_exceeds_a_limit_writes_its_results_and_exits_1(tmp_path: Path, capsys) -> None:
    scenario = tmp_path / "tight.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), *FAST]) == 1
    captured = capsys.readouterr()
    line = one_error_line(captured.err)
    assert "limit exceeded at t = " in line and "max_swing" in line and "--allow-violations" in line
    assert "limit max_swing" in captured.out and "EXCEEDED from t = " in captured.out
    summary = json.loads((out / "summary.json").read_text())
    swing = summary["limits"]["checks"]["max_swing"]
    assert (
        swing["use"] > 1
        and swing["first_exceeded_s"] == summary["limits"]["first_violation"]["time_s"]
    )
    assert summary["limits"]["checks"]["inputs.F"]["use"] < 1
    assert main(["run", str(scenario), "--out", str(out), *FAST, "--allow-violations"]) == 0


def test_limits_table_round_trips_and_names_bad_keys(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    loaded = load_scenario(scenario)
    assert loaded.limits == Limits(max_swing=0.03, inputs={"F": 5000.0})
    assert loaded.to_dict()["limits"] == {"max_swing": 0.03, "inputs": {"F": 5000.0}}
    scenario.write_text(SCENARIO.replace("max_swing", "swing = 1\nmax_swing"), encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"unknown key limits\.swing"):
        load_scenario(scenario)
    scenario.write_text(SCENARIO.replace("F = 5000.0", "Fx = 1.0"), encoding="utf-8")
    assert main(["validate", str(scenario)]) == 2  # the names are the crane's: checked there
