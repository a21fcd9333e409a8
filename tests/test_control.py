"""Plant (forward dynamics) and hybrid control (5.2) in closed loop (issue 5)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import paper_path, time_grid

from crane_sim.control.hybrid import ClosedLoopError, Gains, HybridController
from crane_sim.control.plant import Plant, PlantOptions
from crane_sim.inverse.servo import ServoOptions, ServoSolver
from crane_sim.io.scenario import ControlSpec, PlantSpec, load_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.runner import StoppedRunError, plant_crane, run

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def test_swinging_load_conserves_energy(crane: CraneModel) -> None:
    """No damping, constant winch torque holding m g: E = T + V − (Bᵀu)·q is conserved."""
    plant = Plant(crane.system, options=PlantOptions(substeps=10))
    q = crane.to_pin(np.array([0.0, 5.0, 5.0, 0.05, 0.03]))
    v = np.zeros(5)
    u = np.array([0.0, 0.0, -100 * 9.81 * 0.1])
    work = crane.system.actuation.T @ u

    def energy(q: np.ndarray, v: np.ndarray) -> float:
        return plant.energy(q, v) - work @ q

    e0, drift = energy(q, v), 0.0
    for n in range(2000):
        q, v = plant.step(n * 0.01, q, v, u, 0.01)
        drift = max(drift, abs(energy(q, v) - e0))
    assert np.abs(v).max() > 0.05  # it really swings and moves
    assert drift / abs(e0) < 1e-6


def test_plant_forward_dynamics_inverts_the_closed_form(crane: CraneModel, flat) -> None:
    """ABA with the exact u of the closed form gives back the exact q̈."""
    t = np.array([3.0, 9.0, 17.0])
    sol = flat.solve(t, paper_path("cylindrical").reference(t))
    plant = Plant(crane.system)
    for i in range(t.size):
        acc = plant.acceleration(
            0.0, crane.to_pin(sol.q[:, i]), crane.to_pin(sol.dq[:, i]), sol.u[:, i]
        )
        np.testing.assert_allclose(crane.to_paper(acc), sol.ddq[:, i], atol=1e-9)


def test_controller_without_errors_is_the_inverse_model(crane: CraneModel) -> None:
    t = time_grid(0.01, duration=20.0)
    reference = paper_path("cylindrical").reference(t)
    solver = ServoSolver(crane.system, ServoOptions(order=2))
    controller = HybridController(solver, t, reference, Gains.critically_damped(10.0))
    inputs = np.column_stack(
        [controller.step(n, np.zeros(3), np.zeros(3)) for n in range(t.size - 1)]
    )
    open_loop = solver.solve(t, reference[0], reference[2])
    np.testing.assert_array_equal(inputs, open_loop.u[:, 1:])


def test_gains_default_to_critical_damping() -> None:
    gains = Gains.critically_damped(10.0)
    assert gains.alpha**2 == pytest.approx(80.0)
    assert 32 * gains.gamma == pytest.approx(gains.alpha * gains.beta)


@pytest.fixture(scope="module")
def perturbed():
    return load_scenario(SCENARIOS / "perturbed_offset_damping.toml")


@pytest.fixture(scope="module")
def literal():
    """Fig. 6 with the paper's D_α = 15 read as N·m·s on the winch angle (1500 N·s/m on l)."""
    return load_scenario(SCENARIOS / "perturbed_offset_damping_literal.toml")


def test_fig6_offset_is_damped_and_vanishes_at_the_target(perturbed) -> None:
    """Section 6.3 / Fig. 6 with D_α = 15 N·s/m on l: the 0.5 m offset "is quickly damped", M_b is
    not changed, F and M_w differ from the feedforward while s, l move and the differences
    "vanish at the target point"."""
    results = run(perturbed)
    t, ez = results.t, results["ez"]
    # the plant's damping on l is D_α / r_w² = 0.15 N·m·s / (0.1 m)² = 15 N·s/m, force −15 l̇
    assert plant_crane(perturbed).damping_vector == pytest.approx(
        [0.0, 75.0, 15.0, 0.0, 0.0], rel=1e-12
    )
    assert ez[0] == pytest.approx(0.5, abs=1e-9)
    # measured: e_z(2 s) = −33.4 mm, max |e_z| from 5 s 57.4 mm; at 20 s e = (1.75, −6.0, 1.7) mm
    assert ez[np.argmin(np.abs(t - 2.0))] == pytest.approx(-0.0334, abs=0.002)
    assert np.abs(ez[t >= 5.0 - 1e-9]).max() <= 0.1
    for axis in ("ex", "ey", "ez"):
        assert abs(results[axis][-1]) <= 0.01, axis
    assert np.abs(results["M_b"] - results["M_b_ff"]).max() < 2.0  # of a 187 N·m peak
    assert np.abs(results["F"] - results["F_ff"]).max() > 5.0  # D_s compensated
    assert abs(results["M_w"][-2] - results["M_w_ff"][-2]) < 0.05  # of 98 N·m: l̇ → 0


def test_literal_winch_damping_is_held_but_not_damped_away(literal) -> None:
    """The paper's D_α = 15 read as N·m·s on the winch angle (1500 N·s/m on l): stable, the offset
    is held within bounds; larger β tracks closer (Fig. 7)."""
    finals = {}
    # measured: β = 10 max |ex|, |ey| 7.6, 6.7 mm, |ez| after 3 s 282 mm; β = 30: 3.1, 3.4, 142 mm
    bounds = {10.0: (0.009, 0.30), 30.0: (0.004, 0.16)}
    for beta, (horizontal, vertical) in bounds.items():
        results = run(replace(literal, control=ControlSpec(mode="hybrid", beta=beta)))
        ez = results["ez"]
        assert ez[0] == pytest.approx(0.5, abs=1e-9)
        assert np.abs(ez[results.t > 3.0]).max() < vertical
        assert np.abs(results["ex"]).max() < horizontal
        assert np.abs(results["ey"]).max() < horizontal
        # the feedforward of the control model is unchanged, the applied F, M_w differ
        assert np.abs(results["F"] - results["F_ff"]).max() > 1.0
        finals[beta] = abs(ez[-1])
    assert finals[30.0] < 0.5 * finals[10.0]


def test_open_loop_replay_keeps_the_offset_and_drifts_with_damping(perturbed) -> None:
    """Feedforward alone: nothing removes the 0.5 m offset; unmodelled damping adds a drift."""
    open_loop = ControlSpec(mode="open_loop")
    undamped = run(
        replace(perturbed, control=open_loop, plant=PlantSpec(initial_offset=(0, 0, 0.5)))
    )
    assert undamped["ez"][-1] == pytest.approx(0.5, abs=0.01)
    np.testing.assert_array_equal(undamped["M_b"], undamped["M_b_ff"])
    damped = run(replace(perturbed, control=open_loop))
    assert damped["ez"][-1] < -1.0  # the winch damping holds the load back while paying in


def test_wind_gust_is_compensated() -> None:
    """Section 6.3 / Fig. 9: the gust along −X shows in Δx; Δy, Δz stay at the mm level."""
    results = run(load_scenario(SCENARIOS / "wind_gust.toml"))
    summary = results.summary["closed_loop"]["max_abs_error_m"]
    assert 0.005 < summary["x"] < 0.05
    assert summary["y"] < 0.003 and summary["z"] < 0.001
    assert results["ex"][np.argmin(np.abs(results.t - 10.0))] < 0  # pushed along −X


def test_a_wind_that_stays_on_leaves_the_rope_out_of_plumb_at_the_target() -> None:
    """Section 6.3 / Fig. 9 with the force still on at t = 20 s (wind_blow): Δx up to 33 mm (its
    level is chosen for that), Δy within the paper's 0.4 mm; at the target the rope is out of
    plumb and φ, s differ from the reference motion, as the paper describes."""
    results = run(load_scenario(SCENARIOS / "wind_blow.toml"))
    errors = results.summary["closed_loop"]["max_abs_error_m"]
    # measured: 32.985, 0.256, 0.563 mm; at 20 s φ −4.16°, s −185 mm off, θ1 −5.86°, θ2 5.04°
    assert errors["x"] == pytest.approx(0.033, abs=0.0005)
    assert errors["y"] < 0.0004 and errors["z"] < 0.0007
    feedforward = results.extra["feedforward"].q
    assert np.degrees(results["phi"][-1] - feedforward[0][-1]) == pytest.approx(-4.16, abs=0.05)
    assert results["s"][-1] - feedforward[1][-1] == pytest.approx(-0.185, abs=0.002)
    swing = np.hypot(results["theta1"][-1], results["theta2"][-1])
    # the rope leans with the wind: tan(lean) ≈ F / (m g) = 133 / 981
    assert np.tan(swing) == pytest.approx(133.0 / 981.0, rel=0.02)


def test_diverging_loop_stops_with_time_and_keeps_results(perturbed) -> None:
    wild = replace(perturbed, control=ControlSpec(mode="hybrid", beta=3000.0))
    with pytest.raises(StoppedRunError, match=r"at t = [0-9.]+ s") as err:
        run(wild)
    partial = err.value.results
    assert 1 < partial.t.size < 2001
    assert partial.summary["closed_loop"]["status"].startswith("failed")
    assert np.all(np.isfinite(partial["ez"]))


def test_start_outside_joint_limits_is_named(perturbed) -> None:
    from crane_sim.errors import InfeasibleMotionError

    high = replace(perturbed, plant=PlantSpec(initial_offset=(0.0, 0.0, 4.8)))
    with pytest.raises(
        InfeasibleMotionError, match=r"plant starts outside its joint limits .* l = 0\.2"
    ):
        run(high)
    # with the closed-form feedforward there is no pre-flight: the loop itself stops at t = 0
    replay = replace(high, control=ControlSpec(mode="open_loop")).with_overrides(method="flat")
    with pytest.raises(ClosedLoopError, match=r"joint limits at t = 0 s: l = 0\.2"):
        run(replay)


@pytest.mark.parametrize("loop", ["compiled", "reference"])
def test_non_finite_control_is_named(crane: CraneModel, loop: str) -> None:
    from crane_sim.control import compiled_loop, hybrid

    simulate = {"compiled": compiled_loop.simulate, "reference": hybrid.simulate_reference}[loop]
    t = time_grid(0.01, duration=1.0)
    feedforward = np.tile(np.array([[0.0], [0.0], [-98.1]]), t.size)
    feedforward[:, 11] = np.nan  # the input held on [t_10, t_11]
    reference = paper_path("cylindrical").reference(t)
    q0 = crane.to_pin(np.array([0.0, 5.0, 5.0, 0.0, 0.0]))
    with pytest.raises(ClosedLoopError, match=r"non-finite control at t = 0\.1 s: M_b, F, M_w"):
        simulate(Plant(crane.system), q0, t, reference, feedforward, None)


def test_stopped_sample_has_no_input_and_the_summary_stays_finite(literal) -> None:
    wild = replace(literal, control=ControlSpec(mode="hybrid", beta=3000.0))
    with pytest.raises(ClosedLoopError, match=r"control diverged at t = [0-9.]+ s: M_\w") as err:
        run(wild)
    partial = err.value.results
    for name in ("M_b", "F", "M_w", "tension"):
        assert np.isnan(partial[name][-1]) and np.all(np.isfinite(partial[name][:-1]))
    assert np.isfinite(partial["M_b_ff"][-1]) and np.isfinite(partial["ez"][-1])
    inputs = partial.summary["inputs"]
    assert inputs["M_w_max"] == pytest.approx(np.nanmax(partial["M_w"]))


def test_hybrid_with_bdf5_in_the_wind_is_stopped_as_diverging_control() -> None:
    """BDF-5 in the loop narrows the stable gains: at β = 30 the wind case blows up in M_b."""
    scenario = load_scenario(SCENARIOS / "wind_gust.toml").with_overrides(method="bdf5")
    with pytest.raises(ClosedLoopError, match=r"control diverged at t = 2\.\d+ s"):
        run(scenario)


def test_controller_commands_the_stabilised_load_acceleration(crane: CraneModel) -> None:
    """(5.2): with measured c, ċ the commanded u gives the load C v̇ + Ċ v = γ̈_d − (αċ + βc + γ∫c)."""
    from crane_sim.inverse.servo import ServoEquations

    t = time_grid(0.01, duration=20.0)
    reference = paper_path("cylindrical").reference(t)
    solver = ServoSolver(crane.system, ServoOptions(order=1))
    gains = Gains.critically_damped(10.0)
    controller = HybridController(solver, t, reference, gains)
    zero = np.zeros(3)
    for n in range(300):
        controller.step(n, zero, zero)
    error, rate = np.array([0.01, -0.02, 0.05]), np.array([0.003, 0.0, -0.01])
    u = controller.step(300, error, rate)
    z = controller.buffers["z"][1]  # the model state the command belongs to, t_301
    n = crane.system.nv
    along = ServoEquations(crane.system).evaluate_along(z[:n, None], z[n : 2 * n, None], u[:, None])
    stab = gains.alpha * rate + gains.beta * error + gains.gamma * error * 0.01
    np.testing.assert_allclose(
        along["output_acceleration"][:, 0], reference[2][:, 301] - stab, atol=1e-9
    )
