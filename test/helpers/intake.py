"""Through a bag and the offline analysis, and the errors against the simulator's truth: shared by the
intake tests on the simulator (faults, gaps, rates, mounting)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from suspension_analysis.fusion.geodesy import Datum
from suspension_analysis.io import SessionArrays, read_session, write_input_bag
from suspension_analysis.report.analysis import SessionAnalysis, analyse_session
from suspension_analysis.report.models import load_models
from suspension_analysis.sim.session import DEFAULT_DATUM, SimResult

IMU_HZ = 100.0
FINE_HZ = 1000.0
CORNERS = ("fl", "fr", "rl", "rr")


def analyse(session: SessionArrays, path: Path) -> tuple[SessionAnalysis, SessionArrays]:
    """Through a bag and ``read_session``, in the simulator's ENU frame (its datum, as ``--datum`` gives)."""
    back = read_session(write_input_bag(path, session, storage="sqlite3"))
    return analyse_session(back, path, *load_models(None, None), datum=Datum(*DEFAULT_DATUM)), back


def errors(a: SessionAnalysis, sim: SimResult) -> dict[str, Any]:
    """Horizontal position RMSE (m) and per-corner load RMSE (N) against the truth, at the run's samples
    (the truth interpolated to them), and the lap times."""
    table = sim.table
    t = a.columns["t_s"] + (a.t0_ns - int(sim.session.imu.stamp_ns[0])) * 1e-9
    def truth(col: str) -> np.ndarray:
        return np.interp(t, table["t_s"], table[col])

    moving = truth("speed_mps") > 5.0
    dx = a.columns["x_m"] - truth("x_m")
    dy = a.columns["y_m"] - truth("y_m")
    out: dict[str, Any] = {"position_rmse_m": float(np.sqrt(np.mean((dx**2 + dy**2)[moving])))}
    for c in CORNERS:
        d = (a.columns[f"fz_{c}_n"] - truth(f"fz_{c}_n"))[moving]
        out[f"fz_{c}_rmse_n"] = float(np.sqrt(np.nanmean(d**2)))
    out["laps"] = [lap.time_s for lap in a.laps]
    return out
