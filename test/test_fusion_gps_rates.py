"""The fusion at the ends of the GPS rates a logger may have (1 and 25 Hz), smoothed and causal.

The vehicle simulator's two laps (seed 3, IMU 100 Hz and 200 Hz, receiver fixes and velocities at the
GPS rate, the default sensor noise, bias walk, lever arm and latency of the vehicle file) through
:func:`fuse_session`, against the simulator's truth: horizontal position RMSE of the CoG no larger
than the raw fixes' own error against the true antenna position, heading RMSE (above 5 m/s) far
below the receiver course's (~0.9 deg), and nearly every fix passing the innovation gate. Without the
receiver's velocity (fixes only; the course from the differentiated track, live from the fused
velocity once that is known well against the speed) the bounds are 1.2x the raw error and 0.35 deg,
at 1 and 10 Hz. At 1 Hz
a 5-sample smoothing window spans 5 s and a fixed 0.5 s reference gap rule leaves no reference at
all; both are tested through the speed rate of :func:`session._rate_at` against an analytic one.
"""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.fusion.attitude import wrap_angle
from suspension_analysis.fusion.geodesy import Datum, geodetic_to_enu
from suspension_analysis.fusion.session import (
    FusionConfig,
    FusionResult,
    _rate_at,
    _reference_gap,
    _savgol_derivative,
    fuse_session,
)
from suspension_analysis.sim.sensors import GpsParams, ImuParams
from suspension_analysis.sim.session import SessionConfig, SimResult, simulate_session


def _simulate(gps_hz: float, imu_hz: float) -> tuple[SimResult, dict[str, object], FusionConfig, Datum]:
    vehicle = load_vehicle(None)
    res = simulate_session(
        vehicle, SessionConfig(laps=2, seed=3, imu=ImuParams(rate_hz=imu_hz), gps=GpsParams(rate_hz=gps_hz))
    )
    s = res.session
    assert s.vel is not None
    t0 = int(s.imu.stamp_ns[0])

    def rel(ns: np.ndarray) -> np.ndarray:
        return (np.asarray(ns, np.int64) - t0) * 1e-9

    d = res.meta["datum"]
    datum = Datum(d["latitude_deg"], d["longitude_deg"], d["height_m"])
    inputs: dict[str, object] = dict(
        imu_t_s=rel(s.imu.stamp_ns),
        gyro_radps=s.imu.angular_velocity,
        specific_force_mps2=s.imu.linear_acceleration,
        gps_t_s=rel(s.fix.stamp_ns),
        lat_deg=s.fix.latitude_deg,
        lon_deg=s.fix.longitude_deg,
        alt_m=s.fix.altitude_m,
        gps_cov_m2=np.asarray(s.fix.position_covariance).reshape(-1, 3, 3),
        gps_status=s.fix.status,
        gps_vel_t_s=rel(s.vel.stamp_ns),
        gps_vel_enu_mps=np.asarray(s.vel.linear),
        gps_vel_cov_m2ps2=np.asarray(s.vel.covariance).reshape(-1, 6, 6)[:, :3, :3].copy(),
    )
    cfg = FusionConfig(
        datum=datum,
        gps_latency_s=float(vehicle.sensors.gps_latency_s),
        gps_lever_arm_m=tuple(float(v) for v in vehicle.geometry.gps_lever_arm_m),  # type: ignore[arg-type]
    )
    return res, inputs, cfg, datum


def _raw_gps_rmse(res: SimResult, inputs: dict[str, object], cfg: FusionConfig, datum: Datum) -> float:
    """Horizontal RMSE (m) of the fixes against the true antenna position at their measurement times."""
    from scipy.spatial.transform import Rotation

    tab = res.table
    tg = np.asarray(inputs["gps_t_s"]) - cfg.gps_latency_s
    ok = np.asarray(inputs["gps_status"]) >= 0
    ypr = np.stack([np.interp(tg, tab["t_s"], np.unwrap(tab[k])) for k in ("yaw_rad", "pitch_rad", "roll_rad")], 1)
    cog = np.stack([np.interp(tg, tab["t_s"], tab[k]) for k in ("x_m", "y_m")], axis=1)
    ant = cog + Rotation.from_euler("ZYX", ypr).apply(np.asarray(cfg.gps_lever_arm_m))[:, :2]
    fix = geodetic_to_enu(
        np.asarray(inputs["lat_deg"]), np.asarray(inputs["lon_deg"]), np.asarray(inputs["alt_m"]), datum
    )[:, :2]
    return float(np.sqrt(np.mean(np.sum((fix - ant) ** 2, axis=1)[ok])))


def _errors(res: SimResult, out: FusionResult) -> tuple[float, float]:
    """Horizontal position RMSE (m) and heading RMSE above 5 m/s (deg) at the estimate's stamps."""
    tab = res.table
    t = out.t_s
    dx = out.position_enu_m[:, 0] - np.interp(t, tab["t_s"], tab["x_m"])
    dy = out.position_enu_m[:, 1] - np.interp(t, tab["t_s"], tab["y_m"])
    dyaw = np.degrees(wrap_angle(out.yaw_rad - np.interp(t, tab["t_s"], np.unwrap(tab["yaw_rad"]))))
    moving = np.interp(t, tab["t_s"], tab["speed_mps"]) > 5.0
    return float(np.sqrt(np.mean(dx**2 + dy**2))), float(np.sqrt(np.mean(dyaw[moving] ** 2)))


@pytest.mark.parametrize(("gps_hz", "imu_hz"), [(1.0, 100.0), (1.0, 200.0), (25.0, 100.0)])
@pytest.mark.parametrize("smooth", [True, False])
def test_gps_rate_ends(gps_hz: float, imu_hz: float, smooth: bool) -> None:
    res, inputs, cfg, datum = _simulate(gps_hz, imu_hz)
    raw = _raw_gps_rmse(res, inputs, cfg, datum)
    out = fuse_session(**inputs, config=cfg, smooth=smooth)  # type: ignore[arg-type]
    pos, heading = _errors(res, out)
    assert 0.3 < raw < 1.6  # the receiver's white noise and bias walk (a sanity check of the reference)
    assert pos <= raw, (pos, raw)
    assert heading < 0.2, heading
    assert np.mean(out.gps_accepted) >= 0.98, np.mean(out.gps_accepted)


@pytest.mark.parametrize("gps_hz", [1.0, 10.0])
@pytest.mark.parametrize("smooth", [True, False])
def test_fixes_without_receiver_velocity(gps_hz: float, smooth: bool) -> None:
    res, inputs, cfg, datum = _simulate(gps_hz, 100.0)
    for key in ("gps_vel_t_s", "gps_vel_enu_mps", "gps_vel_cov_m2ps2"):
        del inputs[key]
    raw = _raw_gps_rmse(res, inputs, cfg, datum)
    out = fuse_session(**inputs, config=cfg, smooth=smooth)  # type: ignore[arg-type]
    pos, heading = _errors(res, out)
    assert pos <= 1.2 * raw, (pos, raw)
    assert heading < 0.35, heading
    assert np.mean(out.gps_accepted) >= 0.98, np.mean(out.gps_accepted)


def test_sparse_speed_rate_follows_a_braking_cycle() -> None:
    """Speed 40 + 15 sin(2 pi t / 8) m/s sampled at 1 Hz (rate up to 11.8 m/s^2, an 8 s
    braking-accelerating cycle): the speed rate at 100 Hz within 1.2 m/s^2 RMS of the analytic one, where
    a 5-sample (5 s) quadratic Savitzky-Golay fit interpolated linearly is off by several m/s^2."""
    from scipy.signal import savgol_filter

    w = 2.0 * np.pi / 8.0
    tg = np.arange(0.0, 60.0, 1.0)
    speed = 40.0 + 15.0 * np.sin(w * tg)
    t = np.arange(5.0, 55.0, 0.01)
    truth = 15.0 * w * np.cos(w * t)
    cfg = FusionConfig()
    gap = _reference_gap(tg, cfg)
    assert gap == pytest.approx(2.5)
    rate = _rate_at(t, tg, speed, cfg.reference_window_s, gap)
    err = float(np.sqrt(np.mean((rate - truth) ** 2)))
    smoothed = np.interp(t, tg, savgol_filter(speed, 5, 2, deriv=1, delta=1.0))
    assert err < 1.2, err
    assert float(np.sqrt(np.mean((smoothed - truth) ** 2))) > 2.0 * err
    # The samples' own derivative (the velocity from a fix-only track) is the same PCHIP one.
    d = _savgol_derivative(tg, speed, cfg.reference_window_s, gap)
    inner = (tg > 5.0) & (tg < 55.0)
    np.testing.assert_allclose(d[inner], np.interp(tg[inner], t, rate), atol=1e-9)


def test_reference_gap_bridges_one_missed_message_only() -> None:
    """A 1 Hz receiver missing one message (2 s) keeps its reference rate; a 3 s gap has none."""
    tg = np.concatenate([np.arange(0.0, 10.0), np.arange(11.0, 20.0), np.arange(23.0, 30.0)])
    cfg = FusionConfig()
    gap = _reference_gap(tg, cfg)
    t = np.array([9.5, 10.5, 21.0, 22.0])
    rate = _rate_at(t, tg, 3.0 * tg, cfg.reference_window_s, gap)
    np.testing.assert_allclose(rate[:2], 3.0, atol=1e-9)
    assert np.all(np.isnan(rate[2:]))
    # A 10 Hz receiver keeps the absolute rule (0.5 s).
    assert _reference_gap(np.arange(0.0, 5.0, 0.1), cfg) == pytest.approx(cfg.max_reference_gap_s)
