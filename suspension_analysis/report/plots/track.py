"""The report's track figures (filled in by their module's builders)."""

from __future__ import annotations

from suspension_analysis.report.plots.base import PlotSpec

FIGURES: tuple[PlotSpec, ...] = ()
"""This module's figures, in page order."""
