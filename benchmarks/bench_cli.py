"""`crane-sim run scenarios/maneuver1_cylindrical.toml`, warm, with all its outputs, wall and CPU time.

Each run is a fresh process (as a user runs it), the compile cache warm. The project: the full
command (trajectory.csv, summary.json, figures/*.png, recording.rrd). The floor: the same command
with --no-figures --no-rerun (start-up, imports, solve, CSV and JSON); --no-rerun and --no-figures
between them give what the figures and the recording cost. CPU time of each (user + system of the
process and its writer children) is printed too: on a 2-core machine shared with other work, wall
time depends on what else runs, and wall time cannot fall below CPU time / 2. The load average
before and after is printed with them. Target (issue 13): <= 1.0 s wall.

What no drawing can remove is printed last: the CPU time of importing each writer's module in a
fresh process beyond what the command imports before it forks them, added to the floor's CPU time
and spread perfectly over two cores, is a lower bound of the command's wall time.

"Warm" includes Python's bytecode: the package's modules are compiled once into a cache folder of
this run (PYTHONPYCACHEPREFIX), as an installed package or a writable checkout has them, even where
PYTHONDONTWRITEBYTECODE is set (compiling crane_sim's modules anew costs every run ~0.15 s of CPU);
``--no-bytecode-cache`` measures with the environment as it is.

    python benchmarks/bench_cli.py [--repeats 7] [--no-bytecode-cache] [--against CHECKOUT]

``--against CHECKOUT`` times the command with all outputs of another checkout (a worktree of an
older commit) in alternation with this one, and prints the ratio.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "maneuver1_cylindrical.toml"
VARIANTS = {
    "all outputs": [],
    "--no-rerun (figures)": ["--no-rerun"],
    "--no-figures (recording)": ["--no-figures"],
    "--no-figures --no-rerun (floor)": ["--no-figures", "--no-rerun"],
}


def timed(args: list[str], env: dict[str, str], cwd: str | None = None) -> tuple[float, float]:
    """(wall, CPU) seconds of one ``crane-sim`` process (run in ``cwd``, with ``env``)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "crane_sim", *args],
        check=True, capture_output=True, env=env, cwd=cwd,
    )  # fmt: skip
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


SHARED = (
    "import crane_sim.cli, crane_sim.io.wind_series, crane_sim.model.urdf, crane_sim.plan.paths"
)
IMPORTS = {
    "python + numpy + what the writers share (forked from)": SHARED,
    "the figure writer (matplotlib)": f"{SHARED}; import gc; gc.disable(); "
    "import crane_sim.io.figure_writer",
    "the recording writer (rerun)": f"{SHARED}; import gc; gc.disable(); "
    "import crane_sim.io.rerun_log",
}
"""What each process of the command imports (a forked writer its module with the garbage collector
paused, as crane_sim.io.forked does); the writers' own part is theirs minus the first."""


def import_cpu(env: dict[str, str], repeats: int) -> dict[str, float]:
    """Median CPU seconds of a fresh ``python -c <imports>`` per entry of IMPORTS."""
    out = {}
    for name, code in IMPORTS.items():
        samples = []
        for _ in range(repeats):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([sys.executable, "-c", code], check=True, env=env)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            samples.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        out[name] = statistics.median(samples)
    return out


def against_samples(
    checkout: str, env: dict[str, str], tmp: str, repeats: int
) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """(this checkout's, the other's) timings of the command with all outputs, alternating."""
    here = str(Path(__file__).resolve().parent.parent)
    envs = {
        where: dict(env, PYTHONPATH=where, PYTHONPYCACHEPREFIX=f"{tmp}/pycache{k}")
        for k, where in enumerate((here, str(Path(checkout).resolve())))
    }
    args = ["run", str(SCENARIO), "--out", f"{tmp}/against", "-q"]
    for where, where_env in envs.items():
        timed(args, where_env, cwd=where)  # warm
    samples: list[list[tuple[float, float]]] = [[], []]
    for _ in range(repeats):
        for k, (where, where_env) in enumerate(envs.items()):
            samples[k].append(timed(args, where_env, cwd=where))
    return samples[0], samples[1]


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--no-bytecode-cache", action="store_true",
                        help="run with the environment as it is (PYTHONDONTWRITEBYTECODE kept)")  # fmt: skip
    parser.add_argument("--against", metavar="CHECKOUT",
                        help="also time the command with all outputs from another checkout "
                             "(e.g. git worktree add /tmp/old <commit>), alternating with this one")  # fmt: skip
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ)
        if not options.no_bytecode_cache:
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = f"{tmp}/pycache"
        runs = {
            name: ["run", str(SCENARIO), "--out", f"{tmp}/out{k}", "-q", *flags]
            for k, (name, flags) in enumerate(VARIANTS.items())
        }
        for args in runs.values():
            timed(args, env)  # warm: compile cache, file cache, bytecode
        load_before = _load()
        samples: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
        for _ in range(options.repeats):
            for name, args in runs.items():
                samples[name].append(timed(args, env))
        imports = import_cpu(env, options.repeats)
        if options.against:
            against = against_samples(options.against, env, tmp, options.repeats)
    wall = {name: statistics.median(w for w, _ in s) for name, s in samples.items()}
    cpu = {name: statistics.median(c for _, c in s) for name, s in samples.items()}
    cache = "no bytecode cache" if options.no_bytecode_cache else "bytecode cached"
    print(f"crane-sim run maneuver1_cylindrical, warm ({cache}), medians of {options.repeats}")
    print(f"  load average before {load_before}, after {_load()}")
    floor = "--no-figures --no-rerun (floor)"
    for name in runs:
        ratio = f"   ratio to the floor {wall[name] / wall[floor]:.2f}x" if name != floor else ""
        print(f"  {name:34s} {wall[name]:6.2f} s wall  {cpu[name]:6.2f} s CPU{ratio}")
    print("  target: <= 1.0 s wall with all outputs")
    if options.against:
        this, other = (statistics.median(w for w, _ in a) for a in against)
        this_cpu, other_cpu = (statistics.median(c for _, c in a) for a in against)
        print(f"  all outputs, alternating with {options.against}: {this:.2f} s wall "
              f"{this_cpu:.2f} s CPU here, {other:.2f} s wall {other_cpu:.2f} s CPU there   "
              f"ratio {this / other:.2f}x wall, {this_cpu / other_cpu:.2f}x CPU")  # fmt: skip
    shared, *writers = imports.values()
    own = [total - shared for total in writers]
    for name, mine in zip(list(imports)[1:], own, strict=True):
        print(f"  importing {name}: {mine:.2f} s CPU of its own")
    bound = (cpu[floor] + sum(own)) / 2
    print(
        f"  so no drawing at all would still take >= {bound:.2f} s wall on 2 cores: the floor's "
        f"{cpu[floor]:.2f} s CPU and the writers' imports, spread perfectly on both"
    )


if __name__ == "__main__":
    main()
