"""Paths of the user's own: waypoints (profile or timed) and tables, C⁴ with exact derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from crane_sim.plan.paths import LinePath, RestToRestProfile, TrajectoryError, make_path
from crane_sim.plan.splines import TablePath, TimedSpline, WaypointPath, fit_table

POINTS = ((5.0, 0.0, -5.0), (3.0, 3.5, -4.0), (-1.0, 4.0, -3.0), (-2.0, 2.0, -2.0))


def numeric_derivative(path, t: np.ndarray, order: int, h: float = 1e-4) -> np.ndarray:
    """Central difference of derivative ``order - 1`` (4th-order accurate stencil)."""
    lower = order - 1
    f = [path.reference(t + k * h)[lower] for k in (-2, -1, 1, 2)]
    return (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)


def test_two_waypoints_are_the_line_of_eq_6_1() -> None:
    profile = RestToRestProfile(12.0, 3.0)
    waypoints = WaypointPath(points=POINTS[::3], profile=profile)
    line = LinePath(start=POINTS[0], target=POINTS[3], profile=profile)
    t = np.linspace(-1.0, 13.0, 701)
    np.testing.assert_allclose(waypoints.reference(t), line.reference(t), atol=1e-12)
    np.testing.assert_allclose(waypoints.passing_times(), line.passing_times(), atol=1e-12)
    assert line.passing_times().tolist() == [0.0, 12.0]


def test_two_timed_points_are_the_rest_to_rest_polynomial_of_degree_9() -> None:
    path = TimedSpline(points=POINTS[::3], times=(0.0, 8.0))
    t = np.linspace(0.0, 8.0, 81)
    x = t / 8.0
    s = [
        126 * x**5 - 420 * x**6 + 540 * x**7 - 315 * x**8 + 70 * x**9,
        (630 * x**4 - 2520 * x**5 + 3780 * x**6 - 2520 * x**7 + 630 * x**8) / 8.0,
    ]
    delta = np.subtract(POINTS[3], POINTS[0])[:, None]
    ref = path.reference(t)
    np.testing.assert_allclose(ref[0], np.array(POINTS[0])[:, None] + delta * s[0], atol=1e-11)
    np.testing.assert_allclose(ref[1], delta * s[1], atol=1e-11)


@pytest.mark.parametrize(
    "path",
    [
        WaypointPath(points=POINTS, profile=RestToRestProfile(15.0, 4.0)),
        TimedSpline(points=POINTS, times=(0.0, 3.0, 9.0, 14.0)),
    ],
    ids=["profile", "timed"],
)
def test_waypoint_paths_pass_every_point_at_rest_at_both_ends_with_exact_derivatives(path) -> None:
    np.testing.assert_allclose(path.reference(path.passing_times())[0].T, POINTS, atol=1e-9)
    ends = path.reference(np.array([0.0, path.duration]))
    np.testing.assert_allclose(ends[1:], 0.0, atol=1e-12)
    t = np.linspace(0.3, path.duration - 0.3, 57)
    for order in range(1, 5):
        exact = path.reference(t)[order]
        scale = np.abs(exact).max()
        np.testing.assert_allclose(numeric_derivative(path, t, order), exact, atol=1e-6 * scale)


def test_waypoint_path_is_c4_across_its_knots() -> None:
    """γ⁗ (and so u) has no jump where the geometric spline's pieces meet."""
    path = WaypointPath(points=POINTS, profile=RestToRestProfile(15.0, 4.0))
    knots = path.passing_times()[1:-1]
    eps = 1e-7
    left, right = path.reference(knots - eps)[4], path.reference(knots + eps)[4]
    assert np.abs(right - left).max() < 1e-4 * np.abs(path.reference(knots)[4]).max()


def test_with_duration_keeps_the_shape() -> None:
    path = WaypointPath(points=POINTS, profile=RestToRestProfile(15.0, 4.0))
    faster = path.with_duration(10.0)
    assert faster.profile.accel_time == pytest.approx(4.0 * 10.0 / 15.0)
    np.testing.assert_allclose(
        faster.reference(np.linspace(0, 10, 11))[0], path.reference(np.linspace(0, 15, 11))[0]
    )
    timed = TimedSpline(points=POINTS, times=(0.0, 3.0, 9.0, 14.0)).with_duration(7.0)
    assert timed.times == pytest.approx((0.0, 1.5, 4.5, 7.0))


def test_table_fit_reproduces_a_spline_sampled_at_its_nodes_and_reports_noise() -> None:
    source = TimedSpline(points=POINTS, times=(0.0, 4.0, 8.0, 12.0))
    t = np.linspace(0.0, 12.0, 241)
    rows = source.reference(t)[0].T
    exact = fit_table(t, rows, node_spacing=4.0)
    assert isinstance(exact, TablePath) and exact.kind == "table"
    assert exact.max_residual < 1e-9
    np.testing.assert_allclose(exact.points, POINTS, atol=1e-9)
    noisy_rows = rows + np.random.default_rng(3).normal(0.0, 1e-3, rows.shape) * [1, 1, 0]
    noisy_rows[[0, -1]] = rows[[0, -1]]
    noisy = fit_table(t, noisy_rows, node_spacing=1.0)
    assert 5e-4 < noisy.rms_residual < 2e-3  # about the noise, not more
    np.testing.assert_allclose(noisy.reference(np.array([0.0, 12.0]))[0].T, rows[[0, -1]])
    np.testing.assert_allclose(noisy.reference(np.array([0.0, 12.0]))[1:], 0.0, atol=1e-12)


def test_a_sparse_uneven_table_is_interpolated_at_its_rows_not_left_free_between_them() -> None:
    """Six rows at uneven times, nodes asked every second: evenly spread nodes between the rows
    fitted them to 1e-14 and swung 7.6 m away in between; nodes at the rows give the source."""
    times = (0.0, 1.5, 4.0, 9.0, 11.0, 18.0)
    points = ((6.0, 0.0, -4.0), (6.0, 0.12, -3.97), (5.94, 0.84, -3.82), (4.95, 3.39, -3.25),
              (4.16, 4.33, -2.99), (2.17, 5.59, -2.5))  # fmt: skip
    source = TimedSpline(points=points, times=times)
    fitted = fit_table(times, points, node_spacing=1.0)
    assert fitted.times == times
    t = np.linspace(0.0, 18.0, 1801)
    np.testing.assert_allclose(fitted.reference(t), source.reference(t), atol=1e-8)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"points": [POINTS[0]]}, "at least 2 points"),
        ({"points": [POINTS[0], (1.0, 1.0, 0.5)]}, "trajectory.points[1] must lie strictly below"),
        ({"points": [POINTS[0], POINTS[0]]}, "repeats the point before it"),
        ({"points": POINTS[:2], "times": [0.0, 0.0]}, "must increase strictly"),
        ({"points": POINTS[:2], "times": [1.0, 2.0]}, "must start at 0 s"),
        ({"points": POINTS[:2], "times": [0.0]}, "one time per point"),
    ],
)
def test_bad_waypoints_name_the_key(kwargs: dict, message: str) -> None:
    with pytest.raises(TrajectoryError, match=message.replace("[", r"\[").replace("]", r"\]")):
        make_path("waypoints", POINTS[0], POINTS[-1], 10.0, 2.0, **kwargs)


# --------------------------------------------------------------------------------------------------
# in scenarios
# --------------------------------------------------------------------------------------------------

WAYPOINTS_SCENARIO = """
[trajectory]
kind = "waypoints"
points = [[5.0, 0.0, -5.0], [3.0, 3.5, -4.0], [-1.0, 4.0, -3.0], [-2.0, 2.0, -2.0]]
duration = 20.0
accel_time = 5.0
[solver]
method = "bdf4"
dt = 0.02
"""


def _scenario(tmp_path, text: str):
    from crane_sim.io.scenario import load_scenario

    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def test_a_waypoint_scenario_runs_through_its_points(tmp_path) -> None:
    import crane_sim

    scenario = _scenario(tmp_path, WAYPOINTS_SCENARIO)
    assert scenario.trajectory.start == POINTS[0] and scenario.trajectory.target == POINTS[-1]
    results = crane_sim.run(scenario)
    assert results.summary["path"]["waypoints"] == [list(p) for p in POINTS]
    load = np.vstack([results["x"], results["y"], results["z"]])
    passing = scenario.trajectory.path().passing_times()
    for point, time in zip(POINTS, passing, strict=True):  # the load passes every waypoint
        np.testing.assert_allclose(
            [np.interp(time, results.t, row) for row in load], point, atol=2e-3
        )
    assert (
        np.abs(load - np.vstack([results["x_ref"], results["y_ref"], results["z_ref"]])).max()
        < 1e-9
    )
    # u is continuous (C⁴ path): no step between samples larger than the smooth variation allows
    assert np.abs(np.diff(results["F"])).max() < 0.05 * np.abs(results["F"]).max()


def test_a_table_scenario_reads_its_csv_file_and_reports_the_fit(tmp_path) -> None:
    import crane_sim

    source = TimedSpline(points=POINTS, times=(0.0, 5.0, 10.0, 15.0))
    t = np.linspace(0.0, 15.0, 151)
    rows = np.column_stack([t, source.reference(t)[0].T])
    (tmp_path / "data").mkdir()
    np.savetxt(tmp_path / "data" / "path.csv", rows, delimiter=",", header="t,x,y,z", comments="")
    text = '[trajectory]\nkind = "table"\nfile = "data/path.csv"\nnode_spacing = 5.0\n'
    text += '[solver]\nmethod = "flat"\ndt = 0.05\n'
    scenario = _scenario(tmp_path, text)
    assert scenario.trajectory.duration == 15.0
    assert scenario.to_dict()["trajectory"]["file"] == str(tmp_path / "data" / "path.csv")
    results = crane_sim.run(scenario)
    assert results.summary["path"]["fit_max_residual_m"] < 1e-9


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('kind = "waypoints"\npoints = [[5.0, 0.0, -5.0], [1.0, 3.0, -4.0]]\nstart = [1.0, 1.0, -1.0]',
         "trajectory.start is not used with trajectory.kind = 'waypoints'"),
        ('kind = "waypoints"\npoints = [[5.0, 0.0, -5.0], [1.0, 3.0, -4.0]]\ntimes = [0, 5]\nduration = 5',
         "trajectory.duration is not used with trajectory.times"),
        ('kind = "table"\npoints = [[5.0, 0.0, -5.0], [1.0, 3.0, -4.0]]',
         'kind = "table" needs trajectory.times and trajectory.points, or trajectory.file'),
        ('kind = "table"\nfile = "missing.csv"', "trajectory.file = 'missing.csv': file not found"),
        # issue 10: /dev/null was 'file not found'; a bad header named the file twice
        ('kind = "table"\nfile = "/dev/null"', "trajectory.file: /dev/null is a character device, not a CSV"),
        ('kind = "table"\nfile = "short.csv"', r"case.toml: trajectory.file = \S*short.csv: the header must name the columns t, x, y, z; missing z .header: t, x, y.$"),
        ('kind = "line"\npoints = [[5.0, 0.0, -5.0]]', "trajectory.points is not used"),
    ],
)  # fmt: skip
def test_bad_trajectory_tables_name_the_key(tmp_path, table: str, message: str) -> None:
    from crane_sim.errors import ScenarioError

    (tmp_path / "short.csv").write_text("t,x,y\n0,1,2\n")
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[")):
        _scenario(tmp_path, f"[trajectory]\n{table}\n")
