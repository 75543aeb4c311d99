"""Linear full-car ride model: rigid sprung body (heave, roll, pitch) on four quarter-cars.

Coordinates q = [z, phi, theta, zu_fl, zu_fr, zu_rl, zu_rr] are deviations from static equilibrium
in the road-normal direction, m and rad: z heave of the body at the CoG (up), phi roll (ISO, left
side up > 0), theta pitch (ISO, nose down > 0), zu wheel (unsprung) heights. The body's height at
corner i is z_c = z + y_i phi - x_i theta. Suspension compression d_i = zu_i - z_c,i (bump > 0).

    suspension force (pushes body up, wheel down):  F_s = K_s d + C_s d_dot,
        K_s = diag(k_wheel) + anti-roll bars k_bar [[1, -1], [-1, 1]] per axle
    tyre force (deviation):                          F_t = k_t (z_road - zu)
    sprung:    M_s q_s'' = J^T F_s + [F_heave, M_roll, M_pitch]      (J rows [1, y_i, -x_i])
    unsprung:  m_u zu''  = -F_s + F_t + F_u

The seven-mass model is the textbook full-car ride model (e.g. Gillespie, Fundamentals of Vehicle
Dynamics, ch. 5-6); it contains a quarter-car with tyre stiffness at every corner, and its rigid
body keeps the four corners coplanar so that ride heights, travels and loads are mutually
consistent. Integrated with ``scipy.signal.lsim`` (exact for inputs linear between samples).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import signal

from suspension_analysis.chassis.vehicle import Vehicle

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RideModel:
    """Matrices of the 7-DOF model (see module docstring).

    Attributes:
        mass: (7, 7) mass matrix. stiffness, damping: (7, 7). road_gain: (7, 4) maps road heights
        to generalised forces. d_matrix: (4, 7) maps q to suspension compression d.
        k_susp, c_susp: (4, 4) suspension stiffness / damping on d.
        a, b: continuous state-space matrices, state [q, q_dot] (14), input [z_road (4), f (7)].
    """

    mass: F64
    stiffness: F64
    damping: F64
    road_gain: F64
    d_matrix: F64
    k_susp: F64
    c_susp: F64
    a: F64
    b: F64

    def accelerations(self, q: F64, qd: F64, z_road: F64, forcing: F64) -> F64:
        """(N, 7) q'' from (N, 7) q, q_dot, (N, 4) road heights and (N, 7) generalised forces."""
        rhs = -q @ self.stiffness.T - qd @ self.damping.T + z_road @ self.road_gain.T + forcing
        return np.asarray(np.linalg.solve(self.mass, rhs.T).T, float)

    def simulate(self, t_s: F64, z_road: F64, forcing: F64) -> tuple[F64, F64, F64]:
        """Integrate from rest at static equilibrium. Returns (N, 7) q, q_dot and q''."""
        u = np.hstack([z_road, forcing])
        sys = (self.a, self.b, np.eye(14), np.zeros((14, 11)))
        _, _, x = signal.lsim(sys, u, t_s, interp=True)
        x = np.asarray(x, float).reshape(len(t_s), 14)
        q, qd = x[:, :7], x[:, 7:]
        return q, qd, self.accelerations(q, qd, z_road, forcing)


def sprung_inertia(vehicle: Vehicle) -> tuple[float, float]:
    """(Ixx, Iyy) of the sprung body about the CoG, kg m^2: the whole-car values less the unsprung
    masses' parallel-axis terms (wheel centres at the corner x, y and the loaded-radius height)."""
    c = vehicle.geometry.corners_m
    mu = vehicle.mass.unsprung_corner_kg()
    zc = np.repeat(vehicle.tyres.loaded_radius_m, 2) - vehicle.geometry.cog_height_m
    ixx = vehicle.mass.inertia_kgm2[0, 0] - float(np.sum(mu * (c[:, 1] ** 2 + zc**2)))
    iyy = vehicle.mass.inertia_kgm2[1, 1] - float(np.sum(mu * (c[:, 0] ** 2 + zc**2)))
    return ixx, iyy


def build_ride_model(vehicle: Vehicle) -> RideModel:
    """The 7-DOF ride model of a vehicle (matrices as in the module docstring)."""
    c = vehicle.geometry.corners_m
    j = np.column_stack([np.ones(4), c[:, 1], -c[:, 0]])
    d = np.hstack([-j, np.eye(4)])
    bar = vehicle.anti_roll_bar_rate_n_per_m()
    k_s = np.diag(vehicle.suspension.wheel_rate_n_per_m)
    for axle, (i, k) in enumerate(((0, 1), (2, 3))):
        k_s[np.ix_([i, k], [i, k])] += bar[axle] * np.array([[1.0, -1.0], [-1.0, 1.0]])
    c_s = np.diag(vehicle.suspension.damping_n_s_per_m)
    kt = vehicle.tyres.vertical_stiffness_n_per_m
    sel = np.vstack([np.zeros((3, 4)), np.eye(4)])
    ixx, iyy = sprung_inertia(vehicle)
    masses = np.concatenate([[vehicle.mass.sprung_total_kg, ixx, iyy], vehicle.mass.unsprung_corner_kg()])
    mass = np.diag(masses)
    stiffness = d.T @ k_s @ d + sel @ np.diag(kt) @ sel.T
    damping = d.T @ c_s @ d
    road = sel @ np.diag(kt)
    minv = np.linalg.inv(mass)
    a = np.block([[np.zeros((7, 7)), np.eye(7)], [-minv @ stiffness, -minv @ damping]])
    b = np.vstack([np.zeros((7, 11)), minv @ np.hstack([road, np.eye(7)])])
    return RideModel(mass, stiffness, damping, road, d, k_s, c_s, a, b)
