"""Measurement rasters (the paper's Figure 4) as compact PNG images, drawn with matplotlib.

One row per episode, one pixel column per decision: ``measure`` entries in orange
(measured step) and blue (not), ``macro`` entries coloured by the decision's k (blue
1, yellow 2, red 3 or more). Each episode is :data:`ROW_PIXELS` pixel rows and one
blank row; the page scales the image up with ``image-rendering: pixelated``. A raster
of 200 episodes of 1,000 decisions is a few KB (an SVG ``<rect>`` per decision was
~60 bytes each).
"""

from __future__ import annotations

import base64
import io
from collections.abc import Sequence

import numpy as np

#: Measure: orange measured, blue not (the paper's colours).
MEASURE_COLOURS = {"1": "#ff7f0e", "0": "#1f77b4"}
#: Macro: k = 1 blue, k = 2 yellow, anything larger :data:`MACRO_OTHER`.
MACRO_COLOURS = {"1": "#1f77b4", "2": "#ffbf00"}
MACRO_OTHER = "#d62728"
#: Pixel rows per episode (then one blank row between episodes).
ROW_PIXELS = 3


def _rgba(colour: str) -> tuple[int, int, int, int]:
    value = colour.lstrip("#")
    return int(value[0:2], 16), int(value[2:4], 16), int(value[4:6], 16), 255


def raster_array(rasters: Sequence[str], interface: str) -> np.ndarray:
    """The raster as an RGBA ``uint8`` image, ``(episodes * (ROW_PIXELS + 1), longest, 4)``;
    cells past an episode's end are transparent.

    Example:
        >>> image = raster_array(["101", "0"], "measure")
        >>> image.shape
        (8, 3, 4)
        >>> image[0, 0].tolist(), image[0, 1].tolist(), image[4, 1].tolist()
        ([255, 127, 14, 255], [31, 119, 180, 255], [0, 0, 0, 0])
    """
    if interface not in ("measure", "macro"):
        raise ValueError(f"interface must be 'measure' or 'macro'; got {interface!r}")
    table = np.zeros((256, 4), np.uint8)
    if interface == "measure":
        colours = MEASURE_COLOURS
    else:
        table[:] = _rgba(MACRO_OTHER)  # k >= 3
        colours = MACRO_COLOURS
    for ch, colour in colours.items():
        table[ord(ch)] = _rgba(colour)
    width = max((len(r) for r in rasters), default=0)
    image = np.zeros((len(rasters) * (ROW_PIXELS + 1), max(width, 1), 4), np.uint8)
    for i, raster in enumerate(rasters):
        codes = np.frombuffer(raster.encode("ascii", "replace"), np.uint8)
        top = i * (ROW_PIXELS + 1)
        image[top : top + ROW_PIXELS, : len(codes)] = table[codes]
    return image


def raster_png(rasters: Sequence[str], interface: str) -> bytes:
    """The raster as PNG bytes (``matplotlib.image.imsave``, no axes: the page labels it).

    Example:
        >>> raster_png(["101", "0"], "measure")[:8]
        b'\\x89PNG\\r\\n\\x1a\\n'
    """
    from matplotlib.image import imsave

    buffer = io.BytesIO()
    imsave(buffer, raster_array(rasters, interface), format="png")
    return buffer.getvalue()


def raster_data_uri(rasters: Sequence[str], interface: str) -> str:
    """The raster PNG as a ``data:`` URI (the page stays one self-contained file)."""
    return "data:image/png;base64," + base64.b64encode(raster_png(rasters, interface)).decode()
