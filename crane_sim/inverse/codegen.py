"""Compile the servo residual/Jacobian to C once and run the BDF Newton loop natively.

casadi generates C for the residual r(z; p) and its exact Jacobian; ``csrc/bdf_newton.c`` holds the
stepper. Both are compiled with the machine's C compiler into a shared library cached on disk, keyed
by a hash of the generated code (so by model and equations), the stepper source and the flags. Where
no compiler exists, a Python loop over the casadi virtual machine runs the same algorithm (slower)
and a warning says so.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

_DRIVER = Path(__file__).with_name("csrc") / "bdf_newton.c"
MAX_UNKNOWNS = 256
"""Largest z = [q, v, u] the stepper's LU takes (MAX_NZ in csrc/bdf_newton.c)."""
_CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")
_DOUBLE_P = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_INT_P = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")


def cache_dir() -> Path:
    """Where compiled steppers live: $CRANE_SIM_CACHE, else $XDG_CACHE_HOME/crane_sim."""
    base = os.environ.get("CRANE_SIM_CACHE")
    if base:
        return Path(base)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "crane_sim"


def find_compiler() -> str | None:
    """Path of the C compiler ($CC, else cc or gcc), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and (path := shutil.which(name)):
            return path
    return None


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


@dataclass
class StepOutcome:
    """What the stepper reports: the failed step (−1 if none), its status, per-step Newton data."""

    failed_step: int
    status: int
    iterations: np.ndarray
    residual_norm: np.ndarray


class NativeStepper:
    """The compiled BDF Newton loop (``servo_bdf_run`` of csrc/bdf_newton.c)."""

    backend = "native"

    def __init__(self, library: Path, n: int, n_z: int, n_ref: int) -> None:
        self.library_path = library
        self._lib = ctypes.CDLL(str(library))
        run = self._lib.servo_bdf_run
        run.restype = ctypes.c_int
        run.argtypes = [
            ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_double,
            _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, ctypes.c_double, ctypes.c_int, ctypes.c_void_p,
            _DOUBLE_P,
            _DOUBLE_P, _DOUBLE_P, _INT_P, _DOUBLE_P, _INT_P,
        ]  # fmt: skip
        self._run = run
        self.n, self.n_z, self.n_ref = n, n_z, n_ref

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
    ):
        """A one-step call with every pointer bound once (see :class:`PreparedStep`)."""
        run = ctypes.CFUNCTYPE(ctypes.c_int, *([ctypes.c_int] * 5), ctypes.c_double,
                               ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double,
                               ctypes.c_int, *([ctypes.c_void_p] * 7))(("servo_bdf_run", self._lib))  # fmt: skip
        fixed = (self.n, self.n_z, self.n_ref, 1, order, dt, alpha.ctypes.data,
                 buffers["ref"].ctypes.data, weight.ctypes.data, tol, max_iter)  # fmt: skip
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
        check_buffers(self.n, self.n_z, self.n_ref, len(alpha) - 1, n_steps, {
            "ref": ref, "weight": weight, "z": z, "q_hist": q_hist, "v_hist": v_hist,
            "z_before": z_before,
        })  # fmt: skip
        iterations = np.zeros(n_steps, dtype=np.int32)
        residual = np.zeros(n_steps)
        status = np.zeros(n_steps, dtype=np.int32)
        before = None if z_before is None else z_before.ctypes.data
        failed = self._run(
            self.n, self.n_z, self.n_ref, n_steps, len(alpha) - 1, dt,
            np.asarray(alpha, dtype=float), ref, weight, tol, max_iter, before, z, q_hist, v_hist,
            iterations, residual, status,
        )  # fmt: skip
        return StepOutcome(failed, int(status[failed]) if failed >= 0 else 0, iterations, residual)


class PreparedStep:
    """One stepper call on fixed buffers, for a controller that advances one step at a time.

    The arrays (owned by the caller, updated in place) are converted to C pointers once, so a
    call costs the Newton iterations plus a few microseconds. ``z`` has two rows: the current
    state and the next one; ``z_before`` the state before the current one (the predictor).
    """

    def __init__(
        self,
        stepper: NativeStepper | PythonStepper,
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


class PythonStepper:
    """The same Newton/BDF loop in Python over casadi's virtual machine (no C compiler needed)."""

    backend = "casadi-vm"

    def __init__(self, residual_jacobian: ca.Function, n: int, n_z: int, n_ref: int) -> None:
        self._fn = residual_jacobian
        self.n, self.n_z, self.n_ref = n, n_z, n_ref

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
                 ref[step]]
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


def _compile(code: str, compiler: str) -> Path:
    """Compile generated code + the stepper into the cache (atomic, safe for parallel workers)."""
    driver = _DRIVER.read_text()
    key = hashlib.sha256(
        "\0".join([code, driver, compiler, *_CFLAGS, ca.__version__]).encode()
    ).hexdigest()[:20]
    target = cache_dir() / f"servo_{key}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        source = Path(tmp) / "servo_residual.c"
        source.write_text(code)
        built = Path(tmp) / target.name
        cmd = [compiler, *_CFLAGS, "-o", str(built), str(source), str(_DRIVER), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
        os.replace(built, target)
    return target


def make_stepper(
    residual_jacobian: ca.Function, n: int, n_z: int, n_ref: int
) -> NativeStepper | PythonStepper:
    """Native stepper for ``residual_jacobian`` (compiled once, cached), else the VM fallback."""
    if n_z > MAX_UNKNOWNS:
        raise ValueError(
            f"the native stepper handles at most {MAX_UNKNOWNS} unknowns per step, got {n_z}"
        )
    compiler = find_compiler()
    if compiler is None or os.environ.get("CRANE_SIM_NO_COMPILE"):
        warnings.warn(
            "no C compiler found (set CC): the servo solver runs on casadi's virtual machine, "
            "about 100x slower",
            RuntimeWarning,
            stacklevel=2,
        )
        return PythonStepper(residual_jacobian, n, n_z, n_ref)
    generator = ca.CodeGenerator("servo_residual.c", {"with_header": False})
    generator.add(residual_jacobian)
    return NativeStepper(_compile(generator.dump(), compiler), n, n_z, n_ref)
