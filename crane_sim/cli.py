"""Command line interface: ``crane-sim run | validate | list`` (DESIGN.md, "Contracts").

``main(argv)`` returns the exit code instead of exiting, so tests can call it in-process:

- 0: success;
- 1: the motion is infeasible or the solver failed (:class:`InfeasibleMotionError`,
  :class:`SolverError`, any other :class:`CraneSimError`);
- 2: bad input: a scenario mistake (:class:`ScenarioError`), a bad command line or an output
  folder that must not be overwritten;
- 130: interrupted (Ctrl-C).

Every :class:`CraneSimError` is printed as one ``error: <message>`` line on stderr, without a
traceback; any other exception is a bug and propagates with its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import re
import signal
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from crane_sim.errors import CraneSimError, LimitViolationError, ScenarioError
from crane_sim.io.folders import (
    MANIFEST,
    OutputFolderError,
    OutputWriteError,
    check_output_folder,
    claim_folder,
)
from crane_sim.io.forked import ForkedWriter, Sent, as_writer, cancel_all

if TYPE_CHECKING:
    from crane_sim.io.results import Results
    from crane_sim.io.scenario import SCENARIOS_DIR, Scenario, resolve_scenario
    from crane_sim.runner import PlanOutcome, StoppedRunError

__all__ = ["SCENARIOS_DIR", "build_parser", "main", "resolve_scenario"]

PROG = "crane-sim"


EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

METHOD_NAMES = {
    "flat": "closed form (differential flatness)",
    "bdf1": "backward Euler, scheme (5.1)",
    **{f"bdf{k}": f"BDF-{k}" for k in range(2, 6)},
}


# --------------------------------------------------------------------------------------------------
# parser
# --------------------------------------------------------------------------------------------------

DESCRIPTION = """\
Inverse dynamics of an underactuated crane whose load must follow a prescribed path (Blajer &
Kołodziejczyk, servo constraints): the paper's rotary (tower) crane, the shipped gantry crane, or
a crane of your own URDF. A scenario TOML file describes the crane, the load path, the solver
and, optionally, the control loop; 'run' computes the crane motion q(t) and the inputs u (the
rotary crane: u = [M_b, F, M_w], bridge torque, trolley force, winch torque) that make the load
follow the path, and writes them with figures and a Rerun recording to an output folder."""

EPILOG = """\
examples:
  crane-sim run scenarios/maneuver1_cylindrical.toml
      paper maneuver 1 -> runs/maneuver1_cylindrical/{trajectory.csv, summary.json,
      figures/*.png, recording.rrd}
  crane-sim run maneuver2_line --method bdf4 --out runs/m2
      a shipped scenario by name, solved by BDF-4, written to runs/m2
  crane-sim run my.toml --dt 0.005 --no-figures --no-rerun
      only trajectory.csv and summary.json, with a time step of 5 ms
  crane-sim validate my.toml
      check a scenario file without running it
  crane-sim list
      the shipped scenarios
  crane-sim sweep scenarios/sweeps/gain_study_fig7.toml --workers 2
      the paper's Fig. 7 gain study (one run per β) -> runs/gain_study_fig7/{sweep.csv,
      sweep.json, figures/gain_study_fig7.png}
  rerun runs/maneuver1_cylindrical/recording.rrd
      open a recording in the Rerun viewer (or pass --spawn to 'run')

SCENARIO is a path to a .toml file or the name of a shipped scenario (see 'crane-sim list').
Units are SI throughout (m, s, kg, N, N·m). Exit codes: 0 success, 1 infeasible motion or solver
failure, 2 bad input (scenario, command line, output folder), 130 interrupted."""

RUN_DESCRIPTION = """\
Solve the inverse dynamics of a scenario and write to DIR:
  trajectory.csv  one row per time step: the coordinates and their rates by joint name, the
                  inputs by name (the rotary crane: M_b [N·m], F [N], M_w [N·m]), load position
                  and its reference [m], rope tension [N]
  summary.json    the scenario, solver statistics, wall times, error maxima
  figures/*.png   plots of the run (skip with --no-figures; --figure-format svg or pdf for
                  vector graphics, --titles for a title over each)
  recording.rrd   a Rerun recording for 3D playback (skip with --no-rerun)
The folder is written all or nothing: a failed run leaves no folder behind, and an earlier run
folder at DIR is replaced only when the new run succeeded and only if it holds nothing but what
that run wrote (.crane-sim.json lists it); DIR is checked before solving."""

VALIDATE_DESCRIPTION = """\
Load and validate a scenario without running it: every key and value, the load path (below the
plane the crane's rope hangs from; the rotary crane's clear of its tower) and that the time step
divides the duration into whole steps, and that the crane can follow the path (the closed form
checks rope tension, the reach of trolley and rope and the joint limits). Prints 'OK: <name> — <description>'
and the trajectory and solver settings."""

PLAN_DESCRIPTION = """\
Find the fastest maneuver that keeps every limit of the scenario's [limits] table (and the URDF's
effort and velocity limits) and write to DIR:
  planned.toml    a complete, runnable scenario: the scenario with the planned load path
  plan.json       duration [s], the active limits, every limit's margin (1 - use), solver
                  statistics, and a check run of planned.toml with the scenario's solver
  figures/limits.png  inputs, swing, tension and speeds against their limits (1 ms grid)
--method profile keeps the path's shape and its tau0/tau ratio and bisects the duration on the
closed form to 1 ms. --method optimal minimises the duration over the load path itself (a C4
rest-to-rest spline through the waypoints, if any), the limits imposed through the flatness map
of the casadi twin, solved by IPOPT; it is never slower than profile. A request no duration can
meet (a bound below what holding the load at rest needs, a target out of reach) exits 1 naming
the limit."""

COMPARE_DESCRIPTION = """\
Overlay two or more runs in the layout of the paper's Figs. 4 and 5 (maneuvers 1 and 2 together)
and write to DIR:
  figures/compare_paths.png   the load paths of every run: top view and 3D view (closed-loop
                              runs: the actual path dashed beside the reference)
  figures/compare_motion.png  the crane's coordinates and inputs over time, one curve per run
A RUN is a run folder of 'crane-sim run' or a scenario, which is run first (nothing is written
for it). The runs must be of cranes with the same coordinates and inputs; they may differ in
duration and time step. The folder is written all or nothing."""

SWEEP_DESCRIPTION = """\
Run a base scenario once per case of a sweep file on Dask and write to DIR:
  sweep.csv       one row per case: the grid and sampled values, status ("ok" or "failed at
                  t = ... s: ..."), the first limit violation of a case that ran (with its cause,
                  e.g. a sideways start's impulse), max |e| per axis and of the norm, final e [m],
                  per input of the crane its peak |u| and min/max (peak_abs_<input>_<unit>,
                  <input>_min_<unit>, ...: the rotary crane's peak_abs_M_b_Nm, peak_abs_F_N,
                  M_w_min_Nm, ...; the inputs applied to the plant), limit uses, then the
                  timings (the only columns that differ between two runs)
  sweep.json      the sweep definition and the statistics of the report
  figures/<name>.png                grids of up to 12 cases: the load errors overlaid
  figures/<name>_distributions.png  Monte Carlo / larger sweeps: CDF per figure of merit
  worst_case.toml the worst case (a failed one first, else the largest max |e|), runnable
  cases/<case>/   with --keep-runs: each case's trajectory.csv and summary.json
A sweep file holds name, description, base = "<scenario.toml>" (relative to the sweep file),
optionally components = ["ex"] (the error panels of the overlay figure), a [grid] table of dotted
scenario keys with lists of values (the cases are the product of the lists) and/or a [sample]
table (count, seed, "dotted.key" = { dist = "uniform", low, high } or { dist = "normal", mean,
std[, low, high] }; lists for vector keys): every grid point runs with every sample.
Every case is validated before the first runs; sweeps above %(max_cases)s cases are refused
unless --max-cases allows them. Each finished case is kept in DIR.partial/ as it finishes: a
killed or interrupted sweep (Ctrl-C) keeps them, and --resume runs only the missing ones. A
failing case (diverged loop, Newton) does not stop the sweep, nor does a case that kills its
worker (it is retried on another worker, then reported as failed); the exit code is 0 when the
sweep ran, whatever its cases did."""


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The ``crane-sim`` argument parser with its three subcommands."""
    from crane_sim.io.scenario import SCENARIOS_DIR, SOLVER_METHODS

    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(
        prog=PROG, description=DESCRIPTION, epilog=EPILOG, formatter_class=formatter
    )
    parser.add_argument("--version", action=_VersionAction)
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    scenario_help = "scenario: a .toml file, or the name of a shipped one (see 'crane-sim list')"

    run = commands.add_parser(
        "run",
        help="solve a scenario and write its results to a folder",
        description=RUN_DESCRIPTION,
        epilog=(
            "examples:\n"
            "  crane-sim run scenarios/maneuver1_cylindrical.toml\n"
            "  crane-sim run maneuver2_line --method bdf4 --out runs/m2\n"
            "  rerun runs/m2/recording.rrd        # open the recording"
        ),
        formatter_class=formatter,
    )
    run.add_argument("scenario", metavar="SCENARIO", help=scenario_help)
    run.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        help="output folder (default: runs/<scenario name> in the current directory); "
        "an existing run folder there is replaced, any other existing content is refused",
    )
    run.add_argument(
        "--dt",
        metavar="DT",
        type=_positive_seconds,
        help="time step Δt in seconds, overriding [solver] dt (must divide the duration into "
        "whole steps and be <= duration / 10; the paper uses 0.01)",
    )
    run.add_argument(
        "--method",
        choices=SOLVER_METHODS,
        help="solver, overriding [solver] method: flat = closed form (differential flatness), "
        "bdf1 = backward Euler (the paper's scheme 5.1), bdf2..bdf5 = BDF of that order",
    )
    run.add_argument(
        "--no-rerun",
        action="store_true",
        help="do not write the Rerun recording DIR/recording.rrd",
    )
    run.add_argument(
        "--no-figures",
        action="store_true",
        help="do not write the figures DIR/figures/*.png",
    )
    run.add_argument(
        "--spawn",
        action="store_true",
        help="also open the recording in a Rerun viewer (spawns one); not with --no-rerun",
    )
    run.add_argument(
        "--allow-violations",
        action="store_true",
        help="exit 0 even when the motion exceeds a limit of [limits] or of the URDF (the "
        "results and summary.json's limit report are written either way)",
    )
    run.add_argument(
        "--quiet",
        "-q",
        action="store_true",
        help="no progress bar and no report: print only the output folder",
    )
    _figure_options(run)
    run.set_defaults(handler=_cmd_run)

    validate = commands.add_parser(
        "validate",
        help="check a scenario file without running it",
        description=VALIDATE_DESCRIPTION,
        epilog="example:\n  crane-sim validate my.toml",
        formatter_class=formatter,
    )
    validate.add_argument("scenario", metavar="SCENARIO", help=scenario_help)
    validate.set_defaults(handler=_cmd_validate)

    listing = commands.add_parser(
        "list",
        help="list the shipped scenarios",
        description=f"List the shipped scenarios ({SCENARIOS_DIR}): name and description.",
        epilog="example:\n  crane-sim list\n  crane-sim run maneuver1_cylindrical",
        formatter_class=formatter,
    )
    listing.set_defaults(handler=_cmd_list)

    import os

    def at_least_one(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
        return value

    def scheduler_address(text: str) -> str:
        if not re.fullmatch(r"(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+(:\d+)?", text):
            raise argparse.ArgumentTypeError(
                f"must be a Dask scheduler address such as tcp://127.0.0.1:8786, got {text!r}"
            )
        return text

    from crane_sim.studies.cases import MAX_CASES

    sweep = commands.add_parser(
        "sweep",
        help="run a scenario over a grid of parameters and/or a Monte Carlo sample, on Dask",
        description=SWEEP_DESCRIPTION % {"max_cases": f"{MAX_CASES:,}"},
        epilog=(
            "examples:\n"
            "  crane-sim sweep scenarios/sweeps/gain_study_fig7.toml\n"
            "  crane-sim sweep montecarlo_perturbed --workers 2\n"
            "  crane-sim sweep montecarlo_perturbed --resume      # after Ctrl-C or a kill\n"
            "  dask scheduler & dask worker tcp://127.0.0.1:8786 --nthreads 1 &\n"
            "  crane-sim sweep gain_study_fig10 --scheduler tcp://127.0.0.1:8786 --out runs/fig10"
        ),
        formatter_class=formatter,
    )
    sweep.add_argument(
        "sweep",
        metavar="SWEEP",
        help="sweep file (.toml), or the name of a shipped one in scenarios/sweeps/",
    )
    sweep.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        help="output folder (default: runs/<sweep name>); an existing sweep folder there is "
        "replaced when the sweep has finished, any other existing content is refused",
    )
    where = sweep.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        metavar="N",
        type=at_least_one,
        help="worker processes of the embedded Dask LocalCluster (default: the number of CPUs, "
        f"here {os.cpu_count() or 1})",
    )
    where.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        type=scheduler_address,
        help="run on the Dask cluster of this scheduler instead (started with 'dask scheduler' "
        "and 'dask worker ADDRESS --nthreads 1', the same crane_sim installed on every worker)",
    )
    sweep.add_argument(
        "--resume",
        action="store_true",
        help="complete an interrupted sweep: run only the cases missing in DIR.partial/",
    )
    sweep.add_argument(
        "--max-cases",
        metavar="N",
        type=at_least_one,
        help=f"allow sweeps of up to N cases (default limit: {MAX_CASES:,})",
    )
    sweep.add_argument(
        "--keep-runs",
        action="store_true",
        help="also write every case's trajectory.csv and summary.json to DIR/cases/<case id>/",
    )
    sweep.add_argument(
        "--quiet",
        "-q",
        action="store_true",
        help="no progress bar and no report: print only the output folder",
    )
    _figure_options(sweep)
    sweep.set_defaults(handler=_cmd_sweep)

    plan = commands.add_parser(
        "plan",
        help="the fastest maneuver that keeps the limits: a runnable planned scenario",
        description=PLAN_DESCRIPTION,
        epilog=(
            "examples:\n"
            "  crane-sim plan my.toml --method profile --out runs/my_plan\n"
            "  crane-sim plan my.toml --method optimal --out runs/my_optimal\n"
            "  crane-sim run runs/my_optimal/planned.toml --method bdf4"
        ),
        formatter_class=formatter,
    )
    plan.add_argument("scenario", metavar="SCENARIO", help=scenario_help)
    plan.add_argument(
        "--method",
        choices=("profile", "optimal"),
        default="profile",
        help="profile: the scenario's own path as fast as the limits allow (bisection on the "
        "closed form, 1 ms); optimal: minimum time over the load path itself (IPOPT)",
    )
    plan.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        help="output folder (default: runs/<scenario name>_<method>); an existing plan folder "
        "there is replaced, any other existing content is refused",
    )
    plan.add_argument(
        "--no-figures", action="store_true", help="do not write DIR/figures/limits.png"
    )
    plan.add_argument(
        "--quiet", "-q", action="store_true", help="no report: print only the output folder"
    )
    _figure_options(plan)
    plan.set_defaults(handler=_cmd_plan)

    compare = commands.add_parser(
        "compare",
        help="overlay several runs in the layout of the paper's Figs. 4 and 5",
        description=COMPARE_DESCRIPTION,
        epilog=(
            "examples:\n"
            "  crane-sim compare maneuver1_cylindrical maneuver2_line --out runs/m1_m2\n"
            "  crane-sim compare runs/m1 runs/m1_bdf4 --label bdf1 --label bdf4\n"
            "  crane-sim compare runs/m1 runs/m2 --figure-format svg"
        ),
        formatter_class=formatter,
    )
    compare.add_argument(
        "runs",
        metavar="RUN",
        nargs="+",
        help="a run folder (trajectory.csv, summary.json) or a scenario (a .toml file or the name "
        "of a shipped one: run first, nothing written for it); two or more",
    )
    compare.add_argument(
        "--label",
        metavar="TEXT",
        action="append",
        help="legend label of each RUN, in order (default: the scenario names)",
    )
    compare.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        help="output folder (default: runs/compare_<name>_<name>...); an existing compare "
        "folder there is replaced, any other existing content is refused",
    )
    _figure_options(compare)
    compare.set_defaults(handler=_cmd_compare)
    return parser


FIGURE_FORMATS = ("png", "svg", "pdf")  # crane_sim.io.plots.FIGURE_FORMATS, without matplotlib


def _figure_options(parser: argparse.ArgumentParser) -> None:
    """--figure-format and --titles, for every command that draws figures."""
    parser.add_argument(
        "--figure-format",
        choices=FIGURE_FORMATS,
        default="png",
        help="file format of the figures (default: png; svg and pdf are vector graphics)",
    )
    parser.add_argument(
        "--titles",
        action="store_true",
        help="give each figure a title saying what it shows (default: none, as in a paper)",
    )


class _VersionAction(argparse.Action):
    """``--version``: print the installed distribution's version and exit, looked up only when
    asked (importlib.metadata's lookup is ~20 ms of every command otherwise)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS) -> None:
        super().__init__(
            option_strings, dest=dest, default=argparse.SUPPRESS, nargs=0,
            help="show the program's version number and exit",
        )  # fmt: skip

    def __call__(self, parser: argparse.ArgumentParser, *_: Any) -> None:
        print(f"{parser.prog} {_version()}")
        parser.exit()


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("crane_sim")
    except Exception:  # not installed as a distribution
        return "unknown"


# --------------------------------------------------------------------------------------------------
# scenario lookup
# --------------------------------------------------------------------------------------------------


def _load(args: argparse.Namespace) -> Scenario:
    from crane_sim.io.scenario import load_scenario, resolve_scenario

    args.source = resolve_scenario(args.scenario)
    return load_scenario(args.source)


# --------------------------------------------------------------------------------------------------
# commands
# --------------------------------------------------------------------------------------------------


def _cmd_list(args: argparse.Namespace, out: TextIO) -> int:
    from crane_sim.io.scenario import SCENARIOS_DIR, load_scenario, shipped_scenarios

    rows: list[tuple[str, str]] = []
    for path in shipped_scenarios():
        try:
            rows.append((path.stem, load_scenario(path).description))
        except ScenarioError as exc:
            rows.append((path.stem, f"(invalid: {exc})"))
    if not rows:
        print(f"no shipped scenarios found in {SCENARIOS_DIR}", file=out)
        return EXIT_OK
    width = max(len(name) for name, _ in rows)
    for name, description in rows:
        print(f"{name:<{width}}  {description}".rstrip(), file=out)
    return EXIT_OK


def _cmd_validate(args: argparse.Namespace, out: TextIO) -> int:
    from crane_sim.runner import preflight

    scenario = _load(args)
    preflight(scenario)
    description = f" — {scenario.description}" if scenario.description else ""
    print(f"OK: {scenario.name}{description}", file=out)
    print(_crane_line(scenario), file=out)
    print(_trajectory_line(scenario), file=out)
    print(_solver_line(scenario), file=out)
    if scenario.control is not None:
        alpha, beta, gamma = scenario.control.gains
        print(
            f"control: {scenario.control.mode}, α = {alpha:g} 1/s, β = {beta:g} 1/s², "
            f"γ = {gamma:g} 1/s³",
            file=out,
        )
    return EXIT_OK


def _crane_line(scenario: Scenario) -> str:
    """The crane's file, its coordinates and which input drives which joint."""
    from crane_sim.model.roles import crane_roles

    crane = scenario.crane
    roles = crane_roles(crane.urdf, crane.load_link, crane.inputs)
    inputs = ", ".join(
        f"{i.name} -> {i.joint}" + (f" (winch, r_w = {i.winch_radius:g} m)" if i.is_winch else "")
        for i in roles.inputs
    )
    return (
        f"crane: {crane.urdf.name}, load link {crane.load_link!r}; coordinates "
        f"{', '.join(roles.coordinates)}; inputs {inputs}"
    )


def _trajectory_line(scenario: Scenario) -> str:
    tr = scenario.trajectory

    def point(p: Sequence[float]) -> str:
        return "[" + ", ".join(f"{c:g}" for c in p) + "]"

    return (
        f"trajectory: {tr.kind} from {point(tr.start)} to {point(tr.target)} m in "
        f"{tr.duration:g} s (acceleration time {tr.accel_time:g} s)"
    )


def _solver_line(scenario: Scenario) -> str:
    solver, duration = scenario.solver, scenario.trajectory.duration
    steps = round(duration / solver.dt)
    line = (
        f"solver: {solver.method} ({METHOD_NAMES.get(solver.method, solver.method)}), "
        f"dt = {solver.dt:g} s, {steps} steps over {duration:g} s"
    )
    if solver.method != "flat":
        line += f", Newton tol = {solver.tol:g}, max_iter = {solver.max_iter}"
    return line


def _cmd_run(args: argparse.Namespace, out: TextIO) -> int:
    writers = _start_writers(args, getattr(args, "early_writers", {}))
    try:
        return _run(args, out, writers)
    finally:
        cancel_all(writer for _, writer in writers)


def _run(args: argparse.Namespace, out: TextIO, writers: list[tuple[str, ForkedWriter]]) -> int:
    from crane_sim.io.scenario import load_scenario, resolve_scenario

    source = args.source = resolve_scenario(args.scenario)
    scenario = load_scenario(source)
    given = {name: value for name, value in (("dt", args.dt), ("method", args.method)) if value}
    try:
        scenario = scenario.with_overrides(**given)
    except ScenarioError as exc:
        flags = " ".join(f"--{name} {value}" for name, value in given.items())
        raise ScenarioError(f"{source}: with {flags}: {exc}") from exc
    folder = args.out if args.out is not None else Path("runs") / _folder_name(scenario.name)
    with claim_folder(folder):  # no other crane-sim writes there until this run is written
        check_output_folder(folder, "run")  # before solving: fail fast, write nothing
        results, failure, solve_time, write_time = _solve_and_write(
            scenario, folder, writers, args.quiet
        )
    if args.quiet:
        print(folder, file=out)
    else:
        _report(out, scenario, results, folder, solve_time, write_time)
        if any(name == "recording" for name, _ in writers):
            from crane_sim.io.rerun_log import open_hint

            print(f"open the recording with: {open_hint(folder / 'recording.rrd')}", file=out)
    if failure is not None:
        print(
            f"the run stopped at t = {failure.time:.4g} s; the samples up to then are in {folder}",
            file=out,
        )
        raise failure
    if args.spawn:
        _spawn_viewer(folder / "recording.rrd")
    violation = results.summary.get("limits", {}).get("first_violation")
    if violation is not None and not args.allow_violations:
        from crane_sim.plan.limits import LimitReport

        message = LimitReport({}, violation).message()
        raise LimitViolationError(
            f"{message}; the results are in {folder} (pass --allow-violations to accept them)"
        )
    return EXIT_OK


def _solve_and_write(
    scenario: Scenario,
    folder: Path,
    writers: list[tuple[str, ForkedWriter]],
    quiet: bool,
) -> tuple[Results, StoppedRunError | None, float, float]:
    """Run the scenario and write its folder under a progress bar: results, the stop of a
    closed loop that had to stop (or None), solve and write times."""
    from tqdm import tqdm

    from crane_sim.runner import StoppedRunError, run

    stages = ["solve", *(name for name, _ in writers), "save"]
    bar = tqdm(
        total=len(stages),
        desc="solve",
        unit="stage",
        delay=1.0,
        leave=not sys.stderr.isatty(),  # a terminal: clear the bar; a log: keep its last line
        file=sys.stderr,
        disable=quiet,
        bar_format="{desc:<10} {bar} {n_fmt}/{total_fmt} [{elapsed}]",
    )
    with bar:
        start = time.perf_counter()
        try:
            results, failure = run(scenario), None
        except StoppedRunError as exc:  # keep what was computed up to the failure
            results, failure = exc.results, exc
        solve_time = time.perf_counter() - start
        bar.set_description_str(stages[1], refresh=False)  # the label says what runs now
        bar.update()
        forked = [writer for _, writer in writers]
        names = {id(writer): name for name, writer in writers}

        def check(writer: ForkedWriter) -> None:  # one that cannot work stops all, nothing kept
            _check_writer(names[id(writer)], writer)

        def staged(k: int) -> Callable[[Results, Path], Sent]:
            def then() -> None:  # the k-th writer is done: the label says what runs now
                bar.set_description_str(stages[k + 2], refresh=False)
                bar.update()

            write = as_writer(forked, k, then, check)  # hands each writer the results when ready
            # the results without solver objects: unpickling them would import the crane model
            return lambda results, staging: write(results.arrays_only(), staging)

        start = time.perf_counter()
        results.write(folder, writers=[staged(k) for k in range(len(writers))])
        bar.set_description_str("done", refresh=False)
        write_time = time.perf_counter() - start
        bar.update()

    return results, failure, solve_time, write_time


def _cmd_plan(args: argparse.Namespace, out: TextIO) -> int:
    from crane_sim.io.planned import check_plan_folder
    from crane_sim.runner import plan_scenario

    scenario = _load(args)
    folder = args.out
    if folder is None:
        folder = Path("runs") / _folder_name(f"{scenario.name}_{args.method}")
    with claim_folder(folder):  # no other crane-sim writes there until this plan is written
        check_plan_folder(folder)  # before planning: fail fast, write nothing
        outcome = plan_scenario(
            scenario, args.method, folder, figures=not args.no_figures,
            titles=args.titles, figure_format=args.figure_format,
        )  # fmt: skip
    if not args.quiet:
        _plan_report(outcome, scenario, args.method, folder, out)
    else:
        print(folder, file=out)
    verification = outcome.verification
    if "error" in verification:
        raise CraneSimError(
            f"the check run of the planned scenario failed: {verification['error']}; the plan is "
            f"in {folder}"
        )
    if verification["first_violation"] is not None:
        from crane_sim.plan.limits import LimitReport

        message = LimitReport({}, verification["first_violation"]).message()
        raise LimitViolationError(
            f"the check run of the planned scenario breaks a limit: {message}; the plan is in "
            f"{folder}"
        )
    return EXIT_OK


def _plan_report(
    outcome: PlanOutcome, scenario: Scenario, method: str, folder: Path, out: TextIO
) -> None:
    """The plan's figures: duration, what fell back, active limits, each limit, the check run."""
    result, verification = outcome.result, outcome.verification
    print(f"{scenario.name}: planned by --method {method} in {folder}", file=out)
    print(
        f"  duration {result.duration:.4f} s (the scenario's: "
        f"{scenario.trajectory.duration:g} s), planned in {result.stats['wall_time_s']:.2f} s",
        file=out,
    )
    if result.fallback:
        print(f"  the optimal planner kept the profile plan: {result.fallback}", file=out)
    active = result.to_dict()["active_limits"]
    print(f"  active limits: {', '.join(active) or 'none'}", file=out)
    rows = limit_rows(result.assessment.report.to_dict() if result.assessment.report else None)
    width = max((len(label) for label, _ in rows), default=0)
    for label, value in rows:
        print(f"  {label:<{width}}  {value}", file=out)
    if "error" not in verification:
        print(
            f"  check run of planned.toml ({verification['method']}): worst limit use "
            f"{100 * verification['worst_use']:.2f} %, max path error "
            f"{verification['max_constraint_violation_m']:.2g} m",
            file=out,
        )
    loop = outcome.closed_loop
    if loop is not None:
        print(f"  {loop['note']}", file=out)
        if "error" in loop:
            print(f"  closed-loop run of planned.toml failed: {loop['error']}", file=out)
        else:
            from crane_sim.plan.limits import LimitReport

            broken = LimitReport({}, loop["first_violation"]).message()
            print(
                f"  closed-loop run of planned.toml: worst limit use {100 * loop['worst_use']:.2f} %"
                + (f"; {broken}" if broken else ""),
                file=out,
            )
    print(f"run it with: crane-sim run {folder / 'planned.toml'}", file=out)


def _cmd_sweep(args: argparse.Namespace, out: TextIO) -> int:
    from crane_sim.studies import (
        SweepInterrupted,
        check_sweep_folder,
        format_report,
        load_sweep,
        resolve_sweep,
        run_sweep,
    )

    source = args.source = resolve_sweep(args.sweep)
    sweep = load_sweep(source, max_cases=args.max_cases)
    folder = args.out if args.out is not None else Path("runs") / _folder_name(sweep.name)
    check_sweep_folder(folder)  # before running: fail fast, write nothing

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr, flush=True)

    try:
        result = run_sweep(
            sweep,
            folder,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            keep_runs=args.keep_runs,
            progress=not args.quiet,
            max_cases=args.max_cases,
            say=say,
            titles=args.titles,
            figure_format=args.figure_format,
        )
    except SweepInterrupted as exc:
        print(
            f"interrupted: {exc.finished} of {exc.total} cases finished, kept in {exc.kept}; "
            f"run the same command with --resume to complete the sweep",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if args.quiet:
        print(folder, file=out)
        return EXIT_OK
    description = f" — {sweep.description}" if sweep.description else ""
    print(f"{sweep.name}{description}", file=out)
    print(format_report(result), file=out)
    ran = len(result.cases) - result.resumed
    resumed = f", {result.resumed} finished earlier" if result.resumed else ""
    workers = f" with {result.workers} worker{'s' if result.workers != 1 else ''}"
    print(
        f"{len(result.cases)} cases ({len(result.failed)} failed{resumed}): {ran} ran in "
        f"{result.wall_time:.2f} s{workers if ran else ''}",
        file=out,
    )
    print(f"output folder: {folder}", file=out)
    return EXIT_OK


def _cmd_compare(args: argparse.Namespace, out: TextIO) -> int:
    from crane_sim.io.compare import CompareError, Run, write_comparison
    from crane_sim.io.folders import staged_folder
    from crane_sim.io.plots import FigureOptions
    from crane_sim.io.run_folder import read_run
    from crane_sim.io.scenario import Scenario, load_scenario, resolve_scenario
    from crane_sim.runner import StoppedRunError, run

    if len(args.runs) < 2:
        raise CompareError(f"compare needs two runs or more, got {len(args.runs)}: {args.runs[0]}")
    if args.label is not None and len(args.label) != len(args.runs):
        raise CompareError(
            f"--label given {len(args.label)} times for {len(args.runs)} runs: give one per run"
        )
    loaded: list[tuple[str, str, Any]] = []  # (RUN as given, its name, Results or Scenario)
    for spec in args.runs:
        if Path(spec).is_dir():
            results = read_run(spec)
            name = (results.summary.get("scenario") or {}).get("name") or Path(spec).name
            loaded.append((spec, name, results))
            continue
        try:
            source = resolve_scenario(spec)
        except ScenarioError as exc:
            raise CompareError(f"{spec}: no such run folder, nor a scenario ({exc})") from None
        scenario = load_scenario(source)
        loaded.append((spec, scenario.name, scenario))
    names = [name for _, name, _ in loaded]
    labels = args.label or [name if names.count(name) == 1 else spec for spec, name, _ in loaded]
    default = "compare_" + "_".join(_folder_name(name) for name in names)
    folder = args.out if args.out is not None else Path("runs") / default[:120]
    options = FigureOptions(titles=args.titles, file_format=args.figure_format)
    with claim_folder(folder):
        check_output_folder(folder, "compare")  # before running anything
        runs = []
        for label, (spec, _, item) in zip(labels, loaded, strict=True):
            if not isinstance(item, Scenario):
                runs.append(Run(label, item))
                continue
            try:
                results = run(item)
            except StoppedRunError as exc:  # drawn up to where it stopped
                results = exc.results
                print(f"{spec}: {exc}; drawn up to t = {results.t[-1]:.4g} s", file=out)
            runs.append(Run(label, results))
        with staged_folder(folder, "compare") as staging:
            written = write_comparison(runs, staging, options)
    for path in written:
        print(Path(folder) / path.relative_to(path.parents[1]), file=out)
    return EXIT_OK


def _spawn_viewer(path: Path) -> None:
    """Open the written recording in a detached Rerun viewer (or say how to, without a display)."""
    from crane_sim.io import rerun_log

    rerun_log.open_viewer(path)


def _folder_name(name: str) -> str:
    """A scenario name made safe as a single folder name."""
    safe = re.sub(r"[^\w.+-]+", "_", name.strip()).strip("._")
    return safe or "scenario"


_WRITERS = {
    # two processes draw the figures (the helper forked, and the fonts of both loaded, while the
    # run is solved; matplotlib imported lean)
    "figures": ("crane_sim.io.figure_writer", "write_figures", {"prepare": "drawing_ready"},
                "--no-figures", "figures"),
    # spawn=False: the writer runs in Results.write's staging folder, which is renamed into place
    # afterwards, so a viewer started then would be pointed at a vanishing path; --spawn opens
    # the final DIR/recording.rrd once the folder is in place (_run).
    "recording": ("crane_sim.io.rerun_log", "write_recording", {"spawn": False}, "--no-rerun",
                  "the recording"),
}  # fmt: skip
"""Output name -> (module, function, keyword arguments, flag that skips it, what it writes)."""


def _start_writers(
    args: argparse.Namespace, early: dict[str, ForkedWriter]
) -> list[tuple[str, ForkedWriter]]:
    """The figure and recording writers the run asks for, each forked in its own process.

    ``early`` are writers :func:`main` forked before parsing (guessing from the raw arguments);
    those the run does not ask for are cancelled, those it asks for and lacks are forked now.
    """
    skip = {"--no-figures": args.no_figures, "--no-rerun": args.no_rerun}
    writers = []
    for name, (module, function, kwargs, flag, _) in _WRITERS.items():
        writer = early.pop(name, None)
        if skip[flag]:
            if writer is not None:
                writer.cancel()
            continue
        writer = writer or ForkedWriter(module, function, **kwargs)
        if name == "figures":
            writer.configure(titles=args.titles, file_format=args.figure_format)
        writers.append((name, writer))
    cancel_all(early.values())
    return writers


def _early_writers(argv: Sequence[str], early: dict[str, ForkedWriter]) -> None:
    """For ``run``, the writers forked before the arguments are parsed, so that their own imports
    (matplotlib, rerun: longer than the solve) overlap the rest, into ``early`` one by one (so an
    interrupt meanwhile leaves the caller what to cancel). A guess from the raw arguments (an
    abbreviated flag is also seen); :func:`_start_writers` corrects it."""
    if not argv or argv[0] != "run":
        return
    with _interrupt_after():  # a Ctrl-C inside a C extension's import can crash the interpreter
        # what the writers need too, imported once and shared (numpy, Results, the wind, the path
        # profile, the URDF reader); the solver's own imports (Pinocchio, the kernels) overlap theirs
        import crane_sim.io.wind_series
        import crane_sim.model.urdf
        import crane_sim.plan.paths  # noqa: F401

    given = {flag for arg in argv[1:] for flag in ("--no-figures", "--no-rerun")
             if len(arg) > len("--no-") and flag.startswith(arg)}  # fmt: skip
    for name, (module, function, kwargs, flag, _) in _WRITERS.items():
        if flag not in given:
            early[name] = ForkedWriter(module, function, **kwargs)


def _check_writer(name: str, writer: ForkedWriter) -> None:
    """A writer whose module cannot be imported is a one-line error naming the flag that skips it."""
    module, function, _, flag, what = _WRITERS[name]
    try:
        writer.check_import()
    except ImportError as exc:
        raise CraneSimError(
            f"cannot write {what}: {module}.{function} is not importable ({exc}); "
            f"pass {flag} to skip it"
        ) from exc


def _size(n: int) -> str:
    if n < 1024:
        return f"{n} B"
    for unit in ("KiB", "MiB", "GiB"):
        n /= 1024
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}"
    raise AssertionError  # unreachable


def _report(
    out: TextIO,
    scenario: Scenario,
    results: Results,
    folder: Path,
    solve_time: float,
    write_time: float,
) -> None:
    summary = results.summary
    solver = summary.get("solver", {})
    steps = solver.get("steps", len(results.t) - 1)
    method = solver.get("method", scenario.solver.method)
    description = f" — {scenario.description}" if scenario.description else ""
    print(f"{scenario.name}{description}", file=out)
    print(f"output folder: {folder}", file=out)
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST)
    width = max((len(str(p.relative_to(folder))) for p in files), default=0)
    for path in files:
        print(
            f"  {path.relative_to(folder)!s:<{width}}  {_size(path.stat().st_size):>10}", file=out
        )
    print(
        f"run {solve_time:.2f} s ({method}, {steps} steps of {scenario.solver.dt:g} s), "
        f"write {write_time:.2f} s",
        file=out,
    )
    rows: list[tuple[str, str]] = []
    inputs = summary.get("inputs", {})
    for name, item in results.summary["crane"]["inputs"].items():
        unit = item["unit"].replace(" ", "·")
        low, high = inputs.get(f"{name}_min"), inputs.get(f"{name}_max")
        peak = inputs.get(f"peak_abs_{name}")
        if peak is not None:
            rows.append((f"peak |{name}|", f"{peak:.4g} {unit}"))
        if low is not None and high is not None:
            rows.append((f"{name} range", f"{low:.4g} .. {high:.4g} {unit}"))
    tension = summary.get("tension", {})
    if tension.get("min_N") is not None and tension.get("max_N") is not None:  # None: no sample
        rows.append(("rope tension", f"{tension['min_N']:.4g} .. {tension['max_N']:.4g} N"))
    violation = summary.get("errors", {}).get("max_constraint_violation_m")
    if violation is not None:
        rows.append(("max constraint violation", f"{violation:.3g} m"))
    if "newton_iterations_mean" in solver and "newton_iterations_max" in solver:
        rows.append(
            (
                "Newton iterations",
                f"mean {solver['newton_iterations_mean']:.2f}, "
                f"max {solver['newton_iterations_max']}",
            )
        )
    rows.extend(limit_rows(summary.get("limits")))
    loop = summary.get("closed_loop")
    if loop is not None:
        peak = loop["max_abs_error_m"]
        final = loop["final_error_m"]
        rows.append((f"{loop['mode']} max |e| x, y, z", _millimetres(peak)))
        rows.append((f"{loop['mode']} final e x, y, z", _millimetres(final)))
        if "controller_step_us" in loop:
            step = loop["controller_step_us"]
            rows.append(("controller step", f"p50 {step['p50']:.0f} µs, p99 {step['p99']:.0f} µs"))
    width = max((len(label) for label, _ in rows), default=0)
    for label, value in rows:
        print(f"  {label:<{width}}  {value}", file=out)


def limit_rows(limits: dict[str, Any] | None) -> list[tuple[str, str]]:
    """Report rows: each limit's peak against its bound, its use and when it was first exceeded."""
    rows: list[tuple[str, str]] = []
    for key, check in ((limits or {}).get("checks") or {}).items():
        use = check["use"]
        text = (
            f"{'least' if key == 'min_tension' else 'peak'} {check['peak']:.4g} of "
            f"{check['limit']:.4g} {check['unit']} ({check['source']})"
        )
        text += f", use {100 * use:.1f} %" if use is not None else ""
        if check["first_exceeded_s"] is not None:
            text += f", EXCEEDED from t = {check['first_exceeded_s']:.4g} s"
        rows.append((f"limit {key}", text))
    return rows


def _millimetres(error: dict[str, float]) -> str:
    return ", ".join(f"{1e3 * error[axis]:.3g}" for axis in ("x", "y", "z")) + " mm"


# --------------------------------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------------------------------


def _tolerant(stream: TextIO) -> None:
    """Let a non-UTF-8 console print '—', 'Δ', 'N·m' as replacements instead of crashing."""
    encoding = (getattr(stream, "encoding", None) or "").lower().replace("-", "")
    reconfigure = getattr(stream, "reconfigure", None)
    if encoding != "utf8" and reconfigure is not None:
        with contextlib.suppress(ValueError, OSError):  # a stream that cannot be reconfigured
            reconfigure(errors="replace")


@contextlib.contextmanager
def _handling(signum: int, handler: Callable[[int, Any], None]) -> Iterator[None]:
    """``handler`` for signal ``signum`` within the block (signals left alone off the main thread)."""
    try:
        previous = signal.signal(signum, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signum, previous)


@contextlib.contextmanager
def _interrupt_after() -> Iterator[None]:
    """Hold Ctrl-C (and SIGTERM, which :func:`_signals_as_interrupt` raises as one too) until the
    block ends, then raise it: for imports of compiled extensions (Pinocchio, casadi, numpy),
    which a KeyboardInterrupt raised halfway through their module initialisation can leave
    crashing (a segmentation fault, a silent death by SIGINT)."""
    held: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        held.append(signum)

    with _handling(signal.SIGINT, hold), _handling(signal.SIGTERM, hold):
        yield
    if held:
        raise KeyboardInterrupt


@contextlib.contextmanager
def _signals_as_interrupt() -> Iterator[list[int]]:
    """Let Ctrl-C (SIGINT) and SIGTERM (kill, a scheduler, a container stopping) interrupt at any
    moment from :func:`main`'s first line, so a folder being written removes its staging folder and
    the command exits 130 instead of dying mid-write or printing a traceback. Before it only
    Python's start-up and ``import crane_sim.cli`` (kept free of numpy) run; there a Ctrl-C is
    still Python's own for the ``crane-sim`` script (``python -m crane_sim`` catches it).

    Yields the signals received. numpy and casadi wrap a KeyboardInterrupt raised inside their calls
    (``SystemError: ... returned a result with an exception set``), and IPOPT swallows it; an
    exception raised once a signal was received is the interrupt, whatever its type. A signal the
    process was started ignoring (``nohup``) stays ignored.
    """
    received: list[int] = []

    def interrupt(signum: int, frame: Any) -> None:
        received.append(signum)
        if signum == signal.SIGTERM:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a second SIGTERM ends the process
        raise KeyboardInterrupt

    previous = {}
    try:
        for signum in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(signum) != signal.SIG_IGN:
                previous[signum] = signal.signal(signum, interrupt)
    except ValueError:  # not the main thread: leave signals alone
        pass
    try:
        yield received
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def _one_line_warnings() -> Iterator[None]:
    """A warning (no compiler: the Python fallback; an unwritable compile cache) is one
    ``warning: <message>`` line on stderr, not Python's two with the source line that warned."""

    def line(message: Warning | str, *args: Any, **kwargs: Any) -> str:
        return f"warning: {' '.join(str(message).split())}\n"

    previous, warnings.formatwarning = warnings.formatwarning, line
    try:
        yield
    finally:
        warnings.formatwarning = previous


def main(argv: list[str] | None = None) -> int:
    """Run the ``crane-sim`` command line with ``argv`` (default: sys.argv[1:]); the exit code."""
    _tolerant(sys.stdout)
    _tolerant(sys.stderr)
    argv = sys.argv[1:] if argv is None else argv
    early: dict[str, ForkedWriter] = {}
    with _signals_as_interrupt() as received, _one_line_warnings():
        try:
            _early_writers(argv, early)  # forked first: their imports overlap everything below
            return _main(argv, early, received)
        except KeyboardInterrupt:
            return EXIT_INTERRUPTED
        except Exception:
            if received:  # the interrupt, wrapped by the library it was raised in
                return EXIT_INTERRUPTED
            raise
        finally:
            cancel_all(early.values())


SOLVING_COMMANDS = ("run", "validate", "sweep", "plan")
"""The commands that load a crane (Pinocchio, casadi's kernels): imported with Ctrl-C held."""


def _main(argv: list[str], early: dict[str, ForkedWriter], received: list[int]) -> int:
    with _interrupt_after():  # the sweep help's MAX_CASES imports the studies, Pinocchio with them
        parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command == "run" and args.spawn and args.no_rerun:
            parser.error("--spawn opens the recording, so it cannot be combined with --no-rerun")
    except SystemExit as exc:  # --help, --version or a usage error (argparse printed it)
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    args.early_writers = early
    try:
        if args.command in SOLVING_COMMANDS:  # (run: after its writers are forked)
            with _interrupt_after():  # a Ctrl-C inside a C extension's import can crash it
                import crane_sim.runner  # noqa: F401 — Pinocchio, the kernels
        return args.handler(args, sys.stdout)
    except CraneSimError as exc:
        if received:  # a failure the interrupt caused (a solver stopped mid-call)
            return EXIT_INTERRUPTED
        print(f"error: {_message(exc, getattr(args, 'source', None))}", file=sys.stderr)
        bad_input = isinstance(exc, ScenarioError | OutputFolderError)
        return EXIT_BAD_INPUT if bad_input else EXIT_FAILED


def _message(exc: CraneSimError, source: Path | None) -> str:
    """The error message, starting with the scenario file when it does not already (unless it is
    about the output, not the scenario)."""
    message = str(exc)
    about_output = isinstance(exc, OutputFolderError | OutputWriteError)
    if source is None or about_output or message.startswith(str(source)):
        return message
    return f"{source}: {message}"


def __getattr__(name: str) -> Any:
    """SCENARIOS_DIR and resolve_scenario, from the scenario schema (imported on first use)."""
    if name in ("SCENARIOS_DIR", "resolve_scenario"):
        from crane_sim.io import scenario

        return getattr(scenario, name)
    raise AttributeError(f"module 'crane_sim.cli' has no attribute {name!r}")


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
