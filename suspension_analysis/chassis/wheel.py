"""Tyre contact-point speed and wheel camber: what the slip inversion takes from the chassis state.

One set of equations for the offline pipeline (whole sessions, broadcasting arrays) and the live
``slip_inversion`` node (one sample, plain floats): :func:`contact_speed_mps` and
:func:`wheel_inclination_rad` are elementwise, so the same expression runs on (N, 1) x (4,) arrays and on
one corner's floats, with the same rounding. :class:`WheelKinematics` holds the per-corner constants of a
vehicle and calls them both ways. Body frame ISO 8855, corner order fl, fr, rl, rr.

Camber is the static camber plus the body's roll relative to the road (the roll of the ride-height
plane, :class:`~suspension_analysis.chassis.ride_height.RideHeights`), never the roll in the world: on
a banked road or a crossfall the wheels lean with the road, and only the body's roll on its springs
changes their inclination to it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array
from suspension_analysis.chassis.vehicle import Vehicle

ISO_CAMBER_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])
"""Automotive camber (negative = top inboard) to ISO-W inclination (positive = top towards -y) per corner."""

_X = TypeVar("_X", float, F64)


def contact_speed_mps(vx_mps: _X, wy_rps: _X, wz_rps: _X, corner_y_m: _X, corner_z_m: _X) -> _X:
    """Forward speed of a tyre contact point, body axes, m/s.

    ``(v + omega x r)_x = v_x + omega_y r_z - omega_z r_y``: the CoG velocity plus the rotation's share at
    the contact point ``r`` (CoG to contact patch). Elementwise: plain floats for one corner, or arrays
    that broadcast, e.g. (N, 1) body velocity and rates with the (4,) corner coordinates.

    Args:
        vx_mps: CoG velocity along body x, m/s. wy_rps, wz_rps: body pitch and yaw rates, rad/s.
        corner_y_m, corner_z_m: contact-patch position from the CoG, body y and z, m.
    """
    return vx_mps + wy_rps * corner_z_m - wz_rps * corner_y_m


def wheel_inclination_rad(static_inclination_rad: _X, roll_road_rad: _X, camber_roll_factor: float) -> _X:
    """ISO-W inclination of a wheel: static plus ``camber_roll_factor`` times the roll relative to the road.

    Elementwise like :func:`contact_speed_mps`. ``roll_road_rad`` must be finite (callers put 0, the
    static camber, where the roll relative to the road is not known: :func:`finite_or_zero`).

    Args:
        static_inclination_rad: static camber as ISO-W inclination (``ISO_CAMBER_SIGN * camber``), rad.
        roll_road_rad: body roll relative to the road plane, positive right side down, rad.
        camber_roll_factor: change of inclination per radian of that roll (1 = the wheels lean with the
            body).
    """
    return static_inclination_rad + camber_roll_factor * roll_road_rad


def finite_or_zero(x: float) -> float:
    """``x`` if finite, else 0.0 (``np.nan_to_num(x, nan=0, posinf=0, neginf=0)`` for one float)."""
    return x if math.isfinite(x) else 0.0


class WheelKinematics:
    """Per-corner constants of a vehicle and the contact speed / camber both ways.

    Attributes:
        corner_y_m, corner_z_m: (4,) contact-patch position from the CoG, body y and z, m.
        static_inclination_rad: (4,) static camber as ISO-W inclination, rad.
        camber_roll_factor: change of inclination per radian of roll relative to the road.
    """

    def __init__(
        self,
        corner_y_m: npt.ArrayLike,
        corner_z_m: npt.ArrayLike,
        static_inclination_rad: npt.ArrayLike,
        camber_roll_factor: float = 1.0,
    ) -> None:
        self.corner_y_m = as_array("corner_y_m", corner_y_m, (4,)).copy()
        self.corner_z_m = as_array("corner_z_m", corner_z_m, (4,)).copy()
        self.static_inclination_rad = as_array("static_inclination_rad", static_inclination_rad, (4,)).copy()
        self.camber_roll_factor = float(camber_roll_factor)
        # plain-float copies for the per-sample methods (indexing a numpy array costs ~0.1 us a value)
        self._yz = tuple((float(y), float(z)) for y, z in zip(self.corner_y_m, self.corner_z_m, strict=True))
        self._g0 = tuple(float(g) for g in self.static_inclination_rad)

    @classmethod
    def of(cls, vehicle: Vehicle, camber_roll_factor: float = 1.0) -> WheelKinematics:
        """From the vehicle file: ``geometry.corners_m`` and ``suspension.static_camber_rad``."""
        c = vehicle.geometry.corners_m
        return cls(c[:, 1], c[:, 2], ISO_CAMBER_SIGN * vehicle.suspension.static_camber_rad, camber_roll_factor)

    def contact_speed(self, velocity_body_mps: npt.ArrayLike, omega_body_rps: npt.ArrayLike) -> F64:
        """(N, 4) forward speed of the contact points, m/s, from (N, 3) body velocity and rates."""
        v = as_array("velocity_body_mps", velocity_body_mps, (None, 3))
        w = as_array("omega_body_rps", omega_body_rps, (v.shape[0], 3))
        return contact_speed_mps(v[:, 0, None], w[:, 1, None], w[:, 2, None], self.corner_y_m, self.corner_z_m)

    def camber(self, roll_road_rad: npt.ArrayLike) -> F64:
        """(N, 4) ISO-W inclination, rad, from the (N,) roll relative to the road (non-finite -> 0)."""
        roll = np.nan_to_num(as_array("roll_road_rad", roll_road_rad, (None,)), nan=0.0, posinf=0.0, neginf=0.0)
        return wheel_inclination_rad(self.static_inclination_rad[None, :], roll[:, None], self.camber_roll_factor)

    def contact_speed_sample(self, velocity_body_mps: Sequence[float], omega_body_rps: Sequence[float]) -> list[float]:
        """One sample of :meth:`contact_speed`: body velocity and rates (3 floats each) -> 4 floats."""
        vx, wy, wz = float(velocity_body_mps[0]), float(omega_body_rps[1]), float(omega_body_rps[2])
        return [contact_speed_mps(vx, wy, wz, y, z) for y, z in self._yz]

    def camber_sample(self, roll_road_rad: float) -> list[float]:
        """One sample of :meth:`camber`: the roll relative to the road (non-finite -> 0) -> 4 floats."""
        roll, k = finite_or_zero(float(roll_road_rad)), self.camber_roll_factor
        return [wheel_inclination_rad(g, roll, k) for g in self._g0]
