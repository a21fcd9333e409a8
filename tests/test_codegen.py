"""The compile cache survives damage: a bad library is never loaded, it is rebuilt, or Python takes over.

Each case runs in a child process (as a real run would): loading a damaged shared object can kill
the process that loads it, so the test process never loads one. The library is the stepper of a
one-coordinate toy residual (fast to build); one test damages the crane's own kernels.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crane_sim.cache import installed_identity

CHILD = """
import warnings
import numpy as np
import casadi as ca
from crane_sim.inverse.stepper import make_stepper

z, p = ca.SX.sym("z", 3), ca.SX.sym("p", 12)
r = ca.vertcat(z[0] - 2.0, z[1] + 3.0 * z[0], z[2] - z[0] * z[1])
fn = ca.Function("servo_residual", [z, p], [r, ca.densify(ca.jacobian(r, z))])
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    stepper = make_stepper(fn, 1, 3, 9)
zz = np.zeros((2, 3))
hist = np.zeros((1, 1))
out = stepper.run((1.0, -1.0), 0.01, np.zeros((1, 9)), np.ones(3), 1e-12, 10, None, zz, hist, hist.copy())
print(stepper.backend, out.failed_step, *zz[1])
for w in caught:
    print("WARNING", w.message)
"""
EXPECTED = [2.0, -6.0, -12.0]


def child(cache: Path, **env: str) -> tuple[str, list[float], list[str]]:
    """Run the toy stepper in a child process: (backend, z after one step, warnings)."""
    environ = {**os.environ, "CRANE_SIM_CACHE": str(cache), **env}
    proc = subprocess.run(
        [sys.executable, "-c", CHILD], capture_output=True, text=True, env=environ, check=False
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    backend, failed, *values = lines[0].split()
    assert failed == "-1"
    return backend, [float(v) for v in values], [w for w in lines[1:] if w.startswith("WARNING")]


@pytest.fixture(scope="module")
def built_cache(tmp_path_factory) -> Path:
    """A cache holding the toy library, built by a child process."""
    cache = tmp_path_factory.mktemp("cache")
    backend, z, warnings = child(cache)
    assert backend == "native" and warnings == []
    np.testing.assert_allclose(z, EXPECTED)
    return cache


def _library(cache: Path) -> Path:
    (library,) = cache.glob("servo_stepper_*.so")
    return library


def _truncate(path: Path) -> None:
    with path.open("r+b") as handle:
        handle.truncate(path.stat().st_size // 2)


def _empty(path: Path) -> None:
    path.write_bytes(b"")


def _random(path: Path) -> None:
    path.write_bytes(np.random.default_rng(0).bytes(path.stat().st_size))


def _no_checksum(path: Path) -> None:
    Path(f"{path}.sha256").unlink()


@pytest.mark.parametrize("damage", [_truncate, _empty, _random, _no_checksum])
def test_a_damaged_library_is_rebuilt_not_loaded(built_cache, tmp_path, damage) -> None:
    cache = tmp_path / "cache"
    shutil.copytree(built_cache, cache)
    library = _library(cache)
    damage(library)
    backend, z, warnings = child(cache)
    assert backend == "native" and warnings == []
    np.testing.assert_allclose(z, EXPECTED)
    # rebuilt in place, with a checksum that matches again: the next child just loads it
    assert Path(f"{library}.sha256").read_text().split()[1] == str(library.stat().st_size)
    assert child(cache) == (backend, z, [])


@pytest.mark.parametrize("compiler", ["/bin/false", "/bin/true"])
def test_a_broken_compiler_falls_back_to_python_with_one_warning(tmp_path, compiler) -> None:
    backend, z, warnings = child(tmp_path / "cache", CC=compiler)
    assert backend == "casadi-vm"
    np.testing.assert_allclose(z, EXPECTED)
    assert len(warnings) == 1 and "casadi's virtual machine" in warnings[0]
    assert not list((tmp_path / "cache").glob("*.so"))  # nothing broken reaches the cache


@pytest.mark.parametrize("where", ["file", "below a file"])
def test_an_unusable_cache_builds_in_a_temporary_folder(tmp_path, where) -> None:
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file, not a folder")
    cache = blocker if where == "file" else blocker / "cache"
    backend, z, warnings = child(cache)
    assert backend == "native"
    np.testing.assert_allclose(z, EXPECTED)
    assert len(warnings) == 1 and "not a writable folder" in warnings[0]
    assert blocker.read_text() == "a file, not a folder"


@pytest.fixture
def read_only_folder(tmp_path: Path):
    """An empty folder nobody can write in: immutable for root (chattr +i), mode 555 otherwise."""
    folder = tmp_path / "read_only_cache"
    folder.mkdir()
    immutable = os.geteuid() == 0
    if immutable:
        done = subprocess.run(["chattr", "+i", str(folder)], capture_output=True, check=False)
        if done.returncode != 0:
            pytest.skip("running as root without chattr: no folder can be made read-only")
    else:
        folder.chmod(0o555)
    yield folder
    if immutable:
        subprocess.run(["chattr", "-i", str(folder)], check=True)
    else:
        folder.chmod(0o755)


def test_a_read_only_empty_cache_builds_in_a_temporary_folder(read_only_folder) -> None:
    backend, z, warnings = child(read_only_folder)
    assert backend == "native"
    np.testing.assert_allclose(z, EXPECTED)
    assert len(warnings) == 1 and "not a writable folder" in warnings[0]
    assert list(read_only_folder.iterdir()) == []


def test_a_truncated_crane_library_with_no_compiler_runs_on_python(tmp_path) -> None:
    """The crane's kernels damaged and no way to rebuild them: the run still works (one warning)."""
    cache = Path(os.environ.get("CRANE_SIM_CACHE", tmp_path / "unused"))
    seeded = tmp_path / "cache"
    seeded.mkdir()
    for library in cache.glob("model_kernels_*.so"):
        shutil.copy(library, seeded)
        shutil.copy(f"{library}.sha256", seeded)
    if not list(seeded.glob("*.so")):  # a clean clone: build the kernels once
        env = {**os.environ, "CRANE_SIM_CACHE": str(seeded)}
        code = "import crane_sim; crane_sim.run(crane_sim.load_scenario('maneuver2_line'))"
        subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True)
    for library in seeded.glob("*.so"):
        _truncate(library)
    env = {**os.environ, "CRANE_SIM_CACHE": str(seeded), "CC": "/bin/false"}
    cmd = [sys.executable, "-m", "crane_sim", "run", "maneuver2_line", "--dt", "0.1",
           "--no-figures", "--no-rerun", "-q", "--out", str(tmp_path / "run")]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    assert proc.returncode == 0, proc.stderr
    [line] = proc.stderr.splitlines()  # one line: not Python's second with the source that warned
    assert line.startswith("warning: C compilation failed") and "casadi's virtual machine" in line
    assert (tmp_path / "run" / "trajectory.csv").is_file()


def test_max_iter_beyond_a_c_int_is_refused(tmp_path) -> None:
    """Issue 10: max_iter = 2³¹ used to be truncated to a C int; it is bounded instead."""
    from crane_sim.errors import ScenarioError
    from crane_sim.inverse.servo import ServoOptions
    from crane_sim.io.scenario import load_scenario

    scenario = tmp_path / "big.toml"
    scenario.write_text(f"[solver]\nmax_iter = {2**31}\n")
    with pytest.raises(
        ScenarioError, match=rf"solver\.max_iter must be >= 1 and <= 1000 iterations, got {2**31}"
    ):
        load_scenario(scenario)
    with pytest.raises(ValueError, match=r"max_iter must be within \[1, 1000\]"):
        ServoOptions(max_iter=2**31)


def test_parallel_builders_compile_a_library_once(tmp_path: Path) -> None:
    """Two processes on an empty cache (the workers of a sweep): one compiles, the other waits and
    loads its library; both run natively and the cached library is intact."""
    log = tmp_path / "compiles.log"
    slow_cc = tmp_path / "slow-cc"
    slow_cc.write_text(f'#!/bin/sh\necho "$@" >> {log}\nsleep 1\nexec {shutil.which("gcc")} "$@"\n')
    slow_cc.chmod(0o755)
    cache = tmp_path / "cache"
    environ = {**os.environ, "CRANE_SIM_CACHE": str(cache), "CC": str(slow_cc)}
    children = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True, env=environ
        )
        for _ in range(2)
    ]
    outputs = [c.communicate(timeout=120)[0] for c in children]
    assert [c.returncode for c in children] == [0, 0]
    assert [out.split()[0] for out in outputs] == ["native", "native"]
    links = [line for line in log.read_text().splitlines() if "-shared" in line]
    assert len(links) == 1  # one build (its sources compiled, then one link), not two
    library = _library(cache)
    assert Path(f"{library}.sha256").read_text().split()[1] == str(library.stat().st_size)


def test_an_installed_package_is_identified_without_importing_it(tmp_path, monkeypatch) -> None:
    """installed_identity (the cache keys' part for casadi and yourdfpy): found, not imported;
    changed when the package is written anew (an upgrade), "absent" when it is not installed."""
    init = tmp_path / "probe_package" / "__init__.py"
    init.parent.mkdir()
    init.write_text("VERSION = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = installed_identity("probe_package")
    assert "probe_package" not in sys.modules
    init.write_text("VERSION = 12\n")
    assert installed_identity("probe_package") not in (first, "absent")
    assert installed_identity("no_such_package_anywhere") == "absent"


def test_a_package_that_is_no_file_is_identified_without_an_error(tmp_path, monkeypatch) -> None:
    """A namespace package (no __init__) and one imported from a zip: named by where they come
    from, not "absent" and no OSError."""
    import zipfile

    (tmp_path / "probe_namespace").mkdir()
    with zipfile.ZipFile(tmp_path / "probe.zip", "w") as archive:
        archive.writestr("probe_zipped/__init__.py", "VERSION = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(tmp_path / "probe.zip"))
    namespace = installed_identity("probe_namespace")
    assert "absent" not in namespace and str(tmp_path / "probe_namespace") in namespace
    assert "probe.zip" in installed_identity("probe_zipped")
