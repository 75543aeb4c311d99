"""Synthetic-session messages and the causal replay's position error, for the fusion tests."""

from __future__ import annotations

from typing import Any

import numpy as np

from suspension_analysis.fusion.geodesy import geodetic_to_enu
from suspension_analysis.fusion.online import CausalTrack, replay_causal
from suspension_analysis.fusion.synthetic import SyntheticSession, Truth


def session_messages(ses: SyntheticSession, with_velocity: bool = True) -> dict[str, Any]:
    """The session's sensor messages as the keyword arguments that both :func:`fuse_session` and
    ``replay_causal`` take: IMU, GPS fixes with their covariance and (with ``with_velocity``) the
    receiver velocity at the fix times."""
    kw: dict[str, Any] = dict(
        imu_t_s=ses.imu_t_s,
        gyro_radps=ses.gyro_radps,
        specific_force_mps2=ses.specific_force_mps2,
        gps_t_s=ses.gps_t_s,
        lat_deg=ses.lat_deg,
        lon_deg=ses.lon_deg,
        alt_m=ses.alt_m,
        gps_cov_m2=ses.gps_cov_m2,
    )
    if with_velocity:
        kw.update(gps_vel_t_s=ses.gps_t_s, gps_vel_enu_mps=ses.gps_vel_enu_mps, gps_vel_cov_m2ps2=ses.gps_vel_cov_m2ps2)
    return kw


def replay_errors(ses: SyntheticSession, **kw: Any) -> tuple[CausalTrack, np.ndarray, np.ndarray]:
    """replay_causal on all the session's messages (receiver velocity included; ``kw`` its options),
    the horizontal position error (m) against the truth at each output and that truth's index in
    ``ses.truth_imu``. The filter's datum is its first fix, the truth's the session's."""
    messages = session_messages(ses)
    c = replay_causal(**messages, **kw)
    assert c.datum is not None
    off = geodetic_to_enu([c.datum.lat_deg], [c.datum.lon_deg], [c.datum.alt_m], ses.sensors.datum)[0]
    k = np.searchsorted(ses.truth_imu.t_s, c.t_s - 1e-9)
    e = np.linalg.norm(c.position_enu_m[:, :2] + off[:2] - ses.truth_imu.position_enu_m[k, :2], axis=1)
    return c, e, k


def noisy_attitude_inputs(tr: Truth, seed: int = 7) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """A truth's gyro (biased by (0.004, -0.003, 0.005) rad/s, 2 mrad/s noise) and specific force (0.05 m/s^2
    noise), and the keyword arguments of ``estimate_attitude`` (speed, its rate, the ENU velocity and a
    start 0.05 rad off in roll and 0.35 rad in yaw)."""
    from suspension_analysis.fusion.attitude import euler_to_quaternion

    rng = np.random.default_rng(seed)
    n = tr.t_s.size
    gyro = tr.gyro_radps + np.array([0.004, -0.003, 0.005]) + rng.normal(0.0, 0.002, (n, 3))
    f = tr.specific_force_mps2 + rng.normal(0.0, 0.05, (n, 3))
    speed = np.linalg.norm(tr.velocity_enu_mps, axis=1)
    speed_rate = np.sum(tr.velocity_enu_mps * tr.accel_enu_mps2, axis=1) / speed
    q0 = euler_to_quaternion(tr.roll_rad[0] + 0.05, tr.pitch_rad[0], tr.yaw_rad[0] + 0.35)[0]
    kw = {"speed_mps": speed, "speed_rate_mps2": speed_rate, "velocity_enu_mps": tr.velocity_enu_mps, "q0_xyzw": q0}
    return gyro, f, kw
