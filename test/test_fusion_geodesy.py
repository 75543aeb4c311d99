"""WGS84 <-> local ENU around a datum, normal gravity."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest

from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.geodesy import (
    Datum,
    ecef_to_enu,
    ecef_to_enu_rotation,
    enu_to_geodetic,
    geodetic_to_enu,
    normal_gravity,
)

DATUM = Datum(47.2197, 14.7647, 680.0)


def test_round_trip_over_a_circuit() -> None:
    rng = np.random.default_rng(0)
    enu = rng.uniform(-3000.0, 3000.0, (500, 3)) * np.array([1.0, 1.0, 0.02])
    lat, lon, alt = enu_to_geodetic(enu, DATUM)
    back = geodetic_to_enu(lat, lon, alt, DATUM)
    assert np.allclose(back, enu, atol=1e-6)


def test_north_and_east_scales_match_the_ellipsoid() -> None:
    # WGS84 meridian radius M and prime-vertical radius N at the datum latitude.
    a, e2 = 6378137.0, 6.69437999014e-3
    phi = np.radians(DATUM.lat_deg)
    w = np.sqrt(1.0 - e2 * np.sin(phi) ** 2)
    m_rad = a * (1.0 - e2) / w**3
    n_rad = a / w
    d = 1e-4  # deg: about 11 m, so the curvature term is negligible
    north = geodetic_to_enu([DATUM.lat_deg + d], [DATUM.lon_deg], [DATUM.alt_m], DATUM)[0]
    east = geodetic_to_enu([DATUM.lat_deg], [DATUM.lon_deg + d], [DATUM.alt_m], DATUM)[0]
    assert north[1] == pytest.approx((m_rad + DATUM.alt_m) * np.radians(d), rel=1e-6)
    assert east[0] == pytest.approx((n_rad + DATUM.alt_m) * np.cos(phi) * np.radians(d), rel=1e-6)
    assert abs(north[0]) < 1e-6 and abs(east[1]) < 1e-4


def test_ecef_rotation_is_orthonormal_and_consistent() -> None:
    r = ecef_to_enu_rotation(DATUM)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-14)
    x0, y0, z0 = pymap3d.geodetic2ecef(DATUM.lat_deg, DATUM.lon_deg, DATUM.alt_m)
    v = np.array([12.0, -7.0, 3.0])
    p = np.array([[x0, y0, z0]]) + v
    assert np.allclose(ecef_to_enu(p, DATUM)[0], r @ v, atol=1e-6)


def test_normal_gravity() -> None:
    assert normal_gravity(0.0) == pytest.approx(9.7803253, abs=1e-6)
    assert normal_gravity(90.0) == pytest.approx(9.8321849, abs=1e-6)
    # Free-air gradient about -3.086e-6 s^-2.
    assert normal_gravity(45.0, 1000.0) - normal_gravity(45.0) == pytest.approx(-3.086e-3, rel=2e-3)


def test_bad_datum_raises() -> None:
    with pytest.raises(FusionError):
        Datum(95.0, 0.0, 0.0)
    with pytest.raises(FusionError):
        Datum(float("nan"), 0.0, 0.0)
