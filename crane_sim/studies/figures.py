"""The distribution figure of a sweep: the empirical CDF of every figure of merit.

``figures/<name>_distributions.png``: one panel per figure of merit (max |e| per axis and of the
norm, final |e|, input peaks, limit uses), the fraction of ok cases at or below each value; with a
grid, one curve per grid point (up to :data:`MAX_CURVES`, else all cases as one curve).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from crane_sim.io.plots import DPI, FIGURES_DIR
from crane_sim.studies.report import Row, merits

__all__ = ["MAX_CURVES", "write_distributions"]

MAX_CURVES = 10
PANEL_SIZE = (4.2, 2.9)
NCOLS = 3
TITLE_HEIGHT = 0.5
"""Height [inch] kept free above the panels for the figure's title (``titles=True``)."""
LEGEND_ROW_HEIGHT = 0.3
"""Height [inch] of one row of the legend above the panels (a grid's curves)."""


def write_distributions(
    groups: dict[str, Sequence[Row]],
    folder: Path,
    name: str,
    titles: bool = False,
    figure_format: str = "png",
) -> Path | None:
    """Draw the CDFs of ``groups`` (label -> rows) into ``folder/figures``; None if no ok case.
    ``titles``: a title over the figure; ``figure_format``: "png", "svg" or "pdf"."""
    if len(groups) > MAX_CURVES:
        groups = {"all cases": [row for rows in groups.values() for row in rows]}
    every = [row for rows in groups.values() for row in rows]
    panels = []
    for merit in merits(every):
        curves = []
        for label, rows in groups.items():
            values = [merit.value(r) for r in rows if r["status"] == "ok"]
            values = np.sort([v for v in values if v is not None])
            if values.size:
                curves.append((label, values))
        if curves:
            panels.append((merit, curves))
    if not panels:
        return None
    rows_needed = math.ceil(len(panels) / NCOLS)
    ncols = min(NCOLS, len(panels))
    legend_columns = max(1, ncols * 2)
    legend_rows = math.ceil(len(groups) / legend_columns) if len(groups) > 1 else 0
    top = TITLE_HEIGHT * int(titles) + LEGEND_ROW_HEIGHT * legend_rows
    height = PANEL_SIZE[1] * rows_needed + top
    fig = Figure(figsize=(PANEL_SIZE[0] * ncols, height))
    axes = fig.subplots(rows_needed, ncols, squeeze=False)
    for ax, (merit, curves) in zip(axes.flat, panels, strict=False):
        for label, values in curves:
            fraction = np.arange(1, values.size + 1) / values.size
            ax.step(values, fraction, where="post", label=label if len(groups) > 1 else None)
        ax.set_xlabel(f"{merit.label} [{merit.unit}]" if merit.unit != "1" else merit.label)
        ax.set_ylabel("fraction of cases")
        ax.set_ylim(0.0, 1.02)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        ax.grid(True, alpha=0.35, linewidth=0.6)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    count = sum(1 for row in every if row["status"] == "ok")
    if titles:
        fig.suptitle(f"{name}: distributions over {count} ok cases (empirical CDF)")
    if legend_rows:  # above the panels, outside the data
        handles, labels = axes.flat[0].get_legend_handles_labels()
        anchor = 1.0 - TITLE_HEIGHT * int(titles) / height
        fig.legend(handles, labels, loc="upper center", ncols=legend_columns, fontsize="small",
                   frameon=False, bbox_to_anchor=(0.5, anchor))  # fmt: skip
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - top / height))
    out = Path(folder) / FIGURES_DIR
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}_distributions.{figure_format}"
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI)
    return path
