"""Sweep files, cases, samples, the report and the part store (crane_sim.studies), without a cluster.

The runs on Dask (embedded LocalCluster and a separately started cluster) are in test_sweep_dask.py.
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import one_error_line

import crane_sim.runner
import crane_sim.studies.sweep
from crane_sim.cli import main
from crane_sim.errors import ScenarioError
from crane_sim.io.folders import OutputFolderError
from crane_sim.io.scenario import load_scenario
from crane_sim.io.toml_writer import dump_toml, scenario_toml
from crane_sim.studies import MAX_CASES, Sweep, load_sweep
from crane_sim.studies.cases import case_scenario, check_size, iter_cases
from crane_sim.studies.engine import ClusterError
from crane_sim.studies.report import failure_counts, format_percentiles, merit_stats, merits
from crane_sim.studies.spec import parse_sweep
from crane_sim.studies.store import PART_CSV, PartStore
from crane_sim.studies.sweep import sweep_columns
from crane_sim.studies.worker import failure_reason

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"
SWEEPS = SCENARIOS / "sweeps"


def tiny_base(folder: Path, *, control_extra: str = "") -> Path:
    """The perturbed scenario with the literal (heavy) winch damping shortened to 12 s (τ0 = 4 s)
    at Δt = 0.04: 300 steps, ok for β = 10 and 30; β = 3000 fails within the first second."""
    text = (SCENARIOS / "perturbed_offset_damping_literal.toml").read_text(encoding="utf-8")
    for old, new in (
        ("duration = 20.0", "duration = 12.0"),
        ("accel_time = 5.0", "accel_time = 4.0"),
        ("dt = 0.01", "dt = 0.04"),
        ('"../models/crane.urdf"', json.dumps(str(REPO / "models" / "crane.urdf"))),
        ("beta = 10.0", f"beta = 10.0\n{control_extra}"),
    ):
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = folder / "base.toml"
    path.write_text(text, encoding="utf-8")
    return path


def sweep_file(folder: Path, body: str, name: str = "tiny", **base_options: str) -> Path:
    """A sweep file over :func:`tiny_base` in ``folder``; ``body`` holds its other keys / tables."""
    folder.mkdir(parents=True, exist_ok=True)
    tiny_base(folder, **base_options)
    path = folder / f"{name}.toml"
    path.write_text(f'base = "base.toml"\n{body}', encoding="utf-8")
    return path


SAMPLE = """
[sample]
count = 5
seed = 7
"plant.trolley_damping" = { dist = "uniform", low = 0.0, high = 150.0 }
"plant.initial_offset" = { dist = "normal", mean = [0.0, 0.0, 0.5], std = [0.002, 0.002, 0.1] }
"""


# --------------------------------------------------------------------------------------------------
# the sweep file and its cases
# --------------------------------------------------------------------------------------------------


def test_cases_are_the_grid_product_in_file_order(tmp_path: Path) -> None:
    grid = '[grid]\n"control.beta" = [10, 30]\n"plant.trolley_damping" = [0, 75.5]\n'
    sweep = load_sweep(sweep_file(tmp_path, grid))
    assert sweep.name == "tiny" and sweep.description == ""
    assert sweep.grid == (("control.beta", (10, 30)), ("plant.trolley_damping", (0, 75.5)))
    cases = list(iter_cases(sweep))
    assert len(sweep) == len(cases) == 4
    assert [c.case_id for c in cases] == [
        "control.beta=10,plant.trolley_damping=0",
        "control.beta=10,plant.trolley_damping=75.5",
        "control.beta=30,plant.trolley_damping=0",
        "control.beta=30,plant.trolley_damping=75.5",
    ]
    for case, (beta, damping) in zip(
        cases, [(10, 0), (10, 75.5), (30, 0), (30, 75.5)], strict=True
    ):
        scenario = case_scenario(sweep, case)
        alpha = math.sqrt(8 * beta)  # α and γ follow β (the base file leaves them out)
        assert scenario.control.gains == pytest.approx((alpha, beta, alpha * beta / 32), rel=1e-15)
        assert scenario.plant.trolley_damping == damping
        assert scenario.plant.hoist_damping_Ns_per_m == 1500.0  # the rest is the base scenario's
        assert scenario.plant.initial_offset == (0.0, 0.0, 0.5)
        assert scenario.trajectory.duration == 12.0
    nested = "[grid]\ncontrol.beta = [10, 30]\nplant.trolley_damping = [0, 75.5]\n"
    again = load_sweep(sweep_file(tmp_path / "nested", nested))  # unquoted dotted keys: same grid
    assert [c.case_id for c in iter_cases(again)] == [c.case_id for c in cases]


def test_gains_given_in_the_base_file_are_kept(tmp_path: Path) -> None:
    path = sweep_file(tmp_path, '[grid]\n"control.beta" = [10, 40]\n', control_extra="alpha = 4.0")
    sweep = load_sweep(path)
    for case in iter_cases(sweep):
        control = case_scenario(sweep, case).control
        assert control.gains == pytest.approx((4.0, control.beta, 4.0 * control.beta / 32))


def test_shipped_sweeps() -> None:
    fig7 = load_sweep(SWEEPS / "gain_study_fig7.toml")
    assert fig7.base.name == "perturbed_offset_damping"
    assert fig7.grid == (("control.beta", (5, 10, 30, 100, 1000, 3000)),)
    fig10 = load_sweep(SWEEPS / "gain_study_fig10.toml")
    assert [case_scenario(fig10, c).control.beta for c in iter_cases(fig10)] == [
        10,
        20,
        30,
        50,
        100,
    ]
    assert fig10.components == ("ex",)
    mc = load_sweep(SWEEPS / "montecarlo_perturbed.toml")
    assert len(mc) == 200 and mc.grid == () and mc.sample.seed == 7
    cases = list(iter_cases(mc))
    assert cases[17].case_id == "sample=17"
    damping = np.array([c.values["plant.trolley_damping"] for c in cases])
    offsets = np.array([c.values["plant.initial_offset"] for c in cases])
    assert damping.min() >= 0.0 and damping.max() < 150.0 and damping.std() > 30  # uniform 0-150
    assert offsets.mean(axis=0) == pytest.approx([0, 0, 0.5], abs=0.02)
    assert offsets.std(axis=0) == pytest.approx([0.001, 0.001, 0.1], rel=0.2)
    assert case_scenario(mc, cases[17]).plant.initial_offset == tuple(offsets[17])
    gantry = load_sweep(SWEEPS / "montecarlo_gantry_load.toml")  # the real load: 200 kg +-20 %
    assert gantry.base.name == "gantry_wind" and len(gantry) == 100
    masses = np.array([c.values["plant.load_mass"] for c in iter_cases(gantry)])
    assert masses.min() >= 160.0 and masses.max() < 240.0 and masses.std() > 15.0


def test_sweep_csv_names_the_inputs_of_its_cranes(tmp_path: Path) -> None:
    """Per input peak |u| and range, named after the input and its unit: the rotary crane keeps
    today's column names in today's order; a grid over two cranes has the inputs of both."""
    rotary = sweep_columns(load_sweep(SWEEPS / "montecarlo_perturbed.toml"))
    today = ["peak_abs_M_b_Nm", "peak_abs_F_N", "M_w_min_Nm", "M_w_max_Nm", "limit_use"]
    assert [c for c in rotary if c in today] == today
    assert rotary[rotary.index("final_abs_e_m") + 1 : rotary.index("limit_use")] == [
        "peak_abs_M_b_Nm", "peak_abs_F_N", "peak_abs_M_w_Nm",
        "M_b_min_Nm", "M_b_max_Nm", "F_min_N", "F_max_N", "M_w_min_Nm", "M_w_max_Nm",
    ]  # fmt: skip
    shipped = REPO / "models" / "gantry_crane.urdf"
    renamed = tmp_path / "renamed.urdf"  # the same gantry, its bridge drive named F_bridge
    text = shipped.read_text(encoding="utf-8")
    renamed.write_text(text.replace('actuator name="F_x"', 'actuator name="F_bridge"'))
    base = load_scenario("gantry_line")
    sweep = Sweep(name="two", base=base, grid=(("crane.urdf", (str(shipped), str(renamed))),))
    columns = sweep_columns(sweep)
    peaks = [c for c in columns if c.startswith("peak_abs_")]
    assert peaks == ["peak_abs_F_x_N", "peak_abs_F_y_N", "peak_abs_M_w_Nm", "peak_abs_F_bridge_N"]
    assert {"F_bridge_min_N", "F_bridge_max_N", "M_w_max_Nm"} <= set(columns)
    assert not any("M_b" in c for c in columns)
    labels = [(m.label, m.unit) for m in merits([dict.fromkeys(columns, "")])]
    assert labels[5:] == [
        ("peak |F_x|", "N"), ("peak |F_y|", "N"), ("peak |M_w|", "N·m"), ("peak |F_bridge|", "N"),
    ]  # fmt: skip


GANTRY_PLANT = {  # a [plant] override of the real crane -> the value it sets in the plant's model
    "load_mass": "load_mass", "trolley_mass": "trolley_mass", "bridge_mass": "bridge_mass",
    "gravity": "gravity", "winch_radius": "M_w.winch_radius", "winch_inertia": "M_w.winch_inertia",
    "bridge_damping": "damping.bridge", "trolley_damping": "damping.trolley",
}  # fmt: skip


def test_every_plant_override_of_the_gantry_can_be_sampled(tmp_path: Path) -> None:
    """A [sample] of the real crane's inertial, winch and damping values reaches the plant's model
    of every case (the control model keeps the URDF's)."""
    base = SCENARIOS / "gantry_wind.toml"
    model = crane_sim.runner.plant_crane(replace(load_scenario(base), plant=None)).values
    lines = [f'base = "{base}"', "[sample]", "count = 3", "seed = 5"]
    for key, value in GANTRY_PLANT.items():
        nominal = model[value].value or 10.0
        lines.append(f'"plant.{key}" = {{ dist = "uniform", low = {0.8 * nominal}, high = '
                     f"{1.2 * nominal} }}")  # fmt: skip
    path = tmp_path / "plant.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    sweep = load_sweep(path)
    for case in iter_cases(sweep):
        values = crane_sim.runner.plant_crane(case_scenario(sweep, case)).values
        for key, value in GANTRY_PLANT.items():
            assert values[value].value == case.values[f"plant.{key}"]
            assert values[value].source == f"scenario (plant.{key})"


def test_same_seed_same_sample_other_seed_other_sample(tmp_path: Path) -> None:
    def drawn(body: str) -> list[dict]:
        sweep = load_sweep(sweep_file(tmp_path / str(abs(hash(body))), body))
        return [case.values for case in iter_cases(sweep)]

    first, again = drawn(SAMPLE), drawn(SAMPLE)
    assert first == again  # identical, bit for bit
    other = drawn(SAMPLE.replace("seed = 7", "seed = 8"))
    assert all(
        a["plant.trolley_damping"] != b["plant.trolley_damping"]
        for a, b in zip(first, other, strict=True)
    )
    assert all(
        a["plant.initial_offset"] != b["plant.initial_offset"]
        for a, b in zip(first, other, strict=True)
    )
    # another key added: the values of the others stay (each key has its own stream)
    extra = (
        SAMPLE + '"plant.hoist_damping_Ns_per_m" = { dist = "uniform", low = 0.0, high = 30.0 }\n'
    )
    more = drawn(extra)
    assert [v["plant.trolley_damping"] for v in more] == [v["plant.trolley_damping"] for v in first]
    # a grid point times the samples: every grid point sees the same samples
    both = drawn('[grid]\n"control.beta" = [10, 30]\n' + SAMPLE)
    assert len(both) == 10 and both[:5] == [{"control.beta": 10, **v} for v in first]
    assert both[5:] == [{"control.beta": 30, **v} for v in first]


def test_truncated_normal_stays_inside_its_bounds(tmp_path: Path) -> None:
    body = SAMPLE.replace("count = 5", "count = 400") + (
        '"plant.hoist_damping_Ns_per_m" = { dist = "normal", mean = 2.0, std = 5.0, low = 0.0 }\n'
    )
    sweep = load_sweep(sweep_file(tmp_path, body), max_cases=400)
    values = np.array([c.values["plant.hoist_damping_Ns_per_m"] for c in iter_cases(sweep)])
    assert values.min() >= 0.0 and values.max() > 8.0  # truncated below, the upper tail kept
    assert values.mean() > 2.0 + 0.5  # the cut lower tail moves the mean up (here ~4.8)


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
        ('[grid]\n"crane.urdf" = ["/etc/passwd"]\n', "case crane.urdf=/etc/passwd: crane.urdf"),
        ("[sample]\nseed = 1\n", "sample.count is missing"),
        ('[sample]\ncount = 2\nseed = 1\n"plant.x" = 1\n', '[sample] "plant.x" must be a table'),
        (
            '[sample]\ncount = 2\nseed = 1\n"plant.trolley_damping" = { dist = "beta" }\n',
            '"plant.trolley_damping".dist must be one of "uniform", "normal"',
        ),
        (
            '[sample]\ncount = 2\nseed = 1\n"plant.trolley_damping" = { dist = "uniform", low = 1 }\n',
            'with dist = "uniform" needs high',
        ),
        (
            '[sample]\ncount = 2\nseed = 1\n"plant.trolley_damping" = '
            '{ dist = "uniform", low = 2, high = 1 }\n',
            "low must be < high",
        ),
        (
            '[sample]\ncount = 2\nseed = 1\n"plant.initial_offset" = '
            '{ dist = "normal", mean = [0, 0], std = [1, 1, 1] }\n',
            "std has 3 entries, the other parameters of the key 2",
        ),
        (
            '[sample]\ncount = 2\nseed = 1\n"plant.trolley_damping" = '
            '{ dist = "normal", mean = 0, std = 50 }\n',
            "plant.trolley_damping must be >= 0",  # a negative draw: bound the distribution
        ),
        (
            '[grid]\n"control.beta" = [10]\n[sample]\ncount = 2\nseed = 1\n'
            '"control.beta" = { dist = "uniform", low = 1, high = 2 }\n',
            "control.beta is both in [grid] and in [sample]",
        ),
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
    assert not out.exists() and not (tmp_path / "out.partial").exists()


def test_a_huge_grid_is_refused_before_any_case_is_built(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    values = ", ".join(str(10 + k) for k in range(1000))
    body = f'[grid]\n"control.beta" = [{values}]\n"plant.trolley_damping" = [{values}]\n'
    path = sweep_file(tmp_path, body)
    monkeypatch.setattr(
        "crane_sim.studies.cases.case_scenario", lambda *a: pytest.fail("a case was built")
    )
    start = time.perf_counter()
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert time.perf_counter() - start < 5.0  # was 7.5 min and 6.4 GB
    line = one_error_line(capsys.readouterr().err)
    assert "1,000,000 cases" in line and f"limit of {MAX_CASES:,}" in line
    assert "--max-cases 1000000" in line
    sweep = parse_sweep(__import__("tomllib").loads(path.read_text()), path)
    assert check_size(sweep, max_cases=1_000_000) == 1_000_000  # allowed when asked for


def test_a_sweep_built_in_python_is_validated_before_it_runs(tmp_path: Path, monkeypatch) -> None:
    from crane_sim.studies import run_sweep

    monkeypatch.setattr(crane_sim.runner, "run", lambda s: pytest.fail("a case ran"))
    base = load_sweep(sweep_file(tmp_path, '[grid]\n"control.beta" = [10]\n')).base
    sweep = Sweep(name="py", base=base, grid={"control.beta": [10], "control.bta": [1]})
    with pytest.raises(ScenarioError, match=r"case control.beta=10,control.bta=1: unknown key"):
        run_sweep(sweep, workers=1)


# --------------------------------------------------------------------------------------------------
# the report, the worst case, the part store
# --------------------------------------------------------------------------------------------------


def _rows(sweep: Sweep, statuses: list[str], max_e: list[float]) -> list[dict[str, str]]:
    rows = []
    for case, status, e in zip(iter_cases(sweep), statuses, max_e, strict=True):
        row = dict.fromkeys(sweep_columns(sweep), "")
        row.update(case=case.case_id, status=status, max_abs_e_m=repr(e), max_abs_ex_m=repr(e))
        rows.append(row)
    return rows


def test_percentiles_and_failure_reasons(tmp_path: Path) -> None:
    body = SAMPLE.replace("count = 5", "count = 104")
    sweep = load_sweep(sweep_file(tmp_path, body))
    errors = [k / 1000.0 for k in range(1, 101)] + [5.0, 0.001, 0.002, 9.0]  # metres
    statuses = ["ok"] * 100 + [
        "failed at t = 0.03 s: control diverged at t = 0.03 s: F = 5.6e+04 exceeds 1000x the "
        "feedforward's peak (43.46)",
        "failed at t = 6.3 s: controller: Newton failed at t = 6.3 s (no convergence in 25)",
        "failed at t = 0.5 s: control diverged at t = 0.5 s: M_b = -1e+06 exceeds 1000x ...",
        "failed: worker died: every worker process that ran this case died (KilledWorker)",
    ]
    rows = _rows(sweep, statuses, errors)
    stats = merit_stats(rows, merits(rows)[0])  # max |ex| in mm over the 100 ok cases: 1 ... 100
    assert stats.count == 100
    assert stats.percentiles == pytest.approx(np.percentile(np.arange(1, 101), [50, 95, 99]))
    assert stats.percentiles == pytest.approx((50.5, 95.05, 99.01))
    assert stats.maximum == pytest.approx(100.0) and stats.worst_case == "sample=99"
    counts = [(f.reason, f.count, f.first_case) for f in failure_counts(rows)]
    assert counts == [
        ("control diverged", 2, "sample=100"),
        ("controller", 1, "sample=101"),
        ("worker died", 1, "sample=103"),
    ]
    table = format_percentiles(rows)
    assert "max |ex|" in table and "50.5" in table and "95.05" in table and "99.01" in table
    assert failure_reason("ok") == "ok" and failure_reason("failed: x at t = 2 s") == "x"


def test_the_worst_case_toml_is_the_case_scenario(tmp_path: Path) -> None:
    from crane_sim.studies.sweep import CaseResult, SweepResult, worst_scenario

    sweep = load_sweep(sweep_file(tmp_path, SAMPLE))
    rows = _rows(sweep, ["ok"] * 5, [0.1, 0.4, 0.2, 0.3, 0.05])
    cases = [
        CaseResult(c.index, c.case_id, c.values, r, None)
        for c, r in zip(iter_cases(sweep), rows, strict=True)
    ]
    result = SweepResult(sweep=sweep, cases=cases, workers=1, wall_time=1.0)
    case, scenario = worst_scenario(result)
    assert case.case_id == "sample=1"  # the largest max |e|
    path = tmp_path / "worst.toml"
    path.write_text(scenario_toml(scenario), encoding="utf-8")
    assert replace(load_scenario(path), source=None) == replace(scenario, source=None)
    rows[3]["status"] = "failed at t = 1 s: loop diverged at t = 1 s"  # a failure is worse
    assert worst_scenario(result)[0].case_id == "sample=3"


@pytest.mark.parametrize("name", ["perturbed_offset_damping", "wind_gust", "maneuver2_line"])
def test_scenario_toml_loads_back_as_the_same_scenario(tmp_path: Path, name: str) -> None:
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    path = tmp_path / "again.toml"
    path.write_text(scenario_toml(scenario, "a comment\nover two lines"), encoding="utf-8")
    assert path.read_text().startswith("# a comment\n# over two lines\n")
    assert replace(load_scenario(path), source=None) == replace(scenario, source=None)
    assert dump_toml({"a": {"b c": [1.5, float("inf")], "d": {"e": None}}}) == (
        '[a]\n"b c" = [1.5, inf]\n\n[a.d]'
    )


def test_part_store_keeps_whole_rows_and_refuses_to_mix_sweeps(tmp_path: Path) -> None:
    sweep = load_sweep(sweep_file(tmp_path, SAMPLE))
    columns = sweep_columns(sweep)
    folder = tmp_path / "out.partial"
    store = PartStore.open(folder, sweep, columns, resume=False)
    rows = _rows(sweep, ["ok"] * 5, [0.1, 0.2, 0.3, 0.4, 0.5])
    for row in rows[:3]:
        store.append(row)
    store.close()
    with (folder / PART_CSV).open("a") as fh:  # a kill in the middle of the fourth row
        fh.write("sample=3,1.5,0.0")
    with pytest.raises(OutputFolderError, match="holds 3 finished cases of this sweep"):
        PartStore.open(folder, sweep, columns, resume=False)
    again = PartStore.open(folder, sweep, columns, resume=True)
    assert sorted(again.rows) == ["sample=0", "sample=1", "sample=2"] and again.resumed == 3
    assert again.rows["sample=1"]["max_abs_e_m"] == "0.2"
    again.append(rows[3])
    again.close()
    with (folder / PART_CSV).open(newline="") as fh:
        assert [r["case"] for r in csv.DictReader(fh)] == [f"sample={k}" for k in range(4)]
    other = load_sweep(sweep_file(tmp_path / "other", SAMPLE.replace("seed = 7", "seed = 9")))
    with pytest.raises(OutputFolderError, match="another sweep"):
        PartStore.open(folder, other, columns, resume=True)


def test_a_part_store_where_no_case_finished_does_not_stand_in_the_way(tmp_path: Path) -> None:
    """A sweep stopped before its first case finished (unreachable scheduler, kill, Ctrl-C) left a
    DIR.partial that refused the next run: 'holds 0 finished cases ... pass --resume'."""
    sweep = load_sweep(sweep_file(tmp_path, SAMPLE))
    columns = sweep_columns(sweep)
    folder = tmp_path / "out.partial"
    PartStore.open(folder, sweep, columns, resume=False).close()
    with (folder / PART_CSV).open("a") as fh:  # killed in the middle of the first row
        fh.write("sample=0,1.5,0.0")
    store = PartStore.open(folder, sweep, columns, resume=False)
    assert store.rows == {} and store.resumed == 0
    store.close()
    other = load_sweep(sweep_file(tmp_path / "other", SAMPLE.replace("seed = 7", "seed = 9")))
    PartStore.open(folder, other, sweep_columns(other), resume=False).close()  # nothing to lose
    assert json.loads((folder / "sweep.json").read_text())["fingerprint"] == other.fingerprint()


def test_a_sweep_that_cannot_reach_its_cluster_keeps_no_partial_folder(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    def unreachable(*args):
        raise ClusterError("cannot reach the Dask scheduler at tcp://127.0.0.1:1")

    monkeypatch.setattr(crane_sim.studies.sweep, "dask_cluster", unreachable)
    out = tmp_path / "out"
    path = sweep_file(tmp_path, '[grid]\n"control.beta" = [10]\n')
    assert main(["sweep", str(path), "--out", str(out), "-q"]) == 1
    assert "cannot reach the Dask scheduler" in one_error_line(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.toml", "tiny.toml"]


def test_an_out_whose_partial_folder_name_is_too_long_is_refused_up_front(
    tmp_path: Path, capsys
) -> None:
    """250 characters fit a folder name but not with '.partial': a traceback once cases ran."""
    path = sweep_file(tmp_path, '[grid]\n"control.beta" = [10]\n')
    out = tmp_path / ("b" * 250)
    assert main(["sweep", str(path), "--out", str(out), "-q"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert ".partial: a name in the path is longer than the file system allows" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.toml", "tiny.toml"]


def test_cli_sweep_refuses_a_folder_that_is_not_a_sweep(tmp_path: Path, capsys) -> None:
    path = sweep_file(tmp_path, '[grid]\n"control.beta" = [10]\n')
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    assert "notes.txt" in one_error_line(capsys.readouterr().err)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert not (tmp_path / "mine.partial").exists()
    assert main(["sweep", "no_such_sweep"]) == 2
    assert (
        "shipped: gain_study_fig10, gain_study_fig7, montecarlo_gantry_load, montecarlo_perturbed"
        in one_error_line(capsys.readouterr().err)
    )
    assert main(["sweep", str(path), "--scheduler", "localhost:8786"]) == 2  # no tcp://
    assert "must be a Dask scheduler address such as tcp://" in capsys.readouterr().err
    assert main(["sweep", str(path), "--scheduler", "tcp://h:1", "--workers", "2"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
