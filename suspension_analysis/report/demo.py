"""A small contract bag for tests, benches and trying the report before the simulator's sample bag.

Built from the analytic trajectory of :mod:`suspension_analysis.fusion.synthetic` (exact IMU and GPS
with seeded noise) plus potentiometer readings from the rigid-body load-transfer model of the vehicle
file and a seeded band-limited road input. It is *not* the vehicle simulator (``sim/``): it only has
to look like a car's data to every stage of the pipeline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from suspension_analysis.chassis.loads import model_corner_loads
from suspension_analysis.chassis.model import load_transfer_params
from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle
from suspension_analysis.fusion.synthetic import SensorSpec, SyntheticTrack, TrackSpec, simulate_session
from suspension_analysis.io.arrays import (
    COVARIANCE_TYPE_KNOWN,
    ImuArrays,
    NavSatFixArrays,
    SessionArrays,
    TravelArrays,
    TwistArrays,
)
from suspension_analysis.io.contract import write_input_bag

EPOCH_NS = 1_767_261_600_000_000_000
"""Stamp of the first sample, ns since 1970 (2026-01-01 10:00 UTC), so the report shows a date."""

_SCALE = 0.22
"""Size of the demo track relative to the synthetic default (about 760 m a lap, some 31 s)."""


def demo_track() -> SyntheticTrack:
    """A short closed track (about 0.76 km) with speeds of 12..32 m/s (1.6 g peak lateral)."""

    def scaled(c: tuple[tuple[int, float, float], ...]) -> tuple[tuple[int, float, float], ...]:
        return tuple((k, a * _SCALE, b * _SCALE) for k, a, b in c)

    x = ((1, 650.0, 0.0), (2, 0.0, 90.0), (3, 30.0, 0.0))
    y = ((1, 0.0, 380.0), (2, 120.0, 0.0), (3, 0.0, -20.0))
    z = ((1, 1.0, 0.0), (2, 0.0, 0.5))
    spec = TrackSpec(speed_min_mps=12.0, speed_max_mps=32.0, lateral_accel_mps2=10.0, sideslip_amp_rad=0.01)
    return SyntheticTrack(spec, scaled(x), scaled(y), z)


def demo_session(
    duration_s: float = 80.0,
    seed: int = 7,
    imu_rate_hz: float = 100.0,
    vehicle: Vehicle | None = None,
    with_travel: bool = True,
    track: SyntheticTrack | None = None,
) -> SessionArrays:
    """Contract input arrays of a demo session (IMU, GPS fix and velocity, potentiometers) on ``track``
    (default :func:`demo_track`)."""
    veh = vehicle or load_vehicle()
    sen = SensorSpec(imu_rate_hz=imu_rate_hz, gps_rate_hz=10.0)
    s = simulate_session(duration_s, track=track or demo_track(), sensors=sen, seed=seed)
    rng = np.random.default_rng(seed + 1)

    def ns(t: np.ndarray) -> np.ndarray:
        return np.round(np.asarray(t) * 1e9).astype(np.int64) + EPOCH_NS

    m = s.gps_t_s.size
    fix = NavSatFixArrays(
        ns(s.gps_t_s),
        s.lat_deg,
        s.lon_deg,
        s.alt_m,
        position_covariance=s.gps_cov_m2.reshape(m, 9),
        position_covariance_type=np.full(m, COVARIANCE_TYPE_KNOWN, np.uint8),
    )
    cov6 = np.zeros((m, 6, 6))
    cov6[:, :3, :3] = s.gps_vel_cov_m2ps2
    vel = TwistArrays(ns(s.gps_t_s), s.gps_vel_enu_mps, covariance=cov6.reshape(m, 36))
    imu = ImuArrays(ns(s.imu_t_s), s.gyro_radps, s.specific_force_mps2)
    travel = None
    if with_travel:
        tr = s.truth_imu
        speed = np.linalg.norm(tr.velocity_enu_mps, axis=1)
        loads = model_corner_loads(tr.specific_force_mps2, speed, load_transfer_params(veh))
        fz0 = veh.static_corner_loads_n()
        wheel = (loads.total_n - fz0) / veh.suspension.wheel_rate_n_per_m
        # Road input: white noise band-passed to 2..20 Hz, 2 mm rms at the wheel.
        sos = butter(4, [2.0, min(20.0, 0.45 * imu_rate_hz)], btype="band", fs=imu_rate_hz, output="sos")
        road = sosfiltfilt(sos, rng.normal(0.0, 1.0, (s.imu_t_s.size, 4)), axis=0)
        road *= 0.002 / road.std(axis=0)
        damper = (wheel + road) / veh.suspension.motion_ratio + 0.02 + rng.normal(0.0, 5e-5, wheel.shape)
        travel = TravelArrays(ns(s.imu_t_s), damper)
    return SessionArrays(imu=imu, fix=fix, vel=vel, travel=travel)


def write_demo_bag(
    path: str | Path,
    duration_s: float = 80.0,
    seed: int = 7,
    imu_rate_hz: float = 100.0,
    with_travel: bool = True,
    overwrite: bool = False,
) -> Path:
    """Write :func:`demo_session` as an mcap rosbag2 folder at ``path``; returns the path."""
    return write_input_bag(
        path, demo_session(duration_s, seed, imu_rate_hz, with_travel=with_travel), overwrite=overwrite
    )
