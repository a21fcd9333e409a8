"""The servo solver is generic: a second model (a gantry crane, different joints) against its own
closed form. Nothing in crane_sim.inverse.servo knows about rotary cranes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from crane_sim.inverse.servo import ServoOptions, ServoSolver
from crane_sim.model.system import ServoSystem
from crane_sim.plan.paths import make_path

GANTRY = Path(__file__).resolve().parent / "data" / "gantry_crane.urdf"
LOAD_MASS = 200.0  # hook 50 kg + payload 150 kg, merged by Pinocchio onto the hoist joint


def gantry_system() -> ServoSystem:
    model = pin.buildModelFromUrdf(str(GANTRY))
    index = {name: model.joints[model.getJointId(name)].idx_v for name in model.names[1:]}
    actuation = np.zeros((3, model.nv))
    actuation[0, index["x"]] = 1.0
    actuation[1, index["y"]] = 1.0
    actuation[2, index["l"]] = 1.0
    return ServoSystem(
        model=model,
        output_frame="payload",
        actuation=actuation,
        damping=np.zeros(model.nv),
        independent=(index["x"], index["y"]),
        input_names=("F_x", "F_y", "F_l"),
        rest_guess_map=lambda g, newton=None: np.array([g[0], g[1], 0.0 * g[0], 0.0 * g[0], -g[2]]),
    )


def gantry_closed_form(reference: np.ndarray, gravity: float = 9.81) -> np.ndarray:
    """q = [x, y, θ1, θ2, l] of the gantry crane from the load path (point mass on a rope)."""
    acc = reference[2] + np.array([0.0, 0.0, gravity])[:, None]
    rope = -acc / np.linalg.norm(acc, axis=0)
    length = reference[0][2] / rope[2]
    trolley = reference[0] - length * rope
    theta2 = np.arcsin(rope[0])
    theta1 = np.arctan2(-rope[1], -rope[2])  # rope = [sin θ2, −sin θ1 cos θ2, −cos θ1 cos θ2]
    return np.vstack([trolley[0], trolley[1], theta1, theta2, length])


@pytest.mark.parametrize("order", [1, 3])
def test_gantry_crane_follows_its_closed_form(order: int) -> None:
    system = gantry_system()
    assert system.model.inertias[5].mass == pytest.approx(LOAD_MASS)
    path = make_path("line", (1.0, -2.0, -6.0), (8.0, 3.0, -2.5), 12.0, 3.0)
    t = np.arange(1201) * 0.01
    reference = path.reference(t)
    result = ServoSolver(system, ServoOptions(order=order)).solve(t, reference[0], reference[2])
    np.testing.assert_allclose(result.q, gantry_closed_form(reference), atol=1e-9)
    # at rest the hoist carries the load's weight, the travelling drives nothing
    np.testing.assert_allclose(result.u[:, 0], [0.0, 0.0, -LOAD_MASS * 9.81], atol=1e-8)
    # momentum balance along x: F_x = (m_bridge + m_trolley) ẍ_t + m_load ẍ_load
    i = int(np.argmax(reference[2][0]))
    trolley_acc = (result.v[0, i + 1] - result.v[0, i - 1]) / (2 * 0.01)
    expected = 220.0 * trolley_acc + LOAD_MASS * reference[2][0, i]
    assert result.u[0, i] == pytest.approx(expected, rel=0.02)
