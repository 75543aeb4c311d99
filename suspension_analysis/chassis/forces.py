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
(``fx_yaw_coupling=False``, the study's ``Fy`` from ``m a_y`` and ``Izz r'`` alone, as the simulator does):
brakes (one line pressure per axle) and an open differential put equal torque on both wheels of an axle,
so below the grip limit the real Fx difference is far smaller than the split suggests, and a yaw moment
made of it would be an artefact of the estimate. ``fx_yaw_coupling=True`` keeps it, for a spool or a
torque-vectoring axle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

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
    fz = np.asarray(fz_n, np.float64)
    return np.column_stack(corner_shares([fz[:, k] for k in range(4)]))


def corner_shares(fz_n: Sequence[Any]) -> list[Any]:
    """:func:`load_share` of four corner loads given as floats or equal-shaped arrays (fl, fr, rl, rr).

    ``c = max(Fz, 0)``, ``share = c / (c_left + c_right)``, 0.5 on an axle carrying nothing. Written with
    operators only (a comparison times a value is the branch): one sample costs no numpy call, and the
    arithmetic is the same for floats and arrays.
    """
    c = [f * (f > 0) for f in fz_n]
    out = []
    for k in (0, 2):
        axle = c[k] + c[k + 1]
        empty = axle <= 0  # c >= 0: an empty axle carries exactly 0; the guard keeps the division finite
        out += [(c[i] / (axle + empty)) * (1 - empty) + 0.5 * empty for i in (k, k + 1)]
    return out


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
      acts backwards). In traction (sum >= 0) the driven axles take it by ``drive_front_fraction``; under
      braking the brakes share it by ``brake_balance_front``. Within each axle, by load share.
    - ``sum Fy = m f_y`` and the yaw balance ``sum x_i Fy_i = M_z`` (the Newton-Euler yaw moment
      ``Izz r' + ...``): with the front/rear axle lateral forces at lever arms ``a`` and ``-b``,
      ``Fy_f = (b m f_y + M_z) / L`` and ``Fy_r = m f_y - Fy_f``; with ``fx_yaw_coupling`` the balance is
      ``sum (x_i Fy_i - y_i Fx_i) = M_z`` and ``sum y_i Fx_i`` joins the numerator (see the module
      docstring). Within each axle, by load share.

    The equations are :func:`split_tyre_forces`, which the live per-sample path calls on plain floats.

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
    fx, fy, fx_std, fy_std, fx_axle, fy_axle = split_tyre_forces(
        f[:, 0],
        f[:, 1],
        mz,
        v,
        [fz[:, k] for k in range(4)],
        mass_kg,
        r[:, :2].tolist(),
        drag_area_m2,
        air_density_kg_m3,
        drive_front_fraction,
        brake_balance_front,
        rel_std,
        std_floor_n,
        fx_yaw_coupling,
    )
    return TyreForces(
        *(np.column_stack(q) for q in (fx, fy, fx_std, fy_std, fx_axle, fy_axle))  # type: ignore[arg-type]
    )


def split_tyre_forces(
    f_x: Any,
    f_y: Any,
    yaw_moment_required_nm: Any,
    speed_mps: Any,
    fz_n: Sequence[Any],
    mass_kg: float,
    corner_xy_m: Sequence[Sequence[float]],
    drag_area_m2: float,
    air_density_kg_m3: float,
    drive_front_fraction: float,
    brake_balance_front: float,
    rel_std: float = FORCE_REL_STD,
    std_floor_n: float = FORCE_STD_FLOOR_N,
    fx_yaw_coupling: bool = False,
) -> tuple[list[Any], list[Any], list[Any], list[Any], list[Any], list[Any]]:
    """The equations of :func:`tyre_forces` (see there) on floats or equal-shaped arrays, unchecked.

    ``f_x``, ``f_y``: specific force at the CoG, m/s^2; the yaw moment, N m; the speed, m/s; ``fz_n``
    the four corner loads, N; ``corner_xy_m`` (4, 2) CoG-to-contact x, y, m. Operators only, so one
    sample of plain floats costs no numpy call (the live per-sample path).

    Returns:
        (Fx, Fy, Fx 1-sigma, Fy 1-sigma) as lists of four, N, and the (front, rear) axle Fx and Fy.
    """
    share = corner_shares(fz_n)
    fx_total = mass_kg * f_x + aero_drag(speed_mps, drag_area_m2, air_density_kg_m3)
    traction = fx_total >= 0.0
    # the drive split in traction, the brake balance under braking (x * True + y * False is exactly x)
    front = drive_front_fraction * traction + brake_balance_front * (1 - traction)
    fxa = [front * fx_total, (1.0 - front) * fx_total]
    fx = [fxa[0] * share[0], fxa[0] * share[1], fxa[1] * share[2], fxa[1] * share[3]]
    a = 0.5 * (corner_xy_m[0][0] + corner_xy_m[1][0])
    b = -0.5 * (corner_xy_m[2][0] + corner_xy_m[3][0])
    fy_total = mass_kg * f_y
    num = b * fy_total + yaw_moment_required_nm
    if fx_yaw_coupling:
        num = num + sum(fxi * ri[1] for fxi, ri in zip(fx, corner_xy_m, strict=True))
    fy_front = num / (a + b)
    fya = [fy_front, fy_total - fy_front]
    fy = [fya[0] * share[0], fya[0] * share[1], fya[1] * share[2], fya[1] * share[3]]
    floor_sq = std_floor_n**2
    fx_std = [((rel_std * q) * (rel_std * q) + floor_sq) ** 0.5 for q in fx]
    fy_std = [((rel_std * q) * (rel_std * q) + floor_sq) ** 0.5 for q in fy]
    return fx, fy, fx_std, fy_std, fxa, fya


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
