"""Sessions side by side: the per-session files a comparison needs and the index page comparing them.

Each report folder gets, beside ``summary.json``, two small files written by the process that
analysed the bag (a batch may run each bag in another process or on a cluster worker, so the index is
built from files and summary rows only, never from the analysis objects):

``best_lap.csv``
    The session's best lap on a fixed lap-distance grid (:data:`BEST_LAP_STEP_M`): ``lap_distance_m``,
    ``time_s`` (elapsed since the lap start, :func:`delta.lap_time_at`), ``speed_mps``,
    ``understeer_rad`` (and ``understeer_angle_rad`` where the results have it), ``ax_mps2``,
    ``ay_mps2``, ``ride_height_abs_{fl,fr,rl,rr}_m``, ``fz_{fl,fr,rl,rr}_n``, ``heave_m``, ``rake_m``.
    Channels are linearly interpolated at each distance from the lap's samples. Not written without a
    complete lap.
``transmissibility.csv``
    The transmissibility curves: ``frequency_hz``, ``magnitude_{corner}``, ``coherence_{corner}``
    (the H1 estimate, :mod:`suspension_analysis.chassis.transmissibility`). Not written without
    potentiometers.

The index (:func:`index_html`) lists every session (lap times as ``m:ss.sss``, speeds in km/h beside
m/s), overlays the best laps by distance (speed, time delta against the fastest session's best lap,
understeer, absolute ride heights, loads, heave and rake; one linked cursor and zoom), and compares per
corner of the track the balance, and per wheel the minimum ride heights, peak loads and
transmissibility. Tables carry a change column per session against the first session given (the
baseline ``A``): ``B − A``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from suspension_analysis import CORNER_SUFFIXES, CORNERS
from suspension_analysis.report.csvtext import format_rows
from suspension_analysis.report.delta import lap_time_at
from suspension_analysis.report.errors import ReportError
from suspension_analysis.report.html import CSS as HTML_CSS
from suspension_analysis.report.html import esc, fmt, table
from suspension_analysis.report.plots.base import (
    PLOT_CSS,
    G,
    Plot,
    axis,
    grid_layout,
    line,
    page_scripts,
    plot_html,
    titled,
)
from suspension_analysis.report.units import KMH_PER_MPS, lap_time_text, speed_text

if TYPE_CHECKING:
    from suspension_analysis.report.analysis import SessionAnalysis

F64 = npt.NDArray[np.float64]

BEST_LAP_FILE = "best_lap.csv"
TRANSMISSIBILITY_FILE = "transmissibility.csv"

BEST_LAP_STEP_M = 1.0
"""Lap-distance step of ``best_lap.csv``, m: finer than a car travels in one 50 Hz sample at 180 km/h,
and a 5 km lap stays at some 5000 rows."""

CORNER_MATCH_M = 40.0
"""Corners of two sessions are the same corner when their apexes are at most this far apart in lap
distance, m (the start/finish line and the racing line differ by some metres between sessions)."""

SESSION_COLOURS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")
"""Colour of each session on the index (Okabe-Ito), in the order given; repeats after eight."""

CORNER_LABELS = {s: n.replace("_", " ") for s, n in zip(CORNER_SUFFIXES, CORNERS, strict=True)}

BEST_LAP_CHANNELS = (
    "speed_mps",
    "understeer_rad",
    "understeer_angle_rad",
    "ax_mps2",
    "ay_mps2",
    *(f"ride_height_abs_{c}_m" for c in CORNER_SUFFIXES),
    *(f"fz_{c}_n" for c in CORNER_SUFFIXES),
    "heave_m",
    "rake_m",
)
"""Results columns carried in ``best_lap.csv`` (after ``lap_distance_m`` and ``time_s``), when present."""


# ----------------------------------------------------------------------------------- per-session files
def best_lap_table(a: SessionAnalysis, step_m: float = BEST_LAP_STEP_M) -> dict[str, F64] | None:
    """The best lap of ``a`` on a ``step_m`` lap-distance grid (columns of ``best_lap.csv``, each (M,));
    None without a complete lap.

    ``time_s`` is the elapsed lap time at each distance (:func:`delta.lap_time_at`, linear from 0 s at
    the line to the lap's first sample); every other channel
    is interpolated linearly in lap distance over the lap's samples that move the car forward (the same
    samples the elapsed time uses), held at the first and last sample's value up to ``step_m`` beyond
    them and NaN further out.
    """
    lap = a.best_lap()
    if lap is None:
        return None
    c = a.columns
    s = slice(lap.start_index, lap.end_index)
    d_all = a.lap_distance_m[s]
    finite = np.isfinite(d_all)
    d = d_all[finite]
    if d.size < 2:
        return None
    # Forward samples only: a strictly increasing running maximum of the lap distance.
    keep = np.concatenate([[True], d[1:] > np.maximum.accumulate(d)[:-1]])
    d = d[keep]
    length = lap.length_m if np.isfinite(lap.length_m) and lap.length_m > 0 else float(d[-1])
    grid = np.arange(0.0, length + 0.5 * step_m, step_m)
    grid[-1] = min(grid[-1], length)
    time = lap_time_at(a.lap_distance_m, c["t_s"], lap, grid)
    # Before the lap's first sample: from the start/finish line (0 m at 0 s) to that sample.
    head = grid < d[0]
    if head.any():  # d[0] > 0 here
        time[head] = grid[head] * (float(lap_time_at(a.lap_distance_m, c["t_s"], lap, d[:1])[0]) / float(d[0]))
    out: dict[str, F64] = {"lap_distance_m": grid, "time_s": time}
    # Within a step of the first and last sample (the start/finish crossing lies between two samples)
    # the channels hold those samples' values; further out there are no data.
    outside = (grid < d[0] - step_m) | (grid > d[-1] + step_m)
    for name in BEST_LAP_CHANNELS:  # one interpolation per channel
        if name in c:
            y = np.interp(grid, d, np.asarray(c[name], np.float64)[s][finite][keep])
            y[outside] = np.nan
            out[name] = y
    return out


def transmissibility_table(a: SessionAnalysis) -> dict[str, F64] | None:
    """The transmissibility curves of ``a`` (columns of ``transmissibility.csv``, each (F,)); None without
    potentiometers. The four corners share the first corner's frequency grid (one Welch set-up at one
    rate gives the same grid; another grid is interpolated onto it)."""
    trans = a.result.chassis.transmissibility
    if not trans:
        return None
    f = np.asarray(trans[0].frequency_hz, np.float64)
    out: dict[str, F64] = {"frequency_hz": f}
    for what in ("magnitude", "coherence"):
        for c, tr in zip(CORNER_SUFFIXES, trans, strict=True):
            y = np.asarray(getattr(tr, what), np.float64)
            fc = np.asarray(tr.frequency_hz, np.float64)
            out[f"{what}_{c}"] = y if fc.shape == f.shape and np.array_equal(fc, f) else np.interp(f, fc, y)
    return out


def write_table(path: Path, table: Mapping[str, npt.ArrayLike]) -> Path:
    """A CSV of equal-length columns (header line, ``%.9g`` numbers, ``nan`` for missing values)."""
    names = list(table)
    cols = np.column_stack([np.asarray(table[n], np.float64) for n in names])
    try:
        with open(path, "wb") as fh:
            fh.write((",".join(names) + "\n").encode("utf-8"))
            fh.write(format_rows(cols))
    except OSError as exc:
        raise ReportError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path


def read_table(path: Path) -> dict[str, F64] | None:
    """A CSV written by :func:`write_table` as ``{column: (M,)}``; None when the file is absent.

    Raises:
        ReportError: the file is not such a table (one line naming it).
    """
    if not path.is_file():
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            names = fh.readline().strip().split(",")
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ReportError(f"{path}: not a table of numbers ({str(exc).splitlines()[0] if str(exc) else exc})") from None
    if data.shape[1] != len(names) and data.size:
        raise ReportError(f"{path}: {data.shape[1]} values per row for {len(names)} columns")
    data = data.reshape(-1, len(names))
    return {n: data[:, i] for i, n in enumerate(names)}


def write_compare_files(out: Path, a: SessionAnalysis) -> list[Path]:
    """``best_lap.csv`` and ``transmissibility.csv`` in the report folder ``out`` (each when the
    session has what it holds); returns the paths written."""
    written: list[Path] = []
    for name, content in ((BEST_LAP_FILE, best_lap_table(a)), (TRANSMISSIBILITY_FILE, transmissibility_table(a))):
        if content is not None:
            written.append(write_table(out / name, content))
        else:  # a folder written over (--force) must not keep an earlier session's file
            (out / name).unlink(missing_ok=True)
    return written


# ----------------------------------------------------------------------------------- sessions read back
@dataclass(frozen=True)
class Session:
    """One session on the index: its batch row (``summary.json`` content plus ``name`` and ``report``)
    and its per-session files (None when absent)."""

    row: dict[str, Any]
    best_lap: dict[str, F64] | None
    transmissibility: dict[str, F64] | None
    colour: str

    @property
    def name(self) -> str:
        return str(self.row.get("name") or Path(str(self.row.get("bag", "?"))).name)

    @property
    def best_time_s(self) -> float:
        best = self.row.get("best_lap") or {}
        t = best.get("time_s")
        return float(t) if t is not None else math.nan

    def summary(self, key: str) -> Any:
        """``key`` of the summary, or of its pipeline ``session`` part."""
        if key in self.row:
            return self.row[key]
        inner = self.row.get("session")
        return inner.get(key) if isinstance(inner, dict) else None


def load_sessions(out: Path, rows: Sequence[dict[str, Any]]) -> list[Session]:
    """The sessions of ``rows`` that have a report (rows with ``error`` are left out), with their files
    read from ``out / row["name"]``."""
    sessions: list[Session] = []
    for r in rows:
        if "error" in r:
            continue
        folder = out / str(r.get("name", ""))
        colour = SESSION_COLOURS[len(sessions) % len(SESSION_COLOURS)]
        files: list[dict[str, F64] | None] = []
        for name in (BEST_LAP_FILE, TRANSMISSIBILITY_FILE):  # a damaged file leaves its plots out
            try:
                files.append(read_table(folder / name))
            except ReportError:
                files.append(None)
        sessions.append(Session(r, files[0], files[1], colour))
    return sessions


def fastest(sessions: Sequence[Session]) -> Session | None:
    """The session with the fastest best lap among those with ``best_lap.csv`` (None if none has one)."""
    timed = [s for s in sessions if s.best_lap is not None and math.isfinite(s.best_time_s)]
    return min(timed, key=lambda s: s.best_time_s) if timed else None


def time_delta_between(lap: Mapping[str, F64], reference: Mapping[str, F64]) -> tuple[F64, F64]:
    """Time delta of one best lap against another (both ``best_lap.csv`` tables): ``(distance (M,) m,
    delta (M,) s)`` on the reference's grid, positive where ``lap`` is behind; NaN beyond ``lap``'s end."""
    grid = np.asarray(reference["lap_distance_m"], np.float64)
    mine = np.interp(grid, lap["lap_distance_m"], lap["time_s"], left=np.nan, right=np.nan)
    return grid, mine - np.asarray(reference["time_s"], np.float64)


LINE_OFFSET_NOTE_M = 15.0
"""Start/finish lines further apart than this between two sessions are named on the index, m: their
laps by distance are then shifted against each other by as much."""


def line_offset_m(lap: Mapping[str, F64], reference: Mapping[str, F64]) -> float:
    """Where the start/finish line of ``lap``'s session lies on the reference's lap, m (in
    ``[-L/2, L/2)`` of the reference lap length L): the shift that best lines up the two laps' path
    curvature ``ay / v²`` (1/m), by circular cross-correlation on the reference's distance grid.

    Each session's line passes through its own first moving sample (:mod:`.laps`), so two sessions'
    lap distances agree only when they started from the same place. The curvature is the track's, not
    the set-up's, so it lines up whatever the speeds; NaN when either lap lacks ``ay_mps2``.
    """
    if "ay_mps2" not in lap or "ay_mps2" not in reference:
        return math.nan
    grid = np.asarray(reference["lap_distance_m"], np.float64)
    if grid.size < 16:
        return math.nan
    step = float(np.median(np.diff(grid)))

    def curvature(t: Mapping[str, F64], at: F64) -> F64:
        with np.errstate(all="ignore"):
            k = np.asarray(t["ay_mps2"], np.float64) / np.square(np.maximum(np.asarray(t["speed_mps"]), 5.0))
        d = np.asarray(t["lap_distance_m"], np.float64)
        ok = np.isfinite(k)
        k = np.interp(at, d[ok], k[ok], left=0.0, right=0.0)
        return k - k.mean()

    n = grid.size
    k_ref, k_lap = curvature(reference, grid), curvature(lap, grid)
    # Circular cross-correlation c[m] = sum_i k_ref[i + m] k_lap[i] (FFT): the lap's distance 0 lies at
    # m steps into the reference lap.
    corr = np.fft.irfft(np.fft.rfft(k_ref) * np.conj(np.fft.rfft(k_lap)), n)
    m = int(np.argmax(corr))
    return float((m if m < n / 2 else m - n) * step)


# ----------------------------------------------------------------------------------- corners
def track_corners(s: Session) -> list[dict[str, Any]]:
    """The session's ``track_corners`` (``number``, ``start_m``, ``apex_m``, ``end_m``, ``direction``);
    empty when the summary has none."""
    tc = s.summary("track_corners")
    return [c for c in tc if isinstance(c, dict) and "apex_m" in c] if isinstance(tc, list) else []


def match_corners(
    reference: Sequence[Mapping[str, Any]], other: Sequence[Mapping[str, Any]], tolerance_m: float = CORNER_MATCH_M
) -> dict[int, int]:
    """``{reference corner number: other corner number}`` for corners whose apexes are within
    ``tolerance_m`` of lap distance, one to one: the closest pairs are matched first, so that two
    close corners of one session do not both take the same corner of the other."""
    pairs = sorted(
        (abs(float(r["apex_m"]) - float(o["apex_m"])), int(r["number"]), int(o["number"]))
        for r in reference
        for o in other
        if abs(float(r["apex_m"]) - float(o["apex_m"])) <= tolerance_m
    )
    out: dict[int, int] = {}
    taken: set[int] = set()
    for _, rn, on in pairs:  # greedy by distance, at most len(reference) * len(other) pairs
        if rn not in out and on not in taken:
            out[rn] = on
            taken.add(on)
    return out


CORNER_FIGURES = (
    ("understeer_rad", "understeer_mean_rad"),
    ("understeer_angle_rad", "understeer_angle_mean_rad"),
    ("speed_min_mps", "min_speed_mps"),
)
"""The per-corner figures compared: (name on the index, key of a ``corner_table`` corner)."""


def _number(value: Any) -> float:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan


def corner_numbers(s: Session) -> dict[int, dict[str, float]]:
    """Per corner number of the session's best lap: ``understeer_rad`` (time-weighted mean of the
    axle slip difference in the corner), ``understeer_angle_rad`` (of the steering-based understeer
    angle; NaN without a logged steering angle) and ``speed_min_mps``.

    Read from the summary's ``corner_table`` (``[{"lap": n, "corners": [{"number", "understeer_mean_rad",
    "min_speed_mps", …}]}]``) for the best lap; a figure it lacks is taken from ``best_lap.csv`` between
    the corner's start and end (mean understeer, minimum speed). Empty without ``track_corners``.
    """
    corners = track_corners(s)
    if not corners:
        return {}
    best = (s.row.get("best_lap") or {}).get("lap")
    table = s.summary("corner_table")
    lap_rows = (
        next(
            (r.get("corners") for r in table if isinstance(r, dict) and r.get("lap") == best),
            None,
        )
        if isinstance(table, list)
        else None
    )
    listed = {int(c["number"]): c for c in lap_rows or [] if isinstance(c, dict) and "number" in c}
    out: dict[int, dict[str, float]] = {}
    bl = s.best_lap
    for c in corners:  # a few dozen corners at most
        n = int(c["number"])
        row = listed.get(n, {})
        vals = {name: _number(row.get(key)) for name, key in CORNER_FIGURES}
        if bl is not None:
            span = (bl["lap_distance_m"] >= float(c["start_m"])) & (bl["lap_distance_m"] <= float(c["end_m"]))
            fallback: dict[str, tuple[str, Callable[[F64], Any]]] = {
                "understeer_rad": ("understeer_rad", np.nanmean),
                "understeer_angle_rad": ("understeer_angle_rad", np.nanmean),
                "speed_min_mps": ("speed_mps", np.nanmin),
            }
            for name, (column, how) in fallback.items():  # two figures
                if math.isnan(vals[name]) and column in bl and np.isfinite(bl[column][span]).any():
                    vals[name] = float(how(bl[column][span]))
        out[n] = vals
    return out


# ----------------------------------------------------------------------------------- page pieces
CSS = (
    HTML_CSS
    + """
h3{font-size:1em;margin:14px 0 4px}.caption{font-size:0.85em;color:#444;margin:2px 0 10px}
.sw{display:inline-block;width:12px;height:12px;margin-right:5px;vertical-align:-1px;border-radius:2px}
.fastest{background:#e8f6e8;font-weight:600}
.warning{padding:6px 10px}
"""
)
"""The report page's styles plus the index's own (session swatches, the fastest session's row)."""


def _swatch(s: Session) -> str:
    return f'<span class="sw" style="background:{s.colour}"></span>{esc(s.name)}'


def _compared(sessions: Sequence[Session], values: Sequence[float], digits: int, scale: float) -> list[str]:
    """Cells of one compared quantity: each session's value, then each later session minus the first."""
    cells = [fmt(v, digits, scale) for v in values]
    base = values[0] if values else math.nan
    cells += [fmt(v - base, digits, scale, signed=True) for v in values[1:]]
    return cells


def _compared_head(sessions: Sequence[Session]) -> list[str]:
    a = sessions[0].name
    return [_swatch(s) for s in sessions] + [f"Δ {esc(s.name)} − {esc(a)}" for s in sessions[1:]]


def _corner_vector(s: Session, key: str) -> list[float]:
    v = s.summary(key)
    if isinstance(v, list) and len(v) == 4:
        return [math.nan if x is None else float(x) for x in v]
    return [math.nan] * 4


# ----------------------------------------------------------------------------------- sections
def sessions_table(rows: Sequence[dict[str, Any]], sessions: Sequence[Session]) -> str:
    """Every batch row (errors included): set-up, laps, lap times (``m:ss.sss``), best lap, gap to the
    fastest best lap, top speed (km/h and m/s), peak lateral acceleration and status."""
    quick = fastest(sessions)
    by_name = {s.name: s for s in sessions}
    head = [
        "session",
        "date",
        "car",
        "tyre",
        "duration [s]",
        "distance [km]",
        "laps",
        "lap times",
        "best lap",
        "Δ fastest [s]",
        "max speed",
        "max |ay| [g]",
        "status",
    ]
    body, cls = [], []
    for r in rows:
        if "error" in r:
            body.append(
                [esc(r.get("bag", "?")), *["–"] * (len(head) - 2), f'<span style="color:#b00">{esc(r["error"])}</span>']
            )
            cls.append("")
            continue
        s = by_name.get(str(r.get("name")))
        best = r.get("best_lap") or {}
        t_best = best.get("time_s")
        times = [lap.get("time_s") for lap in r.get("laps") or []]
        tyres = sorted({Path(str(p)).name for p in r.get("tyre_files") or []})
        gap = (float(t_best) - quick.best_time_s) if (t_best is not None and quick is not None) else None
        status = "truncated: " + esc("; ".join(r["read_warnings"])) if r.get("read_warnings") else "ok"
        name = esc(r.get("name", "?"))
        link = f'<a href="{esc(r["report"])}">{name}</a>' if r.get("report") else name
        body.append(
            [
                (f'<span class="sw" style="background:{s.colour}"></span>' if s else "") + link,
                esc(r.get("date_utc") or "–"),
                esc(r.get("vehicle", "–")),
                esc(", ".join(tyres) or "–"),
                fmt(r.get("duration_s"), 1),
                fmt(r.get("distance_m"), 2, 1e-3),
                str(len(times)),
                esc(", ".join(lap_time_text(t) for t in times) or "–"),
                (
                    f"{lap_time_text(float(t_best))} (lap {best.get('lap')})"
                    if t_best is not None
                    else "no complete lap"
                ),
                fmt(gap, 3, signed=True),
                speed_text(r.get("speed_max_mps")),
                fmt(r.get("ay_max_mps2"), 2, 1 / G),
                status,
            ]
        )
        cls.append("fastest" if s is not None and s is quick else "")
    return table(head, body, row_class=cls)


def lap_times_plot(sessions: Sequence[Session]) -> Plot | None:
    """Every lap time per session (dots), the best ringed; None without laps."""
    data: list[dict[str, Any]] = []
    for s in sessions:
        times = [float(lap["time_s"]) for lap in s.row.get("laps") or [] if lap.get("time_s") is not None]
        if not times:
            continue
        laps = [int(lap["lap"]) for lap in s.row.get("laps") or [] if lap.get("time_s") is not None]
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": [s.name] * len(times),
                "y": times,
                "name": s.name,
                "marker": {"color": s.colour, "size": 8},
                "text": [f"lap {n}: {lap_time_text(t)}" for n, t in zip(laps, times, strict=True)],
                "hovertemplate": "%{text}<extra>%{x}</extra>",
            }
        )
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": [s.name],
                "y": [min(times)],
                "name": f"{s.name} best",
                "showlegend": False,
                "hoverinfo": "skip",
                "marker": {"color": "rgba(0,0,0,0)", "size": 16, "line": {"color": "#c00", "width": 2}},
            }
        )
    if not data:
        return None
    layout = {
        "hovermode": "closest",
        "showlegend": False,
        "xaxis": axis("session", type="category"),
        "yaxis": axis("lap time [s]"),
    }
    return Plot(data, layout, height_px=320)


def _distance_plot(sessions: Sequence[Session], channel: str, title: str, scale: float, height: int = 300) -> Plot:
    data = [
        line(s.best_lap["lap_distance_m"], s.best_lap[channel] * scale, s.name, s.colour)
        for s in sessions
        if s.best_lap is not None and channel in s.best_lap
    ]
    return Plot(data, {"xaxis": axis("lap distance [m]"), "yaxis": axis(title)}, link="distance", height_px=height)


def _corner_grid_plot(sessions: Sequence[Session], pattern: str, title: str, scale: float) -> Plot:
    """A 2 × 2 grid (one cell per wheel) of a per-corner channel of the best laps by distance."""
    layout = grid_layout(2, 2, shared_x=True)
    data = []
    for k, c in enumerate(CORNER_SUFFIXES):
        suffix = "" if k == 0 else str(k + 1)
        titled(layout, **{f"yaxis{suffix}": f"{CORNER_LABELS[c]} {title}"})
        if k >= 2:
            titled(layout, **{f"xaxis{suffix}": "lap distance [m]"})
        for s in sessions:
            if s.best_lap is None or pattern.format(c) not in s.best_lap:
                continue
            data.append(
                line(
                    s.best_lap["lap_distance_m"],
                    s.best_lap[pattern.format(c)] * scale,
                    s.name,
                    s.colour,
                    xaxis=f"x{suffix}",
                    yaxis=f"y{suffix}",
                    legendgroup=s.name,
                    showlegend=k == 0,
                )
            )
    return Plot(data, layout, link="distance", height_px=560)


def best_laps_section(sessions: Sequence[Session], plot_id: list[int]) -> str:
    """The best laps overlaid by lap distance (linked cursor and zoom)."""
    laps = [s for s in sessions if s.best_lap is not None]
    if not laps:
        return '<p class="unavailable">No session has a complete lap: nothing to overlay.</p>'
    ref = fastest(laps)
    assert ref is not None and ref.best_lap is not None
    delta, offsets = [], []
    for s in laps:
        assert s.best_lap is not None
        grid, dt = time_delta_between(s.best_lap, ref.best_lap)
        delta.append(line(grid, dt, s.name, s.colour))
        off = line_offset_m(s.best_lap, ref.best_lap)
        if math.isfinite(off) and abs(off) > LINE_OFFSET_NOTE_M:
            offsets.append(f"{esc(s.name)} {off:+.0f} m")
    note = (
        f'<p class="caption warning">The start/finish line (through each session\'s first moving sample) is not '
        f"at the same place as {esc(ref.name)}'s in: {', '.join(offsets)} (where its lap distance 0 lies on "
        f"{esc(ref.name)}'s lap, from the curvature of the two laps): the overlays by distance and the time "
        "delta are shifted by as much.</p>"
        if offsets
        else ""
    )
    parts: list[tuple[str, Plot]] = [
        ("Speed", _distance_plot(laps, "speed_mps", "speed [km/h]", KMH_PER_MPS, 320)),
        (
            f"Time delta against the fastest best lap ({esc(ref.name)}, {lap_time_text(ref.best_time_s)}); "
            "positive = behind",
            Plot(delta, {"xaxis": axis("lap distance [m]"), "yaxis": axis("Δt [s]")}, link="distance", height_px=280),
        ),
        (
            "Understeer angle (front minus rear axle slip; + understeer, − oversteer)",
            _distance_plot(laps, "understeer_rad", "understeer [deg]", 180.0 / math.pi, 280),
        ),
        ("Absolute ride height above the road", _corner_grid_plot(laps, "ride_height_abs_{}_m", "[mm]", 1e3)),
        ("Vertical load per wheel", _corner_grid_plot(laps, "fz_{}_n", "Fz [kN]", 1e-3)),
        ("Heave (mean ride height change)", _distance_plot(laps, "heave_m", "heave [mm]", 1e3, 260)),
        ("Rake (rear minus front ride height)", _distance_plot(laps, "rake_m", "rake [mm]", 1e3, 260)),
    ]
    out = [note]
    for title, plot in parts:
        plot_id[0] += 1
        out.append(f"<h3>{title}</h3>" + plot_html(plot, f"cmp{plot_id[0]}"))
    return "".join(out)


def balance_section(sessions: Sequence[Session], plot_id: list[int]) -> str:
    """Understeer and minimum speed per corner of the best laps, corners matched to the first session's
    by apex lap distance (:func:`match_corners`)."""
    with_corners = [s for s in sessions if track_corners(s)]
    if not with_corners:
        return (
            '<p class="unavailable">Not available: the summaries have no <code>track_corners</code> '
            "(corners numbered from the racing line), so corners cannot be matched across sessions.</p>"
        )
    ref = with_corners[0]
    ref_corners = sorted(track_corners(ref), key=lambda c: int(c["number"]))
    numbers = {s.name: corner_numbers(s) for s in with_corners}
    matches = {s.name: match_corners(ref_corners, track_corners(s)) for s in with_corners}
    head = ["corner", "apex [m]"]
    u_rows, a_rows, v_rows = [], [], []
    bars: dict[str, list[float]] = {s.name: [] for s in with_corners}
    labels = []
    for c in ref_corners:  # one row per corner of the reference session
        n = int(c["number"])
        label = f"T{n} {'L' if int(c.get('direction', 1)) > 0 else 'R'}"
        labels.append(label)
        u, ua, v = [], [], []
        for s in with_corners:
            other = matches[s.name].get(n)
            vals = numbers[s.name].get(other, {}) if other is not None else {}
            u.append(vals.get("understeer_rad", math.nan))
            ua.append(vals.get("understeer_angle_rad", math.nan))
            v.append(vals.get("speed_min_mps", math.nan))
            bars[s.name].append(u[-1] * 180.0 / math.pi)
        u_rows.append([esc(label), fmt(c["apex_m"], 0), *_compared(with_corners, u, 2, 180.0 / math.pi)])
        v_rows.append([esc(label), fmt(c["apex_m"], 0), *_compared(with_corners, v, 1, KMH_PER_MPS)])
        if any(math.isfinite(x) for x in ua):
            a_rows.append([esc(label), fmt(c["apex_m"], 0), *_compared(with_corners, ua, 2, 180.0 / math.pi)])
    head = head + _compared_head(with_corners)
    unmatched = [s.name for s in with_corners[1:] if len(matches[s.name]) < len(ref_corners)]
    note = (
        f'<p class="caption">Corners of {esc(", ".join(unmatched))} without a match within '
        f"{CORNER_MATCH_M:.0f} m of apex distance are shown as –.</p>"
        if unmatched
        else ""
    )
    missing = [s.name for s in sessions if s not in with_corners]
    if missing:
        note += f'<p class="caption">No <code>track_corners</code> in: {esc(", ".join(missing))}.</p>'
    data = [
        {"type": "bar", "x": labels, "y": np.asarray(bars[s.name]), "name": s.name, "marker": {"color": s.colour}}
        for s in with_corners
    ]
    plot_id[0] += 1
    plot = Plot(
        data,
        {
            "barmode": "group",
            "hovermode": "closest",
            "xaxis": axis("corner", type="category"),
            "yaxis": axis("understeer [deg]"),
        },
        height_px=320,
    )
    return (
        f'<p class="caption">Best lap of each session; corners numbered as in {esc(ref.name)} and matched '
        f"by apex lap distance (within {CORNER_MATCH_M:.0f} m). Understeer: front minus rear axle slip "
        "angle (+ understeer, − oversteer), time-weighted mean over the corner (the summary's corner "
        "table, else <code>best_lap.csv</code>).</p>"
        f"<h3>Understeer per corner [deg]</h3>{table(head, u_rows, left=2, delta_from=2 + len(with_corners))}"
        + plot_html(plot, f"cmp{plot_id[0]}")
        + (
            "<h3>Understeer angle from the steering per corner [deg] (steer at the wheels minus the "
            f"kinematic Ackermann angle)</h3>{table(head, a_rows, left=2, delta_from=2 + len(with_corners))}"
            if a_rows
            else ""
        )
        + f"<h3>Minimum speed per corner [km/h]</h3>{table(head, v_rows, left=2, delta_from=2 + len(with_corners))}"
        + note
    )


def platform_section(sessions: Sequence[Session]) -> str:
    """Per wheel: minimum absolute ride height and peak load of the session; roll and pitch gradients."""
    head = ["point"] + _compared_head(sessions)
    d0 = 1 + len(sessions)
    rh = [_corner_vector(s, "ride_height_abs_min_m") for s in sessions]
    fz = [_corner_vector(s, "fz_max_n") for s in sessions]
    rh_rows = [
        [esc(CORNER_LABELS[c]), *_compared(sessions, [v[i] for v in rh], 1, 1e3)] for i, c in enumerate(CORNER_SUFFIXES)
    ]
    fz_rows = [
        [esc(CORNER_LABELS[c]), *_compared(sessions, [v[i] for v in fz], 2, 1e-3)]
        for i, c in enumerate(CORNER_SUFFIXES)
    ]
    bottoming = sorted({fmt(s.summary("bottoming_ride_height_m"), 1, 1e3) for s in sessions})

    def scalar(s: Session, key: str) -> float:
        v = s.summary(key)
        return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan

    grad_rows = [
        [esc(label), *_compared(sessions, [scalar(s, key) for s in sessions], 2, 1.0)]
        for label, key in (
            ("roll gradient [deg/g]", "roll_gradient_deg_per_g"),
            ("pitch gradient [deg/g]", "pitch_gradient_deg_per_g"),
        )
    ]
    return (
        f"<h3>Minimum absolute ride height over the session [mm] (bottoming at {esc(', '.join(bottoming))} mm)"
        f"</h3>{table(head, rh_rows, delta_from=d0)}"
        f"<h3>Peak vertical load over the session [kN]</h3>{table(head, fz_rows, delta_from=d0)}"
        f"<h3>Attitude gradients</h3>{table(['quantity', *head[1:]], grad_rows, delta_from=d0)}"
    )


def transmissibility_section(sessions: Sequence[Session], plot_id: list[int]) -> str:
    """Natural frequency and damping ratio per corner side by side, and the curves per corner."""
    have = [s for s in sessions if isinstance(s.summary("transmissibility"), dict)]
    if not have:
        return (
            '<p class="unavailable">Not available: no session has potentiometers '
            "(<code>/suspension/travel</code>), which the transmissibility needs.</p>"
        )
    head = ["corner"] + _compared_head(have)

    def values(key: str, c: str) -> list[float]:
        out = []
        for s in have:
            v = (s.summary("transmissibility").get(c) or {}).get(key)
            out.append(math.nan if v is None else float(v))
        return out

    fn_rows = [
        [esc(CORNER_LABELS[c]), *_compared(have, values("natural_frequency_hz", c), 2, 1.0)] for c in CORNER_SUFFIXES
    ]
    z_rows = [[esc(CORNER_LABELS[c]), *_compared(have, values("damping_ratio", c), 3, 1.0)] for c in CORNER_SUFFIXES]
    d0 = 1 + len(have)
    out = (
        f"<h3>Natural frequency [Hz]</h3>{table(head, fn_rows, delta_from=d0)}"
        f"<h3>Damping ratio [-]</h3>{table(head, z_rows, delta_from=d0)}"
    )
    curves = [s for s in have if s.transmissibility is not None]
    if curves:
        layout = grid_layout(2, 2)
        data = []
        for k, c in enumerate(CORNER_SUFFIXES):
            suffix = "" if k == 0 else str(k + 1)
            layout[f"xaxis{suffix}"].update(type="log")
            layout[f"yaxis{suffix}"].update(type="log")
            titled(layout, **{f"yaxis{suffix}": f"{CORNER_LABELS[c]} |H1| [-]"})
            if k >= 2:
                titled(layout, **{f"xaxis{suffix}": "frequency [Hz]"})
            for s in curves:
                assert s.transmissibility is not None
                f = s.transmissibility["frequency_hz"]
                ok = f > 0
                data.append(
                    line(
                        f[ok],
                        s.transmissibility[f"magnitude_{c}"][ok],
                        s.name,
                        s.colour,
                        reduce=False,
                        xaxis=f"x{suffix}",
                        yaxis=f"y{suffix}",
                        legendgroup=s.name,
                        showlegend=k == 0,
                    )
                )
        plot_id[0] += 1
        out += "<h3>Transmissibility |chassis / wheel| per corner</h3>" + plot_html(
            Plot(data, {**layout, "hovermode": "closest"}, height_px=560), f"cmp{plot_id[0]}"
        )
    return out


def index_html(rows: Sequence[dict[str, Any]], out: Path) -> str:
    """The page comparing the sessions of a batch: ``rows`` are the batch's rows (``summary.json``
    content plus ``name`` and ``report``, or ``bag`` and ``error``), ``out`` the folder holding each
    session's report folder ``out / name`` (its ``best_lap.csv`` and ``transmissibility.csv``)."""
    sessions = load_sessions(out, rows)
    plot_id = [0]
    sections: list[tuple[str, str, str]] = [("sessions", "Sessions", sessions_table(rows, sessions))]
    if sessions:
        lt = lap_times_plot(sessions)
        if lt is not None:
            plot_id[0] += 1
            sections.append(
                (
                    "lap-times",
                    "Lap times",
                    plot_html(lt, f"cmp{plot_id[0]}")
                    + '<p class="caption">Each dot a lap, the ring the session\'s best.</p>',
                )
            )
        sections += [
            ("best-laps", "Best laps by distance", best_laps_section(sessions, plot_id)),
            ("balance", "Balance per corner", balance_section(sessions, plot_id)),
            ("platform", "Ride heights and loads", platform_section(sessions)),
            ("transmissibility", "Transmissibility", transmissibility_section(sessions, plot_id)),
        ]
    base = (
        f"<p>Changes (Δ columns) are each session minus the first, <b>{esc(sessions[0].name)}</b>.</p>"
        if len(sessions) > 1
        else ""
    )
    nav = "<nav>" + "".join(f'<a href="#{k}">{esc(t)}</a>' for k, t, _ in sections) + "</nav>"
    body = "".join(f'<section id="{k}"><h2>{esc(t)}</h2>{html_}</section>' for k, t, html_ in sections)
    scripts = page_scripts() if plot_id[0] else ""
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>Sessions compared</title>'
        f"<style>{CSS}{PLOT_CSS}</style>{scripts}</head><body>"
        f"<h1>Sessions compared ({len(rows)})</h1>{base}{nav}{body}"
        '<p style="font-size:0.8em;color:#777">Generated by suspension_analysis bag_to_report. '
        "Per-session data: each report folder's summary.json, best_lap.csv and transmissibility.csv.</p>"
        "</body></html>"
    )
