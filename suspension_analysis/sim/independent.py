"""An independent load truth: a rigid-car wheel-load formula that this project did not write.

The formula is that of TUMFTM laptime-simulation's ``Car`` (github:TUMFTM/laptime-simulation, LGPL-3.0,
commit afa0aa710adb9fdd23fa3d6fbdd6a13664253616, ``laptimesim/src/car.py`` lines 42-76 for its constant
parts and 120-158 for the loads), re-derived here in this module's own terms (no code of it is used).
For a car of mass m, CoG height h, CoG to front / rear axle l_f / l_r (l = l_f + l_r), tracks s_f / s_r,
downforce coefficients CzA_f / CzA_r, air density rho and gravity g, at speed v with longitudinal and
lateral acceleration a_x, a_y (vehicle axes, x forward, y left):

    Fz_fl,fr = m g l_r / (2 l) - m h a_x / (2 l) -/+ m a_y h l_r / (l s_f) + rho CzA_f v^2 / 4
    Fz_rl,rr = m g l_f / (2 l) + m h a_x / (2 l) -/+ m a_y h l_f / (l s_r) + rho CzA_r v^2 / 4

(upper sign left), each held at >= 30 N. Its simplifications, against this project's load model
(:mod:`suspension_analysis.chassis.loads`) and simulator (:mod:`.states`):

- rigid car, quasi-static: no suspension, ride or wheel-hop dynamics, no unsprung masses of their own,
  no roll or pitch of the body, flat road (no grade, bank or vertical curvature);
- lateral transfer: the whole roll moment m a_y h, split between the axles as the static weight
  (front share l_r / l), not by the roll-stiffness split of the suspension;
- longitudinal transfer m h a_x / l from the net acceleration only: drag does not pitch the car (in this
  project's terms the drag acts at ground level, ``aero.drag_height_m = 0``);
- aero: constant CzA per axle, each axle's downforce shared equally by its two wheels (no ride-height
  map, no aero pitch moment beyond the axle split);
- no yaw-acceleration term (Izz r' moves lateral force, not load), no camber or tyre effects;
- loads never below 30 N (a lifted wheel is not modelled).

:func:`formula_travel` makes damper-potentiometer travels that follow the same assumptions: the load
change from static, less the unsprung masses' own horizontal inertia (which reaches the tyre without
compressing the spring, as the real car and this project's potentiometer model have it), is carried by
spring, anti-roll bar and damper in parallel (a massless body: the body's inertia is already in the
formula), and the road roughness adds the travel of this project's linear ride model forced by the road
alone (zero-mean; the formula's truth has no road input).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d
from scipy.signal import lfilter

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.vehicle import Vehicle
from suspension_analysis.io.arrays import TravelArrays
from suspension_analysis.sim.errors import SimError
from suspension_analysis.sim.ride import build_ride_model
from suspension_analysis.sim.sensors import pot_measure
from suspension_analysis.sim.session import SessionConfig, SimResult, _nearest, simulate_session
from suspension_analysis.sim.track import Path3D, _periodic_path

F64 = npt.NDArray[np.float64]

FORMULA_MIN_LOAD_N = 30.0
"""The formula's lower bound on a wheel load, N."""

LEFT = np.array([1.0, -1.0, 1.0, -1.0])
"""+1 for a left wheel, -1 for a right one (corner order fl, fr, rl, rr)."""


@dataclass(frozen=True)
class RigidCar:
    """Parameters of the rigid-car load formula (SI units).

    Attributes:
        mass_kg, cog_height_m: m, h. lf_m, lr_m: CoG to front / rear axle. track_front_m, track_rear_m.
        cza_front_m2, cza_rear_m2: downforce coefficient times area per axle. air_density_kg_m3, g_mps2.
    """

    mass_kg: float
    cog_height_m: float
    lf_m: float
    lr_m: float
    track_front_m: float
    track_rear_m: float
    cza_front_m2: float
    cza_rear_m2: float
    air_density_kg_m3: float
    g_mps2: float = 9.81

    @classmethod
    def from_vehicle(cls, v: Vehicle, g_mps2: float = 9.81) -> RigidCar:
        """The rigid car of a vehicle file (its corner geometry, mass and per-axle CzA)."""
        return cls(v.mass.total_kg, v.geometry.cog_height_m, v.geometry.a_m, v.geometry.b_m,
                   float(v.geometry.track_m[0]), float(v.geometry.track_m[1]), float(v.aero.cza_m2[0]),
                   float(v.aero.cza_m2[1]), v.aero.air_density_kg_per_m3, g_mps2)


def rigid_car_loads(car: RigidCar, speed_mps: npt.ArrayLike, ax_mps2: npt.ArrayLike,
                    ay_mps2: npt.ArrayLike) -> F64:
    """(N, 4) wheel loads of the rigid-car formula (module docstring), N, corner order fl, fr, rl, rr.

    Args: speed (N,) m/s; ax, ay (N,) vehicle-axis accelerations, m/s^2 (x forward, y left).
    """
    v, ax, ay = (np.asarray(x, np.float64) for x in (speed_mps, ax_mps2, ay_mps2))
    c = car
    wb = c.lf_m + c.lr_m
    # axle shares of the weight: the front carries l_r / l, the rear l_f / l
    share = np.array([c.lr_m, c.lr_m, c.lf_m, c.lf_m]) / wb
    static = 0.5 * c.mass_kg * c.g_mps2 * share
    # pitch: the moment m h a_x over the wheelbase, half to each wheel, off the front onto the rear
    lon = 0.5 * c.mass_kg * c.cog_height_m / wb * np.array([-1.0, -1.0, 1.0, 1.0])
    # roll: each axle takes its weight share of m a_y h over its own track; a left turn unloads the left
    tracks = np.array([c.track_front_m, c.track_front_m, c.track_rear_m, c.track_rear_m])
    lat = -LEFT * c.mass_kg * c.cog_height_m * share / tracks
    # aero: q CzA per axle, shared by its two wheels
    aero = 0.25 * c.air_density_kg_m3 * np.array([c.cza_front_m2, c.cza_front_m2, c.cza_rear_m2, c.cza_rear_m2])
    fz = static[None, :] + ax[:, None] * lon[None, :] + ay[:, None] * lat[None, :] + (v**2)[:, None] * aero
    return np.asarray(np.maximum(fz, FORMULA_MIN_LOAD_N))


def unsprung_direct_loads(v: Vehicle, ax_mps2: F64, ay_mps2: F64) -> F64:
    """(N, 4) load change that the unsprung masses' own horizontal inertia puts straight on the tyres, N.

    Each axle's unsprung mass m_u at wheel-centre height r: a lateral pair m_u r a_y / t per wheel (a left
    turn unloads the left) and a longitudinal pair sum(m_u r) a_x / l shared by the two wheels of an axle.
    """
    mu = v.mass.unsprung_corner_kg()
    mh = mu * np.repeat(v.tyres.loaded_radius_m, 2)
    mh_axle = np.repeat(mh[0::2] + mh[1::2], 2)
    tracks = np.repeat(v.geometry.track_m, 2)
    lat = -LEFT[None, :] * (mh_axle / tracks)[None, :] * ay_mps2[:, None]
    lon = 0.5 * float(mh.sum()) / v.geometry.wheelbase_m * ax_mps2[:, None] * np.array([-1.0, -1.0, 1.0, 1.0])
    return np.asarray(lat + lon)


def _first_order(force_n: F64, k: float, c: float, fs_hz: float) -> F64:
    """x(t) of c x' + k x = F(t), from rest at the first sample's static solution (bilinear transform)."""
    # s -> 2 fs (1 - z^-1) / (1 + z^-1): X/F = (1 + z^-1) / ((2 fs c + k) + (k - 2 fs c) z^-1)
    a0 = 2.0 * fs_hz * c + k
    b = np.array([1.0, 1.0]) / a0
    a = np.array([1.0, (k - 2.0 * fs_hz * c) / a0])
    x0 = force_n[0] / k
    zi = np.array([x0 - b[0] * force_n[0]])  # steady state at the first input
    return np.asarray(lfilter(b, a, force_n, zi=zi)[0])


def formula_travel(v: Vehicle, fz_n: F64, ax_mps2: F64, ay_mps2: F64, fs_hz: float) -> F64:
    """(N, 4) damper travel from static (bump positive), m, that carries the formula's loads ``fz_n``.

    The spring-side load change dF = Fz - Fz_static - F_u,direct (:func:`unsprung_direct_loads`) is
    carried per axle by the heave pair (springs and dampers: c x' + k x = (dF_L + dF_R) / 2) and the roll
    pair (springs, bar and dampers: c y' + (k + 2 k_bar) y = (dF_L - dF_R) / 2, y half the travel
    difference), with the wheel rate k, the bar rate at the wheel k_bar and the damping c of the vehicle
    file; wheel travel = damper travel x motion ratio.
    """
    static = v.static_corner_loads_n()
    dfz = fz_n - static[None, :] - unsprung_direct_loads(v, ax_mps2, ay_mps2)
    kw = v.suspension.wheel_rate_n_per_m
    cw = v.suspension.damping_n_s_per_m
    kbar = v.anti_roll_bar_rate_n_per_m()
    xw = np.empty_like(dfz)
    for ax, (left, right) in enumerate(((0, 1), (2, 3))):
        k, c = float(kw[left]), float(cw[left])
        heave = _first_order(0.5 * (dfz[:, left] + dfz[:, right]), k, c, fs_hz)
        roll = _first_order(0.5 * (dfz[:, left] - dfz[:, right]), k + 2.0 * float(kbar[ax]), c, fs_hz)
        xw[:, left], xw[:, right] = heave + roll, heave - roll
    return np.asarray(xw / v.suspension.motion_ratio[None, :])


def raceline_path(csv_path: str | Path, ds_m: float = 2.0, smooth_m: float = 0.0) -> Path3D:
    """The closed, flat racing line of a TUMFTM racetrack-database ``racelines/*.csv`` (``# x_m,y_m``).

    ``smooth_m``: optional Gaussian sigma along the line, m, applied (circularly) to the points.
    """
    xy = np.loadtxt(csv_path, delimiter=",", comments="#", dtype=np.float64)
    if np.hypot(*(xy[-1] - xy[0])) < 1e-6:
        xy = xy[:-1]  # the closing point repeats the first
    if smooth_m > 0:
        step = float(np.median(np.hypot(*np.diff(xy, axis=0).T)))
        xy = gaussian_filter1d(xy, smooth_m / step, axis=0, mode="wrap")
    return _periodic_path(xy, np.zeros(len(xy)), ds_m)


@dataclass
class IndependentSession:
    """A simulated session whose load truth is the rigid-car formula.

    Attributes:
        sim: the simulator's session (IMU, GPS from :func:`.session.simulate_session`), its potentiometers
            replaced by :func:`formula_travel` plus the road-only ride travel, with the sensor noise model;
            ``sim.table``'s ``fz_*_n`` columns are the formula's loads at the IMU rate (the simulator's own
            ride-model loads kept as ``fz_sim_*_n``).
        car: the formula's parameters. fz_fine_n: (N, 4) formula loads on the fine grid, N.
        travel_fine_m: (N, 4) the potentiometers' true damper travel (formula part + road part), m.
    """

    sim: SimResult
    car: RigidCar
    fz_fine_n: F64
    travel_fine_m: F64


def independent_session(vehicle: Vehicle, line: Path3D, config: SessionConfig,
                        g_mps2: float = 9.81) -> IndependentSession:
    """Drive ``vehicle`` along ``line`` (project simulator: quasi-steady lap, kinematics, IMU, GPS) with the
    rigid-car formula's loads as the truth and potentiometers that follow the formula (module docstring)."""
    sim = simulate_session(vehicle, config, line=line)
    tr = sim.truth
    t = tr.t_s
    fs = 1.0 / float(t[1] - t[0])
    # vehicle-axis accelerations: the horizontal CoG acceleration turned by the heading (flat road; the
    # body's ride roll and pitch are not the formula's, which has none)
    psi = tr.extra["yaw_unwrapped_rad"]
    a_e = tr.acceleration_mps2
    ax = np.cos(psi) * a_e[:, 0] + np.sin(psi) * a_e[:, 1]
    ay = -np.sin(psi) * a_e[:, 0] + np.cos(psi) * a_e[:, 1]
    speed = np.hypot(tr.velocity_mps[:, 0], tr.velocity_mps[:, 1])
    car = RigidCar.from_vehicle(vehicle, g_mps2)
    fz = rigid_car_loads(car, speed, ax, ay)
    # the formula's static loads use its own g: the travel is made about the vehicle file's static
    # loads (standard gravity), so take the formula's static loads off first
    fz_static_formula = rigid_car_loads(car, np.zeros(1), np.zeros(1), np.zeros(1))[0]
    dfz = fz - fz_static_formula[None, :] + vehicle.static_corner_loads_n()[None, :]
    travel = formula_travel(vehicle, dfz, ax, ay, fs)
    # road roughness: the linear ride model forced by the road alone (superposition: the part of the
    # simulator's damper travel that the road makes)
    model = build_ride_model(vehicle)
    q_road, _, _ = model.simulate(t, tr.road_m, np.zeros((len(t), 7)))
    travel = travel + (q_road @ model.d_matrix.T) / vehicle.suspension.motion_ratio[None, :]

    rng = np.random.default_rng(config.seed + 7919)
    t_imu_end = float(sim.table["t_s"][-1])
    pidx = _nearest(t, config.pot.rate_hz, t_imu_end)
    pots = pot_measure(travel[pidx], config.pot, rng)
    old = sim.session.travel
    if old is None:
        raise SimError("independent_session: the simulator made no potentiometer data")
    sim.session = replace(sim.session, travel=TravelArrays(stamp_ns=old.stamp_ns, position_m=pots,
                                                           names=old.names))
    idx = np.round(sim.table["t_s"] * fs).astype(np.int64)
    for i, c in enumerate(CORNER_SUFFIXES):
        sim.table[f"fz_sim_{c}_n"] = sim.table[f"fz_{c}_n"]
        sim.table[f"fz_{c}_n"] = fz[idx, i]
    sim.meta["load_truth"] = {
        "model": "rigid-car wheel-load formula of TUMFTM laptime-simulation (Car, laptimesim/src/car.py "
                 "lines 42-76, 120-158, commit afa0aa710adb9fdd23fa3d6fbdd6a13664253616), re-derived in "
                 "suspension_analysis.sim.independent",
        "g_mps2": g_mps2,
    }
    return IndependentSession(sim, car, fz, travel)
