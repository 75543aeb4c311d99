"""Per-wheel tyre forces Fx, Fy from the rigid-body balance, split within each axle by load share.

Corner order fl, fr, rl, rr; body frame ISO 8855. The forces are reported in each wheel's ISO-W axes;
without a steering-angle channel the front wheels' axes are taken parallel to the body axes (the
steering angle of a prototype at racing speed is a few degrees: cos 3 deg = 0.9986).

Why the split by load share rather than the study's fixed halves (Fy) and quarters (Fx): two tyres on
one axle run at nearly the same slip, and at the same slip a tyre's force grows with its load (its
cornering and braking stiffness scale with Fz, and at the limit it gives mu Fz). Splitting the axle
force in proportion to Fz therefore follows what the tyres can and do give; equal halves put the same
force on an unloaded inside tyre as on the loaded outside one, which overstates the inside tyre's
slip and hides its saturation.

The left/right Fx difference that the load-share split implies would make a yaw moment
``-sum y_i Fx_i``. By default it is left out of the yaw balance and of the yaw moment
(``fx_yaw_coupling=False``, the issue's ``Fy`` from ``m a_y`` and ``Izz r'`` alone, as the simulator does):
brakes (one line pressure per axle) and an open differential put equal torque on both wheels of an axle,
so below the grip limit the real Fx difference is far smaller than the split suggests, and a yaw moment
made of it would be an artefact of the estimate. ``fx_yaw_coupling=True`` keeps it, for a spool or a
torque-vectoring axle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array, same_length
from suspension_analysis.chassis._linalg import rows_matmul
from suspension_analysis.chassis.loads import aero_drag
from suspension_analysis.chassis.model_errors import ChassisModelError

FORCE_REL_STD = 0.05
"""Default relative 1-sigma of the per-wheel Fx, Fy of :func:`tyre_forces`."""
FORCE_STD_FLOOR_N = 50.0
"""Default absolute 1-sigma floor of the per-wheel Fx, Fy of :func:`tyre_forces`, N."""


@dataclass
class TyreForces:
    """Per-wheel forces, each (N, 4) N, and the axle totals (N, 2) front, rear."""

    fx_n: F64
    fy_n: F64
    fx_std_n: F64
    fy_std_n: F64
    fx_axle_n: F64
    fy_axle_n: F64


def load_share(fz_n: F64) -> F64:
    """(N, 4) share of each corner's load within its axle (left + right = 1); 0.5 on an unloaded axle."""
    fz = np.clip(fz_n, 0.0, None)
    axle = np.repeat(fz[:, 0::2] + fz[:, 1::2], 2, axis=1)
    return np.where(axle > 0, fz / np.where(axle > 0, axle, 1.0), 0.5)


def tyre_forces(
    specific_force: npt.ArrayLike,
    yaw_moment_required_nm: npt.ArrayLike,
    speed_mps: npt.ArrayLike,
    fz_n: npt.ArrayLike,
    mass_kg: float,
    corner_xyz_m: npt.ArrayLike,
    drag_area_m2: float,
    air_density_kg_m3: float,
    drive_front_fraction: float,
    brake_balance_front: float,
    rel_std: float = FORCE_REL_STD,
    std_floor_n: float = FORCE_STD_FLOOR_N,
    fx_yaw_coupling: bool = False,
) -> TyreForces:
    """Longitudinal and lateral tyre forces at the four corners.

    - ``sum Fx = m f_x + D`` (specific force times mass is tyres plus aero; drag ``D = 0.5 rho CdA v^2``
      acts backwards). In traction (sum > 0) the driven axles take it by ``drive_front_fraction``; under
      braking the brakes share it by ``brake_balance_front``. Within each axle, by load share.
    - ``sum Fy = m f_y`` and the yaw balance ``sum x_i Fy_i = M_z`` (the Newton-Euler yaw moment
      ``Izz r' + ...``): with the front/rear axle lateral forces at lever arms ``a`` and ``-b``,
      ``Fy_f = (b m f_y + M_z) / L`` and ``Fy_r = m f_y - Fy_f``; with ``fx_yaw_coupling`` the balance is
      ``sum (x_i Fy_i - y_i Fx_i) = M_z`` and ``sum y_i Fx_i`` joins the numerator (see the module
      docstring). Within each axle, by load share.

    Args:
        specific_force: (N, 3) body-frame specific force at the CoG, m/s^2.
        yaw_moment_required_nm: (N,) z component of ``I alpha + omega x (I omega)``, N m.
        speed_mps: (N,) speed, m/s.
        fz_n: (N, 4) vertical loads, N (the fused estimate).
        mass_kg: total mass, kg. corner_xyz_m: (4, 3) CoG-to-contact vectors, m.
        drag_area_m2, air_density_kg_m3: CdA, m^2, and air density, kg/m^3.
        drive_front_fraction, brake_balance_front: front shares (0..1) of drive and brake force.
        rel_std, std_floor_n: 1-sigma model uncertainty, relative and absolute (N).
        fx_yaw_coupling: include the yaw moment of the left/right Fx difference in the yaw balance.

    Returns:
        :class:`TyreForces`.
    """
    f = as_array("specific_force", specific_force, (None, 3))
    mz = as_array("yaw_moment_required_nm", yaw_moment_required_nm, (None,))
    v = as_array("speed_mps", speed_mps, (None,))
    fz = as_array("fz_n", fz_n, (None, 4))
    same_length(specific_force=f, yaw_moment_required_nm=mz, speed_mps=v, fz_n=fz)
    r = as_array("corner_xyz_m", corner_xyz_m, (4, 3))
    for name, val in (
        ("drive_front_fraction", drive_front_fraction),
        ("brake_balance_front", brake_balance_front),
    ):
        if not 0.0 <= val <= 1.0:
            raise ChassisModelError(f"{name} must lie in [0, 1], got {val}")
    share = load_share(fz)
    drag = aero_drag(v, drag_area_m2, air_density_kg_m3)
    fx_total = mass_kg * f[:, 0] + drag
    front_frac = np.where(fx_total >= 0.0, drive_front_fraction, brake_balance_front)
    fx_axle = np.stack([front_frac * fx_total, (1.0 - front_frac) * fx_total], axis=1)
    fx = np.repeat(fx_axle, 2, axis=1) * share

    a = float(r[:2, 0].mean())
    b = float(-r[2:, 0].mean())
    fy_total = mass_kg * f[:, 1]
    yfx = rows_matmul(fx, r[:, 1]) if fx_yaw_coupling else 0.0
    fy_front = (b * fy_total + mz + yfx) / (a + b)
    fy_axle = np.stack([fy_front, fy_total - fy_front], axis=1)
    fy = np.repeat(fy_axle, 2, axis=1) * share
    fx_std = np.sqrt(np.square(rel_std * fx) + std_floor_n**2)
    fy_std = np.sqrt(np.square(rel_std * fy) + std_floor_n**2)
    return TyreForces(fx, fy, fx_std, fy_std, fx_axle, fy_axle)


def yaw_moment(
    fx_n: npt.ArrayLike, fy_n: npt.ArrayLike, corner_xyz_m: npt.ArrayLike, fx_yaw_coupling: bool = False
) -> F64:
    """(N,) yaw moment of the tyre forces about the CoG, N m, CCW > 0.

    ``sum_i x_i Fy_i``, or ``sum_i (x_i Fy_i - y_i Fx_i)`` with ``fx_yaw_coupling`` (module docstring).
    """
    fx = as_array("fx_n", fx_n, (None, 4))
    fy = as_array("fy_n", fy_n, (None, 4))
    same_length(fx_n=fx, fy_n=fy)
    r = as_array("corner_xyz_m", corner_xyz_m, (4, 3))
    mz = rows_matmul(fy, r[:, 0])
    return np.asarray(mz - rows_matmul(fx, r[:, 1]) if fx_yaw_coupling else mz)
