"""run(scenario): contract columns, summary figures and the feasibility pre-flight for DAE methods."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crane_sim.errors import InfeasibleMotionError, ScenarioError
from crane_sim.inverse.flatness import FlatnessSolver
from crane_sim.io.folders import MANIFEST
from crane_sim.io.results import TRAJECTORY_COLUMNS, Results
from crane_sim.io.scenario import load_scenario, parse_scenario
from crane_sim.model.crane import CraneModel
from crane_sim.runner import reference_path, run

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def scenario_with(trajectory: dict, method: str):
    return parse_scenario(
        {"trajectory": trajectory, "solver": {"method": method}}, base_dir=SCENARIOS, name="case"
    )


def test_maneuver1_bdf1_summary_matches_the_closed_form() -> None:
    scenario = load_scenario(SCENARIOS / "maneuver1_cylindrical.toml")
    exact = run(scenario.with_overrides(method="flat"))
    euler = run(scenario)
    assert list(euler.columns)[: len(TRAJECTORY_COLUMNS)] == list(TRAJECTORY_COLUMNS)
    assert euler.t.size == 2001
    for name in ("phi", "s", "l", "theta1", "theta2"):
        np.testing.assert_allclose(euler[name], exact[name], atol=1e-9)
    # backward Euler's u error: 0.4 % of the peak M_b (DESIGN.md: 0.76 of 187 N m)
    error = np.abs(euler["M_b"] - exact["M_b"]).max()
    assert 0.5 < error < 1.0
    summary = euler.summary
    assert summary["solver"]["newton_iterations_max"] <= 4
    assert summary["errors"]["max_constraint_violation_m"] < 1e-12
    assert summary["control_singularity"]["rank_max"] == 1
    # tension: rope carries m g at rest, λ̄3 of (2.10) equals m |γ̈ + g ẑ| of the closed form
    np.testing.assert_allclose(euler["tension"], exact["tension"], rtol=1e-9)
    assert euler["tension"][0] == pytest.approx(981.0)
    vertical = euler.extra["reactions"][1]
    assert vertical[0] == pytest.approx(10 * 9.81 + 981.0)  # trolley carries itself and the rope


@pytest.mark.parametrize("method", ["bdf1", "bdf4"])
def test_slack_rope_is_reported_before_newton_diverges(method: str) -> None:
    short_drop = {"kind": "line", "start": [5, 0, -2], "target": [5, 0, -7.5], "duration": 1.2,
                  "accel_time": 0.6}  # fmt: skip
    with pytest.raises(InfeasibleMotionError, match=r"slack rope at t = 0\.1\d s"):
        run(scenario_with(short_drop, method))


@pytest.mark.parametrize("method", ["flat", "bdf2"])
def test_target_beyond_the_girder_is_out_of_reach(method: str) -> None:
    far = {"kind": "line", "start": [5, 0, -5], "target": [11, 0, -5]}
    with pytest.raises(InfeasibleMotionError, match=r"out of reach at t = .* s = "):
        run(scenario_with(far, method))


def test_the_preflight_names_the_first_sample_out_of_reach() -> None:
    """A DAE run whose load leaves the crane's reach: where the check of its motion fails, the
    closed form (at every sample) names the first sample out of reach."""
    far = scenario_with({"kind": "line", "start": [5, 0, -5], "target": [11, 0, -5]}, "bdf1")
    t, reference = reference_path(far)
    with pytest.raises(InfeasibleMotionError) as every_sample:
        FlatnessSolver(CraneModel.from_parameters(far.crane)).motion(t, reference)
    with pytest.raises(InfeasibleMotionError, match=r"out of reach at t = 14\.51 s") as preflight:
        run(far)
    assert preflight.value.time == every_sample.value.time == pytest.approx(14.51)


def test_a_dae_run_that_succeeds_does_not_ask_the_closed_form(monkeypatch) -> None:
    """The preflight's closed form runs only where the DAE's solve or its check fails."""

    def no_closed_form(*_args, **_kwargs):
        raise AssertionError("the closed form was solved")

    monkeypatch.setattr(FlatnessSolver, "motion", no_closed_form)
    monkeypatch.setattr(FlatnessSolver, "poses", no_closed_form)
    results = run(load_scenario(SCENARIOS / "maneuver2_line.toml").with_overrides(method="bdf2"))
    assert results.summary["errors"]["max_constraint_violation_m"] < 1e-9


def test_swing_beyond_the_limit_is_reported() -> None:
    """A fast sideways move needs θ beyond ±1.5 rad (the θ2 = ±90° singularity is excluded)."""
    fast = {"kind": "line", "start": [9.5, 0, -0.4], "target": [6.5, 0, -0.4], "duration": 0.4,
            "accel_time": 0.2}  # fmt: skip
    with pytest.raises(InfeasibleMotionError, match=r"theta2 = .* outside its joint limits"):
        run(scenario_with(fast, "bdf1"))


def test_hybrid_control_needs_a_dae_method() -> None:
    scenario = load_scenario(SCENARIOS / "perturbed_offset_damping.toml")
    with pytest.raises(ScenarioError, match=r"solver\.method must be one of bdf1"):
        run(scenario.with_overrides(method="flat"))


def test_results_write_is_all_or_nothing(tmp_path) -> None:
    results = run(load_scenario(SCENARIOS / "maneuver2_line.toml").with_overrides(method="flat"))
    target = results.write(tmp_path / "run")
    assert sorted(p.name for p in target.iterdir()) == [MANIFEST, "summary.json", "trajectory.csv"]
    assert target.stat().st_mode & 0o755 == 0o755  # an ordinary folder, not mkdtemp's 0700

    def broken(_results, _folder) -> None:
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        results.write(tmp_path / "run", writers=[broken])
    # the earlier folder is intact and no staging folder is left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert (target / "trajectory.csv").stat().st_size > 100_000


class Elsewhere:
    """A writer's Pending (as a forked one returns): records its waits and cancels."""

    def __init__(self, name: str, log: list[str], folder: Path, fails: bool = False) -> None:
        self.name, self.log, self.folder, self.fails = name, log, folder, fails

    def wait(self) -> None:
        self.log.append(f"wait {self.name}: {sorted(p.name for p in self.folder.iterdir())}")
        if self.fails:
            raise RuntimeError(f"{self.name}: disk full")
        (self.folder / f"{self.name}.png").write_bytes(b"drawn")

    def cancel(self) -> None:
        self.log.append(f"cancel {self.name}")


def test_a_pending_writer_is_waited_for_after_the_csv_and_summary(tmp_path) -> None:
    """A forked writer gets the results before trajectory.csv is written (it draws meanwhile) and
    is waited for after summary.json, inside the staging folder, before it is swapped in; what
    an in-process writer returns (its path) is not waited for."""
    results = run(load_scenario(SCENARIOS / "maneuver2_line.toml").with_overrides(method="flat"))
    log: list[str] = []

    def forked(_results, folder: Path) -> Elsewhere:
        log.append(f"start: {sorted(p.name for p in folder.iterdir())}")
        return Elsewhere("figures", log, folder)

    def in_process(_results, folder: Path) -> Path:  # as write_recording: returns its path
        return folder / "recording.rrd"

    target = results.write(tmp_path / "run", writers=[forked, in_process])
    assert log == [
        "start: []",
        "wait figures: ['summary.json', 'trajectory.csv']",
    ]
    assert (target / "figures.png").read_bytes() == b"drawn"


def test_a_failure_cancels_every_writer_before_the_folder_is_removed(tmp_path) -> None:
    """A writer's failure, the CSV's or an interrupt cancels (stops and reaps) every pending
    writer before the staging folder is removed: none still writes into it (it would be left
    behind), and an interrupt does not wait for the drawing."""
    results = run(load_scenario(SCENARIOS / "maneuver2_line.toml").with_overrides(method="flat"))
    log: list[str] = []
    writers = [
        lambda _r, folder: Elsewhere("figures", log, folder, fails=True),
        lambda _r, folder: Elsewhere("recording", log, folder),
    ]
    with pytest.raises(RuntimeError, match="figures: disk full"):
        results.write(tmp_path / "run", writers=writers)
    assert [entry.split(":")[0] for entry in log] == [
        "wait figures", "cancel figures", "cancel recording"
    ]  # fmt: skip
    assert list(tmp_path.iterdir()) == []

    log.clear()
    columns = dict(results.columns, M_b=np.full(results.t.size, "x", dtype=object))
    unwritable = Results(columns=columns, summary=results.summary)  # a column the CSV cannot hold
    with pytest.raises(TypeError):
        unwritable.write(tmp_path / "run", writers=writers[1:])
    assert log == ["cancel recording"] and list(tmp_path.iterdir()) == []


def test_rope_longer_than_the_hoist_allows_is_out_of_reach() -> None:
    deep = {"kind": "line", "start": [5, 0, -5], "target": [5, 0, -9.95]}
    with pytest.raises(
        InfeasibleMotionError, match=r"out of reach at t = .* l = 9\.\d+ is outside"
    ):
        run(scenario_with(deep, "bdf1"))


def test_package_entry_points_of_the_design_contract(tmp_path) -> None:
    import crane_sim

    results = crane_sim.run(crane_sim.load_scenario(SCENARIOS / "maneuver2_line.toml"))
    assert isinstance(results, crane_sim.Results)
    results.write(tmp_path / "m2")
    assert (tmp_path / "m2" / "trajectory.csv").is_file()


def test_results_write_never_replaces_a_folder_that_is_not_a_run(tmp_path, monkeypatch) -> None:
    from crane_sim.io.folders import OutputFolderError

    results = run(load_scenario(SCENARIOS / "maneuver2_line.toml").with_overrides(method="flat"))
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "notes.txt").write_text("mine")
    with pytest.raises(
        OutputFolderError, match=r"not a crane-sim run folder \(notes\.txt; no readable"
    ):
        results.write(keep)
    assert (keep / "notes.txt").read_text() == "mine"
    monkeypatch.chdir(keep)
    with pytest.raises(OutputFolderError, match="refusing to replace the current folder"):
        results.write(".")
    assert (keep / "notes.txt").exists()
