"""2D axes that make their tick objects only when something asks for them.

Matplotlib means an axis' ticks to be lazy (``Axis.majorTicks`` makes its first
:class:`~matplotlib.axis.Tick` on first use), but clearing an Axes asks for them anyway: its
``grid`` calls ``set_tick_params``, which styles the existing ticks, and ``set_clip_path`` clips
them to the axes patch, so every new Axes makes four Ticks (major and minor, x and y: two lines,
a grid line and two texts each), about half the cost of making a figure's panels; batched ticks
(:mod:`crane_sim.io.batched_ticks`) then draw none of them. On :class:`PanelAxes` both keep the
style and the clip for the ticks made later (which matplotlib makes from the axis' stored tick
parameters, as it makes every tick after the first) and apply them to the ticks already made, so
a tick is made only where it is drawn or its style read. The figure is the same.
"""

from __future__ import annotations

from typing import Any

from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.axis import Axis, XAxis, YAxis

__all__ = ["PanelAxes"]

_TICK_LISTS = ("majorTicks", "minorTicks")


class _LazyTicks(Axis):
    """An axis whose styling and clipping wait for its ticks instead of making them."""

    _tick_clip: tuple[Any, Any] | None = None

    def _made_ticks(self) -> list[Any]:
        """The ticks made so far (the lazy lists left alone)."""
        return [tick for name in _TICK_LISTS for tick in vars(self).get(name, ())]

    def set_clip_path(self, path: Any, transform: Any = None) -> None:
        Artist.set_clip_path(self, path, transform)
        self._tick_clip = (path, transform)
        for tick in self._made_ticks():
            tick.set_clip_path(path, transform)
        self.stale = True

    def _get_tick(self, major: bool) -> Any:
        tick = super()._get_tick(major)
        if self._tick_clip is not None:
            tick.set_clip_path(*self._tick_clip)
        return tick

    def set_tick_params(self, which: str = "major", reset: bool = False, **kwargs: Any) -> None:
        unmade = [name for name in _TICK_LISTS if name not in vars(self)]
        for name in unmade:  # nothing to restyle: the parameters are kept for the ticks to come
            setattr(self, name, [])
        try:
            super().set_tick_params(which, reset, **kwargs)
        finally:
            for name in unmade:
                if vars(self).get(name) == []:
                    delattr(self, name)  # lazy again


class _XAxis(_LazyTicks, XAxis):
    pass


class _YAxis(_LazyTicks, YAxis):
    pass


class PanelAxes(Axes):
    """A plain 2D :class:`~matplotlib.axes.Axes` (``name`` "rectilinear") whose axes make their
    ticks lazily; pass ``axes_class=PanelAxes`` to ``add_subplot`` or ``subplot_kw`` of
    ``subplots``."""

    def _init_axis(self) -> None:  # matplotlib's own, with the lazy axes
        self.xaxis = _XAxis(self, clear=False)
        self.spines.bottom.register_axis(self.xaxis)
        self.spines.top.register_axis(self.xaxis)
        self.yaxis = _YAxis(self, clear=False)
        self.spines.left.register_axis(self.yaxis)
        self.spines.right.register_axis(self.yaxis)
