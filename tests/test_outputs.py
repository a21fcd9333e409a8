"""Figures (crane_sim.io.plots) and the Rerun recording (crane_sim.io.rerun_log) of maneuver 1, read back."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

import crane_sim
from crane_sim.io import plots, rerun_log
from crane_sim.io.forked import ForkedWriter
from crane_sim.io.results import Results
from crane_sim.io.tickets import Tickets
from crane_sim.io.wind_series import wind_force
from crane_sim.runner import run

ROOT = Path(__file__).resolve().parents[1]
MANEUVER1 = ROOT / "scenarios" / "maneuver1_cylindrical.toml"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 10_000
OPEN_LOOP_FIGURES = ("fig3_profile.png", "fig4_paths.png", "fig5_motion.png", "limits.png")
CLOSED_LOOP_FIGURES = ("fig6_closed_loop.png", "errors.png")
JOINT_CHAIN = ("phi", "s", "theta1", "theta2", "l")  # URDF order, tower -> load
FLOAT32_ABS_M = 1e-5  # Transform3D translations / quaternions are float32 in Rerun


@pytest.fixture(scope="module")
def results() -> Results:
    return run(crane_sim.load_scenario(MANEUVER1).with_overrides(method="flat"))


@pytest.fixture(scope="module")
def closed_loop() -> Results:
    """A real closed-loop run: section 6.3's perturbed maneuver 1 under hybrid control (β = 10)."""
    scenario = crane_sim.load_scenario(MANEUVER1.with_name("perturbed_offset_damping.toml"))
    return run(scenario)


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("outputs")


@pytest.fixture(scope="module")
def recording(results: Results, out_dir: Path) -> Path:
    return rerun_log.write_recording(results, out_dir)


def check_png(path: Path) -> None:
    assert path.is_file(), path
    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    assert path.stat().st_size > MIN_PNG_BYTES, (path, path.stat().st_size)


def test_write_png_round_trip(tmp_path: Path) -> None:
    """write_png: the pixels read back by Pillow, RGB when every pixel is opaque, else RGBA."""
    from PIL import Image

    from crane_sim.io.png import write_png

    rgba = np.random.default_rng(0).integers(0, 256, (37, 53, 4)).astype(np.uint8)
    with Image.open(write_png(tmp_path / "a.png", rgba)) as image:
        assert image.mode == "RGBA"
        np.testing.assert_array_equal(np.asarray(image), rgba)
    rgba[..., 3] = 255
    with Image.open(write_png(tmp_path / "b.png", rgba)) as image:
        assert image.mode == "RGB"
        np.testing.assert_array_equal(np.asarray(image), rgba[..., :3])
    with pytest.raises(ValueError, match="height, width, 4"):
        write_png(tmp_path / "c.png", rgba[..., 0])


@pytest.mark.parametrize("block", [4096, 7])
def test_the_csv_is_numpy_savetxt_to_the_byte(
    results: Results, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, block: int
) -> None:
    """trajectory.csv is what np.savetxt(fmt="%.17g") writes, also for the values a stopped run
    or a wind table leaves (NaN, ±inf, -0, subnormals), across its blocks of rows (2001 rows in
    blocks of 7 leave a short last one), and reads back exactly."""
    monkeypatch.setattr("crane_sim.io.results.CSV_BLOCK_ROWS", block)
    odd = np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, 1e308, -1.0 / 3.0])
    columns = {name: values.copy() for name, values in results.columns.items()}
    columns["M_b"][: odd.size] = odd
    table = Results(columns=columns, summary=results.summary)
    table.write_csv(tmp_path / "ours.csv")
    np.savetxt(tmp_path / "numpy.csv", table.table(), delimiter=",",
               header=",".join(columns), comments="", fmt="%.17g")  # fmt: skip
    assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "numpy.csv").read_bytes()
    back = np.loadtxt(tmp_path / "ours.csv", delimiter=",", skiprows=1)
    assert np.array_equal(back, table.table(), equal_nan=True)


def test_fig4_names_the_points_a_path_passes(results: Results) -> None:
    """Fig. 4 marks a waypoints path's inner waypoints as such, and a table's fitted spline nodes
    as nodes (they are not points the user gave)."""
    points = [[5.0, 0.0, -5.0], [1.0, 3.0, -4.0], [0.0, 4.0, -3.0], [-2.0, 2.0, -2.0]]
    for kind, label in (("waypoints", "waypoints"), ("table", "spline nodes (table fit)")):
        summary = dict(results.summary, path={"kind": kind, "waypoints": points})
        marks, name = plots._passed_points(replace(results, summary=summary))
        assert name == label and marks.tolist() == points[1:-1]
    assert plots._passed_points(results)[0].shape == (0, 3)  # maneuver 1: only its two ends


def test_maneuver1_magnitudes(results: Results) -> None:
    """The figures show the paper's Fig. 5 values (guards against sign or unit slips upstream)."""
    assert np.degrees(results["phi"][[0, -1]]) == pytest.approx([0.0, 135.0], abs=1e-6)
    assert results["l"][[0, -1]] == pytest.approx([5.0, 2.0], abs=1e-9)
    assert results["M_b"].max() == pytest.approx(187.0, abs=1.0)
    assert np.abs(results["F"]).max() == pytest.approx(13.5, abs=0.1)
    assert -99.2 < results["M_w"].min() < results["M_w"].max() < -97.1


def test_figures_open_loop(results: Results, tmp_path: Path) -> None:
    paths = plots.write_figures(results, tmp_path)
    assert [p.name for p in paths] == list(OPEN_LOOP_FIGURES)
    for name in OPEN_LOOP_FIGURES:
        check_png(tmp_path / "figures" / name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures"]  # nothing else written


def test_figures_closed_loop(closed_loop: Results, tmp_path: Path) -> None:
    paths = plots.write_figures(closed_loop, tmp_path, processes=2)  # half drawn by a child
    assert [p.name for p in paths] == [*OPEN_LOOP_FIGURES, *CLOSED_LOOP_FIGURES]
    for path in paths:
        check_png(path)


LEAN_WRITER_PROBE = """
import inspect, pickle, sys
from pathlib import Path
import crane_sim.io.figure_writer as writer
from matplotlib.artist import Artist, kwdoc
from matplotlib.lines import Line2D

results = pickle.loads(Path(sys.argv[1]).read_bytes())
with writer.drawing_ready() as ready:  # its helper forked and every process's fonts loaded
    writer.write_figures(results, Path(sys.argv[2]), **ready)
line = Line2D([0, 1], [0, 1])
line.set(lw=3.5, color="red")  # set still takes properties and their aliases


class Later(Artist):  # an artist made after the import gets its generated help again
    def set_tilt(self, tilt):
        pass


print(line.get_linewidth(), "linewidth" in inspect.signature(Line2D.set).parameters,
      "tilt" in inspect.signature(Later.set).parameters, "linewidth" in kwdoc(Line2D))
"""


def test_the_command_lines_lean_figure_writer_draws_the_same_bytes(
    closed_loop: Results, tmp_path: Path
) -> None:
    """crane_sim.io.figure_writer, imported fresh and readied (as the command line's forked writer
    does: its helper forked and the fonts loaded before the results come), skips the generated help
    of matplotlib's Artist.set and draws every figure to the byte as crane_sim.io.plots does in
    one process whose matplotlib was imported as it is."""
    import pickle
    import subprocess
    import sys

    sent = closed_loop.arrays_only()  # what the command line sends its writers
    (tmp_path / "results.pickle").write_bytes(pickle.dumps(sent))
    probe = [sys.executable, "-c", LEAN_WRITER_PROBE, str(tmp_path / "results.pickle")]
    found = subprocess.run(
        [*probe, str(tmp_path / "lean")], capture_output=True, text=True, check=True
    ).stdout.split()
    assert found == ["3.5", "False", "True", "True"]  # skipped while importing, restored after
    paths = plots.write_figures(pickle.loads(pickle.dumps(sent)), tmp_path / "full")
    assert len(paths) == len(OPEN_LOOP_FIGURES + CLOSED_LOOP_FIGURES)
    for path in paths:
        assert (tmp_path / "lean" / "figures" / path.name).read_bytes() == path.read_bytes(), path


def test_figures_are_taken_one_at_a_time_by_the_processes_that_draw_them(tmp_path: Path) -> None:
    """Tickets: every index once, in the issued order, between two forked takers (each takes the
    next when it is free) and the issuer; None for all once every write end is closed."""
    tickets = Tickets()
    takers = [ForkedWriter("test_outputs", "take_slowly", tickets=tickets) for _ in range(2)]
    for taker in takers:
        taker.check_import()
        taker.send({}, tmp_path)
    time.sleep(0.2)  # both wait for tickets now
    tickets.issue(list(range(40, 0, -1)))
    mine = take_slowly({}, tmp_path, tickets)  # the issuer takes too, as write_figures does
    theirs = [taker.wait() for taker in takers]
    tickets.close()
    taken = mine + theirs[0] + theirs[1]
    assert sorted(taken) == list(range(1, 41))  # each once
    assert all(part == sorted(part, reverse=True) for part in (mine, *theirs))  # in order
    assert all(theirs)  # both takers got some: none waited for another's share


def take_slowly(results: dict, folder: Path, tickets: Tickets) -> list[int]:
    """A taker of :func:`test_figures_are_taken_one_at_a_time...` (5 ms per item)."""
    tickets.forked()
    taken = []
    while (k := tickets.take()) is not None:
        taken.append(k)
        time.sleep(0.005)
    return taken


def test_gain_study(results: Results, closed_loop: Results, tmp_path: Path) -> None:
    cases = [("β = 10", closed_loop), ("β = 30", closed_loop)]
    check_png(plots.write_gain_study(cases, tmp_path, "fig7_gain_study"))
    check_png(plots.write_gain_study(cases, tmp_path, "fig10_ex", components=("ex",)))
    with pytest.raises(ValueError, match="open loop"):
        plots.write_gain_study([("open", results)], tmp_path, "bad")


def test_recording_entities(results: Results, recording: Path) -> None:
    assert recording == recording.parent / "recording.rrd" and recording.stat().st_size > 0
    recorded = rerun_log.recorded_entity_paths(recording)
    expected = set(rerun_log.entity_paths(results))
    assert expected <= recorded, expected - recorded
    assert {"rope", "load/path", "reference/path", "plots/q/phi", "plots/u/M_b"} <= recorded
    assert any(p.startswith("crane/rotary_crane/visual_geometries/load") for p in recorded)
    assert not any(p.startswith("plots/error") for p in recorded)  # open loop: no errors
    reader = RrdReader(recording)
    assert [r.application_id for r in reader.recordings()] == [rerun_log.APPLICATION_ID]
    assert len(reader.blueprints()) == 1


def test_recording_series_roundtrip(results: Results, recording: Path) -> None:
    """One series has every sample on sim_time; scalars are float64, so phi comes back exactly."""
    t, phi = rerun_log.read_scalar_series(recording, "plots/q/phi")
    assert t.size == results.t.size == 2001
    np.testing.assert_allclose(t, results.t, rtol=0, atol=1e-9)
    assert abs(phi[-1] - results["phi"][-1]) <= 1e-9
    np.testing.assert_array_equal(phi, results["phi"])
    _, tension = rerun_log.read_scalar_series(recording, "plots/tension")
    np.testing.assert_array_equal(tension, results["tension"])


def _rotation(xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = xyzw / np.linalg.norm(xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _joint_transforms_at(
    recording: Path, t: float
) -> dict[str, tuple[str, str, np.ndarray, np.ndarray]]:
    """joint -> (parent frame, child frame, rotation, translation) logged at sim_time t."""
    out = {}
    for chunk in RrdReader(recording).stream():
        joint = chunk.entity_path.removeprefix("/crane/joints/")
        if joint not in JOINT_CHAIN:
            continue
        batch = chunk.to_record_batch()
        nanos = batch.column(rerun_log.TIMELINE).cast("int64").to_numpy()
        (rows,) = np.nonzero(nanos == round(t * 1e9))
        if rows.size:
            row = batch.slice(int(rows[-1]), 1).to_pylist()[0]
            out[joint] = (
                row["Transform3D:parent_frame"][0],
                row["Transform3D:child_frame"][0],
                _rotation(np.array(row["Transform3D:quaternion"][0])),
                np.array(row["Transform3D:translation"][0]),
            )
    return out


def test_recording_joints_place_the_load(results: Results, recording: Path) -> None:
    """The recorded URDF joint transforms, chained tower -> load, put the load at (x, y, z) (eq. 2.7).

    Checked where the rope swings most (both θ1 and θ2 non-zero, so the signs of the URDF's -x and
    -y swing axes matter) and at the end of the maneuver.
    """
    swing = int(np.argmax(np.abs(results["theta1"]) + np.abs(results["theta2"])))
    assert min(abs(results["theta1"][swing]), abs(results["theta2"][swing])) > 1e-3
    for k in (swing, -1):
        transforms = _joint_transforms_at(recording, results.t[k])
        assert [transforms[j][:2] for j in JOINT_CHAIN] == [
            ("tower", "bridge"),
            ("bridge", "trolley"),
            ("trolley", "rope_swing1"),
            ("rope_swing1", "rope_swing2"),
            ("rope_swing2", "load"),
        ]
        rotation, position = np.eye(3), np.zeros(3)
        for joint in JOINT_CHAIN:
            _, _, rot, trans = transforms[joint]
            position = position + rotation @ trans
            rotation = rotation @ rot
        load = np.array([results[c][k] for c in ("x", "y", "z")])
        np.testing.assert_allclose(position, load, rtol=0, atol=FLOAT32_ABS_M)


def test_recording_closed_loop(closed_loop: Results, tmp_path: Path) -> None:
    path = rerun_log.write_recording(closed_loop, tmp_path)
    recorded = rerun_log.recorded_entity_paths(path)
    for name in ("ex", "ey", "ez"):
        assert f"plots/error/{name}" in recorded
    assert "plots/u/M_b/feedforward" in recorded
    _, ez = rerun_log.read_scalar_series(path, "plots/error/ez")
    np.testing.assert_array_equal(ez, closed_loop["ez"])


def test_recording_write_time(results: Results, tmp_path: Path) -> None:
    """Loose guard only: the columnar write of 2001 samples is far below this bound."""
    assert results.t.size == 2001
    start = time.perf_counter()
    rerun_log.write_recording(results, tmp_path)
    assert time.perf_counter() - start < 2.0


def test_spawn_without_display(
    results: Results, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(rerun_log.sys, "platform", "linux")
    path = rerun_log.write_recording(results, tmp_path, spawn=True)
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0].lower()
    assert lines[0].endswith(rerun_log.open_hint(path))
    assert rerun_log.open_hint(path) == f"rerun {path}"


def test_spawn_with_display_starts_viewer(
    results: Results, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    calls: list[list[str]] = []
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(rerun_log.subprocess, "Popen", lambda args, **_: calls.append(args))
    path = rerun_log.write_recording(results, tmp_path, spawn=True)
    assert calls == [[rerun_log.sys.executable, "-m", "rerun_cli", str(path)]]
    assert capsys.readouterr().out == ""


def test_spawn_failure_prints_hint(
    results: Results, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    def broken(*_: object, **__: object) -> None:
        raise OSError("no viewer")

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(rerun_log.subprocess, "Popen", broken)
    path = rerun_log.write_recording(results, tmp_path, spawn=True)
    assert capsys.readouterr().out.strip().endswith(rerun_log.open_hint(path))


@pytest.fixture(scope="module")
def windy() -> Results:
    """Maneuver 2 under hybrid control with the sin² gust along −X (section 6.3, Figs. 8-9)."""
    return run(crane_sim.load_scenario("wind_gust"))


def test_wind_force_is_the_scenario_gust_at_the_samples(
    windy: Results, results: Results, tmp_path: Path
) -> None:
    force = wind_force(windy)
    assert force.shape == (3, windy.t.size)
    at = {t: np.argmin(np.abs(windy.t - t)) for t in (4.0, 7.5, 10.0, 16.0)}
    # F = 100 sin²(π (t − 5) / 10) N along −X, zero outside [5, 15] s
    assert force[:, at[10.0]] == pytest.approx([-100.0, 0.0, 0.0], abs=1e-9)
    assert force[0, at[7.5]] == pytest.approx(-50.0, abs=1e-9)
    assert force[:, at[4.0]] == pytest.approx([0.0, 0.0, 0.0]) == force[:, at[16.0]]
    assert wind_force(results) is None  # no [plant] wind
    paths = plots.write_figures(windy, tmp_path)
    assert "fig8_wind.png" in [p.name for p in paths]
    check_png(tmp_path / "figures" / "fig8_wind.png")


def test_figures_have_no_title_unless_asked_and_can_be_vector(
    results: Results, tmp_path: Path
) -> None:
    plain = plots.write_figures(results, tmp_path / "plain", file_format="svg")
    assert {p.suffix for p in plain} == {".svg"}
    motion = (tmp_path / "plain" / "figures" / "fig5_motion.svg").read_text()
    assert "Fig. 5" not in motion and "maneuver1_cylindrical" not in motion
    titled = plots.write_figures(results, tmp_path / "titled", titles=True, file_format="pdf")
    assert {p.suffix for p in titled} == {".pdf"}
    assert titled[0].read_bytes()[:5] == b"%PDF-"
    with pytest.raises(
        crane_sim.errors.ScenarioError, match="figure format = 'jpeg' is not allowed"
    ):
        plots.FigureOptions(file_format="jpeg")


def test_a_limit_is_drawn_where_it_matters() -> None:
    """Fig. 5 regression: the URDF's 100 kN·m default squashed a 300 N·m torque to a flat line."""
    panel = plots.Panel("M_b [N·m]", (plots.Curve(np.array([-120.0, 300.0])),))
    far = {"limit": 1e5, "source": "urdf"}
    assert plots._with_limit(panel, far, 1.0).levels == ()
    near = {"limit": 400.0, "source": "urdf"}  # within LIMIT_VIEW = 1.5 of the 300 N·m peak
    assert plots._with_limit(panel, near, 1.0).levels == (400.0, -400.0)
    given = {"limit": 1e5, "source": "scenario"}  # asked for: drawn however far
    assert plots._with_limit(panel, given, 1.0).levels == (1e5, -1e5)
    assert plots._with_limit(panel, None, 1.0) is panel


def test_a_gain_study_marks_the_run_that_stops(closed_loop: Results, tmp_path: Path) -> None:
    from crane_sim.runner import StoppedRunError

    literal = crane_sim.load_scenario("perturbed_offset_damping_literal")
    with pytest.raises(StoppedRunError) as stop:
        run(literal.with_overrides(**{"control.beta": 3000.0}))
    stopped = stop.value.results
    assert plots._stopped(stopped) and not plots._stopped(closed_loop)
    cases = [("β = 10", closed_loop), ("β = 3000", stopped)]
    path = plots.write_gain_study(
        cases, tmp_path, "study", options=plots.FigureOptions(file_format="svg")
    )
    text = path.read_text()
    assert path.name == "study.svg" and "run stops (unstable)" in text and "β = 3000" in text


def _column_at(recording: Path, entity: str, column: str, t: float) -> np.ndarray:
    """The value of ``column`` logged on ``entity`` at sim_time ``t`` (rerun.chunk API)."""
    for chunk in RrdReader(recording).stream():
        if chunk.entity_path != "/" + entity:
            continue
        batch = chunk.to_record_batch()
        if column not in batch.schema.names or rerun_log.TIMELINE not in batch.schema.names:
            continue
        nanos = batch.column(rerun_log.TIMELINE).cast("int64").to_numpy()
        k = np.flatnonzero(nanos == round(t * 1e9))
        if k.size:
            return np.asarray(batch.column(column).to_pylist()[k[0]])
    raise KeyError((entity, column, t))


def test_recording_of_a_windy_closed_loop(windy: Results, tmp_path: Path) -> None:
    """The wind arrow on the load, commanded vs feedforward inputs, the errors, the reference."""
    recording = rerun_log.write_recording(windy, tmp_path)
    recorded = rerun_log.recorded_entity_paths(recording)
    assert {"load/wind", "reference/point", "plots/wind/F_x", "plots/error/ex",
            "plots/u/M_b", "plots/u/M_b/feedforward"} <= recorded  # fmt: skip
    assert "plots/wind/F_y" not in recorded  # the gust acts along −X only
    k = int(np.argmin(np.abs(windy.t - 10.0)))  # the gust's peak, 100 N
    vector = _column_at(recording, "load/wind", "Arrows3D:vectors", windy.t[k])
    np.testing.assert_allclose(vector[0], [-rerun_log.WIND_ARROW_M, 0.0, 0.0], atol=1e-6)
    origin = _column_at(recording, "load/wind", "Arrows3D:origins", windy.t[k])
    load = [windy["x"][k], windy["y"][k], windy["z"][k]]
    np.testing.assert_allclose(origin[0], load, atol=1e-5)  # float32 in Rerun
    _, feedforward = rerun_log.read_scalar_series(recording, "plots/u/F/feedforward")
    np.testing.assert_array_equal(feedforward, windy["F_ff"])
    _, fx = rerun_log.read_scalar_series(recording, "plots/wind/F_x")
    assert fx[k] == pytest.approx(-100.0, abs=1e-9)


def test_rope_is_coloured_by_its_tension(results: Results, recording: Path) -> None:
    colors = rerun_log.tension_colors(np.array([900.0, 1000.0, np.nan, 950.0]))
    assert colors.tolist() == [[40, 110, 240], [235, 50, 35], [160, 160, 160], [138, 80, 138]]
    hot = int(np.argmax(results["tension"]))
    logged = _column_at(recording, "rope", "LineStrips3D:colors", results.t[hot])
    assert int(logged[0]) == 0xEB3223FF  # rgba of the largest tension
