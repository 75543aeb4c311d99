"""Closed-form steady-state corner loads and the wheel travels that carry them, for the chassis tests.

Written out from the textbook load transfer (Milliken, RCVD ch. 18) and the vehicle file, independently
of the chassis code they check.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle

G = 9.80665
STATIC_TRAVEL = np.array([0.020, 0.021, 0.025, 0.024])
"""Damper travels (m, FL FR RL RR) of the test car at rest: the potentiometer offsets to recover."""


def closed_form_loads(veh: Vehicle, ay: float, v: float, g: float) -> np.ndarray:
    """Steady-state corner loads, textbook form (e.g. Milliken, RCVD ch. 18), from the vehicle file.

    Unsprung masses transfer their own lateral inertia straight to their tyres (at wheel-centre
    height); the sprung mass's roll moment about the ground (roll centres at ground level) divides
    between the axles by the roll stiffness of suspension and tyres in series. At constant speed the
    driven tyres push against the drag at the road, ``h`` below the CoG where the drag acts: ``D h / L``
    moves from the front to the rear axle.
    """
    c = veh.geometry.corners_m
    a, b = c[0, 0], -c[2, 0]
    m = veh.mass.total_kg
    h = -c[:, 2].mean()
    t = np.array([c[0, 1] - c[1, 1], c[2, 1] - c[3, 1]])
    ks = veh.suspension.roll_stiffness_n_m_per_rad
    kt = veh.tyres.vertical_stiffness_n_per_m[[0, 2]] * t**2 / 2
    k = 1 / (1 / ks + 1 / kt)
    mu, hu = veh.mass.unsprung_kg, veh.tyres.loaded_radius_m
    ms = m - mu.sum()
    hs = (m * h - mu @ hu) / ms
    axle_static = m * g * np.array([b, a]) / (a + b)
    transfer = (ms * ay * hs * k / k.sum() + mu * ay * hu) / t
    down = 0.5 * veh.aero.air_density_kg_per_m3 * veh.aero.cza_m2 * v * v
    drag = 0.5 * veh.aero.air_density_kg_per_m3 * veh.aero.cda_m2 * v * v
    axle = axle_static + down + drag * h / (a + b) * np.array([-1.0, 1.0])
    out = np.empty(4)
    for i in range(2):
        out[2 * i] = axle[i] / 2 - transfer[i]  # left (inside of a left turn)
        out[2 * i + 1] = axle[i] / 2 + transfer[i]  # right
    return out


def wheel_travel_for(veh: Vehicle, dfz: np.ndarray, ay: float = 0.0, ax: float = 0.0) -> np.ndarray:
    """Wheel travels whose spring and anti-roll-bar forces carry the load changes ``dfz`` (4,).

    The unsprung masses' own inertia (lateral ``ay``, longitudinal ``ax``) reaches the tyres without
    passing through the springs, so that part of ``dfz`` is taken out first.
    """
    mu, hu = veh.mass.unsprung_kg, veh.tyres.loaded_radius_m
    t = veh.geometry.track_m
    lat = np.repeat(mu * hu * ay / t, 2) * np.array([-1.0, 1.0, -1.0, 1.0])
    lon = float(mu @ hu) * ax / veh.geometry.wheelbase_m / 2 * np.array([-1.0, -1.0, 1.0, 1.0])
    dfz = dfz - lat - lon
    kw = veh.suspension.wheel_rate_n_per_m
    kb = veh.anti_roll_bar_rate_n_per_m()
    xw = np.empty(4)
    for i, (lft, rgt) in enumerate(((0, 1), (2, 3))):
        heave = (dfz[lft] + dfz[rgt]) / (2 * kw[lft])
        roll = (dfz[lft] - dfz[rgt]) / (2 * (kw[lft] + 2 * kb[i]))
        xw[lft], xw[rgt] = heave + roll, heave - roll
    return xw


def steady(n_still: int = 200, n_turn: int = 600, radius: float = 120.0, speed: float = 40.0) -> tuple:
    """A standstill of ``n_still`` then a steady left turn of ``n_turn`` samples at 200 Hz, as the live
    chassis estimator takes it: ``(vehicle, t_s (N,), gyro (N, 3), specific force (N, 3), body-to-ENU
    rotation (N, 3, 3), body velocity (N, 3), damper travel (N, 4), closed-form turn loads (4,))``."""
    veh = load_vehicle()
    n = n_still + n_turn
    t = np.arange(n) * 0.005
    v = np.where(np.arange(n) < n_still, 0.0, speed)
    w = np.zeros((n, 3))
    w[:, 2] = v / radius
    f = np.stack([np.zeros(n), v * v / radius, np.full(n, G)], axis=1)
    yaw = np.cumsum(w[:, 2]) * 0.005
    rot = Rotation.from_euler("z", yaw[:, None]).as_matrix()
    vb = np.stack([v, np.zeros(n), np.zeros(n)], axis=1)
    fz = closed_form_loads(veh, speed**2 / radius, speed, G)
    xw = wheel_travel_for(veh, fz - veh.static_corner_loads_n(G), speed**2 / radius)
    travel = np.tile(STATIC_TRAVEL, (n, 1))
    travel[n_still:] += xw / veh.suspension.motion_ratio
    return veh, t, w, f, rot, vb, travel, fz
