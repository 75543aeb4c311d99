"""Rigid-body chain of the study, vectorised over a whole session.

Frames: body frame ``base_link`` (ISO 8855 / REP-103: x forward, y left, z up, origin at the CoG), world
frame ENU. ``R`` is always the body-to-world rotation (``v_world = R @ v_body``). Every function takes
whole arrays (N samples) and loops over nothing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array, check_time, same_length
from suspension_analysis.chassis._linalg import rows_matmul
from suspension_analysis.chassis._uniform import on_uniform_grid
from suspension_analysis.chassis.loads import CausalRates, G
from suspension_analysis.chassis.model_errors import ChassisModelError


def rotate_inertia(rotation: npt.ArrayLike, inertia_body: npt.ArrayLike) -> F64:
    """Inertia tensor rotated with the chassis, ``I_world = R I_body R^T``.

    Args:
        rotation: (N, 3, 3) body-to-world rotation matrices.
        inertia_body: (3, 3) inertia tensor at the CoG in the body frame, kg m^2.

    Returns:
        (N, 3, 3) inertia tensor at the CoG in world axes, kg m^2.
    """
    r = as_array("rotation", rotation, (None, 3, 3))
    i_b = as_array("inertia_body", inertia_body, (3, 3))
    # two matmuls: the three-operand einsum is an unoptimised loop, 2x slower on a session
    return np.asarray(np.matmul(r @ i_b, r.transpose(0, 2, 1)))


def _cross_points(w: F64, r: F64) -> F64:
    """(N, K, 3) ``w_n x r_k`` for (N, 3) ``w`` and (K, 3) ``r``, by components: ``np.cross`` on the
    broadcast (N, K, 3) operands is an order of magnitude slower."""
    out = np.empty((w.shape[0], r.shape[0], 3))
    w0, w1, w2 = w[:, 0, None], w[:, 1, None], w[:, 2, None]
    out[:, :, 0] = w1 * r[:, 2] - w2 * r[:, 1]
    out[:, :, 1] = w2 * r[:, 0] - w0 * r[:, 2]
    out[:, :, 2] = w0 * r[:, 1] - w1 * r[:, 0]
    return out


def _median_dt(t_s: F64, what: str) -> float:
    """Median sample interval (strictly increasing ``t_s`` of at least two samples)."""
    check_time(t_s)
    if t_s.size < 2:
        raise ChassisModelError(f"{what} needs at least two samples")
    return float(np.median(np.diff(t_s)))


def _alpha_uniform(t: F64, w: F64, dt: float, method: str, window_s: float, polyorder: int,
                   cutoff_hz: float) -> F64:
    """The filtered derivative of (N, 3) ``w`` sampled every ``dt`` s (``t``: its times, for the
    short-input fallback ``np.gradient``)."""
    n = t.size
    if n < 2:
        return np.zeros_like(w)
    if method == "savgol":
        win = max(round(window_s / dt) | 1, (polyorder + 2) | 1)
        if win > n:
            win = n if n % 2 else n - 1
        if win <= polyorder:
            return np.gradient(w, t, axis=0)
        from scipy.signal import savgol_filter  # imported here: keeps the live nodes' start-up short
        return np.asarray(savgol_filter(w, win, polyorder, deriv=1, delta=dt, axis=0, mode="interp"))
    fs = 1.0 / dt
    if not 0.0 < cutoff_hz < 0.5 * fs:
        raise ChassisModelError(f"cutoff_hz {cutoff_hz} must lie in (0, {0.5 * fs})")
    from scipy.signal import butter, sosfiltfilt  # imported here: keeps the live nodes' start-up short
    sos = butter(4, cutoff_hz, fs=fs, output="sos")
    if n <= 27:  # sosfiltfilt's default padding needs 3 * (2 * sections + 1) samples
        return np.gradient(w, t, axis=0)
    smooth = sosfiltfilt(sos, w, axis=0)
    return np.gradient(smooth, t, axis=0)


def angular_acceleration(
    t_s: npt.ArrayLike,
    omega: npt.ArrayLike,
    method: str = "savgol",
    window_s: float = 0.05,
    polyorder: int = 2,
    cutoff_hz: float = 15.0,
) -> F64:
    """Angular acceleration from the gyro by zero-phase filtered differentiation (offline path).

    ``savgol`` fits a local polynomial of ``polyorder`` over ``window_s`` and returns its slope
    (scipy.signal.savgol_filter, deriv=1): a differentiator and low-pass in one, no phase lag.
    ``butter`` low-passes with a 4th-order Butterworth run forwards and backwards (sosfiltfilt, zero
    phase) and then takes the central difference (np.gradient).

    Both filters assume a fixed step. Where every step is within ``JITTER_MAX`` (20 %) of the median they
    run on the samples as they are. Otherwise (a logger's jitter, dropped samples) the data are split at
    steps longer than ``GAP_STEPS`` (5) median steps (no derivative across a gap), each segment is
    resampled linearly onto a uniform grid at the median step, filtered there, and the derivative is
    interpolated back to the sample times (:func:`~suspension_analysis.chassis._uniform.on_uniform_grid`):
    the real time steps decide where each sample lies.

    Args:
        t_s: (N,) sample times, s, strictly increasing.
        omega: (N, 3) body rates, rad/s.
        method: ``"savgol"`` or ``"butter"``.
        window_s: Savitzky-Golay window, s (rounded to an odd number of samples).
        polyorder: Savitzky-Golay polynomial order.
        cutoff_hz: Butterworth cut-off, Hz.

    Returns:
        (N, 3) angular acceleration, rad/s^2, same frame as ``omega`` (0 on a segment of one sample).
    """
    t = as_array("t_s", t_s, (None,))
    w = as_array("omega", omega, (None, 3))
    same_length(t_s=t, omega=w)
    dt = _median_dt(t, "angular_acceleration")
    if not np.all(np.isfinite(w)):
        raise ChassisModelError("omega has non-finite values")
    if method not in ("savgol", "butter"):
        raise ChassisModelError(f"unknown method {method!r}; use 'savgol' or 'butter'")

    def apply(tu: F64, wu: F64, step: float) -> F64:
        return _alpha_uniform(tu, wu, step, method, window_s, polyorder, cutoff_hz)

    return on_uniform_grid(t, w, dt, apply)


class CausalDifferentiator:
    """Causal filtered derivative for the live node: the rate of :class:`~suspension_analysis.chassis.loads.CausalRates`
    (2nd-order Butterworth low-pass, started at rest on the first value, then the backward difference).

    The filter state is kept between calls so that a stream fed in chunks (one sample at a time in a
    node) gives the same result as the whole array at once; :meth:`step` is the same recursion for one
    sample of plain floats. The lag is that of the Butterworth (about ``0.2 / cutoff_hz`` s), the price
    of causality.
    """

    def __init__(self, fs_hz: float, cutoff_hz: float = 15.0, width: int = 3) -> None:
        self._rates = CausalRates(fs_hz, cutoff_hz, width)

    @property
    def cutoff_hz(self) -> float:
        """Low-pass cut-off, Hz."""
        return self._rates.cutoff_hz

    @property
    def sos(self) -> F64:
        """(1, 6) the low-pass section, scipy's ``butter(2, cutoff_hz, fs=fs_hz, output="sos")``."""
        return self._rates.sos

    def reset(self) -> None:
        """Forget the state (e.g. after a gap in the data)."""
        self._rates.reset()

    def update(self, t_s: npt.ArrayLike, x: npt.ArrayLike) -> F64:
        """Feed (M,) times and (M, width) values; return the (M, width) filtered derivative."""
        return self._rates.update(t_s, x)[0]

    def step(self, t_s: float, x: list[float]) -> list[float]:
        """One sample of :meth:`update` in plain floats: ``x`` (width,) values at time ``t_s``, s."""
        return self._rates.step(t_s, x)[0]


def newton_euler(
    mass_kg: float,
    accel: npt.ArrayLike,
    inertia: npt.ArrayLike,
    omega: npt.ArrayLike,
    alpha: npt.ArrayLike,
) -> tuple[F64, F64]:
    """Newton-Euler resultant force and moment about the CoG.

    ``F = m a`` and ``M = I alpha + omega x (I omega)`` (Euler's equation); all vectors and ``I``
    must be in the same axes: body axes with the constant body tensor, or world axes with the
    rotated tensor of :func:`rotate_inertia`.

    Args:
        mass_kg: mass, kg.
        accel: (N, 3) acceleration of the CoG, m/s^2 (use the specific force for the resultant of the
            non-gravitational forces: tyres and aero).
        inertia: (3, 3) or (N, 3, 3) inertia tensor at the CoG, kg m^2.
        omega: (N, 3) angular velocity, rad/s.
        alpha: (N, 3) angular acceleration, rad/s^2.

    Returns:
        (F, M): (N, 3) force, N, and (N, 3) moment about the CoG, N m.
    """
    a = as_array("accel", accel, (None, 3))
    w = as_array("omega", omega, (None, 3))
    al = as_array("alpha", alpha, (None, 3))
    same_length(accel=a, omega=w, alpha=al)
    i_arr = np.asarray(inertia, np.float64)
    if i_arr.shape == (3, 3):
        i_w = rows_matmul(w, i_arr.T)
        i_al = rows_matmul(al, i_arr.T)
    elif i_arr.shape == (a.shape[0], 3, 3):
        i_w = np.einsum("nij,nj->ni", i_arr, w)
        i_al = np.einsum("nij,nj->ni", i_arr, al)
    else:
        raise ChassisModelError(f"inertia has shape {i_arr.shape}, expected (3, 3) or ({a.shape[0]}, 3, 3)")
    force = float(mass_kg) * a
    moment = i_al + np.cross(w, i_w)
    return force, moment


def parallel_axis(inertia_cog: npt.ArrayLike, mass_kg: float, offsets: npt.ArrayLike) -> F64:
    """Inertia tensors about points offset from the CoG (Huygens-Steiner).

    ``I_P = I_G + m (|r|^2 E - r r^T)`` for each offset ``r`` from the CoG to the point.

    Args:
        inertia_cog: (3, 3) tensor at the CoG, kg m^2.
        mass_kg: mass, kg.
        offsets: (K, 3) CoG-to-point vectors (e.g. the four corners), m, same axes as the tensor.

    Returns:
        (K, 3, 3) tensors about the points, kg m^2.
    """
    i_g = as_array("inertia_cog", inertia_cog, (3, 3))
    r = as_array("offsets", offsets, (None, 3))
    rr = np.einsum("ki,kj->kij", r, r)
    r2 = np.einsum("ki,ki->k", r, r)
    return i_g[None] + float(mass_kg) * (r2[:, None, None] * np.eye(3)[None] - rr)


def point_acceleration(
    accel: npt.ArrayLike,
    omega: npt.ArrayLike,
    alpha: npt.ArrayLike,
    offsets: npt.ArrayLike,
    component: int | None = None,
) -> F64:
    """Acceleration of body-fixed points: ``a_P = a_G + alpha x r + omega x (omega x r)``.

    Args:
        accel: (N, 3) acceleration (or specific force) of the CoG, m/s^2.
        omega, alpha: (N, 3) angular velocity and acceleration, same axes.
        offsets: (K, 3) CoG-to-point vectors, m, same axes.
        component: 0, 1 or 2 for that axis alone (the same operations on that component only).

    Returns:
        (N, K, 3) acceleration of each point, m/s^2, or (N, K) of ``component``.
    """
    a = as_array("accel", accel, (None, 3))
    w = as_array("omega", omega, (None, 3))
    al = as_array("alpha", alpha, (None, 3))
    r = as_array("offsets", offsets, (None, 3))
    same_length(accel=a, omega=w, alpha=al)
    # omega x (omega x r) = omega (omega . r) - r |omega|^2 (no nested cross products)
    w_dot_r = rows_matmul(w, r.T)
    w_sq = np.einsum("ni,ni->n", w, w)
    if component is None:
        out = _cross_points(al, r)
        out += a[:, None, :]
        out += w[:, None, :] * w_dot_r[:, :, None]
        out -= w_sq[:, None, None] * r[None]
        return out
    c = int(component)
    i, j = (c + 1) % 3, (c + 2) % 3  # (alpha x r)_c = alpha_i r_j - alpha_j r_i, as _cross_points
    one = al[:, i, None] * r[:, j] - al[:, j, None] * r[:, i]
    one += a[:, c, None]
    one += w[:, c, None] * w_dot_r
    one -= w_sq[:, None] * r[None, :, c]
    return one


def gravity_removed(specific_force: Any, up_body: Any) -> Any:
    """Acceleration from the specific force, ``a = f - g e_up`` (gravity pulls along ``-e_up``), m/s^2:
    any matching floats (one component) or arrays, ``up_body`` the world up axis in the same (body) axes,
    the third row of the body-to-ENU rotation."""
    return specific_force - G * up_body


def point_velocity(velocity: npt.ArrayLike, omega: npt.ArrayLike, offsets: npt.ArrayLike) -> F64:
    """Velocity of body-fixed points: ``v_P = v_G + omega x r``.

    Args:
        velocity: (N, 3) CoG velocity, m/s; omega: (N, 3) rad/s; offsets: (K, 3) m; all in the same axes.

    Returns:
        (N, K, 3) m/s.
    """
    v = as_array("velocity", velocity, (None, 3))
    w = as_array("omega", omega, (None, 3))
    r = as_array("offsets", offsets, (None, 3))
    same_length(velocity=v, omega=w)
    out = _cross_points(w, r)
    out += v[:, None, :]
    return out
