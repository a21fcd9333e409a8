"""The compiled functions of one model structure: servo equations (4.1)/(5.1), diagnostics, dynamics.

Generic over :class:`~crane_sim.model.system.ServoSystem`. From the casadi twin, with the model's
parameters π as an input (:mod:`crane_sim.model.structure`), casadi generates C for

- ``servo_residual(z, p) -> (r, ∂r/∂z)``: the step equations (5.1), p = [a0, qh, vh, γ_d, γ̈_d, s, π];
- ``servo_rest(x, γ, π) -> (r, ∂r/∂x)``: static equilibrium with the output at γ, x = [q, u];
- ``servo_along(q, v, u, π) -> (W, C M⁻¹ Bᵀ, v̇, Φ, Φ̈)``: diagnostics of a state (4.2, section 3);
- ``motion_report(q, v, a, f, π) -> (τ, W, C M⁻¹ Bᵀ, Φ, Φ̈, p_s, p̈_t, a_t, e)``: the inverse
  dynamics, the diagnostics and the rope support of a motion whose acceleration is known (the
  closed form's) in one pass (a third fewer operations than the four functions apart);
- ``inverse_dynamics(q, v, a, f, π) -> τ = M a + h + d ⊙ v − Cᵀ f``: the generalized force Bᵀu needed;
- ``forward_dynamics(q, v, u, f, π) -> v̇ = M⁻¹ (Bᵀu − h − d ⊙ v + Cᵀ f)`` (2.8 with a force f on
  the output point);
- ``output_motion(q, v, a, π) -> (Φ, C v, C a + Ċ v)``: the output's position, velocity, acceleration;
- ``rope_support(q, v, a, π) -> (p_s, p̈_t, a_t, e)``: the rope's suspension point, the acceleration
  of the trolley body's centre of mass, the unit direction the last carrier moves p_s in and the rope
  direction e, what the constraint reactions (2.10) and the figures need
  (:mod:`crane_sim.inverse.reactions`);
- ``flat_pose(q, π) -> (K, J = ∂K/∂q)`` and ``flat_bias(q, v, π) -> J̇ v``: K(q) = [Φ(q); e(q)], the
  output and the rope direction e = ∂Φ/∂q_hoist (the axis of the joint carrying the output): the
  map of :class:`~crane_sim.model.kinematics.RopeKinematics`, whose inverse is the closed form;

compiled once per structure with the drivers of ``csrc/`` (the BDF Newton stepper, the rest Newton,
the flat track, a map over samples and singular values) and cached (:mod:`crane_sim.inverse.codegen`). Every crane of
one structure — whatever its masses, damping or winch — shares that library, and a process builds
the symbolic expressions only when it has to compile, or when no compiler exists (then casadi's
virtual machine evaluates the same Functions).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import threading
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from crane_sim.inverse.codegen import CSRC, NO_COMPILE_ENV, load_library
from crane_sim.inverse.stepper import (
    MAX_UNKNOWNS,
    STEPPER_SOURCES,
    NativeStepper,
    PythonStepper,
    Stepper,
)
from crane_sim.model import kinematics
from crane_sim.model.kinematics import TrackedPoses
from crane_sim.model.structure import ModelStructure, model_structure
from crane_sim.model.system import ServoSystem

if TYPE_CHECKING:
    import casadi as ca

OUTPUT_AXES = ("x", "y", "z")
KERNEL_SOURCES = (
    *STEPPER_SOURCES, CSRC / "rest_newton.c", CSRC / "kernel_map.c", CSRC / "flat_track.c",
)  # fmt: skip
FUNCTION_NAMES = (
    "servo_residual",
    "servo_rest",
    "servo_along",
    "motion_report",
    "inverse_dynamics",
    "forward_dynamics",
    "output_motion",
    "rope_support",
    "flat_pose",
    "flat_bias",
)
_KERNEL_SYMBOLS = (
    "servo_bdf_run", "servo_rest_solve", "kernel_map", "singular_values", "flat_track",
    "flat_solve",
)  # fmt: skip
_VOID_P = ctypes.c_void_p
_EXPRESSIONS_KEY = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
"""This file's hash: the functions' expressions are written here, so a change rebuilds the library."""


class _NewtonSettings(ctypes.Structure):
    """``newton_settings`` of csrc/flat_track.c: those of :class:`RopeKinematics`'s Newton."""

    _fields_ = (
        ("tol", ctypes.c_double),
        ("residual_tol", ctypes.c_double),
        ("lost_step", ctypes.c_double),
        ("max_iter", ctypes.c_int),
    )

    @classmethod
    def of(cls, max_iter: int) -> _NewtonSettings:
        return cls(kinematics.NEWTON_TOL, kinematics.RESIDUAL_TOL, kinematics.LOST_STEP, max_iter)


def cholesky_solve(matrix: ca.SX, rhs: ca.SX) -> ca.SX:
    """X = M⁻¹ B for a symmetric positive definite M (the mass matrix) by Cholesky, M = L Lᵀ,
    unrolled in SX; B a vector or a matrix (each column solved alike).

    As accurate as Pinocchio's ABA, where casadi's symbolic QR (``ca.solve``) loses ~60x more
    (the rotary crane's v̇ against 50-digit arithmetic: 2.9e-14 of the peak vs 1.5e-12 on θ₂), and
    cheaper (its forward dynamics 582 operations instead of 863; the servo step (5.1) 6 234
    instead of 8 810).
    """
    import casadi as ca

    n = matrix.shape[0]
    low = [[ca.SX(0)] * n for _ in range(n)]
    for j in range(n):
        pivot = matrix[j, j] - sum((low[j][k] * low[j][k] for k in range(j)), ca.SX(0))
        low[j][j] = ca.sqrt(pivot)
        for i in range(j + 1, n):
            dot = sum((low[i][k] * low[j][k] for k in range(j)), ca.SX(0))
            low[i][j] = (matrix[i, j] - dot) / low[j][j]
    columns = []
    for c in range(rhs.shape[1]):
        y: list[ca.SX] = []
        for i in range(n):
            y.append((rhs[i, c] - sum((low[i][k] * y[k] for k in range(i)), ca.SX(0))) / low[i][i])
        x: list[ca.SX] = [ca.SX(0)] * n
        for i in reversed(range(n)):
            x[i] = (y[i] - sum((low[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / low[i][i]
        columns.append(ca.vertcat(*x))
    return ca.horzcat(*columns)


def _shared_subexpressions(function: ca.Function) -> ca.Function:
    """``function`` with dense outputs (the C drivers read every entry: a structural zero, e.g. of a
    gantry's straight rail, is written as 0) and each common subexpression computed once (casadi's
    ``cse``: the twin's expressions repeat sin, cos and products along the chain, and the
    generated C is 10-25 % shorter for it)."""
    import casadi as ca

    inputs = function.sx_in()
    outputs = [ca.densify(x) for x in function.call(inputs)]
    return ca.Function(function.name(), inputs, ca.cse(outputs))


class SymbolicKernels:
    """The casadi Functions of :data:`FUNCTION_NAMES` for one structure (π an input of each)."""

    def __init__(self, system: ServoSystem) -> None:
        import casadi as ca

        from crane_sim.model.symbolic import symbolic_dynamics

        twin = symbolic_dynamics(system, parametric=True)
        n, n_u = system.nv, len(system.input_names)
        ind, dep = list(system.independent), list(system.dependent)
        q, v, pi = twin.q, twin.v, twin.parameters
        u = ca.SX.sym("u", n_u)
        a0 = ca.SX.sym("a0")
        q_hist, v_hist = ca.SX.sym("qh", n), ca.SX.sym("vh", n)
        gamma, ddgamma, stab = ca.SX.sym("gamma", 3), ca.SX.sym("ddgamma", 3), ca.SX.sym("stab", 3)
        accel, force_out = ca.SX.sym("a", n), ca.SX.sym("f", 3)
        mass = twin.mass_matrix
        jac = twin.output_jacobian
        force = twin.actuation.T @ u - twin.bias_forces - twin.damping * v
        w_block, u_block = jac[:, dep], jac[:, ind]
        complement = ca.SX.zeros(n, len(ind))
        complement[ind, :] = ca.SX.eye(len(ind))
        complement[dep, :] = -ca.solve(w_block, u_block)
        accel_free = cholesky_solve(mass, force)
        input_map = jac @ cholesky_solve(mass, twin.actuation.T)  # C M⁻¹ Bᵀ
        dv = a0 * v + v_hist
        residual = ca.vertcat(
            a0 * q + q_hist - v,
            complement.T @ (mass @ dv - force),
            jac @ accel_free - (ddgamma - twin.output_bias_acceleration) + stab,
            twin.output_position - gamma,
        )
        z = ca.vertcat(q, v, u)
        params = ca.vertcat(a0, q_hist, v_hist, gamma, ddgamma, stab, pi)
        # static equilibrium at rest with the output at γ: (4.1b)-(4.1d) with v = v' = 0
        rest = ca.vertcat(complement.T @ (-force), jac @ accel_free, twin.output_position - gamma)
        rest = ca.substitute(rest, v, ca.SX.zeros(n))
        rest_unknowns = ca.vertcat(q, u)
        dense = ca.densify
        model = system.model
        hoist_joint = model.frames[system.output_frame_id].parentJoint
        hoist = model.joints[hoist_joint].idx_v
        rope = jac[:, hoist]
        pose = ca.vertcat(twin.output_position, rope)
        # the last carrier (the trolley) is the independent coordinate nearest the rope
        trolley = max(system.independent)
        trolley_joint = next(j for j in range(1, model.njoints) if model.joints[j].idx_v == trolley)
        centre_jac = ca.jacobian(twin.body_centres[trolley_joint], q)
        suspension = twin.joint_origins[hoist_joint]
        travel = ca.jacobian(suspension, q)[:, trolley]
        pose_jac = ca.jacobian(pose, q)
        inverse = mass @ accel + twin.bias_forces + twin.damping * v - jac.T @ force_out
        output_accel = jac @ accel + twin.output_bias_acceleration
        support = [suspension, centre_jac @ accel + ca.jtimes(centre_jac @ v, q, v),
                   travel / ca.norm_2(travel), rope]  # fmt: skip
        functions = {
            "servo_residual": ca.Function(
                "servo_residual", [z, params], [residual, dense(ca.jacobian(residual, z))]
            ),
            "servo_rest": ca.Function(
                "servo_rest", [rest_unknowns, gamma, pi],
                [rest, dense(ca.jacobian(rest, rest_unknowns))],
            ),
            "servo_along": ca.Function(
                "servo_along", [q, v, u, pi],
                [dense(w_block), dense(input_map), accel_free,
                 twin.output_position, jac @ accel_free + twin.output_bias_acceleration],
            ),
            "motion_report": ca.Function(
                "motion_report", [q, v, accel, force_out, pi],
                [inverse, w_block, input_map, twin.output_position, output_accel, *support],
            ),
            "inverse_dynamics": ca.Function(
                "inverse_dynamics", [q, v, accel, force_out, pi], [inverse]
            ),
            "forward_dynamics": ca.Function(
                "forward_dynamics", [q, v, u, force_out, pi],
                [cholesky_solve(mass, force + jac.T @ force_out)],
            ),
            "output_motion": ca.Function(
                "output_motion", [q, v, accel, pi], [twin.output_position, jac @ v, output_accel]
            ),
            "rope_support": ca.Function("rope_support", [q, v, accel, pi], support),
            "flat_pose": ca.Function("flat_pose", [q, pi], [pose, dense(pose_jac)]),
            "flat_bias": ca.Function("flat_bias", [q, v, pi], [ca.jtimes(pose_jac @ v, q, v)]),
        }  # fmt: skip
        self.functions: dict[str, ca.Function] = {
            name: _shared_subexpressions(function) for name, function in functions.items()
        }
        self.structure: ModelStructure = twin.structure

    def source(self) -> dict[str, str]:
        """The generated C, one file per function (compiled in parallel)."""
        import casadi as ca

        files = {}
        for name in FUNCTION_NAMES:
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            generator.add(self.functions[name])
            files[f"{name}.c"] = generator.dump()
        return files


class ModelKernels:
    """The kernels of one structure: compiled where possible, else on casadi's virtual machine.

    Made by :func:`model_kernels` (memoised by structure). Every method takes the model's π.
    """

    def __init__(self, system: ServoSystem, structure: ModelStructure) -> None:
        self._system = system  # any system of this structure: only its structure is used
        self.structure = structure
        self.n, self.n_u = system.nv, len(system.input_names)
        self.n_z = 2 * self.n + self.n_u
        self.n_ref = 9
        if self.n_z > MAX_UNKNOWNS:
            raise ValueError(
                f"the native stepper handles at most {MAX_UNKNOWNS} unknowns per step, got {self.n_z}"
            )

    @cached_property
    def symbolic(self) -> SymbolicKernels:
        """The casadi Functions (built on first use: to compile, or without a compiler)."""
        return SymbolicKernels(self._system)

    @cached_property
    def library(self) -> ctypes.CDLL | None:
        """The compiled library, or None (after one warning) where none can be built."""
        lib = load_library(
            "model_kernels", [self.structure.key, _EXPRESSIONS_KEY, *FUNCTION_NAMES], KERNEL_SOURCES,
            lambda: self.symbolic.source(), [*_KERNEL_SYMBOLS, *FUNCTION_NAMES],
            "the servo solver and the diagnostics run on casadi's virtual machine",
        )  # fmt: skip
        if lib is not None:
            lib.kernel_map.restype = ctypes.c_int
            lib.kernel_map.argtypes = [_VOID_P, _VOID_P, ctypes.c_long, ctypes.c_int, _VOID_P,
                                       _VOID_P, ctypes.c_int, _VOID_P, _VOID_P]  # fmt: skip
            lib.singular_values.restype = ctypes.c_int
            lib.singular_values.argtypes = [ctypes.c_long, ctypes.c_int, ctypes.c_int, _VOID_P,
                                            _VOID_P]  # fmt: skip
            lib.flat_track.restype = ctypes.c_long
            lib.flat_track.argtypes = [*([_VOID_P] * 4), ctypes.c_long, *([_VOID_P] * 9)]
            lib.flat_solve.restype = ctypes.c_long
            lib.flat_solve.argtypes = [_VOID_P, _VOID_P, ctypes.c_long, *([_VOID_P] * 5)]
            lib.servo_rest_solve.restype = ctypes.c_int
            lib.servo_rest_solve.argtypes = [ctypes.c_int, _VOID_P, _VOID_P, _VOID_P,
                                             ctypes.c_double, ctypes.c_double, ctypes.c_int,
                                             _VOID_P]  # fmt: skip
        return lib

    @property
    def backend(self) -> str:
        """ "native" (compiled) or "casadi-vm"."""
        return "native" if self.library is not None else "casadi-vm"

    def address(self, name: str) -> tuple[int, int]:
        """C addresses of the generated function ``name`` and of its ``_work``; needs the library."""
        lib = self.library
        if lib is None:
            raise RuntimeError("no compiled library: C addresses are not available")
        return tuple(
            ctypes.cast(getattr(lib, symbol), _VOID_P).value or 0
            for symbol in (name, f"{name}_work")
        )  # type: ignore[return-value]

    def output_shapes(self, name: str) -> list[tuple[int, int]]:
        """(rows, columns) of each output of function ``name``."""
        n, n_u, dep = self.n, self.n_u, self.n - len(self._system.independent)
        return {
            "servo_along": [(dep, dep), (3, n_u), (n, 1), (3, 1), (3, 1)],
            "motion_report": [(n, 1), (dep, dep), (3, n_u), *[(3, 1)] * 6],
            "inverse_dynamics": [(n, 1)],
            "forward_dynamics": [(n, 1)],
            "output_motion": [(3, 1), (3, 1), (3, 1)],
            "rope_support": [(3, 1), (3, 1), (3, 1), (3, 1)],
            "flat_pose": [(6, 1), (6, n)],
            "flat_bias": [(6, 1)],
        }[name]

    def evaluate(self, name: str, inputs: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Function ``name`` at N samples: each input is (N, size) or (size,) (the same for all).

        Returns each output as (N, rows, columns) — matrices in their natural (row, column) layout.
        """
        arrays = [np.ascontiguousarray(x, dtype=float) for x in inputs]
        count = max((a.shape[0] for a in arrays if a.ndim == 2), default=1)
        shapes = self.output_shapes(name)
        lib = self.library
        if lib is None:
            return self._evaluate_vm(name, arrays, count, shapes)
        outputs = [np.empty((count, r * c)) for r, c in shapes]
        fn, work = self.address(name)
        in_ptrs = (_VOID_P * len(arrays))(*(a.ctypes.data for a in arrays))
        in_strides = (ctypes.c_long * len(arrays))(
            *(a.shape[1] if a.ndim == 2 else 0 for a in arrays)
        )
        out_ptrs = (_VOID_P * len(outputs))(*(o.ctypes.data for o in outputs))
        out_strides = (ctypes.c_long * len(outputs))(*(o.shape[1] for o in outputs))
        if lib.kernel_map(fn, work, count, len(arrays), in_ptrs, in_strides, len(outputs),
                          out_ptrs, out_strides):  # fmt: skip
            raise RuntimeError(f"the compiled {name} failed")
        # casadi writes matrices column-major
        return [
            o.reshape(count, c, r).transpose(0, 2, 1)
            for o, (r, c) in zip(outputs, shapes, strict=True)
        ]

    def _evaluate_vm(
        self, name: str, arrays: list[np.ndarray], count: int, shapes: list[tuple[int, int]]
    ) -> list[np.ndarray]:
        fn = self.symbolic.functions[name]
        columns = [a.T if a.ndim == 2 else a[:, None] for a in arrays]
        results = fn.map(count)(*columns)
        results = results if isinstance(results, tuple | list) else [results]
        out = []
        for value, (r, c) in zip(results, shapes, strict=True):
            block = np.array(value).reshape(r, count, c)  # casadi's map stacks columns side by side
            out.append(block.transpose(1, 0, 2))
        return out

    def singular_values(self, matrices: np.ndarray) -> np.ndarray:
        """Singular values (descending) of each matrix of ``matrices`` (N, m, n): (N, min(m, n))."""
        matrices = np.asarray(matrices, dtype=float)
        count, m, n = matrices.shape
        lib = self.library
        if lib is None or max(m, n) > 16:
            return np.linalg.svd(matrices, compute_uv=False)
        column_major = np.ascontiguousarray(matrices.transpose(0, 2, 1))
        out = np.empty((count, min(m, n)))
        lib.singular_values(count, m, n, column_major.ctypes.data, out.ctypes.data)
        return out

    def rest(
        self, guess: np.ndarray, gamma: np.ndarray, parameters: np.ndarray, tol: float
    ) -> tuple[np.ndarray, float]:
        """Newton on the rest equations from ``guess`` = [q, u]: (x, max |r| at x)."""
        x = np.array(guess, dtype=float)
        gamma = np.ascontiguousarray(gamma, dtype=float)
        parameters = np.ascontiguousarray(parameters, dtype=float)
        lib = self.library
        if lib is None:
            return self._rest_vm(x, gamma, parameters, tol)
        residual = ctypes.c_double(np.inf)
        outcome = lib.servo_rest_solve(
            x.size, x.ctypes.data, gamma.ctypes.data, parameters.ctypes.data, tol, 1e-12, 50,
            ctypes.byref(residual),
        )  # fmt: skip
        return x, (float(residual.value) if outcome >= 0 else float("inf"))

    def _rest_vm(
        self, x: np.ndarray, gamma: np.ndarray, parameters: np.ndarray, tol: float
    ) -> tuple[np.ndarray, float]:
        import casadi as ca

        fn = self.symbolic.functions["servo_rest"]
        unknown = ca.SX.sym("x", x.size)
        equations = ca.Function("rest_at", [unknown], [fn(unknown, gamma, parameters)[0]])
        solver = ca.rootfinder(
            "rest", "newton", equations, {"abstol": tol, "max_iter": 50, "error_on_fail": False}
        )
        solution = np.array(solver(x)).ravel()
        residual = np.abs(np.array(fn(solution, gamma, parameters)[0])).max()
        return solution, float(residual) if np.all(np.isfinite(solution)) else float("inf")

    def flat_solve(
        self, target: np.ndarray, guess: np.ndarray, max_iter: int, parameters: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """:meth:`RopeKinematics.solve` compiled: Newton from ``guess`` (n, N) to K(q) = ``target``
        (6, N), each column on its own; (q, converged mask). None where nothing is compiled, the
        system has not the 5 coordinates of a load on a rope, or some J is singular (numpy's
        Newton takes a least-squares step there)."""
        lib = self.library
        if lib is None or self.n != 5:
            return None
        count = target.shape[1]
        k = np.ascontiguousarray(target.T, dtype=float)
        q = np.ascontiguousarray(np.asarray(guess, dtype=float).T)
        converged = np.zeros(count, dtype=np.intc)
        parameters = np.ascontiguousarray(parameters, dtype=float)
        settings = _NewtonSettings.of(max_iter)
        singular = lib.flat_solve(
            *self.address("flat_pose"), count, k.ctypes.data, parameters.ctypes.data,
            ctypes.addressof(settings), q.ctypes.data, converged.ctypes.data,
        )  # fmt: skip
        return None if singular >= 0 else (q.T, converged.astype(bool))

    def track(
        self,
        t: np.ndarray,
        target: np.ndarray,
        rate: np.ndarray,
        accel: np.ndarray,
        start: np.ndarray,
        parameters: np.ndarray,
    ) -> TrackedPoses | None:
        """The poses q, q̇, q̈ (n, N) with K(q) = ``target`` at the times ``t``, compiled.

        ``target``, ``rate``, ``accel`` are [γ; e] and their first two time derivatives (6, N);
        ``start`` is the pose at t_0 (Newton refines it); each later sample starts from the Taylor
        prediction off the one before (``csrc/flat_track.c``). None where nothing is compiled, the
        system has not the 5 coordinates of a load on a rope, or Newton fails at some sample.
        """
        lib = self.library
        if lib is None or self.n != 5:
            return None
        count = target.shape[1]
        times = np.ascontiguousarray(t, dtype=float)
        k, r, a = (np.ascontiguousarray(x.T, dtype=float) for x in (target, rate, accel))
        q, dq, ddq = np.zeros((count, 5)), np.zeros((count, 5)), np.zeros((count, 5))
        q[0] = start
        parameters = np.ascontiguousarray(parameters, dtype=float)
        settings = _NewtonSettings.of(kinematics.NEWTON_MAX_ITER)
        failed = lib.flat_track(
            *self.address("flat_pose"), *self.address("flat_bias"), count, times.ctypes.data,
            k.ctypes.data, r.ctypes.data, a.ctypes.data, parameters.ctypes.data,
            ctypes.addressof(settings), q.ctypes.data, dq.ctypes.data, ddq.ctypes.data,
        )  # fmt: skip
        return None if failed >= 0 else TrackedPoses(q=q.T, dq=dq.T, ddq=ddq.T)

    def stepper(self, parameters: np.ndarray) -> Stepper:
        """The BDF Newton stepper of (5.1) for the model with parameters π."""
        lib = self.library
        if lib is None:
            residual = self.symbolic.functions["servo_residual"]
            return PythonStepper(residual, self.n, self.n_z, self.n_ref, parameters)
        return NativeStepper(lib, self.n, self.n_z, self.n_ref, parameters)

    def residual(self, z: np.ndarray, params: np.ndarray) -> np.ndarray:
        """r(z; p) of (5.1), p = [a0, qh, vh, ref, π] (for failure reports; casadi's VM)."""
        return np.array(self.symbolic.functions["servo_residual"](z, params)[0]).ravel()


_KERNELS: dict[str, ModelKernels] = {}
_LOCK = threading.Lock()


def model_kernels(system: ServoSystem) -> ModelKernels:
    """The kernels of ``system``'s structure, made once per process and structure.

    Setting ``CRANE_SIM_NO_COMPILE`` selects casadi's virtual machine for kernels made afterwards.
    """
    structure = model_structure(system)
    key = f"{structure.key}:{'vm' if os.environ.get(NO_COMPILE_ENV) else 'native'}"
    with _LOCK:
        kernels = _KERNELS.get(key)
        if kernels is None:
            kernels = _KERNELS[key] = ModelKernels(system, structure)
    return kernels
