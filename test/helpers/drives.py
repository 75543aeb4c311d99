"""Synthetic drives for the chassis tests: a random drive with a standstill, the bundled car with an aero
map, and a steady circle on a banked road (inputs for the live estimator and the offline path alike)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.vehicle import AeroMap, Vehicle, load_vehicle

G = 9.80665
FS = 200.0
"""Sample rate of :func:`banked_circle`, Hz."""
BANK = 0.08
"""rad, the road's crossfall in :func:`banked_circle` (about 4.6 deg, falling to the right)."""
SPRING_ROLL = 0.012
"""rad, chassis roll on the springs in :func:`banked_circle` (right side down); the tyres' deflection adds to it."""
SPEED, RADIUS = 11.0, 150.0  # m/s, m: V^2 / (g R) = 0.082, about tan(BANK): little lateral transfer
STATIC = np.array([0.020, 0.021, 0.025, 0.024])
"""m, damper readings at static load in :func:`banked_circle`."""


def random_drive(n: int, seed: int, nan_every: int = 0) -> tuple:
    """150 samples at standstill (calibration), then random rates, forces, speeds and travels, 1 kHz."""
    rng = np.random.default_rng(seed)
    t = 10.0 + np.arange(n) * 1e-3 + rng.uniform(0.0, 2e-4, n)
    still = np.arange(n) < 150
    w = np.where(still[:, None], 0.0, rng.normal(0.0, 0.5, (n, 3)))
    f = np.where(still[:, None], [0.0, 0.0, G], rng.normal([0.0, 0.0, G], [8.0, 12.0, 3.0], (n, 3)))
    rot = Rotation.from_euler("xyz", rng.normal(0.0, 0.05, (n, 3))).as_matrix()
    v = np.where(still[:, None], 0.0, rng.normal([40.0, 0.0, 0.0], [20.0, 1.0, 0.2], (n, 3)))
    x = 0.03 + np.where(still[:, None], 0.0, rng.normal(0.0, 0.01, (n, 4)))
    if nan_every:
        x[150 + rng.integers(0, n - 150, n // nan_every), rng.integers(0, 4, n // nan_every)] = np.nan
    return t, w, f, rot, v, x


def map_vehicle() -> Vehicle:
    """The bundled car with a ride-height aero map: CzA of each axle rising as its own end comes down
    and falling as the other end does (-20 % to +25 % over +-25 mm), on an uneven grid."""
    veh = load_vehicle()
    front = np.array([-0.025, -0.01, 0.0, 0.004, 0.025])
    rear = np.array([-0.025, -0.005, 0.0, 0.025])
    ff, rr = np.meshgrid(front, rear, indexing="ij")
    cza_f = veh.aero.cza_m2[0] * (1.0 - 8.0 * ff + 3.0 * rr + 60.0 * ff * rr)
    cza_r = veh.aero.cza_m2[1] * (1.0 + 2.0 * ff - 7.0 * rr - 40.0 * rr * rr)
    return replace(veh, aero=replace(veh.aero, ride_height_map=AeroMap(front, rear, cza_f, cza_r)))


def banked_circle(n: int, roll_road: float, wobble_rad: float = 0.0, wobble_hz: float = 2.0) -> dict[str, np.ndarray]:
    """A car on a steady left-hand circle on a road with crossfall BANK, its body rolled ``roll_road``
    relative to the road, plus ``wobble_rad sin(2 pi wobble_hz t)`` (a roll oscillation on the springs):
    attitude, body rates, specific force, velocity, the road-relative roll ``roll_road`` (N,), and damper
    readings whose wheel travels tilt the chassis by SPRING_ROLL on its springs (the tyres' deflection
    comes on top; they leave out the wobble)."""
    veh = load_vehicle()
    t = np.arange(n) / FS
    yaw_rate = SPEED / RADIUS
    yaw = yaw_rate * t
    om = 2.0 * np.pi * wobble_hz
    roll = roll_road + wobble_rad * np.sin(om * t)
    rot = Rotation.from_euler("ZYX", np.stack([yaw, np.zeros(n), BANK + roll], 1))
    mat = rot.as_matrix()
    v_enu = SPEED * np.stack([np.cos(yaw), np.sin(yaw), np.zeros(n)], 1)
    a_enu = SPEED * yaw_rate * np.stack([-np.sin(yaw), np.cos(yaw), np.zeros(n)], 1)
    f_body = rot.inv().apply(a_enu + np.array([0.0, 0.0, G]))
    # ZYX Euler rates at zero pitch: omega_body = R^T (0, 0, yaw rate) + (roll rate, 0, 0)
    w_body = rot.inv().apply(np.tile([0.0, 0.0, yaw_rate], (n, 1)))
    w_body[:, 0] += wobble_rad * om * np.cos(om * t)
    # bump positive: the right wheels (y < 0) in bump, the left in droop, x_w = -y tan(roll)
    xw = -veh.geometry.corners_m[:, 1] * np.tan(SPRING_ROLL)
    travel = np.tile(STATIC + xw / veh.suspension.motion_ratio, (n, 1))
    return {
        "t": t, "rot": mat, "quat": rot.as_quat(), "v": v_enu, "f": f_body, "w": w_body, "travel": travel,
        "roll_road": roll,
    }  # fmt: skip
