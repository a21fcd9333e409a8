"""TickLabels (crane_sim.io.tick_labels) draw what one matplotlib Text per label draws."""

from __future__ import annotations

import io
import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

from crane_sim.io.tick_labels import LabelLayouts, TickLabels

# labels at fractional pixel positions (the glyphs' sub-pixel offsets), repeated strings (laid
# out once), a unicode minus, an empty label (skipped), math text and two lines (drawn by Text)
LABELS = ["0", "−2.5", "10", "0", "", "10", "$\\alpha_1$", "a\nb", "117.25"]
POINTS = np.column_stack([np.linspace(0.07, 0.93, len(LABELS)), np.linspace(0.1, 0.85, 9)])
STYLES = [
    {"ha": "center", "va": "top", "color": "tab:red", "size": 9.0},
    {"ha": "right", "va": "center_baseline", "color": "0.2", "size": 11.5},
    {"ha": "left", "va": "baseline", "color": "black", "size": 7.0, "alpha": 0.6},
]


def _figure() -> tuple[Figure, FigureCanvasAgg]:
    fig = Figure(figsize=(4.1, 2.3), dpi=137)
    return fig, FigureCanvasAgg(fig)


def _like(fig: Figure, style: dict) -> Text:
    return Text(transform=fig.transFigure, clip_on=False, **style)


def _texts(fig: Figure, style: dict) -> list[Text]:
    """One matplotlib Text per label: the reference."""
    texts = [Text(x, y, label, transform=fig.transFigure, **style) for (x, y), label in
             zip(POINTS, LABELS, strict=True)]  # fmt: skip
    for text in texts:
        fig.add_artist(text)
    return texts


def _batched(fig: Figure, style: dict) -> TickLabels:
    labels = TickLabels(_like(fig, style), POINTS, LABELS, LabelLayouts())
    fig.add_artist(labels)
    return labels


def _pixels(canvas: FigureCanvasAgg) -> np.ndarray:
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


@pytest.mark.parametrize("style", STYLES)
def test_tick_labels_draw_the_pixels_of_one_text_per_label(style: dict) -> None:
    fig, canvas = _figure()
    _texts(fig, style)
    own = _pixels(canvas)
    fig, canvas = _figure()
    _batched(fig, style)
    batched = _pixels(canvas)
    assert (own[..., :3] < 250).any()  # something was drawn
    np.testing.assert_array_equal(batched, own)


def test_tick_labels_window_extents_are_the_texts() -> None:
    fig, canvas = _figure()
    renderer = canvas.get_renderer()
    texts = _texts(fig, STYLES[1])
    batched = _batched(fig, STYLES[1])
    expected = [t.get_window_extent(renderer).extents for t in texts if t.get_text()]
    got = [box.extents for box in batched.window_extents(renderer)]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    union = batched.get_window_extent(renderer).extents
    np.testing.assert_allclose(union[:2], np.min(expected, axis=0)[:2], atol=1e-9)
    np.testing.assert_allclose(union[2:], np.max(expected, axis=0)[2:], atol=1e-9)


@pytest.mark.parametrize("file_format", ["svg", "pdf"])
def test_tick_labels_in_vector_formats_are_the_texts(file_format: str) -> None:
    """SVG and PDF get each label from the template Text: the same file as one Text per label."""
    outputs = []
    for build in (_texts, _batched):
        fig, _ = _figure()
        build(fig, STYLES[0])
        buffer = io.BytesIO()
        undated = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}[file_format]
        fig.savefig(buffer, format=file_format, metadata=undated)
        outputs.append(buffer.getvalue())
    own, batched = outputs
    if file_format == "svg":  # the drawn strings, in order, are comments in the SVG
        shown = re.findall(rb"<!-- (.*?) -->", own)
        assert [line for label in LABELS for line in label.split("\n") if line] == [
            text.decode() for text in shown
        ]
        assert re.findall(rb"<!-- (.*?) -->", batched) == shown
    assert batched == own


def test_layouts_are_made_once_per_distinct_label_and_anew_at_another_dpi() -> None:
    fig, canvas = _figure()
    layouts = LabelLayouts()
    like = _like(fig, STYLES[0])
    like.set_figure(fig)
    renderer = canvas.get_renderer()
    first, again, zero = layouts.get(like, ["10", "10", "0"], renderer)
    assert again is first
    assert zero is not first
    assert layouts.get(like, ["10"], renderer) == [first]
    fig.set_dpi(2 * fig.dpi)
    renderer = canvas.get_renderer()
    (doubled,) = layouts.get(like, ["10"], renderer)
    np.testing.assert_allclose(np.array(doubled.extent), 2 * np.array(first.extent), atol=1.0)
