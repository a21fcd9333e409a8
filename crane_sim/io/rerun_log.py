"""Rerun recording of a run: the crane's URDF animated by the computed joints, rope, paths, plots.

``write_recording(results, folder)`` writes ``folder / "recording.rrd"`` (Rerun 0.41 format) through
its own ``rr.RecordingStream`` (application id ``crane_sim``); the global and thread-local
recordings are never touched. Open the file with ``rerun folder/recording.rrd``.

All time-varying data is on ONE timeline, ``sim_time`` (a duration timeline, seconds of simulated
time, stored in ns), and is logged columnar with ``send_columns`` (one call per entity). Entity
paths (``ENTITY_PATHS``; ``{joint}`` / ``{name}`` are filled in per coordinate):

=================================  ==========================================================
``crane/<robot>/...``              URDF visual geometry (rerun's own URDF support, ``UrdfTree``),
                                   static; ``visual_geometries/<link>/visual_<k>`` per shape
``crane/world``                    static identity transform viewer root ``tf#/`` -> the URDF's
                                   root link (the rotary crane's ``tower``; the URDF's world frame)
``crane/joints/{joint}``           Transform3D per URDF joint (rotary crane: phi, s, theta1,
                                   theta2, l), from ``UrdfJoint.compute_transform_columns`` of
                                   the computed values
``rope``                           line strip suspension point -> load (x, y, z), coloured by
                                   the rope tension (blue: its least, red: its largest)
``load/path``                      static line strip of the actual load path (x, y, z)
``load/wind``                      runs with wind: an arrow from the load along the force on it,
                                   WIND_ARROW_M m long at the force's peak (see ``plots/wind``)
``reference/point``                the reference load position γ_d(t) (closed loop: the error
                                   e is the step from it to the load)
``reference/path``                 static line strip of the reference path (x_ref, y_ref, z_ref)
``reference/waypoints``            static points: the path's waypoints (start and target included)
``plots/q/{name}``                 scalars of the coordinates by joint name [rad, m]
``plots/u/{name}``                 scalars of the inputs by name (rotary: M_b, F, M_w); closed
                                   loop: the commanded input, in one view with
``plots/u/{name}/feedforward``     closed loop only: <input>_ff (grey)
``plots/tension``                  rope tension [N]
``plots/error/{name}``             closed loop only: ex, ey, ez [m], one view
``plots/wind/{name}``              runs with wind: F_x, F_y, F_z [N] on the load (the axes it
                                   acts along)
=================================  ==========================================================

The joint transforms and geometry are float32 inside Rerun (its Transform3D / shape components);
the scalars are float64, so ``plots/q/phi`` holds ``results["phi"]`` exactly. A default blueprint
(3D view beside tabs of time-series views, its grid on the ground: the lowest point of the URDF's
visual geometry) is stored in the file with the data.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader
from rerun.urdf import UrdfTree

from crane_sim.io.results import Results
from crane_sim.io.wind_series import wind_force
from crane_sim.model.urdf import read_urdf

__all__ = [
    "APPLICATION_ID",
    "ENTITY_PATHS",
    "RECORDING_FILE",
    "TIMELINE",
    "entity_paths",
    "open_hint",
    "open_viewer",
    "read_scalar_series",
    "recorded_entity_paths",
    "tension_colors",
    "write_recording",
]

APPLICATION_ID = "crane_sim"
RECORDING_FILE = "recording.rrd"
TIMELINE = "sim_time"
VIEWER_ROOT_FRAME = "tf#/"
"""Rerun's implicit frame of the entity root ``/``, where rope and paths live."""

ENTITY_PATHS = {
    "geometry": "crane",
    "world": "crane/world",
    "joint": "crane/joints/{joint}",
    "rope": "rope",
    "load_path": "load/path",
    "wind": "load/wind",
    "reference_point": "reference/point",
    "reference_path": "reference/path",
    "waypoints": "reference/waypoints",
    "q": "plots/q/{name}",
    "u": "plots/u/{name}",
    "u_ff": "plots/u/{name}/feedforward",
    "tension": "plots/tension",
    "error": "plots/error/{name}",
    "wind_force": "plots/wind/{name}",
}
"""Entity path (templates) of everything the recording holds; see the module docstring."""

_SYMBOLS = {"phi": "φ", "theta1": "θ1", "theta2": "θ2"}
"""Legend symbols of the paper's coordinates; other names are shown as they are."""
ERROR_SERIES = {"ex": "e_x [m]", "ey": "e_y [m]", "ez": "e_z [m]"}

_ROPE_STYLE = rr.LineStrips3D.from_fields(radii=0.025)
_TENSION_COLORS = (np.array([40, 110, 240]), np.array([235, 50, 35]))
"""Rope colour at the run's least and largest tension (linear in between; grey where unknown)."""
_FEEDFORWARD_COLOR = [150, 150, 150]
WIND_ARROW_M = 2.0
"""Length [m] of the wind arrow at the force's peak (the arrow shows direction and profile)."""
_WIND_LABELS = ("F_x [N]", "F_y [N]", "F_z [N]")
# The reference is drawn wider than the actual path, so both stay visible where they coincide.
_PATH_STYLES = {"load_path": ([240, 130, 20], 0.015), "reference_path": ([40, 120, 230], 0.04)}


def open_hint(path: str | Path) -> str:
    """Shell command that opens a recording in the Rerun viewer, e.g. ``rerun out/recording.rrd``."""
    return f"rerun {shlex.quote(str(path))}"


def _labels(results: Results) -> tuple[dict[str, str], dict[str, str]]:
    """Legend names with units of the coordinates and the inputs, from the model's description."""
    crane = results.summary["crane"]
    q = {n: f"{_SYMBOLS.get(n, n)} [{c['unit']}]" for n, c in crane["coordinates"].items()}
    u = {n: f"{n} [{i['unit'].replace(' ', '·')}]" for n, i in crane["inputs"].items()}
    return q, u


def _series(results: Results) -> list[tuple[str, str, np.ndarray]]:
    """(entity path, legend name, values) of every scalar series of this run.

    The feedforward inputs and the load errors of a closed-loop run are included when present.
    """
    cols = results.columns
    q_labels, u_labels = _labels(results)
    out = [(ENTITY_PATHS["q"].format(name=n), lab, cols[n]) for n, lab in q_labels.items()]
    out += [
        (
            ENTITY_PATHS["u"].format(name=n),
            f"{lab} commanded" if f"{n}_ff" in cols else lab,
            cols[n],
        )
        for n, lab in u_labels.items()
    ]
    out.append((ENTITY_PATHS["tension"], "tension [N]", cols["tension"]))
    out += [
        (ENTITY_PATHS["u_ff"].format(name=n), f"{lab} feedforward", cols[f"{n}_ff"])
        for n, lab in u_labels.items()
        if f"{n}_ff" in cols
    ]
    out += [
        (ENTITY_PATHS["error"].format(name=n), lab, cols[n])
        for n, lab in ERROR_SERIES.items()
        if n in cols
    ]
    force = wind_force(results)
    if force is not None:
        out += [
            (ENTITY_PATHS["wind_force"].format(name=label.split()[0]), label, force[k])
            for k, label in enumerate(_WIND_LABELS)
            if np.any(force[k] != 0.0)
        ]
    return out


def _urdf_path(results: Results) -> Path:
    return Path(results.summary["crane"]["urdf"])


def entity_paths(results: Results) -> list[str]:
    """Entity paths ``write_recording`` logs for these results (URDF geometry under ``crane/``)."""
    joints = [j.name for j in UrdfTree.from_file_path(_urdf_path(results)).joints()]
    keys = ["world", "rope", "load_path", "reference_path", "reference_point", "waypoints"]
    keys += ["wind"] if wind_force(results) is not None else []
    fixed = [ENTITY_PATHS[k] for k in keys]
    return [
        *fixed,
        *(ENTITY_PATHS["joint"].format(joint=j) for j in joints),
        *(path for path, _, _ in _series(results)),
    ]


def _time_column(t: np.ndarray) -> rr.TimeColumn:
    # Rounded to whole ns: TimeColumn's float path truncates, which would turn 0.29 s into 289999999 ns.
    nanos = np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
    return rr.TimeColumn(TIMELINE, duration=nanos.astype("timedelta64[ns]"))


def _log_crane(rec: rr.RecordingStream, results: Results, times: rr.TimeColumn) -> None:
    """URDF geometry (static) and one animated transform per joint, mapped by joint name."""
    tree = UrdfTree.from_file_path(_urdf_path(results), entity_path_prefix=ENTITY_PATHS["geometry"])
    # Geometry only: the joints' zero-value transforms would otherwise sit on a static entity
    # beside the animated ones below, two sources for the same frame.
    rec.send_chunks(tree.stream(include_joint_transforms=False))
    root = tree.root_link().name
    rec.log(
        ENTITY_PATHS["world"],
        rr.Transform3D(parent_frame=VIEWER_ROOT_FRAME, child_frame=root),
        static=True,
    )
    for joint in tree.joints():
        path = ENTITY_PATHS["joint"].format(joint=joint.name)
        if joint.joint_type == "fixed":
            rec.log(path, joint.compute_transform(0.0), static=True)
            continue
        if joint.name not in results.columns:
            raise ValueError(f"URDF joint {joint.name!r} has no results column of that name")
        # clamp=False: show the computed motion as it is, even beyond the URDF's nominal limits.
        values = results[joint.name].tolist()
        rec.send_columns(path, [times], joint.compute_transform_columns(values, clamp=False))


def _log_paths(rec: rr.RecordingStream, results: Results, times: rr.TimeColumn) -> None:
    """Rope per time point (suspension point -> load) and the static actual and reference paths."""
    load = np.column_stack([results["x"], results["y"], results["z"]])
    reference = np.column_stack([results["x_ref"], results["y_ref"], results["z_ref"]])
    suspension = np.asarray(results.extra["suspension"]).T  # from the run's kinematics
    rope = np.stack([suspension, load], axis=1)  # (N, 2, 3): one two-point strip per time
    rec.log(ENTITY_PATHS["rope"], _ROPE_STYLE, static=True)
    colors = tension_colors(results["tension"])
    rec.send_columns(
        ENTITY_PATHS["rope"], [times], rr.LineStrips3D.columns(strips=rope, colors=colors)
    )
    rec.log(ENTITY_PATHS["reference_point"], rr.Points3D.from_fields(radii=0.06,
            colors=[_PATH_STYLES["reference_path"][0]]), static=True)  # fmt: skip
    rec.send_columns(
        ENTITY_PATHS["reference_point"], [times], rr.Points3D.columns(positions=reference)
    )
    force = wind_force(results)
    if force is not None:
        peak = float(np.abs(force).max())
        scale = WIND_ARROW_M / peak if peak > 0 else 0.0
        rec.log(ENTITY_PATHS["wind"], rr.Arrows3D.from_fields(radii=0.03,
                colors=[[90, 200, 90]], labels=["wind"]), static=True)  # fmt: skip
        arrows = rr.Arrows3D.columns(origins=load, vectors=force.T * scale)
        rec.send_columns(ENTITY_PATHS["wind"], [times], arrows)
    for key, points in (("load_path", load), ("reference_path", reference)):
        color, radius = _PATH_STYLES[key]
        strip = rr.LineStrips3D([points], radii=radius, colors=[color])
        rec.log(ENTITY_PATHS[key], strip, static=True)
    waypoints = (results.summary.get("path") or {}).get("waypoints") or reference[[0, -1]]
    marks = rr.Points3D(np.asarray(waypoints, dtype=float), radii=0.08, colors=[[150, 60, 200]])
    rec.log(ENTITY_PATHS["waypoints"], marks, static=True)


def tension_colors(tension: np.ndarray) -> np.ndarray:
    """RGB (N, 3) uint8 of the rope at each sample: blue at the least tension of the run, red at
    the largest, linear in between; grey where the tension is unknown (a stopped run's last row)."""
    tension = np.asarray(tension, dtype=float)
    finite = np.isfinite(tension)
    out = np.full((tension.size, 3), 160, dtype=np.uint8)
    if finite.any():
        low, high = tension[finite].min(), tension[finite].max()
        share = (tension[finite] - low) / (high - low) if high > low else np.zeros(finite.sum())
        cold, hot = _TENSION_COLORS
        out[finite] = np.rint(cold + share[:, None] * (hot - cold)).astype(np.uint8)
    return out


def _log_series(rec: rr.RecordingStream, results: Results, times: rr.TimeColumn) -> None:
    for path, name, values in _series(results):
        style = rr.SeriesLines(names=name)
        if path.endswith("/feedforward"):
            style = rr.SeriesLines(names=name, colors=[_FEEDFORWARD_COLOR])
        rec.log(path, style, static=True)
        rec.send_columns(path, [times], rr.Scalars.columns(scalars=np.asarray(values, float)))


def _scene_view(results: Results) -> tuple[float, tuple[float, ...], tuple[float, ...]]:
    """(ground height, eye position, look target) for the 3D view, from the URDF and the paths.

    The ground is the lowest point of the URDF's visual geometry (the rotary crane's base plate at
    z = -10.2 m), else 1 m under the lowest load position; the eye looks at the middle of the
    load's reference path from the side, far enough back to see the crane.
    """
    reference = np.vstack([results["x_ref"], results["y_ref"], results["z_ref"]])
    bounds = read_urdf(_urdf_path(results)).visual_bounds
    points = reference if bounds is None else np.hstack([reference, np.array(bounds).T])
    ground = float(points[2].min() if bounds is not None else reference[2].min() - 1.0)
    target = 0.5 * (reference.min(axis=1) + reference.max(axis=1))
    size = float(np.linalg.norm(points.max(axis=1) - points.min(axis=1)))
    direction = np.array([0.8, -0.5, 0.45]) / np.linalg.norm([0.8, -0.5, 0.45])
    eye = target + max(size, 1.0) * 0.9 * direction
    return ground, tuple(eye.tolist()), tuple(target.tolist())


def _blueprint(results: Results) -> rrb.Blueprint:
    """3D scene beside tabs of time-series views (q | u | tension and errors)."""
    views = {path: rrb.TimeSeriesView(origin=path, name=name) for path, name, _ in _series(results)}
    q_tabs = [views[ENTITY_PATHS["q"].format(name=n)] for n in results.coordinate_names]
    u_tabs = [views[ENTITY_PATHS["u"].format(name=n)] for n in results.input_names]
    other = [views[ENTITY_PATHS["tension"]]]
    for group, name in (
        ("plots/error", "load error e [m]"),
        ("plots/wind", "wind on the load [N]"),
    ):
        if any(p.startswith(group) for p in views):
            other.append(rrb.TimeSeriesView(origin=group, name=name))
    ground, eye, target = _scene_view(results)
    scene = rrb.Spatial3DView(
        origin="/",
        contents=["+ /**", "- /plots/**"],
        name="crane",
        # URDF boxes and cylinders drawn solid (Rerun's default is a wireframe), the grid on the
        # ground of the URDF's geometry instead of the plane z = 0
        defaults=[
            rr.Boxes3D.from_fields(fill_mode="solid"),
            rr.Cylinders3D.from_fields(fill_mode="solid"),
        ],
        line_grid=rrb.LineGrid3D(
            visible=True, spacing=2.0, plane=rr.components.Plane3D.XY.with_distance(ground)
        ),
        eye_controls=rrb.EyeControls3D(position=eye, look_target=target, eye_up=(0.0, 0.0, 1.0)),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            scene,
            rrb.Vertical(rrb.Tabs(*q_tabs), rrb.Tabs(*u_tabs), rrb.Tabs(*other)),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )


def _display_available() -> bool:
    """A viewer window can open: always assumed off Linux, else DISPLAY or WAYLAND_DISPLAY is set."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_viewer(path: Path) -> None:
    """Open ``path`` in a detached Rerun viewer where a display exists; otherwise say how to."""
    if not _display_available():
        print(
            f"No display found (DISPLAY/WAYLAND_DISPLAY unset); open the recording later with: {open_hint(path)}"
        )
        return
    try:  # the same as `rerun path`, detached so it outlives this process
        subprocess.Popen(
            [sys.executable, "-m", "rerun_cli", str(path)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    except OSError as exc:
        print(
            f"Could not start the Rerun viewer ({exc}); open the recording with: {open_hint(path)}"
        )


def write_recording(results: Results, folder: Path, spawn: bool = False) -> Path:
    """Write ``folder / "recording.rrd"`` for ``results`` and return its path.

    Args:
        results: a run's results; ``summary["crane"]["urdf"]`` names the URDF whose joints are
            driven by the columns of the same names, ``extra["suspension"]`` holds the rope's
            suspension point (3, N).
        folder: existing output (staging) folder; nothing is written outside it.
        spawn: also open the file in the Rerun viewer, only where a display exists (otherwise one
            line says how to open it later). Never raises for a missing viewer or display.
    """
    path = Path(folder) / RECORDING_FILE
    rec = rr.RecordingStream(APPLICATION_ID, default_enabled=True)
    if not rec.is_enabled():
        raise RuntimeError("Rerun logging is disabled (RERUN=off?); no recording can be written")
    rec.save(path, default_blueprint=_blueprint(results))
    rec.send_recording_name(results.summary.get("scenario", {}).get("name", "crane_sim run"))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    times = _time_column(results.t)
    _log_crane(rec, results, times)
    _log_paths(rec, results, times)
    _log_series(rec, results, times)
    rec.flush()
    rec.disconnect()  # closes the file sink and writes the RRD footer
    if spawn:
        open_viewer(path)
    return path


def _chunks(path: Path, entities: Iterable[str]) -> Iterable[tuple[str, object]]:
    wanted = {"/" + e.strip("/") for e in entities}
    for chunk in RrdReader(path).stream():
        if chunk.entity_path in wanted:
            yield chunk.entity_path, chunk.to_record_batch()


def read_scalar_series(path: str | Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """Read one scalar series back: ``(sim_time [s], values)`` sorted by time (rerun.chunk API).

    Raises:
        KeyError: the recording has no scalars on ``entity``.
    """
    times: list[np.ndarray] = []
    values: list[np.ndarray] = []
    for _, batch in _chunks(Path(path), [entity]):
        names = batch.schema.names
        if TIMELINE not in names or "Scalars:scalars" not in names:
            continue
        nanos = batch.column(TIMELINE).cast("int64").to_numpy()
        times.append(nanos * 1e-9)
        values.append(batch.column("Scalars:scalars").flatten().to_numpy(zero_copy_only=False))
    if not times:
        raise KeyError(f"no scalars on {entity!r} in {path}")
    t, v = np.concatenate(times), np.concatenate(values)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def recorded_entity_paths(path: str | Path) -> set[str]:
    """All entity paths in a recording (without the leading slash)."""
    return {chunk.entity_path.lstrip("/") for chunk in RrdReader(Path(path)).stream()}
