"""Colours shared by the report's figures and the live view (light: no matplotlib import)."""

from __future__ import annotations

CORNER_COLOURS: dict[str, str] = {"fl": "#0072B2", "fr": "#D55E00", "rl": "#009E73", "rr": "#E69F00"}
"""Colour of each corner everywhere (Okabe-Ito, colour-blind safe): front left blue, front right
vermilion, rear left green, rear right amber."""

BALANCE_COLOURS: dict[str, str] = {"neutral": "#BBBBBB", "understeer": "#56B4E9", "oversteer": "#CC79A7"}
"""Colour of each balance state (track map, yaw-moment shading)."""
