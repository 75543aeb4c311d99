"""Colours and names shared by the report's figures and tables and the live view (no imports beyond the
package's corner names)."""

from __future__ import annotations

from suspension_analysis import CORNER_SUFFIXES, CORNERS

CORNER_COLOURS: dict[str, str] = {"fl": "#0072B2", "fr": "#D55E00", "rl": "#009E73", "rr": "#E69F00"}
"""Colour of each corner everywhere (Okabe-Ito, colour-blind safe): front left blue, front right
vermilion, rear left green, rear right amber."""

CORNER_LABELS: dict[str, str] = {s: n.replace("_", " ") for s, n in zip(CORNER_SUFFIXES, CORNERS, strict=True)}
"""Readable name of each corner (``"front left"``…), keyed by the column suffix."""

BALANCE_COLOURS: dict[str, str] = {"neutral": "#BBBBBB", "understeer": "#56B4E9", "oversteer": "#CC79A7"}
"""Colour of each balance state (track map, yaw-moment shading)."""

VIRIDIS: tuple[str, ...] = ("#440154", "#482878", "#3e4989", "#31688e", "#26828e", "#1f9e89", "#35b779", "#6ece58",
                           "#b5de2b")
"""matplotlib's viridis from 0 to 0.9 in nine steps (perceptually uniform, colour-blind safe; the pale
yellow end is left out, hard to read on white)."""

BEST_LAP_COLOUR = "#111111"
"""The best lap is drawn near-black and thick in every lap overlay; the other laps along :data:`VIRIDIS`."""


def lap_colours(n: int) -> list[str]:
    """``n`` colours in lap order along :data:`VIRIDIS` (first lap dark purple, last yellow-green): the
    nearest of its steps to ``i / (n - 1)`` of the way along."""
    if n <= 1:
        return [VIRIDIS[0]] * n
    return [VIRIDIS[round(i * (len(VIRIDIS) - 1) / (n - 1))] for i in range(n)]
