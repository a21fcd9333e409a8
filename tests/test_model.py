"""The crane model: eq. (2.7), B (2.9), parameter overrides and the casadi twin vs Pinocchio."""

from __future__ import annotations

import os

import numpy as np
import pytest

from crane_sim.errors import ScenarioError
from crane_sim.io.results import ROTARY_COORDINATES
from crane_sim.model.crane import CraneModel
from crane_sim.model.parameters import CraneParameters, ParameterError
from crane_sim.model.symbolic import symbolic_dynamics
from crane_sim.model.system import SystemEvaluator


def load_position_eq_2_7(q: np.ndarray) -> np.ndarray:
    phi, s, length, t1, t2 = q
    return np.array(
        [
            (s + length * np.sin(t2)) * np.cos(phi)
            + length * np.cos(t2) * np.sin(t1) * np.sin(phi),
            (s + length * np.sin(t2)) * np.sin(phi)
            - length * np.cos(t2) * np.sin(t1) * np.cos(phi),
            -length * np.cos(t2) * np.cos(t1),
        ]
    )


def random_states(count: int, seed: int = 7) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        q = np.array(
            [
                rng.uniform(-3, 3),
                rng.uniform(0.5, 9),
                rng.uniform(0.5, 9),
                *rng.uniform(-1.2, 1.2, 2),
            ]
        )
        states.append((q, rng.normal(scale=1.5, size=5)))
    return states


def test_joint_order_is_mapped_by_name(crane: CraneModel) -> None:
    names = crane.system.coordinate_names
    assert tuple(names[i] for i in crane.pin_index) == ROTARY_COORDINATES == crane.coordinate_names
    q = np.arange(5.0)
    np.testing.assert_array_equal(crane.to_paper(crane.to_pin(q)), q)


def test_load_position_is_eq_2_7(crane: CraneModel) -> None:
    evaluator = crane.evaluator()
    for q, _ in random_states(50):
        np.testing.assert_allclose(evaluator.load_position(q), load_position_eq_2_7(q), atol=1e-12)


def test_load_jacobian_and_bias_acceleration_match_finite_differences(crane: CraneModel) -> None:
    evaluator = crane.evaluator()
    q, dq = random_states(1, seed=3)[0]
    h = 1e-6
    jac = np.column_stack(
        [
            (load_position_eq_2_7(q + h * e) - load_position_eq_2_7(q - h * e)) / (2 * h)
            for e in np.eye(5)
        ]
    )
    np.testing.assert_allclose(evaluator.load_jacobian(q), jac, atol=1e-8)
    # d/dt (C q̇) at fixed q̇ along q̇ is Ċq̇
    dcq = (evaluator.load_jacobian(q + h * dq) - evaluator.load_jacobian(q - h * dq)) @ dq / (2 * h)
    np.testing.assert_allclose(evaluator.load_bias_acceleration(q, dq), dcq, atol=1e-7)


def test_actuation_matrix_is_eq_2_9(crane: CraneModel) -> None:
    expected = np.zeros((3, 5))
    expected[0, 0] = 1.0
    expected[1, 1] = 1.0
    expected[2, 2] = 1.0 / 0.1
    np.testing.assert_array_equal(crane.actuation_matrix, expected)


def test_mass_matrix_at_rest_has_the_paper_inertias(crane: CraneModel) -> None:
    # rope vertical, s = 5: M_phiphi = J_b + (m_t + m) s^2, M_ss = m_t + m, M_ll = m + J_w / r_w^2
    mass = crane.evaluator().mass_matrix(np.array([0.3, 5.0, 4.0, 0.0, 0.0]))
    assert mass[0, 0] == pytest.approx(480 + 110 * 25, rel=1e-12)
    assert mass[1, 1] == pytest.approx(110, rel=1e-12)
    assert mass[2, 2] == pytest.approx(100 + 0.1 / 0.01, rel=1e-12)
    assert mass[3, 3] == pytest.approx(100 * 16, rel=1e-12)


def test_parameter_overrides_change_the_model_not_the_file(crane: CraneModel) -> None:
    params = CraneParameters(
        load_mass=250.0, trolley_mass=20.0, bridge_inertia=900.0, winch_inertia=0.4,
        winch_radius=0.2, gravity=9.0, trolley_damping=75.0, hoist_damping_Ns_per_m=375.0,
    )  # fmt: skip
    heavy = CraneModel.from_parameters(params)
    mass = heavy.evaluator().mass_matrix(np.array([0.0, 5.0, 4.0, 0.0, 0.0]))
    assert mass[0, 0] == pytest.approx(900 + 270 * 25)
    assert mass[2, 2] == pytest.approx(250 + 0.4 / 0.04)
    bias = heavy.evaluator().bias_forces(np.array([0.0, 5.0, 4.0, 0.0, 0.0]), np.zeros(5))
    assert bias[2] == pytest.approx(-250 * 9.0)  # gravity pulls rope out: h_l = -m g
    np.testing.assert_allclose(heavy.damping_vector, [0, 75, 15 / 0.04, 0, 0])
    assert heavy.actuation_matrix[2, 2] == pytest.approx(5.0)
    # the nominal model is untouched
    assert crane.evaluator().mass_matrix(np.array([0.0, 5.0, 4.0, 0.0, 0.0]))[
        0, 0
    ] == pytest.approx(480 + 110 * 25)


@pytest.mark.parametrize(
    ("field", "value"),
    [("load_mass", -5.0), ("load_mass", 0.0), ("trolley_mass", -1.0), ("winch_radius", 0.0)],
)
def test_bad_parameters_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=rf"crane\.{field}.*{value}"):
        CraneParameters(**{field: value})


def test_missing_urdf_is_reported(tmp_path) -> None:
    with pytest.raises(ScenarioError, match=r"crane\.urdf: file not found"):
        CraneParameters(urdf=tmp_path / "nope.urdf")


def test_casadi_twin_matches_pinocchio_on_random_states(crane: CraneModel) -> None:
    """Issue 2: twin vs Pinocchio agree to 1e-9 (relative) on >= 100 random states."""
    twin = symbolic_dynamics(crane.system).functions()
    numeric = SystemEvaluator(crane.system)
    worst = 0.0
    for q_paper, dq_paper in random_states(120):
        q, v = crane.to_pin(q_paper), crane.to_pin(dq_paper)
        pairs = [
            (numeric.mass_matrix(q), twin["mass_matrix"](q)),
            (numeric.bias_forces(q, v), twin["bias_forces"](q, v)),
            (numeric.output_position(q), twin["output_position"](q)),
            (numeric.output_jacobian(q), twin["output_jacobian"](q)),
            (numeric.output_bias_acceleration(q, v), twin["output_bias_acceleration"](q, v)),
        ]
        for reference, symbolic in pairs:
            symbolic = np.array(symbolic).reshape(reference.shape)
            scale = max(1.0, np.abs(reference).max())
            worst = max(worst, np.abs(symbolic - reference).max() / scale)
    assert worst < 1e-9


def test_twin_follows_parameter_overrides() -> None:
    heavy = CraneModel.from_parameters(CraneParameters(load_mass=321.0, winch_inertia=0.7))
    twin = symbolic_dynamics(heavy.system).functions()
    q = heavy.to_pin(np.array([0.1, 4.0, 3.0, 0.2, -0.1]))
    np.testing.assert_allclose(
        np.array(twin["mass_matrix"](q)),
        SystemEvaluator(heavy.system).mass_matrix(q),
        rtol=1e-12,
        atol=1e-10,
    )


def test_a_crane_is_made_once_until_its_urdf_changes(tmp_path, monkeypatch) -> None:
    """from_parameters is memoised by parameters, overrides and the URDF file (its resolved path
    and the hash of its bytes): the same scenario shares one crane; an edited URDF, even of the
    same size and time stamp (a copy that keeps the time), gives a new one with the file's data,
    and so does the same relative name read from another folder."""
    shipped = CraneParameters().urdf.read_text()
    heavier = shipped.replace('<mass value="100.0"/>', '<mass value="150.0"/>', 1)
    assert heavier != shipped and len(heavier) == len(shipped)
    urdf = tmp_path / "crane.urdf"
    urdf.write_text(shipped)
    params = CraneParameters(urdf=urdf)
    first = CraneModel.from_parameters(params)
    assert CraneModel.from_parameters(params) is first
    assert CraneModel.from_parameters(params, {"load_mass": 200.0}) is not first
    stamp = urdf.stat().st_mtime_ns
    urdf.write_text(heavier)
    os.utime(urdf, ns=(stamp, stamp))  # the same size and time stamp, other bytes
    edited = CraneModel.from_parameters(params)
    assert edited is not first and edited.load_mass == pytest.approx(150.0)
    elsewhere = tmp_path / "other"
    elsewhere.mkdir()
    (elsewhere / "crane.urdf").write_text(heavier)  # the same bytes in another folder
    monkeypatch.chdir(tmp_path)
    relative = CraneParameters(urdf="crane.urdf")
    here = CraneModel.from_parameters(relative)
    monkeypatch.chdir(elsewhere)
    there = CraneModel.from_parameters(relative)
    assert there is not here and there.urdf == (elsewhere / "crane.urdf").resolve()
    assert here.urdf == urdf.resolve()
