"""Servo-constraint DAE (4.1) with BDF-k (5.1) against the closed-form oracle (issue 3).

Note on accuracy: profile (6.2) is C⁴ at its phase joints (t = 0, τ0, τ − τ0, τ), so u̇ jumps there
and every BDF-k has an O(Δt) error in u for a few steps after a joint. The order k shows away from
the joints and, everywhere, on a path that is smooth to higher order (``smooth_line_reference``).
"""

from __future__ import annotations

from itertools import pairwise
from math import comb

import numpy as np
import pytest
from conftest import MANEUVERS, PAPER_START, PAPER_TARGET, paper_path, time_grid
from numpy.polynomial import Polynomial

from crane_sim.errors import SolverError
from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.inverse.servo import ServoEquations, ServoOptions, ServoSolver
from crane_sim.model.crane import CraneModel

PHASE_JOINTS = (0.0, 5.0, 15.0)


def servo(crane: CraneModel, kind: str, order: int, dt: float, **options):
    t = time_grid(dt)
    reference = paper_path(kind).reference(t)
    result = ServoSolver(crane.system, ServoOptions(order=order, dt=dt, **options)).solve(
        t, reference[0], reference[2]
    )
    return t, reference, result


def relative_u_error(result, oracle) -> np.ndarray:
    """max over inputs of |u − u_exact| / max|u_exact|, per sample."""
    scale = np.abs(oracle.u).max(axis=1, keepdims=True)
    return np.max(np.abs(result.u - oracle.u) / scale, axis=0)


def away_from_joints(t: np.ndarray, width: float = 0.5) -> np.ndarray:
    mask = np.ones(t.size, dtype=bool)
    for joint in PHASE_JOINTS:
        mask &= ~((t >= joint) & (t < joint + width))
    return mask


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("maneuver", sorted(MANEUVERS))
def test_q_equals_closed_form(crane, flat, maneuver: str, order: int) -> None:
    """Section 5: c and b fix q algebraically, so q has no truncation error and no drift."""
    t, reference, result = servo(crane, MANEUVERS[maneuver], order, 0.01)
    oracle = flat.solve(t, reference)
    assert np.abs(crane.to_paper(result.q) - oracle.q).max() < 1e-9
    assert result.iterations.max() <= 4


@pytest.mark.parametrize("maneuver", sorted(MANEUVERS))
def test_backward_euler_is_first_order_in_u(crane, flat, maneuver: str) -> None:
    errors = []
    for dt in (0.02, 0.01, 0.005):
        t, reference, result = servo(crane, MANEUVERS[maneuver], 1, dt)
        errors.append(relative_u_error(result, flat.solve(t, reference)).max())
    assert errors[1] <= 1e-2
    for coarse, fine in pairwise(errors):
        assert 2 / 1.2 <= coarse / fine <= 2 * 1.2


@pytest.mark.parametrize("order", [2, 3, 4])
@pytest.mark.parametrize("maneuver", sorted(MANEUVERS))
def test_bdf_order_away_from_phase_joints(crane, flat, maneuver: str, order: int) -> None:
    errors = []
    for dt in (0.08, 0.04, 0.02, 0.01):
        t, reference, result = servo(crane, MANEUVERS[maneuver], order, dt)
        errors.append(relative_u_error(result, flat.solve(t, reference))[away_from_joints(t)].max())
    # the Δt = 0.01 error of bdf4 (~1e-8) is at the round-off floor of u: not used for the order
    sweep = errors[:3] if order == 4 else errors[1:]
    observed = np.log2(np.array(sweep[:-1]) / np.array(sweep[1:]))
    assert observed.min() >= order - 0.3
    if order == 4:
        assert errors[-1] <= 1e-5


def test_max_error_of_high_order_bdf_sits_at_the_c4_joints(crane, flat) -> None:
    """The documented limit: at the joints of (6.2) the error is first order for every k."""
    maxima = []
    for dt in (0.02, 0.01):
        t, reference, result = servo(crane, "cylindrical", 4, dt)
        error = relative_u_error(result, flat.solve(t, reference))
        worst = t[np.argmax(error)]
        assert min(abs(worst - j) for j in PHASE_JOINTS) <= 5 * dt
        maxima.append(error.max())
    assert maxima[0] / maxima[1] == pytest.approx(2.0, rel=0.2)


def smoothstep(p: int) -> Polynomial:
    """S(x) = x^(p+1) Σ C(p+i, i) C(2p+1, p−i) (−x)^i: rest-to-rest with p vanishing derivatives."""
    coeffs = np.zeros(2 * p + 2)
    for i in range(p + 1):
        coeffs[p + 1 + i] = comb(p + i, i) * comb(2 * p + 1, p - i) * (-1) ** i
    return Polynomial(coeffs)


def smooth_line_reference(t: np.ndarray, duration: float = 20.0, p: int = 9) -> np.ndarray:
    """γ_d and 4 derivatives along the paper's line with a C⁹ smoothstep (evaluated symmetrically)."""
    shape = smoothstep(p)
    x = t / duration
    low = x <= 0.5
    start, delta = np.array(PAPER_START), np.array(PAPER_TARGET) - np.array(PAPER_START)
    out = np.empty((5, 3, t.size))
    for k in range(5):
        near = shape.deriv(k)(np.where(low, x, 0.0))
        far = -((-1) ** k) * shape.deriv(k)(np.where(low, 0.0, 1 - x))
        value = np.where(low, near, far + (1.0 if k == 0 else 0.0))
        out[k] = np.outer(delta, value / duration**k) + (start[:, None] if k == 0 else 0.0)
    return out


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_bdf_order_on_a_smooth_path(crane, flat, order: int) -> None:
    errors = []
    for dt in (0.04, 0.02):
        t = time_grid(dt)
        reference = smooth_line_reference(t)
        result = ServoSolver(crane.system, ServoOptions(order=order, dt=dt)).solve(
            t, reference[0], reference[2]
        )
        errors.append(relative_u_error(result, flat.solve(t, reference)).max())
    assert np.log2(errors[0] / errors[1]) >= order - 0.3


def test_consistent_initial_state_is_rest_with_vertical_rope(crane) -> None:
    z0 = ServoEquations(crane.system).rest_state(np.array(PAPER_START))
    q0 = crane.to_paper(z0[:5])
    np.testing.assert_allclose(q0, [0.0, 5.0, 5.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(z0[5:10], 0.0)
    np.testing.assert_allclose(z0[10:], [0.0, 0.0, -98.1], atol=1e-9)


def test_control_singularity_rank_is_one(crane) -> None:
    """Section 3: rank(C M⁻¹ Bᵀ) = 1 — only the rope tension acts on the load."""
    _, _, result = servo(crane, "cylindrical", 1, 0.05)
    along = ServoEquations(crane.system).evaluate_along(result.q, result.v, result.u)
    sv = along["singular_values"]
    assert np.all(sv[:, 0] > 0.09)
    assert np.all(sv[:, 1:] < 1e-12 * sv[:, :1])


def test_casadi_vm_fallback_matches_native(crane, monkeypatch) -> None:
    t = time_grid(0.01, duration=2.0)
    path = paper_path("cylindrical")
    reference = path.reference(t)
    native = ServoSolver(crane.system, ServoOptions(order=3)).solve(t, reference[0], reference[2])
    monkeypatch.setenv("CRANE_SIM_NO_COMPILE", "1")
    with pytest.warns(RuntimeWarning, match="casadi's virtual machine"):
        vm = ServoSolver(crane.system, ServoOptions(order=3)).solve(t, reference[0], reference[2])
    assert vm.backend == "casadi-vm" and native.backend == "native"
    # same algorithm, different LU: round-off (amplified ~Δt⁻² in u) only
    np.testing.assert_allclose(vm.u, native.u, rtol=0, atol=1e-7)
    np.testing.assert_allclose(vm.q, native.q, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(vm.iterations, native.iterations)


def test_newton_failure_names_time_residual_and_equations(crane) -> None:
    with pytest.raises(SolverError) as err:
        servo(crane, "cylindrical", 1, 0.01, max_iter=1)
    message = str(err.value)
    assert "Newton failed at t = 0.01 s" in message
    assert "residual norm" in message and "(4.1" in message
    assert err.value.time == pytest.approx(0.01)


def test_flatness_oracle_also_solves_a_heavier_crane() -> None:
    """The solver reads the model, not constants: a 300 kg load still matches its closed form."""
    from crane_sim.model.parameters import CraneParameters

    heavy = CraneModel.from_parameters(CraneParameters(load_mass=300.0, winch_inertia=0.3))
    t, reference, result = servo(heavy, "line", 2, 0.02)
    oracle = FlatnessSolver(heavy).solve(t, reference)
    assert np.abs(heavy.to_paper(result.q) - oracle.q).max() < 1e-9
    np.testing.assert_allclose(result.u[:, 0], [0, 0, -300 * 9.81 * 0.1], atol=1e-9)


def test_singular_partition_at_rest_is_reported(crane) -> None:
    """A zero rope length makes W of (4.2) singular: no dependent coordinates to solve for."""
    from crane_sim.errors import InfeasibleMotionError

    with pytest.raises(InfeasibleMotionError, match=r"singular partition block W .* t = 0 s"):
        ServoEquations(crane.system).rest_state(np.array([5.0, 0.0, 0.0]))


def test_partition_condition_is_reported_along_the_run(crane) -> None:
    from crane_sim.inverse.servo import partition_condition

    _, _, result = servo(crane, "cylindrical", 1, 0.05)
    along = ServoEquations(crane.system).evaluate_along(result.q, result.v, result.u)
    condition = partition_condition(result.t, along["W"])
    assert 1.0 < condition < 100.0  # well conditioned: l >= 2 m, small swing angles


def toy_stepper(residual):
    """A compiled stepper for a 1-coordinate toy residual r(z) with z = [q, v, u]."""
    import casadi as ca

    from crane_sim.inverse.stepper import make_stepper

    z, p = ca.SX.sym("z", 3), ca.SX.sym("p", 1 + 2 + 9)
    r = residual(z)
    fn = ca.Function("servo_residual", [z, p], [r, ca.densify(ca.jacobian(r, z))])
    return make_stepper(fn, 1, 3, 9)


@pytest.mark.parametrize(
    ("residual", "status"),
    [
        # finite residual, Jacobian 2e-300 I: the update overflows to inf
        (lambda z: 1e10 + 2e-300 * z, 3),
        # rank-deficient Jacobian
        (lambda z: __import__("casadi").vertcat(z[0] + z[1] - 1, z[0] + z[1] - 2, z[2]), 2),
    ],
)
def test_stepper_never_reports_a_non_finite_or_singular_step_as_converged(residual, status) -> None:
    stepper = toy_stepper(residual)
    z = np.zeros((2, 3))
    hist = np.zeros((1, 1))
    outcome = stepper.run(
        (1.0, -1.0), 0.01, np.zeros((1, 9)), np.ones(3), 1e-10, 5, None, z, hist, hist.copy()
    )
    assert outcome.failed_step == 0
    assert outcome.status == status


def test_stepper_rejects_buffers_of_the_wrong_shape(crane) -> None:
    stepper = ServoEquations(crane.system).stepper
    z = np.zeros((3, 13))  # two steps of room for one step of reference
    with pytest.raises(
        ValueError, match=r"stepper buffer z must be C-contiguous float64 \(2, 13\)"
    ):
        stepper.run(
            (1.0, -1.0), 0.01, np.zeros((1, 9)), np.ones(13), 1e-10, 5, None, z,
            np.zeros((1, 5)), np.zeros((1, 5)),
        )  # fmt: skip


def test_time_grid_must_match_the_step(crane) -> None:
    t = time_grid(0.02, duration=2.0)
    reference = paper_path("cylindrical").reference(t)
    with pytest.raises(ValueError, match=r"uniform with step options\.dt = 0\.01"):
        ServoSolver(crane.system, ServoOptions(dt=0.01)).solve(t, reference[0], reference[2])


@pytest.mark.parametrize("dt", [0.001, 1e-4])
def test_small_steps_are_not_mistaken_for_a_singular_jacobian(crane, flat, dt: float) -> None:
    """The iteration matrix grows like 1/dt² in some columns only; small dt must still solve."""
    t = time_grid(dt, duration=0.5)
    reference = paper_path("cylindrical").reference(t)
    result = ServoSolver(crane.system, ServoOptions(order=2, dt=dt)).solve(
        t, reference[0], reference[2]
    )
    assert np.abs(crane.to_paper(result.q) - flat.solve(t, reference).q).max() < 1e-9
