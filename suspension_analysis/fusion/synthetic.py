"""Analytic closed-loop trajectory with exact truth and seeded sensor models (for tests and benches).

Not a vehicle simulator (that is :mod:`suspension_analysis.sim`): a smooth closed curve driven with a
prescribed speed profile, whose position, velocity, acceleration, attitude, body rates and specific
force are all closed-form functions of one phase variable, so they are exact derivatives of one
another. The only numerical step is the phase ``u(t)`` from ``du/dt = v(u) / |p'(u)|`` (DOP853 at
rtol 1e-12), which all quantities share.

Track: ``p(u) = sum_k (ax_k cos ku + bx_k sin ku, ay_k cos ku + by_k sin ku, az_k cos ku + bz_k sin ku)``.
Speed: ``sqrt(a_lat / kappa(u))`` clipped to [v_min, v_max], low-passed to a few harmonics (a Fourier
series again, so its derivative is exact) and rescaled to span [v_min, v_max] exactly.
Yaw = course over ground + an optional sideslip ``beta(u)``; roll and pitch are small periodic
functions of ``u``. Body rates from the Z-Y'-X'' Euler kinematics; specific force
``f = R^T (a + g e_up)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from suspension_analysis.fusion.attitude import euler_to_quaternion, rotation_matrices
from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.geodesy import Datum, enu_to_geodetic

FloatArray = NDArray[np.float64]

# Harmonic coefficients (m) of the default track: about 4.3 km, bends from 110 m radius to sweepers.
_DEFAULT_X = ((1, 650.0, 0.0), (2, 0.0, 90.0), (3, 30.0, 0.0))
_DEFAULT_Y = ((1, 0.0, 380.0), (2, 120.0, 0.0), (3, 0.0, -20.0))
_DEFAULT_Z = ((1, 4.0, 0.0), (2, 0.0, 3.0))


@dataclass(frozen=True)
class TrackSpec:
    """Closed track and driving profile of the synthetic trajectory.

    Attributes:
        speed_min_mps, speed_max_mps: range of the speed profile, m/s.
        lateral_accel_mps2: lateral acceleration setting the corner speeds ``sqrt(a / kappa)``, m/s^2.
        speed_harmonics: harmonics kept in the speed profile.
        roll_amp_rad, pitch_amp_rad: amplitudes of roll ``a sin(3u + 0.4)`` and pitch ``a cos(2u)``, rad.
        sideslip_amp_rad: amplitude of the sideslip ``beta = a sin(4u)`` (yaw = course + beta), rad.
        gravity_mps2: gravity used to form the specific force, m/s^2.
    """

    speed_min_mps: float = 20.0
    speed_max_mps: float = 80.0
    lateral_accel_mps2: float = 25.0
    speed_harmonics: int = 6
    roll_amp_rad: float = 0.03
    pitch_amp_rad: float = 0.015
    sideslip_amp_rad: float = 0.0
    gravity_mps2: float = 9.80665


@dataclass(frozen=True)
class Truth:
    """Exact states at stamps t (N,): ENU position/velocity/acceleration (N, 3), attitude quaternion
    (N, 4) xyzw body -> ENU, roll/pitch/yaw (N,), body rates (N, 3) rad/s, specific force (N, 3) m/s^2,
    lap count ``u / 2 pi`` (N,)."""

    t_s: FloatArray
    position_enu_m: FloatArray
    velocity_enu_mps: FloatArray
    accel_enu_mps2: FloatArray
    quaternion_xyzw: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray
    gyro_radps: FloatArray
    specific_force_mps2: FloatArray
    laps: FloatArray


def _curve(u: FloatArray, coefs: tuple[tuple[int, float, float], ...]) -> tuple[FloatArray, ...]:
    """Value and first two derivatives in u of ``sum a cos(ku) + b sin(ku)``."""
    y = np.zeros_like(u)
    d1 = np.zeros_like(u)
    d2 = np.zeros_like(u)
    for k, a, b in coefs:
        c, s = np.cos(k * u), np.sin(k * u)
        y += a * c + b * s
        d1 += k * (-a * s + b * c)
        d2 += -k * k * (a * c + b * s)
    return y, d1, d2


class SyntheticTrack:
    """Evaluates the analytic trajectory; :meth:`truth` samples it at any stamps."""

    def __init__(
        self,
        spec: TrackSpec | None = None,
        x_coefs: tuple[tuple[int, float, float], ...] = _DEFAULT_X,
        y_coefs: tuple[tuple[int, float, float], ...] = _DEFAULT_Y,
        z_coefs: tuple[tuple[int, float, float], ...] = _DEFAULT_Z,
    ) -> None:
        self.spec = spec or TrackSpec()
        self.coefs = (x_coefs, y_coefs, z_coefs)
        self.speed_coefs = self._speed_profile()

    def _speed_profile(self) -> tuple[tuple[int, float, float], ...]:
        """Fourier coefficients of the speed profile v(u) (see the module docstring)."""
        s = self.spec
        m = 4096
        u = np.asarray(np.arange(m) * (2.0 * np.pi / m), dtype=np.float64)
        _, d1, d2 = self._geometry(u)
        kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
        target = np.clip(
            np.sqrt(s.lateral_accel_mps2 / np.maximum(kappa, 1e-9)), s.speed_min_mps, s.speed_max_mps
        )
        spec = np.fft.rfft(target) / m
        coefs = [(k, 2.0 * spec[k].real, -2.0 * spec[k].imag) for k in range(1, s.speed_harmonics + 1)]
        v, _, _ = _curve(u, tuple(coefs))
        v += spec[0].real
        lo, hi = float(v.min()), float(v.max())
        scale = (s.speed_max_mps - s.speed_min_mps) / (hi - lo)
        self.speed_offset = float(s.speed_min_mps + (spec[0].real - lo) * scale)
        return tuple((k, a * scale, b * scale) for k, a, b in coefs)

    def _geometry(self, u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        parts = [_curve(u, c) for c in self.coefs]
        p = np.stack([q[0] for q in parts], axis=-1)
        d1 = np.stack([q[1] for q in parts], axis=-1)
        d2 = np.stack([q[2] for q in parts], axis=-1)
        return p, d1, d2

    def _speed(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        v, dv, _ = _curve(u, self.speed_coefs)
        return v + self.speed_offset, dv

    def _phase_rate(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """g(u) = du/dt = v(u) / |p'(u)| and dg/du."""
        _, d1, d2 = self._geometry(u)
        v, dv = self._speed(u)
        n = np.linalg.norm(d1, axis=-1)
        g = v / n
        dg = dv / n - v * np.sum(d1 * d2, axis=-1) / n**3
        return g, dg

    def lap_length_m(self) -> float:
        """Length of one lap (3-D arc length), m."""
        u = np.asarray(np.linspace(0.0, 2.0 * np.pi, 200001), dtype=np.float64)
        _, d1, _ = self._geometry(u)
        return float(np.trapezoid(np.linalg.norm(d1, axis=-1), u))

    def phase(self, t_s: FloatArray, t_end_s: float) -> FloatArray:
        """u(t) (N,) for stamps in [0, t_end_s] from the phase ODE."""

        def rhs(_t: float, y: FloatArray) -> FloatArray:
            return self._phase_rate(np.asarray(y))[0]

        sol = solve_ivp(
            rhs, (0.0, t_end_s), np.array([0.0]), method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True
        )
        if not sol.success:
            raise FusionError(f"synthetic phase integration failed: {sol.message}")
        return np.asarray(sol.sol(t_s)[0])

    def truth(self, t_s: FloatArray, t_end_s: float | None = None) -> Truth:
        """Exact trajectory at stamps ``t_s`` (N,) s (t = 0 at u = 0)."""
        t = np.asarray(t_s, dtype=np.float64)
        u = self.phase(t, float(t[-1]) if t_end_s is None else t_end_s)
        s = self.spec
        p, d1, d2 = self._geometry(u)
        g, dg = self._phase_rate(u)
        vel = d1 * g[:, None]
        acc = d2 * (g * g)[:, None] + d1 * (dg * g)[:, None]
        vh2 = vel[:, 0] ** 2 + vel[:, 1] ** 2
        course = np.arctan2(vel[:, 1], vel[:, 0])
        course_rate = (vel[:, 0] * acc[:, 1] - vel[:, 1] * acc[:, 0]) / vh2
        beta = s.sideslip_amp_rad * np.sin(4.0 * u)
        beta_rate = s.sideslip_amp_rad * 4.0 * np.cos(4.0 * u) * g
        yaw = np.unwrap(course) + beta
        yaw_rate = course_rate + beta_rate
        roll = s.roll_amp_rad * np.sin(3.0 * u + 0.4)
        roll_rate = s.roll_amp_rad * 3.0 * np.cos(3.0 * u + 0.4) * g
        pitch = s.pitch_amp_rad * np.cos(2.0 * u)
        pitch_rate = -s.pitch_amp_rad * 2.0 * np.sin(2.0 * u) * g
        # Z-Y'-X'' Euler kinematics: body rates from the Euler angle rates.
        sr, cr = np.sin(roll), np.cos(roll)
        sp, cp = np.sin(pitch), np.cos(pitch)
        omega = np.stack(
            [
                roll_rate - yaw_rate * sp,
                pitch_rate * cr + yaw_rate * sr * cp,
                -pitch_rate * sr + yaw_rate * cr * cp,
            ],
            axis=-1,
        )
        q = euler_to_quaternion(roll, pitch, yaw)
        rot = rotation_matrices(q)
        f = np.einsum("nji,nj->ni", rot, acc + np.array([0.0, 0.0, s.gravity_mps2]))
        return Truth(
            t, p, vel, acc, q, roll, pitch, (yaw + np.pi) % (2 * np.pi) - np.pi, omega, f, u / (2.0 * np.pi)
        )


@dataclass(frozen=True)
class SensorSpec:
    """Seeded sensor errors (1-sigma unless said otherwise; SI units).

    Attributes:
        imu_rate_hz, gps_rate_hz: sample rates.
        gyro_noise_radps, accel_noise_mps2: white noise per sample.
        gyro_bias_radps, accel_bias_mps2: constant bias per axis (drawn once with this sigma).
        gyro_bias_walk_radps_rts: random-walk density of the gyro bias, rad/s/sqrt(s).
        gps_noise_h_m, gps_noise_v_m: white GPS position noise.
        gps_bias_h_m, gps_bias_v_m, gps_bias_tau_s: first-order Gauss-Markov GPS bias (steady sigma, tau).
        gps_vel_noise_mps: white GPS velocity noise per axis.
        gps_latency_s: fixes are stamped this much later than their measurement time.
        outages: GPS outage windows ((start, end), ...) in s, no fix inside.
        datum: the ENU origin used to turn positions into WGS84.
    """

    imu_rate_hz: float = 200.0
    gps_rate_hz: float = 10.0
    gyro_noise_radps: float = 0.002
    accel_noise_mps2: float = 0.05
    gyro_bias_radps: float = 0.003
    accel_bias_mps2: float = 0.05
    gyro_bias_walk_radps_rts: float = 2e-5
    gps_noise_h_m: float = 0.5
    gps_noise_v_m: float = 1.0
    gps_bias_h_m: float = 0.15
    gps_bias_v_m: float = 0.3
    gps_bias_tau_s: float = 60.0
    gps_vel_noise_mps: float = 0.05
    gps_latency_s: float = 0.0
    outages: tuple[tuple[float, float], ...] = ()
    datum: Datum = Datum(47.2197, 14.7647, 680.0)


@dataclass(frozen=True)
class SyntheticSession:
    """Sensor arrays (as a bag would give them) plus the exact truth at the IMU and GPS times."""

    imu_t_s: FloatArray
    gyro_radps: FloatArray
    specific_force_mps2: FloatArray
    gps_t_s: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    alt_m: FloatArray
    gps_cov_m2: FloatArray
    gps_vel_enu_mps: FloatArray
    gps_vel_cov_m2ps2: FloatArray
    gps_enu_m: FloatArray
    truth_imu: Truth
    truth_gps: Truth
    sensors: SensorSpec


def simulate_session(
    duration_s: float,
    *,
    track: SyntheticTrack | None = None,
    sensors: SensorSpec | None = None,
    seed: int = 0,
) -> SyntheticSession:
    """Sample the synthetic trajectory with seeded IMU and GPS errors over ``duration_s`` s."""
    trk = track or SyntheticTrack()
    sen = sensors or SensorSpec()
    rng = np.random.default_rng(seed)
    t_imu = np.arange(0.0, duration_s, 1.0 / sen.imu_rate_hz)
    t_gps_true = np.arange(0.0, duration_s, 1.0 / sen.gps_rate_hz)
    keep = np.ones(t_gps_true.size, dtype=bool)
    for a, b in sen.outages:
        keep &= ~((t_gps_true >= a) & (t_gps_true < b))
    t_gps_true = t_gps_true[keep]
    tr_i = trk.truth(t_imu, duration_s)
    tr_g = trk.truth(t_gps_true, duration_s)
    n, m = t_imu.size, t_gps_true.size
    walk = np.cumsum(
        rng.normal(0.0, sen.gyro_bias_walk_radps_rts * np.sqrt(1.0 / sen.imu_rate_hz), (n, 3)), axis=0
    )
    gyro = (
        tr_i.gyro_radps
        + rng.normal(0.0, sen.gyro_bias_radps, 3)
        + walk
        + rng.normal(0.0, sen.gyro_noise_radps, (n, 3))
    )
    acc = (
        tr_i.specific_force_mps2
        + rng.normal(0.0, sen.accel_bias_mps2, 3)
        + rng.normal(0.0, sen.accel_noise_mps2, (n, 3))
    )
    # Gauss-Markov bias: b_{k+1} = phi b_k + sqrt(1 - phi^2) sigma w_k, at the (uniform) GPS rate.
    phi = np.exp(-1.0 / (sen.gps_rate_hz * sen.gps_bias_tau_s))
    sig_b = np.array([sen.gps_bias_h_m, sen.gps_bias_h_m, sen.gps_bias_v_m])
    n_all = int(np.ceil(duration_s * sen.gps_rate_hz)) + 1
    bias = np.empty((n_all, 3))
    bias[0] = rng.normal(0.0, sig_b)
    drive = rng.normal(0.0, 1.0, (n_all, 3)) * sig_b * np.sqrt(1.0 - phi**2)
    for k in range(1, n_all):
        bias[k] = phi * bias[k - 1] + drive[k]
    idx = np.round(t_gps_true * sen.gps_rate_hz).astype(int)
    sig_w = np.array([sen.gps_noise_h_m, sen.gps_noise_h_m, sen.gps_noise_v_m])
    p_gps = tr_g.position_enu_m + bias[idx] + rng.normal(0.0, 1.0, (m, 3)) * sig_w
    lat, lon, alt = enu_to_geodetic(p_gps, sen.datum)
    cov = np.broadcast_to(np.diag(sig_w**2 + sig_b**2), (m, 3, 3)).copy()
    vel = tr_g.velocity_enu_mps + rng.normal(0.0, sen.gps_vel_noise_mps, (m, 3))
    vcov = np.broadcast_to(np.eye(3) * sen.gps_vel_noise_mps**2, (m, 3, 3)).copy()
    return SyntheticSession(
        t_imu,
        gyro,
        acc,
        t_gps_true + sen.gps_latency_s,
        lat,
        lon,
        alt,
        cov,
        vel,
        vcov,
        p_gps,
        tr_i,
        tr_g,
        sen,
    )
