"""Sensor models: IMU, GPS fix, GPS velocity and suspension potentiometers. All seeded.

Each model takes truth sampled at its own instants and a ``numpy.random.Generator`` and returns the
measured values; no model keeps hidden state, so one seed reproduces a whole session.

Noise conventions: a white-noise density N (unit/sqrt(Hz)) sampled at fs gives a per-sample standard
deviation N sqrt(fs) (IEEE Std 952 angle/velocity random walk convention). A bias random walk of
density K (unit/sqrt(s)) grows by K sqrt(dt) per step. A first-order
Gauss-Markov process with standard deviation sigma and correlation time tau is
x_{k+1} = exp(-dt/tau) x_k + sigma sqrt(1 - exp(-2 dt/tau)) w_k; it is generated with
``scipy.signal.lfilter`` (one vectorised recursion, no Python loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import signal

from suspension_analysis.sim.errors import SimError

F64 = npt.NDArray[np.float64]


def gauss_markov(n: int, dt: float, sigma: float, tau: float, rng: np.random.Generator, dims: int = 1) -> F64:
    """(n, dims) stationary first-order Gauss-Markov noise (starts from its stationary distribution)."""
    if n == 0:
        return np.zeros((0, dims))
    phi = np.exp(-dt / tau)
    w = rng.standard_normal((n, dims)) * sigma * np.sqrt(1.0 - phi * phi)
    w[0] = rng.standard_normal(dims) * sigma
    return np.asarray(signal.lfilter([1.0], [1.0, -phi], w, axis=0), float)


def random_walk(n: int, dt: float, density: float, rng: np.random.Generator, dims: int = 3) -> F64:
    """(n, dims) random walk starting at 0 with increments density * sqrt(dt) * N(0, 1)."""
    steps = rng.standard_normal((n, dims)) * density * np.sqrt(dt)
    steps[0] = 0.0
    return np.cumsum(steps, axis=0)


@dataclass(frozen=True)
class ImuParams:
    """6-axis MEMS IMU (automotive/tactical grade, e.g. the ADIS1646x class), body frame.

    Attributes:
        rate_hz: sample rate, Hz.
        gyro_noise_density: rad/s/sqrt(Hz) (0.01 deg/s/sqrt(Hz)).
        accel_noise_density: m/s^2/sqrt(Hz) (about 0.3 mg/sqrt(Hz)).
        gyro_bias_sigma: turn-on bias standard deviation per axis, rad/s (0.1 deg/s).
        accel_bias_sigma: turn-on bias standard deviation per axis, m/s^2.
        gyro_bias_walk: bias random walk, rad/s/sqrt(s).
        accel_bias_walk: bias random walk, m/s^2/sqrt(s).
    """

    rate_hz: float = 200.0
    gyro_noise_density: float = 1.75e-4
    accel_noise_density: float = 3.0e-3
    gyro_bias_sigma: float = 1.75e-3
    accel_bias_sigma: float = 0.03
    gyro_bias_walk: float = 2.0e-5
    accel_bias_walk: float = 2.0e-4

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise SimError(f"ImuParams.rate_hz must be > 0, got {self.rate_hz}")
        for name in ("gyro_noise_density", "accel_noise_density", "gyro_bias_sigma", "accel_bias_sigma",
                     "gyro_bias_walk", "accel_bias_walk"):
            if getattr(self, name) < 0:
                raise SimError(f"ImuParams.{name} must be >= 0")

    @property
    def gyro_sigma(self) -> float:
        """Per-sample white-noise standard deviation of the gyro, rad/s."""
        return self.gyro_noise_density * float(np.sqrt(self.rate_hz))

    @property
    def accel_sigma(self) -> float:
        """Per-sample white-noise standard deviation of the accelerometer, m/s^2."""
        return self.accel_noise_density * float(np.sqrt(self.rate_hz))


def imu_measure(omega: F64, specific_force: F64, params: ImuParams,
                rng: np.random.Generator) -> tuple[F64, F64]:
    """(N, 3) gyro and accelerometer readings from truth (N, 3) body rates and specific force.

    reading = truth + turn-on bias + bias random walk + white noise.
    """
    n = len(omega)
    dt = 1.0 / params.rate_hz
    gyro = (omega + rng.standard_normal(3) * params.gyro_bias_sigma
            + random_walk(n, dt, params.gyro_bias_walk, rng)
            + rng.standard_normal((n, 3)) * params.gyro_sigma)
    acc = (specific_force + rng.standard_normal(3) * params.accel_bias_sigma
           + random_walk(n, dt, params.accel_bias_walk, rng)
           + rng.standard_normal((n, 3)) * params.accel_sigma)
    return gyro, acc


@dataclass(frozen=True)
class GpsParams:
    """GNSS receiver (single-antenna, dual-frequency with SBAS, motorsport data-logger class).

    Attributes:
        rate_hz: fix and velocity rate, Hz.
        horizontal_sigma_m, vertical_sigma_m: white position noise per fix, m.
        bias_sigma_m: standard deviation of the slowly wandering position bias (E, N; U is 2x), m.
        bias_tau_s: correlation time of that bias (Gauss-Markov), s.
        velocity_sigma_mps: horizontal velocity noise, m/s (vertical is 2x).
        outages: (start_s, duration_s) windows, seconds since the session start, with no fix.
    """

    rate_hz: float = 10.0
    horizontal_sigma_m: float = 0.3
    vertical_sigma_m: float = 0.6
    bias_sigma_m: float = 0.5
    bias_tau_s: float = 120.0
    velocity_sigma_mps: float = 0.05
    outages: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not self.rate_hz > 0 or not self.bias_tau_s > 0:
            raise SimError("GpsParams.rate_hz and bias_tau_s must be > 0")
        for name in ("horizontal_sigma_m", "vertical_sigma_m", "bias_sigma_m", "velocity_sigma_mps"):
            if getattr(self, name) < 0:
                raise SimError(f"GpsParams.{name} must be >= 0")
        for start, dur in self.outages:
            if start < 0 or dur <= 0:
                raise SimError(f"GPS outage ({start}, {dur}): start must be >= 0 and duration > 0")

    def in_outage(self, t_s: F64) -> npt.NDArray[np.bool_]:
        """(N,) True where t (s since the session start) falls in an outage."""
        out = np.zeros(len(t_s), bool)
        for start, dur in self.outages:
            out |= (t_s >= start) & (t_s < start + dur)
        return out


def gps_measure(enu_m: F64, vel_enu_mps: F64, params: GpsParams,
                rng: np.random.Generator) -> tuple[F64, F64, F64, F64]:
    """Noisy antenna position and velocity from truth (N, 3) ENU position and velocity at the fixes.

    Returns (position (N, 3), velocity (N, 3), position covariance (N, 9) row-major ENU, velocity
    covariance diagonal (3,)). The covariance is the white noise plus the bias variance, as a
    receiver's error estimate would be.
    """
    n = len(enu_m)
    dt = 1.0 / params.rate_hz
    scale = np.array([1.0, 1.0, 2.0])
    bias = gauss_markov(n, dt, params.bias_sigma_m, params.bias_tau_s, rng, 3) * scale
    white_sd = np.array([params.horizontal_sigma_m, params.horizontal_sigma_m, params.vertical_sigma_m])
    pos = enu_m + bias + rng.standard_normal((n, 3)) * white_sd
    vel_sd = params.velocity_sigma_mps * scale
    vel = vel_enu_mps + rng.standard_normal((n, 3)) * vel_sd
    var = white_sd**2 + (params.bias_sigma_m * scale) ** 2
    cov = np.zeros((n, 9))
    cov[:, [0, 4, 8]] = var
    return pos, vel, cov, vel_sd**2


@dataclass(frozen=True)
class PotParams:
    """Linear suspension potentiometers on the dampers.

    Attributes:
        rate_hz: sample rate, Hz.
        noise_sigma_m: electrical noise, m (0.01 mm).
        resolution_m: quantisation step, m (75 mm stroke on a 12-bit converter: 0.0183 mm).
        offset_m: (4,) reading at static ride height (the sensor's zero is not the static position;
            estimators take it from a standstill), m.
    """

    rate_hz: float = 200.0
    noise_sigma_m: float = 1e-5
    resolution_m: float = 0.075 / 4096
    offset_m: tuple[float, float, float, float] = (0.021, 0.0235, 0.028, 0.0265)

    def __post_init__(self) -> None:
        if not self.rate_hz > 0 or self.noise_sigma_m < 0 or self.resolution_m < 0:
            raise SimError("PotParams: need rate_hz > 0, noise_sigma_m >= 0 and resolution_m >= 0")
        if len(self.offset_m) != 4:
            raise SimError("PotParams.offset_m needs 4 values (fl, fr, rl, rr)")


def pot_measure(damper_m: F64, params: PotParams, rng: np.random.Generator) -> F64:
    """(N, 4) potentiometer readings (m, bump > 0) from truth (N, 4) damper travel from static."""
    x = damper_m + np.asarray(params.offset_m) + rng.standard_normal(damper_m.shape) * params.noise_sigma_m
    if params.resolution_m > 0:
        x = np.round(x / params.resolution_m) * params.resolution_m
    return np.asarray(x, float)
