"""Peers the benchmarks time crane_sim against, in the same process.

- :func:`numpy_closed_form`: the closed form of the paper's rotary crane written directly in numpy,
  vectorised over the samples, with exact time derivatives by forward-mode jets (value, first,
  second derivative) and the inputs from the two point masses' Newton laws (no Pinocchio): the
  floor of any closed-form solver for this crane.
- :func:`mujoco_rollout`: the same plant stepped by MuJoCo (RK4, same step), from
  crane_sim.control.mujoco_check.

Rotary-crane formulas on purpose: they are a yardstick, not part of crane_sim.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Jet:
    """A quantity and its first two time derivatives, each an array over the samples."""

    v: np.ndarray
    d1: np.ndarray
    d2: np.ndarray

    def __add__(self, o: Jet) -> Jet:
        return Jet(self.v + o.v, self.d1 + o.d1, self.d2 + o.d2)

    def __sub__(self, o: Jet) -> Jet:
        return Jet(self.v - o.v, self.d1 - o.d1, self.d2 - o.d2)

    def __neg__(self) -> Jet:
        return Jet(-self.v, -self.d1, -self.d2)

    def __mul__(self, o: Jet) -> Jet:
        return Jet(self.v * o.v, self.d1 * o.v + self.v * o.d1,
                   self.d2 * o.v + 2 * self.d1 * o.d1 + self.v * o.d2)  # fmt: skip

    def __truediv__(self, o: Jet) -> Jet:
        return self * o.inverse()

    def inverse(self) -> Jet:
        r = 1.0 / self.v
        return Jet(r, -self.d1 * r * r, (2 * self.d1 * self.d1 * r - self.d2) * r * r)

    def chain(self, f: np.ndarray, f1: np.ndarray, f2: np.ndarray) -> Jet:
        """g(self) for g with value f, g' = f1, g'' = f2 at self.v."""
        return Jet(f, f1 * self.d1, f2 * self.d1 * self.d1 + f1 * self.d2)


def sqrt(x: Jet) -> Jet:
    s = np.sqrt(x.v)
    return x.chain(s, 0.5 / s, -0.25 / (s * x.v))


def sin(x: Jet) -> Jet:
    return x.chain(np.sin(x.v), np.cos(x.v), -np.sin(x.v))


def cos(x: Jet) -> Jet:
    return x.chain(np.cos(x.v), -np.sin(x.v), -np.cos(x.v))


def asin(x: Jet) -> Jet:
    c = 1.0 / np.sqrt(1.0 - x.v * x.v)
    return x.chain(np.arcsin(x.v), c, x.v * c**3)


def atan2(y: Jet, x: Jet) -> Jet:
    """atan2 with exact derivatives: d = (x ẏ − y ẋ) / (x² + y²)."""
    r2 = x * x + y * y
    rate = (x * Jet(y.d1, y.d2, y.d2 * 0) - y * Jet(x.d1, x.d2, x.d2 * 0)) / r2
    return Jet(np.arctan2(y.v, x.v), rate.v, rate.d1)


@dataclass(frozen=True)
class RotaryConstants:
    """The rotary crane's data as resolved from its URDF and the scenario (SI units)."""

    load_mass: float
    trolley_mass: float
    bridge_inertia: float
    gravity: float
    winch_radius: float
    winch_inertia: float
    bridge_damping: float
    trolley_damping: float
    hoist_damping: float  # on l [N·s/m]

    @classmethod
    def of(cls, crane) -> RotaryConstants:
        """From a CraneModel of the rotary crane (its ``describe()`` values)."""
        values = {key: entry["value"] for key, entry in crane.describe()["values"].items()}
        return cls(
            load_mass=values["load_mass"],
            trolley_mass=values["trolley_mass"],
            bridge_inertia=values["bridge_inertia"],
            gravity=values["gravity"],
            winch_radius=values["M_w.winch_radius"],
            winch_inertia=values["M_w.winch_inertia"],
            bridge_damping=values["damping.phi"],
            trolley_damping=values["damping.s"],
            hoist_damping=values["damping.l"],
        )


def numpy_closed_form(reference: np.ndarray, params: RotaryConstants) -> tuple[np.ndarray, ...]:
    """q, q̇, q̈ (5, N) in the paper's order and u = [M_b, F, M_w] (3, N) of the rotary crane.

    ``reference`` is γ_d and its derivatives (5, 3, N).
    """
    m, g = params.load_mass, params.gravity
    gamma = [Jet(reference[0][k], reference[1][k], reference[2][k]) for k in range(3)]
    acc = [Jet(reference[2][k], reference[3][k], reference[4][k]) for k in range(3)]
    acc[2] = Jet(acc[2].v + g, acc[2].d1, acc[2].d2)
    norm = sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
    rope = [-(a / norm) for a in acc]
    length = gamma[2] / rope[2]
    trolley = [gamma[k] - length * rope[k] for k in range(2)]
    phi = atan2(trolley[1], trolley[0])
    s = sqrt(trolley[0] * trolley[0] + trolley[1] * trolley[1])
    c, sn = cos(phi), sin(phi)
    radial = c * rope[0] + sn * rope[1]
    tangential = c * rope[1] - sn * rope[0]
    theta2 = asin(radial)
    theta1 = atan2(-tangential, -rope[2])
    q = [phi, s, length, theta1, theta2]
    tension = m * norm.v
    mt, rw = params.trolley_mass, params.winch_radius
    a_radial = s.d2 - s.v * phi.d1**2
    a_tangential = s.v * phi.d2 + 2 * s.d1 * phi.d1
    force = mt * a_radial - tension * radial.v + params.trolley_damping * s.d1
    side = mt * a_tangential - tension * tangential.v
    bridge = params.bridge_inertia * phi.d2 + s.v * side + params.bridge_damping * phi.d1
    hoist = params.winch_inertia / rw**2 * length.d2 + params.hoist_damping * length.d1
    winch = rw * (hoist - tension)
    return (
        np.array([x.v for x in q]),
        np.array([x.d1 for x in q]),
        np.array([x.d2 for x in q]),
        np.array([bridge, force, winch]),
    )


def mujoco_rollout(crane, t: np.ndarray, u: np.ndarray, q0: np.ndarray, substeps: int = 10):
    """The crane stepped by MuJoCo's RK4 under the inputs u (zero-order hold): (q, load)."""
    from crane_sim.control.mujoco_check import replay_open_loop_mujoco

    return replay_open_loop_mujoco(crane, t, u, q0, substeps=substeps)
