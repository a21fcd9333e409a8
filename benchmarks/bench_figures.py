"""Drawing the four figures of maneuver 1 (fig3_profile, fig4_paths, fig5_motion, limits), CPU.

The project's drawing (crane_sim.io.plots: fixed layouts, batched ticks and tick labels,
crane_sim.io.png) against the same figures drawn by matplotlib's own ticks and text and written by
its own PNG writer (Pillow), in the same process, in alternation. The run is solved once, before;
matplotlib is imported and its math text parser built (``plots._prepare_text``), as in the CLI's
figure writers. One figure at a time is printed too (medians over the repeats).

    python benchmarks/bench_figures.py [--repeats 9]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from unittest import mock

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from timing import interleaved, report

from crane_sim.io import plots
from crane_sim.io.scenario import load_scenario
from crane_sim.runner import run

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "maneuver1_cylindrical.toml"
FIGURES = (plots.fig3_profile, plots.fig4_paths, plots.fig5_motion, plots.fig_limits)


def matplotlib_save(fig: Figure, path: Path) -> Path:
    """The peer's save: matplotlib's own ticks and tick labels, its PNG writer (Pillow)."""
    fig.set_dpi(plots.DPI)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=plots.DPI)
    return path


def drawing(figures: tuple[Callable, ...], results: object, folder: Path, own: bool) -> Callable:
    """A call that draws ``figures`` (the project's path, or matplotlib's own if ``own``)."""

    def draw() -> None:
        with (
            mock.patch.object(plots, "save_figure", matplotlib_save)
            if own
            else contextlib.nullcontext()
        ):
            for figure in figures:
                figure(results, folder, plots.DEFAULT_OPTIONS)

    return draw


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9)
    repeats = parser.parse_args().repeats
    results = run(load_scenario(SCENARIO))
    plots._prepare_text()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        times = interleaved(
            {
                "project": drawing(FIGURES, results, folder, own=False),
                "matplotlib": drawing(FIGURES, results, folder, own=True),
            },
            repeats,
        )
        report(
            "the four figures of maneuver 1 (drawn and written as PNG)",
            ("crane_sim.io.plots", times["project"]),
            {"matplotlib's own ticks, text and PNG writer": times["matplotlib"]},
        )
        for figure in FIGURES:
            one = interleaved(
                {
                    "project": drawing((figure,), results, folder, own=False),
                    "matplotlib": drawing((figure,), results, folder, own=True),
                },
                repeats,
            )
            report(
                f"{figure.__name__}",
                ("crane_sim.io.plots", one["project"]),
                {"matplotlib's own": one["matplotlib"]},
            )
    print(f"load average before {load}, after {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
