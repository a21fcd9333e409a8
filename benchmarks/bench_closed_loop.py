"""The closed loop (5.2) of the shipped perturbed scenarios, 20 s, against a MuJoCo rollout.

The project's loop: hybrid controller (a BDF step of the inverse model per 10 ms) and plant
(10 RK4 sub-steps) compiled (crane_sim.control.simulate). The peer: MuJoCo stepping the same
plant (same crane, damping, step) under the loop's own inputs, without any controller. Also the
whole run() of each scenario (feedforward, loop, diagnostics, results) and the Python reference
loop. Where the loop's time goes: the controller's BDF steps (timed inside the C loop), the plant
alone (the compiled loop in open loop under the same inputs: 10 RK4 sub-steps x 4 stages of the
compiled forward dynamics per 10 ms), and the Python around the C call (the controller's set-up,
the wind table). Target (issue 13): loop <= 100 ms and faster than the MuJoCo rollout.

    python benchmarks/bench_closed_loop.py
"""

from __future__ import annotations

import statistics
import time

from peers import mujoco_rollout
from timing import interleaved, report

import crane_sim
from crane_sim.control import hybrid
from crane_sim.control.compiled_loop import simulate
from crane_sim.runner import make_controller, make_plant, plant_start, solve_inverse


def main() -> None:
    for name in ("perturbed_offset_damping", "wind_gust"):
        scenario = crane_sim.load_scenario(name)
        model = crane_sim.CraneModel.from_parameters(scenario.crane)
        sol = solve_inverse(scenario, model)
        crane, plant = make_plant(scenario)
        q0 = plant_start(scenario, crane, sol.reference)

        parts: dict[str, list[float]] = {"set-up": [], "controller": [], "C loop": [], "rest": []}

        def loop(run, parts=None, sol=sol, scenario=scenario, model=model, plant=plant, q0=q0):
            start = time.perf_counter()
            controller = make_controller(scenario, model, sol)
            set_up = time.perf_counter() - start
            result = run(plant, q0, sol.t, sol.reference, sol.u, controller)
            if parts is not None:
                parts["set-up"].append(set_up)
                parts["controller"].append(result.step_times.sum())
                parts["C loop"].append(result.wall_time)
                parts["rest"].append(time.perf_counter() - start - set_up - result.wall_time)
            return result

        compiled, reference = loop(simulate), loop(hybrid.simulate_reference)
        u = compiled.u
        scale = abs(reference.u).max(axis=1)
        print(
            f"{name}: compiled vs Pinocchio reference loop: load "
            f"{abs(compiled.load - reference.load).max():.1e} m, q "
            f"{abs(compiled.q - reference.q).max():.1e}, u "
            + " ".join(f"{x:.1e}" for x in abs(compiled.u - reference.u).max(axis=1) / scale)
            + " of each input's peak"
        )
        times = interleaved(
            {
                "loop": lambda loop=loop, parts=parts: loop(simulate, parts),
                "mujoco": lambda crane=crane, t=sol.t, u=u, q0=q0: mujoco_rollout(crane, t, u, q0),
                "plant": lambda plant=plant, q0=q0, sol=sol, u=u: simulate(
                    plant, q0, sol.t, sol.reference, u, None
                ),
                "run": lambda scenario=scenario: crane_sim.run(scenario),
                "python": lambda loop=loop: loop(hybrid.simulate_reference),
            },
            repeats=5,
        )
        report(
            f"{name}: closed loop, 20 s, medians",
            ("compiled closed loop (controller + plant)", times["loop"]),
            {
                "MuJoCo rollout of the same plant, same step (peer)": times["mujoco"],
                "Python/Pinocchio reference loop (before)": times["python"],
            },
            "loop <= 100 ms and faster than the MuJoCo rollout",
        )
        share = {key: statistics.median(values) * 1e3 for key, values in parts.items()}
        print(
            f"  in the loop (medians): controller {share['controller']:.1f} ms, plant and output "
            f"{share['C loop'] - share['controller']:.1f} ms (the plant alone, open loop: "
            f"{times['plant'] * 1e3:.1f} ms), controller set-up {share['set-up']:.1f} ms, "
            f"the rest (wind table, buffers) {share['rest']:.1f} ms"
        )
        print(f"  whole crane_sim.run({name}): {times['run'] * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
