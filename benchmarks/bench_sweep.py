"""What the Dask engine of ``crane-sim sweep`` costs per case, and a 1 000-case Monte Carlo (issue 15).

Part 1, engine overhead (a tiny closed-loop case: the perturbed scenario shortened to 12 s at
Δt = 0.04, 300 steps). Measured in this process, side by side:

- the cases run one after the other in this process with ``run_case`` (the baseline: no engine);
- the same cases through the engine on one embedded worker (submission window, pickling of the
  scenario, scheduling, transfer of the outcome, a row appended to the part file per case);
- no-op tasks through the same cluster, one at a time (Dask's round-trip latency, which the
  engine's window of submitted cases hides).

Overhead per case = (engine wall − Σ case wall times on the worker) / cases.

Part 2: ``scenarios/sweeps/montecarlo_perturbed.toml`` with ``count`` raised to 1 000 (the paper's
20 s maneuver at Δt = 0.01) by ``run_sweep`` on an embedded cluster of one worker per CPU, all
outputs written; the target is ≤ 3 minutes on the project's 2-core machine.

    python benchmarks/bench_sweep.py              # both parts
    python benchmarks/bench_sweep.py --cases 40 --mc-count 0   # part 1 only
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from crane_sim.io.scenario import load_scenario
from crane_sim.studies import load_sweep, run_sweep
from crane_sim.studies.cases import case_scenario, iter_cases
from crane_sim.studies.engine import dask_cluster, run_cases
from crane_sim.studies.sample import parse_sample
from crane_sim.studies.spec import Sweep, check_swept_key
from crane_sim.studies.store import PartStore
from crane_sim.studies.sweep import case_row, sweep_columns
from crane_sim.studies.worker import CaseTask, run_case

REPO = Path(__file__).resolve().parent.parent


def tiny_sweep(count: int) -> Sweep:
    base = load_scenario(REPO / "scenarios" / "perturbed_offset_damping.toml")
    base = replace(
        base,
        trajectory=replace(base.trajectory, duration=12.0, accel_time=4.0),
        solver=replace(base.solver, dt=0.04),
    )
    sample = parse_sample(
        {
            "count": count,
            "seed": 1,
            "plant.trolley_damping": {"dist": "uniform", "low": 0.0, "high": 150.0},
        },
        check_swept_key,
    )
    return Sweep(name="bench_tiny", base=base, sample=sample)


def _noop(x: int) -> int:
    return x


def engine_overhead(count: int) -> None:
    sweep = tiny_sweep(count)
    cases = list(iter_cases(sweep))
    tasks = [CaseTask(c.index, c.case_id, case_scenario(sweep, c)) for c in cases]
    run_case(tasks[0])  # warm: imports, compiled libraries
    start = time.perf_counter()
    serial = [run_case(task) for task in tasks]
    serial_wall = time.perf_counter() - start
    per_case = serial_wall / count
    print(f"tiny closed-loop case in this process:   {per_case * 1e3:7.1f} ms per case (baseline)")

    start = time.perf_counter()
    with dask_cluster(workers=1) as cluster:
        started = time.perf_counter() - start
        print(f"embedded LocalCluster, 1 worker, start:  {started:7.2f} s")
        client = cluster.client
        client.submit(run_case, tasks[0], key="warm").result()  # the worker's imports
        start = time.perf_counter()
        for k in range(count):
            client.submit(_noop, k, key=f"noop-{k}").result()
        noop = (time.perf_counter() - start) / count
        print(
            f"no-op task, submitted and awaited:       {noop * 1e3:7.2f} ms per task (Dask floor)"
        )
        with tempfile.TemporaryDirectory() as folder:
            store = PartStore.open(Path(folder) / "p", sweep, sweep_columns(sweep), resume=False)
            outcomes = []

            def done(outcome) -> None:
                outcomes.append(outcome)
                store.append(case_row(sweep, cases[outcome.index], outcome))

            start = time.perf_counter()
            run_cases(cluster, iter(tasks), done, "bench")
            engine_wall = time.perf_counter() - start
            store.close()
    on_worker = sum(o.wall_time for o in outcomes)
    overhead = (engine_wall - on_worker) / count
    print(
        f"through the engine, 1 worker:            {engine_wall / count * 1e3:7.1f} ms per case "
        f"({engine_wall / serial_wall:.2f}x the baseline)"
    )
    print(
        f"engine overhead per case:                {overhead * 1e3:7.2f} ms "
        f"({overhead / per_case:.1%} of a tiny case; the window of submitted cases hides the "
        f"round trip)"
    )
    same = all(
        a.figures == b.figures and a.status == b.status
        for a, b in zip(serial, sorted(outcomes, key=lambda o: o.index), strict=True)
    )
    print(f"figures of merit equal to the in-process run: {same}")


def monte_carlo(count: int, workers: int) -> None:
    shipped = load_sweep(REPO / "scenarios" / "sweeps" / "montecarlo_perturbed.toml")
    sweep = replace(shipped, sample=replace(shipped.sample, count=count))
    one = case_scenario(sweep, next(iter_cases(sweep)))
    run_case(CaseTask(0, "warm", one))
    start = time.perf_counter()
    for k, case in enumerate(iter_cases(sweep)):
        if k == 5:
            break
        run_case(CaseTask(case.index, case.case_id, case_scenario(sweep, case)))
    per_case = (time.perf_counter() - start) / 5
    print(
        f"\nmontecarlo_perturbed case (20 s, Δt = 0.01) in this process: {per_case:.3f} s; "
        f"{count} cases / {workers} workers ideal: {count * per_case / workers:.1f} s"
    )
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        result = run_sweep(sweep, Path(folder) / "mc", workers=workers)
        wall = time.perf_counter() - start
    walls = [c.wall_time for c in result.cases]
    cpu = sum(float(c.row["cpu_time_s"]) for c in result.cases)
    print(
        f"{count}-case Monte Carlo, run_sweep, {workers} workers, all outputs: {wall:.1f} s "
        f"({wall / 60:.2f} min; target 3 min), {count / wall:.2f} cases/s, "
        f"{wall / (count * per_case / workers):.2f}x the ideal; "
        f"case on a worker: median {statistics.median(walls):.3f} s; "
        f"failed {len(result.failed)}"
    )
    print(
        f"CPU time of the cases on the workers: {cpu:.1f} s, i.e. {cpu / workers:.1f} s of wall "
        f"time on {workers} otherwise idle cores ({cpu / workers / 60:.2f} min); load average "
        f"during the run: {os.getloadavg()[0]:.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=40, help="tiny cases for part 1")
    parser.add_argument("--mc-count", type=int, default=1000, help="Monte Carlo cases (0: skip)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    engine_overhead(args.cases)
    if args.mc_count:
        monte_carlo(args.mc_count, args.workers)


if __name__ == "__main__":
    main()
