"""The report's interactive figures (plotly.js specifications built from numpy): :mod:`.base` holds the
figure type, the helpers and the page code that draws them; :mod:`.track` the track, lap and balance
figures against distance, :mod:`.chassis` ride heights, loads, aero, slip, transmissibility and dampers,
:mod:`.tyre` the tyre curves with the session's operating points."""

from __future__ import annotations

from suspension_analysis.report.plots import chassis, track, tyre
from suspension_analysis.report.plots.base import PlotSpec

FIGURES: tuple[PlotSpec, ...] = (*track.FIGURES, *chassis.FIGURES, *tyre.FIGURES)
"""Every figure section of the report, in page order."""
