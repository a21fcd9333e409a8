"""The closed loop (5.2) compiled: hybrid controller and plant stepped natively (``csrc/closed_loop.c``).

Generic over the model: the controller is the compiled BDF stepper of the control model's kernels,
the plant the compiled forward dynamics and output motion of the real crane's kernels
(:mod:`crane_sim.inverse.kernels`, each with its own parameters π: masses, damping, ...), the force
on the output (the wind) a table at the RK4 stage times computed in one vectorised call. Step for
step the loop of :func:`crane_sim.control.hybrid.simulate_reference` (RK4 with the plant's
sub-steps, zero-order hold, the same stop checks, the same messages, composed by the same Python
functions from what the C loop records); it agrees with that Pinocchio reference to ~3e-14 m in
the load path on every shipped closed-loop scenario, its inputs to the loop's own round-off floor
(~1e-9 of their peak: ``benchmarks/closed_loop_roundoff.py``). Per control step the plant costs 40
evaluations of the forward dynamics (0.2 µs each for the rotary crane), the controller one BDF step
(~6 µs): a 20 s loop takes ~30 ms.

:func:`simulate` runs it, or the Python reference where nothing can be compiled.
"""

from __future__ import annotations

import ctypes
import functools
import time
from pathlib import Path

import numpy as np

from crane_sim.control.hybrid import (
    DIVERGENCE_LIMIT_M,
    ClosedLoopResult,
    HybridController,
    empty_result,
    input_limits,
    input_stop_reason,
    sample_stop_reason,
    simulate_reference,
    stopped_at,
)
from crane_sim.control.plant import Plant
from crane_sim.control.start import start_offset
from crane_sim.errors import InfeasibleMotionError, SolverError
from crane_sim.inverse.codegen import CSRC, load_library
from crane_sim.inverse.kernels import model_kernels
from crane_sim.inverse.servo import BDF_COEFFICIENTS
from crane_sim.inverse.stepper import NativeStepper, StepOutcome
from crane_sim.model.structure import parameter_values

LOOP_SOURCES = (Path(__file__).with_name("csrc") / "closed_loop.c", CSRC / "kernels.h",
                CSRC / "kernel_map.c")  # fmt: skip
_OK, _BAD_SAMPLE, _CONTROLLER, _BAD_INPUT, _NO_MEMORY = range(5)
_P = ctypes.c_void_p
_I, _D = ctypes.c_int, ctypes.c_double


class _LoopSpec(ctypes.Structure):
    """``loop_spec`` of csrc/closed_loop.c, field for field."""

    _fields_ = [
        ("nq", _I), ("n_u", _I), ("count", _I), ("substeps", _I), ("closed", _I),
        ("dt", _D), ("control_dt", _D),
        ("dynamics", _P), ("output", _P), ("dynamics_work", _P), ("output_work", _P),
        ("plant_params", _P), ("stage_force", _P), ("sample_force", _P),
        ("step", _P), ("order", _I), ("n_par", _I), ("max_iter", _I),
        ("bdf_alpha", _P), ("control_params", _P), ("weight", _P), ("tol", _D), ("gains", _P),
        ("gamma", _P), ("dgamma", _P), ("ddgamma", _P), ("feedforward", _P),
        ("lower", _P), ("upper", _P), ("input_limit", _P), ("divergence_limit", _D),
    ]  # fmt: skip


@functools.cache
def _loop_library() -> ctypes.CDLL | None:
    lib = load_library(
        "closed_loop", [], LOOP_SOURCES, dict, ["closed_loop_run"],
        "the closed loop runs in Python on the Pinocchio plant",
    )  # fmt: skip
    if lib is not None:
        lib.closed_loop_run.restype = ctypes.c_int
        lib.closed_loop_run.argtypes = [ctypes.POINTER(_LoopSpec), *([_P] * 20)]
    return lib


def stage_times(t: np.ndarray, substeps: int) -> np.ndarray:
    """The times the plant's RK4 evaluates the force at: (N − 1, substeps, 3) for s, s + h/2, s + h.

    s = t_i + k h with h = (t_1 − t_0) / substeps, exactly as the reference plant computes them.
    """
    h = (t[1] - t[0]) / substeps
    starts = t[:-1, None] + np.arange(substeps)[None, :] * h
    return np.stack([starts, starts + 0.5 * h, starts + h], axis=-1)


def _force_tables(plant: Plant, t: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The force on the output at the RK4 stage times (N − 1, substeps, 3, 3) and at the samples."""
    if plant.output_force is None:
        return None, None
    times = stage_times(t, plant.options.substeps)
    stages = plant.output_force(times.ravel()).T.reshape(*times.shape, 3)
    samples = plant.output_force(t).T
    return np.ascontiguousarray(stages), np.ascontiguousarray(samples)


def _c(array: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=float)


def simulate(
    plant: Plant,
    q0: np.ndarray,
    t: np.ndarray,
    reference: np.ndarray,
    feedforward: np.ndarray,
    controller: HybridController | None,
) -> ClosedLoopResult:
    """Run the plant from rest at q0 over the grid ``t`` under ZOH control, compiled where possible.

    Same contract as :func:`crane_sim.control.hybrid.simulate_reference` (which runs where no
    library can be built): ``feedforward`` (n_u, N), u[:, i+1] held on [t_i, t_{i+1}]; with a
    controller its u (feedforward + feedback, 5.2) instead. Raises ClosedLoopError with the
    partial result when the loop cannot go on.
    """
    lib = _loop_library()
    plant_kernels = model_kernels(plant.system)
    if (
        lib is None
        or plant_kernels.library is None
        or (
            controller is not None
            and not isinstance(controller.solver.equations.stepper, NativeStepper)
        )
    ):
        return simulate_reference(plant, q0, t, reference, feedforward, controller)
    return _run(lib, plant, plant_kernels, q0, t, reference, feedforward, controller)


def _run(lib, plant, plant_kernels, q0, t, reference, feedforward, controller) -> ClosedLoopResult:
    system = plant.system
    count, n, n_u = t.size, system.nv, feedforward.shape[0]
    closed = controller is not None
    result = empty_result(t, n, n_u, closed)
    limits = input_limits(feedforward)
    stage_force, sample_force = _force_tables(plant, t)
    keep = {  # every array the C loop reads, alive until it returns
        "plant_params": _c(parameter_values(system)),
        "gamma": _c(reference[0].T), "dgamma": _c(reference[1].T), "ddgamma": _c(reference[2].T),
        "feedforward": _c(feedforward.T),
        "lower": _c(system.model.lowerPositionLimit), "upper": _c(system.model.upperPositionLimit),
        "input_limit": _c(limits), "stage_force": stage_force, "sample_force": sample_force,
    }  # fmt: skip
    dynamics, dynamics_work = plant_kernels.address("forward_dynamics")
    output, output_work = plant_kernels.address("output_motion")
    spec = _LoopSpec(
        nq=n, n_u=n_u, count=count, substeps=plant.options.substeps, closed=int(closed),
        dt=float(t[1] - t[0]), dynamics=dynamics, output=output, dynamics_work=dynamics_work,
        output_work=output_work, divergence_limit=DIVERGENCE_LIMIT_M,
    )  # fmt: skip
    for name, array in keep.items():
        setattr(spec, name, None if array is None else array.ctypes.data)
    if closed:
        keep.update(_controller_fields(spec, controller))
    buffers = _controller_buffers(controller, n, n_u)
    rows = {name: np.zeros((count, getattr(result, name).shape[0])) for name in
            ("q", "v", "acceleration", "u", "u_ff", "load", "load_velocity", "error")}  # fmt: skip
    status = {"iterations": np.zeros(1, np.int32), "residual": np.zeros(1),
              "status": np.zeros(1, np.int32), "u_stop": np.zeros(n_u)}  # fmt: skip
    code = ctypes.c_int(0)
    q_start = _c(q0)
    start = time.perf_counter()
    stop = lib.closed_loop_run(
        ctypes.byref(spec), q_start.ctypes.data,
        *(rows[name].ctypes.data for name in ("q", "v", "acceleration", "u", "u_ff", "load",
                                               "load_velocity", "error")),
        result.step_times.ctypes.data if closed else None,
        *(buffers[name].ctypes.data for name in ("z", "z_before", "q_hist", "v_hist", "ref")),
        *(status[name].ctypes.data for name in ("iterations", "residual", "status", "u_stop")),
        ctypes.byref(code),
    )  # fmt: skip
    wall = time.perf_counter() - start
    if code.value == _NO_MEMORY:
        raise MemoryError("the compiled closed loop could not allocate its buffers")
    for name, values in rows.items():
        getattr(result, name)[:] = values.T
    result.wall_time = wall
    if code.value == _OK:
        return result
    i = stop
    reason = _stop_reason(plant, controller, result, code.value, i, status, limits)
    last = i == count - 1
    raise stopped_at(result, i, feedforward[:, i if last else i + 1], reason)


def _controller_fields(spec: _LoopSpec, controller: HybridController) -> dict[str, np.ndarray]:
    solver = controller.solver
    opts = solver.options
    stepper = solver.equations.stepper
    keep = {
        "bdf_alpha": _c(BDF_COEFFICIENTS[opts.order]),
        "control_params": _c(stepper.parameters),
        "weight": _c(solver.newton_weights),
        "gains": _c([controller.gains.alpha, controller.gains.beta, controller.gains.gamma]),
    }
    for name, array in keep.items():
        setattr(spec, name, array.ctypes.data)
    spec.step = stepper.run_address
    spec.order, spec.n_par, spec.max_iter = opts.order, stepper.parameters.size, opts.max_iter
    spec.tol, spec.control_dt = opts.tol, opts.dt
    return keep


def _controller_buffers(
    controller: HybridController | None, n: int, n_u: int
) -> dict[str, np.ndarray]:
    """The controller's own state buffers (written in place), or scratch ones in open loop."""
    if controller is not None:
        return {
            name: controller.buffers[name] for name in ("z", "z_before", "q_hist", "v_hist", "ref")
        }
    n_z = 2 * n + n_u
    return {"z": np.zeros((2, n_z)), "z_before": np.zeros(n_z), "q_hist": np.zeros((1, n)),
            "v_hist": np.zeros((1, n)), "ref": np.zeros((1, 9))}  # fmt: skip


def _stop_reason(
    plant: Plant,
    controller: HybridController | None,
    result: ClosedLoopResult,
    code: int,
    i: int,
    status: dict[str, np.ndarray],
    limits: np.ndarray,
) -> str:
    """The message of a stop at sample ``i``, worded by the reference loop's own functions."""
    t = float(result.t[i])
    if code == _BAD_SAMPLE:
        reason = sample_stop_reason(
            plant, t, result.q[:, i], result.error[:, i], controller is not None
        )
    elif code == _BAD_INPUT:
        order = None if controller is None else controller.solver.options.order
        offset = start_offset(plant, order, result.error[:, 0], i)
        reason = input_stop_reason(plant, t, status["u_stop"], limits, offset)
    else:
        outcome = StepOutcome(0, int(status["status"][0]), status["iterations"], status["residual"])
        try:
            controller.raise_failure(i, outcome)  # type: ignore[union-attr]
        except (SolverError, InfeasibleMotionError) as exc:
            return f"controller: {exc}"
        reason = None
    if reason is None:  # the C checks and the Python ones disagree: a bug, not a user error
        raise RuntimeError(
            f"the compiled loop stopped at t = {t:.4g} s (code {code}) for no reason"
        )
    return reason
