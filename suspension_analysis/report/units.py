"""Numbers as an engineer reads them: lap times as ``m:ss.sss``, speeds in km/h beside m/s."""

from __future__ import annotations

import math

KMH_PER_MPS = 3.6
"""km/h per m/s (3600 s/h / 1000 m/km)."""


def lap_time_text(seconds: float | None) -> str:
    """A lap time as ``m:ss.sss`` (e.g. 83.4567 s -> ``1:23.457``); rounded to the millisecond first,
    so that 59.9996 s reads ``1:00.000`` and never ``0:60.000``. ``–`` for NaN or None."""
    if seconds is None or not math.isfinite(seconds):
        return "–"
    ms = int(round(seconds * 1000.0))
    sign = "-" if ms < 0 else ""
    minutes, rest = divmod(abs(ms), 60_000)
    return f"{sign}{minutes}:{rest // 1000:02d}.{rest % 1000:03d}"


def kmh(mps: float) -> float:
    """A speed in km/h from m/s."""
    return mps * KMH_PER_MPS


def speed_text(mps: float | None, digits: int = 1) -> str:
    """A headline speed: ``"250.3 km/h (69.5 m/s)"``; ``–`` for NaN or None."""
    if mps is None or not math.isfinite(mps):
        return "–"
    return f"{kmh(mps):.{digits}f} km/h ({mps:.{digits}f} m/s)"
