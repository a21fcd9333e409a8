"""Parameter sweeps (crane_sim.studies.sweep, ``crane-sim sweep``): cases, validation, parallel runs, output.

Most tests use a short variant of the perturbed scenario (12 s maneuver 1, τ0 = 4 s, load 0.5 m high,
unmodelled trolley and winch damping): with the paper's 20 s it takes ~1 s per case. (A 6 s / 2 s
variant does not work: with that damping the loop fails for β = 10 and 30 alike.)
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from conftest import one_error_line
from matplotlib.image import imread

import crane_sim.runner
from crane_sim.cli import main
from crane_sim.errors import ScenarioError
from crane_sim.io.folders import MANIFEST
from crane_sim.studies.sweep import (
    CSV_NAME,
    JSON_NAME,
    TIMING_COLUMN,
    Sweep,
    load_sweep,
    run_sweep,
    write_sweep,
)

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"
SWEEPS = SCENARIOS / "sweeps"


def short_base(folder: Path, *, control_extra: str = "") -> Path:
    """The perturbed scenario with a 12 s maneuver (τ0 = 4 s), as ``folder / "base.toml"``."""
    text = (SCENARIOS / "perturbed_offset_damping.toml").read_text(encoding="utf-8")
    for old, new in (
        ("duration = 20.0", "duration = 12.0"),
        ("accel_time = 5.0", "accel_time = 4.0"),
        ('"../models/crane.urdf"', json.dumps(str(REPO / "models" / "crane.urdf"))),
        ("beta = 10.0", f"beta = 10.0\n{control_extra}"),
    ):
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = folder / "base.toml"
    path.write_text(text, encoding="utf-8")
    return path


def sweep_file(folder: Path, body: str, name: str = "short", **base_options: str) -> Path:
    """A sweep file over :func:`short_base` in ``folder``; ``body`` holds its other keys / [grid]."""
    folder.mkdir(parents=True, exist_ok=True)
    short_base(folder, **base_options)
    path = folder / f"{name}.toml"
    path.write_text(f'base = "base.toml"\n{body}', encoding="utf-8")
    return path


def read_table(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def parsed(cell: str) -> float | str:
    try:
        return float(cell)
    except ValueError:
        return cell


# --------------------------------------------------------------------------------------------------
# the sweep file
# --------------------------------------------------------------------------------------------------


def test_cases_are_the_grid_product_in_file_order(tmp_path: Path) -> None:
    grid = '[grid]\n"control.beta" = [10, 30]\n"plant.trolley_damping" = [0, 75.5]\n'
    sweep = load_sweep(sweep_file(tmp_path, grid))
    assert sweep.name == "short" and sweep.description == ""
    assert sweep.grid == (("control.beta", (10, 30)), ("plant.trolley_damping", (0, 75.5)))
    cases = sweep.cases()
    assert len(sweep) == len(cases) == 4
    assert [case_id for case_id, _ in cases] == [
        "control.beta=10,plant.trolley_damping=0",
        "control.beta=10,plant.trolley_damping=75.5",
        "control.beta=30,plant.trolley_damping=0",
        "control.beta=30,plant.trolley_damping=75.5",
    ]
    for (_, scenario), (beta, damping) in zip(
        cases, [(10, 0), (10, 75.5), (30, 0), (30, 75.5)], strict=True
    ):
        alpha = math.sqrt(8 * beta)  # α and γ follow β (the base file leaves them out)
        assert scenario.control.gains == pytest.approx((alpha, beta, alpha * beta / 32), rel=1e-15)
        assert scenario.plant.trolley_damping == damping
        assert scenario.plant.winch_damping == 15.0  # the rest is the base scenario's
        assert scenario.plant.initial_offset == (0.0, 0.0, 0.5)
        assert scenario.trajectory.duration == 12.0
    # unquoted dotted keys (nested TOML tables) are the same grid
    nested = "[grid]\ncontrol.beta = [10, 30]\nplant.trolley_damping = [0, 75.5]\n"
    again = load_sweep(sweep_file(tmp_path / "nested", nested))
    assert [c for c, _ in again.cases()] == [c for c, _ in cases]


def test_gains_given_in_the_base_file_are_kept(tmp_path: Path) -> None:
    path = sweep_file(tmp_path, '[grid]\n"control.beta" = [10, 40]\n', control_extra="alpha = 4.0")
    for _, scenario in load_sweep(path).cases():
        beta = scenario.control.beta
        assert scenario.control.gains == pytest.approx((4.0, beta, 4.0 * beta / 32), rel=1e-15)


def test_shipped_gain_studies() -> None:
    fig7 = load_sweep(SWEEPS / "gain_study_fig7.toml")
    assert fig7.base.name == "perturbed_offset_damping"
    assert fig7.grid == (("control.beta", (5, 10, 20, 30, 50, 100)),)
    assert fig7.components == ("ex", "ey", "ez")
    fig10 = load_sweep(SWEEPS / "gain_study_fig10.toml")
    assert fig10.base.name == "wind_gust"
    assert [s.control.beta for _, s in fig10.cases()] == [10, 20, 30, 50, 100]
    assert fig10.components == ("ex",)
    assert all(s.closed_loop for _, s in [*fig7.cases(), *fig10.cases()])


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ('[grid]\n"control.bta" = [5, 10]\n', "unknown key control.bta (= 5)"),
        ('[grid]\n"control.bta" = [5, 10]\n', "did you mean 'beta'?"),
        ('[grid]\n"control.beta" = [10, -1]\n', "case control.beta=-1: control.beta must be > 0"),
        ('[grid]\n"controll.beta" = [10]\n', '"controll.beta" is not a dotted scenario key'),
        ('[grid]\n"control.beta" = 10\n', '"control.beta" must be a list of values'),
        ('[grid]\n"control.beta" = [10, 10.0]\n', "lists 10 more than once"),
        ('[grid]\n"solver.dt" = [0.013]\n', "does not divide trajectory.duration"),
        ('components = ["ew"]\n[grid]\n"control.beta" = [10]\n', "components: 'ew'"),
        ('grd = 1\n[grid]\n"control.beta" = [10]\n', "unknown key grd"),
        ("", "[grid] is missing"),
    ],
)
def test_bad_sweep_fails_before_anything_runs_naming_the_key(
    tmp_path: Path, monkeypatch, capsys, body: str, expected: str
) -> None:
    def no_run(scenario):
        raise AssertionError("a case ran")

    monkeypatch.setattr(crane_sim.runner, "run", no_run)
    path = sweep_file(tmp_path, body)
    with pytest.raises(ScenarioError, match=r"^" + str(path)) as err:
        load_sweep(path)
    assert expected in str(err.value)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 2
    assert expected in one_error_line(capsys.readouterr().err)
    assert not out.exists()


def test_a_sweep_built_in_python_is_validated_before_it_runs(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(crane_sim.runner, "run", lambda s: pytest.fail("a case ran"))
    base = load_sweep(sweep_file(tmp_path, '[grid]\n"control.beta" = [10]\n')).base
    sweep = Sweep(name="py", base=base, grid={"control.beta": [10], "control.bta": [1]})
    with pytest.raises(ScenarioError, match=r"case control.beta=10,control.bta=1: unknown key"):
        run_sweep(sweep, workers=2)


# --------------------------------------------------------------------------------------------------
# running: one and two workers, a diverging case
# --------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """The short sweep β = 10, 30, 3000 run with one and with two workers, both written."""
    folder = tmp_path_factory.mktemp("sweep")
    sweep = load_sweep(sweep_file(folder, '[grid]\n"control.beta" = [10, 30, 3000]\n'))
    runs = {}
    for workers in (1, 2):
        result = run_sweep(sweep, workers=workers, progress=False)
        runs[workers] = (result, write_sweep(result, folder / f"w{workers}"))
    return runs


def test_one_and_two_workers_give_the_same_table(short_runs) -> None:
    (one, folder1), (two, folder2) = short_runs[1], short_runs[2]
    assert (one.workers, two.workers) == (1, 2)
    header1, rows1 = read_table(folder1 / CSV_NAME)
    header2, rows2 = read_table(folder2 / CSV_NAME)
    assert header1 == header2 == one.columns()
    assert header1[:4] == ["case", "control.beta", "status", "failure_time_s"]
    assert header1[-1] == TIMING_COLUMN
    assert [r["case"] for r in rows1] == [f"control.beta={b}" for b in (10, 30, 3000)]
    assert len(rows1) == len(rows2) == 3
    for row1, row2 in zip(rows1, rows2, strict=True):
        assert float(row1[TIMING_COLUMN]) > 0 and float(row2[TIMING_COLUMN]) > 0
        for column in header1[:-1]:
            assert parsed(row1[column]) == parsed(row2[column]), column  # exactly
    doc1 = json.loads((folder1 / JSON_NAME).read_text())
    doc2 = json.loads((folder2 / JSON_NAME).read_text())
    assert doc1["sweep"] == doc2["sweep"]
    assert doc1["sweep"]["grid"] == {"control.beta": [10, 30, 3000]}
    assert [c["status"] for c in doc1["cases"]] == [c["status"] for c in doc2["cases"]]


def test_a_diverging_case_is_reported_and_the_others_run(short_runs) -> None:
    result, folder = short_runs[2]
    statuses = [case.status for case in result.cases]
    assert statuses[:2] == ["ok", "ok"]
    failed = result.cases[2]
    assert failed.case_id == "control.beta=3000" and result.failed == [failed]
    assert failed.status.startswith("failed at t = ") and "t =" in failed.status
    assert 0 < failed.failure_time < 1.0
    assert failed.results is not None and 1 < failed.results.t.size < 100  # partial samples kept
    _, rows = read_table(folder / CSV_NAME)
    assert rows[2]["status"] == failed.status
    assert float(rows[2]["failure_time_s"]) == failed.failure_time
    assert rows[0]["failure_time_s"] == ""
    assert float(rows[0]["max_abs_ez_m"]) == pytest.approx(0.5)  # the initial offset
    for column in ("peak_abs_M_b_Nm", "peak_abs_F_N", "M_w_min_Nm", "M_w_max_Nm", "max_abs_e_m"):
        assert all(math.isfinite(float(row[column])) for row in rows)
    cases = json.loads((folder / JSON_NAME).read_text())["cases"]
    assert cases[0]["controller_step_p99_us"] > 0
    assert cases[2]["samples"] == failed.results.t.size
    assert cases[1]["scenario"]["control"]["beta"] == 30.0
    assert sorted(p.name for p in folder.iterdir()) == [MANIFEST, "figures", CSV_NAME, JSON_NAME]
    assert (folder / "figures" / "short.png").stat().st_size > 0


def test_larger_gains_leave_smaller_final_height_error(short_runs) -> None:
    """Paper Fig. 7: the bigger the gains, the closer the perturbed motion to the reference."""
    result, _ = short_runs[1]
    final = [abs(case.figures()["final_ez_m"]) for case in result.cases[:2]]
    assert final[1] < 0.7 * final[0]
    fig7 = load_sweep(SWEEPS / "gain_study_fig7.toml")  # the shipped study, 20 s, β = 5, 10, 30
    study = run_sweep(replace(fig7, grid=(("control.beta", (5, 10, 30)),)), workers=2)
    assert [case.status for case in study.cases] == ["ok"] * 3
    final_ez = [abs(case.figures()["final_ez_m"]) for case in study.cases]
    assert final_ez[0] > final_ez[1] > final_ez[2]
    assert final_ez[1] == pytest.approx(0.168, abs=0.01)  # β = 10 leaves ~0.17 m (DESIGN.md)


# --------------------------------------------------------------------------------------------------
# the command line
# --------------------------------------------------------------------------------------------------


def test_cli_sweep_writes_the_table_and_the_figure(
    tmp_path: Path, monkeypatch, capsys, short_runs
) -> None:
    path = sweep_file(
        tmp_path / "in", 'components = ["ex"]\n[grid]\n"control.beta" = [10, 3000]\n', name="two"
    )
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(path), "--workers", "2", "--keep-runs"]) == 0  # failed cases: 0
    out = Path("runs") / "two"
    report = capsys.readouterr().out
    for text in ("max|ex|", "final ez", "[mm]", "control.beta=10", "failed at t = ", str(out)):
        assert text in report
    assert "2 cases (1 failed)" in report and "2 workers" in report
    header, rows = read_table(out / CSV_NAME)
    assert [row["case"] for row in rows] == ["control.beta=10", "control.beta=3000"]
    assert rows[0]["status"] == "ok" and rows[1]["status"].startswith("failed at t = ")
    figure = out / "figures" / "two.png"
    assert figure.stat().st_size > 0
    three_panels = imread(short_runs[1][1] / "figures" / "short.png")
    assert imread(figure).shape[0] < three_panels.shape[0] / 2  # components = ["ex"]: one panel
    for case in ("control.beta=10", "control.beta=3000"):
        assert (out / "cases" / case / "trajectory.csv").is_file()
        assert (out / "cases" / case / "summary.json").is_file()
    assert sorted(p.name for p in Path("runs").iterdir()) == ["two"]  # no staging folder left
    # an earlier sweep folder is replaced; --quiet prints only the folder
    assert main(["sweep", str(path), "--workers", "1", "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "figures", CSV_NAME, JSON_NAME]
    assert read_table(out / CSV_NAME)[0] == header


def test_cli_sweep_refuses_a_folder_that_is_not_a_sweep(tmp_path: Path, capsys) -> None:
    path = sweep_file(tmp_path, '[grid]\n"control.beta" = [10]\n')
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    assert "notes.txt" in one_error_line(capsys.readouterr().err)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert main(["sweep", "no_such_sweep"]) == 2
    assert "shipped: gain_study_fig10, gain_study_fig7" in one_error_line(capsys.readouterr().err)
