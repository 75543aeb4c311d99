"""Drives fed straight into a :class:`~suspension_analysis.live.state.LiveState` (no ROS): a closed-form
circle and the bundled sample's simulator truth, each as one or more passes from the same stamps (a
looped replay), with the chassis and slip messages arriving ``late_s`` after the odometry of the same
stamp (as the graph's later stages do, so the end of one pass still arrives after the next one began)."""

from __future__ import annotations

import gzip
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pytest

from suspension_analysis.chassis.balance import understeer_angle
from suspension_analysis.live.state import LiveState
from suspension_analysis.report.browser import find_chromium
from test.helpers.paths import ROOT

RADIUS, SPEED, RATE = 100.0, 25.0, 50.0
PERIOD = 2 * math.pi * RADIUS / SPEED  # 25.13 s
T0_NS = 1_767_261_600_000_000_000
SAMPLE = ROOT / "bags" / "sample_lmp1"


def require_chromium() -> None:
    """Skip without Chromium; under ``CI=true`` fail instead (a browser test must not go green by skipping)."""
    if find_chromium() is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium not installed (CI=true: the browser tests must run, not skip)", pytrace=False)
        pytest.skip("chromium not installed (needed for the browser test)")


@dataclass(frozen=True)
class _Event:
    arrival_s: float
    order: int
    call: Callable[[], None]


def _play(events: list[_Event]) -> None:
    for e in sorted(events, key=lambda e: (e.arrival_s, e.order)):
        e.call()


def circle_laps(lap_speeds: Sequence[float], n_laps: int) -> list[float]:
    """Start times (s) of laps 1..n_laps+1 of the circle driven at ``lap_speeds`` (the last repeats)."""
    starts = [0.0]
    for j in range(n_laps):
        v = lap_speeds[min(j, len(lap_speeds) - 1)]
        starts.append(starts[-1] + 2 * math.pi * RADIUS / v)
    return starts


def circle_drive(
    state: LiveState, durations_s: Sequence[float], late_s: float = 0.0, lap_speeds: Sequence[float] = (SPEED,)
) -> None:
    """A counter-clockwise circle, flying start at angle 0, each lap at its own constant speed; one pass
    per duration, each from the stamp ``T0_NS``. Per lap j (1-based, within its pass) front-left load
    peaks at 3000 + 500 j N 10 s into the lap, rear-right ride height reaches -0.021 - 0.001 j m, the
    balance flag is understeer for the first 5 s and rear right saturated for the first 2 s."""
    events: list[_Event] = []
    offset, order = 0.0, 0
    starts = circle_laps(lap_speeds, 200)
    for duration in durations_s:
        for k in range(int(duration * RATE)):
            t = k / RATE
            j = int(np.searchsorted(starts, t, side="right"))  # 1-based lap
            v = lap_speeds[min(j - 1, len(lap_speeds) - 1)]
            tau = t - starts[j - 1]
            th = v / RADIUS * tau
            ns = T0_NS + round(t * 1e9)
            x, y, vx, vy = RADIUS * math.cos(th), RADIUS * math.sin(th), -v * math.sin(th), v * math.cos(th)

            def odo(ns: int = ns, x: float = x, y: float = y, v: float = v, vx: float = vx, vy: float = vy) -> None:
                state.on_odometry(ns, x, y, v, vx, vy)

            def rest(ns: int = ns, j: int = j, tau: float = tau) -> None:
                bump = 500.0 * j * math.exp(-(((tau - 10.0) / 0.2) ** 2))
                state.on_corner_loads(ns, [3000.0 + bump, 3100.0, 2900.0, 3000.0])
                state.on_chassis_state(
                    ns, 100.0, 1 if tau < 5.0 else 0, [-0.010, -0.011, -0.020, -0.021 - 0.001 * j], 0.0, 6.25
                )
                state.on_tyre_slip(
                    ns, [0.02, -0.03, 0.015, 0.016], [0.01, 0.0, -0.05, 0.0], [False, False, False, tau < 2.0]
                )

            events.append(_Event(offset + t, order, odo))
            events.append(_Event(offset + t + late_s, order + 1, rest))
            order += 2
        offset += duration
    _play(events)


def sample_truth() -> dict[str, np.ndarray]:
    """The bundled sample's simulator truth (``truth.csv.gz``), column name -> (N,) array."""
    with gzip.open(SAMPLE / "truth.csv.gz", "rt") as fh:
        names = fh.readline().strip().split(",")
        data = np.loadtxt(fh, delimiter=",")
    return {n: data[:, i] for i, n in enumerate(names)}


def truth_drive(
    state: LiveState,
    truth: dict[str, np.ndarray],
    pass_ends_s: Sequence[float],
    late_s: float = 0.3,
    diag_level: int = 1,
    diag_message: str = "bad or unmatched input dropped",
) -> None:
    """The sample's truth as the graph's outputs, one pass per entry of ``pass_ends_s`` (each from the
    first stamp to that time, s). Once per second of data the slip inversion's diagnostics arrive with
    ``diag_level``/``diag_message`` and its ``understeer_rad`` (the truth's slip angles and yaw rate)."""
    t_s = truth["t_s"]
    corners = ("fl", "fr", "rl", "rr")
    fz = np.stack([truth[f"fz_{c}_n"] for c in corners], 1)
    rh = np.stack([truth[f"ride_height_{c}_m"] for c in corners], 1)
    alpha = np.stack([truth[f"slip_angle_{c}_rad"] for c in corners], 1)
    kappa = np.stack([truth[f"slip_ratio_{c}"] for c in corners], 1)
    sat = np.stack([truth[f"saturated_{c}"] for c in corners], 1) > 0.5
    us = understeer_angle(alpha, truth["wz_rps"])
    events: list[_Event] = []
    offset, order = 0.0, 0
    for end in pass_ends_s:
        next_diag = 1.0
        for i in np.flatnonzero(t_s <= end).tolist():
            t = float(t_s[i])
            ns = T0_NS + round(t * 1e9)

            def odo(ns: int = ns, i: int = i) -> None:
                state.on_odometry(
                    ns,
                    float(truth["x_m"][i]),
                    float(truth["y_m"][i]),
                    float(truth["speed_mps"][i]),
                    float(truth["vx_mps"][i]),
                    float(truth["vy_mps"][i]),
                )

            def rest(ns: int = ns, i: int = i) -> None:
                state.on_corner_loads(ns, fz[i].tolist())
                state.on_chassis_state(
                    ns,
                    float(truth["yaw_moment_nm"][i]),
                    0,
                    rh[i].tolist(),
                    float(truth["ax_mps2"][i]),
                    float(truth["ay_mps2"][i]),
                )
                state.on_tyre_slip(ns, alpha[i].tolist(), kappa[i].tolist(), sat[i].tolist())

            events.append(_Event(offset + t, order, odo))
            events.append(_Event(offset + t + late_s, order + 1, rest))
            if t >= next_diag:
                next_diag += 1.0

                def diag(i: int = i) -> None:
                    state.on_diagnostics(
                        [("slip_inversion", diag_level, diag_message, {"understeer_rad": str(float(us[i]))})]
                    )

                events.append(_Event(offset + t + late_s, order + 1, diag))
            order += 2
        offset += float(t_s[t_s <= end][-1]) + float(np.median(np.diff(t_s)))  # the next pass follows at once
    _play(events)
