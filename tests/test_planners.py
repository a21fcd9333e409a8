"""The planners: profile (bisection on the flat map) and optimal (IPOPT), on coarse problems."""

from __future__ import annotations

import json
import os
import shutil
import signal
import threading
import tomllib
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from conftest import one_error_line
from test_generic import gantry_system

import crane_sim
from crane_sim.cli import main
from crane_sim.errors import InfeasibleMotionError
from crane_sim.io.folders import MANIFEST
from crane_sim.io.planned import MAX_PLANNED_STEPS, planned_scenario, write_plan
from crane_sim.io.scenario import load_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.model.parameters import DEFAULT_URDF, CraneParameters
from crane_sim.plan.assess import assess
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.limits import Limits, resolve_limits
from crane_sim.plan.optimal_planner import OptimalOptions, plan_optimal
from crane_sim.plan.paths import make_path
from crane_sim.plan.profile_planner import DENSE_STEP, plan_profile
from crane_sim.plan.splines import TimedSpline

LIMITS = Limits(max_swing=0.06, min_tension=100.0, inputs={"M_b": 900.0, "F": 60.0},
                speeds={"phi": 0.4})  # fmt: skip
COARSE = OptimalOptions(intervals=6, samples_per_interval=6, refinements=6)


@pytest.fixture(scope="module")
def heavy() -> tuple[FlatMap, tuple]:
    crane = CraneModel.from_parameters(CraneParameters(load_mass=300.0))
    return FlatMap(crane.system), resolve_limits(LIMITS, crane.system)


@pytest.fixture(scope="module")
def short_path():
    return make_path("line", (5.0, 0.0, -5.0), (4.0, 3.0, -3.5), 10.0, 2.5)


@pytest.fixture(scope="module")
def profile_plan(heavy, short_path):
    flat, limits = heavy
    return plan_profile(flat, short_path, limits)


def test_profile_plan_is_the_shortest_feasible_duration(heavy, short_path, profile_plan) -> None:
    flat, limits = heavy
    duration = profile_plan.duration
    assert profile_plan.assessment.feasible
    # brute force around the answer: 2 ms shorter breaks a limit, the plan keeps them all
    shorter = assess(flat, short_path.with_duration(duration - 2e-3), limits, DENSE_STEP)
    assert not shorter.feasible and shorter.worst_use > 1.0
    assert max(c["use"] for c in profile_plan.assessment.report.checks.values()) > 0.999
    # shape and tau0/tau kept
    assert profile_plan.path.profile.accel_time / duration == pytest.approx(0.25)
    assert profile_plan.path.start == short_path.start


def test_optimal_plan_is_faster_and_keeps_the_limits_between_its_samples(
    heavy, short_path, profile_plan
) -> None:
    flat, limits = heavy
    plan = plan_optimal(flat, short_path, limits, COARSE, profile=profile_plan)
    assert plan.stats["result"] == "optimal"
    assert plan.duration < 0.9 * profile_plan.duration
    assert isinstance(plan.path, TimedSpline)
    ends = plan.path.reference(np.array([0.0, plan.duration]))
    np.testing.assert_allclose(ends[0].T, [short_path.start, short_path.target], atol=1e-12)
    np.testing.assert_allclose(ends[1:], 0.0, atol=1e-10)  # rest to rest
    dense = assess(flat, plan.path, limits, 2e-4)  # finer than the planner's own 1 ms check
    assert dense.worst_use <= 1.0
    # the planned scenario, solved by the DAE (bdf4), keeps every limit and tracks the path
    base = crane_sim.Scenario(crane=CraneParameters(load_mass=300.0), limits=LIMITS)
    planned = planned_scenario(base, plan).with_overrides(method="bdf4")
    results = crane_sim.run(planned)
    assert results.summary["limits"]["first_violation"] is None
    assert results.summary["errors"]["max_constraint_violation_m"] < 1e-9
    uses = [c["use"] for c in results.summary["limits"]["checks"].values()]
    assert max(uses) == pytest.approx(dense.worst_use, abs=2e-3)


def test_optimal_plan_recovers_when_a_joint_limit_breaks_between_its_samples() -> None:
    """Three waypoints high under the girder: the coarse problem lifts the load to the hoist's
    lower limit (l ≥ 0.3 m) at its samples and 3 cm past it in between. The planner must add
    samples there and tighten the bound, not fall back to the profile plan."""
    crane = CraneModel.from_parameters(CraneParameters(load_mass=180.0))
    flat = FlatMap(crane.system)
    limits = resolve_limits(
        Limits(max_swing=0.05, min_tension=200.0, inputs={"M_b": 700.0, "F": 50.0},
               speeds={"phi": 0.35}), crane.system,
    )  # fmt: skip
    points = ((5.0, 0.0, -1.0), (4.5, 1.5, -0.8), (3.5, 2.5, -1.0))
    path = make_path("waypoints", points[0], points[-1], 8.0, 2.0, points=points)
    profile = plan_profile(flat, path, limits)
    options = OptimalOptions(intervals=6, samples_per_interval=4, refinements=6)
    plan = plan_optimal(flat, path, limits, options, profile=profile)
    rounds = plan.stats["rounds"]
    assert rounds[0]["dense_check"].startswith("l = 0.27")  # the breach between samples
    assert rounds[0]["refinement"]["tightened"]["joints.l"] > 0.02
    assert rounds[0]["refinement"]["added_samples_s"]
    assert plan.fallback is None and plan.stats["result"] == "optimal"
    assert plan.duration < 0.75 * profile.duration
    assert rounds[-1]["samples"] > rounds[0]["samples"]
    dense = assess(flat, plan.path, limits, 2e-4)
    assert dense.feasible and dense.worst_use <= 1.0
    hoist = flat.system.coordinate_names.index("l")
    assert dense.motion.q[hoist].min() >= 0.3
    passed = [np.linalg.norm(plan.path.waypoints - p, axis=1).min() for p in points]
    assert max(passed) < 1e-12  # every waypoint is a node of the planned spline


def test_optimal_planner_says_why_it_kept_the_profile_plan(heavy, short_path, profile_plan) -> None:
    flat, limits = heavy
    options = OptimalOptions(intervals=6, samples_per_interval=6, max_iter=2)
    plan = plan_optimal(flat, short_path, limits, options, profile=profile_plan)
    assert plan.fallback == "IPOPT did not solve the problem (Maximum_Iterations_Exceeded)"
    assert plan.path == profile_plan.path and plan.stats["result"] == "profile"
    document = plan.to_dict()
    assert document["fallback"] == plan.fallback
    assert document["solver"]["rounds"][0]["return_status"] == "Maximum_Iterations_Exceeded"


def test_plan_json_holds_no_infinity(heavy, short_path, profile_plan, tmp_path: Path) -> None:
    """A statistic that is not finite (a dense check with no motion has worst use ∞) is written
    as null; plan.json is strict JSON and writing it never fails after the planning is done."""
    stats = {**profile_plan.stats, "worst_use": float("inf"), "nan": np.float64("nan")}
    result = replace(profile_plan, stats=stats)
    base = crane_sim.Scenario(crane=CraneParameters(load_mass=300.0), limits=LIMITS)
    write_plan(tmp_path / "plan", planned_scenario(base, result), result, None, figures=False)

    def refuse(constant: str) -> None:
        raise AssertionError(f"plan.json holds {constant}")

    text = (tmp_path / "plan" / "plan.json").read_text(encoding="utf-8")
    plan = json.loads(text, parse_constant=refuse)
    assert plan["solver"]["worst_use"] is None and plan["solver"]["nan"] is None
    assert plan["duration"] == pytest.approx(profile_plan.duration)


def test_a_timed_path_that_leaves_the_reach_names_its_point_not_the_start(heavy) -> None:
    """Times [0, 1e-9, 10] make the spline through the points overshoot by 1e28 m: the message
    blamed 'the start [5.0, 0.0, -5.0] m', which is in reach (the error's time was 0 for any point)."""
    flat, _ = heavy
    points = [(5.0, 0.0, -5.0), (4.0, 1.0, -4.0), (4.0, 3.0, -3.5)]
    path = make_path("waypoints", points[0], points[-1], 10.0, 2.5, points=points,
                     times=(0.0, 1e-9, 10.0))  # fmt: skip
    with pytest.raises(InfeasibleMotionError, match=r"the path leaves the crane's reach: .* at \["):
        plan_profile(flat, path, resolve_limits(Limits(), flat.system))


@pytest.mark.parametrize(
    ("limits", "points", "message"),
    [
        (Limits(inputs={"M_w": 200.0}), [(5.0, 0.0, -5.0), (4.0, 3.0, -3.5)],
         r"limits.inputs.M_w = 200 N·m is below the 294.3 N·m that holding the 300 kg load"),
        (Limits(min_tension=3000.0), [(5.0, 0.0, -5.0), (4.0, 3.0, -3.5)],
         r"limits.min_tension = 3000 N exceeds the load's weight m g = 2943 N"),
        # at the weight itself: every vertical stop dips below it, no duration keeps it
        (Limits(min_tension=2943.0), [(5.0, 0.0, -5.0), (4.0, 3.0, -3.5)],
         r"limits.min_tension = 2943 N leaves no margin below the load's weight m g = 2943 N.*99.99 %"),
        (Limits(), [(5.0, 0.0, -5.0), (12.0, 0.0, -3.0)], r"the target \[12.0, 0.0, -3.0\] m is out of reach: .* s = 12"),
        # a waypoint out of reach, between two that are not
        (Limits(), [(5.0, 0.0, -5.0), (10.2, 1.0, -3.0), (4.0, 3.0, -3.5)],
         r"waypoint 1 \[10.2, 1.0, -3.0\] m is out of reach: .* s = 10.25, outside .*\[0.5, 9.8\]"),
        # every waypoint in reach, the spline through them dips below the hoist's range
        (Limits(), [(5.0, 0.0, -9.7), (5.0, 3.0, -9.79), (4.0, 4.0, -9.0)],
         r"the path's point \[.*\] m \(at t = .* s as given, where the spline through waypoints "
         r"[01] and [12] swings out: .*\) is out of reach: .* l = 9.8"),
    ],
)  # fmt: skip
def test_infeasible_requests_name_the_limit(heavy, limits, points, message) -> None:
    flat, _ = heavy
    path = make_path("waypoints", points[0], points[-1], 10.0, 2.5, points=points)
    with pytest.raises(InfeasibleMotionError, match=message):
        plan_profile(flat, path, resolve_limits(limits, flat.system))


def test_a_slow_plan_is_solved_in_a_bounded_number_of_steps(profile_plan) -> None:
    """A plan 1000 times slower than asked (a tiny limit) keeps the time step only up to
    MAX_PLANNED_STEPS steps; with the scenario's Δt it would take 10⁶ steps and fail the run."""
    slow = replace(profile_plan, path=profile_plan.path.with_duration(1e4))
    base = crane_sim.Scenario(crane=CraneParameters(load_mass=300.0), limits=LIMITS)
    planned = planned_scenario(base.with_overrides(dt=0.01), slow)
    assert planned.trajectory.duration == pytest.approx(1e4)
    assert round(1e4 / planned.solver.dt) == MAX_PLANNED_STEPS
    quick = planned_scenario(base.with_overrides(dt=0.01), profile_plan)
    assert quick.solver.dt == pytest.approx(0.01, rel=1e-3)  # the user's step, adjusted to divide τ


def test_profile_planner_works_on_the_gantry_crane() -> None:
    system = gantry_system()
    flat = FlatMap(system)
    limits = resolve_limits(Limits(max_swing=0.05, inputs={"F_x": 400.0}), system)
    path = make_path("line", (1.0, -2.0, -6.0), (8.0, 3.0, -2.5), 20.0, 5.0)
    plan = plan_profile(flat, path, limits)
    uses = {k: c["use"] for k, c in plan.assessment.report.checks.items()}
    assert max(uses.values()) > 0.999 and plan.duration < 20.0
    assert not assess(flat, path.with_duration(plan.duration - 2e-3), limits, DENSE_STEP).feasible


PLAN_SCENARIO = """
name = "short"
[crane]
load_mass = 300.0
[trajectory]
kind = "line"
start = [5.0, 0.0, -5.0]
target = [4.0, 3.0, -3.5]
duration = 10.0
accel_time = 2.5
[solver]
method = "flat"
dt = 0.05
[limits]
max_swing = 0.06
[limits.inputs]
F = 60.0
"""


def test_plan_command_writes_a_runnable_plan(tmp_path: Path, capsys, monkeypatch) -> None:
    """A crane of the user's own (a URDF beside the scenario, named relatively): planned.toml
    names it absolutely, so the plan folder runs when moved elsewhere and run from anywhere."""
    (tmp_path / "my").mkdir()
    shutil.copy(DEFAULT_URDF, tmp_path / "my" / "crane.urdf")
    scenario = tmp_path / "short.toml"
    scenario.write_text(PLAN_SCENARIO.replace("[crane]\n", '[crane]\nurdf = "my/crane.urdf"\n'))
    out = tmp_path / "plan"
    argv = ["plan", str(scenario), "--method", "profile", "--out", str(out)]
    assert main([*argv, "--figure-format", "pdf"]) == 0
    assert [p.name for p in (out / "figures").iterdir()] == ["limits.pdf"]
    assert main(argv) == 0  # replaces the earlier plan folder
    report = capsys.readouterr().out
    assert "active limits:" in report and "check run of planned.toml (flat)" in report
    assert sorted(p.name for p in out.iterdir()) == [
        MANIFEST,
        "figures",
        "plan.json",
        "planned.toml",
    ]
    assert (out / "figures" / "limits.png").stat().st_size > 10_000
    plan = json.loads((out / "plan.json").read_text())
    assert set(plan) >= {"duration", "active_limits", "margins", "solver", "verification"}
    assert plan["verification"]["first_violation"] is None
    data = tomllib.loads((out / "planned.toml").read_text())
    assert data["trajectory"]["duration"] == pytest.approx(plan["duration"])
    assert data["crane"]["urdf"] == str(tmp_path / "my" / "crane.urdf")
    planned = load_scenario(out / "planned.toml")
    assert planned.limits == load_scenario(scenario).limits
    moved = tmp_path / "elsewhere" / "moved_plan"
    shutil.copytree(out, moved)
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert main(["run", "moved_plan/planned.toml", "--out", "run",
                 "--no-rerun", "--no-figures", "-q"]) == 0  # fmt: skip
    # infeasible: exit 1, one line naming the limit, nothing written
    scenario.write_text(PLAN_SCENARIO.replace("F = 60.0", "M_w = 10.0"), encoding="utf-8")
    assert main(["plan", str(scenario), "--out", str(tmp_path / "bad")]) == 1
    assert "limits.inputs.M_w = 10 N·m is below" in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "bad").exists()


def test_ctrl_c_inside_ipopt_stops_the_plan_and_exits_130(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    """casadi swallows a KeyboardInterrupt raised inside IPOPT (status NonIpopt_Exception_Thrown):
    the optimal planner fell back to the profile plan, wrote it and exited 0 after a Ctrl-C."""
    real = ca.nlpsol

    class CtrlCDuringTheSolve:
        def __init__(self, solver: ca.Function) -> None:
            self.solver = solver

        def stats(self) -> dict:
            return self.solver.stats()

        def __call__(self, **args):
            inside, done = threading.Event(), threading.Event()

            def ctrl_c() -> None:
                if inside.wait(5.0) and not done.wait(0.02):  # 20 ms into IPOPT
                    os.kill(os.getpid(), signal.SIGINT)

            threading.Thread(target=ctrl_c, daemon=True).start()
            inside.set()
            try:
                return self.solver(**args)
            finally:
                done.set()

    monkeypatch.setattr(ca, "nlpsol", lambda *a, **k: CtrlCDuringTheSolve(real(*a, **k)))
    scenario = tmp_path / "short.toml"
    scenario.write_text(PLAN_SCENARIO, encoding="utf-8")
    out = tmp_path / "plan"
    assert main(["plan", str(scenario), "--method", "optimal", "--out", str(out), "-q"]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error:" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.toml"]


def test_a_failed_check_run_keeps_the_plan_and_exits_1(tmp_path: Path, capsys, monkeypatch) -> None:
    """The plan is the work: a check run that fails after it (here a solver failure) is reported
    in plan.json and named on stderr, exit 1, and the plan is written all the same."""
    import crane_sim.runner as runner
    from crane_sim.errors import SolverError

    def failing(scenario):
        raise SolverError("Newton did not converge at t = 3.2 s")

    monkeypatch.setattr(runner, "run", failing)
    scenario = tmp_path / "short.toml"
    scenario.write_text(PLAN_SCENARIO, encoding="utf-8")
    out = tmp_path / "plan"
    assert main(["plan", str(scenario), "--out", str(out), "--no-figures", "-q"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "the check run of the planned scenario failed: Newton did not converge" in line
    plan = json.loads((out / "plan.json").read_text())
    assert plan["verification"]["error"] == "Newton did not converge at t = 3.2 s"
    assert load_scenario(out / "planned.toml").trajectory.duration == pytest.approx(
        plan["duration"]
    )


def test_plan_of_a_closed_loop_scenario_plans_the_feedforward_and_says_so(
    tmp_path: Path, capsys
) -> None:
    """[control] + [plant]: the plan is the feedforward of the control model; planned.toml keeps
    both tables, and plan.json's closed_loop reports the planned scenario's closed-loop run."""
    text = PLAN_SCENARIO.replace('method = "flat"', 'method = "bdf1"')
    text += '[control]\nmode = "hybrid"\nbeta = 10.0\n[plant]\ninitial_offset = [0.0, 0.0, 0.05]\n'
    text += "trolley_damping = 40.0\n"
    scenario = tmp_path / "loop.toml"
    scenario.write_text(text, encoding="utf-8")
    out = tmp_path / "plan"
    assert main(["plan", str(scenario), "--out", str(out), "--no-figures"]) == 0
    report = capsys.readouterr().out
    assert "planned: the feedforward of the control model ([crane])" in report
    plan = json.loads((out / "plan.json").read_text())
    loop = plan["closed_loop"]
    assert loop["note"].startswith("planned: the feedforward") and loop["method"] == "bdf1"
    # the offset and the damping make the hybrid controller work: F leaves the feedforward's use
    assert loop["uses"]["inputs.F"] != pytest.approx(plan["verification"]["uses"]["inputs.F"])
    assert plan["verification"]["worst_use"] <= 1.0
    planned = load_scenario(out / "planned.toml")
    assert planned.control.mode == "hybrid" and planned.plant.trolley_damping == 40.0
    # the shipped crane is not named by a path (it resolves wherever crane_sim is installed)
    assert "urdf" not in tomllib.loads((out / "planned.toml").read_text())["crane"]
