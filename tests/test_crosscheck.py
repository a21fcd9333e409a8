"""MuJoCo vs Pinocchio: the same URDF in two engines must give the same crane (DESIGN.md, "Plant").

Tolerances. The only modelling difference between the engines is the floor MuJoCo needs on mass
and inertia: the two massless rope links get TINY_MASS = 1e-9 kg (at the trolley, r ≤ 10 m from
the slewing axis) and the point masses an isotropic TINY_INERTIA = 1e-12 kg m². That perturbs M(q)
by ≲ 2·1e-9·(1 + 10²) ≈ 2e-7 in absolute terms against ‖M‖_F ≥ 100 kg (the load mass alone), i.e.
≤ 2e-9 relative; the bias forces alike (the tiny masses sit on the girder plane, so they feel no
gravity work). We assert 1e-8 relative (measured: ~1e-11), far below the DESIGN prototype's 3e-5,
which tighter floors made unnecessary. Both engines integrate with classical RK4 at the same step,
so their trajectories differ only by that perturbation and round-off.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import crane_sim
from crane_sim.control import mujoco_check
from crane_sim.inverse.servo import ServoEquations
from crane_sim.model.crane import CraneModel
from crane_sim.model.parameters import CraneParameters
from crane_sim.runner import solve_inverse

mujoco = pytest.importorskip("mujoco")  # test-only dependency (dev extra)

ROOT = Path(__file__).resolve().parent.parent
MANEUVER1 = ROOT / "scenarios" / "maneuver1_cylindrical.toml"
DYNAMICS_RTOL = 1e-8
ENGINE_AGREEMENT_M = 1e-3  # the issue's requirement on the two engines' load paths
ENGINE_AGREEMENT_TIGHT_M = 1e-6  # what same-step RK4 on the same ODE actually delivers (~1e-10)


@pytest.fixture(scope="module")
def damped_crane() -> CraneModel:
    """Other masses, damping on every actuated joint and J_b = 900 kg m² (violates the URDF's
    triangle inequality 10 + 470 ≥ J_b, which the module must repair without changing dynamics)."""
    return CraneModel.from_parameters(
        CraneParameters(
            load_mass=250.0,
            trolley_mass=20.0,
            bridge_inertia=900.0,
            winch_inertia=0.4,
            bridge_damping=50.0,
            trolley_damping=20.0,
            hoist_damping_Ns_per_m=1500.0,
        )
    )


@pytest.fixture(scope="module")
def maneuver1_replay():
    scenario = crane_sim.load_scenario(MANEUVER1)
    assert scenario.solver.method == "bdf1" and scenario.solver.dt == pytest.approx(0.01)
    crane = CraneModel.from_parameters(scenario.crane)
    solution = solve_inverse(scenario, crane)
    assert solution.t[-1] == pytest.approx(20.0) and solution.t.size == 2001
    q0 = ServoEquations(crane.system).rest_state(np.array(scenario.trajectory.start))[
        : crane.system.nv
    ]
    np.testing.assert_allclose(q0, crane.to_pin(solution.q[:, 0]), atol=1e-10)
    mj = mujoco_check.replay_open_loop_mujoco(crane, solution.t, solution.u, q0)
    pin_ = mujoco_check.replay_open_loop_pinocchio(crane, solution.t, solution.u, q0)
    return solution, mj, pin_


def test_import_crane_sim_does_not_need_mujoco() -> None:
    code = (
        "import sys, crane_sim, crane_sim.control.mujoco_check; assert 'mujoco' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_model_is_built_from_the_urdf_with_the_crane_parameters(crane: CraneModel) -> None:
    model = mujoco_check.mujoco_model(crane)
    pin_model = crane.system.model
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.timestep == pytest.approx(mujoco_check.DEFAULT_TIMESTEP)
    np.testing.assert_allclose(model.opt.gravity, pin_model.gravity.linear)
    assert not model.jnt_limited.any() and model.ngeom == 0 and model.nu == 0
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_LIMIT
    index = mujoco_check.coordinate_map(crane, model)
    np.testing.assert_allclose(model.dof_armature[index.dof_index], pin_model.armature)
    np.testing.assert_allclose(model.dof_damping[index.dof_index], crane.system.damping)
    for name, mass in (("load", 100.0), ("trolley", 10.0), ("rope_swing1", mujoco_check.TINY_MASS)):
        assert model.body(name).mass[0] == pytest.approx(mass)


def test_load_position_agrees(crane: CraneModel) -> None:
    engine = mujoco_check.MujocoCrane(crane)
    plant_data = crane.system.model.createData()
    frame = crane.system.output_frame_id
    for q in mujoco_check.random_states(crane, 20, seed=3)[0]:
        engine.set_state(q)
        pin.framesForwardKinematics(crane.system.model, plant_data, q)
        np.testing.assert_allclose(
            engine.load_position(), plant_data.oMf[frame].translation, atol=1e-12
        )


@pytest.mark.parametrize("which", ["paper", "damped"])
def test_mass_matrix_bias_and_acceleration_agree(which, crane, damped_crane) -> None:
    subject = crane if which == "paper" else damped_crane
    agreement = mujoco_check.dynamics_agreement(subject, count=20, seed=11)
    print(f"\n{which}: MuJoCo vs Pinocchio on 20 random states: {agreement}")
    assert agreement.mass < DYNAMICS_RTOL
    assert agreement.bias < DYNAMICS_RTOL
    assert agreement.acceleration < 1e3 * DYNAMICS_RTOL  # M⁻¹ amplifies by cond(M) ~ 1e2..1e3


def test_damping_is_a_force_against_the_velocity(damped_crane: CraneModel) -> None:
    engine = mujoco_check.MujocoCrane(damped_crane)
    q, v, _ = mujoco_check.random_states(damped_crane, 5, seed=5)
    for qi, vi in zip(q, v, strict=True):
        np.testing.assert_allclose(
            engine.passive_forces(qi, vi), -damped_crane.system.damping * vi, rtol=1e-12
        )


def test_damped_replay_agrees(damped_crane: CraneModel) -> None:
    """2 s of swinging under a step input with every damper active: the engines stay together."""
    t = np.arange(201) * 0.01
    hold = -damped_crane.load_mass * damped_crane.values["gravity"].value * 0.1
    u = np.tile(np.array([[150.0], [30.0], [0.8 * hold]]), t.size)
    q0 = damped_crane.to_pin(np.array([0.3, 4.0, 3.0, 0.2, -0.1]))  # paper order, swinging
    q_mj, load_mj = mujoco_check.replay_open_loop_mujoco(damped_crane, t, u, q0)
    q_pin, load_pin = mujoco_check.replay_open_loop_pinocchio(damped_crane, t, u, q0)
    assert np.abs(q_pin[:, -1] - q0).max() > 0.1  # it did move
    assert np.abs(q_mj - q_pin).max() < ENGINE_AGREEMENT_TIGHT_M
    assert np.linalg.norm(load_mj - load_pin, axis=0).max() < ENGINE_AGREEMENT_TIGHT_M


def test_maneuver1_open_loop_engines_agree_within_1mm(maneuver1_replay) -> None:
    _, (q_mj, load_mj), (q_pin, load_pin) = maneuver1_replay
    difference = np.linalg.norm(load_mj - load_pin, axis=0)
    print(
        f"\nmaneuver 1 open loop, MuJoCo vs Pinocchio: max |load difference| = "
        f"{difference.max():.3g} m, max |q difference| = {np.abs(q_mj - q_pin).max():.3g}"
    )
    assert difference.max() < ENGINE_AGREEMENT_M
    assert difference.max() < ENGINE_AGREEMENT_TIGHT_M


def test_maneuver1_open_loop_drift_from_reference(maneuver1_replay) -> None:
    """ZOH of the backward-Euler feedforward on the undamped pendulum is not exact: it drifts.

    Measured (dt 0.01, 10 RK4 sub-steps): 3.4 mm at t ≈ 12.9 s in both engines, 2.5 mm at 20 s;
    unchanged with 20 sub-steps, so it is the feedforward's discretisation, not the integrator.
    """
    solution, (_, load_mj), (_, load_pin) = maneuver1_replay
    reference = solution.reference[0]
    drift = {
        name: np.linalg.norm(load - reference, axis=0)
        for name, load in (("mujoco", load_mj), ("pinocchio", load_pin))
    }
    for name, error in drift.items():
        worst = int(error.argmax())
        print(
            f"\n{name}: open-loop drift from the reference max {error.max() * 1e3:.3f} mm at "
            f"t = {solution.t[worst]:.2f} s, final {error[-1] * 1e3:.3f} mm"
        )
        assert error[0] < 1e-9  # starts on the path
        assert 3e-3 < error.max() < 4e-3  # measured 3.436 mm: it drifts, by millimetres
    assert abs(drift["mujoco"].max() - drift["pinocchio"].max()) < ENGINE_AGREEMENT_TIGHT_M
