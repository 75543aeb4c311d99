"""Quasi-steady-state (QSS) lap simulation: a g-g-v envelope with aero, forward/backward passes.

Point-mass car on a 3-D path. At each point the tyres can give a combined force inside the friction
ellipse (Fx / (mu_x N))^2 + (Fy / (mu_y N))^2 <= 1, where the friction coefficients fall with load
as tyres do: mu(N) = mu0 (1 - sens (N / W - 1)), W the car's weight, with the normal force
N = m (g cos(theta) + v^2 kappa_v) + 0.5 rho CzA v^2 (weight on the grade theta, vertical-curvature
load, downforce). Acceleration is further limited by engine power P / v and by the driven axle's
grip with longitudinal load transfer; drag 0.5 rho CdA v^2, rolling resistance and the grade act on
every step. The classic three-step QSS: corner speed limit, forward (acceleration) pass, backward
(braking) pass, speed = the minimum.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis.model import ISO_CAMBER_SIGN
from suspension_analysis.chassis.vehicle import STANDARD_GRAVITY, Vehicle
from suspension_analysis.sim.errors import SimError
from suspension_analysis.sim.track import Path3D
from suspension_analysis.tyre.inverse import inverse_lateral, inverse_longitudinal
from suspension_analysis.tyre.model import TyreModel

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LapSimParams:
    """Grip and limits of the lap simulation.

    Attributes:
        mu_x: longitudinal friction coefficient of the tyres at the car's static weight (peak).
        mu_y: lateral friction coefficient at the static weight (peak) for a positive (leftward, left
            turn) lateral force. Racing slicks: about 1.8-2.0.
        mu_y_negative: the same for a negative (rightward, right turn) lateral force, for tyres whose
            lateral curve is not symmetric (the LMP1 file's is not); ``None``: equal to ``mu_y``.
        load_sensitivity: relative fall of mu per unit of normal load / weight above 1 (``sens``).
            0.12 with mu 1.9 gives about 2 g in slow corners and 4.5 g at top speed with 3 x weight of
            downforce (prototype figures); 0 gives a load-independent mu.
        lift_margin: share of its static-plus-aero load each inner wheel keeps at the lateral limit.
            The lateral acceleration is capped so that no wheel lifts (the study's narrow tracks put
            the rollover threshold near 1.5 g without downforce, so this binds in slow corners).
        rolling_resistance: rolling resistance coefficient (force / normal load).
        v_max_mps: absolute speed cap, m/s (only binds if power and drag do not).
        g: gravity, m/s^2.
    """

    mu_x: float = 1.8
    mu_y: float = 1.9
    load_sensitivity: float = 0.12
    mu_y_negative: float | None = None
    lift_margin: float = 0.3
    rolling_resistance: float = 0.012
    v_max_mps: float = 120.0
    g: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        for name in ("mu_x", "mu_y", "v_max_mps", "g"):
            if not getattr(self, name) > 0:
                raise SimError(f"LapSimParams.{name} must be > 0, got {getattr(self, name)}")
        if self.mu_y_negative is not None and not self.mu_y_negative > 0:
            raise SimError(f"LapSimParams.mu_y_negative must be > 0 or None, got {self.mu_y_negative}")
        if not 0 <= self.load_sensitivity < 0.5:
            raise SimError(f"LapSimParams.load_sensitivity must be in [0, 0.5), got {self.load_sensitivity}")
        if not 0 <= self.rolling_resistance < 0.2:
            raise SimError("LapSimParams.rolling_resistance must be in [0, 0.2), "
                           f"got {self.rolling_resistance}")


    def mu_y_lateral(self, sign: float) -> float:
        """Lateral peak friction coefficient for a lateral force of the sign of ``sign`` (0: positive)."""
        if sign < 0 and self.mu_y_negative is not None:
            return self.mu_y_negative
        return self.mu_y


@dataclass(frozen=True)
class SpeedProfile:
    """Speed along a path.

    Attributes:
        s_m: (N,) distance along the path (may span several laps), m.
        v_mps: (N,) speed, m/s.
        t_s: (N,) time since the first point, s.
        ax_mps2: (N,) longitudinal acceleration dv/dt, m/s^2.
        v_limit_mps: (N,) steady-state corner speed limit, m/s.
    """

    s_m: F64
    v_mps: F64
    t_s: F64
    ax_mps2: F64
    v_limit_mps: F64


def friction_force(normal_n: npt.ArrayLike, mu0: float, weight_n: float, sensitivity: float) -> F64:
    """Peak friction force, N: mu(N) N with mu(N) = mu0 (1 - sens (N / W - 1)), never below mu0 / 4."""
    n = np.asarray(normal_n, float)
    mu = mu0 * np.maximum(1.0 - sensitivity * (n / weight_n - 1.0), 0.25)
    return np.asarray(mu * n, float)


def lift_limited_lateral_force(speed_mps: npt.ArrayLike, vehicle: Vehicle, params: LapSimParams,
                               normal_scale: npt.ArrayLike = 1.0) -> F64:
    """Largest lateral force (N) before an inner wheel drops below ``lift_margin`` of its load.

    Per axle, inner load = N_axle / 2 - share_axle m a_y h / t_axle >= margin N_axle / 2, with
    N_axle = static axle load (times ``normal_scale`` = N / W for grade and vertical curvature) plus
    the axle's downforce and the share of elastic lateral transfer from
    :meth:`Vehicle.roll_stiffness_share_front`: m a_y <= (1 - margin) N_axle t_axle / (2 share h).
    """
    v = np.asarray(speed_mps, float)
    veh = vehicle
    share_f = veh.roll_stiffness_share_front()
    shares = np.array([share_f, 1.0 - share_f])
    static_axle = veh.static_corner_loads_n(params.g).reshape(2, 2).sum(axis=1)
    q = 0.5 * veh.aero.air_density_kg_per_m3 * v**2
    out = np.full(np.shape(v), np.inf)
    for i in range(2):
        n_axle = static_axle[i] * np.asarray(normal_scale, float) + q * veh.aero.cza_m2[i]
        cap = (1.0 - params.lift_margin) * n_axle * veh.geometry.track_m[i] / (
            2.0 * shares[i] * veh.geometry.cog_height_m)
        out = np.minimum(out, cap)
    return np.asarray(out, float)


def corner_speed_limit(kappa: npt.ArrayLike, vehicle: Vehicle, params: LapSimParams,
                       grade: npt.ArrayLike = 0.0, kappa_v: npt.ArrayLike = 0.0) -> F64:
    """Steady-state speed at which pure cornering uses all lateral grip, m/s.

    With u = v^2, N = N0 + c u (N0 = m g cos(theta), c = m kappa_v + 0.5 rho CzA) and
    mu(N) N = mu0 ((1 + s) N - s N^2 / W), the balance m |kappa| u = mu(N) N is the quadratic
    A u^2 + B u + C = 0 with A = mu0 s c^2 / W, B = m |kappa| - mu0 (1 + s) c + 2 mu0 s N0 c / W,
    C = -mu0 ((1 + s) N0 - s N0^2 / W); its positive root is taken (u = -C / B when s = 0).
    Then capped by the wheel-lift limit of :func:`lift_limited_lateral_force` (linear in u) and
    at ``params.v_max_mps``. (The mu floor of :func:`friction_force` is not modelled here;
    it only acts beyond 7 x weight.)

    Args:
        kappa: (N,) horizontal path curvature, 1/m. grade: (N,) dz/ds. kappa_v: (N,) d2z/ds2, 1/m.
    """
    k_signed = np.asarray(kappa, float)
    k, grade_a, kv = np.broadcast_arrays(np.abs(k_signed), np.asarray(grade, float), np.asarray(kappa_v, float))
    cos_t = 1.0 / np.sqrt(1.0 + grade_a**2)
    m = vehicle.mass.total_kg
    w = m * params.g
    # a left turn (kappa > 0) needs a positive lateral force, a right turn a negative one
    mu0 = np.where(k_signed >= 0, params.mu_y, params.mu_y_lateral(-1.0))
    sens = params.load_sensitivity
    n0 = m * params.g * cos_t
    c = m * kv + 0.5 * vehicle.aero.air_density_kg_per_m3 * vehicle.aero.cza_m2.sum()
    qa = mu0 * sens * c**2 / w
    qb = m * k - mu0 * (1.0 + sens) * c + 2.0 * mu0 * sens * n0 * c / w
    qc = -mu0 * ((1.0 + sens) * n0 - sens * n0**2 / w)
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.maximum(qb**2 - 4.0 * qa * qc, 0.0))
        # numerically stable positive root: 2C / (-B - sqrt(disc)) equals (-B + sqrt(disc)) / 2A
        u = np.where(qa > 0, -2.0 * qc / (qb + disc), np.where(qb > 0, -qc / qb, np.inf))
    u = np.where(np.isfinite(u) & (u > 0), u, np.inf)
    # wheel-lift cap, linear in u: m k u <= (1 - margin) t (N0_axle + c_axle u) / (2 share h)
    veh = vehicle
    share_f = veh.roll_stiffness_share_front()
    static_axle = veh.static_corner_loads_n(params.g).reshape(2, 2).sum(axis=1)
    for i, share in enumerate((share_f, 1.0 - share_f)):
        kk = (1.0 - params.lift_margin) * veh.geometry.track_m[i] / (2.0 * share * veh.geometry.cog_height_m)
        c_ax = 0.5 * veh.aero.air_density_kg_per_m3 * veh.aero.cza_m2[i] + static_axle[i] * kv / params.g
        n0_ax = static_axle[i] * cos_t
        den_l = m * k - kk * c_ax
        with np.errstate(divide="ignore", invalid="ignore"):
            u_lift = np.where(den_l > 0, kk * n0_ax / np.where(den_l > 0, den_l, 1.0), np.inf)
        u = np.minimum(u, u_lift)
    return np.minimum(np.sqrt(u), params.v_max_mps)


def _limits(v: float, kappa: float, grade: float, kappa_v: float, vehicle: Vehicle, p: LapSimParams,
            consts: tuple[float, float, float, float, float, float, float, float],
            lift_consts: list[tuple[float, float, float]]) -> tuple[float, float]:
    """(max acceleration, max deceleration) in m/s^2 at speed v (both >= 0 except when grip runs out)."""
    m, q_cz, q_cd, h_over_l, rear_static, drive_front, aero_front, brake_front = consts
    q = v * v
    cos_t = 1.0 / np.sqrt(1.0 + grade * grade)
    sin_t = grade * cos_t
    normal = m * (p.g * cos_t + q * kappa_v) + q_cz * q
    w = m * p.g
    mu_y = p.mu_y_lateral(kappa) * max(1.0 - p.load_sensitivity * (normal / w - 1.0), 0.25)
    # wheel-lift cap as lift_limited_lateral_force, inlined with precomputed scalars (hot loop)
    lift = min(kk * (st * normal / w + cz * q) for kk, st, cz in lift_consts)
    grip_y = min(mu_y * normal, lift)
    ellipse2 = 1.0 - (m * q * abs(kappa) / grip_y) ** 2 if normal > 0 else -1.0
    ellipse = np.sqrt(ellipse2) if ellipse2 > 0 else 0.0
    resist = q_cd * q + p.rolling_resistance * normal + m * p.g * sin_t
    # axle loads before longitudinal transfer: weight (and vertical-curvature load) by the static
    # distribution, downforce by the aero balance
    n_front = (1.0 - rear_static) * (normal - q_cz * q) + aero_front * q_cz * q
    n_rear = normal - n_front
    # driven-axle grip with longitudinal load transfer: F = mu_x (N_drv + F h / L) solved for F
    n_drv = drive_front * n_front + (1.0 - drive_front) * n_rear
    transfer = (1.0 - 2.0 * drive_front) * h_over_l  # rear drive gains load when accelerating
    mu_x = p.mu_x * max(1.0 - p.load_sensitivity * (normal / w - 1.0), 0.25)
    f_grip = mu_x * n_drv / max(1.0 - mu_x * transfer, 0.2) * ellipse
    f_power = vehicle.drivetrain.max_power_w / max(v, 1.0)
    acc = (min(f_grip, f_power) - resist) / m
    # braking: each axle takes its brake-balance share of F and must hold it with its load after the
    # transfer F h / L: front beta F <= mu (N_f + F h / L), rear (1 - beta) F <= mu (N_r - F h / L)
    den_f = brake_front - mu_x * h_over_l
    f_front = mu_x * n_front / den_f if den_f > 0 else np.inf
    f_rear = mu_x * n_rear / (1.0 - brake_front + mu_x * h_over_l)
    dec = (min(f_front, f_rear, mu_x * normal) * ellipse + resist) / m
    return acc, dec


def speed_profile(path: Path3D, vehicle: Vehicle, params: LapSimParams, n_laps: int = 1,
                  ds_m: float = 1.0, v_start_mps: float | None = None) -> SpeedProfile:
    """QSS speed along ``n_laps`` laps of a closed path.

    ``v_start_mps=None`` gives the periodic (flying-lap) solution: the passes are run over an extra
    lap either side and the middle is kept. A number (e.g. 0 for a standing start) fixes the speed
    at s = 0; later laps are then flying laps continuing from it.

    The forward and backward passes are a recurrence (each step needs the previous speed), so they
    are a Python loop over path points (about 5 000 per lap at 1 m), not over samples.
    """
    if n_laps < 1:
        raise SimError(f"speed_profile: n_laps must be >= 1, got {n_laps}")
    if ds_m <= 0:
        raise SimError(f"speed_profile: ds_m must be > 0, got {ds_m}")
    pad = 1 if v_start_mps is None else 0
    n_per = int(round(path.length_m / ds_m))
    h = path.length_m / n_per
    total = n_laps + 2 * pad
    s = np.arange(total * n_per + 1) * h - pad * path.length_m
    kappa, grade, kappa_v = path.curvature(s), path.grade(s), path.vertical_curvature(s)
    vlim = corner_speed_limit(kappa, vehicle, params, grade, kappa_v)
    m = vehicle.mass.total_kg
    rho = vehicle.aero.air_density_kg_per_m3
    consts = (m, 0.5 * rho * vehicle.aero.cza_m2.sum(), 0.5 * rho * vehicle.aero.cda_m2,
              vehicle.geometry.cog_height_m / vehicle.geometry.wheelbase_m,
              vehicle.geometry.a_m / vehicle.geometry.wheelbase_m, vehicle.drivetrain.drive_front_fraction,
              float(vehicle.aero.cza_m2[0] / max(vehicle.aero.cza_m2.sum(), 1e-12)),
              vehicle.drivetrain.brake_balance_front)
    share_f = vehicle.roll_stiffness_share_front()
    static_axle = vehicle.static_corner_loads_n(params.g).reshape(2, 2).sum(axis=1)
    lift_consts = [((1.0 - params.lift_margin) * vehicle.geometry.track_m[i]
                    / (2.0 * sh * vehicle.geometry.cog_height_m), float(static_axle[i]),
                    0.5 * rho * float(vehicle.aero.cza_m2[i]))
                   for i, sh in enumerate((share_f, 1.0 - share_f))]
    n = len(s)
    fwd = vlim.copy()
    if v_start_mps is not None:
        fwd[0] = min(v_start_mps, vlim[0])
    for i in range(n - 1):
        acc, _ = _limits(fwd[i], kappa[i], grade[i], kappa_v[i], vehicle, params, consts, lift_consts)
        # v_{i+1}^2 = v_i^2 + 2 a h (constant acceleration over the step)
        fwd[i + 1] = min(vlim[i + 1], np.sqrt(max(fwd[i] ** 2 + 2.0 * acc * h, 0.0)))
    bwd = fwd.copy()
    for i in range(n - 1, 0, -1):
        _, dec = _limits(bwd[i], kappa[i], grade[i], kappa_v[i], vehicle, params, consts, lift_consts)
        bwd[i - 1] = min(bwd[i - 1], np.sqrt(bwd[i] ** 2 + 2.0 * dec * h))
    keep = slice(pad * n_per, (pad + n_laps) * n_per + 1)
    s, v, vlim = s[keep], bwd[keep], vlim[keep]
    # time: dt = 2 h / (v_i + v_{i+1}) (constant acceleration between points)
    dt = 2.0 * h / np.maximum(v[:-1] + v[1:], 1e-6)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    ax = np.gradient(v, t)
    return SpeedProfile(s - s[0], v, t, ax, vlim)


def constant_radius_speed(radius_m: float, vehicle: Vehicle, mu_y: float, load_sensitivity: float = 0.0,
                          g: float = STANDARD_GRAVITY) -> float:
    """Analytic steady speed on a flat circle of radius R, m/s.

    Without load sensitivity: v^2 / R = mu_y (g + 0.5 rho CzA v^2 / m), so
    v^2 = mu_y g / (1 / R - mu_y rho CzA / (2 m)) (``inf`` if downforce alone holds the car). With
    it, the quadratic of :func:`corner_speed_limit` with theta = 0, kappa_v = 0 (same physics,
    written out here independently for the tests).
    """
    m = vehicle.mass.total_kg
    c = 0.5 * vehicle.aero.air_density_kg_per_m3 * vehicle.aero.cza_m2.sum()
    if load_sensitivity == 0.0:
        den = m / radius_m - mu_y * c
        return float(np.sqrt(mu_y * m * g / den)) if den > 0 else float("inf")
    w = m * g
    # m u / R = mu_y (N - s N (N - W) / W), N = W + c u  ->  a u^2 + b u + k = 0
    a = mu_y * load_sensitivity * c * c / w
    b = m / radius_m - mu_y * c + mu_y * load_sensitivity * c
    k = -mu_y * w
    return float(np.sqrt((-b + np.sqrt(b * b - 4.0 * a * k)) / (2.0 * a)))


def tyre_grip_params(vehicle: Vehicle, tyre_front: TyreModel, tyre_rear: TyreModel,
                     base: LapSimParams | None = None, grip_margin: float = 0.9,
                     load_factors: npt.ArrayLike = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)) -> LapSimParams:
    """Lap-simulation grip from the MF 6.1 tyres, so that the QSS car asks its tyres for what they have.

    For each load factor k (N / W of the lap simulation), every corner at k x its static load, at its
    static camber (ISO-W) and the vehicle file's pressure, gives the pure-slip peaks (from the inverse
    model with an unreachable target): |Fy| peak for positive and negative lateral force, |Fx| the
    smaller of traction and braking. The car's mu(k) = sum of the four peaks / (k W) is fitted by least
    squares with the lap simulation's law mu(k) = mu0 (1 - sens (k - 1)) (linear in k). The lateral
    ``load_sensitivity`` is used for both directions (the law has one). ``grip_margin`` (< 1) leaves
    the headroom that the per-wheel load transfer needs (the outer wheel works at a higher load, so a
    lower mu, than the car's average), as a driver does.

    Args:
        vehicle: the car (static loads, camber, pressure). tyre_front, tyre_rear: MF 6.1 models.
        base: other lap-simulation settings (default :class:`LapSimParams`). grip_margin: in (0, 1].
        load_factors: (K,) load factors k of the fit, >= 2 distinct values.
    """
    if not 0 < grip_margin <= 1:
        raise SimError(f"tyre_grip_params: grip_margin must be in (0, 1], got {grip_margin}")
    k = np.asarray(load_factors, float)
    if k.ndim != 1 or np.unique(k).size < 2 or np.any(k <= 0):
        raise SimError("tyre_grip_params: load_factors need >= 2 distinct positive values")
    base = base or LapSimParams()
    fz0 = vehicle.static_corner_loads_n(base.g)
    gamma = ISO_CAMBER_SIGN * vehicle.suspension.static_camber_rad
    p = vehicle.tyres.pressure_pa
    peaks = {"y+": np.zeros(k.size), "y-": np.zeros(k.size), "x": np.zeros(k.size)}
    for i, model in enumerate((tyre_front, tyre_front, tyre_rear, tyre_rear)):
        fz = k * fz0[i]
        big = 1e3 * fz  # beyond any tyre: the inverse returns the peak (saturated)
        vx = model.params["LONGVL"]
        peaks["y+"] += np.abs(inverse_lateral(model, big, fz, gamma[i], vx, p[i]).peak_force_n)
        peaks["y-"] += np.abs(inverse_lateral(model, -big, fz, gamma[i], vx, p[i]).peak_force_n)
        peaks["x"] += np.minimum(np.abs(inverse_longitudinal(model, big, fz, gamma[i], vx, p[i]).peak_force_n),
                                 np.abs(inverse_longitudinal(model, -big, fz, gamma[i], vx, p[i]).peak_force_n))
    w = float(fz0.sum())

    def fit(peak: F64) -> tuple[float, float]:
        # mu(k) = a + b k  ->  mu0 = a + b (at k = 1), sens = -b / mu0
        b, a = np.polyfit(k, peak / (k * w), 1)
        return float(a + b), float(-b / (a + b))

    mu_yp, sens = fit(peaks["y+"])
    mu_yn, _ = fit(peaks["y-"])
    mu_x, _ = fit(peaks["x"])
    return replace(base, mu_y=grip_margin * mu_yp, mu_y_negative=grip_margin * mu_yn,
                   mu_x=grip_margin * mu_x, load_sensitivity=min(max(sens, 0.0), 0.49))
