"""A logger's faults on the project's simulator, through the whole offline analysis.

The simulator's two-lap session (IMU 100 Hz) is analysed clean and with the faults of real loggers: the
IMU sampled at instants jittered by ±50 % of its period (the samples are taken from the 1 kHz truth at
those instants, so the stamps are right and the steps irregular), 1 % of the IMU messages logged twice,
1 % arriving late by up to 150 ms, and NaN bursts in single fields (a gyro axis, an accelerometer axis,
one potentiometer, one fix's latitude). The faulty run must stay close to the clean one against the
simulator's truth: horizontal position RMSE within 10 %, corner-load RMSE within 1 % of the static
load, the same laps.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.io import ImuArrays, SessionArrays
from suspension_analysis.io.intake import take_rows
from suspension_analysis.sim.sensors import ImuParams, imu_measure
from suspension_analysis.sim.session import SessionConfig, SimResult, simulate_session
from test.helpers.intake import CORNERS, FINE_HZ, IMU_HZ, analyse, errors


@pytest.fixture(scope="module")
def sim() -> SimResult:
    cfg = SessionConfig(laps=2, seed=3, imu=ImuParams(rate_hz=IMU_HZ), fine_rate_hz=FINE_HZ)
    return simulate_session(load_vehicle(None), cfg)


def jittered_imu(sim: SimResult, rng: np.random.Generator) -> ImuArrays:
    """The IMU sampled from the truth at k / rate + U(-0.5, 0.5) / rate (nearest 1 kHz instant)."""
    truth = sim.truth
    step = int(round(FINE_HZ / IMU_HZ))
    n = len(sim.session.imu)
    idx = np.arange(n) * step + rng.integers(-step // 2, step // 2 + 1, n)
    idx[0] = 0
    idx = np.unique(np.clip(idx, 0, truth.t_s.size - 1))
    omega = truth.omega_body_rps
    f = truth.specific_force_body_mps2
    r = load_vehicle(None).geometry.imu_lever_arm_m
    if np.any(r != 0):  # the simulator's lever-arm terms
        alpha = np.gradient(omega, truth.t_s, axis=0)
        f = f + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    gyro, acc = imu_measure(omega[idx], f[idx], ImuParams(rate_hz=IMU_HZ), rng)
    stamp0 = int(sim.session.imu.stamp_ns[0])
    return ImuArrays(stamp0 + np.round(truth.t_s[idx] * 1e9).astype(np.int64), gyro, acc)


def faulty(sim: SimResult, seed: int = 11) -> tuple[SessionArrays, dict[str, int]]:
    """The session with every fault of the module docstring, in arrival (log) order, and how many of each."""
    rng = np.random.default_rng(seed)
    imu = jittered_imu(sim, rng)
    n = len(imu)
    imu.angular_velocity[3000:3006, 2] = np.nan  # NaN bursts in single fields
    imu.linear_acceleration[9000:9003, 0] = np.nan
    arrival = imu.stamp_ns.copy()
    late = rng.choice(np.arange(10, n - 10), n // 100, replace=False)
    arrival[late] += rng.integers(10, 151, late.size) * 1_000_000
    seq = list(np.argsort(arrival, kind="stable"))
    doubled = set(rng.choice(n, n // 100, replace=False).tolist())
    seq = [k for k in seq for _ in range(2 if k in doubled else 1)]
    rows = np.asarray(seq)
    imu = take_rows(imu, rows)
    imu.log_time_ns = arrival[rows]
    s = sim.session
    assert s.travel is not None
    pos = s.travel.position_m.copy()
    pos[5000:5020, 1] = np.nan
    fix_lat = s.fix.latitude_deg.copy()
    fix_lat[400] = np.nan
    session = SessionArrays(imu, replace(s.fix, latitude_deg=fix_lat), s.vel, replace(s.travel, position_m=pos))
    return session, {"duplicate": len(doubled), "imu_nonfinite": 9}


def test_faulty_logger_stays_close_to_the_clean_run(sim: SimResult, tmp_path: Path) -> None:
    clean_a, _ = analyse(sim.session, tmp_path / "clean")
    bad_session, made = faulty(sim)
    bad_a, back = analyse(bad_session, tmp_path / "faulty")
    rep = back.repairs["/imu/data"]
    assert rep["duplicate"] == made["duplicate"] and rep["nonfinite_dropped"] == made["imu_nonfinite"]
    assert rep["out_of_order"] > 0 and rep["stamp_repeated"] == 0 and rep["clock_jump"] == 0
    assert back.repairs["/gps/fix"]["nonfinite_dropped"] == 1
    assert back.repairs["/suspension/travel"]["nonfinite_fields"] == 20
    steps = np.diff(back.imu.stamp_ns) / 1e9
    assert steps.min() < 0.6 / IMU_HZ and steps.max() > 1.4 / IMU_HZ  # the jitter reached the models
    clean, bad = errors(clean_a, sim), errors(bad_a, sim)
    assert bad["position_rmse_m"] <= 1.10 * clean["position_rmse_m"], (clean, bad)
    static = sim.table["fz_fl_n"][sim.table["t_s"] < 4.0].mean(), sim.table["fz_rl_n"][sim.table["t_s"] < 4.0].mean()
    for i, c in enumerate(CORNERS):
        assert bad[f"fz_{c}_rmse_n"] <= clean[f"fz_{c}_rmse_n"] + 0.01 * static[i // 2], (c, clean, bad)
    assert len(bad["laps"]) == len(clean["laps"]) == len(sim.laps)
    np.testing.assert_allclose(bad["laps"], clean["laps"], atol=0.02)
