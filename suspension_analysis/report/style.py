"""Colours and names shared by the report's figures and tables and the live view (numpy only)."""

from __future__ import annotations

import numpy as np

from suspension_analysis import CORNER_SUFFIXES, CORNERS

CORNER_COLOURS: dict[str, str] = {"fl": "#0072B2", "fr": "#D55E00", "rl": "#009E73", "rr": "#E69F00"}
"""Colour of each corner everywhere (Okabe-Ito, colour-blind safe): front left blue, front right
vermilion, rear left green, rear right amber."""

CORNER_LABELS: dict[str, str] = {s: n.replace("_", " ") for s, n in zip(CORNER_SUFFIXES, CORNERS, strict=True)}
"""Readable name of each corner (``"front left"``…), keyed by the column suffix."""

BALANCE_COLOURS: dict[str, str] = {"neutral": "#BBBBBB", "understeer": "#56B4E9", "oversteer": "#CC79A7"}
"""Colour of each balance state (track map, yaw-moment shading)."""

VIRIDIS: tuple[str, ...] = ("#440154", "#3b528b", "#21918c", "#5ec962", "#fde725")
"""Stops of matplotlib's viridis at 0, 1/4, 1/2, 3/4 and 1 (perceptually uniform, colour-blind safe)."""


def lap_colours(n: int) -> list[str]:
    """``n`` colours in lap order along viridis (first lap dark purple, last yellow-green), as ``#rrggbb``.

    Linear interpolation in RGB between the :data:`VIRIDIS` stops; the last stop is left out above
    one lap (pale yellow is hard to read on white), so laps run from 0 to 0.85 of the scale."""
    stops = np.array([[int(c[i : i + 2], 16) for i in (1, 3, 5)] for c in VIRIDIS], np.float64)
    where = np.zeros(1) if n <= 1 else np.linspace(0.0, 0.85, n)
    pos = np.linspace(0.0, 1.0, len(VIRIDIS))
    rgb = np.stack([np.interp(where, pos, stops[:, k]) for k in range(3)], axis=1)
    return ["#{:02x}{:02x}{:02x}".format(*(int(round(v)) for v in row)) for row in rgb]
