"""Batched ticks (crane_sim.io.batched_ticks) draw the image matplotlib's own ticks draw."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from crane_sim.io import plots
from crane_sim.io.batched_ticks import batch_ticks
from crane_sim.io.panel_axes import PanelAxes
from crane_sim.io.plots import Curve, Panel, style_axes

SAME_PIXEL = 0
"""Largest difference of a pixel's channel [0-255]: none, the batched drawing is matplotlib's own
(its grid lines clipped to the axes as a tick's are; 8/255 where they were not)."""


def _time_panel(ax: Any) -> None:
    t = np.linspace(0.0, 20.0, 201)
    ax.plot(t, -99.0 + np.sin(t), label="M_w")
    ax.axhline(-98.2, linestyle="--")
    ax.set_xlim(0.0, 20.0)
    style_axes(ax, "t [s]", r"$M_w$ [N·m]")


def _equal_aspect(ax: Any) -> None:
    ax.plot([-2.0, 5.0], [2.0, 0.0], "o-")
    ax.set_aspect("equal", adjustable="datalim")  # the limits move at draw time
    style_axes(ax, "x [m]", "y [m]", "top view")


def _offset(ax: Any) -> None:
    ax.plot([0.0, 1.0], [1000.0, 1000.001])  # an offset text "+1e3": left to matplotlib
    style_axes(ax, "t [s]", "F [N]")


def _log(ax: Any) -> None:
    ax.semilogy([1.0, 2.0, 3.0], [1.0, 10.0, 1000.0])  # minor ticks: left to matplotlib
    style_axes(ax, "t [s]", "cond W")


def _label_right(ax: Any) -> None:
    _time_panel(ax)
    ax.yaxis.set_label_position("right")  # left to matplotlib, which places it by the far spine


def _moved_spine(ax: Any) -> None:
    _time_panel(ax)
    ax.spines["bottom"].set_position(("outward", 9))  # ticks, labels and x label move with it


def _styled_ticks(ax: Any) -> None:
    _time_panel(ax)
    ax.tick_params(labelsize=6, colors="tab:red", length=7, width=2, direction="inout")


BUILDS = [_time_panel, _equal_aspect, _offset, _log, _label_right, _moved_spine, _styled_ticks]


def _render(
    build: Callable[[Any], None], batched: bool, axes_class: type = Axes
) -> tuple[np.ndarray, Any]:
    fig = Figure(figsize=(4.0, 2.5), dpi=100)
    ax = fig.add_subplot(axes_class=axes_class)
    fig.subplots_adjust(left=0.25, bottom=0.25)
    build(ax)
    canvas = FigureCanvasAgg(fig)
    if batched:
        batch_ticks(fig, canvas.get_renderer())
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].astype(int), ax


@pytest.mark.parametrize(
    ("build", "batched_axes"),
    [
        (_time_panel, "xy"),
        (_equal_aspect, "xy"),
        (_offset, "x"),
        (_log, "x"),
        (_label_right, "x"),
        (_moved_spine, "xy"),
        (_styled_ticks, "xy"),
    ],
)
def test_batched_ticks_draw_the_same_image(build: Callable[[Any], None], batched_axes: str) -> None:
    own, _ = _render(build, batched=False)
    batched, ax = _render(build, batched=True)
    drawn_by_batch = {
        name
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis))
        if isinstance(axis.get_major_locator(), NullLocator)
    }
    assert drawn_by_batch == set(batched_axes)
    assert own.shape == batched.shape
    assert np.abs(own - batched).max() <= SAME_PIXEL


@pytest.mark.parametrize("batched", [False, True])
@pytest.mark.parametrize("build", BUILDS)
def test_panel_axes_draw_the_image_of_plain_axes(
    build: Callable[[Any], None], batched: bool
) -> None:
    """Ticks made late (PanelAxes) carry the style and clip given before: the same pixels."""
    plain, _ = _render(build, batched)
    panel, ax = _render(build, batched, PanelAxes)
    np.testing.assert_array_equal(panel, plain)
    assert isinstance(ax, PanelAxes)


def test_panel_axes_make_no_tick_until_one_is_asked_for() -> None:
    fig = Figure()
    ax = fig.add_subplot(axes_class=PanelAxes)
    _styled_ticks(ax)
    made = [name for axis in (ax.xaxis, ax.yaxis) for name in ("majorTicks", "minorTicks")
            if name in vars(axis)]  # fmt: skip
    assert made == []
    tick = ax.xaxis.majorTicks[0]  # made now, with the style given before
    assert tick.label1.get_fontsize() == 6
    assert tick.tick1line.get_markersize() == 7
    assert tick.gridline.get_visible()
    assert tick.gridline.get_clip_box() is not None  # clipped to the axes as matplotlib's


def test_a_run_figure_is_the_image_matplotlibs_own_ticks_draw(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A whole figure (PanelAxes, batched ticks and labels, write_png): matplotlib's pixels."""
    from PIL import Image

    t = np.linspace(0.0, 20.0, 401)
    panels = [
        Panel(r"$M_w$ [N·m]", (Curve(300.0 * np.sin(t), "run"),), (250.0, -250.0), "use 83 %"),
        Panel(r"$\dot{s}$ [1/s]", (Curve(np.cos(t) / 7.0, "run"),)),
        Panel("F [kN]", (Curve(-0.004 * t**2),)),
    ]

    def draw(name: str) -> np.ndarray:
        path = plots.time_figure(t, panels, "Fig. 0: a test", tmp_path / name, ncols=2,
                                 marks=(5.0, 15.0))  # fmt: skip
        with Image.open(path) as image:
            return np.asarray(image.convert("RGB"))

    ours = draw("ours.png")

    def matplotlib_save(fig: Figure, path: Any) -> Any:
        fig.set_dpi(plots.DPI)
        FigureCanvasAgg(fig)
        fig.savefig(path, dpi=plots.DPI)
        return path

    monkeypatch.setattr(plots, "save_figure", matplotlib_save)
    own = draw("own.png")
    assert ours.shape == own.shape
    np.testing.assert_array_equal(ours, own)
