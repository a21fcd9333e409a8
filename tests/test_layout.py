"""The package's folders are the pipeline: a lower wing never imports a higher one.

model ← inverse ← plan ← control ← io ← runner ← studies ← cli, with lazy, errors, checks and cache below them all.
Every import is counted, also those inside functions (a lazy import is still a dependency).
"""

from __future__ import annotations

import ast
import pickle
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
        elif _is_exports(node):  # a package's names imported on first use (crane_sim.lazy)
            found += [(value.lineno, value.value) for value in node.value.values]
    return found


def _is_exports(node: ast.AST) -> bool:
    """``_EXPORTS = {"name": "crane_sim.module", ...}``, the table of :func:`lazy_exports`."""
    return (
        isinstance(node, ast.Assign)
        and [getattr(target, "id", None) for target in node.targets] == ["_EXPORTS"]
        and isinstance(node.value, ast.Dict)
        and all(isinstance(v, ast.Constant) and isinstance(v.value, str) for v in node.value.values)
    )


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
        ("model", '_EXPORTS = {"run": "crane_sim.runner"}\n', "model imports runner"),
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
        ("crane_sim.io.figure_writer", "matplotlib"),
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


def test_a_writer_unpickles_closed_loop_results_without_the_crane_model(tmp_path: Path) -> None:
    """What the command line sends its writers (Results.arrays_only) of a closed loop, whose
    results hold the feedforward solution (with its crane), unpickles without Pinocchio."""
    from crane_sim.io.scenario import load_scenario
    from crane_sim.runner import run

    scenario = load_scenario(PACKAGE.parent / "scenarios" / "wind_gust.toml")
    results = run(scenario.with_overrides(dt=0.05))
    assert "feedforward" in results.extra  # what would pull the crane model in
    (tmp_path / "results.pickle").write_bytes(pickle.dumps(results.arrays_only()))
    probe = (
        "import pickle, sys; import crane_sim.io.figure_writer, crane_sim.io.rerun_log; "
        f"r = pickle.loads(open({str(tmp_path / 'results.pickle')!r}, 'rb').read()); "
        "print(sorted(r.extra), 'pinocchio' in sys.modules, 'crane_sim.model.crane' in sys.modules)"
    )
    found = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout.split()
    assert found == ["['reactions',", "'reference',", "'suspension',", "'swing']", "False", "False"]


LAZY_PACKAGES = (
    "crane_sim",
    "crane_sim.model",
    "crane_sim.plan",
    "crane_sim.control",
    "crane_sim.io",
    "crane_sim.studies",
)


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_a_lazy_package_names_each_export_once_in_all_three_lists(package: str) -> None:
    """__all__, the table of lazy exports and the imports for type checkers list the same names,
    each from the module the table names (the three are kept by hand)."""
    path = PACKAGE.parent / Path(*package.split(".")) / "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    exports = next(node for node in tree.body if _is_exports(node))
    table = {
        k.value: v.value for k, v in zip(exports.value.keys, exports.value.values, strict=True)
    }
    names = next(
        n for n in tree.body
        if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", None) == "__all__"
    )  # fmt: skip
    checked = next(n for n in tree.body if isinstance(n, ast.If))  # if TYPE_CHECKING:
    typed = {alias.name: node.module for node in checked.body for alias in node.names}
    assert sorted(ast.literal_eval(names.value)) == sorted(table)
    assert typed == table
