"""An axes' ticks, grid lines and tick labels drawn as a few artists instead of five per tick.

Matplotlib draws every tick of an axis as its own :class:`~matplotlib.axis.Tick`: two tick lines,
a grid line and two labels, each a full artist created and drawn one by one. In the figures of a
run they are ~80 % of the drawing time (a 4 × 2 grid of panels has ~120 ticks). Just before a
figure is rendered, :func:`batch_ticks` replaces them on each plain 2D axis with

* one line of all the grid lines (NaN-separated segments; the first tick's own grid line, clipped
  to the axes as it is),
* one line of all the tick marks (the first tick's own mark: marker, size and width),
* one artist of all the tick labels (the tick's own font, colour and pad; each distinct label
  laid out once per figure: :mod:`crane_sim.io.tick_labels`),

at the locations and with the labels of the axis' own locator and formatter, and places the axis
label where matplotlib would (beyond the tick labels' extent by the label pad). The image is
matplotlib's own, pixel for pixel (tests/test_batched_ticks.py). An axis that is not linear, has minor ticks,
ticks or its label on the far side, rotated labels or an offset text ("1e-5") is left to
matplotlib.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib import transforms
from matplotlib.axis import Axis
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.ticker import NullLocator

from crane_sim.io.tick_labels import LabelLayouts, TickLabels

__all__ = ["batch_ticks"]

_CLOSE = 1e-10
"""A location this share of the view interval outside it is still drawn (as matplotlib does)."""


def batch_ticks(fig: Figure, renderer: Any) -> None:
    """Batch the ticks of every visible 2D axes of ``fig`` (rendered by ``renderer``)."""
    layouts = LabelLayouts()  # the figure's distinct tick labels, laid out once
    for ax in fig.axes:
        if ax.name != "rectilinear" or not ax.get_visible():
            continue
        ax.apply_aspect()  # the final view limits (an equal aspect moves them)
        for axis in (ax.xaxis, ax.yaxis):
            if _batchable(axis):
                _batch_axis(axis, renderer, layouts)


def _batchable(axis: Axis) -> bool:
    tick = axis.majorTicks[0]  # its properties are the axis' tick style
    return (
        axis.get_visible()
        and axis.get_scale() == "linear"
        and isinstance(axis.get_minor_locator(), NullLocator)
        and not isinstance(axis.get_major_locator(), NullLocator)
        and not tick.tick2line.get_visible()
        and not tick.label2.get_visible()
        and tick.label1.get_rotation() == 0.0
        and axis.get_label_position() in ("bottom", "left")
    )


def _batch_axis(axis: Axis, renderer: Any, layouts: LabelLayouts) -> None:
    """Draw ``axis``' major ticks with batched artists (unless its formatter wants an offset)."""
    locs = np.asarray(axis.get_major_locator()(), dtype=float)
    formatter = axis.get_major_formatter()
    labels = formatter.format_ticks(locs)
    if formatter.get_offset():
        return
    low, high = sorted(axis.get_view_interval())
    slack = _CLOSE * (high - low)
    inside = (locs >= low - slack) & (locs <= high + slack)
    locs, labels = locs[inside], [label for label, keep in zip(labels, inside, strict=True) if keep]
    ax, tick, is_x = axis.axes, axis.majorTicks[0], axis.axis_name == "x"
    axis.set_major_locator(NullLocator())  # matplotlib's own ticks: none left to draw
    zorder = axis.get_zorder()

    def placed(a: Any, b: Any) -> tuple[Any, Any]:  # (along the axis, across it) -> (x, y)
        return (a, b) if is_x else (b, a)

    if locs.size:
        _add_line(
            ax,
            tick.gridline,
            placed(np.repeat(locs, 3), np.tile([0.0, 1.0, np.nan], locs.size)),
            zorder,
        )
        _add_line(ax, tick.tick1line, placed(locs, np.zeros_like(locs)), zorder)
    extents = []
    if tick.label1.get_visible():
        pad = tick.get_pad() + tick.get_tick_padding()
        text_transform = ax.get_xaxis_text1_transform if is_x else ax.get_yaxis_text1_transform
        where, va, ha = text_transform(pad)
        like = Text(fontproperties=tick.label1.get_fontproperties(),
                    color=tick.label1.get_color(), va=va, ha=ha, transform=where,
                    clip_on=False, zorder=zorder)  # fmt: skip
        points = np.column_stack(placed(locs, np.zeros_like(locs)))
        tick_labels = TickLabels(like, points, labels, layouts)
        ax.add_artist(tick_labels)
        tick_labels.set_clip_on(False)
        extents = tick_labels.window_extents(renderer)
    _place_label(axis, extents)


def _add_line(ax: Any, line: Line2D, data: tuple[np.ndarray, np.ndarray], zorder: float) -> None:
    """The tick's own ``line`` (its transform, colour, marker, clip), if visible, moved to every
    location and drawn by the axes (the tick itself is drawn no more).

    Added as a plain artist: ``add_line`` would count the locations as data and move the limits.
    """
    if not line.get_visible():
        return
    clipped = line.get_clip_box() is not None or line.get_clip_path() is not None
    line.set_data(*data)
    line.set_zorder(zorder)
    ax.add_artist(line)
    line.set_clip_on(clipped)  # add_artist clips to the axes: a grid line is, a tick mark is not


def _place_label(axis: Axis, extents: list[transforms.Bbox]) -> None:
    """The axis label beyond the tick labels and the spine by the label pad, as matplotlib puts it
    (an offset in inches from the axes' edge, so it holds at the DPI of any output format)."""
    ax = axis.axes
    fig = ax.get_figure(root=True)
    dpi = fig.dpi
    pad = axis.labelpad * dpi / 72
    if axis.axis_name == "x":
        edge = transforms.Bbox.union([*extents, _spine_extent(ax, "bottom")]).y0 - pad
        shift = transforms.ScaledTranslation(0, (edge - ax.bbox.y0) / dpi, fig.dpi_scale_trans)
        axis.set_label_coords(0.5, 0.0, transform=ax.transAxes + shift)
    else:
        edge = transforms.Bbox.union([*extents, _spine_extent(ax, "left")]).x0 - pad
        shift = transforms.ScaledTranslation((edge - ax.bbox.x0) / dpi, 0, fig.dpi_scale_trans)
        axis.set_label_coords(0.0, 0.5, transform=ax.transAxes + shift)


def _spine_extent(ax: Any, side: str) -> transforms.Bbox:
    """The extent of ``ax``'s spine on ``side`` without tick marks (matplotlib's has none of a
    batched axis): the axes' edge for a spine in its place (``Spine.get_window_extent`` would make
    a minor Tick to find none), else what the spine says."""
    spine = ax.spines.get(side)
    if spine is None or spine.get_position() == ("outward", 0.0):
        return ax.bbox
    return spine.get_window_extent()
