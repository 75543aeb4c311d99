"""WGS84 geodetic coordinates to the local ENU tangent plane around a datum (pymap3d).

The world frame ``map`` of the project is ENU (x east, y north, z up) with its origin at the datum:
the first valid GPS fix unless one is configured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d
from numpy.typing import ArrayLike, NDArray

from suspension_analysis.fusion.errors import FusionError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Datum:
    """Origin of the local ENU frame: WGS84 latitude/longitude in degrees, ellipsoidal altitude in m."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lat_deg) and np.isfinite(self.lon_deg) and np.isfinite(self.alt_m)):
            raise FusionError(f"datum must be finite, got {self}")
        if not -90.0 <= self.lat_deg <= 90.0:
            raise FusionError(f"datum latitude must be in [-90, 90] deg, got {self.lat_deg}")
        if not -180.0 <= self.lon_deg <= 360.0:
            raise FusionError(f"datum longitude must be in [-180, 360] deg, got {self.lon_deg}")


def geodetic_to_enu(lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike, datum: Datum) -> FloatArray:
    """WGS84 (deg, deg, m), each shape (N,), to ENU positions (N, 3) in m relative to ``datum``.

    pymap3d does the exact geodetic -> ECEF -> ENU transform (no flat-earth approximation), so the
    local frame stays exact over a whole circuit and beyond.
    """
    lat = np.asarray(lat_deg, dtype=np.float64)
    lon = np.asarray(lon_deg, dtype=np.float64)
    alt = np.asarray(alt_m, dtype=np.float64)
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, datum.lat_deg, datum.lon_deg, datum.alt_m)
    return np.stack(
        [np.asarray(e, dtype=np.float64), np.asarray(n, dtype=np.float64), np.asarray(u, dtype=np.float64)],
        axis=-1,
    )


def enu_to_geodetic(enu_m: ArrayLike, datum: Datum) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ENU positions (N, 3) in m relative to ``datum`` back to WGS84 (lat deg, lon deg, alt m), each (N,)."""
    p = np.asarray(enu_m, dtype=np.float64)
    if p.shape[-1] != 3:
        raise FusionError(f"ENU positions must have shape (..., 3), got {p.shape}")
    lat, lon, alt = pymap3d.enu2geodetic(
        p[..., 0], p[..., 1], p[..., 2], datum.lat_deg, datum.lon_deg, datum.alt_m
    )
    return (
        np.asarray(lat, dtype=np.float64),
        np.asarray(lon, dtype=np.float64),
        np.asarray(alt, dtype=np.float64),
    )


def ecef_to_enu(ecef_m: ArrayLike, datum: Datum) -> FloatArray:
    """ECEF positions (N, 3) in m to ENU (N, 3) in m relative to ``datum``."""
    p = np.asarray(ecef_m, dtype=np.float64)
    e, n, u = pymap3d.ecef2enu(p[..., 0], p[..., 1], p[..., 2], datum.lat_deg, datum.lon_deg, datum.alt_m)
    return np.stack(
        [np.asarray(e, dtype=np.float64), np.asarray(n, dtype=np.float64), np.asarray(u, dtype=np.float64)],
        axis=-1,
    )


def ecef_to_enu_rotation(datum: Datum) -> FloatArray:
    """Rotation matrix (3, 3) taking ECEF vectors to ENU vectors at ``datum`` (v_enu = M @ v_ecef)."""
    lat = np.radians(datum.lat_deg)
    lon = np.radians(datum.lon_deg)
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    # Standard local-level rotation: rows are the east, north and up unit vectors in ECEF.
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def normal_gravity(lat_deg: float, alt_m: float = 0.0) -> float:
    """WGS84 normal gravity magnitude in m/s^2 at a latitude (deg) and ellipsoidal height (m).

    Somigliana's closed form on the ellipsoid plus the usual second-order free-air correction;
    gives 9.780 m/s^2 at the equator and 9.832 m/s^2 at the poles.
    """
    s2 = np.sin(np.radians(lat_deg)) ** 2
    g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) / np.sqrt(1.0 - 0.00669437999013 * s2)
    # g(h) = g0 [1 - 2 h / a (1 + f + m - 2 f sin^2 lat) + 3 h^2 / a^2]  (a, f: WGS84; m = w^2 a^2 b / GM)
    a, f, m = 6378137.0, 1.0 / 298.257223563, 0.00344978650684
    return float(g0 * (1.0 - 2.0 * alt_m / a * (1.0 + f + m - 2.0 * f * s2) + 3.0 * alt_m**2 / a**2))
