"""The optimal planner's nonlinear program: minimum τ over a node spline, limits at samples.

Decision variables x = (τ, the free node values P_free (3 × F), z_j = (q_j, q̇_j, q̈_j) at N
samples). At sample j, with x_j its fraction of τ, the load path and its derivatives are

    γ^(k)(t_j) = c_kj / τ^k,    c_kj = Σ_i L_i^(k)(x_j) p_i          (plan/splines.py, linear in P)

so every sample's constraints are one function F(y_j) of y_j = (z_j, τ, c_j) = A_j x + b_j, affine
in x. F holds the flatness map's G, Ġ, G̈ = 0 (plan/flat_map.py) and the limits:

    |u_i| / U_i ≤ s_i,   |q̇_i| / V_i ≤ s_i,   a_x² + a_y² ≤ tan²(s θ_max) a_z²,
    ‖a‖² ≥ (T_min / (s m))²,   a_z ≥ 0,      a = γ̈ + g ẑ,

with s the fraction of each bound the samples are held to; the URDF's joint limits are bounds on
q_j. The exact derivatives are assembled from each sample's own: the constraint Jacobian is
blockdiag(∂F/∂y_j) A and the Lagrangian's Hessian Aᵀ blockdiag(∇²_y λ_jᵀF) A (F's Hessian in the
31 y_j, built once in SX and mapped): 4x cheaper per IPOPT iteration than casadi's automatic
derivatives of the same graph, which colour the coupling through τ and P.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_sim.errors import SolverError
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.limits import Limit
from crane_sim.plan.splines import TimedSpline, spline_basis

__all__ = ["Bounds", "SampleConstraints", "SampledProblem"]

#: Derivative orders of the load path a sample needs (γ .. γ⁗).
ORDERS = 5


INTERRUPTED = "NonIpopt_Exception_Thrown"
"""IPOPT's status when an exception left its callbacks; this NLP's casadi functions raise none but
the KeyboardInterrupt of a Ctrl-C (casadi prints WARNING("KeyboardInterruptException"))."""


@dataclass
class Bounds:
    """What the samples are held to (tightened by the planner's refinements).

    Attributes:
        scales: limit key -> the fraction s of the bound the samples may use.
        joint_margins: how far inside its URDF position limits each coordinate stays [m or rad].
    """

    scales: dict[str, float]
    joint_margins: np.ndarray


class SampleConstraints:
    """F(y), ∂F/∂y and ∇²_y λᵀF of one sample, y = (q, q̇, q̈, τ, c_0..c_4), as casadi Functions.

    Built once per crane and set of limits; ``rows`` names each entry of F.
    """

    def __init__(self, flat: FlatMap, limits: tuple[Limit, ...]) -> None:
        self.flat, self.limits = flat, limits
        nv = flat.system.nv
        z, tau, c = ca.SX.sym("z", 3 * nv), ca.SX.sym("tau"), ca.SX.sym("c", 3 * ORDERS)
        slope2 = ca.SX.sym("slope2")  # tan²(s θ_max): a parameter, so s changes no Function
        q, v, a = z[:nv], z[nv : 2 * nv], z[2 * nv :]
        gammas = [c[3 * k : 3 * k + 3] / tau**k for k in range(ORDERS)]
        residual, rate, accel = flat.functions["kinematics"](q, v, a, *gammas)
        u, _ = flat.functions["inputs"](q, v, a)
        acc = gammas[2] + ca.DM([0.0, 0.0, flat.gravity])
        rows, names = [residual, rate, accel], ["G"] * (3 * residual.numel())
        for limit in limits:
            if limit.key.startswith("inputs."):
                rows.append(u[limit.index] / limit.bound)
            elif limit.key.startswith("speeds."):
                rows.append(v[limit.index] / limit.bound)
            elif limit.key == "max_swing":
                rows.append(acc[0] ** 2 + acc[1] ** 2 - slope2 * acc[2] ** 2)
            else:  # min_tension
                rows.append(ca.sumsqr(acc))
            names.append(limit.key)
        rows.append(acc[2])  # the rope pulls
        names.append("rope")
        y = ca.vertcat(z, tau, c)
        values = ca.vertcat(*rows)
        lam = ca.SX.sym("lam", values.numel())
        self.rows = tuple(names)
        self.size, self.inputs = values.numel(), y.numel()
        self.value = ca.Function("sample_f", [y, slope2], [values])
        self.jacobian = ca.Function("sample_j", [y, slope2], [ca.jacobian(values, y)])
        hessian = ca.hessian(ca.dot(lam, values), y)[0]
        self.hessian = ca.Function("sample_h", [y, slope2, lam], [hessian])

    def row_bounds(self, bounds: Bounds) -> tuple[np.ndarray, np.ndarray, float]:
        """Lower and upper bounds of F's rows and the swing parameter tan²(s θ_max)."""
        lower, upper = np.zeros(self.size), np.zeros(self.size)
        slope2 = 0.0
        for i, key in enumerate(self.rows):
            if key == "G":
                continue
            if key == "rope":
                lower[i], upper[i] = 0.0, np.inf
                continue
            limit = next(lim for lim in self.limits if lim.key == key)
            s = bounds.scales[key]
            if key == "max_swing":
                lower[i], upper[i] = -np.inf, 0.0
                slope2 = float(np.tan(s * limit.bound) ** 2)
            elif key == "min_tension":
                lower[i], upper[i] = (limit.bound / (s * self.flat.load_mass)) ** 2, np.inf
            else:
                lower[i], upper[i] = -s, s
        return lower, upper, slope2


class SampledProblem:
    """The NLP for fixed node fractions (some fixed to given points) and sample fractions."""

    def __init__(
        self,
        constraints: SampleConstraints,
        nodes: np.ndarray,
        fixed: np.ndarray,
        fixed_points: np.ndarray,
        samples: np.ndarray,
        ipopt: dict[str, Any],
    ) -> None:
        self.constraints, self.nodes, self.fixed, self.samples = constraints, nodes, fixed, samples
        self.fixed_points = fixed_points
        self.nv = constraints.flat.system.nv
        self.free_count = int((~fixed).sum())
        count, width = samples.size, constraints.inputs
        affine, offset = self._affine(spline_basis(nodes, samples))
        size = 1 + 3 * self.free_count + 3 * self.nv * count
        x, p = ca.MX.sym("x", size), ca.MX.sym("p")
        y = ca.reshape(ca.mtimes(affine, x) + offset, width, count)
        g = ca.vec(constraints.value.map(count)(y, p))
        blocks = ca.horzsplit(constraints.jacobian.map(count)(y, p), width)
        jac_g = ca.mtimes(ca.diagcat(*blocks), affine)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
        h_blocks = constraints.hessian.map(count)(y, p, ca.reshape(lam_g, constraints.size, count))
        hessian = ca.mtimes(affine.T, ca.mtimes(ca.diagcat(*ca.horzsplit(h_blocks, width)), affine))
        nlp = {"x": x, "p": p, "f": x[0], "g": g}
        options = {
            "print_time": False,
            "jac_g": ca.Function("jac_g", [x, p], [g, jac_g], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function(
                "hess_lag", [x, p, lam_f, lam_g], [ca.triu(hessian)],
                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"],
            ),
        }  # fmt: skip
        warm = {"warm_start_init_point": "yes", "mu_init": 1e-6,
                "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9}  # fmt: skip
        self._solvers = {
            cold: ca.nlpsol(f"optimal_{cold}", "ipopt", nlp, options | {"ipopt": ipopt | extra})
            for cold, extra in (("cold", {}), ("warm", warm))
        }
        self._last: dict[str, Any] | None = None

    def _affine(self, basis: np.ndarray) -> tuple[ca.DM, np.ndarray]:
        """A and b of y_j = A_j x + b_j for all samples stacked (column j of y is y_j)."""
        nv, count, free = self.nv, self.samples.size, self.free_count
        width = self.constraints.inputs
        z0 = 1 + 3 * free  # where z_1 starts in x
        free_nodes, fixed_nodes = np.flatnonzero(~self.fixed), np.flatnonzero(self.fixed)
        rows, cols, vals = [], [], []
        offset = np.zeros(width * count)
        for j in range(count):
            base = width * j
            rows += range(base, base + 3 * nv)
            cols += range(z0 + 3 * nv * j, z0 + 3 * nv * (j + 1))
            vals += [1.0] * (3 * nv)
            rows.append(base + 3 * nv)  # τ
            cols.append(0)
            vals.append(1.0)
            for k in range(ORDERS):
                weights = basis[k, j, free_nodes]
                for d in range(3):
                    row = base + 3 * nv + 1 + 3 * k + d
                    rows += [row] * free
                    cols += [1 + 3 * i + d for i in range(free)]
                    vals += weights.tolist()
                    offset[row] = basis[k, j, fixed_nodes] @ self.fixed_points[d]
        affine = ca.DM.triplet(rows, cols, ca.DM(vals), width * count, z0 + 3 * nv * count)
        return affine, offset

    def initial(self, path: TimedSpline) -> np.ndarray:
        """x from a node path: τ, its free node values and the flatness map at the samples."""
        flat = self.constraints.flat
        motion = flat.solve(path.reference(self.samples * path.duration))
        points = np.array(path.points)[~self.fixed]  # (F, 3)
        z = np.vstack([motion.q, motion.dq, motion.ddq])  # (3 nv, N)
        return np.concatenate([[path.duration], points.ravel(), z.T.ravel()])

    def _variable_bounds(self, bounds: Bounds) -> tuple[np.ndarray, np.ndarray]:
        model = self.constraints.flat.system.model
        lower = np.full((self.samples.size, 3 * self.nv), -np.inf)
        upper = np.full((self.samples.size, 3 * self.nv), np.inf)
        lower[:, : self.nv] = np.asarray(model.lowerPositionLimit) + bounds.joint_margins
        upper[:, : self.nv] = np.asarray(model.upperPositionLimit) - bounds.joint_margins
        head = 1 + 3 * self.free_count
        lbx = np.concatenate([[1e-2], np.full(head - 1, -np.inf), lower.ravel()])
        ubx = np.concatenate([[np.inf], np.full(head - 1, np.inf), upper.ravel()])
        return lbx, ubx

    def solve(
        self, bounds: Bounds, start: TimedSpline | None = None
    ) -> tuple[TimedSpline | None, dict[str, Any]]:
        """Solve from ``start`` (a node path), or warm from the last solution and multipliers
        when ``start`` is None; a warm start that fails is retried cold once.

        Returns the node path (None when IPOPT did not succeed) and IPOPT's statistics.

        Raises:
            SolverError: IPOPT stopped on an exception inside its callbacks: casadi's report of a
                Ctrl-C during the solve (it swallows the KeyboardInterrupt), which must stop the
                planner rather than let it fall back and write a plan.
        """
        lower, upper, slope2 = self.constraints.row_bounds(bounds)
        count = self.samples.size
        lbx, ubx = self._variable_bounds(bounds)
        args: dict[str, Any] = {"p": slope2, "lbx": lbx, "ubx": ubx,
                                "lbg": np.tile(lower, count), "ubg": np.tile(upper, count)}  # fmt: skip
        warm = start is None and self._last is not None
        if warm:
            assert self._last is not None
            args |= {"x0": self._last["x"], "lam_g0": self._last["lam_g"],
                     "lam_x0": self._last["lam_x"]}  # fmt: skip
        else:
            assert start is not None
            args["x0"] = self.initial(start)
        solver = self._solvers["warm" if warm else "cold"]
        solution = solver(**args)
        stats = solver.stats()
        if stats.get("return_status") == INTERRUPTED:
            raise SolverError(
                f"IPOPT stopped on an exception in its callbacks ({INTERRUPTED}: a Ctrl-C or SIGTERM)"
            )
        ok = bool(stats.get("success"))
        info = {
            "return_status": stats.get("return_status"),
            "iterations": int(stats.get("iter_count", 0)),
            "success": ok,
            "warm_start": warm,
        }
        if not ok:
            if warm:
                self._last = None
                return self.solve(bounds, self._path(np.array(args["x0"]).ravel()))
            return None, info
        self._last = solution
        return self._path(np.array(solution["x"]).ravel()), info

    def _path(self, x: np.ndarray) -> TimedSpline:
        points = np.empty((self.nodes.size, 3))
        points[~self.fixed] = x[1 : 1 + 3 * self.free_count].reshape(-1, 3)
        points[self.fixed] = self.fixed_points.T
        times = tuple(self.nodes * x[0])  # the nodes kept in reach by the joint limits
        return TimedSpline(points=tuple(map(tuple, points)), times=times, ceiling=math.inf)
