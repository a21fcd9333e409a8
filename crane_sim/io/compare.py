"""Several runs overlaid in the layout of the paper's Figs. 4 and 5 (maneuvers 1 and 2 together).

``write_comparison(runs, folder)`` writes into ``folder / "figures"``:

* ``compare_paths.<ext>``: the load paths of every run (Fig. 4: top view and 3D view; the actual
  path beside the reference in closed-loop runs), start and target marked;
* ``compare_motion.<ext>``: the crane's coordinates and inputs over time (Fig. 5), one curve per
  run, in the runs' own names and units.

A run is a :class:`~crane_sim.io.results.Results` with a label
(:func:`crane_sim.io.run_folder.read_run` reads one from a run folder). The runs must be of cranes with the same
coordinates and inputs (the CSV's columns): a figure of M_b against a gantry's F_x would compare
nothing. Every mistake is a one-line :class:`CompareError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crane_sim.errors import ScenarioError
from crane_sim.io.plots import (
    DEFAULT_OPTIONS,
    FIGURES_DIR,
    Curve,
    FigureOptions,
    Panel,
    finish_paths,
    paths_axes,
    quantity,
    save_figure,
    style_axes,
    time_figure,
)
from crane_sim.io.results import Results

__all__ = ["CompareError", "Run", "write_comparison"]


class CompareError(ScenarioError):
    """The runs cannot be overlaid (too few, labels repeated, different cranes)."""


@dataclass(frozen=True)
class Run:
    """One run to overlay: its legend label and its results."""

    label: str
    results: Results


def _crane_names(results: Results) -> tuple[tuple[str, ...], tuple[str, ...]]:
    return results.coordinate_names, results.input_names


def _check_same_crane(runs: Sequence[Run]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The coordinates and inputs every run shares; CompareError naming the first that differs."""
    first = runs[0]
    names = _crane_names(first.results)
    for run in runs[1:]:
        other = _crane_names(run.results)
        for what, mine, theirs in zip(("coordinates", "inputs"), names, other, strict=True):
            if mine != theirs:
                raise CompareError(
                    f"{run.label} has the {what} ({', '.join(theirs)}) but {first.label} has "
                    f"({', '.join(mine)}): only runs of cranes with the same coordinates and "
                    "inputs can be overlaid"
                )
    return names


def _motion_figure(runs: Sequence[Run], names: Sequence[str], path: Path, title: str) -> Path:
    """Fig. 5's layout: a panel per coordinate and input, one curve per run, two columns."""
    panels = []
    for name in names:
        label, factor = quantity(runs[0].results, name)
        curves = tuple(Curve(r.results[name] * factor, r.label, t=r.results.t) for r in runs)
        panels.append(Panel(label, curves))
    return time_figure(runs[0].results.t, panels, title, path, ncols=2)


def _paths_figure(runs: Sequence[Run], path: Path, title: str) -> Path:
    """Fig. 4's layout: the reference load paths of every run (and the actual ones of closed
    loops, dashed), top view and 3D view, start (circle) and target (square) of each marked."""
    fig, top, view, top_in = paths_axes(bool(title))
    for k, run in enumerate(runs):
        color = f"C{k % 10}"
        res = run.results
        ref = np.vstack([res["x_ref"], res["y_ref"], res["z_ref"]])
        top.plot(*ref[:2], color=color, linewidth=2.0, label=run.label)
        view.plot(*ref, color=color, linewidth=2.0)
        if "ex" in res.columns:
            actual = np.vstack([res["x"], res["y"], res["z"]])
            style = {"color": color, "linewidth": 1.0, "linestyle": "--"}
            top.plot(*actual[:2], label=f"{run.label}, actual", **style)
            view.plot(*actual, **style)
        for j, marker in ((0, "o"), (-1, "s")):
            top.plot(*ref[:2, j], marker, color=color, markersize=6)
            view.plot(*ref[:, j], marker, color=color, markersize=6)
    top.plot([], [], "ko", markersize=6, label="start")
    top.plot([], [], "ks", markersize=6, label="target")
    top.set_aspect("equal", adjustable="datalim")
    style_axes(top, "x [m]", "y [m]", "top view")
    finish_paths(fig, top, view, top_in)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def write_comparison(
    runs: Sequence[Run], folder: str | Path, options: FigureOptions = DEFAULT_OPTIONS
) -> list[Path]:
    """Overlay ``runs`` in the layout of Figs. 4 and 5; write the figures, return their paths.

    Args:
        runs: two or more runs of cranes with the same coordinates and inputs; labels unique.
        folder: the figures go to ``folder / "figures"`` (created).
        options: titles (none by default) and file format.

    Raises:
        CompareError: fewer than two runs, labels not unique, different cranes.
    """
    if len(runs) < 2:
        raise CompareError(f"compare needs two runs or more, got {len(runs)}")
    labels = [r.label for r in runs]
    repeated = sorted({label for label in labels if labels.count(label) > 1})
    if repeated:
        raise CompareError(
            f"runs to compare need different labels; repeated: {', '.join(repeated)} "
            "(give each run one with --label)"
        )
    coordinates, inputs = _check_same_crane(runs)
    out = Path(folder) / FIGURES_DIR
    out.mkdir(parents=True, exist_ok=True)
    names = " vs ".join(labels)
    return [
        _paths_figure(
            runs,
            options.path(out, "compare_paths"),
            options.title(f"Reference load paths: {names}"),
        ),
        _motion_figure(
            runs,
            (*coordinates, *inputs),
            options.path(out, "compare_motion"),
            options.title(f"Crane motion and control: {names}"),
        ),
    ]
