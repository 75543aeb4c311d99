"""Corners of the track, numbered from the racing line (see :class:`TrackCorner`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TrackCorner:
    """One corner of the track, in lap distance from the start/finish line (m).

    Attributes:
        number: 1, 2, … in driving order from the start/finish line.
        start_m, apex_m, end_m: lap distance of the corner's entry, apex (peak curvature) and exit, m.
        direction: +1 a left-hand corner (turning towards +y of the body, ISO 8855), -1 a right-hander.
    """

    number: int
    start_m: float
    apex_m: float
    end_m: float
    direction: int
