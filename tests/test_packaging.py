"""The installed package: a wheel built from the repository runs the shipped scenarios from any folder.

The wheel is built offline (``--no-build-isolation``: the dev extra brings setuptools) and installed
with ``--no-deps`` into a temporary venv that sees this environment's site-packages, so the test
needs no network; the commands run with the venv's python, from an empty folder, without
PYTHONPATH, so nothing of the checkout can leak in.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SOURCES = ("pyproject.toml", "README.md", "crane_sim", "models", "scenarios")


def run(command: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, f"{command}\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path, dict[str, str]]:
    """(wheel, venv bin folder, environment without PYTHONPATH) of a fresh non-editable install."""
    root = tmp_path_factory.mktemp("packaging")
    source = root / "source"  # a copy, so the build leaves nothing in the checkout
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for name in SOURCES:
        item = REPO / name
        if item.is_dir():
            shutil.copytree(item, source / name, ignore=ignore)
        else:
            source.mkdir(exist_ok=True)
            shutil.copy2(item, source / name)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["CRANE_SIM_CACHE"] = str(root / "cache")
    dist = root / "dist"
    pip = [sys.executable, "-m", "pip"]
    run(
        [*pip, "wheel", str(source), "--no-deps", "--no-build-isolation", "-w", str(dist)],
        root,
        env,
    )
    (wheel,) = dist.glob("crane_sim-*.whl")
    venv = root / "venv"
    run(
        [sys.executable, "-m", "venv", "--without-pip", "--system-site-packages", str(venv)],
        root,
        env,
    )
    python = venv / "bin" / "python"
    run(
        [*pip, "--python", str(python), "install", "--no-deps", "--no-index", str(wheel)], root, env
    )
    return wheel, venv / "bin", env


def test_the_wheel_holds_every_module_and_the_shipped_data(installed) -> None:
    wheel, _, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {p.relative_to(REPO).as_posix() for p in (REPO / "crane_sim").rglob("*.py")}
    assert modules <= names, sorted(modules - names)
    for folder in ("models", "scenarios"):
        for path in (REPO / folder).rglob("*"):
            if path.is_file():
                assert f"crane_sim/_data/{path.relative_to(REPO).as_posix()}" in names
    drivers = {p.relative_to(REPO).as_posix() for p in (REPO / "crane_sim").rglob("csrc/*")}
    assert drivers and drivers <= names, sorted(drivers - names)  # the C the kernels compile


def test_the_installed_package_runs_shipped_scenarios_from_any_folder(installed, tmp_path) -> None:
    _, bin_dir, env = installed
    where = run(
        [str(bin_dir / "python"), "-c", "import crane_sim; print(crane_sim.__file__)"],
        tmp_path,
        env,
    )
    assert Path(where.stdout.strip()).is_relative_to(bin_dir.parent), where.stdout
    listing = run([str(bin_dir / "crane-sim"), "list"], tmp_path, env).stdout
    for name in ("maneuver1_cylindrical", "maneuver2_line", "perturbed_offset_damping"):
        assert name in listing
    out = tmp_path / "m1"
    run(
        [
            str(bin_dir / "crane-sim"),
            "run",
            "maneuver1_cylindrical",
            "--dt",
            "0.05",
            "--out",
            str(out),
        ],
        tmp_path,
        env,
    )
    assert {p.name for p in out.iterdir()} == {
        ".crane-sim.json",  # the manifest of what the run wrote (crane_sim.io.folders)
        "trajectory.csv",
        "summary.json",
        "figures",
        "recording.rrd",
    }
    # a closed loop: the compiled loop's C source travels in the wheel too
    run(
        [str(bin_dir / "crane-sim"), "run", "perturbed_offset_damping", "--dt", "0.05",
         "--out", str(tmp_path / "loop"), "--no-figures", "--no-rerun", "-q"],
        tmp_path,
        env,
    )  # fmt: skip
    assert (tmp_path / "loop" / "trajectory.csv").is_file()
    # a minimal scenario of the user's own, without crane.urdf: the shipped crane
    (tmp_path / "mine.toml").write_text('[solver]\nmethod = "flat"\ndt = 0.1\n', encoding="utf-8")
    run(
        [str(bin_dir / "crane-sim"), "run", "mine.toml", "--no-figures", "--no-rerun", "-q"],
        tmp_path,
        env,
    )
    assert (tmp_path / "runs" / "mine" / "trajectory.csv").is_file()
