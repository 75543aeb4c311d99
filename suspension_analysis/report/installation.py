"""Checks of the sensor installation from the data: a residual yaw of the IMU in the car.

An IMU turned by a small yaw ``d`` about the body z axis against what the vehicle file says measures
``f_y' = f_y cos d - f_x sin d``: on a straight, where the car's own lateral specific force ``f_y`` is
only road bank and noise, the longitudinal acceleration leaks into the lateral channel as
``-d f_x``. The fused heading cannot show it (the attitude is steered to the GPS course, so the body's
x axis follows the velocity whatever the IMU's axes), but the regression of ``f_y`` on ``f_x`` over the
straights does: ``d = -sum(f_x f_y) / sum(f_x^2)`` with both centred (a constant bank or grade and the
accelerometer biases drop out). On the simulator a 1.5 deg yaw comes back as 1.54 deg, none as 0.04.
It needs braking and acceleration on the straights (a race lap has plenty; a steady motorway run
little): below :data:`MIN_FX_STD_MPS2` of longitudinal variation no estimate is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]

MIN_SPEED_MPS = 10.0
"""Straights: faster than this, m/s ..."""
MAX_YAW_RATE_RPS = 0.005
"""... and turning slower than this, rad/s (0.3 deg/s: a 2 km radius at 10 m/s)."""
MIN_STRAIGHT_S = 5.0
"""Least time on straights for an estimate, s."""
MIN_FX_STD_MPS2 = 0.3
"""Least standard deviation of the longitudinal specific force on the straights, m/s^2."""


@dataclass(frozen=True)
class YawMisalignment:
    """A residual IMU yaw against the vehicle file's mounting.

    Attributes:
        yaw_rad: the estimate ``d`` (module docstring): add it to ``imu_mounting_rpy_rad``'s yaw.
        std_rad: its formal 1-sigma (white residuals; the true spread is larger), rad.
        straight_s: time on straights used, s. fx_std_mps2: longitudinal variation there, m/s^2.
    """

    yaw_rad: float
    std_rad: float
    straight_s: float
    fx_std_mps2: float

    def as_dict(self) -> dict[str, float]:
        """JSON-ready, in degrees and seconds (``summary.json``)."""
        return {"yaw_deg": float(np.degrees(self.yaw_rad)), "std_deg": float(np.degrees(self.std_rad)),
                "straight_s": self.straight_s, "fx_std_mps2": self.fx_std_mps2}


def imu_yaw_misalignment(t_s: npt.ArrayLike, speed_mps: npt.ArrayLike, yaw_rate_rps: npt.ArrayLike,
                         specific_force_mps2: npt.ArrayLike) -> YawMisalignment | None:
    """The residual IMU yaw (module docstring) from a session's samples.

    Args:
        t_s: (N,) s, increasing. speed_mps: (N,) fused horizontal speed, m/s.
        yaw_rate_rps: (N,) body z rate, rad/s. specific_force_mps2: (N, 3) body frame (the vehicle
            file's mounting applied), m/s^2.

    Returns:
        The estimate, or None without :data:`MIN_STRAIGHT_S` of straights with
        :data:`MIN_FX_STD_MPS2` of longitudinal variation.
    """
    t = np.asarray(t_s, np.float64)
    f = np.asarray(specific_force_mps2, np.float64)
    straight = ((np.asarray(speed_mps, np.float64) > MIN_SPEED_MPS)
                & (np.abs(np.asarray(yaw_rate_rps, np.float64)) < MAX_YAW_RATE_RPS)
                & np.all(np.isfinite(f[:, :2]), axis=1))
    if t.size < 2 or straight.sum() < 3:
        return None
    dt = np.diff(t, append=t[-1])
    dt = np.minimum(dt, 5.0 * float(np.median(dt)))  # a gap does not count as time on a straight
    seconds = float(dt[straight].sum())
    x = f[straight, 0] - f[straight, 0].mean()
    y = f[straight, 1] - f[straight, 1].mean()
    fx_std = float(x.std())
    if seconds < MIN_STRAIGHT_S or fx_std < MIN_FX_STD_MPS2:
        return None
    sxx = float(np.dot(x, x))
    slope = float(np.dot(x, y)) / sxx
    resid = y - slope * x
    std = float(np.sqrt(np.dot(resid, resid) / max(x.size - 2, 1) / sxx))
    # f_y' = -sin(d) f_x: the slope is -sin(d).
    return YawMisalignment(float(np.arcsin(np.clip(-slope, -1.0, 1.0))), std, seconds, fx_std)
