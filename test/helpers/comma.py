"""The comma2k19 road-car segment (``../shared/data/comma2k19_seg40``) as a logger's session, and its
reference pose.

:func:`comma_session` turns the segment's arrays into the contract's input topics the way a ROS driver
would publish them, without touching the timing: every IMU message is stamped with the dataset's own
gyro time (device boot clock, s -> ns; the accelerometer rows share those stamps), every fix and
velocity with its u-blox time; nothing is resampled, filtered or reordered. The IMU is left in its own
forward-right-down axes (``frame_id`` ``imu_frd``): the vehicle file's mounting (roll pi) turns it into
base_link. The velocity is the receiver's speed and bearing as ENU; the fix has no covariance (unknown).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from suspension_analysis.fusion.geodesy import Datum, ecef_to_enu, ecef_to_enu_rotation
from suspension_analysis.io import ImuArrays, NavSatFixArrays, SessionArrays, TwistArrays

F64 = npt.NDArray[np.float64]

IMU_MOUNTING_RPY_RAD = (float(np.pi), 0.0, 0.0)
"""Forward-right-down IMU axes in base_link (forward-left-up): a half turn about x."""


def _load(base: Path, rel: str) -> F64:
    return np.asarray(np.load(base / rel, allow_pickle=False), np.float64)


def _ns(t_s: F64) -> npt.NDArray[np.int64]:
    return np.round(t_s * 1e9).astype(np.int64)


def comma_session(base: Path) -> SessionArrays:
    """The segment's IMU and u-blox streams as :class:`SessionArrays` (module docstring)."""
    ti = _load(base, "processed_log/IMU/gyro/t")
    ta = _load(base, "processed_log/IMU/accelerometer/t")
    if ti.shape != ta.shape or not np.array_equal(ti, ta):
        raise ValueError("gyro and accelerometer rows are not stamped together in this segment")
    gyro = _load(base, "processed_log/IMU/gyro/value")
    acc = _load(base, "processed_log/IMU/accelerometer/value")
    n = ti.size
    imu = ImuArrays(_ns(ti), gyro, acc, orientation=np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
                    orientation_covariance=np.tile(np.r_[-1.0, np.zeros(8)], (n, 1)),
                    angular_velocity_covariance=np.zeros((n, 9)), linear_acceleration_covariance=np.zeros((n, 9)),
                    log_time_ns=_ns(ti), frame_id="imu_frd")
    tg = _load(base, "processed_log/GNSS/live_gnss_ublox/t")
    g = _load(base, "processed_log/GNSS/live_gnss_ublox/value")
    lat, lon, speed, _, alt, bearing = (g[:, i] for i in range(6))
    m = tg.size
    fix = NavSatFixArrays(_ns(tg), lat, lon, alt, status=np.zeros(m, np.int8), service=np.ones(m, np.uint16),
                          position_covariance=np.zeros((m, 9)), position_covariance_type=np.zeros(m, np.uint8),
                          log_time_ns=_ns(tg), frame_id="gps")
    b = np.radians(bearing)  # degrees clockwise from north -> ENU
    v = np.stack([speed * np.sin(b), speed * np.cos(b), np.zeros(m)], axis=1)
    vel = TwistArrays(_ns(tg), v, np.zeros((m, 3)), np.zeros((m, 36)), log_time_ns=_ns(tg), frame_id="gps")
    return SessionArrays(imu, fix, vel, None)


def comma_reference(base: Path, datum: Datum) -> tuple[F64, F64, F64, F64]:
    """The dataset's own pose of the camera: times (s, boot clock), ENU position (M, 3) m in ``datum``,
    ENU velocity (M, 3) m/s, and the camera's forward heading (M,) rad (ENU, 0 = east, CCW)."""
    from scipy.spatial.transform import Rotation

    tf = _load(base, "global_pose/frame_times")
    p = ecef_to_enu(_load(base, "global_pose/frame_positions"), datum)
    r = ecef_to_enu_rotation(datum)
    v = _load(base, "global_pose/frame_velocities") @ r.T
    q = _load(base, "global_pose/frame_orientations")  # (w, x, y, z), ECEF -> camera (FRD)
    fwd = np.einsum("ij,nj->ni", r, Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()[:, :, 0])
    heading = np.arctan2(fwd[:, 1], fwd[:, 0])
    course = np.arctan2(v[:, 1], v[:, 0])
    # The quaternion's convention (body-to-world or its inverse) is the one that drives forwards.
    fwd_alt = np.einsum("ij,nj->ni", r, Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()[:, 0, :])
    alt = np.arctan2(fwd_alt[:, 1], fwd_alt[:, 0])

    def rms(a: F64) -> float:
        return float(np.sqrt(np.mean(np.angle(np.exp(1j * a)) ** 2)))

    if rms(alt - course) < rms(heading - course):
        heading = alt
    return tf, p, v, heading
