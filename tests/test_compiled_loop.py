"""The compiled closed loop against its Python/Pinocchio reference (issue 13).

The compiled plant is the casadi twin's forward dynamics, the reference Pinocchio's ABA: they
agree to round-off, so the load paths agree to ~1e-14 m. The inputs of a closed loop amplify
round-off about 1e7-fold (u reacts to the load error through (5.2) at Δt⁻²): moving the reference
plant's start by one ulp changes M_b by 1.3e-9 of its peak, and the compiled loop differs from the
reference by as much — no more (``benchmarks/closed_loop_roundoff.py``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from crane_sim.control import compiled_loop, hybrid
from crane_sim.control.hybrid import ClosedLoopError
from crane_sim.control.plant import Plant, PlantOptions
from crane_sim.control.wind import GustWind, TableWind
from crane_sim.inverse.kernels import model_kernels
from crane_sim.io.scenario import ControlSpec, load_scenario, shipped_scenarios
from crane_sim.model.structure import parameter_values
from crane_sim.runner import (
    CraneModel,
    make_controller,
    make_plant,
    plant_start,
    solve_inverse,
)

CLOSED_LOOP_SCENARIOS = tuple(
    path.stem
    for path in shipped_scenarios()
    if (control := load_scenario(path).control) is not None and control.mode == "hybrid"
)


def both_loops(scenario, plant_of=None):
    """(compiled, reference) ClosedLoopResult or ClosedLoopError of one scenario."""
    model = CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, model)
    crane, plant = make_plant(scenario)
    plant = plant_of(crane) if plant_of else plant
    q0 = plant_start(scenario, crane, sol.reference)
    out = []
    for simulate in (compiled_loop.simulate, hybrid.simulate_reference):
        controller = make_controller(scenario, model, sol)
        try:
            out.append(simulate(plant, q0, sol.t, sol.reference, sol.u, controller))
        except ClosedLoopError as exc:
            out.append(exc)
    return out


@pytest.mark.parametrize("name", CLOSED_LOOP_SCENARIOS)
def test_compiled_loop_agrees_with_the_pinocchio_reference(name: str) -> None:
    compiled, reference = both_loops(load_scenario(name))
    assert compiled.wall_time < reference.wall_time / 5  # really the compiled loop
    assert np.abs(compiled.load - reference.load).max() < 1e-9
    assert np.abs(compiled.q - reference.q).max() < 1e-9
    assert np.abs(compiled.v - reference.v).max() < 1e-9
    scale = np.abs(reference.u).max(axis=1, keepdims=True)
    assert np.abs(compiled.u - reference.u).max() / scale.min() < 1e-8
    np.testing.assert_array_equal(compiled.u_ff, reference.u_ff)
    np.testing.assert_allclose(compiled.acceleration, reference.acceleration, rtol=0, atol=1e-8)


def test_every_shipped_closed_loop_is_compared() -> None:
    assert {"perturbed_offset_damping", "wind_gust", "wind_blow", "gantry_wind"} <= set(
        CLOSED_LOOP_SCENARIOS
    )


@pytest.mark.parametrize("name", ["wind_gust", "gantry_wind"])
def test_compiled_forward_dynamics_is_as_accurate_as_aba(name: str) -> None:
    """The plant's v̇ = M⁻¹(Bᵀu − h − d ⊙ v + Cᵀf) against Pinocchio's ABA at random states, inputs
    and forces, to 5e-14 of the largest: the Cholesky solve does (7e-15); casadi's symbolic QR,
    ca.solve, erred by 4.5e-12."""
    _, plant = make_plant(load_scenario(name))
    system = plant.system
    kernels, parameters = model_kernels(system), parameter_values(system)
    lower = np.maximum(system.model.lowerPositionLimit, -1.2)
    upper = np.minimum(system.model.upperPositionLimit, 9.0)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        q, v = rng.uniform(lower, upper), rng.normal(scale=1.5, size=system.nv)
        u = rng.normal(scale=200.0, size=len(system.input_names))
        force = rng.normal(scale=100.0, size=3)
        aba = Plant(system, lambda t, f=force: f[:, None]).acceleration(0.0, q, v, u)
        compiled = kernels.evaluate("forward_dynamics", [q, v, u, force, parameters])[0].ravel()
        worst = max(worst, np.abs(compiled - aba).max() / max(1.0, np.abs(aba).max()))
    assert worst < 5e-14


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"beta": 3000.0}, r"control diverged at t = "),
        ({"max_iter": 1}, r"controller: Newton failed at t = 0\.01 s \(no convergence in 1"),
    ],
)
def test_a_stopped_compiled_loop_stops_like_the_reference(change, message) -> None:
    scenario = load_scenario("perturbed_offset_damping_literal")  # diverges, not Newton, at β 3000
    model = CraneModel.from_parameters(scenario.crane)
    sol = solve_inverse(scenario, model)
    crane, plant = make_plant(scenario)
    q0 = plant_start(scenario, crane, sol.reference)
    if "beta" in change:
        scenario = replace(scenario, control=ControlSpec(mode="hybrid", beta=change["beta"]))
    else:
        scenario = replace(scenario, solver=replace(scenario.solver, max_iter=change["max_iter"]))
    errors = []
    for simulate in (compiled_loop.simulate, hybrid.simulate_reference):
        with pytest.raises(ClosedLoopError, match=message) as err:
            simulate(plant, q0, sol.t, sol.reference, sol.u, make_controller(scenario, model, sol))
        errors.append(err.value)
    compiled, reference = errors
    assert str(compiled) == str(reference) and compiled.time == reference.time
    count = reference.partial.t.size
    assert compiled.partial.t.size == count
    np.testing.assert_allclose(compiled.partial.load, reference.partial.load, rtol=0, atol=1e-9)
    assert np.isnan(compiled.partial.u[:, -1]).all()


def test_plant_integrator_is_fourth_order(crane: CraneModel) -> None:
    """RK4 under zero-order hold: the load error at 4 s falls 16-fold per halving of the sub-step."""
    t = np.arange(21) * 0.2
    u = np.tile(np.array([[60.0], [8.0], [-95.0]]), t.size)  # turning, pushing, hoisting
    q0 = crane.to_pin(np.array([0.0, 5.0, 5.0, 0.0, 0.0]))
    reference = np.zeros((5, 3, t.size))

    def final_load(substeps: int) -> np.ndarray:
        plant = Plant(crane.system, options=PlantOptions(substeps=substeps))
        return compiled_loop.simulate(plant, q0, t, reference, u, None).load[:, -1]

    exact = final_load(128)
    errors = [np.linalg.norm(final_load(k) - exact) for k in (1, 2, 4, 8)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] > 1e-12  # still above round-off
    assert orders[0] > 3.5 and np.all((orders[1:] > 3.9) & (orders[1:] < 4.1)), orders


def test_a_long_wind_table_costs_a_lookup_per_stage_not_a_scan(crane: CraneModel) -> None:
    """Issue 10: a long wind table used to cost minutes (scanned per call: 10 000 entries, 137 s)."""
    gust = GustWind(peak=100.0, direction=(-1.0, 0.0, 0.0), start=1.0, end=4.0)
    times = np.linspace(0.0, 5.0, 50_001)
    table = TableWind(times=times, forces=gust.force(times).T)
    t = np.arange(501) * 0.01
    feedforward = np.tile(np.array([[0.0], [0.0], [-98.1]]), t.size)
    q0 = crane.to_pin(np.array([0.0, 5.0, 5.0, 0.0, 0.0]))
    reference = np.zeros((5, 3, t.size))
    loads = [
        compiled_loop.simulate(Plant(crane.system, wind.force), q0, t, reference, feedforward, None)
        for wind in (gust, table)
    ]
    swing = np.abs(loads[0].load[0] - loads[0].load[0, 0]).max()
    assert swing > 1e-3  # the gust pushes the load
    assert np.abs(loads[1].load - loads[0].load).max() < 1e-6 * swing
