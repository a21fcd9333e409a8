"""The closed-form oracle: exact inverse dynamics of the point-mass crane (DESIGN.md method notes)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MANEUVERS, paper_path, time_grid
from test_model import load_position_eq_2_7

from crane_sim.errors import InfeasibleMotionError
from crane_sim.inverse.flatness import FlatnessSolver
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
