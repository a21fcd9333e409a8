"""A rendered image written as a PNG file, fast: no row filters, deflated by ISA-L at level 1.

Pillow (matplotlib's PNG writer) tries its five row filters on every row to pick the best; on a
figure (mostly white, thin lines) that costs ~2/3 of the writing time and buys nothing at zlib's
fastest level. :func:`write_png` writes rows unfiltered (PNG filter type 0), 8-bit RGB when every
pixel is opaque (a figure: a quarter fewer bytes to compress), RGBA otherwise. The image data is
a zlib stream as the PNG format has it, made by Intel's ISA-L (``isal.isal_zlib``): ~5x faster than
zlib's fastest level on a run's figures (6 against 31 ms for fig5_motion), and a few % smaller.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
from isal import isal_zlib

__all__ = ["PNG_COMPRESSION", "write_png"]

PNG_COMPRESSION = 1
"""ISA-L level of the image data (0-3): level 0 is no faster on a figure and ~20 % larger."""
_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_COLOR_TYPES = {3: 2, 4: 6}  # channels -> PNG colour type (truecolour, truecolour with alpha)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def write_png(path: Path, rgba: np.ndarray) -> Path:
    """Write ``rgba`` (height, width, 4) uint8 to ``path`` as a PNG file; return the path."""
    image = np.asarray(rgba, dtype=np.uint8)
    if image.ndim != 3 or image.shape[2] != 4:
        raise ValueError(f"write_png needs an (height, width, 4) image, got shape {image.shape}")
    height, width = image.shape[:2]
    channels = 3 if image[..., 3].min() == 255 else 4
    rows = np.empty((height, 1 + width * channels), dtype=np.uint8)
    rows[:, 0] = 0  # filter type 0
    pixels = rows[:, 1:].reshape(height, width, channels)  # a view: splits a contiguous axis
    for channel in range(channels):  # the one copy, a channel at a time: 3x faster than at once
        pixels[..., channel] = image[..., channel]
    header = struct.pack(">IIBBBBB", width, height, 8, _COLOR_TYPES[channels], 0, 0, 0)
    data = isal_zlib.compress(rows, PNG_COMPRESSION)  # the array itself: no copy to bytes
    Path(path).write_bytes(
        _SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", data) + _chunk(b"IEND", b"")
    )
    return Path(path)
