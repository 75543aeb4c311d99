"""Ride heights at the four ride-height points, two ways, plus heave and rake.

Ride height here is the change from static of the floor's height above the road at a ride-height
point, m, positive up (chassis higher than at rest). Corner order fl, fr, rl, rr.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis import _dual
from suspension_analysis.chassis._butter import butter2_lowpass_sos
from suspension_analysis.chassis._checks import F64, as_array, check_time, same_length
from suspension_analysis.chassis._linalg import rows_matmul
from suspension_analysis.chassis._uniform import on_uniform_grid
from suspension_analysis.chassis.model_errors import ChassisModelError


@dataclass
class RideHeights:
    """Ride heights and what follows from them, (N,) or (N, 4), m / rad.

    Attributes:
        ride_height_m: (N, 4) change from static at the ride-height points, m.
        heave_m: (N,) mean of the four, m. rake_m: (N,) rear mean minus front mean, m.
        corner_height_m: (N, 4) chassis height change above the road at the four tyre contacts, m.
        roll_rad, pitch_rad: (N,) chassis attitude relative to the road from the fitted plane (roll
            positive right side down, pitch positive nose down), rad.
    """

    ride_height_m: F64
    heave_m: F64
    rake_m: F64
    corner_height_m: F64
    roll_rad: F64
    pitch_rad: F64


def heave_and_rake(ride_height_m: F64) -> tuple[F64, F64]:
    """(heave, rake), each (N,) m, from (N, 4) ride heights: mean of four; rear mean minus front mean."""
    rh = np.asarray(ride_height_m, np.float64)
    return rh.mean(axis=1), rh[:, 2:].mean(axis=1) - rh[:, :2].mean(axis=1)


def axle_ride_heights(ride_height_m: npt.ArrayLike) -> tuple[F64, F64]:
    """(front, rear) mean ride-height changes, each (N,) m, from (N, 4) ride heights: the axes of the
    aero map (:meth:`~suspension_analysis.chassis.vehicle.AeroMap.cza_axles`)."""
    rh = np.asarray(ride_height_m, np.float64)
    return 0.5 * (rh[..., 0] + rh[..., 1]), 0.5 * (rh[..., 2] + rh[..., 3])


def plane_operator(corner_xy_m: npt.ArrayLike, points_xy_m: npt.ArrayLike) -> F64:
    """(K, 4) matrix taking four corner heights to the least-squares plane's heights at K points.

    The plane ``z = c0 + c1 x + c2 y`` through four corners is over-determined by one (warp); the
    least-squares fit (pseudo-inverse) spreads the warp evenly, which is what a rigid floor does
    between four springs. Precomputed once, then one matrix product per session.
    """
    c = as_array("corner_xy_m", corner_xy_m, (4, 2))
    p = np.asarray(points_xy_m, np.float64).reshape(-1, 2)
    a = np.column_stack([np.ones(4), c])
    b = np.column_stack([np.ones(len(p)), p])
    return np.asarray(b @ np.linalg.pinv(a))


def ride_heights_from_potentiometers(
    wheel_travel_m: npt.ArrayLike,
    fz_n: npt.ArrayLike,
    static_fz_n: npt.ArrayLike,
    tyre_vertical_stiffness_n_per_m: npt.ArrayLike,
    corner_xyz_m: npt.ArrayLike,
    ride_height_points_m: npt.ArrayLike,
) -> RideHeights:
    """Ride heights from the wheel travel and the tyre deflection.

    Chassis height change above the road at a corner: ``dz_i = -x_w,i - (Fz_i - Fz0_i) / k_t,i`` (bump
    brings the chassis down to the wheel; extra load squashes the tyre). The plane through the four
    corner heights (:func:`plane_operator`) is then evaluated at the ride-height points; roll and pitch
    relative to the road are its slopes.

    Args:
        wheel_travel_m: (N, 4) wheel travel from static, bump positive, m.
        fz_n: (N, 4) tyre loads, N. static_fz_n: (4,) static loads, N.
        tyre_vertical_stiffness_n_per_m: (4,) N/m.
        corner_xyz_m, ride_height_points_m: (4, 3) body-frame vectors from the CoG, m.
    """
    xw = as_array("wheel_travel_m", wheel_travel_m, (None, 4))
    fz = as_array("fz_n", fz_n, (None, 4))
    same_length(wheel_travel_m=xw, fz_n=fz)
    fz0 = as_array("static_fz_n", static_fz_n, (4,))
    kt = as_array("tyre_vertical_stiffness_n_per_m", tyre_vertical_stiffness_n_per_m, (4,))
    c = as_array("corner_xyz_m", corner_xyz_m, (4, 3))
    p = as_array("ride_height_points_m", ride_height_points_m, (4, 3))
    dz = -xw - (fz - fz0[None, :]) / kt[None, :]
    rh = rows_matmul(dz, plane_operator(c[:, :2], p[:, :2]).T)
    coef = rows_matmul(dz, np.linalg.pinv(np.column_stack([np.ones(4), c[:, :2]])).T)
    heave, rake = heave_and_rake(rh)
    # Plane slopes: dz/dx > 0 means nose up (pitch negative); dz/dy > 0 means left up = right down (roll +).
    return RideHeights(rh, heave, rake, dz, np.arctan(coef[:, 2]), np.arctan(-coef[:, 1]))


def ride_heights_kinematic(
    t_s: npt.ArrayLike,
    velocity_world_mps: npt.ArrayLike,
    omega_body_rps: npt.ArrayLike,
    rotation: npt.ArrayLike,
    ride_height_points_m: npt.ArrayLike,
    highpass_hz: float = 0.5,
) -> RideHeights:
    """Ride heights by the study's kinematic method, a cross-check: ``v_P = v_CoG + omega x r``, integrated.

    The vertical (ENU z) velocity of each ride-height point, ``v_z,CoG + (R (omega x r))_z``, is integrated
    over time (cumulative trapezoid). That gives the point's height in the world, which holds the road's
    elevation as well as the ride height and drifts with any velocity bias; neither is observable from
    inertial data alone, so both are removed by a zero-phase high-pass at ``highpass_hz``. The result is
    the ride-height change above that frequency only (quasi-static aero squat is lost): a cross-check of
    the potentiometer method in its dynamic band, not a replacement.

    Args:
        t_s: (N,) time, s. velocity_world_mps: (N, 3) ENU CoG velocity, m/s.
        omega_body_rps: (N, 3) body rates, rad/s. rotation: (N, 3, 3) body-to-world.
        ride_height_points_m: (4, 3) CoG-to-point vectors, body frame, m.
        highpass_hz: high-pass cut-off, Hz.
    """
    t = as_array("t_s", t_s, (None,))
    check_time(t)
    v = as_array("velocity_world_mps", velocity_world_mps, (None, 3))
    w = as_array("omega_body_rps", omega_body_rps, (None, 3))
    rot = as_array("rotation", rotation, (None, 3, 3))
    same_length(t_s=t, velocity_world_mps=v, omega_body_rps=w, rotation=rot)
    p = as_array("ride_height_points_m", ride_height_points_m, (4, 3))
    n = t.size
    if n < 30:
        raise ChassisModelError("ride_heights_kinematic needs at least 30 samples")
    vz = point_vertical_velocity(v, w, rot, p)
    from scipy.integrate import cumulative_trapezoid  # imported here: keeps the live nodes' start-up short
    z = cumulative_trapezoid(vz, t, axis=0, initial=0.0)
    return kinematic_plane(highpass(t, z, highpass_hz), p)


def point_vertical_velocity(
    velocity_world_mps: F64, omega_body_rps: F64, rotation: F64, ride_height_points_m: F64
) -> F64:
    """(N, 4) ENU vertical velocity of the four ride-height points, m/s: ``v_z,CoG + (R (omega x r))_z``.

    Args:
        velocity_world_mps: (N, 3) ENU CoG velocity. omega_body_rps: (N, 3) body rates, rad/s.
        rotation: (N, 3, 3) body-to-world. ride_height_points_m: (4, 3) CoG-to-point vectors, body, m.
    """
    # (R (omega x r))_z = R_z . (omega x r) = (R_z x omega) . r (scalar triple product): one (N, 3) cross
    arm = rows_matmul(np.cross(rotation[:, 2, :], omega_body_rps), ride_height_points_m.T)
    return np.asarray(velocity_world_mps[:, None, 2] + arm)


def kinematic_plane(ride_height_m: F64, ride_height_points_m: F64) -> RideHeights:
    """:class:`RideHeights` of the kinematic method from (N, 4) high-passed point heights, m: heave, rake
    and the roll and pitch of the least-squares plane through the four points (no corner heights: a
    read-only NaN view, not an (N, 4) array of NaN)."""
    rh = ride_height_m
    heave, rake = heave_and_rake(rh)
    c = np.column_stack([np.ones(4), ride_height_points_m[:, :2]])
    coef = rows_matmul(rh, np.linalg.pinv(c).T)
    return RideHeights(
        rh, heave, rake, np.broadcast_to(np.nan, rh.shape), np.arctan(coef[:, 2]), np.arctan(-coef[:, 1])
    )


def road_attitude(roll_pot: Any, pitch_pot: Any, roll_kin: Any, pitch_kin: Any) -> tuple[Any, Any]:
    """(roll, pitch) relative to the road, rad: the potentiometer plane's where it is known, else the
    kinematic method's (its dynamic band only, but relative to the road: the high-pass removes the
    road's banking and grade, which the world attitude keeps). Arrays of any one shape, or floats; the
    selection holds for the angles' tangents as well."""
    return (
        _dual.where(_dual.isfinite(roll_pot), roll_pot, roll_kin),
        _dual.where(_dual.isfinite(pitch_pot), pitch_pot, pitch_kin),
    )


def butter2_highpass_sos(cutoff_hz: float, fs_hz: float) -> F64:
    """(1, 6) section of the digital 2nd-order Butterworth high-pass, what ``scipy.signal.butter(2,
    cutoff_hz, "highpass", fs=fs_hz, output="sos")`` gives, without importing scipy.signal (the live
    node's start-up): the low-pass's denominator (:func:`_butter.butter2_lowpass_sos`) over the numerator
    ``[1, -2, 1] / D`` of the bilinear-transformed ``s^2 / (s^2 + sqrt(2) s + 1)``; ``D = K^2 / b0_lowpass``."""
    if not 0.0 < cutoff_hz < 0.5 * fs_hz:
        raise ChassisModelError(f"high-pass cut-off {cutoff_hz} Hz must lie in (0, {0.5 * fs_hz}) Hz")
    lp = butter2_lowpass_sos(cutoff_hz, fs_hz)
    k = math.tan(math.pi * cutoff_hz / fs_hz)
    g = float(lp[0, 0]) / (k * k)  # 1 / D
    return np.array([[g, -2.0 * g, g, 1.0, float(lp[0, 4]), float(lp[0, 5])]])


class CausalKinematicRideHeights:
    """Causal form of :func:`ride_heights_kinematic`: the same point velocities, integrated by the same
    trapezoid rule as the samples arrive, then the same 2nd-order Butterworth high-pass run forwards only
    (direct form II transposed, started at rest: the integral starts at 0) instead of zero-phase, at the
    nominal rate ``fs_hz`` (the offline filter resamples jittered stamps; this one takes them as they come).

    Without potentiometers it gives the live estimator and ``analyse_chassis(..., causal=True)`` their
    ride heights and their roll and pitch relative to the road. :meth:`update` takes chunks of any length
    (a stream cut into chunks gives the whole stream's result); :meth:`step` is the same recursion for
    one sample of plain floats; one instance runs one of the two.
    """

    def __init__(self, fs_hz: float, ride_height_points_m: npt.ArrayLike, highpass_hz: float = 0.5) -> None:
        self.points = as_array("ride_height_points_m", ride_height_points_m, (4, 3))
        self.sos = butter2_highpass_sos(highpass_hz, fs_hz)
        b0, b1, b2, _, a1, a2 = (float(c) for c in self.sos[0])
        self._coef = (b0, b1, b2, a1, a2)
        self._r = [tuple(float(c) for c in r) for r in self.points]
        self.reset()

    def reset(self) -> None:
        """Forget the state (a gap or a time jump): the integral and the filter start again at 0."""
        self._n = 0
        self._t = 0.0
        self._vz = [0.0] * 4
        self._zint = [0.0] * 4
        self._z = [[0.0] * 4, [0.0] * 4]  # the two state rows [z0 per channel, z1 per channel]

    def update(self, t_s: F64, velocity_world_mps: F64, omega_body_rps: F64, rotation: F64) -> RideHeights:
        """Feed (M,) increasing times, s, (M, 3) ENU CoG velocity, (M, 3) body rates and (M, 3, 3)
        body-to-world rotations; return the chunk's (M, ...) :class:`RideHeights`."""
        t = np.atleast_1d(np.asarray(t_s, np.float64))
        m = t.size
        vz = point_vertical_velocity(
            np.asarray(velocity_world_mps, np.float64).reshape(m, 3),
            np.asarray(omega_body_rps, np.float64).reshape(m, 3),
            np.asarray(rotation, np.float64).reshape(m, 3, 3),
            self.points,
        )
        if m == 0:
            return kinematic_plane(np.zeros((0, 4)), self.points)
        first = self._n == 0
        prev_t = np.concatenate([t[:1] if first else [self._t], t[:-1]])
        prev_v = np.concatenate([vz[:1] if first else np.asarray(self._vz)[None], vz[:-1]])
        # z_n = z_{n-1} + (t_n - t_{n-1}) (v_n + v_{n-1}) / 2: cumulative_trapezoid, carried across chunks
        z = np.asarray(self._zint)[None] + np.cumsum(0.5 * (vz + prev_v) * (t - prev_t)[:, None], axis=0)
        from scipy.signal import sosfilt  # imported here: node start-up time (scipy.signal is slow to import)

        rh, zf = sosfilt(self.sos, z, axis=0, zi=np.asarray(self._z, np.float64)[None])
        self._z = zf[0].tolist()
        self._t, self._vz, self._zint = float(t[-1]), vz[-1].tolist(), z[-1].tolist()
        self._n += m
        return kinematic_plane(np.asarray(rh), self.points)

    def step(self, t: float, vz_cog: float, up_x_omega: Sequence[float]) -> list[float]:
        """One sample of :meth:`update` in plain floats: the four high-passed point heights, m, from the
        ENU vertical CoG velocity ``vz_cog``, m/s, and ``R_z x omega`` (body axes, rad/s), whose dot
        product with a point's lever arm is that point's vertical velocity relative to the CoG."""
        cx, cy, cz = up_x_omega
        first = self._n == 0
        h = 0.5 * (t - self._t)
        b0, b1, b2, a1, a2 = self._coef
        z0, z1 = self._z
        vz_prev, zint_prev = self._vz, self._zint
        vz: list[float] = []
        zint: list[float] = []
        out: list[float] = []
        for k, (rx, ry, rz) in enumerate(self._r):
            v = vz_cog + cx * rx + cy * ry + cz * rz
            c = 0.0 if first else zint_prev[k] + h * (v + vz_prev[k])  # the trapezoid rule
            y = b0 * c + z0[k]  # DF-II-T, as scipy.signal.sosfilt evaluates it
            z0[k] = b1 * c - a1 * y + z1[k]
            z1[k] = b2 * c - a2 * y
            vz.append(v)
            zint.append(c)
            out.append(y)
        self._t, self._vz, self._zint, self._n = t, vz, zint, self._n + 1
        return out


def highpass(t_s: npt.ArrayLike, x: npt.ArrayLike, cutoff_hz: float = 0.5) -> F64:
    """Zero-phase 2nd-order Butterworth high-pass of (N, ...) ``x`` along axis 0 (to compare the two methods).

    The linear trend is removed first and the signal padded by three time constants of the cut-off:
    the default padding of ``sosfiltfilt`` is far shorter than a 0.5 Hz filter's memory and leaves
    slow transients at both ends.
    """
    t = np.asarray(t_s, np.float64)
    dt = float(np.median(np.diff(t)))
    from scipy.signal import butter, sosfiltfilt  # imported here: keeps the live nodes' start-up short
    sos = butter(2, cutoff_hz, btype="highpass", fs=1.0 / dt, output="sos")

    def apply(_tu: F64, xu: F64, step: float) -> F64:
        xd = _detrend_linear(xu)
        pad = int(min(xd.shape[0] - 1, round(3.0 / (step * cutoff_hz))))
        return np.asarray(sosfiltfilt(sos, xd, axis=0, padlen=pad)) if xd.shape[0] > 1 else xd

    # irregular stamps (a logger's jitter, dropped samples): filtered on a uniform grid at the median
    # step, segment by segment between gaps (chassis._uniform)
    return on_uniform_grid(t, np.asarray(x, np.float64), dt, apply)


def _detrend_linear(x: F64) -> F64:
    """``x`` (N, ...) minus its least-squares line along axis 0, in closed form.

    What ``scipy.signal.detrend(x, axis=0, type="linear")`` returns (to ~1e-14 relative): with centred
    sample indices tau the fit is ``mean(x) + tau * sum(tau x) / sum(tau^2)``. scipy solves it with
    LAPACK lstsq after reshaping copies, 7x slower on a 1-hour session (0.44 s against 0.06 s).
    """
    n = x.shape[0]
    tau = np.arange(n) - 0.5 * (n - 1)
    slope = np.einsum("n,n...->...", tau, x) / float(np.dot(tau, tau))
    shape = (n,) + (1,) * (x.ndim - 1)
    return np.asarray(x - x.mean(axis=0) - tau.reshape(shape) * slope)


def absolute_ride_height(ride_height_change_m: npt.ArrayLike, static_ride_height_m: npt.ArrayLike) -> F64:
    """(N, 4) absolute ride height, the floor's height above the road at the ride-height points, m:
    the static height (:attr:`~suspension_analysis.chassis.vehicle.Geometry.static_ride_height_m`)
    plus the (N, 4) change from static."""
    change = as_array("ride_height_change_m", ride_height_change_m, (None, 4))
    static = as_array("static_ride_height_m", static_ride_height_m, (4,))
    return change + static


@dataclass
class BottomingRun:
    """One run of samples at or below the bottoming threshold at one ride-height point.

    Attributes:
        corner: 0..3 (fl, fr, rl, rr). start, end: sample indices [start, end). worst: index of the
            lowest sample. worst_m: its absolute ride height, m.
    """

    corner: int
    start: int
    end: int
    worst: int
    worst_m: float


def bottoming_runs(ride_height_abs_m: npt.ArrayLike, threshold_m: float) -> list[BottomingRun]:
    """Runs where the (N, 4) absolute ride height is at or below ``threshold_m`` (NaN samples are not),
    per corner in time order."""
    rh = as_array("ride_height_abs_m", ride_height_abs_m, (None, 4))
    out: list[BottomingRun] = []
    for c in range(4):  # four corners; the runs themselves are found vectorised
        low = np.nan_to_num(rh[:, c], nan=np.inf) <= threshold_m
        d = np.diff(np.concatenate([[0], low.astype(np.int8), [0]]))
        for s, e in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
            k = int(s + np.argmin(rh[s:e, c]))
            out.append(BottomingRun(c, int(s), int(e), k, float(rh[k, c])))
    return out


STANDARD_G_MPS2 = 9.80665
"""m/s^2, the g of a gradient in deg/g."""


def attitude_gradient_deg_per_g(
    accel_mps2: npt.ArrayLike, angle_rad: npt.ArrayLike, min_accel_mps2: float = 2.0
) -> float:
    """Slope of a body angle against an acceleration in g, deg/g (least-squares line with intercept).

    Roll gradient: ``roll`` (positive right side down) against ``a_y`` (positive left): positive for a
    car rolling out of the turn. Pitch gradient: ``pitch`` (positive nose down) against ``-a_x`` (braking
    positive): positive for a car diving under braking. Only samples with ``|accel| >= min_accel_mps2``
    are fitted (the straight-line noise would dominate the slope otherwise); NaN with fewer than 10 or
    no spread.
    """
    a = as_array("accel_mps2", accel_mps2, (None,))
    ang = as_array("angle_rad", angle_rad, (None,))
    same_length(accel_mps2=a, angle_rad=ang)
    m = np.isfinite(a) & np.isfinite(ang) & (np.abs(a) >= min_accel_mps2)
    if m.sum() < 10 or np.ptp(a[m]) == 0:
        return float("nan")
    slope = np.polyfit(a[m] / STANDARD_G_MPS2, ang[m], 1)[0]
    return float(np.degrees(slope))
