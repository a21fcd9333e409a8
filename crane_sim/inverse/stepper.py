"""The BDF Newton stepper of (5.1): compiled (``csrc/bdf_newton.c``) or on casadi's virtual machine.

Both run the same algorithm on the residual r(z; p) and its exact Jacobian, with the step's
parameters p = [a0, qh, vh, ref, π] (see ``csrc/bdf_newton.c``); π, the model's parameters, is
bound when the stepper is made, so one compiled residual serves every crane of a structure.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from crane_sim.inverse.codegen import CSRC, load_library

MAX_UNKNOWNS = 256
"""Largest z = [q, v, u] the stepper's LU takes (MAX_NZ in csrc/kernels.h)."""
STEPPER_SOURCES = (CSRC / "kernels.h", CSRC / "lu.c", CSRC / "bdf_newton.c")
_DOUBLE_P = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_INT_P = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
_INT_MAX = 2**31 - 1


def check_buffers(
    n: int, n_z: int, n_ref: int, order: int, n_steps: int, arrays: dict[str, np.ndarray | None]
) -> None:
    """The stepper writes through raw pointers: every array must have exactly the shape it assumes.

    ``arrays`` holds ref (n_steps, n_ref), weight (n_z,), z (n_steps + 1, n_z), q_hist and v_hist
    (order, n), z_before (n_z,) or None — all float64 and C-contiguous.
    """
    expected = {
        "ref": (n_steps, n_ref),
        "weight": (n_z,),
        "z": (n_steps + 1, n_z),
        "q_hist": (order, n),
        "v_hist": (order, n),
        "z_before": (n_z,),
    }
    for name, shape in expected.items():
        array = arrays.get(name)
        if array is None and name == "z_before":
            continue
        if (
            not isinstance(array, np.ndarray)
            or array.shape != shape
            or array.dtype != np.float64
            or not array.flags.c_contiguous
        ):
            got = (
                "missing"
                if array is None
                else f"{getattr(array, 'shape', '?')} {getattr(array, 'dtype', type(array))}"
            )
            raise ValueError(
                f"stepper buffer {name} must be C-contiguous float64 {shape}, got {got}"
            )


def _check_counts(max_iter: int, n_steps: int) -> None:
    """The C stepper takes C ints: a larger count would be silently truncated."""
    if not 1 <= max_iter <= _INT_MAX:
        raise ValueError(f"max_iter must be within [1, {_INT_MAX}], got {max_iter}")
    if n_steps > _INT_MAX:
        raise ValueError(f"at most {_INT_MAX} steps per call, got {n_steps}")


@dataclass
class StepOutcome:
    """What the stepper reports: the failed step (−1 if none), its status, per-step Newton data."""

    failed_step: int
    status: int
    iterations: np.ndarray
    residual_norm: np.ndarray


class NativeStepper:
    """The compiled BDF Newton loop (``servo_bdf_run`` of csrc/bdf_newton.c), π bound."""

    backend = "native"

    def __init__(
        self, lib: ctypes.CDLL, n: int, n_z: int, n_ref: int, parameters: np.ndarray
    ) -> None:
        self._lib = lib
        run = lib.servo_bdf_run
        run.restype = ctypes.c_int
        run.argtypes = [
            ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int,
            ctypes.c_double, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, ctypes.c_double,
            ctypes.c_int, ctypes.c_void_p, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _INT_P, _DOUBLE_P,
            _INT_P,
        ]  # fmt: skip
        self._run = run
        self.n, self.n_z, self.n_ref = n, n_z, n_ref
        self.parameters = np.ascontiguousarray(parameters, dtype=float)

    @property
    def run_address(self) -> int:
        """Address of ``servo_bdf_run`` (for C drivers that step the controller themselves)."""
        return ctypes.cast(self._lib.servo_bdf_run, ctypes.c_void_p).value or 0

    def raw_call(
        self,
        order: int,
        dt: float,
        alpha: np.ndarray,
        weight: np.ndarray,
        tol: float,
        max_iter: int,
        buffers: dict[str, np.ndarray],
        iterations: np.ndarray,
        residual: np.ndarray,
        status: np.ndarray,
    ) -> Callable[[bool], int]:
        """A one-step call with every pointer bound once (see :class:`PreparedStep`)."""
        _check_counts(max_iter, 1)
        run = ctypes.CFUNCTYPE(ctypes.c_int, *([ctypes.c_int] * 6), ctypes.c_double,
                               *([ctypes.c_void_p] * 4), ctypes.c_double, ctypes.c_int,
                               *([ctypes.c_void_p] * 7))(("servo_bdf_run", self._lib))  # fmt: skip
        fixed = (self.n, self.n_z, self.n_ref, self.parameters.size, 1, order, dt,
                 alpha.ctypes.data, buffers["ref"].ctypes.data, self.parameters.ctypes.data,
                 weight.ctypes.data, tol, max_iter)  # fmt: skip
        tail = (buffers["z"].ctypes.data, buffers["q_hist"].ctypes.data,
                buffers["v_hist"].ctypes.data, iterations.ctypes.data, residual.ctypes.data,
                status.ctypes.data)  # fmt: skip
        before = buffers["z_before"].ctypes.data

        def call(use_before: bool) -> int:
            return run(*fixed, before if use_before else None, *tail)

        return call

    def run(
        self,
        alpha: tuple[float, ...],
        dt: float,
        ref: np.ndarray,
        weight: np.ndarray,
        tol: float,
        max_iter: int,
        z_before: np.ndarray | None,
        z: np.ndarray,
        q_hist: np.ndarray,
        v_hist: np.ndarray,
    ) -> StepOutcome:
        """Advance len(ref) steps; z[0] is the current state, rows 1.. are written. In place."""
        n_steps = ref.shape[0]
        _check_counts(max_iter, n_steps)
        check_buffers(self.n, self.n_z, self.n_ref, len(alpha) - 1, n_steps, {
            "ref": ref, "weight": weight, "z": z, "q_hist": q_hist, "v_hist": v_hist,
            "z_before": z_before,
        })  # fmt: skip
        iterations = np.zeros(n_steps, dtype=np.int32)
        residual = np.zeros(n_steps)
        status = np.zeros(n_steps, dtype=np.int32)
        before = None if z_before is None else z_before.ctypes.data
        failed = self._run(
            self.n, self.n_z, self.n_ref, self.parameters.size, n_steps, len(alpha) - 1, dt,
            np.asarray(alpha, dtype=float), ref, self.parameters, weight, tol, max_iter, before,
            z, q_hist, v_hist, iterations, residual, status,
        )  # fmt: skip
        return StepOutcome(failed, int(status[failed]) if failed >= 0 else 0, iterations, residual)


class PythonStepper:
    """The same Newton/BDF loop in Python over casadi's virtual machine (no C compiler needed)."""

    backend = "casadi-vm"

    def __init__(
        self, residual_jacobian, n: int, n_z: int, n_ref: int, parameters: np.ndarray
    ) -> None:
        self._fn = residual_jacobian
        self.n, self.n_z, self.n_ref = n, n_z, n_ref
        self.parameters = np.asarray(parameters, dtype=float)

    def run(
        self, alpha, dt, ref, weight, tol, max_iter, z_before, z, q_hist, v_hist
    ) -> StepOutcome:
        """Same contract as :meth:`NativeStepper.run`."""
        n, order = self.n, len(alpha) - 1
        coeffs = np.asarray(alpha[1:])
        n_steps = ref.shape[0]
        iterations = np.zeros(n_steps, dtype=np.int32)
        residual_norm = np.zeros(n_steps)
        for step in range(n_steps):
            prev = z[step - 1] if step > 0 else z_before
            z[step + 1] = z[step] if prev is None else 2 * z[step] - prev
            params = np.concatenate(
                [[alpha[0] / dt], coeffs @ q_hist[:order] / dt, coeffs @ v_hist[:order] / dt,
                 ref[step], self.parameters]
            )  # fmt: skip
            status = 1
            for it in range(1, max_iter + 1):
                r, jac = (np.array(x) for x in self._fn(z[step + 1], params))
                r = r.ravel()
                residual_norm[step] = np.max(np.abs(r))
                if not (np.all(np.isfinite(r)) and np.all(np.isfinite(jac))):
                    status = 3
                    break
                try:
                    dz = np.linalg.solve(jac, -r)
                except np.linalg.LinAlgError:
                    status = 2
                    break
                z[step + 1] += dz
                iterations[step] = it
                size = np.max(weight * np.abs(dz) / (1 + np.abs(z[step + 1])))
                if not np.isfinite(size):
                    status = 3
                    break
                if size <= tol:
                    status = 0
                    break
            if status:
                return StepOutcome(step, status, iterations, residual_norm)
            q_hist[1:order] = q_hist[: order - 1].copy()
            v_hist[1:order] = v_hist[: order - 1].copy()
            q_hist[0], v_hist[0] = z[step + 1, :n], z[step + 1, n : 2 * n]
        return StepOutcome(-1, 0, iterations, residual_norm)


Stepper = NativeStepper | PythonStepper


class PreparedStep:
    """One stepper call on fixed buffers, for a controller that advances one step at a time.

    The arrays (owned by the caller, updated in place) are converted to C pointers once, so a
    call costs the Newton iterations plus a few microseconds. ``z`` has two rows: the current
    state and the next one; ``z_before`` the state before the current one (the predictor).
    """

    def __init__(
        self,
        stepper: Stepper,
        alpha: tuple[float, ...],
        dt: float,
        weight: np.ndarray,
        tol: float,
        max_iter: int,
        buffers: dict[str, np.ndarray],
    ) -> None:
        self._stepper, self._alpha, self._dt = stepper, alpha, dt
        self._weight, self._tol, self._max_iter = weight, tol, max_iter
        self.buffers = buffers
        self.iterations = np.zeros(1, dtype=np.int32)
        self.residual_norm = np.zeros(1)
        self.status = np.zeros(1, dtype=np.int32)
        self._alpha_array = np.asarray(alpha, dtype=float)
        check_buffers(stepper.n, stepper.n_z, stepper.n_ref, len(alpha) - 1, 1,
                      {**buffers, "weight": weight})  # fmt: skip
        if isinstance(stepper, NativeStepper):
            self._call = stepper.raw_call(
                len(alpha) - 1, dt, self._alpha_array, weight, tol, max_iter, buffers,
                self.iterations, self.residual_norm, self.status,
            )  # fmt: skip

    def __call__(self, use_before: bool) -> StepOutcome:
        """Advance z[0] -> z[1]; the outcome's failed_step is 0 on failure, −1 on success."""
        b = self.buffers
        if isinstance(self._stepper, NativeStepper):
            failed = self._call(use_before)
            status = int(self.status[0])
            return StepOutcome(failed, status, self.iterations, self.residual_norm)
        before = b["z_before"] if use_before else None
        return self._stepper.run(
            self._alpha, self._dt, b["ref"], self._weight, self._tol, self._max_iter, before,
            b["z"], b["q_hist"], b["v_hist"],
        )  # fmt: skip


def make_stepper(residual_jacobian, n: int, n_z: int, n_ref: int) -> Stepper:
    """A stepper for any casadi Function ``servo_residual(z, p) -> (r, J)`` without parameters π.

    Compiled and cached like every library (keyed by the generated code, which is all it has);
    the casadi-VM stepper where nothing can be compiled.
    """
    import casadi as ca

    if n_z > MAX_UNKNOWNS:
        raise ValueError(
            f"the native stepper handles at most {MAX_UNKNOWNS} unknowns per step, got {n_z}"
        )
    generator = ca.CodeGenerator("servo_residual.c", {"with_header": False})
    generator.add(residual_jacobian)
    code = generator.dump()
    lib = load_library(
        "servo_stepper", [code], STEPPER_SOURCES, lambda: {"servo_residual.c": code},
        ["servo_bdf_run"], "the servo solver runs on casadi's virtual machine",
    )  # fmt: skip
    if lib is None:
        return PythonStepper(residual_jacobian, n, n_z, n_ref, np.zeros(0))
    return NativeStepper(lib, n, n_z, n_ref, np.zeros(0))
