"""The package's folders are the pipeline: a lower wing never imports a higher one.

model ← inverse ← plan ← control ← io ← runner ← studies ← cli, with lazy, errors, checks and cache below them all.
Every import is counted, also those inside functions (a lazy import is still a dependency).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "crane_sim"

STAGES = (
    "lazy",
    "errors",
    "checks",
    "cache",
    "model",
    "inverse",
    "plan",
    "control",
    "io",
    "runner",
    "studies",
    "cli",
)
"""Bottom to top; lazy (packages' names on first use), errors, checks and cache (where compiled
kernels and checked URDFs are kept) share the bottom rank."""
RANK = {name: max(0, i - 3) for i, name in enumerate(STAGES)}
RANK["crane_sim"] = RANK["runner"]  # the package's __init__ imports everything up to the runner


def stage_of(module: str) -> str | None:
    """The stage of a dotted module name inside crane_sim (``crane_sim.inverse.servo`` -> inverse)."""
    parts = module.split(".")
    if parts[0] != "crane_sim":
        return None
    return parts[1] if len(parts) > 1 else "crane_sim"  # the package itself pulls in everything


def imported_modules(source: str, module: str) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``, relative imports resolved."""
    found = []
    package = module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            if name == "crane_sim":  # from crane_sim import plots: the names are modules
                found += [(node.lineno, f"{name}.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, name))
    return found


def violations(root: Path) -> list[str]:
    """Imports against the order, as 'file:line: stage imports stage (module)'."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        relative = path.relative_to(root.parent).with_suffix("")
        module = ".".join(relative.parts).removesuffix(".__init__")
        own = stage_of(module)
        if own in (None, "crane_sim", "__main__"):
            continue  # the package's __init__ and __main__ assemble the public API
        for line, name in imported_modules(path.read_text(encoding="utf-8"), module):
            other = stage_of(name)
            if other is None or other == own or other not in RANK:
                continue
            if RANK[other] > RANK[own]:
                bad.append(
                    f"{path.relative_to(root.parent)}:{line}: {own} imports {other} ({name})"
                )
    return bad


def test_every_module_belongs_to_a_stage() -> None:
    top = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()}
    top -= {"__init__", "__main__", "__pycache__"}
    assert top <= set(STAGES), f"modules outside the stages: {sorted(top - set(STAGES))}"


def test_no_wing_imports_a_higher_one() -> None:
    assert violations(PACKAGE) == []


@pytest.mark.parametrize(
    ("wing", "source", "expected"),
    [
        ("model", "from crane_sim.inverse.servo import ServoSolver\n", "model imports inverse"),
        ("control", "def f():\n    from crane_sim.io import results\n", "control imports io"),
        ("inverse", "from ..runner import run\n", "inverse imports runner"),
        ("plan", "import crane_sim\n", "plan imports crane_sim"),
    ],
)
def test_the_check_catches_an_import_against_the_order(tmp_path, wing, source, expected) -> None:
    package = tmp_path / "crane_sim"
    (package / wing).mkdir(parents=True)
    (package / wing / "bad.py").write_text(source, encoding="utf-8")
    (package / wing / "good.py").write_text("from crane_sim.errors import ScenarioError\n")
    found = violations(package)
    assert len(found) == 1 and expected in found[0], found


@pytest.mark.parametrize(
    ("module", "needs"),
    [
        ("crane_sim.io.plots", "matplotlib"),
        ("crane_sim.io.rerun_log", "rerun"),
        ("crane_sim.io.wind_series", "numpy"),
        ("crane_sim.plan.paths", "numpy"),
    ],
)
def test_a_writer_imports_neither_the_crane_model_nor_casadi(module: str, needs: str) -> None:
    """A forked figure or recording writer imports its library and numpy, not Pinocchio or casadi:
    the command line forks them first, and their imports would repeat the solver's (~0.4 s of CPU)."""
    heavy = ("pinocchio", "casadi", "crane_sim.model.crane", "crane_sim.io.scenario", "yourdfpy")
    probe = f"import sys, {module}; print(' '.join(m for m in {heavy!r} + ({needs!r},) if m in sys.modules))"
    found = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout.split()
    assert found == [needs], f"{module} imports {found}"
