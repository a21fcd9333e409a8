"""Figures of a run (the paper's Figs. 3-10), drawn headless with matplotlib, ready for a paper.

``write_figures(results, folder, options=FigureOptions())`` writes into ``folder / "figures"``
(PNG by default; ``FigureOptions(file_format="svg" | "pdf")`` for vector graphics; no title over a
figure unless ``FigureOptions(titles=True)``: a paper's caption says what a figure shows):

* ``fig3_profile.png``: the rest-to-rest reference function s(t) of eq. (6.2) and its four time
  derivatives, one panel each, with the phase joints t = τ0 and t = τ − τ0 marked;
* ``fig4_paths.png``: the reference load path, top view (x-y, start and target marked, the path of
  the rope's suspension point, a revolute first carrier's axis: the rotary crane's tower) and a 3D
  view;
* ``fig5_motion.png``: the crane's coordinates and inputs over time, by their names (the rotary
  crane: φ, s, l, θ1, θ2 and M_b, F, M_w; 4 × 2 panels, angles in degrees);
* closed-loop runs only: ``fig6_closed_loop.png`` (the feedforward columns <input>_ff and the errors
  present: actual load position against the reference, applied inputs against their feedforward
  part) and ``errors.png`` (columns ex, ey, ez present: load errors e = actual − reference in mm).
* runs whose plant has wind: ``fig8_wind.png``, the force on the load over time (Fig. 8).

``write_gain_study(cases, folder, name)`` overlays the load errors of several closed-loop runs
(the paper's Figs. 7 and 10) in ``folder / "figures" / f"{name}.png"``; a run that had to stop
(unstable gains) is drawn thicker and marked with an X where it stops.

Legends sit above the panels, outside the data (one per figure). A limit is drawn as a dashed
line where the scenario gave it or where it lies within :data:`LIMIT_VIEW` times the data's peak;
a far-away default of the URDF (100 kN·m against a 300 N·m torque) would squash the data flat.

Every figure is a :class:`matplotlib.figure.Figure` rendered by its own Agg canvas; pyplot is never
imported, so no display is needed and the backend of an interactive session is left alone.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.mathtext import MathTextParser

from crane_sim.checks import choice
from crane_sim.io.batched_ticks import batch_ticks
from crane_sim.io.forked import ForkedWriter, cancel_all
from crane_sim.io.panel_axes import PanelAxes
from crane_sim.io.png import write_png
from crane_sim.io.results import ERROR_COLUMNS, Results, closed_loop_columns
from crane_sim.io.tickets import Tickets
from crane_sim.io.wind_series import wind_force
from crane_sim.plan.paths import RestToRestProfile

__all__ = [
    "DEFAULT_OPTIONS",
    "ERROR_COLUMNS",
    "FIGURES_DIR",
    "FIGURE_FORMATS",
    "Curve",
    "FigureOptions",
    "Panel",
    "finish_paths",
    "limits_figure",
    "paths_axes",
    "quantity",
    "save_figure",
    "style_axes",
    "time_figure",
    "write_figures",
    "write_gain_study",
]

FIGURES_DIR = "figures"
"""Sub-folder of the output folder that receives the PNGs (DESIGN.md: ``DIR/figures/*.png``)."""
DPI = 150
PANEL_SIZE = (5.6, 2.3)
"""Width and height of one time-series panel [inch]."""
MARGIN_IN = {"left": 1.05, "right": 0.3, "bottom": 0.5, "top": 0.2}
"""Figure margins [inch] around the panels: tick labels (up to 7 characters) and axis labels."""
GAP_IN = {"row": 0.6, "col": 1.2}
"""Space between panels [inch]: the x labels of a row, the y labels of a column."""
TITLE_LINE_IN = 0.27
"""Height of one line of a figure title or of the legend above the panels [inch]."""
LEGEND_ENTRY_IN = 2.7
"""Width [inch] of one legend entry: a figure's legend has as many columns as fit its width."""
LIMIT_VIEW = 1.5
"""A limit the scenario did not give is drawn only within this many times the data's peak."""
FIGURE_FORMATS = ("png", "svg", "pdf")
MM_PER_M = 1000.0

_TIME_LABEL = "t [s]"
_REFERENCE_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.0}
_PHASE_STYLE = {"color": "0.6", "linestyle": ":", "linewidth": 0.9}
_LIMIT_STYLE = {"color": "tab:red", "linestyle": "--", "linewidth": 1.0}

# column -> (axis label with unit, factor from SI) for the load columns; the crane's coordinates
# and inputs are labelled from the model (summary.json "crane"), with the paper's symbols where known
_SYMBOLS = {
    "phi": r"\varphi",
    "theta1": r"\theta_1",
    "theta2": r"\theta_2",
    "M_b": "M_b",
    "M_w": "M_w",
}
_QUANTITIES: dict[str, tuple[str, float]] = {
    "x": (r"$x$ [m]", 1.0),
    "y": (r"$y$ [m]", 1.0),
    "z": (r"$z$ [m]", 1.0),
    "ex": (r"$e_x = x - x_d$ [mm]", MM_PER_M),
    "ey": (r"$e_y = y - y_d$ [mm]", MM_PER_M),
    "ez": (r"$e_z = z - z_d$ [mm]", MM_PER_M),
}
_PROFILE_LABELS = (
    r"$s$ [–]",
    r"$\dot{s}$ [1/s]",
    r"$\ddot{s}$ [1/s²]",
    r"$\dddot{s}$ [1/s³]",
    r"$\ddddot{s}$ [1/s⁴]",
)


@dataclass(frozen=True)
class FigureOptions:
    """How figures are written.

    Attributes:
        titles: a title over each figure saying what it shows ("Fig. 5: crane motion ..."); off
            by default, as for a figure in a paper, whose caption says it.
        file_format: "png" (150 dpi), "svg" or "pdf" (vector graphics).
    """

    titles: bool = False
    file_format: str = "png"

    def __post_init__(self) -> None:
        choice(self.file_format, "figure format", FIGURE_FORMATS)

    def path(self, folder: Path, stem: str) -> Path:
        """``folder / "<stem>.<format>"``."""
        return Path(folder) / f"{stem}.{self.file_format}"

    def title(self, text: str) -> str:
        """``text`` if titles are on, else no title."""
        return text if self.titles else ""


DEFAULT_OPTIONS = FigureOptions()


@dataclass(frozen=True)
class Curve:
    """One line of a panel: values, legend label, matplotlib style, own times (else the figure's);
    ``stops``: the run stopped early (unstable), marked with an X at its last sample."""

    values: np.ndarray
    label: str | None = None
    style: Mapping[str, Any] = field(default_factory=dict)
    t: np.ndarray | None = None
    stops: bool = False


@dataclass(frozen=True)
class Panel:
    """One axes of a time-series figure: y label (with unit), its curves, limit levels (dashed)
    and a note above its top right corner (e.g. a limit's use)."""

    ylabel: str
    curves: tuple[Curve, ...]
    levels: tuple[float, ...] = ()
    note: str = ""


def style_axes(ax: Any, xlabel: str, ylabel: str, title: str | None = None) -> None:
    """Common axis styling: labels with units, light grid (legends: :func:`_figure_legend`)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize="medium")
    ax.grid(True, alpha=0.35, linewidth=0.6)


def _legend_entries(axes: Iterable[Any]) -> dict[str, Any]:
    """label -> handle of every labelled line of ``axes``, the first of each label."""
    entries: dict[str, Any] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    return entries


def _legend_columns(width_in: float) -> int:
    return max(1, int(width_in // LEGEND_ENTRY_IN))


def _legend_rows(count: int, width_in: float) -> int:
    return -(-count // _legend_columns(width_in))


def _figure_legend(fig: Figure, entries: Mapping[str, Any], top_in: float) -> None:
    """One legend for the whole figure, rows of as many entries as fit its width above the panels
    (``top_in`` inches below the figure's top edge), outside every panel's data."""
    if not entries:
        return
    width, height = fig.get_size_inches()
    fig.legend(
        list(entries.values()), list(entries), loc="upper center", fontsize="small",
        ncols=min(len(entries), _legend_columns(width)), frameon=False,
        bbox_to_anchor=(0.5, 1.0 - top_in / height),
    )  # fmt: skip


def save_figure(fig: Figure, path: Path) -> Path:
    """Render with Agg at DPI, the ticks batched (:func:`batch_ticks`), and write the figure in
    the format of ``path``'s suffix (PNG: :func:`write_png`; SVG and PDF: vector graphics)."""
    fig.set_dpi(DPI)
    canvas = FigureCanvasAgg(fig)
    batch_ticks(fig, canvas.get_renderer())
    if path.suffix != ".png":
        fig.savefig(path, dpi=DPI)
        return path
    canvas.draw()
    return write_png(path, np.asarray(canvas.buffer_rgba()))


def _fixed_layout(
    fig: Figure,
    nrows: int,
    ncols: int,
    title_lines: int,
    margins: dict[str, float] = MARGIN_IN,
    gaps: dict[str, float] = GAP_IN,
) -> None:
    """Place a grid of panels by fixed margins in inches (no layout engine: one draw per save).

    The margins hold the tick labels and axis labels of every panel and the title's lines; the
    constrained layout engine found the same by drawing the figure three times.
    """
    width, height = fig.get_size_inches()
    left, right, bottom = margins["left"], margins["right"], margins["bottom"]
    top = margins["top"] + TITLE_LINE_IN * title_lines
    panel_w = (width - left - right - gaps["col"] * (ncols - 1)) / ncols
    panel_h = (height - top - bottom - gaps["row"] * (nrows - 1)) / nrows
    fig.subplots_adjust(
        left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
        wspace=gaps["col"] / panel_w, hspace=gaps["row"] / panel_h,
    )  # fmt: skip


def _stop_marker(ax: Any, t: np.ndarray, values: np.ndarray, color: Any) -> None:
    """An X at the last finite sample of a run that stopped, kept inside the panel's y range."""
    finite = np.flatnonzero(np.isfinite(values))
    if not finite.size:
        return
    low, high = ax.get_ylim()
    y = float(np.clip(values[finite[-1]], low, high))
    ax.plot(t[finite[-1]], y, marker="X", markersize=11, color=color, markeredgecolor="black",
            linestyle="none", zorder=5)  # fmt: skip


def _fit_to_running(ax: Any, panel: Panel, times: Sequence[np.ndarray]) -> None:
    """y range of the runs that did not stop (a diverging one would squash them), with a margin."""
    kept = [c.values[np.isfinite(c.values)] for c in panel.curves if not c.stops]
    kept = [v for v in kept if v.size]
    if not kept or len(kept) == len(panel.curves):
        return
    low, high = min(v.min() for v in kept), max(v.max() for v in kept)
    pad = 0.08 * (high - low) or 1.0
    ax.set_ylim(low - pad, high + pad)


def time_figure(
    t: np.ndarray,
    panels: Sequence[Panel],
    title: str,
    path: Path,
    *,
    ncols: int = 1,
    marks: Iterable[float] = (),
) -> Path:
    """Grid of time-series panels (row-major), vertical dotted lines at the times in ``marks``,
    one legend above the panels (every label once), the title (if any) above it."""
    nrows = -(-len(panels) // ncols)
    labels = {c.label for p in panels for c in p.curves if c.label}
    labels |= {"limit"} if any(p.levels for p in panels) else set()
    stops = any(c.stops for p in panels for c in p.curves)
    legend_rows = _legend_rows(len(labels) + int(stops), PANEL_SIZE[0] * ncols)
    title_lines = title.count("\n") + 1 if title else 0
    legend_rows += int(any(p.note for p in panels))  # the notes sit above their panels
    fig = Figure(
        figsize=(
            PANEL_SIZE[0] * ncols,
            PANEL_SIZE[1] * nrows + 0.3 + TITLE_LINE_IN * (title_lines + legend_rows),
        )
    )
    panels_kw = {"axes_class": PanelAxes}  # ticks made only where drawn
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False, subplot_kw=panels_kw).ravel())
    _fixed_layout(fig, nrows, ncols, title_lines + legend_rows)
    marks = tuple(marks)
    for ax, panel in zip(axes, panels, strict=False):
        for mark in marks:
            ax.axvline(mark, **_PHASE_STYLE)
        times = [t if c.t is None else c.t for c in panel.curves]
        lines = [
            ax.plot(ct, curve.values, label=curve.label, **curve.style)[0]
            for curve, ct in zip(panel.curves, times, strict=True)
        ]
        for k, level in enumerate(panel.levels):
            ax.axhline(level, label="limit" if k == 0 else None, **_LIMIT_STYLE)
        start, end = min(ct[0] for ct in times), max(ct[-1] for ct in times)
        if end > start:  # one sample (a loop stopped at t_0): matplotlib's own margins
            ax.set_xlim(start, end)
        _fit_to_running(ax, panel, times)
        for curve, ct, line in zip(panel.curves, times, lines, strict=True):
            if curve.stops:
                _stop_marker(ax, ct, np.asarray(curve.values, dtype=float), line.get_color())
        if panel.note:
            ax.set_title(panel.note, loc="right", fontsize="small")
        style_axes(ax, _TIME_LABEL, panel.ylabel)
    for ax in axes[len(panels) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, y=1.0 - MARGIN_IN["top"] * 0.5 / fig.get_size_inches()[1], va="top")
    entries = _legend_entries(axes)
    if stops:
        entries["run stops (unstable)"] = axes[0].plot(
            [], [], marker="X", color="0.5", markeredgecolor="black", linestyle="none"
        )[0]
    _figure_legend(fig, entries, MARGIN_IN["top"] + TITLE_LINE_IN * title_lines)
    return save_figure(fig, path)


def _run_figure(
    results: Results,
    panels: Sequence[Panel],
    title: str,
    options: FigureOptions,
    stem: Path,
    ncols: int = 1,
) -> Path:
    """A run's time-series figure ``stem.<format>``: the phase joints marked, the title if asked."""
    return time_figure(
        results.t, panels, options.title(title), options.path(stem.parent, stem.name),
        ncols=ncols, marks=_phase_marks(results),
    )  # fmt: skip


def _scenario(results: Results) -> dict[str, Any]:
    return results.summary.get("scenario") or {}


def _run_name(results: Results) -> str:
    return _scenario(results).get("name", "run")


def _phase_marks(results: Results) -> tuple[float, ...]:
    """Phase joints τ0 and τ − τ0 of profile (6.2), if the scenario gives them."""
    traj = _scenario(results).get("trajectory") or {}
    if "duration" not in traj or "accel_time" not in traj:
        return ()
    return (traj["accel_time"], traj["duration"] - traj["accel_time"])


def quantity(results: Results, name: str) -> tuple[str, float]:
    """(axis label with unit, factor from SI) of a column: angles in degrees, everything else SI."""
    if name in _QUANTITIES:
        return _QUANTITIES[name]
    crane = results.summary["crane"]
    symbol = f"${_SYMBOLS[name]}$" if name in _SYMBOLS else name  # the paper's, else the name
    if name in crane["coordinates"]:
        if crane["coordinates"][name]["unit"] == "rad":
            return f"{symbol} [deg]", float(np.degrees(1.0))
        return f"{symbol} [m]", 1.0
    unit = crane["inputs"][name]["unit"].replace(" ", "·")
    return f"{symbol} [{unit}]", 1.0


def _column_panel(results: Results, name: str, *others: tuple[str, str]) -> Panel:
    """Panel of column ``name`` (scaled to its display unit) plus dashed ``(column, label)`` overlays."""
    label, factor = quantity(results, name)
    own = Curve(results[name] * factor, label="actual" if others else None)
    overlays = (Curve(results[col] * factor, lab, _REFERENCE_STYLE) for col, lab in others)
    return Panel(label, (own, *overlays))


def _has(results: Results, columns: Iterable[str]) -> bool:
    return all(c in results.columns for c in columns)


def _has_profile(results: Results) -> bool:
    """Is the load path travelled by profile (6.2)? (not for timed waypoints and tables)"""
    traj = _scenario(results).get("trajectory") or {}
    return traj.get("kind") in ("line", "cylindrical") or (
        traj.get("kind") == "waypoints" and not traj.get("times")
    )


def fig3_profile(results: Results, folder: Path, options: FigureOptions = DEFAULT_OPTIONS) -> Path:
    """Fig. 3: reference function s(t) of eq. (6.2) and its 1st-4th time derivatives."""
    traj = _scenario(results)["trajectory"]
    derivs = RestToRestProfile(traj["duration"], traj["accel_time"]).derivatives(results.t)
    panels = [Panel(lab, (Curve(d),)) for lab, d in zip(_PROFILE_LABELS, derivs, strict=True)]
    title = (
        f"Fig. 3: reference function s(t) of eq. (6.2) and its time derivatives\n"
        f"τ = {traj['duration']:g} s, τ0 = {traj['accel_time']:g} s (dotted: phase joints)"
    )
    return _run_figure(results, panels, title, options, folder / "fig3_profile")


def _mark_ends(ax: Any, start: np.ndarray, target: np.ndarray) -> None:
    ax.plot(*start, "o", color="tab:green", markersize=7, label="start $\\gamma_0$")
    ax.plot(*target, "s", color="tab:red", markersize=7, label="target $\\gamma_f$")


def _slewing_axis(results: Results) -> tuple[str, np.ndarray] | None:
    """(joint name, its world origin at q = 0) of a revolute first carrier about the vertical."""
    crane = results.summary["crane"]
    name, first = next(iter(crane["coordinates"].items()))
    axis = np.asarray(first.get("axis", (0.0, 0.0, 0.0)))
    if first["type"] != "revolute" or abs(abs(axis[2]) - 1.0) > 1e-9:
        return None
    return name, np.asarray(first["origin"])


def _passed_points(results: Results) -> tuple[np.ndarray, str]:
    """The points the path passes between its ends, (M, 3), and what they are: the waypoints of
    a waypoints path, or the nodes of the spline fitted to a table (summary.json path.waypoints)."""
    path = results.summary.get("path") or {}
    points = np.asarray(path.get("waypoints") or np.zeros((0, 3)), dtype=float)
    inner = points[1:-1] if points.shape[0] > 2 else np.zeros((0, 3))
    return inner, "spline nodes (table fit)" if path.get("kind") == "table" else "waypoints"


def fig4_paths(results: Results, folder: Path, options: FigureOptions = DEFAULT_OPTIONS) -> Path:
    """Fig. 4: reference load path, top view (x-y) and 3D view; one legend above both."""
    ref = np.vstack([results["x_ref"], results["y_ref"], results["z_ref"]])
    suspension = results.extra.get("suspension")
    slewing = _slewing_axis(results)
    closed = _has(results, ERROR_COLUMNS)
    fig, top, view, top_in = paths_axes(options.titles)
    top.plot(*ref[:2], color="tab:blue", linewidth=2.0, label="reference load path")
    if closed:
        top.plot(results["x"], results["y"], color="tab:orange", label="actual load path")
    if suspension is not None:
        top.plot(*suspension[:2], color="0.55", linewidth=1.0, linestyle="--",
                 label="suspension point (trolley)")  # fmt: skip
    if slewing is not None:
        name, origin = slewing
        top.plot(*origin[:2], "k+", markersize=14, markeredgewidth=2.0, label=f"axis of {name}")
    marks, marks_label = _passed_points(results)
    waypoint_style = {"color": "tab:purple", "markersize": 6, "linestyle": "none"}
    if marks.size:
        top.plot(*marks[:, :2].T, "D", label=marks_label, **waypoint_style)
    _mark_ends(top, ref[:2, 0], ref[:2, -1])
    top.set_aspect("equal", adjustable="datalim")
    style_axes(top, "x [m]", "y [m]", "top view")

    view.plot(*ref, color="tab:blue", linewidth=2.0, label="reference load path")
    if closed:
        view.plot(results["x"], results["y"], results["z"], color="tab:orange", label="actual")
    if suspension is not None:
        view.plot(*suspension, color="0.55", linestyle="--", label="suspension point")
        for k in (0, -1):  # ropes at the start and the target
            view.plot(*np.column_stack([suspension[:, k], ref[:, k]]), color="0.3", linewidth=0.8)
    if slewing is not None:
        name, origin = slewing
        bottom = min(ref[2].min() - 1.0, origin[2] - 1.0)
        view.plot([origin[0]] * 2, [origin[1]] * 2, [origin[2], bottom], "k-", linewidth=2.0,
                  label=f"axis of {name}")  # fmt: skip
    if marks.size:
        view.plot(*marks.T, "D", label=marks_label, **waypoint_style)
    _mark_ends(view, ref[:, 0], ref[:, -1])
    finish_paths(fig, top, view, top_in)
    if options.titles:
        fig.suptitle(f"Fig. 4: reference load trajectory ({_run_name(results)})")
    return save_figure(fig, options.path(folder, "fig4_paths"))


PATHS_SIZE_IN = (12.5, 5.8)
PATHS_LEGEND_ROWS = 2


def paths_axes(titled: bool) -> tuple[Figure, Any, Any, float]:
    """Fig. 4's figure: a top view and a 3D view side by side, room above them for the optional
    title and a legend of PATHS_LEGEND_ROWS rows; also the legend's distance from the top [in]."""
    fig = Figure(figsize=PATHS_SIZE_IN)
    # the 3D view's z label sits outside its axes box, to the right
    title_lines = int(titled)
    margins = {"left": 0.75, "right": 0.8, "bottom": 0.5, "top": 0.3}
    _fixed_layout(fig, 1, 2, title_lines + PATHS_LEGEND_ROWS, margins, {"row": 0.0, "col": 0.9})
    top = fig.add_subplot(1, 2, 1, axes_class=PanelAxes)
    view = fig.add_subplot(1, 2, 2, projection="3d")
    return fig, top, view, 0.15 + TITLE_LINE_IN * title_lines


def finish_paths(fig: Figure, top: Any, view: Any, top_in: float) -> None:
    """Axis labels of both views, the legend (the top view's entries) above them."""
    view.set_zlabel("z [m]")
    view.set_aspect("equal")
    style_axes(view, "x [m]", "y [m]", "3D view")
    _figure_legend(fig, _legend_entries([top]), top_in)


def _limit_checks(results: Results) -> dict[str, Any]:
    return (results.summary.get("limits") or {}).get("checks") or {}


def _with_limit(panel: Panel, check: Mapping[str, Any] | None, factor: float) -> Panel:
    """The panel with dashed lines at ±limit where the scenario gave the limit, or where it lies
    within LIMIT_VIEW times the data's peak (a far default of the URDF is left out)."""
    if not check:
        return panel
    bound = abs(check["limit"] * factor)
    values = np.concatenate([np.asarray(c.values, dtype=float) for c in panel.curves])
    peak = float(np.nanmax(np.abs(values))) if np.isfinite(values).any() else 0.0
    if check.get("source") != "scenario" and bound > LIMIT_VIEW * peak:
        return panel
    return replace(panel, levels=(bound, -bound))


def fig5_motion(results: Results, folder: Path, options: FigureOptions = DEFAULT_OPTIONS) -> Path:
    """Fig. 5: crane motion (rotary crane: φ, s, l, θ1, θ2) and control (M_b, F, M_w) over time,
    with the inputs' limits where they matter (:func:`_with_limit`)."""
    checks = _limit_checks(results)
    panels = [
        _with_limit(
            _column_panel(results, name),
            checks.get(f"inputs.{name}"),
            quantity(results, name)[1],
        )
        for name in (*results.coordinate_names, *results.input_names)
    ]
    title = f"Fig. 5: crane motion and control ({_run_name(results)})"
    return _run_figure(results, panels, title, options, folder / "fig5_motion", ncols=2)


def fig6_closed_loop(
    results: Results, folder: Path, options: FigureOptions = DEFAULT_OPTIONS
) -> Path:
    """Fig. 6: closed loop, actual load position vs reference and inputs vs their feedforward."""
    rows = zip(("x", "y", "z"), results.input_names, strict=True)
    panels = [
        panel
        for pos, inp in rows
        for panel in (
            _column_panel(results, pos, (f"{pos}_ref", "reference")),
            _column_panel(results, inp, (f"{inp}_ff", "feedforward")),
        )
    ]
    title = f"Fig. 6: perturbed (closed-loop) vs reference motion ({_run_name(results)})"
    return _run_figure(results, panels, title, options, folder / "fig6_closed_loop", ncols=2)


_FORCE_LABELS = (r"$F_{x}$ [N]", r"$F_{y}$ [N]", r"$F_{z}$ [N]")


def fig8_wind(results: Results, folder: Path, options: FigureOptions = DEFAULT_OPTIONS) -> Path:
    """Fig. 8: the perturbation force (wind) on the load over time, per world axis it acts along."""
    force = wind_force(results)
    assert force is not None
    acting = [k for k in range(3) if np.any(force[k] != 0.0)] or [0]
    panels = [Panel(_FORCE_LABELS[k], (Curve(force[k]),)) for k in acting]
    title = f"Fig. 8: profile of the perturbation force on the load ({_run_name(results)})"
    return _run_figure(results, panels, title, options, folder / "fig8_wind")


def error_figure(results: Results, folder: Path, options: FigureOptions = DEFAULT_OPTIONS) -> Path:
    """Load errors e = actual − reference over time, in mm."""
    panels = [_column_panel(results, name) for name in ERROR_COLUMNS]
    title = f"Load position error e = γ − γ_d ({_run_name(results)})"
    return _run_figure(results, panels, title, options, folder / "errors")


def limits_panels(
    t: np.ndarray, series: Mapping[str, np.ndarray], checks: Mapping[str, Any]
) -> list[Panel]:
    """Panels of every limited quantity against its bound: inputs, swing, tension, speeds.

    ``series`` maps a limit key ("inputs.M_b", "speeds.phi", "max_swing", "min_tension") to its
    values; ``checks`` is a limit report's "checks" dict. Swing is drawn in degrees.
    """
    panels = []
    for key, check in checks.items():
        if key not in series:
            continue
        scale = np.degrees(1.0) if key == "max_swing" else 1.0
        unit = "deg" if key == "max_swing" else check["unit"]
        name = {"max_swing": "rope swing", "min_tension": "rope tension"}.get(key, key)
        symmetric = key.startswith(("inputs.", "speeds."))
        levels = (check["limit"] * scale,) + ((-check["limit"] * scale,) if symmetric else ())
        use = "" if check["use"] is None else f"use {100 * check['use']:.1f} %"
        curve = Curve(np.asarray(series[key]) * scale, t=t)
        panels.append(Panel(f"{name} [{unit}]", (curve,), levels, note=use))
    return panels


def limits_figure(
    t: np.ndarray,
    series: Mapping[str, np.ndarray],
    checks: Mapping[str, Any],
    title: str,
    path: Path,
) -> Path:
    """Every limited quantity against its bound (dashed), two columns."""
    return time_figure(t, limits_panels(t, series, checks), title, path, ncols=2)


def _limit_series(results: Results) -> dict[str, np.ndarray]:
    """The run's values of every limited quantity, by limit key."""
    series = {f"inputs.{name}": results[name] for name in results.input_names}
    series.update({f"speeds.{c}": results[f"d{c}"] for c in results.coordinate_names})
    if "swing" in results.extra:
        series["max_swing"] = results.extra["swing"]
    series["min_tension"] = results["tension"]
    return series


def fig_limits(results: Results, folder: Path, options: FigureOptions = DEFAULT_OPTIONS) -> Path:
    """The run's inputs, swing, tension and speeds against their limits."""
    checks = _limit_checks(results)
    title = f"Limits: inputs, rope swing, tension and speeds against their bounds ({_run_name(results)})"
    return limits_figure(
        results.t, _limit_series(results), checks, options.title(title),
        options.path(folder, "limits"),
    )  # fmt: skip


def write_figures(
    results: Results,
    folder: Path,
    processes: int = 1,
    *,
    titles: bool = False,
    file_format: str = "png",
    helpers: Sequence[ForkedWriter] = (),
    tickets: Tickets | None = None,
) -> list[Path]:
    """Write the run's figures into ``folder / "figures"`` (created) and return their paths;
    ``titles`` and ``file_format`` as in :class:`FigureOptions` (plain values: a command line
    hands them to a writer forked before it imported matplotlib).

    ``processes > 1`` draws them in that many processes at once: this one and ``helpers``, the
    other ``processes - 1``, forked ahead with their ``tickets`` by :func:`drawing_ready` (here if
    not given). Each takes the next figure when it is free, the costliest first.
    """
    figures = _figures(results)
    if processes <= 1:
        out = _figures_folder(folder)
        options = FigureOptions(titles=titles, file_format=file_format)
        return [figure(results, out, options) for figure in figures]
    style = {"titles": titles, "file_format": file_format}
    if tickets is None:
        with drawing_ready(processes) as ahead:
            return write_figures(results, folder, processes, **style, **ahead)
    for helper in helpers:
        helper.configure(**style)
        helper.send(results, Path(folder))
    tickets.issue(
        sorted(range(len(figures)), key=lambda k: -_DRAWING_COST.get(figures[k].__name__, 5))
    )
    drawn = write_taken(results, folder, tickets, **style)
    for helper in helpers:
        drawn.update(helper.wait())
    return [drawn[k] for k in range(len(figures))]


def write_taken(
    results: Results,
    folder: Path,
    tickets: Tickets,
    *,
    titles: bool = False,
    file_format: str = "png",
) -> dict[int, Path]:
    """Draw the run's figures whose ``tickets`` this process takes, until none is left: their
    paths by index in the run's list of figures (a helper of :func:`write_figures`)."""
    tickets.forked()
    figures = _figures(results)
    out = _figures_folder(folder)
    options = FigureOptions(titles=titles, file_format=file_format)
    drawn = {}
    while (k := tickets.take()) is not None:
        drawn[k] = figures[k](results, out, options)
    return drawn


def _figures(results: Results) -> list[Callable[[Results, Path, FigureOptions], Path]]:
    """The figures a run has, in their order."""
    figures = [fig3_profile] if _has_profile(results) else []
    figures += [fig4_paths, fig5_motion]
    if _limit_checks(results):
        figures.append(fig_limits)
    if _has(results, closed_loop_columns(results.input_names)):
        figures.append(fig6_closed_loop)
    if _has(results, ERROR_COLUMNS):
        figures.append(error_figure)
    if wind_force(results) is not None:
        figures.append(fig8_wind)
    return figures


def _figures_folder(folder: Path) -> Path:
    out = Path(folder) / FIGURES_DIR
    out.mkdir(parents=True, exist_ok=True)
    return out


@contextmanager
def drawing_ready(processes: int = 1) -> Iterator[dict[str, Any]]:
    """Ready to draw before the results exist: build matplotlib's math text parser and load this
    process's fonts, then fork the ``processes - 1`` helpers that will take figures from the same
    :class:`~crane_sim.io.tickets.Tickets` (each readies itself the same way: the parser's
    grammar, ~0.06 s of CPU, it inherits; the fonts it loads anew, as matplotlib makes its fonts
    anew in a forked child). Yields the keyword arguments that hand the helpers and the tickets to
    :func:`write_figures`; on leaving, every helper still running is stopped and reaped.

    A command line's figure writer enters this as its ``prepare`` (:mod:`crane_sim.io.forked`)
    while the run is solved, so that no process loads fonts once the results are there.
    """
    _prepare_text()
    if processes <= 1:
        yield {}
        return
    tickets = Tickets()
    helpers: list[ForkedWriter] = []
    try:  # an interrupt while they are forked cancels those already forked
        for _ in range(1, processes):
            helpers.append(
                ForkedWriter(__name__, "write_taken", prepare="drawing_ready", tickets=tickets)
            )
        yield {"helpers": helpers, "tickets": tickets}
    finally:
        cancel_all(helpers)
        tickets.close()


def _prepare_text() -> None:
    """Build matplotlib's math text parser (once per process tree: its grammar is kept by the
    class) and load the fonts of the labels (``$\\varphi$``, ...); a new parser instance, so the
    parse is not a cached one."""
    MathTextParser("agg").parse(r"$\varphi\,\dot{s}\,\theta_1$", dpi=DPI)


_DRAWING_COST = {"fig3_profile": 5, "fig4_paths": 6, "fig5_motion": 8, "fig_limits": 8,
                 "fig6_closed_loop": 6, "error_figure": 3, "fig8_wind": 2}  # fmt: skip
"""Relative drawing time of each figure (about its number of panels; the 3D view counts more):
the costliest are taken first, so that the last ones, taken by whichever process is free, are
small."""


def write_gain_study(
    cases: list[tuple[str, Results]],
    folder: Path,
    name: str,
    components: Sequence[str] = ERROR_COLUMNS,
    options: FigureOptions = DEFAULT_OPTIONS,
) -> Path:
    """Overlay the load errors of several closed-loop runs (paper Figs. 7 and 10).

    Args:
        cases: (label, results) per run, e.g. ``[("β = 10", r10), ("β = 30", r30)]``; the runs may
            differ in length (each is drawn over its own time axis).
        folder: output folder; the figure goes to ``folder / "figures" / f"{name}.png"``.
        name: file stem, e.g. ``"fig7_gain_study"``.
        components: error columns to draw, one panel each (``("ex",)`` for Fig. 10).
        options: titles and file format.

    Returns:
        Path of the figure written. A run whose summary says it stopped (``closed_loop.status``
        "failed ...") is drawn thicker, with an X where it stops; the y range is the one of
        the runs that did not stop.
    """
    if not cases:
        raise ValueError("write_gain_study needs at least one (label, results) case")
    unknown = [c for c in components if c not in ERROR_COLUMNS]
    if unknown or not components:
        raise ValueError(
            f"components must be a non-empty subset of {ERROR_COLUMNS}, got {components}"
        )
    for label, res in cases:
        if not _has(res, components):
            raise ValueError(
                f"case {label!r} lacks the error columns {list(components)} (open loop?)"
            )
    out = Path(folder) / FIGURES_DIR
    out.mkdir(parents=True, exist_ok=True)
    panels = []
    for comp in components:
        label, factor = _QUANTITIES[comp]  # e_x, e_y, e_z
        curves = tuple(
            Curve(res[comp] * factor, case, _stopped_style(res), res.t, stops=_stopped(res))
            for case, res in cases
        )
        panels.append(Panel(label, curves))
    stem = name.removesuffix(".png")
    title = f"Load position error for different gain values ({stem})"
    return time_figure(cases[0][1].t, panels, options.title(title), options.path(out, stem))


def _stopped_style(results: Results) -> dict[str, Any]:
    """A run that stopped is drawn thicker."""
    return {"linewidth": 2.2} if _stopped(results) else {}


def _stopped(results: Results) -> bool:
    """Did the closed loop have to stop (diverged, Newton failed, a joint limit)?"""
    status = (results.summary.get("closed_loop") or {}).get("status", "ok")
    return str(status).startswith("failed")
