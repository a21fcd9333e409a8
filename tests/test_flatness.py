"""The closed-form oracle: exact inverse dynamics of the point-mass crane (DESIGN.md method notes)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MANEUVERS, paper_path, time_grid
from test_model import load_position_eq_2_7

from crane_sim.errors import InfeasibleMotionError
from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.inverse.kernels import ModelKernels
from crane_sim.io.scenario import Scenario, load_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.model.kinematics import RopeKinematics
from crane_sim.plan.paths import make_path


@pytest.fixture(scope="module", params=sorted(MANEUVERS))
def solution(request, flat: FlatnessSolver):
    t = time_grid(0.01)
    return flat.solve(t, paper_path(MANEUVERS[request.param]).reference(t)), request.param


def test_load_follows_the_reference(solution) -> None:
    sol, name = solution
    reference = paper_path(MANEUVERS[name]).reference(sol.t)[0]
    np.testing.assert_allclose(load_position_eq_2_7(sol.q), reference, atol=1e-12)


def test_unactuated_rnea_rows_vanish(solution) -> None:
    """Issue 2: θ1, θ2 rows of RNEA <= 1e-9 relative to m g l."""
    sol, _ = solution
    scale = 100.0 * 9.81 * sol.q[2]
    assert np.max(np.abs(sol.unactuated_residual) / scale) < 1e-9


@pytest.mark.parametrize("kind", sorted(MANEUVERS.values()))
def test_velocities_and_accelerations_are_exact_derivatives(
    flat: FlatnessSolver, kind: str
) -> None:
    path, h = paper_path(kind), 1e-4
    times = np.array([1.3, 4.2, 7.7, 12.5, 16.1, 18.9])
    sample = {
        shift: flat.solve(times + shift, path.reference(times + shift)) for shift in (-h, 0, h)
    }
    central_dq = (sample[h].q - sample[-h].q) / (2 * h)
    central_ddq = (sample[h].dq - sample[-h].dq) / (2 * h)
    np.testing.assert_allclose(sample[0].dq, central_dq, atol=1e-8)
    np.testing.assert_allclose(sample[0].ddq, central_ddq, atol=1e-8)


def test_rest_holds_the_load(solution) -> None:
    """At rest the winch holds m g: u = [0, 0, -m g r_w] at both ends."""
    sol, _ = solution
    for i in (0, -1):
        np.testing.assert_allclose(sol.u[:, i], [0.0, 0.0, -100 * 9.81 * 0.1], atol=1e-9)
        assert sol.tension[i] == pytest.approx(981.0, rel=1e-12)


def test_maneuver_1_magnitudes(flat: FlatnessSolver) -> None:
    """The figures DESIGN.md measured for maneuver 1: |M_b| ~ 187 N m, |F| ~ 13.5 N, M_w ~ -98."""
    t = time_grid(0.01)
    sol = flat.solve(t, paper_path("cylindrical").reference(t))
    assert np.abs(sol.u[0]).max() == pytest.approx(186.68, abs=0.05)
    assert np.abs(sol.u[1]).max() == pytest.approx(13.54, abs=0.01)
    assert sol.u[2].min() == pytest.approx(-99.127, abs=1e-3)
    assert sol.u[2].max() == pytest.approx(-97.162, abs=1e-3)
    assert sol.q[0, -1] == pytest.approx(3 * np.pi / 4, abs=1e-12)


def test_slack_rope_names_time_and_reason(flat: FlatnessSolver) -> None:
    # a 2 m drop in 1.2 s needs a downward acceleration beyond g
    path = make_path("line", (5, 0, -2), (5, 0, -7.5), 1.2, 0.6)
    t = np.linspace(0, 1.2, 121)
    with pytest.raises(InfeasibleMotionError, match=r"slack rope at t = [0-9.]+ s") as err:
        flat.solve(t, path.reference(t))
    assert 0 < err.value.time < 1.2


def test_unreachable_target_names_coordinate_and_time(flat: FlatnessSolver) -> None:
    path = make_path("line", (5, 0, -5), (12, 0, -5), 20, 5)
    t = time_grid(0.05)
    with pytest.raises(InfeasibleMotionError, match=r"out of reach at t = .* s = .* joint limits"):
        flat.solve(t, path.reference(t))


def test_external_force_tilts_the_rope(flat: FlatnessSolver) -> None:
    """A constant 100 N force along -x on the load at rest: tan θ2 = -F / (m g), u_F balances."""
    t = np.array([0.0])
    reference = np.zeros((5, 3, 1))
    reference[0, :, 0] = (5, 0, -5)
    force = np.zeros((3, 3, 1))
    force[0, 0, 0] = -100.0
    sol = flat.solve(t, reference, force)
    assert np.tan(sol.q[4, 0]) == pytest.approx(-100 / 981, rel=1e-12)
    assert sol.u[1, 0] == pytest.approx(100.0, rel=1e-9)  # the trolley must push the load back
    assert sol.tension[0] == pytest.approx(np.hypot(981, 100), rel=1e-12)
    assert np.abs(sol.unactuated_residual).max() < 1e-9


SHIPPED_PATHS = ("maneuver1_cylindrical", "maneuver2_line", "gantry_line")
"""The shipped cranes and paths (gantry_wind plans gantry_line's path; the others maneuver 1's)."""


@pytest.fixture(scope="module", params=SHIPPED_PATHS)
def shipped(request) -> tuple[FlatnessSolver, Scenario]:
    scenario = load_scenario(request.param)
    return FlatnessSolver(CraneModel.from_parameters(scenario.crane)), scenario


def _numpy_only(monkeypatch) -> None:
    """Nothing compiled for the closed form: RopeKinematics alone."""
    monkeypatch.setattr(ModelKernels, "track", lambda *_: None)
    monkeypatch.setattr(ModelKernels, "flat_solve", lambda *_: None)


def _counting_numpy_tracks(monkeypatch) -> list[int]:
    calls: list[int] = []
    numpy_track = RopeKinematics.track

    def track(*args, **kwargs):
        calls.append(1)
        return numpy_track(*args, **kwargs)

    monkeypatch.setattr(RopeKinematics, "track", track)
    return calls


@pytest.mark.parametrize("grid", ["uniform", "uneven"])
def test_compiled_closed_form_equals_numpy(shipped, grid: str, monkeypatch) -> None:
    """The compiled closed form (csrc/flat_track.c) against RopeKinematics, q to 1e-12.

    On the scenario's grid and on a random uneven one (the Taylor prediction uses each step),
    with a smooth force on the load (its rates tilt the rope).
    """
    solver, scenario = shipped
    trajectory = scenario.trajectory
    if grid == "uniform":
        t = time_grid(scenario.solver.dt, trajectory.duration)
    else:
        inner = np.random.default_rng(7).uniform(0.0, trajectory.duration, 600)
        t = np.sort(np.concatenate([[0.0, trajectory.duration], inner]))
    reference = trajectory.path().reference(t)
    force = np.zeros((3, 3, t.size))
    w = 2 * np.pi / trajectory.duration
    force[:, 1] = 40.0 * np.array([np.sin(w * t), w * np.cos(w * t), -(w**2) * np.sin(w * t)])
    numpy_tracks = _counting_numpy_tracks(monkeypatch)
    compiled = solver.motion(t, reference, force)
    assert not numpy_tracks, "the compiled track fell back to numpy"
    _numpy_only(monkeypatch)
    exact = solver.motion(t, reference, force)
    assert numpy_tracks
    for ours, numpy_value, atol in zip(compiled, exact, (1e-12, 1e-11, 1e-10, 0.0), strict=True):
        np.testing.assert_allclose(ours, numpy_value, rtol=0, atol=atol)


def test_out_of_reach_falls_back_to_numpy_and_its_reason(flat: FlatnessSolver, monkeypatch) -> None:
    """The compiled continuation leaves the joint limits: RopeKinematics decides, and words why."""
    path = make_path("line", (5, 0, -5), (12, 0, -5), 20, 5)
    t = time_grid(0.05)
    numpy_tracks = _counting_numpy_tracks(monkeypatch)
    with pytest.raises(InfeasibleMotionError) as compiled:
        flat.motion(t, path.reference(t))
    assert numpy_tracks
    _numpy_only(monkeypatch)
    with pytest.raises(InfeasibleMotionError) as numpy_only:
        flat.motion(t, path.reference(t))
    assert str(compiled.value) == str(numpy_only.value)
    assert compiled.value.time == numpy_only.value.time


def test_compiled_closed_form_serves_a_crane_it_was_not_shipped_with() -> None:
    """The kernels of tests/data's gantry (other joint order and names) against its own formula."""
    from test_generic import gantry_closed_form, gantry_system

    from crane_sim.inverse.flatness import rope_from_load
    from crane_sim.inverse.servo import ServoEquations

    system = gantry_system()
    t = np.arange(1201) * 0.01
    reference = make_path("line", (1.0, -2.0, -6.0), (8.0, 3.0, -2.5), 12.0, 3.0).reference(t)
    rope, rope_rate, rope_acc, _ = rope_from_load(
        np.array([0.0, 0.0, -9.81]), 200.0, reference, np.zeros((3, 3, t.size))
    )
    equations = ServoEquations(system)
    exact = gantry_closed_form(reference)
    poses = equations.kernels.track(
        t, np.vstack([reference[0], rope]), np.vstack([reference[1], rope_rate]),
        np.vstack([reference[2], rope_acc]), exact[:, 0] + 1e-3, equations.parameters,
    )  # fmt: skip
    assert poses is not None
    np.testing.assert_allclose(poses.q, exact, rtol=0, atol=1e-12)
    # the rates against central differences (O(h²)), away from the profile's joints (γ⁗ jumps)
    h = 1e-2
    away = np.all(np.abs(t[1:-1, None] - np.array([0.0, 3.0, 9.0, 12.0])) > 0.02, axis=1)
    central_dq = (exact[:, 2:] - exact[:, :-2]) / (2 * h)
    central_ddq = (poses.dq[:, 2:] - poses.dq[:, :-2]) / (2 * h)
    np.testing.assert_allclose(poses.dq[:, 1:-1][:, away], central_dq[:, away], rtol=0, atol=1e-4)
    np.testing.assert_allclose(poses.ddq[:, 1:-1][:, away], central_ddq[:, away], rtol=0, atol=1e-3)
