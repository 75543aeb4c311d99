"""What the live view shows, built message by message from the output topics (no ROS, no HTTP here).

:class:`LiveState` keeps, thread-safely: the latest values; recent series decimated to ``plot_rate_hz``
over the last ``window_s``; the track (a point every ``track_spacing_m``); laps, found online by the
same rule as the offline report (a start/finish line through the first moving position, perpendicular
to the direction of travel; a lap ends at each forward crossing within the line's half width); and per
lap the engineer's key numbers (min/max ride height, peak load, time in under/oversteer, peak slip,
time saturated), accumulated from every message at full rate. Each message is assigned to a lap by its
stamp, so topics arriving late (slip after loads after odometry) still land in the right lap.
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from suspension_analysis.topics import OUTPUT_TOPICS as TOPICS

BALANCE_UNDERSTEER = 1
BALANCE_OVERSTEER = 2
MAX_SAMPLE_GAP_S = 0.1
"""A time step longer than this (a gap in the data) counts as this long in the time-in-state sums."""


@dataclass(frozen=True)
class LiveConfig:
    """Settings of the live view (``config/live_view.yaml``)."""

    window_s: float = 120.0
    plot_rate_hz: float = 10.0
    track_spacing_m: float = 2.0
    track_max_points: int = 20000
    gate_half_width_m: float = 25.0
    min_lap_s: float = 15.0
    moving_speed_mps: float = 0.5
    rate_window_s: float = 5.0


@dataclass
class LapStats:
    """Key numbers of one lap, accumulated message by message (per corner in the fixed order)."""

    ride_height_min_m: list[float] = field(default_factory=lambda: [math.inf] * 4)
    ride_height_max_m: list[float] = field(default_factory=lambda: [-math.inf] * 4)
    fz_max_n: list[float] = field(default_factory=lambda: [-math.inf] * 4)
    slip_angle_peak_rad: list[float] = field(default_factory=lambda: [0.0] * 4)
    slip_ratio_peak: list[float] = field(default_factory=lambda: [0.0] * 4)
    saturated_s: list[float] = field(default_factory=lambda: [0.0] * 4)
    speed_max_mps: float = 0.0
    understeer_s: float = 0.0
    oversteer_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        def clean(v: list[float]) -> list[float | None]:
            return [x if math.isfinite(x) else None for x in v]

        return {
            "ride_height_min_m": clean(self.ride_height_min_m),
            "ride_height_max_m": clean(self.ride_height_max_m),
            "fz_max_n": clean(self.fz_max_n),
            "slip_angle_peak_rad": clean(self.slip_angle_peak_rad),
            "slip_ratio_peak": clean(self.slip_ratio_peak),
            "saturated_s": clean(self.saturated_s),
            "speed_max_mps": self.speed_max_mps,
            "understeer_s": self.understeer_s,
            "oversteer_s": self.oversteer_s,
        }


class _Series:
    """One decimated series: the latest value in each bin of 1/plot_rate s, over the last window; a bin's
    time is its start (``k / plot_rate``)."""

    def __init__(self, period_s: float, window_s: float) -> None:
        self.period = period_s
        self.bins: deque[int] = deque(maxlen=int(window_s / period_s) + 2)
        self.v: deque[Any] = deque(maxlen=int(window_s / period_s) + 2)

    def add(self, t: float, value: Any) -> None:
        k = math.floor(t / self.period + 1e-9)
        if self.bins and k <= self.bins[-1]:
            if k == self.bins[-1]:
                self.v[-1] = value  # same bin: keep the latest
            return
        self.bins.append(k)
        self.v.append(value)

    def dump(self) -> dict[str, list[Any]]:
        return {"t": [k * self.period for k in self.bins], "v": list(self.v)}


class LiveState:
    """Thread-safe state of the live view; feed it with the ``on_*`` methods, read :meth:`snapshot`."""

    def __init__(self, config: LiveConfig | None = None) -> None:
        self.cfg = config or LiveConfig()
        self.lock = threading.Lock()
        self.t0_ns: int | None = None
        self.counts: dict[str, int] = dict.fromkeys(TOPICS, 0)
        self.arrivals: dict[str, deque[float]] = {t: deque(maxlen=20000) for t in TOPICS}
        self.latest: dict[str, Any] = {}
        period = 1.0 / self.cfg.plot_rate_hz
        self.series = {
            k: _Series(period, self.cfg.window_s)
            for k in ("speed_mps", "fz_n", "ride_height_m", "slip_angle_rad", "yaw_moment_nm")
        }
        self.track_x: deque[float] = deque(maxlen=self.cfg.track_max_points)
        self.track_y: deque[float] = deque(maxlen=self.cfg.track_max_points)
        self.position: tuple[float, float] | None = None
        # Laps: crossing times (s); crossings[0] is the start of motion (the start of lap 1).
        self.crossings: list[float] = []
        self.gate: tuple[float, float, float, float] | None = None  # x, y, forward x, forward y
        self._prev_xy_t: tuple[float, float, float] | None = None
        self.lap_stats: dict[int, LapStats] = {}
        self._last_state_t: float | None = None
        self._last_slip_t: float | None = None
        self.diagnostics: dict[str, dict[str, Any]] = {}

    # ------------------------------------------------------------------ helpers
    def _t(self, stamp_ns: int) -> float:
        if self.t0_ns is None:
            self.t0_ns = stamp_ns
        return (stamp_ns - self.t0_ns) * 1e-9

    def _count(self, topic: str) -> None:
        self.counts[topic] += 1
        self.arrivals[topic].append(time.monotonic())

    def _lap_of(self, t: float) -> int:
        """1-based lap of time ``t`` (0 before the start of motion)."""
        return bisect.bisect_right(self.crossings, t)

    def _stats(self, t: float) -> LapStats | None:
        k = self._lap_of(t)
        if k == 0:
            return None
        return self.lap_stats.setdefault(k, LapStats())

    # ------------------------------------------------------------------ inputs
    def on_odometry(
        self, stamp_ns: int, x: float, y: float, speed_mps: float, vx_enu: float, vy_enu: float
    ) -> None:
        """``/fusion/odometry``: position ENU (m), speed (m/s) and the ENU velocity (m/s) for the heading."""
        with self.lock:
            self._count("/fusion/odometry")
            t = self._t(stamp_ns)
            self.position = (x, y)
            if (
                not self.track_x
                or math.hypot(x - self.track_x[-1], y - self.track_y[-1]) >= self.cfg.track_spacing_m
            ):
                self.track_x.append(x)
                self.track_y.append(y)
            self.series["speed_mps"].add(t, speed_mps)
            self.latest["speed_mps"] = speed_mps
            h = math.hypot(vx_enu, vy_enu)
            if self.gate is None:
                if h >= self.cfg.moving_speed_mps:
                    self.gate = (x, y, vx_enu / h, vy_enu / h)
                    self.crossings.append(t)
            else:
                gx, gy, fx, fy = self.gate
                along = (x - gx) * fx + (y - gy) * fy
                if self._prev_xy_t is not None:
                    px, py, pt = self._prev_xy_t
                    prev_along = (px - gx) * fx + (py - gy) * fy
                    if prev_along < 0.0 <= along:
                        a = prev_along / (prev_along - along)
                        side = ((px + a * (x - px)) - gx) * -fy + ((py + a * (y - py)) - gy) * fx
                        tc = pt + a * (t - pt)
                        if (
                            abs(side) <= self.cfg.gate_half_width_m
                            and tc - self.crossings[-1] >= self.cfg.min_lap_s
                        ):
                            self.crossings.append(tc)
            self._prev_xy_t = (x, y, t)
            st = self._stats(t)
            if st is not None:
                st.speed_max_mps = max(st.speed_max_mps, speed_mps)

    def on_corner_loads(self, stamp_ns: int, fz_n: list[float]) -> None:
        with self.lock:
            self._count("/chassis/corner_loads")
            t = self._t(stamp_ns)
            self.latest["fz_n"] = list(fz_n)
            self.series["fz_n"].add(t, list(fz_n))
            st = self._stats(t)
            if st is not None:
                st.fz_max_n = [
                    max(a, b) if math.isfinite(b) else a for a, b in zip(st.fz_max_n, fz_n, strict=True)
                ]

    def on_chassis_state(
        self,
        stamp_ns: int,
        yaw_moment_nm: float,
        balance: int,
        ride_height_m: list[float],
        ax_mps2: float,
        ay_mps2: float,
    ) -> None:
        with self.lock:
            self._count("/chassis/state")
            t = self._t(stamp_ns)
            self.latest.update(
                {
                    "yaw_moment_nm": yaw_moment_nm,
                    "balance": int(balance),
                    "ride_height_m": list(ride_height_m),
                    "ax_mps2": ax_mps2,
                    "ay_mps2": ay_mps2,
                }
            )
            self.series["ride_height_m"].add(t, list(ride_height_m))
            self.series["yaw_moment_nm"].add(t, yaw_moment_nm)
            dt = (
                0.0 if self._last_state_t is None else min(max(t - self._last_state_t, 0.0), MAX_SAMPLE_GAP_S)
            )
            self._last_state_t = t
            st = self._stats(t)
            if st is not None:
                st.ride_height_min_m = [
                    min(a, b) if math.isfinite(b) else a
                    for a, b in zip(st.ride_height_min_m, ride_height_m, strict=True)
                ]
                st.ride_height_max_m = [
                    max(a, b) if math.isfinite(b) else a
                    for a, b in zip(st.ride_height_max_m, ride_height_m, strict=True)
                ]
                if balance == BALANCE_UNDERSTEER:
                    st.understeer_s += dt
                elif balance == BALANCE_OVERSTEER:
                    st.oversteer_s += dt

    def on_tyre_slip(
        self, stamp_ns: int, slip_angle_rad: list[float], slip_ratio: list[float], saturated: list[bool]
    ) -> None:
        with self.lock:
            self._count("/tyres/slip")
            t = self._t(stamp_ns)
            self.latest.update(
                {
                    "slip_angle_rad": list(slip_angle_rad),
                    "slip_ratio": list(slip_ratio),
                    "saturated": [bool(s) for s in saturated],
                }
            )
            self.series["slip_angle_rad"].add(t, list(slip_angle_rad))
            dt = 0.0 if self._last_slip_t is None else min(max(t - self._last_slip_t, 0.0), MAX_SAMPLE_GAP_S)
            self._last_slip_t = t
            st = self._stats(t)
            if st is not None:
                st.slip_angle_peak_rad = [
                    max(a, abs(b)) if math.isfinite(b) else a
                    for a, b in zip(st.slip_angle_peak_rad, slip_angle_rad, strict=True)
                ]
                st.slip_ratio_peak = [
                    max(a, abs(b)) if math.isfinite(b) else a
                    for a, b in zip(st.slip_ratio_peak, slip_ratio, strict=True)
                ]
                st.saturated_s = [
                    a + (dt if s else 0.0) for a, s in zip(st.saturated_s, saturated, strict=True)
                ]

    def on_racing_line(self) -> None:
        with self.lock:
            self._count("/fusion/racing_line")

    def on_diagnostics(self, statuses: list[tuple[str, int, str]]) -> None:
        """``/diagnostics``: (name, level, message) of each status."""
        with self.lock:
            self._count("/diagnostics")
            for name, level, message in statuses:
                self.diagnostics[name] = {"level": int(level), "message": message}

    # ------------------------------------------------------------------ output
    def rates_hz(self) -> dict[str, float]:
        """Messages per second of each topic over the last ``rate_window_s`` of wall time."""
        now = time.monotonic()
        out = {}
        for topic, arr in self.arrivals.items():
            recent = [a for a in arr if now - a <= self.cfg.rate_window_s]
            out[topic] = len(recent) / self.cfg.rate_window_s
        return out

    def snapshot(self) -> dict[str, Any]:
        """Everything the page draws, as JSON-ready Python (NaN -> None)."""
        with self.lock:
            laps = [
                {
                    "lap": k,
                    "start_s": self.crossings[k - 1],
                    "end_s": self.crossings[k],
                    "time_s": self.crossings[k] - self.crossings[k - 1],
                    **self.lap_stats.get(k, LapStats()).as_dict(),
                }
                for k in range(1, len(self.crossings))
            ]
            current = len(self.crossings)
            snap = {
                "counts": dict(self.counts),
                "rates_hz": self.rates_hz(),
                "latest": dict(self.latest),
                "series": {k: s.dump() for k, s in self.series.items()},
                "track": {"x": list(self.track_x), "y": list(self.track_y), "position": self.position},
                "laps": laps,
                "current_lap": None
                if current == 0
                else {
                    "lap": current,
                    "start_s": self.crossings[-1],
                    **self.lap_stats.get(current, LapStats()).as_dict(),
                },
                "diagnostics": dict(self.diagnostics),
                "updated_unix_s": time.time(),
            }
        return _clean(snap)


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
