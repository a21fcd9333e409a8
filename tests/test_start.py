"""A load that starts off its path across gravity: the hybrid loop's start impulse (control/start.py).

The controller's model starts at rest with its rope vertical; (5.2) asks it at once for the load
acceleration β c across the rope, which only a jump θ* = atan(β|c_h| / (g − β c_z)) of the
swing gives (a load starting c_z high is asked to fall at β c_z at once, leaving the rope a
vertical pull of g − β c_z per unit mass). Its first step answers with the carrier force
m_c a_t + (m_c + m) β c, a_t = −l θ̈ = −l a₀² θ*/Δt² (BDF-k: θ̈_1 = a₀² θ_1 / Δt²): the oracle
below. A start the crane's limits cannot take is refused up front, named as what it is; one
they can take runs, the same in both loops.
"""

from __future__ import annotations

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
from crane_sim.studies.worker import CaseTask, failure_reason, run_case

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
def refused() -> InfeasibleMotionError:
    with pytest.raises(InfeasibleMotionError) as err:
        run(gantry((0.0, 0.01, 0.0)))
    return err.value


def test_a_start_beyond_the_limits_is_refused_with_what_is_allowed(refused) -> None:
    message = str(refused)
    assert refused.time == 0.0
    assert message.startswith("the load's horizontal start offset cannot be followed from rest")
    assert "plant.initial_offset = [0.0, 0.01, 0.0]" in message and "∝ β|c|/Δt²" in message
    assert re.search(r"inputs\.F_y peaks at [0-9.e+]+ N, [0-9.]+x its limit 5000 N", message)
    assert "diverged" not in message
    allowed = float(re.search(r"horizontal one below about ([0-9.]+) mm", message)[1]) * 1e-3
    assert 1e-5 < allowed < 1e-3
    # the estimate is the boundary: a bit inside runs within the crane's limits, outside does not
    inside = run(gantry((0.0, 0.9 * allowed, 0.0)))
    checks = inside.summary["limits"]["checks"]
    assert 0.7 < checks["inputs.F_y"]["use"] < 1.0
    assert inside.summary["limits"]["first_violation"] is None
    with pytest.raises(InfeasibleMotionError, match="cannot be followed from rest"):
        run(gantry((0.0, 1.15 * allowed, 0.0)))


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


def test_the_rotary_crane_refuses_or_follows_its_start_by_its_limits() -> None:
    perturbed = load_scenario("perturbed_offset_damping")
    with pytest.raises(InfeasibleMotionError, match=r"inputs\.M_b peaks at [0-9.e+]+ N·m, 1\.7"):
        run(perturbed.with_overrides(**{"plant.initial_offset": [0.0, 0.01, 0.5]}))
    sideways = perturbed.with_overrides(**{"plant.initial_offset": [0.0, 0.01, 0.0]})
    results = run(sideways)  # the bridge's doublet, 0.76 of M_b's limit, then the usual decay
    loop = results.summary["closed_loop"]
    assert loop["status"] == "ok" and abs(loop["final_error_m"]["y"]) < 0.01
    assert 0.5 < results.summary["limits"]["checks"]["inputs.M_b"]["use"] < 1.0
    plant, q0, sol, controller = loop_parts(sideways)
    reference = hybrid.simulate_reference(plant, q0, sol.t, sol.reference, sol.u, controller)
    assert np.abs(reference.load - np.vstack([results[c] for c in "xyz"])).max() < 1e-9


def test_a_refused_start_is_a_case_with_its_reason() -> None:
    outcome = run_case(CaseTask(0, "c0", gantry((0.0, 0.01, 0.0))))
    assert outcome.status.startswith("failed at t = 0 s: the load's horizontal start offset")
    assert failure_reason(outcome.status) == (
        "the load's horizontal start offset cannot be followed from rest"
    )


def test_the_command_line_refuses_it_in_one_line_and_writes_nothing(tmp_path: Path, capsys) -> None:
    source = Path(load_scenario("gantry_wind").source).read_text()
    urdf = Path(__file__).resolve().parent.parent / "models" / "gantry_crane.urdf"
    text = source.replace('"../models/gantry_crane.urdf"', f'"{urdf}"')
    text = re.sub(r"^\[plant\].*$", "[plant]\ninitial_offset = [0.0, 0.01, 0.0]", text, flags=re.M)
    scenario = tmp_path / "sideways.toml"
    scenario.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--quiet"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "plant.initial_offset = [0.0, 0.01, 0.0]" in line and "allowed:" in line
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["sideways.toml"]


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
        code = main(["run", str(scenario), "--method", "flat", "--no-rerun", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 1
    assert "joint limits at t = 0 s" in one_error_line(captured.err.split("\n", 1)[-1])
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


def test_a_slack_rope_in_the_start_window_is_named(tmp_path: Path) -> None:
    """50 mm across the gantry's bridge jerks the rope slack within the start: a lower bound not
    met at all (use None in the limit report) is the largest excess, not a crash."""
    path = with_limits(tmp_path, "gantry_wind", "[0.0, 0.05, 0.0]", "[limits]\nmin_tension = 500.0")
    with pytest.raises(InfeasibleMotionError) as err:
        run(load_scenario(path))
    message = str(err.value)
    assert re.search(r"min_tension reaches -[0-9.e+]+ N against its limit 500 N \(slack\)", message)
    assert "or a smaller horizontal one at" in message
