"""What the live view shows, built message by message from the output topics (no ROS, no HTTP here).

:class:`LiveState` keeps, thread-safely:

- runs: a run is one continuous stream of stamps. A message continues the run in which its topic's
  latest stamp is just before its own (at most ``run_jump_back_s`` later, or up to RUN_GAP_S earlier), or
  joins the run whose latest stamp of any topic is within RUN_JOIN_S of it (a topic's first message in
  that run); else it starts a new run. A looped bag replay, whose stamps jump back to the beginning,
  thus starts a new run, while a slip message of the end of run 1 that arrives after the first odometry
  of run 2 still lands in run 1 (and two sources on the same topics keep two runs, not one per switch).
  Each run has its own start/finish line, laps, lap distance and track; the laps of earlier runs stay as
  frozen lists (their lap times, key numbers) rather than being merged into one growing lap. The
  current run is that of the latest odometry.
- laps, found online by the same rule as the offline report (a start/finish line through the first
  moving position, perpendicular to the direction of travel; a lap ends at each forward crossing within
  the line's half width), each with the engineer's key numbers (min/max ride height, peak load, time in
  under/oversteer, peak slip, time saturated) accumulated from every message at full rate. Each
  message is assigned to a lap by its stamp, so topics arriving late still land in the right lap.
- the lap distance (path length from the line, the report's definition) and the live time delta to the
  best complete lap at that distance (:class:`LapTrace`, the per-sample form of
  :func:`suspension_analysis.report.delta.lap_time_at`).
- the current lap's series, decimated to ``plot_rate_hz`` and each with its lap distance (the page plots
  them against lap distance; a new lap or a new run starts them again), and the best lap's speed.
- the latest diagnostics per node (the banner lists those not OK) and the understeer the slip
  inversion reports there (``understeer_rad``).
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from suspension_analysis.topics import OUTPUT_TOPICS as TOPICS

BALANCE_UNDERSTEER = 1
BALANCE_OVERSTEER = 2
MAX_SAMPLE_GAP_S = 0.1
"""A time step longer than this (a gap in the data) counts as this long in the time-in-state sums."""
DIAG_OK = 0
SERIES = {
    "speed_mps": 3,
    "fz_n": 1,
    "ride_height_m": 6,
    "slip_angle_rad": 6,
    "yaw_moment_nm": 1,
    "delta_s": 4,
    "understeer_rad": 6,
}
"""The current lap's series (each bin: lap time, lap distance, value) and the decimals their values keep
(mm/s, 0.1 N, µm, µrad, 0.1 N·m, 0.1 ms: below what the page shows; the lap distance keeps cm), which
keeps the page's JSON near half the size of full-precision floats."""
DISTANCE_DECIMALS = 2
RUN_GAP_S = 600.0
"""A topic's stamps that move on by more than this (a pause of the logger) start a new run, s."""
RUN_JOIN_S = 10.0
"""A topic's first message in a run is within this of the run's latest stamp, s."""
SAME_LINE_COS = math.cos(math.radians(30.0))
"""Two runs' start/finish lines are the same line when their directions are within 30 deg (and their
points within the line's half width): only then are their lap distances comparable."""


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
    run_jump_back_s: float = 1.0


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


class LapTrace:
    """Elapsed time of one lap against its lap distance, built sample by sample.

    The per-sample form of :func:`suspension_analysis.report.delta.lap_time_at`: a sample is kept only
    when it moves the car forward (its distance beyond every earlier one: the running maximum, so the
    kept distances increase strictly), and the time at a distance is the linear interpolation between
    the kept samples around it (NaN outside them). The lap's first point is its start (0 m, 0 s) and its
    last the crossing (lap length, lap time), where the offline form starts at the first results row
    inside the lap: between the first row and the end both give the same times (a test pins them).
    """

    def __init__(self) -> None:
        self.d: list[float] = []
        self.t: list[float] = []

    def add(self, distance_m: float, elapsed_s: float) -> None:
        """One sample: lap distance (m) and time since the lap's start (s)."""
        if math.isfinite(distance_m) and (not self.d or distance_m > self.d[-1]):
            self.d.append(distance_m)
            self.t.append(elapsed_s)

    def time_at(self, distance_m: float) -> float:
        """Elapsed time (s) at ``distance_m`` (m); NaN outside the kept samples."""
        d = self.d
        if len(d) < 2 or not math.isfinite(distance_m) or distance_m < d[0] or distance_m > d[-1]:
            return math.nan
        # t = t_(i-1) + (x - d_(i-1)) * (t_i - t_(i-1)) / (d_i - d_(i-1)), d_(i-1) <= x < d_i
        i = bisect.bisect_right(d, distance_m)
        if i == len(d):
            return self.t[-1]
        slope = (self.t[i] - self.t[i - 1]) / (d[i] - d[i - 1])
        return slope * (distance_m - d[i - 1]) + self.t[i - 1]


class _Series:
    """One decimated series: the latest value in each bin of 1/plot_rate s (a bin's time is its start,
    ``k / plot_rate``), with the lap distance of that value, over at most the last window."""

    def __init__(self, period_s: float, window_s: float) -> None:
        self.period = period_s
        n = int(window_s / period_s) + 2
        self.bins: deque[int] = deque(maxlen=n)
        self.d: deque[float] = deque(maxlen=n)
        self.v: deque[Any] = deque(maxlen=n)

    def add(self, t: float, d: float, value: Any) -> None:
        k = math.floor(t / self.period + 1e-9)
        if self.bins and k <= self.bins[-1]:
            if k == self.bins[-1]:  # same bin: keep the latest
                self.d[-1] = d
                self.v[-1] = value
            return
        self.bins.append(k)
        self.d.append(d)
        self.v.append(value)

    def dump(self, t0: float = 0.0) -> dict[str, list[Any]]:
        """``t``: bin times minus ``t0`` (s), ``d``: lap distance (m), ``v``: values."""
        return {"t": [k * self.period - t0 for k in self.bins], "d": list(self.d), "v": list(self.v)}


class _Lap:
    """One lap of a run (lap 0: before the car first moves). ``odo_t``/``odo_d`` are its odometry
    samples (run time s, lap distance m), ``trace`` its time against distance, ``series`` the plotted
    channels; the last three are dropped (``trim``) once the lap is neither recent nor the best."""

    def __init__(self, number: int, start_s: float, cfg: LiveConfig) -> None:
        self.number = number
        self.start_s = start_s
        self.end_s: float | None = None
        self.length_m: float | None = None
        self.stats = LapStats()
        self.odo_t: list[float] = []
        self.odo_d: list[float] = []
        self.trace = LapTrace()
        self.delta_s = math.nan
        period = 1.0 / cfg.plot_rate_hz
        self.series: dict[str, _Series] | None = {k: _Series(period, cfg.window_s) for k in SERIES}

    @property
    def time_s(self) -> float | None:
        return None if self.end_s is None else self.end_s - self.start_s

    def add_sample(self, t: float, d: float) -> None:
        self.odo_t.append(t)
        self.odo_d.append(d)
        self.trace.add(d, t - self.start_s)

    def distance_at(self, t: float) -> float:
        """Lap distance (m) at run time ``t``: linear between the odometry samples around it."""
        ts, ds = self.odo_t, self.odo_d
        if not ts:
            return 0.0
        i = bisect.bisect_left(ts, t)
        if i == 0:
            return ds[0]
        if i == len(ts):
            return ds[-1]
        a = (t - ts[i - 1]) / (ts[i] - ts[i - 1]) if ts[i] > ts[i - 1] else 1.0
        return ds[i - 1] + a * (ds[i] - ds[i - 1])

    def plot(self, key: str, t: float, value: float | list[float]) -> None:
        if self.series is not None:
            n = SERIES[key]
            v = [round(x, n) for x in value] if isinstance(value, list) else round(value, n)
            self.series[key].add(t, round(self.distance_at(t), DISTANCE_DECIMALS), v)

    def trim(self) -> None:
        self.odo_t, self.odo_d, self.trace, self.series = [], [], LapTrace(), None


class _Run:
    """One pass of the data (a looped replay starts a new one): its start/finish line, laps and track.
    Times are seconds since the run's first stamp ``t0_ns``."""

    def __init__(self, number: int, t0_ns: int, cfg: LiveConfig) -> None:
        self.number = number
        self.t0_ns = t0_ns
        self.gate: tuple[float, float, float, float] | None = None  # x, y, forward x, forward y
        self.crossings: list[float] = []  # crossings[0]: the start of motion (the start of lap 1)
        self.laps: list[_Lap] = [_Lap(0, -math.inf, cfg)]
        self.prev_xy_t: tuple[float, float, float] | None = None
        self.distance_m = 0.0  # lap distance of the latest odometry sample
        self.last_t: dict[str, float] = {}  # per topic, for the time-in-state sums
        self.last_ns: dict[str, int] = {}  # per topic, the latest stamp (ns)
        self.latest_ns = t0_ns  # the latest stamp of any topic
        self.track_x: deque[float] = deque(maxlen=cfg.track_max_points)
        self.track_y: deque[float] = deque(maxlen=cfg.track_max_points)

    def lap_at(self, t: float) -> _Lap:
        """The lap of run time ``t`` (lap 0 before the start of motion)."""
        return self.laps[bisect.bisect_right(self.crossings, t)]

    def step(self, topic: str, t: float) -> float:
        """Time since this topic's previous message (0 at the first), capped at MAX_SAMPLE_GAP_S."""
        prev = self.last_t.get(topic)
        self.last_t[topic] = t
        return 0.0 if prev is None else min(max(t - prev, 0.0), MAX_SAMPLE_GAP_S)


class LiveState:
    """Thread-safe state of the live view; feed it with the ``on_*`` methods, read :meth:`snapshot`.
    ``clock`` gives the wall time in s (message rates and the age of the data; a test passes its own)."""

    def __init__(self, config: LiveConfig | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.cfg = config or LiveConfig()
        self.clock = clock
        self.lock = threading.Lock()
        self.counts: dict[str, int] = dict.fromkeys(TOPICS, 0)
        self.arrivals: dict[str, deque[float]] = {t: deque(maxlen=20000) for t in TOPICS}
        self.latest: dict[str, Any] = {}
        self._understeer_from_slip = False  # /tyres/slip carries the understeer (see on_tyre_slip)
        self.runs: list[_Run] = []
        self.current: _Run | None = None  # the run of the latest odometry
        self._last_data: float | None = None  # monotonic s of the latest message other than diagnostics
        self.position: tuple[float, float] | None = None
        self.diagnostics: dict[str, dict[str, Any]] = {}
        self.best: tuple[_Run, _Lap] | None = None

    # ------------------------------------------------------------------ helpers
    def _count(self, topic: str) -> None:
        self.counts[topic] += 1
        self.arrivals[topic].append(self.clock())

    def _enter(self, topic: str, stamp_ns: int) -> tuple[_Run, float]:
        """Count a stamped message; its run and its time in that run (s). The run is the one this
        topic's stamps continue (a step from -run_jump_back_s to RUN_GAP_S), else one whose latest stamp
        is within RUN_JOIN_S (the topic's first message there), the closest if several; else a new one."""
        self._count(topic)
        self._last_data = self.clock()
        back, gap, join = self.cfg.run_jump_back_s * 1e9, RUN_GAP_S * 1e9, RUN_JOIN_S * 1e9
        best: tuple[float, _Run] | None = None
        for r in reversed(self.runs):  # the newest run wins a tie
            last = r.last_ns.get(topic)
            step = stamp_ns - (last if last is not None else r.latest_ns)
            fits = -back <= step <= gap if last is not None else abs(step) <= join
            if fits and (best is None or abs(step) < best[0]):
                best = (abs(step), r)
        if best is None:
            run = _Run(len(self.runs) + 1, stamp_ns, self.cfg)
            self.runs.append(run)
        else:
            run = best[1]
        run.last_ns[topic] = stamp_ns
        run.latest_ns = max(run.latest_ns, stamp_ns)
        return run, (stamp_ns - run.t0_ns) * 1e-9

    def _same_line(self, a: _Run, b: _Run) -> bool:
        if a.gate is None or b.gate is None:
            return False
        ax, ay, afx, afy = a.gate
        bx, by, bfx, bfy = b.gate
        return math.hypot(ax - bx, ay - by) <= self.cfg.gate_half_width_m and afx * bfx + afy * bfy >= SAME_LINE_COS

    def _lap_done(self, run: _Run) -> None:
        """After a lap of ``run`` completed: the best lap on its line, and the heavy data dropped of
        every lap that is neither the best, nor the one just completed, nor the current lap of a run."""
        done = run.laps[-2]
        best = self.best
        if (
            best is None
            or not self._same_line(best[0], run)
            or (done.time_s is not None and best[1].time_s is not None and done.time_s < best[1].time_s)
        ):
            best = self.best = (run, done)
        keep = {id(best[1]), id(run.laps[-2]), *(id(r.laps[-1]) for r in self.runs)}
        for r in self.runs:
            for lap in r.laps:
                if lap.series is not None and id(lap) not in keep:
                    lap.trim()

    # ------------------------------------------------------------------ inputs
    def on_odometry(self, stamp_ns: int, x: float, y: float, speed_mps: float, vx_enu: float, vy_enu: float) -> None:
        """``/fusion/odometry``: position ENU (m), speed (m/s) and the ENU velocity (m/s) for the heading."""
        with self.lock:
            run, t = self._enter("/fusion/odometry", stamp_ns)
            self.current = run
            self.position = (x, y)
            if not run.track_x or math.hypot(x - run.track_x[-1], y - run.track_y[-1]) >= self.cfg.track_spacing_m:
                run.track_x.append(x)
                run.track_y.append(y)
            seg = 0.0 if run.prev_xy_t is None else math.hypot(x - run.prev_xy_t[0], y - run.prev_xy_t[1])
            h = math.hypot(vx_enu, vy_enu)
            if run.gate is None:
                if h >= self.cfg.moving_speed_mps:
                    run.gate = (x, y, vx_enu / h, vy_enu / h)
                    run.crossings.append(t)
                    run.laps.append(_Lap(1, t, self.cfg))
                    run.distance_m = 0.0
            elif run.prev_xy_t is not None:
                gx, gy, fx, fy = run.gate
                px, py, pt = run.prev_xy_t
                along = (x - gx) * fx + (y - gy) * fy
                prev_along = (px - gx) * fx + (py - gy) * fy
                crossed = False
                if prev_along < 0.0 <= along:
                    # The crossing at the fraction a of the step: a = along_prev / (along_prev - along).
                    a = prev_along / (prev_along - along)
                    side = ((px + a * (x - px)) - gx) * -fy + ((py + a * (y - py)) - gy) * fx
                    tc = pt + a * (t - pt)
                    if abs(side) <= self.cfg.gate_half_width_m and tc - run.crossings[-1] >= self.cfg.min_lap_s:
                        crossed = True
                        lap = run.laps[-1]
                        lap.length_m = run.distance_m + a * seg
                        lap.end_s = tc
                        lap.add_sample(tc, lap.length_m)
                        run.crossings.append(tc)
                        nxt = _Lap(lap.number + 1, tc, self.cfg)
                        nxt.add_sample(tc, 0.0)
                        run.laps.append(nxt)
                        run.distance_m = (1.0 - a) * seg
                        self._lap_done(run)
                if not crossed:
                    run.distance_m += seg
            run.prev_xy_t = (x, y, t)
            lap = run.laps[-1]
            if lap.number > 0:
                lap.add_sample(t, run.distance_m)
                lap.stats.speed_max_mps = max(lap.stats.speed_max_mps, speed_mps)
                ref = self.best[1].trace if self.best is not None and self._same_line(self.best[0], run) else None
                # Delta at this sample: (t - t_start) - t_best(d), positive = behind the best lap.
                lap.delta_s = (
                    math.nan if ref is None or ref is lap.trace else (t - lap.start_s) - ref.time_at(run.distance_m)
                )
                lap.plot("delta_s", t, lap.delta_s)
            lap.plot("speed_mps", t, speed_mps)
            self.latest.update(
                {
                    "speed_mps": speed_mps,
                    "lap_distance_m": run.distance_m if lap.number > 0 else None,
                    "delta_s": lap.delta_s,
                }
            )

    def on_corner_loads(self, stamp_ns: int, fz_n: list[float]) -> None:
        with self.lock:
            run, t = self._enter("/chassis/corner_loads", stamp_ns)
            self.latest["fz_n"] = list(fz_n)
            lap = run.lap_at(t)
            lap.plot("fz_n", t, list(fz_n))
            if lap.number > 0:
                st = lap.stats
                st.fz_max_n = [max(a, b) if math.isfinite(b) else a for a, b in zip(st.fz_max_n, fz_n, strict=True)]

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
            run, t = self._enter("/chassis/state", stamp_ns)
            self.latest.update(
                {
                    "yaw_moment_nm": yaw_moment_nm,
                    "balance": int(balance),
                    "ride_height_m": list(ride_height_m),
                    "ax_mps2": ax_mps2,
                    "ay_mps2": ay_mps2,
                }
            )
            dt = run.step("/chassis/state", t)
            lap = run.lap_at(t)
            lap.plot("ride_height_m", t, list(ride_height_m))
            lap.plot("yaw_moment_nm", t, yaw_moment_nm)
            if lap.number > 0:
                st = lap.stats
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
        self,
        stamp_ns: int,
        slip_angle_rad: list[float],
        slip_ratio: list[float],
        saturated: list[bool],
        understeer_rad: float = math.nan,
    ) -> None:
        """``/tyres/slip``: slip per wheel and the message's ``understeer_rad`` (front minus rear axle slip
        angle, rad, positive = understeer; NaN where not defined), plotted at the message's own stamp.
        Once a slip message carries it, the understeer reported in ``/diagnostics`` is no longer used."""
        with self.lock:
            run, t = self._enter("/tyres/slip", stamp_ns)
            self.latest.update(
                {
                    "slip_angle_rad": list(slip_angle_rad),
                    "slip_ratio": list(slip_ratio),
                    "saturated": [bool(s) for s in saturated],
                }
            )
            dt = run.step("/tyres/slip", t)
            lap = run.lap_at(t)
            lap.plot("slip_angle_rad", t, list(slip_angle_rad))
            if math.isfinite(understeer_rad):
                self._understeer_from_slip = True
                self.latest["understeer_rad"] = understeer_rad
                lap.plot("understeer_rad", t, understeer_rad)
            if lap.number > 0:
                st = lap.stats
                st.slip_angle_peak_rad = [
                    max(a, abs(b)) if math.isfinite(b) else a
                    for a, b in zip(st.slip_angle_peak_rad, slip_angle_rad, strict=True)
                ]
                st.slip_ratio_peak = [
                    max(a, abs(b)) if math.isfinite(b) else a
                    for a, b in zip(st.slip_ratio_peak, slip_ratio, strict=True)
                ]
                st.saturated_s = [a + (dt if s else 0.0) for a, s in zip(st.saturated_s, saturated, strict=True)]

    def on_racing_line(self) -> None:
        with self.lock:
            self._count("/fusion/racing_line")

    def on_diagnostics(self, statuses: Sequence[tuple[str, int, str, Mapping[str, str]]]) -> None:
        """``/diagnostics``: (name, level, message, key/value pairs) of each status. The latest status of
        each node is kept; an ``understeer_rad`` value (rad, positive = understeer) is the latest
        understeer, plotted at the car's latest lap distance (diagnostics carry the node's clock, not
        the data's stamps)."""
        with self.lock:
            self._count("/diagnostics")
            for name, level, message, values in statuses:
                self.diagnostics[name] = {"level": int(level), "message": message}
                raw = values.get("understeer_rad")
                try:
                    understeer = float(raw) if raw is not None else math.nan
                except ValueError:
                    understeer = math.nan
                if math.isfinite(understeer) and not self._understeer_from_slip:
                    self.latest["understeer_rad"] = understeer
                    cur = self.current
                    if cur is not None and cur.prev_xy_t is not None:
                        t = cur.prev_xy_t[2]
                        cur.lap_at(t).plot("understeer_rad", t, understeer)

    # ------------------------------------------------------------------ output
    def rates_hz(self) -> dict[str, float]:
        """Messages per second of each topic over the last ``rate_window_s`` of wall time."""
        now = self.clock()
        out = {}
        for topic, arr in self.arrivals.items():
            recent = [a for a in arr if now - a <= self.cfg.rate_window_s]
            out[topic] = len(recent) / self.cfg.rate_window_s
        return out

    def banner(self) -> list[dict[str, Any]]:
        """The latest status of each node that is not OK (warning, error, stale), worst first."""
        bad = [{"name": n, **d} for n, d in self.diagnostics.items() if d["level"] != DIAG_OK]
        return sorted(bad, key=lambda s: (-s["level"], s["name"]))

    def snapshot(self) -> dict[str, Any]:
        """Everything the page draws, as JSON-ready Python (NaN -> None). ``runs`` lists every run's
        complete laps (all but the current run's frozen), ``laps`` the current run's (``current_run``);
        ``series`` is the current lap's (``t`` s since its start, ``d`` lap distance m); ``data_age_s`` is
        the wall time since the latest data message (None before the first)."""
        with self.lock:
            runs = [
                {
                    "run": r.number,
                    "laps": [
                        {
                            "run": r.number,
                            "lap": lap.number,
                            "start_s": lap.start_s,
                            "end_s": lap.end_s,
                            "time_s": lap.time_s,
                            "length_m": lap.length_m,
                            **lap.stats.as_dict(),
                        }
                        for lap in r.laps
                        if lap.end_s is not None
                    ],
                }
                for r in self.runs
            ]
            run = self.current if self.current is not None else (self.runs[-1] if self.runs else None)
            lap = run.laps[-1] if run is not None else None
            current = None
            if run is not None and lap is not None and lap.number > 0:
                last_t = run.prev_xy_t[2] if run.prev_xy_t is not None else lap.start_s
                current = {
                    "run": run.number,
                    "lap": lap.number,
                    "start_s": lap.start_s,
                    "elapsed_s": last_t - lap.start_s,
                    "distance_m": run.distance_m,
                    "delta_s": lap.delta_s,
                    **lap.stats.as_dict(),
                }
            t0 = lap.start_s if lap is not None and lap.number > 0 else 0.0
            empty: dict[str, list[Any]] = {"t": [], "d": [], "v": []}
            series = (
                {k: s.dump(t0) for k, s in lap.series.items()}
                if lap is not None and lap.series is not None
                else dict.fromkeys(SERIES, empty)
            )
            best = None
            if self.best is not None:
                br, bl = self.best
                best = {
                    "run": br.number,
                    "lap": bl.number,
                    "time_s": bl.time_s,
                    "length_m": bl.length_m,
                    "speed_mps": bl.series["speed_mps"].dump(bl.start_s) if bl.series is not None else empty,
                }
            previous = self.runs[run.number - 2] if run is not None and run.number > 1 else None
            snap = {
                "counts": dict(self.counts),
                "rates_hz": self.rates_hz(),
                "latest": dict(self.latest),
                "series": series,
                "track": {
                    "x": list(run.track_x) if run else [],
                    "y": list(run.track_y) if run else [],
                    "position": self.position,
                    "gate": list(run.gate[:2]) if run is not None and run.gate is not None else None,
                    # The run before, while this one has not drawn a whole lap yet.
                    "previous": {"x": list(previous.track_x), "y": list(previous.track_y)}
                    if previous is not None and run is not None and len(run.crossings) < 2
                    else None,
                },
                "runs": runs,
                "laps": runs[run.number - 1]["laps"] if run is not None else [],
                "current_run": run.number if run is not None else None,
                "current_lap": current,
                "best_lap": best,
                "diagnostics": dict(self.diagnostics),
                "banner": self.banner(),
                "data_age_s": None if self._last_data is None else self.clock() - self._last_data,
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
