"""A load that starts off its path across gravity: the hybrid loop's start impulse (control/start.py).

The controller's model starts at rest with its rope vertical; (5.2) asks it at once for the load
acceleration β c across the rope, which only a jump θ* = atan(β|c_h| / (g − β c_z)) of the
swing gives (a load starting c_z high is asked to fall at β c_z at once, leaving the rope a
vertical pull of g − β c_z per unit mass). Its first step answers with the carrier force
m_c a_t + (m_c + m) β c, a_t = −l θ̈ = −l a₀² θ*/Δt² (BDF-k: θ̈_1 = a₀² θ_1 / Δt²): the oracle
below. A start the loop cannot get through (its input guard, Newton) is refused up front, named
as what it is; one that only breaks the crane's limits runs and is a limit violation whose cause
is named (the CLI exits 1 unless --allow-violations); one within them runs; both loops alike.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import one_error_line

from crane_sim.cli import main
from crane_sim.control import compiled_loop, hybrid
from crane_sim.errors import InfeasibleMotionError
from crane_sim.inverse.servo import BDF_COEFFICIENTS
from crane_sim.io.scenario import load_scenario
from crane_sim.runner import (
    CraneModel,
    make_controller,
    make_plant,
    plant_start,
    run,
    solve_inverse,
)
from crane_sim.studies.report import format_violations
from crane_sim.studies.worker import CaseTask, failure_reason, run_case, violation_reason

G = 9.81
GANTRY = {"trolley": 50.0, "bridge": 800.0 + 50.0, "load": 200.0}  # models/gantry_crane.urdf


def gantry(offset, **overrides):
    """gantry_wind (β = 20, l = 6 m at the start) with the real load's mass of the model's."""
    return load_scenario("gantry_wind").with_overrides(
        **{"plant.initial_offset": offset, "plant.load_mass": 200.0, **overrides}
    )


def loop_parts(scenario):
    model = CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, model)
    crane, plant = make_plant(scenario)
    q0 = plant_start(scenario, crane, sol.reference)
    return plant, q0, sol, make_controller(scenario, model, sol)


@pytest.mark.parametrize(
    ("offset", "method", "dt", "name", "carrier"),
    [
        ((0.0, 0.004, 0.0), "bdf1", 0.01, "F_y", "trolley"),
        ((0.0, 0.004, 0.0), "bdf1", 0.005, "F_y", "trolley"),  # 4x: as 1/Δt²
        ((-0.002, 0.0, 0.0), "bdf2", 0.01, "F_x", "bridge"),  # a₀ = 3/2, the bridge and trolley
        ((0.0, 0.004, 0.3), "bdf1", 0.01, "F_y", "trolley"),  # 0.3 m high: g − β c_z = 3.8, 2.7x
    ],
)
def test_the_first_step_is_the_swing_jump_of_the_model_at_rest(
    offset, method, dt, name, carrier
) -> None:
    scenario = gantry(offset, method=method, dt=dt)
    plant, q0, sol, controller = loop_parts(scenario)
    unguarded = np.full(3, np.inf)
    window = hybrid.simulate_reference(plant, q0, sol.t, sol.reference, sol.u, controller, 2,
                                       unguarded)  # fmt: skip
    k = plant.system.input_names.index(name)
    c = np.linalg.norm(offset[:2]) * np.sign(sum(offset[:2]))
    demand, up = (
        scenario.control.beta * x + scenario.control.gains[2] * x * dt for x in (c, offset[2])
    )
    a0 = BDF_COEFFICIENTS[int(method[3:])][0]
    theta = np.arctan(demand / (G - up))  # the model's rope carries g − (β c_z + γ ∫c_z)
    mass = GANTRY[carrier]
    expected = -mass * 6.0 * a0**2 * theta / dt**2 + (mass + GANTRY["load"]) * demand
    assert window.u[k, 0] == pytest.approx(expected, rel=0.02)
    assert abs(window.u[k, 0]) > 50 * np.abs(sol.u[k]).max()  # an impulse, not the path's force


def test_a_vertical_offset_has_no_impulse() -> None:
    plant, q0, sol, controller = loop_parts(gantry((0.0, 0.0, 0.05)))
    window = hybrid.simulate_reference(plant, q0, sol.t, sol.reference, sol.u, controller, 4)
    carriers = np.abs(window.u[:2] - window.u_ff[:2]).max()
    assert carriers < 10.0  # N: the rope takes it
    hoist = plant.system.coordinate_names.index("hoist")
    mass = GANTRY["load"] + plant.system.model.armature[hoist]  # + the winch's J_w / r_w²
    jump = mass * (20 * 0.05 + gantry((0, 0, 0)).control.gains[2] * 0.05 * 0.01) * 0.1  # r_w
    assert window.u[2, 0] - sol.u[2, 1] == pytest.approx(jump, rel=1e-3)


@pytest.fixture(scope="module")
def over_limits():
    """2 mm across the gantry's trolley: 2.5x its F_y limit, 0.2 of the input guard."""
    return run(gantry((0.0, 0.002, 0.0)))


def test_a_start_beyond_the_limits_runs_as_a_named_violation(over_limits) -> None:
    summary = over_limits.summary
    assert summary["closed_loop"]["status"] == "ok"  # the loop recovers from the impulse
    start = summary["start_transient"]
    assert (
        start["limit"] == "inputs.F_y" and start["exceeds_limits"] and start["window_end_s"] == 0.03
    )
    assert 2.0 < start["use"] < 3.0 and 0.1 < start["guard_use"] < 0.3
    first = summary["limits"]["first_violation"]
    assert first["limit"] == "inputs.F_y" and first["time_s"] == 0.0  # at its real time
    assert abs(first["value"]) == pytest.approx(start["peak"], rel=0.05)
    cause = first["cause"]
    assert cause.startswith("the start impulse of the sideways initial offset")
    assert "plant.initial_offset = [0.0, 0.002, 0.0]" in cause and "∝ β|c|/Δt²" in cause
    allowed = float(re.search(r"below about ([0-9.]+) mm sideways it stays within", cause)[1])
    assert allowed * 1e-3 == pytest.approx(start["allowed_offset_m"], rel=0.05)
    # the estimate is the boundary: a bit inside keeps the limits, a bit outside breaks them
    inside = run(gantry((0.0, 0.9e-3 * allowed, 0.0))).summary
    assert 0.7 < inside["limits"]["checks"]["inputs.F_y"]["use"] < 1.0
    assert (
        inside["limits"]["first_violation"] is None
        and not inside["start_transient"]["exceeds_limits"]
    )
    plant, q0, sol, controller = loop_parts(gantry((0.0, 0.002, 0.0)))  # the loops agree on it
    reference = hybrid.simulate_reference(plant, q0, sol.t, sol.reference, sol.u, controller)
    applied = np.vstack([over_limits[name] for name in plant.system.input_names])
    assert np.nanmax(np.abs(reference.u - applied)) < 1e-6 * np.abs(applied).max()
    outside = run(gantry((0.0, 1.15e-3 * allowed, 0.0))).summary["limits"]["first_violation"]
    assert outside["limit"] == "inputs.F_y" and "start impulse" in outside["cause"]


def test_a_start_beyond_the_input_guard_is_refused_with_what_passes_it() -> None:
    with pytest.raises(InfeasibleMotionError) as err:
        run(gantry((0.0, 0.02, 0.0)))
    message = str(err.value)
    assert err.value.time == 0.0
    assert message.startswith("the load's horizontal start offset cannot be followed from rest")
    assert "plant.initial_offset = [0.0, 0.02, 0.0]" in message and "∝ β|c|/Δt²" in message
    assert re.search(r"F_y \(the input guard\) peaks at [0-9.e+]+ N, 2\.[0-9]+x its", message)
    allowed = float(re.search(r"horizontal one below about ([0-9.]+) mm", message)[1]) * 1e-3
    assert 0.008 < allowed < 0.01  # ~9.4 mm passes the guard (the crane's limits: 0.8 mm)
    assert run(gantry((0.0, 0.9 * allowed, 0.0))).summary["start_transient"]["guard_use"] < 1.0


def test_both_loops_name_the_start_impulse_not_a_divergence() -> None:
    plant, q0, sol, controller = loop_parts(gantry((0.0, 0.01, 0.0)))
    messages = []
    for simulate in (compiled_loop.simulate, hybrid.simulate_reference):
        fresh = hybrid.HybridController(
            controller.solver, controller.t, controller.reference, controller.gains
        )
        with pytest.raises(hybrid.ClosedLoopError) as err:
            simulate(plant, q0, sol.t, sol.reference, sol.u, fresh)
        assert err.value.time == 0.01  # the doublet's second half is the larger
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    assert messages[0].startswith("start impulse too large at t = 0.01 s: F_y = ")
    assert "10 mm off its path across gravity" in messages[0]


def test_the_rotary_crane_follows_its_start_or_names_newton() -> None:
    perturbed = load_scenario("perturbed_offset_damping")
    high = run(perturbed.with_overrides(**{"plant.initial_offset": [0.0, 0.01, 0.5]})).summary
    first = high["limits"]["first_violation"]  # the bridge's doublet: 1.7x M_b's limit
    assert (
        first["limit"] == "inputs.M_b"
        and first["time_s"] <= 0.03
        and "start impulse" in first["cause"]
    )
    assert high["closed_loop"]["status"] == "ok"
    sideways = perturbed.with_overrides(**{"plant.initial_offset": [0.0, 0.01, 0.0]})
    results = run(sideways)  # the bridge's doublet, 0.76 of M_b's limit, then the usual decay
    loop = results.summary["closed_loop"]
    assert loop["status"] == "ok" and abs(loop["final_error_m"]["y"]) < 0.01
    assert 0.5 < results.summary["limits"]["checks"]["inputs.M_b"]["use"] < 1.0
    plant, q0, sol, controller = loop_parts(sideways)
    reference = hybrid.simulate_reference(plant, q0, sol.t, sol.reference, sol.u, controller)
    assert np.abs(reference.load - np.vstack([results[c] for c in "xyz"])).max() < 1e-9
    # 1.5 mm at 0.5 m high: the controller's Newton jumps to the mirror root (l < 0) at step 2,
    # inside the allowed range; the refusal says so and does not ask for a smaller offset
    with pytest.raises(InfeasibleMotionError) as err:
        run(perturbed.with_overrides(**{"plant.initial_offset": [0.0, 0.0015, 0.5]}))
    message = str(err.value)
    assert "controller: Newton failed at t = 0.02 s" in message and "l = -" in message
    assert "Newton failing inside the start window" in message and "smaller" not in message


def test_the_start_is_a_case_with_its_reason(over_limits) -> None:
    refused = run_case(CaseTask(0, "c0", gantry((0.0, 0.02, 0.0))))
    assert refused.status.startswith("failed at t = 0 s: the load's horizontal start offset")
    assert failure_reason(refused.status) == (
        "the load's horizontal start offset cannot be followed from rest"
    )
    violating = run_case(CaseTask(1, "c1", gantry((0.0, 0.002, 0.0))))
    assert violating.status == "ok" and violating.violation.startswith("limit exceeded at t = 0 s")
    reason = "inputs.F_y exceeded by the start impulse of the sideways initial offset"
    assert violation_reason(violating.violation) == reason
    assert violation_reason("limit exceeded at t = 2 s: speeds.s = 2.1 m/s is above") == (
        "speeds.s exceeded"
    )
    rows = [
        {"case": "c0", "status": refused.status, "limit_violation": ""},
        {"case": "c1", "status": "ok", "limit_violation": violating.violation},
        {"case": "c2", "status": "ok", "limit_violation": ""},
    ]
    assert (
        format_violations(rows)
        == f"limit-violating: 1 of 3 (33.3 %)\n      1  {reason}  (first: c1)"
    )


def sideways_file(tmp_path: Path, offset: str) -> Path:
    """gantry_wind with the load offset ``offset`` as a scenario file."""
    source = Path(load_scenario("gantry_wind").source).read_text()
    urdf = Path(__file__).resolve().parent.parent / "models" / "gantry_crane.urdf"
    text = source.replace('"../models/gantry_crane.urdf"', f'"{urdf}"')
    text = re.sub(r"^\[plant\].*$", f"[plant]\ninitial_offset = {offset}", text, flags=re.M)
    scenario = tmp_path / "sideways.toml"
    scenario.write_text(text)
    return scenario


def test_the_command_line_refuses_it_in_one_line_and_writes_nothing(tmp_path: Path, capsys) -> None:
    scenario = sideways_file(tmp_path, "[0.0, 0.02, 0.0]")
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--quiet"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "plant.initial_offset = [0.0, 0.02, 0.0]" in line and "allowed:" in line
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["sideways.toml"]


def test_the_command_line_writes_a_violating_start_and_names_its_cause(
    tmp_path: Path, capsys
) -> None:
    scenario = sideways_file(tmp_path, "[0.0, 0.002, 0.0]")
    args = ["run", str(scenario), "--quiet", "--no-rerun", "--no-figures", "--out"]
    assert main([*args, str(tmp_path / "out")]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert f"{scenario}: limit exceeded at t = 0 s: inputs.F_y = " in line
    assert "the start impulse of the sideways initial offset" in line
    assert re.search(r"below about 0\.[0-9]+ mm sideways it stays within the limits", line)
    assert "--allow-violations" in line
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert (
        summary["start_transient"]["exceeds_limits"]
        and (tmp_path / "out" / "trajectory.csv").exists()
    )
    assert main([*args, str(tmp_path / "accepted"), "--allow-violations"]) == 0


def test_a_loop_stopped_at_t0_is_reported_and_drawn_without_warnings(
    tmp_path: Path, capsys
) -> None:
    """One sample (the open-loop replay starting outside the hoist's limits): the report's
    tension has no value and the figures span no time."""
    source = Path(load_scenario("perturbed_offset_damping").source)
    text = source.read_text().replace('"../models/', f'"{source.parent.parent}/models/')
    text = text.replace("[0.0, 0.0, 0.5]", "[0.0, 0.0, 4.8]").replace('"hybrid"', '"open_loop"')
    scenario = tmp_path / "high.toml"
    scenario.write_text(text)
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(  # quiet: a progress bar kept on a captured stderr would be a line more
            ["run", str(scenario), "--method", "flat", "--no-rerun", "-q", "--out", str(out)]
        )
    captured = capsys.readouterr()
    assert code == 1
    assert "joint limits at t = 0 s" in one_error_line(captured.err)
    assert "identical" not in captured.err and "Traceback" not in captured.err
    assert sorted(p.name for p in (out / "figures").iterdir())


def with_limits(tmp_path: Path, name: str, offset: str, limits: str) -> Path:
    """A shipped scenario with its own [limits] and plant.initial_offset, as a file (limits are
    no dotted keys)."""
    source = Path(load_scenario(name).source)
    text = source.read_text().replace('"../models/', f'"{source.parent.parent}/models/')
    text = re.sub(r"^initial_offset = .*$", "", text, flags=re.M)
    text = re.sub(r"^\[plant\].*$", f"[plant]\ninitial_offset = {offset}", text, flags=re.M)
    path = tmp_path / f"{name}_limits.toml"
    path.write_text(f"{text}\n{limits}\n")
    return path


def test_a_limit_the_path_itself_exceeds_is_not_the_offsets(tmp_path: Path) -> None:
    """M_w = 95 N·m is below the winch's holding torque m g r_w = 98.1 N·m: the feedforward
    breaks it from t = 0 with or without an offset, so a 0.1 mm sideways start is no refusal."""
    path = with_limits(
        tmp_path, "perturbed_offset_damping", "[0.0, 1e-4, 0.0]", "[limits.inputs]\nM_w = 95.0"
    )
    first = run(load_scenario(path)).summary["limits"]["first_violation"]
    assert first["limit"] == "inputs.M_w" and first["time_s"] == 0.0
    assert first["value"] == pytest.approx(100.0 * G * 0.1, rel=1e-4)


def test_a_slack_rope_in_the_start_window_is_no_crash(tmp_path: Path) -> None:
    """50 mm across the gantry jerks the rope slack within the start: a lower bound not met at
    all (use None in the limit report) is an unbounded use of the crane's limits, not a crash;
    the guard (6.4x) refuses the start."""
    path = with_limits(tmp_path, "gantry_wind", "[0.0, 0.05, 0.0]", "[limits]\nmin_tension = 500.0")
    with pytest.raises(
        InfeasibleMotionError, match=r"F_y \(the input guard\) peaks at .* 6\.[0-9]+x"
    ):
        run(load_scenario(path))
