"""Vehicle file: schema, validation and loader.

The vehicle file is YAML (read with ``yaml.safe_load``) and is the one description of the car that
both the simulator and the estimators use. Every key and its unit is documented in the bundled
``config/vehicle_lmp1.yaml``; the schema in short (SI units, body frame ISO 8855: x forward,
y left, z up, origin at the CoG; corner order front_left, front_right, rear_left, rear_right)::

    schema_version: 1
    name: str
    mass: {total_kg, front_axle_kg, rear_axle_kg, sprung_front_kg, sprung_rear_kg,
           unsprung_front_kg, unsprung_rear_kg, inertia_kgm2: 3x3}
    geometry: {corners_m: {corner: [x, y, z]}, ride_height_points_m: {corner: [x, y, z]},
               imu_lever_arm_m: [x, y, z], gps_lever_arm_m: [x, y, z],
               imu_mounting_rpy_rad: [roll, pitch, yaw] | imu_mounting_quaternion_xyzw: [x, y, z, w]}
    suspension: {wheel_rate_n_per_m, motion_ratio, damping_n_s_per_m, static_camber_rad,
                 static_toe_rad: per corner; roll_stiffness_n_m_per_rad: per axle}
    tyres: {vertical_stiffness_n_per_m, pressure_pa: per corner; loaded_radius_m, tir_file: per axle}
    aero: {cza_front_m2 + cza_rear_m2 | cza_m2 + balance_front, cda_m2, air_density_kg_per_m3,
           ride_height_map (optional)}
    drivetrain: {driven_axle: front|rear|all, drive_front_fraction (for all), brake_balance_front,
                 max_power_w}
    sensors: {gps_latency_s, potentiometers (optional): {joint_names: {corner: name},
              scale_m_per_unit: per corner, sign: per corner}, potentiometer_static_m (optional, per corner)}
    steering (optional): {signal: wheel|handwheel, ratio (handwheel), joint_name (optional)}

"Per corner" values are given either as a mapping of the four corner names or as a mapping
``{front: v, rear: v}`` applied to both sides of an axle. "Per axle" values are ``{front, rear}``.

Every problem raises :class:`~suspension_analysis.chassis.errors.VehicleFileError` naming the
file, the dotted key and what is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from suspension_analysis import CORNERS
from suspension_analysis.chassis.errors import VehicleFileError
from suspension_analysis.config_paths import config_dir

F64 = npt.NDArray[np.float64]

DEFAULT_VEHICLE_FILE = "vehicle_lmp1.yaml"
"""File name of the bundled vehicle in :func:`suspension_analysis.config_paths.config_dir`."""

SCHEMA_VERSION = 1
AXLES: tuple[str, str] = ("front", "rear")
DRIVEN_AXLES: tuple[str, ...] = ("front", "rear", "all")
STANDARD_GRAVITY = 9.80665
"""m/s^2, used for static loads unless a caller passes its own ``g``."""

# Relative tolerance for the mass bookkeeping (axle sum vs total, sprung + unsprung vs axle). The
# study's own table is consistent to 0.01 kg; 0.5 % still catches a typo without rejecting rounding.
_MASS_RTOL = 5e-3


# --------------------------------------------------------------------------------------------------
# dataclasses


@dataclass(frozen=True)
class Mass:
    """Masses and inertia.

    Attributes:
        total_kg: whole car incl. driver and fuel as run, kg.
        axle_kg: (2,) front, rear axle mass (sprung + unsprung), kg.
        sprung_kg: (2,) front, rear sprung mass, kg.
        unsprung_kg: (2,) front, rear unsprung mass (both corners of the axle), kg.
        inertia_kgm2: (3, 3) whole-car inertia tensor at the CoG, body axes, kg*m^2.
    """

    total_kg: float
    axle_kg: F64
    sprung_kg: F64
    unsprung_kg: F64
    inertia_kgm2: F64

    @property
    def sprung_total_kg(self) -> float:
        """Total sprung mass, kg."""
        return float(self.sprung_kg.sum())

    @property
    def front_fraction(self) -> float:
        """Front axle mass / total mass (the table's weight distribution)."""
        return float(self.axle_kg[0] / self.axle_kg.sum())

    def sprung_corner_kg(self) -> F64:
        """(4,) sprung mass per corner (half the axle's), kg."""
        return np.repeat(self.sprung_kg / 2.0, 2)

    def unsprung_corner_kg(self) -> F64:
        """(4,) unsprung mass per corner (half the axle's), kg."""
        return np.repeat(self.unsprung_kg / 2.0, 2)


@dataclass(frozen=True)
class Geometry:
    """Body-frame geometry (x forward, y left, z up, origin at the CoG), metres.

    Attributes:
        corners_m: (4, 3) CoG to the tyre contact-patch centre at static ride height.
        ride_height_points_m: (4, 3) CoG to the four ride-height measuring points on the floor.
        imu_lever_arm_m: (3,) CoG to the IMU.
        gps_lever_arm_m: (3,) CoG to the GPS antenna phase centre.
        imu_rotation: (3, 3) the IMU's axes in the body frame (``base_link``): a vector measured in
            IMU axes is ``imu_rotation @ v`` in body axes (:func:`imu_to_body`); identity when the
            IMU is mounted square.
        bottoming_ride_height_m: absolute ride height (floor above the road) at or below which a
            ride-height point is bottoming, m (default 0: the floor touches the road).
    """

    corners_m: F64
    ride_height_points_m: F64
    imu_lever_arm_m: F64
    gps_lever_arm_m: F64
    imu_rotation: F64 = field(default_factory=lambda: np.eye(3))
    bottoming_ride_height_m: float = 0.0

    @property
    def static_ride_height_m(self) -> F64:
        """(4,) static ride heights: the ride-height points' distance above the road, m.

        The road is the least-squares plane ``z = c0 + c1 x + c2 y`` through the four contact patches
        (body frame, static); the height is the perpendicular distance of each point above it.
        """
        c = self.corners_m
        design = np.column_stack([np.ones(4), c[:, 0], c[:, 1]])
        coef = np.linalg.lstsq(design, c[:, 2], rcond=None)[0]
        p = self.ride_height_points_m
        plane_z = coef[0] + coef[1] * p[:, 0] + coef[2] * p[:, 1]
        return np.asarray((p[:, 2] - plane_z) / math.sqrt(1.0 + coef[1] ** 2 + coef[2] ** 2), np.float64)

    @property
    def wheelbase_m(self) -> float:
        """Mean front x minus mean rear x, m."""
        return float(self.corners_m[:2, 0].mean() - self.corners_m[2:, 0].mean())

    @property
    def a_m(self) -> float:
        """CoG to front axle (mean of the front corners' x), m."""
        return float(self.corners_m[:2, 0].mean())

    @property
    def b_m(self) -> float:
        """CoG to rear axle (minus the mean of the rear corners' x), m, positive."""
        return float(-self.corners_m[2:, 0].mean())

    @property
    def track_m(self) -> F64:
        """(2,) front, rear track (left y minus right y), m."""
        c = self.corners_m
        return np.array([c[0, 1] - c[1, 1], c[2, 1] - c[3, 1]])

    @property
    def cog_height_m(self) -> float:
        """CoG height above the contact-patch plane at static, m (mean of -z of the four corners)."""
        return float(-self.corners_m[:, 2].mean())

    @property
    def static_pitch_rad(self) -> float:
        """Static pitch of the body axes relative to the road (rake), rad, ISO sign (nose down > 0).

        The contact patches lie on the road plane; their body-frame z differs front to rear when
        the body x axis is not parallel to the road: front z higher than rear means nose down.
        """
        dz = self.corners_m[:2, 2].mean() - self.corners_m[2:, 2].mean()
        return float(math.atan2(dz, self.wheelbase_m))


@dataclass(frozen=True)
class Suspension:
    """Springs, dampers, anti-roll bars and alignment.

    Attributes:
        wheel_rate_n_per_m: (4,) spring rate referred to the wheel (vertical wheel force per wheel
            travel), N/m, excluding anti-roll bars and tyres.
        motion_ratio: (4,) wheel travel / damper travel (dimensionless): damper travel = wheel
            travel / motion_ratio.
        damping_n_s_per_m: (4,) linear damping referred to the wheel, N*s/m (a damper with
            coefficient c_d at the damper gives c_d / motion_ratio^2 at the wheel).
        roll_stiffness_n_m_per_rad: (2,) front, rear suspension roll stiffness (springs + anti-roll
            bar, tyres excluded), N*m/rad.
        static_camber_rad: (4,) static camber, rad, negative = top of the wheel leaning inboard.
        static_toe_rad: (4,) static toe, rad, positive = toe-in.
    """

    wheel_rate_n_per_m: F64
    motion_ratio: F64
    damping_n_s_per_m: F64
    roll_stiffness_n_m_per_rad: F64
    static_camber_rad: F64
    static_toe_rad: F64


DAMPER_KNEE_MPS = 0.025
"""Default low/high-speed knee of the dampers, m/s of damper velocity: where a race damper typically
changes from its bleed (low-speed: body motion, roll, pitch, heave) to its shim-stack regime (high-speed:
kerbs, bumps)."""


@dataclass(frozen=True)
class Dampers:
    """Damper curve figures the analysis splits the damper velocities with.

    Attributes:
        knee_bump_mps: (4,) low/high-speed knee in bump, m/s of damper (potentiometer) velocity, > 0.
        knee_rebound_mps: (4,) the knee in rebound, m/s (a speed: positive).
    """

    knee_bump_mps: F64 = field(default_factory=lambda: np.full(4, DAMPER_KNEE_MPS))
    knee_rebound_mps: F64 = field(default_factory=lambda: np.full(4, DAMPER_KNEE_MPS))


@dataclass(frozen=True)
class Tyres:
    """Tyres.

    Attributes:
        vertical_stiffness_n_per_m: (4,) radial stiffness, N/m.
        pressure_pa: (4,) running inflation pressure, Pa (gauge).
        loaded_radius_m: (2,) front, rear loaded radius (wheel-centre height), m.
        tir_files: (front, rear) absolute paths of the MF 6.1 ``.tir`` files (resolved relative to
            the vehicle file's folder; existence is checked only when ``load_vehicle(...,
            require_tir=True)``).
    """

    vertical_stiffness_n_per_m: F64
    pressure_pa: F64
    loaded_radius_m: F64
    tir_files: tuple[Path, Path]

    def tir_file(self, corner: int) -> Path:
        """The ``.tir`` path of corner index 0..3 (fixed corner order)."""
        return self.tir_files[0 if corner < 2 else 1]


@dataclass(frozen=True)
class AeroMap:
    """Optional ride-height aero map: CzA front/rear over a grid of front/rear ride-height changes.

    Attributes:
        front_ride_height_m: (Nf,) increasing; change from static of the mean front ride height, m.
        rear_ride_height_m: (Nr,) increasing; change from static of the mean rear ride height, m.
        cza_front_m2, cza_rear_m2: (Nf, Nr) CzA of each axle at those ride heights, m^2.
    """

    front_ride_height_m: F64
    rear_ride_height_m: F64
    cza_front_m2: F64
    cza_rear_m2: F64

    @cached_property
    def _splines(self) -> tuple[Any, Any]:
        """Front and rear CzA as degree-1 tensor splines on the grid (piecewise bilinear, through the
        grid values), built on first use: scipy.interpolate costs the live nodes' start-up."""
        from scipy.interpolate import RectBivariateSpline

        grid = (self.front_ride_height_m, self.rear_ride_height_m)
        return tuple(RectBivariateSpline(*grid, z, kx=1, ky=1) for z in (self.cza_front_m2, self.cza_rear_m2))

    def cza_axles(self, rh_front_m: npt.ArrayLike, rh_rear_m: npt.ArrayLike) -> tuple[F64, F64]:
        """(front, rear) CzA, m^2, each shaped like the ride-height changes (scalars or (N,)), m.

        Bilinear between the grid points, clamped to the grid outside it (FITPACK's evaluation clamps
        to the knot span). One call per axle costs ~1.5 us for a scalar, so the live per-sample path and
        the vectorised offline path evaluate the map with this same function.
        """
        front, rear = self._splines
        return np.asarray(front.ev(rh_front_m, rh_rear_m)), np.asarray(rear.ev(rh_front_m, rh_rear_m))

    def cza(self, rh_front_m: npt.ArrayLike, rh_rear_m: npt.ArrayLike) -> F64:
        """(N, 2) front, rear CzA at ride-height changes (N,), m^2 (:meth:`cza_axles` stacked)."""
        f, r = self.cza_axles(np.ravel(rh_front_m), np.ravel(rh_rear_m))
        return np.column_stack([f, r])


@dataclass(frozen=True)
class Aero:
    """Aerodynamics (downforce positive, i.e. pressing the car on the road).

    Attributes:
        cza_m2: (2,) front, rear downforce coefficient x area at static ride height, m^2.
        cda_m2: drag coefficient x area, m^2.
        air_density_kg_per_m3: kg/m^3.
        ride_height_map: optional :class:`AeroMap` replacing ``cza_m2`` when ride heights are known.
        drag_height_m: height of the drag's line of action above the ground, m; None = the CoG
            height (:meth:`Vehicle.drag_height_m` resolves it).
    """

    cza_m2: F64
    cda_m2: float
    air_density_kg_per_m3: float
    ride_height_map: AeroMap | None = None
    drag_height_m: float | None = None

    @property
    def balance_front(self) -> float:
        """Front share of the downforce at static ride height."""
        return float(self.cza_m2[0] / self.cza_m2.sum())

    def downforce_n(self, speed_mps: npt.ArrayLike, rh_front_m: npt.ArrayLike | None = None,
                    rh_rear_m: npt.ArrayLike | None = None) -> F64:
        """(N, 2) front, rear axle downforce, N: 0.5 * rho * CzA * v^2 (v = airspeed, no wind).

        With both ride-height changes (N,) given and a map present, CzA comes from the map.
        """
        v = np.atleast_1d(np.asarray(speed_mps, float))
        q = 0.5 * self.air_density_kg_per_m3 * v**2
        if self.ride_height_map is not None and rh_front_m is not None and rh_rear_m is not None:
            cza = self.ride_height_map.cza(rh_front_m, rh_rear_m)
        else:
            cza = np.broadcast_to(self.cza_m2, (v.size, 2))
        return q.reshape(-1, 1) * cza

    def drag_n(self, speed_mps: npt.ArrayLike) -> F64:
        """(N,) drag force, N: 0.5 * rho * CdA * v^2."""
        v = np.atleast_1d(np.asarray(speed_mps, float))
        return 0.5 * self.air_density_kg_per_m3 * self.cda_m2 * v**2


@dataclass(frozen=True)
class Drivetrain:
    """Drive and brakes.

    Attributes:
        driven_axle: ``"front"``, ``"rear"`` or ``"all"``.
        drive_front_fraction: front share of the drive force (0 for rear, 1 for front drive).
        brake_balance_front: front share of the brake force (0..1).
        max_power_w: peak power at the wheels, W (used by the lap simulator).
    """

    driven_axle: str
    drive_front_fraction: float
    brake_balance_front: float
    max_power_w: float


@dataclass(frozen=True)
class Sensors:
    """Sensor facts the estimators need.

    Attributes:
        gps_latency_s: fix stamp minus true measurement time, s (0 when the logger uses the
            receiver's epoch time).
        potentiometers: how the logged potentiometers map to the corners (:class:`PotentiometerMap`).
        potentiometer_static_m: optional (4,) damper travel readings at static ride height (measured on
            the set-up pad; after :attr:`potentiometers`' sign and scale), m, corner order fl, fr, rl, rr;
            None = not measured.
    """

    gps_latency_s: float
    potentiometers: PotentiometerMap = field(default_factory=lambda: PotentiometerMap())
    potentiometer_static_m: F64 | None = None


STEER_SIGNALS: tuple[str, str] = ("wheel", "handwheel")


@dataclass(frozen=True)
class Steering:
    """What the optional steering-angle input (role ``steer``) measures.

    Attributes:
        signal: ``wheel``: the logged angle is the front road-wheel angle, rad; ``handwheel``: it is
            the steering-wheel angle, rad, and :attr:`ratio` turns it into the road-wheel angle.
        ratio: steering-wheel angle / road-wheel angle (1.0: the signal is at the wheels).
        joint_name: the ``sensor_msgs/JointState`` joint holding the angle (None: ``position[0]``).
    Positive steers left (ISO 8855), as the yaw rate.
    """

    signal: str = "wheel"
    ratio: float = 1.0
    joint_name: str | None = None

    def road_wheel_rad(self, angle_rad: Any) -> Any:
        """The logged angle (float or array, rad) as the road-wheel angle, rad: ``angle / ratio`` (the
        one conversion of the offline pipeline and the live node)."""
        return angle_rad / self.ratio


@dataclass(frozen=True)
class PotentiometerMap:
    """How the logger's ``sensor_msgs/JointState`` potentiometers map onto the four corners.

    Attributes:
        joint_names: (4,) the JointState name of each corner, in the fixed corner order (default the
            corner names ``front_left`` ...).
        scale_m_per_unit: (4,) metres of damper travel per logged unit (1 for metres, 0.001 for a
            logger that gives mm).
        sign: (4,) +1 or -1: -1 where the logged value grows in rebound (the model's travel is
            positive in compression, as the contract's ``/suspension/travel``).
    """

    joint_names: tuple[str, str, str, str] = ("front_left", "front_right", "rear_left", "rear_right")
    scale_m_per_unit: F64 = field(default_factory=lambda: np.ones(4))
    sign: F64 = field(default_factory=lambda: np.ones(4))

    @property
    def identity(self) -> bool:
        """True when the logger gives the contract's names, metres and sign (nothing to convert)."""
        return (tuple(self.joint_names) == tuple(CORNERS) and bool(np.all(self.scale_m_per_unit == 1.0))
                and bool(np.all(self.sign == 1.0)))

    def to_travel_m(self, raw: npt.ArrayLike) -> F64:
        """(..., 4) logged values in the corner order of :attr:`joint_names` to damper travel, m:
        ``sign * scale * raw`` (the one conversion of the offline reader and the live estimator)."""
        return np.asarray(raw, np.float64) * (self.sign * self.scale_m_per_unit)


def imu_to_body(rotation: npt.ArrayLike, angular_velocity: npt.ArrayLike,
                linear_acceleration: npt.ArrayLike) -> tuple[F64, F64]:
    """Gyro rates and specific force measured in the IMU's axes, expressed in the body frame.

    ``w_b = R w_imu``, ``f_b = R f_imu`` with ``R`` = :attr:`Geometry.imu_rotation` (3, 3); the inputs
    are (3,) or (N, 3) (rad/s, m/s^2). A rotation is all a mounting changes in these two: the lever
    arm terms (the IMU off the CoG) are the chassis model's, from the body-frame rates. The offline
    reader path and both live nodes call this one function.
    """
    r = np.asarray(rotation, np.float64)
    w = np.asarray(angular_velocity, np.float64)
    f = np.asarray(linear_acceleration, np.float64)
    return w @ r.T, f @ r.T


@dataclass(frozen=True)
class Vehicle:
    """One car, as read from a vehicle file. All arrays in the fixed corner order or (front, rear)."""

    name: str
    mass: Mass
    geometry: Geometry
    suspension: Suspension
    tyres: Tyres
    aero: Aero
    drivetrain: Drivetrain
    sensors: Sensors
    source: Path | None = None
    dampers: Dampers = field(default_factory=Dampers)
    steering: Steering = field(default_factory=Steering)

    # ---------------------------------------------------------------- derived figures

    def drag_height_m(self) -> float:
        """Height of the drag's line of action above the ground, m: ``aero.drag_height_m`` or the CoG height."""
        h = self.aero.drag_height_m
        return self.geometry.cog_height_m if h is None else float(h)

    def static_corner_loads_n(self, g: float = STANDARD_GRAVITY) -> F64:
        """(4,) static vertical tyre loads on level ground, N.

        Axle loads from the moment balance about the CoG (F_f * a = F_r * b, F_f + F_r = m g), i.e.
        from the corner geometry, not from the table's axle masses: a load set that does not
        balance the CoG would not be static. Left/right split by the lateral moment balance
        (y_l * F_l + y_r * F_r = 0) so an off-centre CoG is handled.
        """
        c = self.geometry.corners_m
        a, b = self.geometry.a_m, self.geometry.b_m
        w = self.mass.total_kg * g
        axle = np.array([w * b / (a + b), w * a / (a + b)])
        out = np.empty(4)
        for i, (left, right) in enumerate(((0, 1), (2, 3))):
            yl, yr = c[left, 1], c[right, 1]
            out[left] = axle[i] * (-yr) / (yl - yr)
            out[right] = axle[i] * yl / (yl - yr)
        return out

    def ride_rate_n_per_m(self) -> F64:
        """(4,) wheel rate and tyre in series, N/m: 1 / (1/k_wheel + 1/k_tyre)."""
        kw = self.suspension.wheel_rate_n_per_m
        kt = self.tyres.vertical_stiffness_n_per_m
        return kw * kt / (kw + kt)

    def ride_frequency_hz(self) -> F64:
        """(4,) sprung-mass natural frequency per corner, Hz: sqrt(k_ride / m_sprung_corner) / 2 pi."""
        return np.sqrt(self.ride_rate_n_per_m() / self.mass.sprung_corner_kg()) / (2.0 * np.pi)

    def tyre_roll_stiffness_n_m_per_rad(self) -> F64:
        """(2,) front, rear roll stiffness of the tyres alone, N*m/rad: k_tyre * t^2 / 2."""
        kt = self.tyres.vertical_stiffness_n_per_m
        t = self.geometry.track_m
        return np.array([kt[:2].mean(), kt[2:].mean()]) * t**2 / 2.0

    def effective_roll_stiffness_n_m_per_rad(self) -> F64:
        """(2,) front, rear roll stiffness of suspension and tyres in series, N*m/rad."""
        ks = self.suspension.roll_stiffness_n_m_per_rad
        kt = self.tyre_roll_stiffness_n_m_per_rad()
        return ks * kt / (ks + kt)

    def roll_stiffness_share_front(self, include_tyres: bool = True) -> float:
        """Front share of the elastic lateral load transfer.

        With ``include_tyres`` each axle's suspension roll stiffness is put in series with its
        tyres' (what a rigid body on springs and tyres does in steady state, and what the
        simulator's truth obeys); without, the suspension figures alone are used.
        """
        k = self.effective_roll_stiffness_n_m_per_rad() if include_tyres \
            else self.suspension.roll_stiffness_n_m_per_rad
        return float(k[0] / k.sum())

    def anti_roll_bar_rate_n_per_m(self) -> F64:
        """(2,) front, rear anti-roll-bar rate referred to the wheels, N/m of left-minus-right travel.

        Roll stiffness = k_wheel * t^2 / 2 (springs) + k_bar * t^2 (bar), so
        k_bar = (K_roll - k_wheel * t^2 / 2) / t^2.
        """
        kw = self.suspension.wheel_rate_n_per_m
        kw_axle = np.array([kw[:2].mean(), kw[2:].mean()])
        t = self.geometry.track_m
        return (self.suspension.roll_stiffness_n_m_per_rad - kw_axle * t**2 / 2.0) / t**2


# --------------------------------------------------------------------------------------------------
# validation helpers


class _Reader:
    """Typed access to the parsed YAML with errors that name the file and the dotted key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> VehicleFileError:
        return VehicleFileError(f"{self.source}: {key}: {problem}")

    def section(self, data: Mapping[str, Any], key: str, prefix: str = "") -> Mapping[str, Any]:
        full = prefix + key
        if key not in data:
            raise self.fail(full, "missing section")
        value = data[key]
        if not isinstance(value, Mapping):
            raise self.fail(full, f"must be a mapping, got {type(value).__name__}")
        return value

    def number(self, data: Mapping[str, Any], key: str, prefix: str, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, default: float | None = None) -> float:
        full = prefix + key
        if key not in data:
            if default is not None:
                return default
            raise self.fail(full, "missing key")
        return self.check_number(data[key], full, lo=lo, hi=hi, lo_open=lo_open)

    def check_number(self, value: Any, full: str, *, lo: float | None = None, hi: float | None = None,
                     lo_open: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(full, f"must be a number, got {type(value).__name__} {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(full, f"must be finite, got {x}")
        if lo is not None and (x <= lo if lo_open else x < lo):
            raise self.fail(full, f"must be {'>' if lo_open else '>='} {lo}, got {x}")
        if hi is not None and x > hi:
            raise self.fail(full, f"must be <= {hi}, got {x}")
        return x

    def vector(self, value: Any, full: str, n: int) -> F64:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(full, f"must be a list of {n} numbers, got {value!r}")
        return np.array([self.check_number(v, f"{full}[{i}]") for i, v in enumerate(value)])

    def vec_key(self, data: Mapping[str, Any], key: str, prefix: str, n: int = 3,
                default: F64 | None = None) -> F64:
        if key not in data:
            if default is not None:
                return default
            raise self.fail(prefix + key, "missing key")
        return self.vector(data[key], prefix + key, n)

    def per_corner_vectors(self, data: Mapping[str, Any], key: str, prefix: str) -> F64:
        m = self.section(data, key, prefix)
        full = prefix + key
        self._no_extra(m, CORNERS, full)
        out = np.empty((4, 3))
        for i, c in enumerate(CORNERS):
            if c not in m:
                raise self.fail(f"{full}.{c}", "missing key")
            out[i] = self.vector(m[c], f"{full}.{c}", 3)
        return out

    def per_corner(self, data: Mapping[str, Any], key: str, prefix: str, *, lo: float | None = None,
                   hi: float | None = None, lo_open: bool = False) -> F64:
        """A scalar per corner: mapping of the four corner names, or ``{front, rear}``."""
        m = self.section(data, key, prefix)
        full = prefix + key
        if any(k in AXLES for k in m):
            self._no_extra(m, AXLES, full)
            self._require(m, AXLES, full)
            f = self.check_number(m["front"], f"{full}.front", lo=lo, hi=hi, lo_open=lo_open)
            r = self.check_number(m["rear"], f"{full}.rear", lo=lo, hi=hi, lo_open=lo_open)
            return np.array([f, f, r, r])
        self._no_extra(m, CORNERS, full, also="(or front, rear)")
        self._require(m, CORNERS, full)
        return np.array([self.check_number(m[c], f"{full}.{c}", lo=lo, hi=hi, lo_open=lo_open)
                         for c in CORNERS])

    def per_axle(self, data: Mapping[str, Any], key: str, prefix: str, *, lo: float | None = None,
                 hi: float | None = None, lo_open: bool = False) -> F64:
        m = self.section(data, key, prefix)
        full = prefix + key
        self._no_extra(m, AXLES, full)
        self._require(m, AXLES, full)
        return np.array([self.check_number(m[a], f"{full}.{a}", lo=lo, hi=hi, lo_open=lo_open)
                         for a in AXLES])

    def string(self, data: Mapping[str, Any], key: str, prefix: str, choices: tuple[str, ...] | None = None,
               default: str | None = None) -> str:
        full = prefix + key
        if key not in data:
            if default is not None:
                return default
            raise self.fail(full, "missing key")
        v = data[key]
        if not isinstance(v, str) or not v:
            raise self.fail(full, f"must be a non-empty string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.fail(full, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def _require(self, m: Mapping[str, Any], keys: tuple[str, ...], full: str) -> None:
        for k in keys:
            if k not in m:
                raise self.fail(f"{full}.{k}", "missing key")

    def _no_extra(self, m: Mapping[str, Any], keys: tuple[str, ...], full: str, also: str = "") -> None:
        extra = [str(k) for k in m if k not in keys]
        if extra:
            raise self.fail(full, f"unknown key(s) {', '.join(extra)}; expected {', '.join(keys)} {also}".rstrip())

    def known(self, m: Mapping[str, Any], keys: tuple[str, ...], full: str) -> None:
        """Reject misspelt keys in a section (a typo must not silently fall back to a default)."""
        self._no_extra(m, keys, full)


# --------------------------------------------------------------------------------------------------
# parsing per section


def _parse_mass(r: _Reader, root: Mapping[str, Any]) -> Mass:
    p = "mass."
    m = r.section(root, "mass")
    r.known(m, ("total_kg", "front_axle_kg", "rear_axle_kg", "sprung_front_kg", "sprung_rear_kg",
                "unsprung_front_kg", "unsprung_rear_kg", "inertia_kgm2"), "mass")
    total = r.number(m, "total_kg", p, lo=0.0, lo_open=True)
    axle = np.array([r.number(m, k, p, lo=0.0, lo_open=True) for k in ("front_axle_kg", "rear_axle_kg")])
    sprung = np.array([r.number(m, k, p, lo=0.0, lo_open=True) for k in ("sprung_front_kg", "sprung_rear_kg")])
    unsprung = np.array([r.number(m, k, p, lo=0.0, lo_open=True)
                         for k in ("unsprung_front_kg", "unsprung_rear_kg")])
    if abs(axle.sum() - total) > _MASS_RTOL * total:
        raise r.fail("mass.front_axle_kg", f"front + rear axle mass {axle.sum():.2f} kg differs from "
                     f"total_kg {total:.2f} kg by more than {_MASS_RTOL:.1%}")
    for i, ax in enumerate(AXLES):
        if abs(sprung[i] + unsprung[i] - axle[i]) > _MASS_RTOL * axle[i]:
            raise r.fail(f"mass.sprung_{ax}_kg", f"sprung + unsprung {sprung[i] + unsprung[i]:.2f} kg "
                         f"differs from {ax}_axle_kg {axle[i]:.2f} kg by more than {_MASS_RTOL:.1%}")
    if "inertia_kgm2" not in m:
        raise r.fail("mass.inertia_kgm2", "missing key")
    raw = m["inertia_kgm2"]
    if not isinstance(raw, (list, tuple)) or len(raw) != 3:
        raise r.fail("mass.inertia_kgm2", f"must be a 3x3 list of lists, got {raw!r}")
    inertia = np.vstack([r.vector(row, f"mass.inertia_kgm2[{i}]", 3) for i, row in enumerate(raw)])
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-9 * np.abs(inertia).max()):
        raise r.fail("mass.inertia_kgm2", "must be symmetric")
    eig = np.linalg.eigvalsh(inertia)
    if eig.min() <= 0.0:
        raise r.fail("mass.inertia_kgm2", f"must be positive definite (eigenvalues {eig})")
    # Triangle inequality of principal moments: any real body has I1 <= I2 + I3.
    if eig.max() > eig.sum() - eig.max() + 1e-9 * eig.max():
        raise r.fail("mass.inertia_kgm2", f"principal moments {eig} violate I1 <= I2 + I3")
    return Mass(total, axle, sprung, unsprung, inertia)


def _parse_geometry(r: _Reader, root: Mapping[str, Any]) -> Geometry:
    p = "geometry."
    g = r.section(root, "geometry")
    r.known(g, ("corners_m", "ride_height_points_m", "imu_lever_arm_m", "gps_lever_arm_m",
                "imu_mounting_rpy_rad", "imu_mounting_quaternion_xyzw", "bottoming_ride_height_m"), "geometry")
    corners = r.per_corner_vectors(g, "corners_m", p)
    rh = r.per_corner_vectors(g, "ride_height_points_m", p)
    for name, arr in (("corners_m", corners), ("ride_height_points_m", rh)):
        fl, fr, rl, rr = arr
        if not (fl[0] > 0 and fr[0] > 0 and rl[0] < 0 and rr[0] < 0):
            raise r.fail(p + name, "front points need x > 0 and rear points x < 0 (CoG between axles)")
        if not (fl[1] > fr[1] and rl[1] > rr[1]):
            raise r.fail(p + name, "left points need larger y than right points (y points left)")
        if np.any(arr[:, 2] >= 0):
            raise r.fail(p + name, "points must lie below the CoG (z < 0)")
    imu = r.vec_key(g, "imu_lever_arm_m", p, default=np.zeros(3))
    gps = r.vec_key(g, "gps_lever_arm_m", p)
    bottoming = r.number(g, "bottoming_ride_height_m", p, lo=-0.1, hi=0.2, default=0.0)
    return Geometry(corners, rh, imu, gps, _imu_rotation(r, g, p), bottoming)


def _imu_rotation(r: _Reader, g: Mapping[str, Any], p: str) -> F64:
    """``imu_mounting_rpy_rad`` (roll about x, pitch about y, yaw about z of the IMU axes in the body
    frame, applied in that order about the body axes: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, the ROS / tf2
    RPY convention) or ``imu_mounting_quaternion_xyzw`` (the same rotation, normalised); identity
    without either. Plain numpy (no scipy at node start-up)."""
    rpy, quat = "imu_mounting_rpy_rad", "imu_mounting_quaternion_xyzw"
    if rpy in g and quat in g:
        raise r.fail(p + quat, f"give either {rpy} or {quat}, not both")
    if rpy in g:
        roll, pitch, yaw = r.vector(g[rpy], p + rpy, 3)
        if max(abs(roll), abs(pitch), abs(yaw)) > 2 * math.pi:
            raise r.fail(p + rpy, f"angles are radians, got {g[rpy]!r} (more than 2 pi)")
        cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                                  math.cos(yaw), math.sin(yaw))
        rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        return rz @ ry @ rx
    if quat in g:
        q = r.vector(g[quat], p + quat, 4)
        norm = float(np.linalg.norm(q))
        if not 0.5 < norm < 1.5:
            raise r.fail(p + quat, f"must be a unit quaternion [x, y, z, w], got {g[quat]!r}")
        x, y, z, w = q / norm
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])
    return np.eye(3)


def _parse_suspension(r: _Reader, root: Mapping[str, Any]) -> Suspension:
    p = "suspension."
    s = r.section(root, "suspension")
    r.known(s, ("wheel_rate_n_per_m", "motion_ratio", "damping_n_s_per_m", "roll_stiffness_n_m_per_rad",
                "static_camber_rad", "static_toe_rad"), "suspension")
    rad10 = math.radians(10.0)
    return Suspension(
        wheel_rate_n_per_m=r.per_corner(s, "wheel_rate_n_per_m", p, lo=0.0, lo_open=True),
        motion_ratio=r.per_corner(s, "motion_ratio", p, lo=0.0, lo_open=True, hi=10.0),
        damping_n_s_per_m=r.per_corner(s, "damping_n_s_per_m", p, lo=0.0),
        roll_stiffness_n_m_per_rad=r.per_axle(s, "roll_stiffness_n_m_per_rad", p, lo=0.0, lo_open=True),
        static_camber_rad=r.per_corner(s, "static_camber_rad", p, lo=-rad10, hi=rad10),
        static_toe_rad=r.per_corner(s, "static_toe_rad", p, lo=-rad10, hi=rad10),
    )


def _parse_tyres(r: _Reader, root: Mapping[str, Any], folder: Path, require_tir: bool) -> Tyres:
    p = "tyres."
    t = r.section(root, "tyres")
    r.known(t, ("vertical_stiffness_n_per_m", "pressure_pa", "loaded_radius_m", "tir_file"), "tyres")
    files = r.section(t, "tir_file", p)
    r.known(files, AXLES, "tyres.tir_file")
    paths: list[Path] = []
    for ax in AXLES:
        name = r.string(files, ax, "tyres.tir_file.")
        path = Path(name).expanduser()
        path = path if path.is_absolute() else (folder / path)
        path = path.resolve()
        if require_tir and not path.is_file():
            raise r.fail(f"tyres.tir_file.{ax}", f"file not found: {path}")
        paths.append(path)
    return Tyres(
        vertical_stiffness_n_per_m=r.per_corner(t, "vertical_stiffness_n_per_m", p, lo=0.0, lo_open=True),
        pressure_pa=r.per_corner(t, "pressure_pa", p, lo=0.0, lo_open=True, hi=1e6),
        loaded_radius_m=r.per_axle(t, "loaded_radius_m", p, lo=0.0, lo_open=True, hi=2.0),
        tir_files=(paths[0], paths[1]),
    )


def _parse_aero_map(r: _Reader, m: Mapping[str, Any]) -> AeroMap:
    p = "aero.ride_height_map."
    r.known(m, ("front_ride_height_m", "rear_ride_height_m", "cza_front_m2", "cza_rear_m2"),
            "aero.ride_height_map")
    axes = []
    for k in ("front_ride_height_m", "rear_ride_height_m"):
        if k not in m or not isinstance(m[k], (list, tuple)) or len(m[k]) < 2:
            raise r.fail(p + k, "must be a list of at least 2 numbers")
        ax = r.vector(m[k], p + k, len(m[k]))
        if np.any(np.diff(ax) <= 0):
            raise r.fail(p + k, "must be strictly increasing")
        axes.append(ax)
    tables = []
    for k in ("cza_front_m2", "cza_rear_m2"):
        raw = m.get(k)
        if not isinstance(raw, (list, tuple)) or len(raw) != len(axes[0]):
            raise r.fail(p + k, f"must be a list of {len(axes[0])} rows (one per front ride height)")
        tab = np.vstack([r.vector(row, f"{p}{k}[{i}]", len(axes[1])) for i, row in enumerate(raw)])
        if np.any(tab < 0):
            raise r.fail(p + k, "CzA must be >= 0 (downforce positive)")
        tables.append(tab)
    return AeroMap(axes[0], axes[1], tables[0], tables[1])


def _parse_aero(r: _Reader, root: Mapping[str, Any]) -> Aero:
    p = "aero."
    a = r.section(root, "aero")
    r.known(a, ("cza_front_m2", "cza_rear_m2", "cza_m2", "balance_front", "cda_m2",
                "air_density_kg_per_m3", "ride_height_map", "drag_height_m"), "aero")
    split = "cza_front_m2" in a or "cza_rear_m2" in a
    total = "cza_m2" in a or "balance_front" in a
    if split and total:
        raise r.fail("aero", "give either cza_front_m2 + cza_rear_m2 or cza_m2 + balance_front, not both")
    if total:
        cz = r.number(a, "cza_m2", p, lo=0.0)
        bal = r.number(a, "balance_front", p, lo=0.0, hi=1.0)
        cza = np.array([cz * bal, cz * (1.0 - bal)])
    else:
        if not split:
            raise r.fail("aero.cza_front_m2", "missing key (or give cza_m2 + balance_front)")
        cza = np.array([r.number(a, "cza_front_m2", p, lo=0.0), r.number(a, "cza_rear_m2", p, lo=0.0)])
    rh_map = None
    if a.get("ride_height_map") is not None:
        rh_map = _parse_aero_map(r, r.section(a, "ride_height_map", p))
    return Aero(
        cza_m2=cza,
        cda_m2=r.number(a, "cda_m2", p, lo=0.0),
        air_density_kg_per_m3=r.number(a, "air_density_kg_per_m3", p, lo=0.0, lo_open=True, hi=5.0),
        ride_height_map=rh_map,
        drag_height_m=None if a.get("drag_height_m") is None else r.number(a, "drag_height_m", p, lo=0.0, hi=5.0),
    )


def _parse_drivetrain(r: _Reader, root: Mapping[str, Any]) -> Drivetrain:
    p = "drivetrain."
    d = r.section(root, "drivetrain")
    r.known(d, ("driven_axle", "drive_front_fraction", "brake_balance_front", "max_power_w"), "drivetrain")
    axle = r.string(d, "driven_axle", p, DRIVEN_AXLES)
    if axle == "all":
        front = r.number(d, "drive_front_fraction", p, lo=0.0, hi=1.0)
    else:
        if "drive_front_fraction" in d:
            raise r.fail("drivetrain.drive_front_fraction", "only allowed with driven_axle: all")
        front = 1.0 if axle == "front" else 0.0
    return Drivetrain(
        driven_axle=axle,
        drive_front_fraction=front,
        brake_balance_front=r.number(d, "brake_balance_front", p, lo=0.0, hi=1.0),
        max_power_w=r.number(d, "max_power_w", p, lo=0.0, lo_open=True),
    )


def _parse_sensors(r: _Reader, root: Mapping[str, Any]) -> Sensors:
    s = r.section(root, "sensors")
    r.known(s, ("gps_latency_s", "potentiometers", "potentiometer_static_m"), "sensors")
    latency = r.number(s, "gps_latency_s", "sensors.", lo=0.0, hi=2.0)
    static = None
    if s.get("potentiometer_static_m") is not None:
        static = r.per_corner(s, "potentiometer_static_m", "sensors.", lo=-1.0, hi=1.0)
    if "potentiometers" not in s:
        return Sensors(gps_latency_s=latency, potentiometer_static_m=static)
    p = "sensors.potentiometers."
    m = r.section(s, "potentiometers", "sensors.")
    r.known(m, ("joint_names", "scale_m_per_unit", "sign"), "sensors.potentiometers")
    names = list(CORNERS)
    if "joint_names" in m:
        given = r.section(m, "joint_names", p)
        r._no_extra(given, CORNERS, p + "joint_names")
        for i, c in enumerate(CORNERS):
            if c in given:
                if not isinstance(given[c], str) or not given[c]:
                    raise r.fail(f"{p}joint_names.{c}", f"must be a JointState name, got {given[c]!r}")
                names[i] = given[c]
        if len(set(names)) != 4:
            raise r.fail(p + "joint_names", f"two corners share a name: {names}")
    scale = r.per_corner(m, "scale_m_per_unit", p, lo=0.0, lo_open=True) if "scale_m_per_unit" in m else np.ones(4)
    sign = r.per_corner(m, "sign", p) if "sign" in m else np.ones(4)
    if not np.all(np.abs(sign) == 1.0):
        raise r.fail(p + "sign", f"must be +1 or -1 per corner, got {sign.tolist()}")
    pots = PotentiometerMap((names[0], names[1], names[2], names[3]), scale, sign)
    return Sensors(gps_latency_s=latency, potentiometers=pots, potentiometer_static_m=static)


def _parse_dampers(r: _Reader, root: Mapping[str, Any]) -> Dampers:
    """The optional ``dampers`` section: each knee one number (every corner), ``{front, rear}`` or the four
    corners; a missing key or section keeps :data:`DAMPER_KNEE_MPS`."""
    if root.get("dampers") is None:
        return Dampers()
    p = "dampers."
    d = r.section(root, "dampers")
    r.known(d, ("knee_bump_mps", "knee_rebound_mps"), "dampers")

    def knee(key: str) -> F64:
        if key not in d:
            return np.full(4, DAMPER_KNEE_MPS)
        if isinstance(d[key], Mapping):
            return r.per_corner(d, key, p, lo=0.0, lo_open=True, hi=5.0)
        return np.full(4, r.check_number(d[key], p + key, lo=0.0, lo_open=True, hi=5.0))

    return Dampers(knee_bump_mps=knee("knee_bump_mps"), knee_rebound_mps=knee("knee_rebound_mps"))


def _parse_steering(r: _Reader, root: Mapping[str, Any]) -> Steering:
    """The optional ``steering`` section: the default (an angle at the wheels) when absent."""
    if root.get("steering") is None:
        return Steering()
    m = r.section(root, "steering")
    r.known(m, ("signal", "ratio", "joint_name"), "steering")
    signal = r.string(m, "signal", "steering.", STEER_SIGNALS, default="wheel")
    # A road car's steering ratio is about 12-20, a racing car's 8-15: 1-100 catches a ratio given
    # upside down (road-wheel / handwheel) or in the wrong unit.
    ratio = r.number(m, "ratio", "steering.", lo=1.0, hi=100.0, default=None if signal == "handwheel" else 1.0)
    if signal == "wheel" and ratio != 1.0:
        raise r.fail("steering.ratio", f"is {ratio:g} but signal is wheel (an angle already at the wheels, "
                                       "ratio 1); set signal: handwheel for a steering-wheel angle")
    joint = r.string(m, "joint_name", "steering.") if m.get("joint_name") is not None else None
    return Steering(signal, ratio, joint)


_TOP_KEYS = ("schema_version", "name", "mass", "geometry", "suspension", "tyres", "aero", "drivetrain",
             "sensors", "dampers", "steering")


def vehicle_from_dict(data: Any, source: str = "<dict>", folder: Path | None = None,
                      require_tir: bool = False) -> Vehicle:
    """Validate a parsed vehicle file (the mapping ``yaml.safe_load`` returned) into a :class:`Vehicle`.

    Args:
        data: the parsed document.
        source: name used in error messages (the file path).
        folder: folder relative ``.tir`` paths are resolved against (default: current directory).
        require_tir: also check that the ``.tir`` files exist.

    Raises:
        VehicleFileError: on the first problem, naming the dotted key.
    """
    r = _Reader(source)
    if not isinstance(data, Mapping):
        raise r.fail("<top>", f"the document must be a mapping, got {type(data).__name__}")
    r.known(data, _TOP_KEYS, "<top>")
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise r.fail("schema_version", f"must be {SCHEMA_VERSION}, got {version!r}")
    name = r.string(data, "name", "")
    mass = _parse_mass(r, data)
    geometry = _parse_geometry(r, data)
    suspension = _parse_suspension(r, data)
    tyres = _parse_tyres(r, data, folder if folder is not None else Path.cwd(), require_tir)
    vehicle = Vehicle(
        name=name, mass=mass, geometry=geometry, suspension=suspension, tyres=tyres,
        aero=_parse_aero(r, data), drivetrain=_parse_drivetrain(r, data), sensors=_parse_sensors(r, data),
        source=Path(source) if folder is not None else None,
        dampers=_parse_dampers(r, data), steering=_parse_steering(r, data),
    )
    bar = vehicle.anti_roll_bar_rate_n_per_m()
    for i, ax in enumerate(AXLES):
        if bar[i] < -1e-9 * suspension.roll_stiffness_n_m_per_rad[i]:
            springs = suspension.roll_stiffness_n_m_per_rad[i] - bar[i] * geometry.track_m[i] ** 2
            raise r.fail(f"suspension.roll_stiffness_n_m_per_rad.{ax}",
                         f"{suspension.roll_stiffness_n_m_per_rad[i]:.0f} N*m/rad is below the springs' own "
                         f"k_wheel*t^2/2 = {springs:.0f} N*m/rad (an anti-roll bar cannot be negative)")
    return vehicle


def default_vehicle_path() -> Path:
    """Path of the bundled LMP1 vehicle file."""
    return config_dir() / DEFAULT_VEHICLE_FILE


def load_vehicle(path: str | Path | None = None, require_tir: bool = False) -> Vehicle:
    """Read and validate a vehicle file.

    Args:
        path: YAML file; ``None`` = the bundled ``vehicle_lmp1.yaml`` (see
            :func:`suspension_analysis.config_paths.config_dir`).
        require_tir: also check that the ``.tir`` files named in ``tyres.tir_file`` exist.

    Raises:
        VehicleFileError: missing or unreadable file, YAML syntax error, or any schema problem.
    """
    p = Path(path).expanduser() if path is not None else default_vehicle_path()
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise VehicleFileError(f"{p}: cannot read vehicle file: {exc.strerror or exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise VehicleFileError(f"{p}: not valid YAML: {str(exc).splitlines()[0]}") from exc
    return vehicle_from_dict(data, source=str(p), folder=p.resolve().parent, require_tir=require_tir)


# --------------------------------------------------------------------------- resolution
# One rule for every entry point (the three nodes, the trackside launcher and launch file, bag_to_report,
# run_pipeline): a setting that the vehicle file provides is an *optional override*. Left unset (None;
# for a ROS parameter: not given, or the empty string "") it is the vehicle file's value, and the
# vehicle file itself is the bundled one. A value that is given is used as given, and checked.


def is_unset(value: object) -> bool:
    """Is an optional override left unset? ``None``, the empty string and an empty sequence are."""
    if value is None:
        return True
    if isinstance(value, str):
        return value == ""
    if isinstance(value, (list, tuple)):
        return len(value) == 0
    return False


@dataclass(frozen=True)
class VehicleSetup:
    """The vehicle an entry point runs with, and what it takes from it after the explicit overrides.

    Attributes:
        vehicle: the parsed vehicle file (``vehicle.source``: the file read).
        gps_lever_arm_m: (3,) CoG to the GPS antenna, body frame, m.
        gps_latency_s: fix stamp minus true measurement time, s.
        tir_front, tir_rear: MF 6.1 ``.tir`` file of each axle.
    """

    vehicle: Vehicle
    gps_lever_arm_m: tuple[float, float, float]
    gps_latency_s: float
    tir_front: Path
    tir_rear: Path

    @property
    def imu_lever_arm_m(self) -> tuple[float, float, float]:
        """(3,) CoG to the IMU, body frame, m (always the vehicle file's: no override)."""
        x, y, z = (float(v) for v in self.vehicle.geometry.imu_lever_arm_m)
        return x, y, z

    @property
    def imu_rotation(self) -> F64:
        """(3, 3) the IMU's axes in the body frame (the vehicle file's; :func:`imu_to_body`)."""
        return self.vehicle.geometry.imu_rotation

    @property
    def potentiometers(self) -> PotentiometerMap:
        """The logger's potentiometer names, scale and sign (the vehicle file's)."""
        return self.vehicle.sensors.potentiometers


def vehicle_setup(
    vehicle: Vehicle,
    *,
    gps_lever_arm_m: object = None,
    gps_latency_s: object = None,
    tir_front: object = None,
    tir_rear: object = None,
) -> VehicleSetup:
    """Apply the explicit overrides to a loaded vehicle (each unset one: the vehicle file's value).

    Args:
        vehicle: the car.
        gps_lever_arm_m: 3 finite numbers, m, or unset (:func:`is_unset`).
        gps_latency_s: a number in [0, 2] s, or unset.
        tir_front, tir_rear: a ``.tir`` path, or unset.

    Raises:
        VehicleFileError: an override of the wrong type, length or range (named in the message).
    """
    lever = tuple(float(v) for v in vehicle.geometry.gps_lever_arm_m)
    if not is_unset(gps_lever_arm_m):
        try:
            lever = tuple(float(v) for v in gps_lever_arm_m)  # type: ignore[attr-defined]
        except (TypeError, ValueError):
            lever = ()
        if len(lever) != 3 or not all(math.isfinite(v) for v in lever):
            raise VehicleFileError(f"gps_lever_arm_m: expected [x, y, z] in m, got {gps_lever_arm_m!r}")
    latency = float(vehicle.sensors.gps_latency_s)
    if not is_unset(gps_latency_s):
        try:
            latency = float(gps_latency_s)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            latency = math.nan
        if not 0.0 <= latency <= 2.0:
            raise VehicleFileError(f"gps_latency_s: expected a number of seconds in [0, 2], got {gps_latency_s!r}")
    tirs = list(vehicle.tyres.tir_files)
    for i, (name, value) in enumerate((("tir_front", tir_front), ("tir_rear", tir_rear))):
        if not is_unset(value):
            if not isinstance(value, (str, Path)):
                raise VehicleFileError(f"{name}: expected a .tir path, got {value!r}")
            tirs[i] = Path(value).expanduser()
    return VehicleSetup(vehicle, (lever[0], lever[1], lever[2]), latency, tirs[0], tirs[1])


def resolve_vehicle(
    vehicle_file: object = None,
    *,
    gps_lever_arm_m: object = None,
    gps_latency_s: object = None,
    tir_front: object = None,
    tir_rear: object = None,
) -> VehicleSetup:
    """The one place the vehicle is chosen: ``vehicle_file`` (unset: the bundled vehicle) and the overrides.

    Every entry point calls this (through :func:`vehicle_setup` where the vehicle is loaded already), so
    that the same settings give every node and the offline report the same vehicle and lever arms.

    Raises:
        VehicleFileError: the vehicle file (missing, invalid) or an override (see :func:`vehicle_setup`).
    """
    if not is_unset(vehicle_file) and not isinstance(vehicle_file, (str, Path)):
        raise VehicleFileError(f"vehicle_file: expected a path, got {vehicle_file!r}")
    vehicle = load_vehicle(None if is_unset(vehicle_file) else vehicle_file)  # type: ignore[arg-type]
    return vehicle_setup(
        vehicle, gps_lever_arm_m=gps_lever_arm_m, gps_latency_s=gps_latency_s, tir_front=tir_front, tir_rear=tir_rear
    )
