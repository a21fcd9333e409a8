"""Output folders (issue 10, items 1, 7, 8): nothing lost, nothing half-written, nothing in the way.

A user's file anywhere in an earlier output is never deleted; the replacement is atomic (old aside,
new in, old out) and undone on failure; a writer killed by SIGKILL or SIGTERM at any point leaves
nothing a later run trips over; a bad --out is refused before the solve; two writers of one folder
never race.
"""

from __future__ import annotations

import os
import select
import shutil
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from conftest import one_error_line

import crane_sim.runner
from crane_sim.cli import main
from crane_sim.io import folders
from crane_sim.io.folders import (
    MANIFEST,
    OutputFolderError,
    check_output_folder,
    claim_folder,
    staged_folder,
)
from crane_sim.io.results import ROTARY_COORDINATES, ROTARY_INPUTS, TRAJECTORY_COLUMNS, Results
from crane_sim.studies.sweep import check_sweep_folder

FAST = ["run", "maneuver2_line", "--method", "flat", "--no-rerun", "--no-figures", "-q"]
CHILD_TIMEOUT_S = 60


def run_into(out: Path, *extra: str) -> int:
    return main([*FAST, "--out", str(out), *extra])


def hidden_siblings(folder: Path) -> list[str]:
    """What a writer of ``folder`` leaves beside it: staging (new) and replaced (old) folders."""
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


@pytest.fixture
def earlier(tmp_path: Path, capsys) -> Path:
    """An earlier run folder r1 (closed form, CSV and summary only)."""
    folder = tmp_path / "r1"
    assert run_into(folder) == 0
    capsys.readouterr()
    return folder


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


# --------------------------------------------------------------------------------------------------
# a user's files are never deleted (item 1)
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mine", ["notes.txt", "figures/notes.tex", "figures/deep/er/fig.png"])
def test_a_users_file_anywhere_in_a_run_folder_is_refused(earlier: Path, capsys, mine: str) -> None:
    (earlier / mine).parent.mkdir(parents=True, exist_ok=True)
    (earlier / mine).write_text("mine")
    before = snapshot(earlier)
    assert run_into(earlier) == 2
    line = one_error_line(capsys.readouterr().err)
    assert f"holds what crane-sim did not write there ({mine.split('/')[0]}" in line
    assert snapshot(earlier) == before and hidden_siblings(earlier) == []


def test_a_link_planted_in_a_run_folder_is_refused(earlier: Path, tmp_path: Path) -> None:
    (tmp_path / "elsewhere").mkdir()
    (earlier / "data").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(OutputFolderError, match=r"did not write there \(data\)"):
        check_output_folder(earlier, "run")


def test_a_users_file_in_a_sweep_folder_is_refused(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    with staged_folder(sweep, "sweep") as staging:  # a sweep folder with a kept case
        (staging / "sweep.json").write_text("{}")
        (staging / "cases" / "control.beta=10").mkdir(parents=True)
        (staging / "cases" / "control.beta=10" / "trajectory.csv").write_text("t\n0\n")
    check_sweep_folder(sweep)  # as written: replaceable
    (sweep / "cases" / "notes.txt").write_text("mine")
    with pytest.raises(OutputFolderError, match=r"did not write there \(cases/notes\.txt\)"):
        check_sweep_folder(sweep)
    with pytest.raises(OutputFolderError, match="is a crane-sim sweep folder, not a run folder"):
        check_output_folder(sweep, "run")
    assert (sweep / "cases" / "notes.txt").read_text() == "mine"


def test_a_folder_without_a_manifest_is_refused(tmp_path: Path) -> None:
    legacy = tmp_path / "old_run"
    legacy.mkdir()
    (legacy / "summary.json").write_text("{}")
    with pytest.raises(
        OutputFolderError, match=rf"not a crane-sim run folder .*no readable {MANIFEST}"
    ):
        check_output_folder(legacy, "run")
    (legacy / MANIFEST).write_text("not json")
    with pytest.raises(OutputFolderError, match="no readable"):
        check_output_folder(legacy, "run")


def test_a_file_added_while_the_run_writes_is_not_deleted(earlier: Path) -> None:
    crane = {
        "coordinates": dict.fromkeys(ROTARY_COORDINATES),
        "inputs": dict.fromkeys(ROTARY_INPUTS),
    }
    columns = {c: [0.0, 1.0] for c in TRAJECTORY_COLUMNS}
    results = Results(columns=columns, summary={"crane": crane})

    def meanwhile(_results: Results, _staging: Path) -> None:
        (earlier / "notes.txt").write_text("written during the run")

    with pytest.raises(OutputFolderError, match=r"did not write there \(notes\.txt\)"):
        results.write(earlier, writers=[meanwhile])
    assert (earlier / "notes.txt").read_text() == "written during the run"
    assert hidden_siblings(earlier) == []


# --------------------------------------------------------------------------------------------------
# atomic replacement (item 1)
# --------------------------------------------------------------------------------------------------


def test_a_failed_swap_puts_the_earlier_folder_back(earlier: Path, capsys, monkeypatch) -> None:
    before = snapshot(earlier)
    real = os.rename

    def rename(source, target) -> None:
        if folders.NEW in str(source):  # the new folder cannot be moved in
            raise OSError(28, "No space left on device")
        real(source, target)

    monkeypatch.setattr(folders.os, "rename", rename)
    assert run_into(earlier) == 1
    line = one_error_line(capsys.readouterr().err)
    assert f"writing {earlier} failed: No space left on device; nothing was replaced" in line
    assert snapshot(earlier) == before and hidden_siblings(earlier) == []


def test_an_earlier_folder_that_cannot_be_deleted_warns_after_the_swap(
    earlier: Path, monkeypatch
) -> None:
    real = shutil.rmtree

    def rmtree(path, *args, **kwargs) -> None:
        if folders.OLD in str(path) and not kwargs.get("ignore_errors"):
            raise OSError(1, "Operation not permitted")
        real(path, *args, **kwargs)

    monkeypatch.setattr(folders.shutil, "rmtree", rmtree)
    with pytest.warns(UserWarning, match="could not be deleted from .*Operation not permitted"):
        assert run_into(earlier, "--dt", "0.02") == 0
    assert '"dt": 0.02' in (earlier / "summary.json").read_text()  # the new run is in place
    assert [name.split(".")[2] for name in hidden_siblings(earlier)] == [folders.OLD]
    monkeypatch.undo()
    with claim_folder(earlier):  # the next writer finishes the deletion
        assert hidden_siblings(earlier) == []


# --------------------------------------------------------------------------------------------------
# killed writers (item 1): SIGKILL and SIGTERM at each stage of the write
# --------------------------------------------------------------------------------------------------

PAUSE = "print('paused', flush=True); import time; time.sleep(600)"
STAGES = {
    # writing the staging folder: the CSV is there, the summary not yet
    "writing": "import crane_sim.io.results as r\n"
    f"r.Results.write_summary = lambda self, path: exec({PAUSE!r})",
    # the earlier folder renamed aside, the new one not yet in
    "swapping": "import os\nreal = os.rename\n"
    "def rename(a, b):\n"
    "    real(a, b)\n"
    f"    if 'crane-sim-old' in str(b): exec({PAUSE!r})\n"
    "os.rename = rename",
    # the new folder in place, the earlier one half deleted
    "deleting": "import shutil, pathlib\nreal = shutil.rmtree\n"
    "def rmtree(path, *a, **k):\n"
    "    if 'crane-sim-old' in str(path):\n"
    "        next(pathlib.Path(path).glob('*.csv')).unlink()\n"
    f"        exec({PAUSE!r})\n"
    "    return real(path, *a, **k)\n"
    "shutil.rmtree = rmtree",
}


def paused_child(stage: str, out: Path) -> subprocess.Popen[str]:
    """`crane-sim run --dt 0.02 --out OUT` in a child process, paused at ``stage`` of the write."""
    code = (
        f"{STAGES[stage]}\nimport sys\nfrom crane_sim.cli import main\nsys.exit(main(sys.argv[1:]))"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code, *FAST, "--dt", "0.02", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None
    ready, _, _ = select.select([child.stdout], [], [], CHILD_TIMEOUT_S)
    line = child.stdout.readline() if ready else "(no pause within the timeout)"
    if line.strip() != "paused":
        child.kill()
        pytest.fail(f"the child did not pause: {line!r} {child.communicate()}")
    return child


@pytest.mark.parametrize("stage", STAGES)
def test_a_run_killed_while_writing_loses_nothing_and_leaves_nothing_in_the_way(
    earlier: Path, capsys, stage: str
) -> None:
    before = snapshot(earlier)
    child = paused_child(stage, earlier)
    child.send_signal(signal.SIGKILL)
    child.communicate(timeout=CHILD_TIMEOUT_S)
    assert child.returncode == -signal.SIGKILL
    assert hidden_siblings(earlier) != []  # what the killed writer left ...
    with claim_folder(earlier):  # ... is tidied up by the next claim
        assert hidden_siblings(earlier) == []
        if stage == "deleting":  # the new run had arrived
            assert '"dt": 0.02' in (earlier / "summary.json").read_text()
        else:  # the earlier run, complete, byte for byte
            assert snapshot(earlier) == before
    assert run_into(earlier) == 0  # and the next run works
    assert (earlier / "trajectory.csv").read_bytes() == before["trajectory.csv"]
    assert hidden_siblings(earlier) == []


def test_sigterm_while_writing_cleans_up_and_exits_130(earlier: Path) -> None:
    before = snapshot(earlier)
    child = paused_child("writing", earlier)
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=CHILD_TIMEOUT_S)
    assert child.returncode == 130 and "Traceback" not in err
    assert snapshot(earlier) == before and hidden_siblings(earlier) == []


# --------------------------------------------------------------------------------------------------
# --out checked before the solve (item 7)
# --------------------------------------------------------------------------------------------------


@pytest.fixture
def no_solve(monkeypatch) -> None:
    def solve(scenario):
        raise AssertionError("the output folder must be refused before solving")

    monkeypatch.setattr(crane_sim.runner, "run", solve)


def refused_before_solving(out: Path | str, capsys) -> str:
    assert main([*FAST, "--out", str(out)]) == 2
    return one_error_line(capsys.readouterr().err)


def test_a_bad_out_is_refused_before_solving(tmp_path: Path, capsys, no_solve, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "loop").symlink_to("loop")
    (tmp_path / "a_file").write_text("")
    cases = {
        "/proc/x": "cannot create folders in /proc",
        "loop": "output folder loop is a symbolic link (to loop)",
        "loop/x": "Too many levels of symbolic links",
        "a" * 300: "longer than the file system allows (255 bytes)",
        "b" * 300 + "/x": "longer than the file system allows (255 bytes)",
        "a_file": "a file of that name exists",
        "a_file/x": "is a file, not a folder",
        ".": "refusing to replace the current folder",
    }
    for out, reason in cases.items():
        line = refused_before_solving(out, capsys)
        assert reason in line and len(line) < 400, (out, line)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "loop"]


def test_a_link_to_a_run_folder_is_refused(earlier: Path, capsys, no_solve) -> None:
    link = earlier.with_name("link")
    link.symlink_to(earlier)
    line = refused_before_solving(link, capsys)
    assert f"is a symbolic link (to {earlier})" in line and "give the folder itself" in line


def chattr(flag: str, *paths: Path) -> None:
    result = subprocess.run(["chattr", flag, *map(str, paths)], capture_output=True, text=True)
    if result.returncode != 0:
        pytest.skip(f"chattr {flag} needs CAP_LINUX_IMMUTABLE here: {result.stderr.strip()}")


def fake_run(folder: Path) -> None:
    """A run folder with figures, written the way a run writes (fast: no solve, no plotting)."""
    with staged_folder(folder, "run") as staging:
        for name in ("trajectory.csv", "summary.json", "figures/fig3.png", "figures/fig4.png"):
            (staging / name).parent.mkdir(exist_ok=True)
            (staging / name).write_text(name)


@pytest.mark.parametrize("where", ["r1", "r1/figures", "r1/figures/fig4.png"])
def test_an_immutable_folder_or_file_is_refused_before_solving(
    tmp_path: Path, capsys, no_solve, where: str
) -> None:
    folder = tmp_path / "parent" / "r1"
    fake_run(folder)
    locked = tmp_path / "parent" / where
    chattr("+i", locked)
    try:
        line = refused_before_solving(folder, capsys)
    finally:
        chattr("-i", locked)
    assert f"{locked} is immutable or append-only (chattr)" in line
    assert sorted(p.name for p in (tmp_path / "parent").iterdir()) == ["r1"]
    check_output_folder(folder, "run")  # replaceable again


def test_an_unwritable_parent_is_refused_before_solving(tmp_path: Path, capsys, no_solve) -> None:
    parent = tmp_path / "read_only"
    parent.mkdir()
    if os.geteuid() == 0:  # root writes through permissions: make it immutable instead
        chattr("+i", parent)
    else:
        parent.chmod(0o555)
    try:
        line = refused_before_solving(parent / "r1", capsys)
    finally:
        if os.geteuid() == 0:
            chattr("-i", parent)
        parent.chmod(0o755)
    assert f"cannot create folders in {parent}: " in line
    assert list(parent.iterdir()) == []


# --------------------------------------------------------------------------------------------------
# concurrent writers (item 8)
# --------------------------------------------------------------------------------------------------


def test_a_folder_being_written_is_refused_with_the_writers_pid(tmp_path: Path) -> None:
    out = tmp_path / "busy"
    with claim_folder(out):
        child = subprocess.run(
            [sys.executable, "-m", "crane_sim", *FAST, "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=CHILD_TIMEOUT_S,
        )
    assert child.returncode == 2
    line = one_error_line(child.stderr)
    assert f"is being written by another crane-sim process (pid {os.getpid()})" in line
    assert not out.exists() and hidden_siblings(out) == []


def test_concurrent_runs_into_one_folder_never_race(tmp_path: Path) -> None:
    out = tmp_path / "shared"
    command = [sys.executable, "-m", "crane_sim", *FAST, "--out", str(out)]
    children = [subprocess.Popen(command, stderr=subprocess.PIPE, text=True) for _ in range(3)]
    codes = []
    for child in children:
        _, err = child.communicate(timeout=CHILD_TIMEOUT_S)
        codes.append(child.returncode)
        if child.returncode != 0:
            assert child.returncode == 2 and "is being written by another" in one_error_line(err)
    assert 0 in codes
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "summary.json", "trajectory.csv"]
    assert hidden_siblings(out) == []


def test_claims_are_reentrant_in_one_thread(tmp_path: Path) -> None:
    out = tmp_path / "r"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with claim_folder(out), claim_folder(out), staged_folder(out, "run") as staging:
            (staging / "summary.json").write_text("{}")
    assert (out / "summary.json").read_text() == "{}"
    with claim_folder(out):  # released: it can be claimed again
        pass
