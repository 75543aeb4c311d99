"""Vertical corner loads: rigid-body load-transfer model, potentiometer model, and their fusion.

Corners are in the fixed order front_left, front_right, rear_left, rear_right (columns of every
(N, 4) array). Body frame ISO 8855 (x forward, y left, z up). Loads are tyre Fz in N, positive
pressing the tyre onto the road.

The model loads come from physics, not from reading loads off inertia terms: the four vertical loads
must carry the vertical resultant (weight, vertical acceleration, downforce) and balance the pitch
and roll moments of the longitudinal and lateral tyre forces acting at the road, ``h`` below the CoG.
Three equations for four loads: the fourth (warp) is set by the roll stiffness split between axles,
which is what decides how the lateral transfer divides between front and rear.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array, same_length
from suspension_analysis.chassis.model_errors import ChassisModelError

G = 9.80665
MODEL_MEAN_OFFSET_REL_STD = 0.02
"""1-sigma, relative to the static corner load, added to potentiometer loads whose offsets come from
matching their mean to the model loads (no standstill seen): they inherit the model's mean error."""
"""Standard gravity, m/s^2."""

FRONT = np.array([1.0, 1.0, 0.0, 0.0])
REAR = np.array([0.0, 0.0, 1.0, 1.0])
LEFT_SIGN = np.array([1.0, -1.0, 1.0, -1.0])
"""+1 on the left corners, -1 on the right (corner order fl, fr, rl, rr)."""


@dataclass(frozen=True)
class LoadTransferParams:
    """Numbers the load-transfer model needs (built from the vehicle file by ``model.from_vehicle``).

    Attributes:
        mass_kg: total mass, kg.
        static_fz_n: (4,) corner loads at rest on level ground, N (weight only, no aero).
        corner_xyz_m: (4, 3) CoG-to-tyre-contact vectors, m, body frame.
        cog_height_m: CoG height above the road at rest, m.
        roll_stiffness_front_nm_per_rad, roll_stiffness_rear_nm_per_rad: axle roll stiffness (springs
            plus anti-roll bar, at the wheels), N m/rad.
        cl_a_front_m2, cl_a_rear_m2: downforce coefficient times area per axle, m^2 (downforce
            ``0.5 rho v^2 ClA`` at each axle).
        drag_area_m2: drag coefficient times area, m^2; the drag acts at the CoG height (vehicle file),
            so the tyres carry ``m f_x + D`` at the road and the drag adds to the longitudinal transfer.
        air_density_kg_m3: air density, kg/m^3.
        roll_centre_height_front_m, roll_centre_height_rear_m: roll-centre heights, m. With both 0 the
            whole sprung lateral transfer goes through the springs and divides by roll stiffness alone.
        unsprung_axle_kg: (front, rear) unsprung mass of each axle, kg, and unsprung_height_m their
            centre height (the loaded radius), m: their lateral inertia goes straight to their own tyres.
            Zero = the whole car treated as sprung.
    """

    mass_kg: float
    static_fz_n: tuple[float, float, float, float]
    corner_xyz_m: tuple[tuple[float, ...], ...]
    cog_height_m: float
    roll_stiffness_front_nm_per_rad: float
    roll_stiffness_rear_nm_per_rad: float
    cl_a_front_m2: float = 0.0
    cl_a_rear_m2: float = 0.0
    air_density_kg_m3: float = 1.225
    roll_centre_height_front_m: float = 0.0
    roll_centre_height_rear_m: float = 0.0
    drag_area_m2: float = 0.0
    unsprung_axle_kg: tuple[float, float] = (0.0, 0.0)
    unsprung_height_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.mass_kg > 0:
            raise ChassisModelError(f"mass_kg must be > 0, got {self.mass_kg}")
        if np.asarray(self.corner_xyz_m).shape != (4, 3):
            raise ChassisModelError("corner_xyz_m must be (4, 3)")
        if len(self.static_fz_n) != 4 or min(self.static_fz_n) <= 0:
            raise ChassisModelError("static_fz_n must hold four positive loads")
        k_sum = self.roll_stiffness_front_nm_per_rad + self.roll_stiffness_rear_nm_per_rad
        if not (
            k_sum > 0
            and self.roll_stiffness_front_nm_per_rad >= 0
            and self.roll_stiffness_rear_nm_per_rad >= 0
        ):
            raise ChassisModelError("roll stiffnesses must be >= 0 with a positive sum")

    @property
    def geometry(self) -> tuple[float, float, float, float]:
        """(a, b, track_front, track_rear), m: CoG to front/rear axle and the two tracks."""
        r = np.asarray(self.corner_xyz_m)
        a = 0.5 * (r[0, 0] + r[1, 0])
        b = -0.5 * (r[2, 0] + r[3, 0])
        return float(a), float(b), float(r[0, 1] - r[1, 1]), float(r[2, 1] - r[3, 1])


@dataclass
class ModelLoads:
    """Corner loads of the load-transfer model and its parts, each (N, 4) N.

    ``total = static + vertical + longitudinal + lateral + aero``; ``std_n`` is its 1-sigma.
    """

    total_n: F64
    static_n: F64
    vertical_n: F64
    longitudinal_n: F64
    lateral_n: F64
    aero_n: F64
    std_n: F64


def axle_downforce(
    speed_mps: npt.ArrayLike,
    cl_a_front_m2: npt.ArrayLike,
    cl_a_rear_m2: npt.ArrayLike,
    air_density_kg_m3: float = 1.225,
) -> tuple[F64, F64]:
    """Downforce per axle ``0.5 rho v^2 ClA``, N, for (N,) speeds; ClA scalar or (N,) (aero map)."""
    q = 0.5 * air_density_kg_m3 * np.square(np.asarray(speed_mps, np.float64))
    return q * np.asarray(cl_a_front_m2, np.float64), q * np.asarray(cl_a_rear_m2, np.float64)


def model_corner_loads(
    specific_force: npt.ArrayLike,
    speed_mps: npt.ArrayLike,
    params: LoadTransferParams,
    *,
    cl_a_front_m2: npt.ArrayLike | None = None,
    cl_a_rear_m2: npt.ArrayLike | None = None,
    rel_std_static: float = 0.01,
    rel_std_transfer: float = 0.05,
    rel_std_aero: float = 0.08,
    std_dynamic_n: float = 250.0,
) -> ModelLoads:
    """Corner loads from static load, load transfer, aero and vertical acceleration.

    Equations (per axle, then halved or split left/right), with ``f`` the body-frame specific force
    (what the tyres and the aero push the car with, divided by its mass: it carries road gradient and
    banking correctly, since gravity acts at the CoG and makes no moment):

    - static + vertical: ``Fz_static_i * f_z / g`` (the weight share of a corner scales with the
      vertical specific force: bumps, crests and compressions).
    - longitudinal: ``dF_axle = -/+ (m f_x + D) h / L`` (front loses, rear gains under acceleration):
      the tyres push with ``m f_x + D`` at the road, ``h`` below the CoG where the drag acts; half per
      corner.
    - lateral, axle k:
      ``dF_k = f_y / t_k * [m_u,k h_u,k + m_s,k h_rc,k + m_s (h_s - h_ra) K_k / (K_f + K_r)]``:
      the unsprung masses' own inertia straight to their tyres, the sprung mass ``m_s`` (CoG height
      ``h_s = (m h - sum m_u h_u) / m_s``, axle shares ``m_s,k``) through the roll centres (geometric part)
      and through the springs above the roll axis ``h_ra = sum_k (m_s,k / m_s) h_rc,k`` (elastic part,
      shared by the roll stiffnesses). ``f_y > 0`` (left turn) moves load to the right corners. The roll
      moment balance ``sum y_i dFz_i = -m h f_y`` holds exactly.
    - aero, axle k: ``0.5 rho v^2 ClA_k``, half per corner.

    Args:
        specific_force: (N, 3) body-frame specific force at the CoG, m/s^2 (about (0, 0, 9.81) at rest).
        speed_mps: (N,) speed over ground, m/s (air assumed still).
        params: vehicle numbers.
        cl_a_front_m2, cl_a_rear_m2: optional (N,) ClA per axle from a ride-height aero map; default
            the constants in ``params``.
        rel_std_static, rel_std_transfer, rel_std_aero: 1-sigma relative uncertainty of the static
            loads (mass and CoG), of the transfers (CoG height, roll stiffness split) and of the aero.
        std_dynamic_n: 1-sigma of what the model cannot see (road inputs through the unsprung masses), N.

    Returns:
        :class:`ModelLoads` with (N, 4) arrays.
    """
    f = as_array("specific_force", specific_force, (None, 3))
    v = as_array("speed_mps", speed_mps, (None,))
    same_length(specific_force=f, speed_mps=v)
    p = params
    a, b, t_f, t_r = p.geometry
    wheelbase = a + b
    m, h = p.mass_kg, p.cog_height_m
    fz_static = np.asarray(p.static_fz_n, np.float64)
    n = f.shape[0]

    static = np.broadcast_to(fz_static, (n, 4))  # read-only view: the same four numbers on every row
    vertical = fz_static[None, :] * (f[:, 2:3] / G - 1.0)
    drag = 0.5 * p.air_density_kg_m3 * p.drag_area_m2 * np.square(v)
    d_long = (m * f[:, 0] + drag) * h / wheelbase
    longitudinal = 0.5 * d_long[:, None] * (REAR - FRONT)[None, :]

    k_f, k_r = p.roll_stiffness_front_nm_per_rad, p.roll_stiffness_rear_nm_per_rad
    m_u = np.asarray(p.unsprung_axle_kg, np.float64)
    h_u = np.asarray(p.unsprung_height_m, np.float64)
    m_s = m - m_u.sum()
    h_s = (m * h - float(m_u @ h_u)) / m_s
    axle_mass = np.array([fz_static[0] + fz_static[1], fz_static[2] + fz_static[3]]) / fz_static.sum() * m
    s_f, s_r = (axle_mass - m_u) / m_s  # sprung mass shares of the axles
    h_ra = s_f * p.roll_centre_height_front_m + s_r * p.roll_centre_height_rear_m
    arm_f = m_u[0] * h_u[0] + m_s * (s_f * p.roll_centre_height_front_m + (h_s - h_ra) * k_f / (k_f + k_r))
    arm_r = m_u[1] * h_u[1] + m_s * (s_r * p.roll_centre_height_rear_m + (h_s - h_ra) * k_r / (k_f + k_r))
    d_lat_f = f[:, 1] * arm_f / t_f
    d_lat_r = f[:, 1] * arm_r / t_r
    lateral = -LEFT_SIGN[None, :] * (d_lat_f[:, None] * FRONT[None, :] + d_lat_r[:, None] * REAR[None, :])

    cla_f = p.cl_a_front_m2 if cl_a_front_m2 is None else cl_a_front_m2
    cla_r = p.cl_a_rear_m2 if cl_a_rear_m2 is None else cl_a_rear_m2
    d_f, d_r = axle_downforce(v, cla_f, cla_r, p.air_density_kg_m3)
    aero = 0.5 * (np.broadcast_to(d_f, (n,))[:, None] * FRONT + np.broadcast_to(d_r, (n,))[:, None] * REAR)

    total = static + vertical + longitudinal + lateral + aero
    # Independent relative errors added in quadrature; the dynamic floor covers the road inputs.
    std = np.sqrt(
        np.square(rel_std_static * (static + vertical))
        + np.square(rel_std_transfer * (longitudinal + lateral))
        + np.square(rel_std_aero * aero)
        + std_dynamic_n**2
    )
    return ModelLoads(total, static, vertical, longitudinal, lateral, aero, std)


@dataclass
class PotentiometerLoads:
    """Corner loads from the potentiometers and the parts used, each (N, 4).

    Attributes:
        total_n: tyre Fz, N (NaN where the travel is missing).
        std_n: 1-sigma of total_n, N.
        wheel_travel_m: wheel travel from static (bump positive), m.
        wheel_velocity_mps: its rate, m/s.
        damper_velocity_mps: damper (potentiometer) velocity, m/s, bump positive.
        static_damper_travel_m: (4,) damper reading taken as static, m.
        offset_source: how the static reading was found: "window", "given" or "model_mean".
    """

    total_n: F64
    std_n: F64
    wheel_travel_m: F64
    wheel_velocity_mps: F64
    damper_velocity_mps: F64
    static_damper_travel_m: F64
    offset_source: str


def standstill_mask(
    speed_mps: npt.ArrayLike,
    specific_force: npt.ArrayLike,
    speed_max_mps: float = 0.3,
    accel_tol_mps2: float = 0.3,
) -> npt.NDArray[np.bool_]:
    """(N,) True where the car stands still and level enough to read the static potentiometer offsets."""
    v = np.asarray(speed_mps, np.float64)
    f = np.asarray(specific_force, np.float64)
    return np.asarray((np.abs(v) < speed_max_mps) & (np.abs(np.linalg.norm(f, axis=1) - G) < accel_tol_mps2))


def _derivatives(t_s: F64, x: F64, window_s: float) -> tuple[F64, F64]:
    """First and second time derivatives of (N, 4) ``x`` by Savitzky-Golay (zero phase), NaN-tolerant.

    Quartic fits over ``window_s`` (7 samples at 200 Hz): against the simulator's truth this keeps the
    most of the wheel-hop band (the unsprung inertia term needs the second derivative up to ~30 Hz)
    for the least noise; cubic or wider windows cost 10-50 % more load error (bench_chassis_accuracy).
    """
    n = t_s.size
    if n < 7:
        d1 = np.gradient(x, t_s, axis=0) if n > 1 else np.zeros_like(x)
        return d1, np.zeros_like(x)
    dt = float(np.median(np.diff(t_s)))
    win = min(max(round(window_s / dt) | 1, 7), n if n % 2 else n - 1)
    filled = x.copy()
    bad = ~np.isfinite(filled)
    if bad.any():
        # Fill gaps by linear interpolation so the filter can run; the gaps stay NaN in the result.
        idx = np.arange(n)
        for c in range(x.shape[1]):  # four columns, not a per-sample loop
            good = ~bad[:, c]
            filled[:, c] = np.interp(idx, idx[good], x[good, c]) if good.any() else 0.0
    from scipy.signal import savgol_filter  # imported here: keeps the live nodes' start-up short
    d1 = savgol_filter(filled, win, 4, deriv=1, delta=dt, axis=0, mode="interp")
    d2 = savgol_filter(filled, win, 4, deriv=2, delta=dt, axis=0, mode="interp")
    d1[bad] = np.nan
    d2[bad] = np.nan
    return np.asarray(d1), np.asarray(d2)


def suspension_loads(
    wheel_travel_m: F64,
    wheel_velocity_mps: F64,
    wheel_accel_mps2: F64,
    static_fz_n: F64,
    wheel_rate_n_per_m: F64,
    unsprung_mass_kg: F64,
    corner_vertical_specific_force: F64,
    track_m: tuple[float, float],
    arb_roll_stiffness_nm_per_rad: tuple[float, float] = (0.0, 0.0),
    wheel_damping_n_s_per_m: F64 | None = None,
    wheel_damper_force: Callable[[F64], F64] | None = None,
    unsprung_height_m: F64 | None = None,
    specific_force_xy: F64 | None = None,
    wheelbase_m: float = 0.0,
) -> F64:
    """Tyre loads (N, 4) from wheel travel, rate and acceleration (each (N, 4), from static, bump positive).

    The unsprung-mass balance of :func:`potentiometer_corner_loads` (see there), for callers that have
    their own derivatives (the live estimator differentiates causally).
    """
    xw, vw = wheel_travel_m, wheel_velocity_mps
    arb_f = arb_roll_stiffness_nm_per_rad[0] * (xw[:, 0] - xw[:, 1]) / track_m[0] ** 2
    arb_r = arb_roll_stiffness_nm_per_rad[1] * (xw[:, 2] - xw[:, 3]) / track_m[1] ** 2
    arb = np.stack([arb_f, -arb_f, arb_r, -arb_r], axis=1)
    if wheel_damper_force is not None:
        damp = np.asarray(wheel_damper_force(vw), np.float64)
    elif wheel_damping_n_s_per_m is not None:
        damp = np.asarray(wheel_damping_n_s_per_m)[None, :] * vw
    else:
        damp = np.zeros_like(xw)
    direct = np.zeros_like(xw)
    if unsprung_height_m is not None and specific_force_xy is not None:
        # The unsprung masses' own horizontal inertia, m_u f at wheel-centre height h_u, reaches the
        # tyres without passing through the springs (the potentiometers cannot see it). Lateral: the
        # axle's overturning moment m_u,axle h_u f_y is a load pair t apart, so each wheel of the axle
        # changes by m_u,axle h_u f_y / t (a left turn loads the right). Longitudinal: sum(m_u h_u) f_x
        # is a pair a wheelbase apart, shared by the two wheels of each axle.
        mh = unsprung_mass_kg * unsprung_height_m
        mh_axle = np.repeat(mh[0::2] + mh[1::2], 2)
        tr = np.repeat(np.asarray(track_m, np.float64), 2)
        direct = -LEFT_SIGN[None, :] * (mh_axle / tr)[None, :] * specific_force_xy[:, 1:2]
        if wheelbase_m > 0:
            lon = float(mh.sum()) * specific_force_xy[:, 0] / wheelbase_m
            direct = direct + 0.5 * lon[:, None] * (REAR - FRONT)[None, :]
    return np.asarray(
        static_fz_n[None, :]
        + wheel_rate_n_per_m[None, :] * xw
        + arb
        + damp
        + direct
        + unsprung_mass_kg[None, :] * (corner_vertical_specific_force + wheel_accel_mps2 - G)
    )


def potentiometer_std(
    wheel_travel_m: F64,
    motion_ratio: F64,
    wheel_rate_n_per_m: F64,
    travel_noise_std_m: float,
    rel_std_rate: float,
    std_damper_n: float,
) -> F64:
    """(N, 4) 1-sigma of potentiometer loads: noise through the wheel rate, rate error, damper friction."""
    kw = wheel_rate_n_per_m
    return np.asarray(
        np.sqrt(
            np.square(kw * motion_ratio * travel_noise_std_m)[None, :]
            + np.square(rel_std_rate * kw * wheel_travel_m)
            + std_damper_n**2
        )
    )


def potentiometer_corner_loads(
    t_s: npt.ArrayLike,
    damper_travel_m: npt.ArrayLike,
    motion_ratio: npt.ArrayLike,
    wheel_rate_n_per_m: npt.ArrayLike,
    static_fz_n: npt.ArrayLike,
    unsprung_mass_kg: npt.ArrayLike,
    corner_vertical_specific_force: npt.ArrayLike,
    track_m: tuple[float, float],
    arb_roll_stiffness_nm_per_rad: tuple[float, float] = (0.0, 0.0),
    wheel_damping_n_s_per_m: npt.ArrayLike | None = None,
    wheel_damper_force: Callable[[F64], F64] | None = None,
    calibration: npt.ArrayLike | None = None,
    static_damper_travel_m: npt.ArrayLike | None = None,
    model_fz_n: npt.ArrayLike | None = None,
    derivative_window_s: float = 0.03,
    unsprung_height_m: npt.ArrayLike | None = None,
    specific_force_xy: npt.ArrayLike | None = None,
    wheelbase_m: float = 0.0,
    travel_noise_std_m: float = 3e-5,
    rel_std_rate: float = 0.02,
    std_damper_n: float = 40.0,
) -> PotentiometerLoads:
    """Corner loads from the suspension potentiometers (independent of the load-transfer model).

    Force balance of each unsprung mass (wheel, upright, brake), vertical, with the wheel travel
    ``x_w = MR x_d`` from static (bump positive) and the chassis corner's vertical specific force
    ``f_c`` (so that ``f_c + x_w''`` is the wheel's vertical specific force):

        Fz = Fz_static + k_w x_w + F_arb + F_damper + F_u,direct + m_u (f_c + x_w'' - g)

    with the anti-roll bar pair ``F_arb,left = -F_arb,right = K_arb (x_w,left - x_w,right) / t^2``
    (roll angle ``(x_L - x_R)/t`` times ``K_arb`` is the moment, carried by a force pair ``t`` apart)
    and the damper force at the wheel, linear ``c_w x_w'`` or a curve of the wheel velocity (a damper
    curve is brought to the wheel by virtual work, ``F_wheel = F_damper / MR``, before it is passed).
    ``F_u,direct`` is the unsprung masses' own horizontal inertia, which reaches the tyres without
    compressing the springs (see :func:`suspension_loads`); it needs ``unsprung_height_m`` (4,),
    ``specific_force_xy`` (N, 2, body x, y at the CoG) and ``wheelbase_m``, and is left out without them.
    The static offset (the damper reading at static load)
    comes, in order of preference, from a ``calibration`` window (a mask of standstill samples, see
    :func:`standstill_mask`), from ``static_damper_travel_m``, or, failing both, from matching the
    session mean to the model loads ``model_fz_n`` (weaker: it inherits the model's mean bias, and the
    standard deviation says so).

    Args:
        t_s: (N,) time, s. damper_travel_m: (N, 4) potentiometer reading, m, bump positive (NaN = missing).
        motion_ratio: (4,) wheel travel per damper travel. wheel_rate_n_per_m: (4,) spring rate at the wheel.
        static_fz_n: (4,) static corner loads, N. unsprung_mass_kg: (4,).
        corner_vertical_specific_force: (N, 4) chassis body-z specific force at the corners, m/s^2.
        track_m: (front, rear) track, m. arb_roll_stiffness_nm_per_rad: (front, rear) anti-roll bars.
        wheel_damping_n_s_per_m: optional (4,) linear damping at the wheel, N s/m.
        wheel_damper_force: optional curve mapping (N, 4) wheel velocity (m/s, bump positive) to the
            damper force at the wheel (N, positive in bump); replaces the linear damping.
        calibration: optional (N,) bool mask of samples at static load.
        static_damper_travel_m: optional (4,) static damper readings, m.
        model_fz_n: (N, 4) model loads for the fallback offset.
        derivative_window_s: Savitzky-Golay window for the travel derivatives, s.
        travel_noise_std_m, rel_std_rate, std_damper_n: 1-sigma of the potentiometer noise (damper), of
            the wheel rate (relative), and of damper friction / unmodelled damping, N.

    Returns:
        :class:`PotentiometerLoads`.
    """
    t = as_array("t_s", t_s, (None,))
    xd = as_array("damper_travel_m", damper_travel_m, (None, 4))
    fc = as_array("corner_vertical_specific_force", corner_vertical_specific_force, (None, 4))
    n = same_length(t_s=t, damper_travel_m=xd, corner_vertical_specific_force=fc)
    mr = as_array("motion_ratio", motion_ratio, (4,))
    kw = as_array("wheel_rate_n_per_m", wheel_rate_n_per_m, (4,))
    fz0 = as_array("static_fz_n", static_fz_n, (4,))
    mu = as_array("unsprung_mass_kg", unsprung_mass_kg, (4,))

    source = ""
    if calibration is not None:
        mask = np.asarray(calibration, bool)
        if mask.shape != (n,):
            raise ChassisModelError(f"calibration mask has shape {mask.shape}, expected ({n},)")
        if mask.sum() >= 3:
            x0 = np.nanmedian(xd[mask], axis=0)
            source = "window"
    if not source and static_damper_travel_m is not None:
        x0 = as_array("static_damper_travel_m", static_damper_travel_m, (4,))
        source = "given"
    xw_raw = (xd - (x0 if source else 0.0)) * mr[None, :]
    vw, aw = _derivatives(t, xw_raw, derivative_window_s)
    xd_vel = vw / mr[None, :]

    damping = (
        None
        if wheel_damping_n_s_per_m is None
        else as_array("wheel_damping_n_s_per_m", wheel_damping_n_s_per_m, (4,))
    )

    h_u = None if unsprung_height_m is None else as_array("unsprung_height_m", unsprung_height_m, (4,))
    f_xy = None if specific_force_xy is None else as_array("specific_force_xy", specific_force_xy, (n, 2))

    def loads(xw: F64) -> F64:
        return suspension_loads(
            xw,
            vw,
            aw,
            fz0,
            kw,
            mu,
            fc,
            track_m,
            arb_roll_stiffness_nm_per_rad,
            damping,
            wheel_damper_force,
            unsprung_height_m=h_u,
            specific_force_xy=f_xy,
            wheelbase_m=wheelbase_m,
        )

    if not source:
        if model_fz_n is None:
            raise ChassisModelError(
                "potentiometer loads need a calibration window, static travel or model loads"
            )
        fm = as_array("model_fz_n", model_fz_n, (n, 4))
        # Choose the offset so that the session mean equals the model's: with the ARB coupling the
        # four offsets solve a 4x4 linear system (the load is affine in the offsets).
        base = loads(xw_raw)
        jac = np.diag(kw * mr)
        jac[0, :2] += arb_roll_stiffness_nm_per_rad[0] / track_m[0] ** 2 * mr[:2] * np.array([1.0, -1.0])
        jac[1, :2] -= arb_roll_stiffness_nm_per_rad[0] / track_m[0] ** 2 * mr[:2] * np.array([1.0, -1.0])
        jac[2, 2:] += arb_roll_stiffness_nm_per_rad[1] / track_m[1] ** 2 * mr[2:] * np.array([1.0, -1.0])
        jac[3, 2:] -= arb_roll_stiffness_nm_per_rad[1] / track_m[1] ** 2 * mr[2:] * np.array([1.0, -1.0])
        resid = np.nanmean(base - fm, axis=0)
        x0 = np.linalg.solve(jac, resid)
        source = "model_mean"
        xw_raw = (xd - x0[None, :]) * mr[None, :]
    total = loads(xw_raw)
    std = potentiometer_std(xw_raw, mr, kw, travel_noise_std_m, rel_std_rate, std_damper_n)
    if source == "model_mean":
        std = np.sqrt(np.square(std) + np.square(MODEL_MEAN_OFFSET_REL_STD * fz0)[None, :])
    std = np.where(np.isfinite(total), std, np.nan)
    return PotentiometerLoads(total, std, xw_raw, vw, xd_vel, np.asarray(x0, np.float64), source)


def fuse_loads(
    model_n: npt.ArrayLike,
    model_std_n: npt.ArrayLike,
    pot_n: npt.ArrayLike | None,
    pot_std_n: npt.ArrayLike | None,
) -> tuple[F64, F64]:
    """Inverse-variance weighted fusion of two independent (N, 4) estimates.

    ``F = (F_m / s_m^2 + F_p / s_p^2) / (1/s_m^2 + 1/s_p^2)``, ``s = (1/s_m^2 + 1/s_p^2)^-1/2``: the
    minimum-variance unbiased combination of independent Gaussian estimates. Where the potentiometer
    value is missing (NaN or ``None``) the model is used alone.

    Returns:
        (fused (N, 4) N, std (N, 4) N).
    """
    fm = np.asarray(model_n, np.float64)
    sm = np.asarray(model_std_n, np.float64)
    if pot_n is None or pot_std_n is None:
        return fm.copy(), sm.copy()
    fp = np.asarray(pot_n, np.float64)
    sp = np.asarray(pot_std_n, np.float64)
    if fp.shape != fm.shape or sp.shape != fm.shape or sm.shape != fm.shape:
        raise ChassisModelError(f"fuse_loads: shapes differ {fm.shape} {sm.shape} {fp.shape} {sp.shape}")
    ok = np.isfinite(fp) & np.isfinite(sp) & (sp > 0)
    wm = 1.0 / np.square(sm)
    wp = np.where(ok, 1.0 / np.square(np.where(ok, sp, 1.0)), 0.0)
    fused = (wm * fm + wp * np.where(ok, fp, 0.0)) / (wm + wp)
    return fused, 1.0 / np.sqrt(wm + wp)
