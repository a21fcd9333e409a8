"""The compiled rope support (kernels' ``rope_support``) against Pinocchio, on three cranes, and the
closed form's fused motion report against its parts.

The constraint reactions (2.10) and the figures read the rope's suspension point p_s, the trolley
body's centre-of-mass acceleration p̈_t, the unit direction the last carrier moves p_s in and the
rope direction e from one compiled function of the casadi twin. Here Pinocchio computes the same
from its own kinematics (forward kinematics, a frame at the trolley's centre of mass and its
classical acceleration, the load frame's Jacobian) at random states: the rotary crane, the gantry
and a portal crane whose rope hangs from a slewing jib's head (its travel is a circle's tangent).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from crane_sim.inverse.servo import ServoEquations
from crane_sim.model.crane import CraneModel
from crane_sim.model.parameters import CraneParameters, InputSpec
from crane_sim.model.shipped import shipped_folder

PORTAL = Path(__file__).parent / "data" / "portal_crane.urdf"
CRANES = {
    "rotary": CraneParameters(),
    "gantry": CraneParameters(
        urdf=shipped_folder("models") / "gantry_crane.urdf", load_link="hook"
    ),
    "portal": CraneParameters(
        urdf=PORTAL,
        load_link="spreader",
        inputs=(
            InputSpec("F_travel", "gantry_travel"),
            InputSpec("M_slew", "slewing"),
            InputSpec("M_w", "hoist", winch_radius=0.4, winch_inertia=8.0),
        ),
    ),
}


def _pinocchio_support(crane: CraneModel, q, v, a) -> dict[str, np.ndarray]:
    """p_s, p̈_t, the unit travel and e at one state, from Pinocchio alone."""
    model = pin.Model(crane.system.model)
    trolley = model.getJointId(crane.roles.carriers[-1])
    hoist = model.getJointId(crane.roles.hoist)
    lever = model.inertias[trolley].lever
    com = model.addFrame(
        pin.Frame("trolley_com", trolley, pin.SE3(np.eye(3), lever), pin.FrameType.OP_FRAME)
    )
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, a)
    pin.updateFramePlacements(model, data)

    def suspension(at: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(model, data, at)
        return (data.oMi[model.parents[hoist]] * model.jointPlacements[hoist]).translation.copy()

    acceleration = pin.getFrameClassicalAcceleration(
        model, data, com, pin.LOCAL_WORLD_ALIGNED
    ).linear.copy()
    load = model.getFrameId(crane.system.output_frame)
    jacobian = pin.computeFrameJacobian(model, data, q, load, pin.LOCAL_WORLD_ALIGNED)
    rope = jacobian[:3, model.joints[hoist].idx_v]
    row = model.joints[trolley].idx_v
    h = 1e-6 * (1.0 + abs(q[row]))
    step = np.zeros(model.nv)
    step[row] = h
    travel = (suspension(q + step) - suspension(q - step)) / (2.0 * h)
    return {
        "suspension": suspension(q),
        "trolley_acceleration": acceleration,
        "travel": travel / np.linalg.norm(travel),
        "rope": rope,
    }


@pytest.mark.parametrize("name", list(CRANES))
def test_the_compiled_rope_support_is_pinocchios(name: str) -> None:
    crane = CraneModel.from_parameters(CRANES[name])
    model = crane.system.model
    rng = np.random.default_rng(7)
    count = 6
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    q = lower[:, None] + (upper - lower)[:, None] * rng.uniform(0.2, 0.8, (model.nv, count))
    v, a = rng.normal(0.0, 0.5, (2, model.nv, count))
    support = ServoEquations(crane.system).rope_support(q, v, a)
    for k in range(count):
        expected = _pinocchio_support(crane, q[:, k], v[:, k], a[:, k])
        for field, value in expected.items():
            scale = 1.0 + np.abs(value).max()
            tol = 1e-7 if field == "travel" else 1e-12  # travel: a central difference here
            np.testing.assert_allclose(
                getattr(support, field)[:, k], value, rtol=0, atol=tol * scale, err_msg=field
            )


@pytest.mark.parametrize("name", ["rotary", "gantry"])
def test_the_fused_motion_report_equals_its_parts(name: str) -> None:
    """motion_report (the closed form's one pass) gives what inverse_dynamics, evaluate_along,
    output_motion and rope_support give one by one."""
    crane = CraneModel.from_parameters(CRANES[name])
    equations = ServoEquations(crane.system)
    model = crane.system.model
    rng = np.random.default_rng(3)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    q = lower[:, None] + (upper - lower)[:, None] * rng.uniform(0.2, 0.8, (model.nv, 5))
    v, a = rng.normal(0.0, 0.5, (2, model.nv, 5))
    force = rng.normal(0.0, 50.0, (3, 5))
    tau, along, support = equations.motion_report(q, v, a, force)
    np.testing.assert_allclose(tau, equations.inverse_dynamics(q, v, a, force), rtol=1e-13)
    diagnostics = equations.evaluate_along(q, v, np.zeros((len(crane.input_names), 5)))
    for key in ("W", "CMinvBT", "singular_values", "W_condition", "output"):
        np.testing.assert_allclose(along[key], diagnostics[key], rtol=1e-12, atol=1e-15)
    output_acceleration = equations.output_motion(q, v, a)[2]
    np.testing.assert_allclose(along["output_acceleration"], output_acceleration, atol=1e-12)
    parts = equations.rope_support(q, v, a)
    for field in ("suspension", "trolley_acceleration", "travel", "rope"):
        np.testing.assert_allclose(getattr(support, field), getattr(parts, field), atol=1e-12)
