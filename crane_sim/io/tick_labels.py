"""The tick labels of an axis drawn as one artist: each distinct label laid out once, then placed.

Matplotlib lays out every :class:`~matplotlib.text.Text` anew at every draw (font metrics,
alignment), and its Agg renderer lays out the string's glyphs once more before rendering them
one by one: ~0.45 ms per tick label, the largest part of drawing a run's figures. Their tick
labels are a few distinct strings repeated over the panels ("0", "5", ..., "20" under every time
axis). :class:`TickLabels` draws the labels of one axis, all in the style of one template Text
(font, colour, alignment, transform):

* each distinct string is laid out once per figure and renderer (:class:`LabelLayouts`, shared
  by a figure's axes): where its line starts and its bounding box, relative to its position;
* on the Agg canvas its glyphs are rendered at every label's position by the same FreeType calls,
  at the same sub-pixel offsets, as matplotlib's own ``RendererAgg.draw_text`` (the same pixels);
* anything else (SVG, PDF, math text, several lines, a matplotlib without that glyph interface)
  is drawn by the template Text itself, moved to each label: what matplotlib draws.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib import artist as martist
from matplotlib import colors as mcolors
from matplotlib import ft2font
from matplotlib.backends.backend_agg import RendererAgg, get_hinting_flag
from matplotlib.text import Text
from matplotlib.transforms import Bbox

__all__ = ["LabelLayouts", "TickLabels"]

_GLYPH_API = hasattr(ft2font, "RenderMode") and all(
    hasattr(ft2font.FT2Font, name) for name in ("_layout", "_set_transform", "_render_glyph")
)
"""matplotlib >= 3.11 renders text glyph by glyph through these; older ones are drawn by Text."""
_UNROTATED = ((0x10000, 0), (0, 0x10000))
"""FreeType's 16.16 transform of an unrotated glyph (matplotlib's own for angle 0)."""
_SUBPIXELS = 0x40
"""FreeType's 26.6 fixed point: 64 sub-pixels per pixel."""


@dataclass(frozen=True)
class _Layout:
    """One label's string laid out: ``origin`` where its line is drawn and ``extent`` (x0, y0,
    x1, y1) of its bounding box, both in pixels from the label's position; ``glyphs`` (font,
    glyph index, dx, dy) for the Agg canvas, None where the template Text draws it."""

    origin: tuple[float, float]
    extent: tuple[float, float, float, float]
    glyphs: tuple[tuple[Any, int, float, float], ...] | None


class LabelLayouts:
    """The layouts of a figure's distinct labels (string, font, alignment) for one renderer and
    DPI; a draw by another renderer or at another DPI lays them out anew."""

    def __init__(self) -> None:
        self._renderer: Any = None
        self._dpi = 0.0
        self._layouts: dict[tuple[Any, ...], _Layout] = {}

    def get(self, like: Text, texts: Sequence[str], renderer: Any) -> list[_Layout]:
        """The layouts of ``texts`` in the style of the template ``like``, drawn by ``renderer``."""
        dpi = like.get_figure(root=True).dpi
        if self._renderer is None or self._renderer() is not renderer or self._dpi != dpi:
            self._renderer, self._dpi, self._layouts = weakref.ref(renderer), dpi, {}
        style = (like.get_fontproperties(), like.get_horizontalalignment(),
                 like.get_verticalalignment(), like.get_rotation(), like.get_fontfeatures(),
                 like.get_language())  # fmt: skip
        layouts = []
        for text in texts:
            layout = self._layouts.get((text, *style))
            if layout is None:
                layout = self._layouts[(text, *style)] = _lay_out(like, text, renderer)
            layouts.append(layout)
        return layouts


def _lay_out(like: Text, text: str, renderer: Any) -> _Layout:
    """Lay ``text`` out as matplotlib's Text does (its private ``_get_layout``, relative to the
    position) and, on Agg, its glyphs as ``RendererAgg.draw_text`` does (``FT2Font._layout``)."""
    like.set_text(text)
    box, lines, _ = like._get_layout(renderer)
    extent = (box.x0, box.y0, box.x1, box.y1)
    line, _, origin = lines[0]
    glyphs = None
    plain, ismath = like._preprocess_math(line)
    if (
        _GLYPH_API
        and isinstance(renderer, RendererAgg)
        and len(lines) == 1
        and ismath is False
        and like.get_rotation() == 0.0
        and not like.get_path_effects()
    ):
        font = renderer._prepare_font(like.get_fontproperties())
        items = font._layout(plain, flags=get_hinting_flag(), features=like.get_fontfeatures(),
                             language=like.get_language())  # fmt: skip
        glyphs = tuple((item.ft_object, item.glyph_index, item.x, item.y) for item in items)
    return _Layout(origin, extent, glyphs)


class TickLabels(martist.Artist):
    """The labels ``texts`` at ``points`` (in the template's coordinates), drawn as the template
    Text ``like`` would draw each of them; ``layouts`` is shared by the figure's axes."""

    def __init__(
        self, like: Text, points: np.ndarray, texts: Sequence[str], layouts: LabelLayouts
    ) -> None:
        super().__init__()
        keep = [k for k, text in enumerate(texts) if text]
        self._like = like
        self._points = np.asarray(points, dtype=float).reshape(-1, 2)[keep]
        self._texts = [texts[k] for k in keep]
        self._layouts = layouts
        self.set_zorder(like.get_zorder())

    def set_figure(self, fig: Any) -> None:
        super().set_figure(fig)
        self._like.set_figure(fig)

    def _placed(self, renderer: Any) -> list[tuple[float, float, int, _Layout]]:
        """(x, y) in pixels, index and layout of every label at a finite position."""
        xy = self._like.get_transform().transform(self._points).tolist()
        layouts = self._layouts.get(self._like, self._texts, renderer)
        return [
            (x, y, k, layout)
            for k, ((x, y), layout) in enumerate(zip(xy, layouts, strict=True))
            if math.isfinite(x) and math.isfinite(y)
        ]

    def window_extents(self, renderer: Any) -> list[Bbox]:
        """The bounding box of every label in pixels (as each Text's ``get_window_extent``)."""
        return [
            Bbox.from_extents(x + x0, y + y0, x + x1, y + y1)
            for x, y, _, layout in self._placed(renderer)
            for x0, y0, x1, y1 in [layout.extent]
        ]

    def get_window_extent(self, renderer: Any = None) -> Bbox:
        """The union of the labels' bounding boxes."""
        renderer = renderer or self.get_figure(root=True)._get_renderer()
        extents = self.window_extents(renderer)
        return Bbox.union(extents) if extents else Bbox.null()

    @martist.allow_rasterization
    def draw(self, renderer: Any) -> None:
        if not self.get_visible():
            return
        like = self._like
        placed = self._placed(renderer)
        gc = renderer.new_gc()
        gc.set_foreground(mcolors.to_rgba(like.get_color()), isRGBA=True)
        gc.set_alpha(like.get_alpha())
        gc.set_url(like.get_url())
        gc.set_antialiased(like.get_antialiased())
        gc.set_snap(like.get_snap())
        like._set_gc_clip(gc)
        sized: set[Any] = set()  # fonts at the labels' size (FreeType's set_size: ~30 µs a call)
        for x, y, k, layout in placed:
            if layout.glyphs is None:
                like.set_text(self._texts[k])
                like.set_position(self._points[k])
                like.draw(renderer)
                sized.clear()  # the Text may have sized a font it shares with the labels
            else:
                _draw_glyphs(renderer, gc, x, y, layout, like.get_fontproperties(), sized)
        gc.restore()
        self.stale = False


def _draw_glyphs(renderer: RendererAgg, gc: Any, x: float, y: float, layout: _Layout,
                 prop: Any, sized: set[Any]) -> None:  # fmt: skip
    """``layout``'s glyphs at the label position (x, y): the arithmetic of matplotlib 3.11's
    ``Text.draw`` and ``RendererAgg._draw_text_glyphs_and_boxes`` for an unrotated line, each
    font set to the size once (matplotlib sets it for every glyph; ``sized`` are those set)."""
    height = renderer.height
    line_x = layout.origin[0] + x
    line_y = renderer.get_canvas_width_height()[1] - (layout.origin[1] + y)  # y downwards
    size, dpi = prop.get_size_in_points(), renderer.dpi
    flags = get_hinting_flag()
    mode = ft2font.RenderMode.NORMAL if gc.get_antialiased() else ft2font.RenderMode.MONO
    for font, index, dx, dy in layout.glyphs:
        if font not in sized:
            font.set_size(size, dpi)
            sized.add(font)
        font._set_transform(
            _UNROTATED,
            [round(_SUBPIXELS * (line_x + dx)), round(_SUBPIXELS * (height - line_y + dy))],
        )
        bitmap = font._render_glyph(index, flags, mode)
        buffer = bitmap.buffer
        if not gc.get_antialiased():
            buffer *= 0xFF
        renderer._renderer.draw_text_image(
            buffer, bitmap.left, int(height) - bitmap.top + buffer.shape[0], 0, gc
        )
