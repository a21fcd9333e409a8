"""crane-sim compare: several runs overlaid in the layout of Figs. 4 and 5; its one-line errors."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import one_error_line

from crane_sim.cli import main
from crane_sim.io.folders import MANIFEST
from crane_sim.io.run_folder import read_run

FAST = ["--method", "flat", "--no-rerun", "--no-figures", "--quiet"]


@pytest.fixture(scope="module")
def maneuver2_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder of maneuver 2 (closed form), as `crane-sim run` writes it."""
    folder = tmp_path_factory.mktemp("runs") / "m2"
    assert main(["run", "maneuver2_line", *FAST, "--out", str(folder)]) == 0
    return folder


def test_a_run_folder_reads_back_as_written(maneuver2_folder: Path) -> None:
    results = read_run(maneuver2_folder)
    assert results.summary["scenario"]["name"] == "maneuver2_line"
    assert results.coordinate_names == ("phi", "s", "l", "theta1", "theta2")
    assert results.input_names == ("M_b", "F", "M_w")
    assert results.t.size == 2001 and results.t[-1] == 20.0
    assert results["l"][[0, -1]] == pytest.approx([5.0, 2.0], abs=1e-12)  # full precision
    assert np.degrees(results["phi"][-1]) == pytest.approx(135.0, abs=1e-9)


def test_compare_overlays_a_scenario_and_a_run_folder(
    maneuver2_folder: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "m1_m2"
    code = main(["compare", "maneuver1_cylindrical", str(maneuver2_folder), "--out", str(out)])
    assert code == 0
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert figures == ["compare_motion.png", "compare_paths.png"]
    for name in figures:
        assert (out / "figures" / name).read_bytes()[:4] == b"\x89PNG"
        assert (out / "figures" / name).stat().st_size > 50_000  # drawn, not blank
    assert json.loads((out / MANIFEST).read_text())["kind"] == "compare"
    assert capsys.readouterr().out.split() == [str(out / "figures" / n) for n in reversed(figures)]
    # vector output; the folder is replaced as a whole (no PNG left beside the SVGs)
    assert main(["compare", "maneuver1_cylindrical", str(maneuver2_folder), "--out", str(out),
                 "--figure-format", "svg", "--titles"]) == 0  # fmt: skip
    svgs = sorted((out / "figures").iterdir())
    assert [p.suffix for p in svgs] == [".svg", ".svg"]
    assert (
        "Crane motion and control: maneuver1_cylindrical vs maneuver2_line" in svgs[0].read_text()
    )


@pytest.mark.parametrize(
    ("runs", "message"),
    [
        (["nowhere", "{m2}"], r"nowhere: no such run folder, nor a scenario \(scenario file not"),
        (["{m2}"], r"compare needs two runs or more, got 1"),
        (["{m2}", "{empty}"], r"empty is not a run folder: it has no trajectory.csv"),
        (["{m2}", "{m2}"], r"different labels; repeated: .*m2 \(give each run one with --label\)"),
        (["{m2}", "{m2}", "--label", "a"], r"--label given 1 times for 2 runs"),
        (["{m2}", "{broken}"], r"broken/trajectory.csv: .*columns under a header"),
        (
            ["{m2}", "gantry_line"],
            r"gantry_line has the coordinates \(.*\) but maneuver2_line has "
            r"\(phi, s, l, theta1, theta2\): only runs of cranes with the same",
        ),
    ],
)
def test_compare_refuses_bad_runs_in_one_line(
    runs: list[str], message: str, maneuver2_folder: Path, tmp_path: Path, capsys
) -> None:
    (tmp_path / "empty").mkdir()
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "summary.json").write_text("{}")
    (broken / "trajectory.csv").write_text("t,x\n0,1,2\n1,2,3\n")
    names = {"m2": maneuver2_folder, "empty": tmp_path / "empty", "broken": broken}
    argv = [arg.format(**names) for arg in runs]
    out = tmp_path / "out"
    assert main(["compare", *argv, "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert re.search(message, line), line
    assert not out.exists()  # nothing written
