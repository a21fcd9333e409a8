"""The crane-sim command line: run / validate / list, exit codes, messages, all-or-nothing output."""

from __future__ import annotations

import json
import os
import runpy
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import one_error_line

import crane_sim.runner
from crane_sim.cli import main
from crane_sim.io.folders import MANIFEST
from crane_sim.io.results import TRAJECTORY_COLUMNS

REPO = Path(__file__).resolve().parent.parent
MANEUVER1 = REPO / "scenarios" / "maneuver1_cylindrical.toml"
CSV_HEADER = [
    "t", "phi", "s", "l", "theta1", "theta2", "dphi", "ds", "dl", "dtheta1", "dtheta2",
    "M_b", "F", "M_w", "x", "y", "z", "x_ref", "y_ref", "z_ref", "tension",
]  # fmt: skip
FAST = ["--method", "flat", "--no-rerun", "--no-figures"]


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------------------
# run
# --------------------------------------------------------------------------------------------------


def test_run_writes_the_trajectory_and_summary(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["run", str(MANEUVER1), *FAST, "--out", str(out)]) == 0
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].split(",") == CSV_HEADER == list(TRAJECTORY_COLUMNS)
    assert len(lines) - 1 == 2001
    assert all(len(line.split(",")) == len(CSV_HEADER) for line in lines[1:])
    summary = json.loads((out / "summary.json").read_text())
    assert "scenario" in summary and "solver" in summary
    assert summary["solver"]["method"] == "flat"
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "summary.json", "trajectory.csv"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging folder left behind

    report = capsys.readouterr().out
    assert str(out) in report
    for text in ("trajectory.csv", "summary.json", "KiB", "peak |M_b|", "peak |F|", "M_w range"):
        assert text in report
    assert "max constraint violation" in report
    assert "Newton" not in report  # the closed form has no Newton iterations


def test_run_with_figures_and_recording(tmp_path: Path, capsys) -> None:
    from crane_sim.io.rerun_log import open_hint

    out = tmp_path / "full"
    assert main(["run", "maneuver1_cylindrical", "--method", "bdf2", "--out", str(out)]) == 0
    assert sorted((out / "figures").glob("*.png"))
    assert (out / "recording.rrd").stat().st_size > 0
    assert (out / "trajectory.csv").is_file() and (out / "summary.json").is_file()
    report = capsys.readouterr().out
    assert "recording.rrd" in report and "figures/" in report
    assert "Newton iterations" in report
    assert open_hint(out / "recording.rrd") in report


def test_run_by_name_defaults_to_runs_folder_and_overrides_the_solver(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    args = ["run", "maneuver2_line", "--no-rerun", "--no-figures", "--method", "bdf3"]
    assert main([*args, "--dt", "0.02", "--quiet"]) == 0
    out = Path("runs") / "maneuver2_line"
    assert capsys.readouterr().out.strip() == str(out)
    solver = json.loads((out / "summary.json").read_text())["solver"]
    assert (solver["method"], solver["dt"], solver["steps"]) == ("bdf3", 0.02, 1000)
    # an earlier run folder is replaced by the next run
    assert main([*args, "--quiet"]) == 0
    assert json.loads((out / "summary.json").read_text())["solver"]["steps"] == 2000


def test_run_refuses_to_replace_a_folder_that_is_not_a_run(tmp_path: Path, capsys) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["run", str(MANEUVER1), *FAST, "--out", str(out)]) == 2
    assert "notes.txt" in one_error_line(capsys.readouterr().err)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_progress_bar_shows_on_runs_longer_than_a_second(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    real_run = crane_sim.runner.run

    def slow_run(scenario):
        time.sleep(1.05)
        return real_run(scenario)

    monkeypatch.setattr(crane_sim.runner, "run", slow_run)
    assert main(["run", str(MANEUVER1), *FAST, "--out", str(tmp_path / "a")]) == 0
    assert "2/2" in capsys.readouterr().err
    assert main(["run", str(MANEUVER1), *FAST, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


# --------------------------------------------------------------------------------------------------
# validate, list, help
# --------------------------------------------------------------------------------------------------


def test_validate(capsys) -> None:
    assert main(["validate", str(MANEUVER1)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("OK: maneuver1_cylindrical — Paper section 6.2")
    assert any(line.startswith("solver: bdf1") and "dt = 0.01 s" in line for line in lines)


def test_validate_by_name_and_a_dt_that_does_not_fit(tmp_path: Path, capsys) -> None:
    assert main(["validate", "maneuver2_line"]) == 0
    assert capsys.readouterr().out.startswith("OK: maneuver2_line — ")
    path = write(tmp_path, "[solver]\ndt = 0.03\n")
    assert main(["validate", str(path)]) == 2
    assert "solver.dt" in one_error_line(capsys.readouterr().err)


def test_list(capsys) -> None:
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in lines]
    assert "maneuver1_cylindrical" in names and "maneuver2_line" in names
    assert any(line.startswith("maneuver1_cylindrical") and "maneuver 1" in line for line in lines)


def test_help_in_process(capsys) -> None:
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for example in (
        "crane-sim run scenarios/maneuver1_cylindrical.toml",
        "crane-sim run maneuver2_line --method bdf4 --out runs/m2",
        "crane-sim validate my.toml",
        "crane-sim list",
        "rerun runs/",
    ):
        assert example in text
    assert main(["run", "--help"]) == 0
    text = capsys.readouterr().out
    for option in ("--out", "--dt", "--method", "--no-rerun", "--no-figures", "--spawn", "--quiet"):
        assert option in text
    assert "seconds" in text


def test_version_is_the_installed_distributions(capsys) -> None:
    from importlib.metadata import version

    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"crane-sim {version('crane_sim')}\n"


def test_python_dash_m(monkeypatch, capsys) -> None:
    monkeypatch.setattr(sys, "argv", ["crane_sim", "list"])
    with pytest.raises(SystemExit) as info:
        runpy.run_module("crane_sim", run_name="__main__")
    assert info.value.code == 0
    assert "maneuver2_line" in capsys.readouterr().out


def test_installed_entry_point_help() -> None:
    exe = shutil.which("crane-sim")
    assert exe is not None, "crane-sim is not on PATH: pip install -e ."
    proc = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: crane-sim")
    assert "run" in proc.stdout and "validate" in proc.stdout and "list" in proc.stdout


# --------------------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------------------

BAD_INPUTS = {
    "unknown key": ("[crane]\nload_mas = 100\n", "crane.load_mas"),
    "negative mass": ("[crane]\nload_mass = -100\n", "crane.load_mass"),
    "missing urdf": ('[crane]\nurdf = "no_such.urdf"\n', "crane.urdf"),
    "malformed toml": ("[crane\nload_mass = 100\n", "malformed TOML"),
    "wrong type": ('[trajectory]\nduration = "long"\n', "trajectory.duration"),
    "start above girder": ("[trajectory]\nstart = [5, 0, 1]\n", "trajectory.start"),
}


@pytest.mark.parametrize("case", BAD_INPUTS)
def test_bad_input_exit_2_one_line_no_folder(tmp_path: Path, capsys, case: str) -> None:
    text, key = BAD_INPUTS[case]
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, text)), "--out", str(out), *FAST]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert key in line and "case.toml" in line
    assert not out.exists()
    assert main(["validate", str(tmp_path / "case.toml")]) == 2
    assert key in one_error_line(capsys.readouterr().err)


def test_bad_command_line_exit_2(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["run", "no_such_scenario", "--out", str(out)]) == 2
    assert "maneuver1_cylindrical" in one_error_line(capsys.readouterr().err)  # lists shipped
    assert main(["run", str(MANEUVER1), "--method", "rk4"]) == 2
    assert "--method" in capsys.readouterr().err
    assert main(["run", str(MANEUVER1), "--dt", "-0.01"]) == 2
    assert "--dt" in capsys.readouterr().err
    assert main(["run", str(MANEUVER1), "--no-rerun", "--spawn"]) == 2
    assert "--spawn" in capsys.readouterr().err
    assert main(["run", str(MANEUVER1), *FAST, "--dt", "0.03", "--out", str(out)]) == 2
    assert "solver.dt" in one_error_line(capsys.readouterr().err)
    assert not out.exists()


INFEASIBLE = {
    "slack rope, closed form": "[trajectory]\nduration = 1.0\naccel_time = 0.5\n"
    '[solver]\nmethod = "flat"\n',
    "slack rope, backward Euler": "[trajectory]\nduration = 1.0\naccel_time = 0.5\n",
    "beyond the girder": "[trajectory]\ntarget = [12, 0, -2]\n",
}


@pytest.mark.parametrize("case", INFEASIBLE)
def test_infeasible_motion_exit_1_no_folder(tmp_path: Path, capsys, case: str) -> None:
    out = tmp_path / "runs" / "out"
    path = write(tmp_path, INFEASIBLE[case])
    assert main(["run", str(path), "--out", str(out), "--no-rerun", "--no-figures"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "t = " in line
    assert not out.exists() and not out.parent.exists()


def test_keyboard_interrupt_exit_130_quietly(tmp_path: Path, monkeypatch, capsys) -> None:
    def interrupted(scenario):
        raise KeyboardInterrupt

    monkeypatch.setattr(crane_sim.runner, "run", interrupted)
    out = tmp_path / "out"
    assert main(["run", str(MANEUVER1), *FAST, "--out", str(out)]) == 130
    assert capsys.readouterr().err == ""
    assert not out.exists()


@pytest.mark.parametrize("where", ["crane_sim.cli._early_writers", "crane_sim.cli.build_parser"])
def test_ctrl_c_before_the_command_starts_exits_130_quietly(
    tmp_path: Path, monkeypatch, capsys, where: str
) -> None:
    """Ctrl-C while the writers fork or the parser's imports load (the first second of a run)."""

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(where, interrupted)
    out = tmp_path / "out"
    assert main(["run", str(MANEUVER1), *FAST, "--out", str(out)]) == 130
    assert capsys.readouterr().err == ""
    assert not out.exists()


def test_an_interrupt_wrapped_by_a_library_exits_130_quietly(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    """numpy and casadi turn a KeyboardInterrupt raised inside their calls into SystemError (the
    plan command's Ctrl-C printed 40 lines of it and exited 1)."""

    def wrapped(scenario):
        try:
            os.kill(os.getpid(), signal.SIGINT)  # the handler raises KeyboardInterrupt here
            time.sleep(5)
        except KeyboardInterrupt as exc:
            raise SystemError(
                "<function DM.__array__> returned a result with an exception set"
            ) from exc

    monkeypatch.setattr(crane_sim.runner, "run", wrapped)
    out = tmp_path / "out"
    assert main(["run", str(MANEUVER1), *FAST, "--out", str(out)]) == 130
    assert capsys.readouterr().err == ""
    assert not out.exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


def test_the_command_line_starts_without_numpy() -> None:
    """Until main() installs its signal handlers a Ctrl-C is Python's traceback: keep that short."""
    code = "import sys, crane_sim.cli; print(sorted({'numpy', 'casadi'} & set(sys.modules)))"
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert child.stdout.strip() == "[]"


def test_a_bug_keeps_its_traceback(tmp_path: Path, monkeypatch) -> None:
    def broken(scenario):
        raise RuntimeError("a bug")

    monkeypatch.setattr(crane_sim.runner, "run", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["run", str(MANEUVER1), *FAST, "--out", str(tmp_path / "out")])
    assert not (tmp_path / "out").exists()


def test_a_missing_writer_fails_before_anything_is_written(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    for module in ("crane_sim.io.figure_writer", "crane_sim.io.plots"):  # their import fails
        monkeypatch.setitem(sys.modules, module, None)
    out = tmp_path / "out"
    assert main(["run", str(MANEUVER1), "--method", "flat", "--no-rerun", "--out", str(out)]) == 1
    assert "--no-figures" in one_error_line(capsys.readouterr().err)
    assert not out.exists()


def test_a_writer_that_fails_in_its_process_is_one_error_line(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    import crane_sim.io.figure_writer

    def broken(results, folder, **kwargs):
        raise ValueError("the PNG encoder is out of memory")

    monkeypatch.setattr(crane_sim.io.figure_writer, "write_figures", broken)  # the child's too
    out = tmp_path / "out"
    assert main(["run", str(MANEUVER1), "--method", "flat", "--no-rerun", "--out", str(out)]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line == (
        "error: the writer crane_sim.io.figure_writer.write_figures failed: "
        "ValueError: the PNG encoder is out of memory"
    )
    assert not out.exists()


def test_ctrl_c_with_every_writer_forked_leaves_no_process_and_no_folder(tmp_path: Path) -> None:
    """A terminal's Ctrl-C (SIGINT to the whole process group) while the run and its writers work
    (at Δt = 0.2 ms: about 5 s of work, as maneuver 1 at its own Δt may be done within 1.5 s)."""
    out = tmp_path / "out"
    run = subprocess.Popen(
        [sys.executable, "-m", "crane_sim", "run", str(MANEUVER1), "--dt", "0.0002", "--out",
         str(out), "-q"],
        start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    time.sleep(1.5)
    os.killpg(run.pid, signal.SIGINT)
    _, err = run.communicate(timeout=60)
    # 130, or (rarely, an interrupt landing as the interpreter unwinds) killed by SIGINT, which a
    # shell reports as 130 too
    assert run.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err
    assert not out.exists()
    deadline = time.monotonic() + 10.0  # a helper forked as the interrupt came sees its pipe close
    with pytest.raises(ProcessLookupError):  # then the group is empty: nothing runs on
        while time.monotonic() < deadline:
            os.killpg(run.pid, 0)
            time.sleep(0.05)


def test_spawn_opens_the_final_recording(tmp_path: Path, monkeypatch, capsys) -> None:
    import crane_sim.io.rerun_log

    opened: list[Path] = []

    def fake_open(path: Path) -> None:
        assert path.is_file()  # the folder is in place (not the staging folder) when it opens
        opened.append(path)

    monkeypatch.setattr(crane_sim.io.rerun_log, "open_viewer", fake_open)
    out = tmp_path / "out"
    args = ["run", str(MANEUVER1), "--method", "flat", "--no-figures", "--spawn", "--out", str(out)]
    assert main(args) == 0
    assert opened == [out / "recording.rrd"]


def test_a_sigterm_during_a_compiled_import_is_held_until_it_is_done() -> None:
    """SIGTERM is raised as an interrupt like Ctrl-C, so the imports of compiled extensions hold
    it too: raised inside their module initialisation it could crash the interpreter (a silent
    death by SIGINT, as 3 of 50 SIGTERMs to a `crane-sim run` ended, with nothing on stderr)."""
    from crane_sim.cli import _interrupt_after, _signals_as_interrupt

    reached_the_end = False
    with _signals_as_interrupt(), pytest.raises(KeyboardInterrupt), _interrupt_after():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)  # the handler has run by now
        reached_the_end = True
    assert reached_the_end
