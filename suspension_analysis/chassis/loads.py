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

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._butter import butter2_lowpass_sos, sos_step_state
from suspension_analysis.chassis._checks import F64, as_array, same_length
from suspension_analysis.chassis._dual import isfinite, minimum, sqrt, where
from suspension_analysis.chassis._uniform import is_uniform, on_uniform_grid
from suspension_analysis.chassis.aero_fit import AeroFit, AeroOffsetFit, fit_summary
from suspension_analysis.chassis.model_errors import ChassisModelError

G = 9.80665
"""Standard gravity, m/s^2."""
STANDSTILL_ACCEL_TOL_MPS2 = 0.3
"""Largest difference of the specific force's norm from gravity at a standstill sample, m/s^2."""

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
        drag_area_m2: drag coefficient times area, m^2: the tyres carry ``m f_x + D`` at the road.
        drag_height_m: height of the drag's line of action above the road, m (None: the CoG height):
            the drag's pitch moment about the contact patches is ``D h_d``.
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
    drag_height_m: float | None = None

    @property
    def drag_height(self) -> float:
        """Height of the drag's line of action above the road, m (the CoG height unless given)."""
        return self.cog_height_m if self.drag_height_m is None else float(self.drag_height_m)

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
    - longitudinal: ``dF_axle = -/+ (m f_x h + D h_d) / L`` (front loses, rear gains under
      acceleration): the pitch moment about the road of the tyres' ``m f_x + D`` at the road, ``h``
      below the CoG, and of the drag ``D`` at ``h_d`` above the road (:func:`drag_pitch_transfer`);
      half per corner.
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
    drag = aero_drag(v, p.drag_area_m2, p.air_density_kg_m3)
    d_long = m * f[:, 0] * h / wheelbase + drag_pitch_transfer(drag, p.drag_height, wheelbase)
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
    std = model_load_std(
        static + vertical, longitudinal + lateral, aero, rel_std_static, rel_std_transfer, rel_std_aero, std_dynamic_n
    )
    return ModelLoads(total, static, vertical, longitudinal, lateral, aero, std)


def model_load_std(
    static_vertical_n: Any,
    transfer_n: Any,
    aero_n: Any,
    rel_std_static: float,
    rel_std_transfer: float,
    rel_std_aero: float,
    std_dynamic_n: float,
) -> Any:
    """1-sigma of :func:`model_corner_loads` from its three error groups (static plus vertical, the
    longitudinal plus lateral transfers, aero), any equal shapes ((N, 4) or one (4,) row) or one
    corner's floats (the live per-sample path), N.

    Independent relative errors added in quadrature; the dynamic floor covers the road inputs.
    """
    # squares summed in place (the arrays are this function's own products; a float rebinds)
    s = rel_std_static * static_vertical_n
    s *= s
    r = rel_std_transfer * transfer_n
    r *= r
    s += r
    a = rel_std_aero * aero_n
    a *= a
    s += a
    s += std_dynamic_n**2
    return sqrt(s)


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
        offset_source: how the static reading was found: "window", "given" or "aero_fit".
        aero_fit: the joint offset / aero fit over the session when ``offset_source`` is
            ``"aero_fit"`` (offline; None on the causal path and otherwise).
    """

    total_n: F64
    std_n: F64
    wheel_travel_m: F64
    wheel_velocity_mps: F64
    damper_velocity_mps: F64
    static_damper_travel_m: F64
    offset_source: str
    aero_fit: AeroFit | None = None


def standstill_mask(
    speed_mps: npt.ArrayLike,
    specific_force: npt.ArrayLike,
    speed_max_mps: float = 0.3,
    accel_tol_mps2: float = STANDSTILL_ACCEL_TOL_MPS2,
) -> npt.NDArray[np.bool_]:
    """(N,) True where the car stands still and level enough to read the static potentiometer offsets."""
    v = np.asarray(speed_mps, np.float64)
    f = np.asarray(specific_force, np.float64)
    return np.asarray(is_standstill(v, np.linalg.norm(f, axis=1), speed_max_mps, accel_tol_mps2), bool)


def is_standstill(
    speed_mps: Any, specific_force_norm: Any, speed_max_mps: float, accel_tol_mps2: float = STANDSTILL_ACCEL_TOL_MPS2
) -> Any:
    """:func:`standstill_mask` for plain floats (a bool) or equal-shaped arrays, from the speed, m/s,
    and the norm of the specific force, m/s^2: slower than ``speed_max_mps`` and within
    ``accel_tol_mps2`` of gravity. Operators only (no numpy call on one sample)."""
    return (abs(speed_mps) < speed_max_mps) & (abs(specific_force_norm - G) < accel_tol_mps2)


def aero_drag(speed_mps: Any, drag_area_m2: float, air_density_kg_m3: float) -> Any:
    """Drag ``D = 0.5 rho CdA v^2``, N, for a float or an array of speeds, m/s (air assumed still)."""
    return 0.5 * air_density_kg_m3 * drag_area_m2 * (speed_mps * speed_mps)


def drag_pitch_transfer(drag_n: Any, drag_height_m: float, wheelbase_m: float) -> Any:
    """Axle load the drag moves from the front to the rear axle, ``D h_d / L``, N (float or array).

    Moments about the rear contact line: the drag ``D`` acting rearward at ``h_d`` above the road
    pitches the car nose up by ``D h_d``, taken by a load pair a wheelbase apart (the tyres' own
    longitudinal force acts at the road and adds none about that line beyond ``m f_x h``).
    """
    return drag_n * (drag_height_m / wheelbase_m)


def rate_cutoff_hz(fs_hz: float, cutoff_hz: float) -> float:
    """Low-pass cut-off of the travel rates at sample rate ``fs_hz``: ``cutoff_hz``, at most 0.4 fs (the
    bilinear design stays well-conditioned and the filter still removes the band next to Nyquist)."""
    return min(float(cutoff_hz), 0.4 * float(fs_hz))


class CausalRates:
    """Causal wheel-travel rate and acceleration: the low-pass of :func:`zero_phase_rates` run forwards
    only, then backward differences.

    ``y = LP(x)`` (2nd-order Butterworth at ``cutoff_hz``, one section in direct form II transposed,
    started at rest on the first value), ``v_n = (y_n - y_{n-1}) / (t_n - t_{n-1})``,
    ``a_n = (v_n - v_{n-1}) / (t_n - t_{n-1})``; ``v`` is 0 on the first sample and ``a`` on the first two
    (after construction or :meth:`reset`), where no difference exists yet. :meth:`update` takes chunks of
    any length (a stream cut into chunks gives the whole stream's result); :meth:`step` is the same
    recursion for one sample of plain floats (the live node's 1 kHz path, where numpy's per-call cost
    would dominate); one instance runs one of the two.
    """

    def __init__(self, fs_hz: float, cutoff_hz: float, width: int = 4) -> None:
        if not 0.0 < cutoff_hz < 0.5 * fs_hz:
            raise ChassisModelError(f"cutoff_hz {cutoff_hz} must lie in (0, {0.5 * fs_hz})")
        self.fs_hz, self.cutoff_hz = float(fs_hz), float(cutoff_hz)
        self.sos = butter2_lowpass_sos(cutoff_hz, fs_hz)
        self._zi_unit = sos_step_state(self.sos)  # (1, 2)
        b0, b1, b2, _, a1, a2 = (float(c) for c in self.sos[0])
        self._coef = (b0, b1, b2, a1, a2)
        self.width = width
        self.reset()

    def reset(self) -> None:
        """Forget the state (a gap or a time jump): the next sample starts the filter again."""
        self._z: list[list[float]] = [[], []]  # the two state rows [z0 per channel, z1 per channel]
        self._y: list[float] = []
        self._v: list[float] = []
        self._t = 0.0
        self._n = 0

    def update(self, t_s: npt.ArrayLike, x: npt.ArrayLike) -> tuple[F64, F64]:
        """Feed (M,) increasing times, s, and (M, width) values; return (rate, acceleration), (M, width)."""
        t = np.atleast_1d(np.asarray(t_s, np.float64))
        v_in = np.asarray(x, np.float64).reshape(t.size, self.width)
        m = t.size
        if m == 0:
            return np.zeros((0, self.width)), np.zeros((0, self.width))
        if self._n == 0:
            zi = self._zi_unit[:, :, None] * v_in[0][None, None, :]
        else:
            zi = np.asarray(self._z, np.float64)[None]  # (1, 2, width)
        from scipy.signal import sosfilt  # imported here: node start-up time (scipy.signal is slow to import)

        y, zf = sosfilt(self.sos, v_in, axis=0, zi=zi)
        first = self._n == 0
        prev_t = np.concatenate([[t[0] - 1.0 if first else self._t], t[:-1]])
        dt = t - prev_t
        if np.any(dt <= 0):
            raise ChassisModelError("CausalRates: time must increase")
        prev_y = np.concatenate([y[:1] if first else np.asarray(self._y)[None], y[:-1]])
        v = (y - prev_y) / dt[:, None]
        if first:
            v[0] = 0.0
        prev_v = np.concatenate([np.zeros((1, self.width)) if first else np.asarray(self._v)[None], v[:-1]])
        a = (v - prev_v) / dt[:, None]
        a[: max(0, 2 - self._n)] = 0.0
        self._z = zf[0].tolist()
        self._y, self._v, self._t = y[-1].tolist(), v[-1].tolist(), float(t[-1])
        self._n += m
        return np.asarray(v), np.asarray(a)

    def step(self, t: float, x: list[float]) -> tuple[list[float], list[float]]:
        """One sample of :meth:`update` in plain floats: ``x`` (width,) values at time ``t``, s."""
        b0, b1, b2, a1, a2 = self._coef
        n = self._n
        if n == 0:
            u0, u1 = (float(c) for c in self._zi_unit[0])
            self._z = [[u0 * c for c in x], [u1 * c for c in x]]
        elif not t > self._t:
            raise ChassisModelError("CausalRates: time must increase")
        z0, z1 = self._z
        if len(x) != len(z0):
            raise ChassisModelError(f"CausalRates: {len(z0)} channels expected, got {len(x)}")
        y_prev, v_prev = self._y, self._v
        dt = t - self._t
        ys: list[float] = []
        v: list[float] = []
        a: list[float] = []
        for k, c in enumerate(x):  # DF-II-T, as scipy.signal.sosfilt evaluates it, then the differences
            y = b0 * c + z0[k]
            z0[k] = b1 * c - a1 * y + z1[k]
            z1[k] = b2 * c - a2 * y
            ys.append(y)
            vk = (y - y_prev[k]) / dt if n else 0.0
            v.append(vk)
            a.append((vk - v_prev[k]) / dt if n >= 2 else 0.0)
        self._y, self._v, self._t, self._n = ys, v, t, n + 1
        return v, a


def zero_phase_rates(t_s: F64, x: F64, cutoff_hz: float) -> tuple[F64, F64]:
    """Zero-phase twin of :class:`CausalRates`, for a whole session: the same low-pass section run
    forwards and backwards (``sosfiltfilt``), then the central differences that the causal backward
    ones are delayed copies of: ``v`` by ``np.gradient`` (``(y_{n+1} - y_{n-1}) / 2 dt``), ``a`` by the
    compact second difference ``(y_{n+1} - 2 y_n + y_{n-1}) / dt^2`` (on a non-uniform grid
    ``2 [(y_{n+1} - y_n) / h_1 - (y_n - y_{n-1}) / h_0] / (h_0 + h_1)``), which is the causal ``a`` one
    sample earlier. The compact stencil keeps the wheel-hop band (gain 0.93 at 30 Hz and 200 Hz, where
    the gradient of the gradient has 0.74): at 60 Hz cut-off it gave the lowest potentiometer-load error
    against the simulator's truth (bench_chassis_accuracy; 50 Hz or 70 Hz: 3 % more). NaN-tolerant: gaps
    are bridged linearly for the filter and stay NaN. Irregular stamps (steps more than 20 % off the
    median) are filtered on a uniform grid at the median step, segment by segment between gaps
    (:func:`~suspension_analysis.chassis._uniform.on_uniform_grid`).

    Args:
        t_s: (N,) times, s, nearly uniform. x: (N, K) values. cutoff_hz: low-pass cut-off, Hz, below
            half the sample rate (see :func:`rate_cutoff_hz`).

    Returns:
        (rate, acceleration), each (N, K); the acceleration's first and last rows repeat their neighbours.
    """
    n = t_s.size
    if n < 2:
        return np.zeros_like(x), np.zeros_like(x)
    filled = x.copy()
    bad = ~np.isfinite(filled)
    if bad.any():
        idx = np.arange(n)
        for c in range(x.shape[1]):  # per column, not per sample
            good = ~bad[:, c]
            filled[:, c] = np.interp(idx, idx[good], x[good, c]) if good.any() else 0.0
    dt = float(np.median(np.diff(t_s)))
    if is_uniform(t_s, dt):
        v, a = _uniform_rates(t_s, filled, cutoff_hz, dt)
    else:  # a logger's jitter or dropped samples: the same filter on a uniform grid (chassis._uniform)
        v = on_uniform_grid(t_s, filled, dt, lambda tu, xu, step: _uniform_rates(tu, xu, cutoff_hz, step)[0])
        a = on_uniform_grid(t_s, filled, dt, lambda tu, xu, step: _uniform_rates(tu, xu, cutoff_hz, step)[1])
    v[bad] = np.nan
    a[bad] = np.nan
    return np.asarray(v), np.asarray(a)


def _uniform_rates(t_s: F64, filled: F64, cutoff_hz: float, dt: float) -> tuple[F64, F64]:
    """:func:`zero_phase_rates` of finite (N, K) ``filled`` sampled every ``dt`` s."""
    n = t_s.size
    if n < 2:
        return np.zeros_like(filled), np.zeros_like(filled)
    if n > 9:  # sosfiltfilt's padding needs 3 (2 sections + 1) samples
        from scipy.signal import sosfiltfilt  # imported here: keeps the live nodes' start-up short

        filled = sosfiltfilt(butter2_lowpass_sos(cutoff_hz, 1.0 / dt), filled, axis=0)
    v = np.gradient(filled, t_s, axis=0)
    a = np.zeros_like(filled)
    if n >= 3:
        h = np.diff(t_s)[:, None]
        slope = np.diff(filled, axis=0) / h
        a[1:-1] = 2.0 * (slope[1:] - slope[:-1]) / (h[1:] + h[:-1])
        a[0], a[-1] = a[1], a[-2]
    return v, a


def hold_missing(x: F64, last: F64) -> F64:
    """(M, K) copy of ``x`` with each NaN replaced by the last finite value of its column before it
    (``last`` (K,) before the first row): the rate filters' input through a gap, where an offset-free
    reading is still the best guess of the travel."""
    good = np.isfinite(x)
    m = x.shape[0]
    out = np.empty_like(x)
    for k in range(x.shape[1]):  # per column, vectorised over the rows
        idx = np.where(good[:, k], np.arange(m), -1)
        np.maximum.accumulate(idx, out=idx)
        out[:, k] = np.where(idx >= 0, x[np.maximum(idx, 0), k], last[k])
    return out


def offset_jacobian(
    motion_ratio: F64,
    wheel_rate_n_per_m: F64,
    track_m: tuple[float, float],
    arb_roll_stiffness_nm_per_rad: tuple[float, float] = (0.0, 0.0),
) -> F64:
    """(4, 4) ``J`` with ``Fz(offsets) = Fz(0) - J offsets`` for :func:`suspension_loads`: the loads are
    affine in the damper offsets (wheel travel ``(x_d - x_0) MR``), through the wheel rate and the
    anti-roll-bar pair of each axle."""
    mr = np.asarray(motion_ratio, np.float64)
    jac = np.diag(np.asarray(wheel_rate_n_per_m, np.float64) * mr)
    for k, (i, j) in enumerate(((0, 1), (2, 3))):
        c = arb_roll_stiffness_nm_per_rad[k] / track_m[k] ** 2
        jac[i, i] += c * mr[i]
        jac[i, j] -= c * mr[j]
        jac[j, i] -= c * mr[i]
        jac[j, j] += c * mr[j]
    return jac


@dataclass
class FitRows:
    """Per-sample inputs of the joint offset / aero fit (:mod:`~suspension_analysis.chassis.aero_fit`).

    Attributes:
        model_n: (N, 4) model loads without aero (zero CzA, drag acting at the road), N
            (:func:`no_aero_loads`). model_std_n: (N, 4) their 1-sigma, N (row weights 1/sigma^2).
        q_pa: (N,) dynamic pressure ``rho v^2 / 2``, Pa. drag_n: (N,) drag, N.
        roll_moment_nm: (N,) ``m h f_y``, N m (the lateral transfer the model splits between the axles).
        systematic: optional (N, 4) model load groups with their relative 1-sigma, whose errors last the
            whole session (static plus vertical, transfers: :func:`model_load_std`'s groups); the
            offline fit's σ include what they do to it.
    """

    model_n: F64
    model_std_n: F64
    q_pa: F64
    drag_n: F64
    roll_moment_nm: F64
    systematic: tuple[tuple[F64, float], ...] = ()


def no_aero_loads(
    total_n: Any,
    static_vertical_n: Any,
    transfer_n: Any,
    aero_n: Any,
    drag_n: Any,
    drag_height_m: float,
    wheelbase_m: float,
    std_kw: dict[str, float],
    pitch_sign: Any = REAR - FRONT,
) -> tuple[Any, Any]:
    """Model loads without aero and drag pitch and their 1-sigma without the aero group (the part of
    :func:`model_corner_loads` the joint fit does not fit), shaped like ``total_n`` ((N, 4) or (4,)), N:
    ``total - aero - (D h_d / L) (R - F) / 2`` (:func:`drag_pitch_transfer`), from the model's groups
    (static plus vertical, transfers, aero) and the drag ``drag_n`` ((N,) or a float), N;
    ``std_kw`` the 1-sigma keywords of :func:`model_load_std`. One corner's floats (the live per-sample
    path) with ``pitch_sign`` that corner's element of ``R - F`` (-1 front, +1 rear)."""
    dp = 0.5 * drag_pitch_transfer(drag_n, drag_height_m, wheelbase_m)
    if isinstance(dp, np.ndarray):
        dp = dp[..., None]  # one transfer per row, for the four corners
    total = total_n - aero_n - dp * pitch_sign
    std = model_load_std(static_vertical_n, transfer_n, 0.0, **std_kw)
    return total, std


def measured_downforce(pot_n: F64, rows: FitRows, drag_height_m: float, wheelbase_m: float) -> F64:
    """(N, 2) front, rear axle downforce the potentiometers see, N: per axle the potentiometer loads less
    the no-aero model (:class:`FitRows`), with the drag's pitch transfer ``D h_d / L`` put back (it moves
    load off the front axle onto the rear, and is not downforce). NaN where a reading is missing."""
    d = pot_n - rows.model_n
    dp = np.asarray(drag_pitch_transfer(rows.drag_n, drag_height_m, wheelbase_m))
    return np.column_stack([d[:, 0] + d[:, 1] + dp, d[:, 2] + d[:, 3] - dp])


def session_offsets(
    calibrate: npt.NDArray[np.bool_],
    damper_travel_m: F64,
    base_n: F64,
    jacobian: F64,
    calibration_samples: int,
    static_damper_travel_m: F64 | None = None,
    fit: AeroOffsetFit | None = None,
    rows: FitRows | None = None,
    sensor_systematic: tuple[tuple[F64, float], ...] = (),
) -> tuple[F64, str, AeroFit | None]:
    """Potentiometer offsets from a whole session (the smoothed estimate of :class:`OffsetCalibration`'s rule).

    The rule: ``static_damper_travel_m`` if given (``"given"``); else, with at least
    ``calibration_samples`` complete calibration samples (``calibrate``, e.g. standstill rows), the
    median reading over all of them (``"window"``); else the joint least-squares fit of the offsets with
    the aero coefficients over the complete rows (``"aero_fit"``, :mod:`aero_fit`; ``fit`` a fresh
    :class:`AeroOffsetFit`, ``rows`` its inputs, ``sensor_systematic`` the potentiometer-side systematic
    errors for its σ: see :func:`~suspension_analysis.chassis.aero_fit.fit_summary`).

    Args:
        calibrate: (N,) rows that may calibrate (only complete rows count).
        damper_travel_m: (N, 4) readings (NaN = missing). base_n: (N, 4) potentiometer loads with zero
            offsets, N. jacobian: (4, 4) of :func:`offset_jacobian`.

    Returns:
        ((4,) offsets, m (NaN when nothing is known), source, the fit's result or None).
    """
    if static_damper_travel_m is not None:
        return np.asarray(static_damper_travel_m, np.float64).copy(), "given", None
    complete = np.all(np.isfinite(damper_travel_m), axis=1)
    cal = calibrate & complete
    if int(cal.sum()) >= calibration_samples:
        return np.asarray(np.median(damper_travel_m[cal], axis=0), np.float64), "window", None
    if not complete.any() or fit is None or rows is None:
        return np.full(4, np.nan), "aero_fit", None
    y = base_n - rows.model_n
    w = 1.0 / np.square(rows.model_std_n)
    fit.update(complete, y, w, rows.q_pa, rows.drag_n, rows.roll_moment_nm)
    result = fit_summary(
        fit, complete, y, w, rows.q_pa, rows.drag_n, rows.roll_moment_nm, rows.systematic, sensor_systematic
    )
    return result.offsets_m, "aero_fit", result


class OffsetCalibration:
    """The potentiometer-offset rule, causal: what is known of the offsets at each sample.

    ``static_damper_travel_m`` if given; else the median reading over the first ``calibration_samples``
    complete calibration samples (standstill), from that sample on; before it, once ``fit_samples``
    complete rows have been seen, the running joint fit of the offsets and the aero coefficients
    (:class:`~suspension_analysis.chassis.aero_fit.AeroOffsetFit`, recursive least squares over the
    rows so far; the causal form of :func:`session_offsets`); before that, NaN (the model alone). The
    live estimator and the offline causal path both run this, :meth:`update` on arrays and :meth:`step`
    on one sample.
    """

    def __init__(
        self,
        jacobian: F64,
        calibration_samples: int,
        fit_samples: int,
        static_damper_travel_m: F64 | None = None,
        fit: AeroOffsetFit | None = None,
    ) -> None:
        if calibration_samples < 1 or fit_samples < 1:
            raise ChassisModelError("calibration_samples and fit_samples must be >= 1")
        self.jacobian = np.asarray(jacobian, np.float64)
        self.calibration_samples = int(calibration_samples)
        self.fit_samples = int(fit_samples)
        self.fit = fit
        self.static: F64 | None = None if static_damper_travel_m is None else np.asarray(
            static_damper_travel_m, np.float64
        ).copy()
        self._cal: list[F64] = []
        self._theta: F64 | None = None
        self._var = np.full(4, np.nan)

    @property
    def source(self) -> str:
        """``"static"`` (given or a standstill), ``"aero_fit"`` or ``"none"`` yet."""
        if self.static is not None:
            return "static"
        return "aero_fit" if self.fit is not None and self.fit.rows >= self.fit_samples else "none"

    @property
    def offsets_m(self) -> F64:
        """(4,) offsets now, m (NaN while :attr:`source` is ``"none"``)."""
        if self.static is not None:
            return self.static.copy()
        if self.source == "none" or self._theta is None or self.fit is None:
            return np.full(4, np.nan)
        return self.fit.offsets_m(self._theta)

    def update(
        self, calibrate: npt.NDArray[np.bool_], damper_travel_m: F64, base_n: F64, rows: FitRows | None
    ) -> tuple[F64, npt.NDArray[np.bool_], F64]:
        """Offsets of M rows: ``calibrate`` (M,), readings (M, 4), zero-offset potentiometer loads
        (M, 4), the fit's inputs. Returns ((M, 4) offsets, m, NaN where unknown; (M,) rows on fitted
        offsets; (M, 4) variance of the offsets' load, N^2 (0 on static offsets))."""
        xd = np.asarray(damper_travel_m, np.float64)
        m = xd.shape[0]
        complete = np.all(np.isfinite(xd), axis=1)
        if self.static is not None:
            return np.broadcast_to(self.static, (m, 4)).copy(), np.zeros(m, bool), np.zeros((m, 4))
        cal_rows = np.flatnonzero(np.asarray(calibrate, bool) & complete)
        need = self.calibration_samples - len(self._cal)
        done = m  # first row on the standstill offsets
        if cal_rows.size >= need:
            done = int(cal_rows[need - 1])
            self._cal.extend(xd[cal_rows[:need]])
        else:
            self._cal.extend(xd[cal_rows])
        out = np.full((m, 4), np.nan)
        var = np.zeros((m, 4))
        fitted = np.zeros(m, bool)
        if done and self.fit is not None and rows is not None:
            before = self.fit.rows
            theta, v = self.fit.update(
                complete[:done],
                base_n[:done] - rows.model_n[:done],
                1.0 / np.square(rows.model_std_n[:done]),
                rows.q_pa[:done],
                rows.drag_n[:done],
                rows.roll_moment_nm[:done],
            )
            counts = before + np.cumsum(complete[:done])
            ok = counts >= self.fit_samples
            out[:done][ok] = self.fit.offsets_m(theta[ok])
            var[:done] = v
            fitted[:done] = True
            self._theta, self._var = theta[-1].copy(), v[-1].copy()
        elif done:
            fitted[:done] = True
        if done < m:
            self.static = np.asarray(np.median(np.asarray(self._cal), axis=0), np.float64)
            self._cal = []
            out[done:] = self.static
        return out, fitted, var

    def step(
        self, calibrate: bool, damper_travel_m: F64, base_n: F64, rows: FitRows | None
    ) -> tuple[F64, bool, F64]:
        """One row of :meth:`update` (``rows`` with (1, 4) and (1,) fields): ((4,) offsets, on fitted
        offsets, (4,) offset-load variance)."""
        if self.static is not None:
            return self.static, False, np.zeros(4)
        complete = bool(np.isfinite(damper_travel_m).all())
        if calibrate and complete:
            self._cal.append(np.asarray(damper_travel_m, np.float64))
            if len(self._cal) >= self.calibration_samples:
                self.static = np.asarray(np.median(np.asarray(self._cal), axis=0), np.float64)
                self._cal = []
                return self.static, False, np.zeros(4)
        if self.fit is None or rows is None:
            return np.full(4, np.nan), True, np.zeros(4)
        theta, v = self.fit.step(
            complete,
            base_n - rows.model_n[0],
            1.0 / np.square(rows.model_std_n[0]),
            float(rows.q_pa[0]),
            float(rows.drag_n[0]),
            float(rows.roll_moment_nm[0]),
        )
        self._theta, self._var = theta, v
        return self.offsets_m, True, v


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
    wheel_travel_m: Any,
    motion_ratio: Any,
    wheel_rate_n_per_m: Any,
    travel_noise_std_m: float,
    rel_std_rate: float,
    std_damper_n: float,
    offset_var_n2: Any = 0.0,
) -> Any:
    """1-sigma of potentiometer loads, shaped like ``wheel_travel_m`` ((N, 4) or one (4,) row, or one
    corner's floats), N: noise through the wheel rate, rate error, damper friction, and ``offset_var_n2``
    (broadcast to it, N^2), the variance the offsets add (fitted offsets:
    :mod:`~suspension_analysis.chassis.aero_fit`), all in quadrature."""
    kw = wheel_rate_n_per_m
    noise = kw * motion_ratio * travel_noise_std_m
    rate = rel_std_rate * kw * wheel_travel_m
    return sqrt(noise * noise + rate * rate + std_damper_n**2 + offset_var_n2)


def offset_loads(
    base_n: F64,
    offsets_m: F64,
    damper_travel_m: F64,
    jacobian: F64,
    motion_ratio: F64,
    wheel_rate_n_per_m: F64,
    travel_noise_std_m: float,
    rel_std_rate: float,
    std_damper_n: float,
    offset_var_n2: F64 | float = 0.0,
) -> tuple[F64, F64, F64]:
    """Potentiometer loads at given offsets: ``Fz = Fz(0) - J x_0``, their 1-sigma
    (:func:`potentiometer_std`, NaN where the load is) and the wheel travel ``(x_d - x_0) MR``
    (:func:`offset_corner_loads` on the offsets' load ``J x_0``).

    Args:
        base_n: zero-offset loads of :func:`suspension_loads` (NaN where a reading is missing), (N, 4)
            or one (4,) row. offsets_m: damper offsets, m, (N, 4) or (4,) (NaN = unknown).
        damper_travel_m: readings, m, like ``base_n``. jacobian: (4, 4) of :func:`offset_jacobian`.
        motion_ratio, wheel_rate_n_per_m: (4,). travel_noise_std_m, rel_std_rate, std_damper_n,
            offset_var_n2: see :func:`potentiometer_std`.

    Returns:
        (loads, N; 1-sigma, N; wheel travel, m), each shaped like ``base_n``.
    """
    total, std, xw = offset_corner_loads(
        base_n, offsets_m @ jacobian.T, damper_travel_m, offsets_m, motion_ratio, wheel_rate_n_per_m,
        travel_noise_std_m, rel_std_rate, std_damper_n, offset_var_n2,
    )  # fmt: skip
    return np.asarray(total), np.asarray(std), np.asarray(xw)


def offset_corner_loads(
    base_n: Any,
    offset_load_n: Any,
    damper_travel_m: Any,
    offsets_m: Any,
    motion_ratio: Any,
    wheel_rate_n_per_m: Any,
    travel_noise_std_m: float,
    rel_std_rate: float,
    std_damper_n: float,
    offset_var_n2: Any = 0.0,
) -> tuple[Any, Any, Any]:
    """The elementwise part of :func:`offset_loads`, on equal-shaped arrays or one corner's floats (the
    live per-sample path): ``Fz = Fz(0) - (J x_0)``, its 1-sigma (NaN where the load is) and the wheel
    travel ``(x_d - x_0) MR``, from the zero-offset load ``base_n`` and the offsets' load
    ``offset_load_n`` = ``J x_0``, N."""
    total = base_n - offset_load_n
    xw = (damper_travel_m - offsets_m) * motion_ratio
    std = potentiometer_std(
        xw, motion_ratio, wheel_rate_n_per_m, travel_noise_std_m, rel_std_rate, std_damper_n, offset_var_n2
    )
    return total, where(isfinite(total), std, math.nan), xw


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
    fit_rows: FitRows | None = None,
    rate_cutoff: float = 60.0,
    unsprung_height_m: npt.ArrayLike | None = None,
    specific_force_xy: npt.ArrayLike | None = None,
    wheelbase_m: float = 0.0,
    travel_noise_std_m: float = 3e-5,
    rel_std_rate: float = 0.02,
    std_damper_n: float = 40.0,
    *,
    causal: bool = False,
    calibration_samples: int = 100,
    fit_after_s: float = 2.0,
    aero_fit: AeroOffsetFit | None = None,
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

    The rates ``x_w'``, ``x_w''`` are those of the raw readings (an offset has no rate): zero-phase
    (:func:`zero_phase_rates`) or, with ``causal``, the live estimator's :class:`CausalRates` (a missing
    reading holding the last). The static offsets (the damper readings at static load) follow one rule
    (:func:`session_offsets`; with ``causal`` :class:`OffsetCalibration`, sample by sample as the live
    estimator finds them): ``static_damper_travel_m`` if given, else the median over the ``calibration``
    samples (standstill, see :func:`standstill_mask`) when there are ``calibration_samples`` of them, else
    the joint fit of the offsets with the aero coefficients (``aero_fit``, a fresh
    :class:`~suspension_analysis.chassis.aero_fit.AeroOffsetFit`, over ``fit_rows``; causal: the running
    fit, after ``fit_after_s``), whose covariance adds to the standard deviation.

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
        fit_rows: the joint fit's inputs (:class:`FitRows`) for the fallback offsets.
        rate_cutoff: low-pass cut-off of the travel rates, Hz (at most 0.4 fs, :func:`rate_cutoff_hz`).
        travel_noise_std_m, rel_std_rate, std_damper_n: 1-sigma of the potentiometer noise (damper), of
            the wheel rate (relative), and of damper friction / unmodelled damping, N.
        causal: the live estimator's causal rates and offsets instead of the zero-phase, whole-session ones.
        calibration_samples: complete calibration samples needed for standstill offsets.
        fit_after_s: causal only: complete samples, in s, before the fitted offsets are used.
        aero_fit: the fit the fallback runs (with ``fit_rows``).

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
    mask = np.zeros(n, bool)
    if calibration is not None:
        mask = np.asarray(calibration, bool)
        if mask.shape != (n,):
            raise ChassisModelError(f"calibration mask has shape {mask.shape}, expected ({n},)")
    x_given = (
        None
        if static_damper_travel_m is None
        else as_array("static_damper_travel_m", static_damper_travel_m, (4,))
    )
    fs = 1.0 / float(np.median(np.diff(t))) if n > 1 else 1.0
    cutoff = rate_cutoff_hz(fs, rate_cutoff)
    if causal:
        vw, aw = CausalRates(fs, cutoff, 4).update(t, hold_missing(xd, np.zeros(4)) * mr[None, :])
    else:
        vw, aw = zero_phase_rates(t, xd * mr[None, :], cutoff)
    xd_vel = vw / mr[None, :]

    damping = (
        None
        if wheel_damping_n_s_per_m is None
        else as_array("wheel_damping_n_s_per_m", wheel_damping_n_s_per_m, (4,))
    )
    h_u = None if unsprung_height_m is None else as_array("unsprung_height_m", unsprung_height_m, (4,))
    f_xy = None if specific_force_xy is None else as_array("specific_force_xy", specific_force_xy, (n, 2))
    # Zero-offset loads; NaN where a reading is missing, and through the anti-roll bar on its axle.
    base = suspension_loads(
        xd * mr[None, :],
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
    jac = offset_jacobian(mr, kw, track_m, arb_roll_stiffness_nm_per_rad)
    if fit_rows is None or aero_fit is None:
        calibrated = int((mask & np.all(np.isfinite(xd), axis=1)).sum()) >= calibration_samples
        if x_given is None and (causal or not calibrated):
            raise ChassisModelError("potentiometer loads need a calibration window, static travel or a fit")
    result: AeroFit | None = None
    if causal:
        rule = OffsetCalibration(
            jac, calibration_samples, max(1, int(round(fit_after_s * fs))), x_given, aero_fit
        )
        x0, _, extra = rule.update(mask, xd, base, fit_rows)
        source = "given" if x_given is not None else "window" if rule.source == "static" else "aero_fit"
        x0_last = rule.offsets_m
    else:
        # A wheel-rate (or potentiometer-scale) error scales the spring load from static, on each axle
        # independently: a systematic spread of the fitted aero (the potentiometer σ carry it already).
        spring = (xd - np.nanmedian(xd, axis=0)) @ jac.T if np.isfinite(xd).any() else np.zeros((n, 4))
        x0_last, source, result = session_offsets(
            mask, xd, base, jac, calibration_samples, x_given, aero_fit, fit_rows,
            tuple((spring * ax[None, :], rel_std_rate) for ax in (FRONT, REAR)),
        )  # fmt: skip
        x0 = np.broadcast_to(x0_last, (n, 4))
        extra = np.zeros((n, 4)) if result is None else np.broadcast_to(result.offset_load_var_n2, (n, 4))
    total, std, xw = offset_loads(
        base, x0, xd, jac, mr, kw, travel_noise_std_m, rel_std_rate, std_damper_n, extra
    )
    return PotentiometerLoads(total, std, xw, vw, xd_vel, np.asarray(x0_last, np.float64), source, result)


SHARED_CORRELATION_MAX = 0.9
"""Largest correlation :func:`fuse_loads` lets the shared error reach (keeps the 2x2 covariance positive
definite where the potentiometer σ is small)."""


def shared_load_var(std_dynamic_n: float, road_loss_fraction: float) -> float:
    """Covariance of the model's and the potentiometers' load errors, N^2.

    Both miss the same load: the road input through the unsprung masses. The model sees none of it
    (its dynamic floor ``std_dynamic_n``), the potentiometer force balance loses a fraction ``b`` of it
    (the travel rates' low-pass and the sampled wheel acceleration attenuate the fast part of the
    damper and unsprung-inertia forces). With the model error ``-D + e_m`` and the potentiometer error
    ``-b D + e_p`` (``e_m``, ``e_p`` independent of ``D``), ``cov = b var(D) = b std_dynamic_n^2``.
    """
    return float(road_loss_fraction) * float(std_dynamic_n) ** 2


def fuse_loads(
    model_n: npt.ArrayLike,
    model_std_n: npt.ArrayLike,
    pot_n: npt.ArrayLike | None,
    pot_std_n: npt.ArrayLike | None,
    shared_var_n2: float = 0.0,
) -> tuple[F64, F64]:
    """Minimum-variance fusion of two (N, 4) estimates whose errors share a covariance.

    With the variances ``a = s_m^2``, ``p = s_p^2`` and the covariance ``c`` (:func:`shared_load_var`),
    the best linear unbiased combination is ``F = F_m + w (F_p - F_m)``, ``w = (a - c) / (a + p - 2c)``,
    of variance ``(a p - c^2) / (a + p - 2c)``; ``c = 0`` is inverse-variance weighting. ``c`` is capped
    at :data:`SHARED_CORRELATION_MAX` ``s_m s_p``. Where the potentiometer value is missing (NaN or
    ``None``) the model is used alone.

    Args:
        model_n, model_std_n: (N, 4) model loads and 1-sigma, N. pot_n, pot_std_n: (N, 4) potentiometer
            loads and 1-sigma, N, or None. shared_var_n2: covariance of the two errors, N^2.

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
    fused, std = fuse_pair(fm, sm, fp, sp, shared_var_n2)
    return np.asarray(fused), np.asarray(std)


def fuse_pair(model_n: Any, model_std_n: Any, pot_n: Any, pot_std_n: Any, shared_var_n2: float) -> tuple[Any, Any]:
    """The equations of :func:`fuse_loads` (see there), unchecked, on equal-shaped arrays or one corner's
    floats (the live per-sample path): (fused, 1-sigma), the model alone where ``pot_n`` or
    ``pot_std_n`` is NaN or the potentiometer σ is not positive."""
    fm, sm, fp, sp = model_n, model_std_n, pot_n, pot_std_n
    ok = (abs(fp) < math.inf) & (sp > 0.0) & (sp < math.inf)  # both finite, σ > 0 (operators: floats or arrays)
    a = sm * sm
    sp1 = where(ok, sp, 1.0)
    p = sp1 * sp1
    c = minimum(shared_var_n2, SHARED_CORRELATION_MAX * sm * sp1)
    den = a + p - 2.0 * c  # (s_m - s_p)^2 + 2 (1 - rho) s_m s_p > 0
    w = where(ok, (a - c) / den, 0.0)
    fused = fm + w * (where(ok, fp, 0.0) - fm)
    var = where(ok, (a * p - c * c) / den, a)
    return fused, sqrt(var)
