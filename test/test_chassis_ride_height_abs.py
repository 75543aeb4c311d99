"""Absolute ride heights (static from the vehicle geometry plus the change), bottoming runs and the
roll / pitch gradients, against hand-computed references."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from suspension_analysis.chassis.ride_height import (
    absolute_ride_height,
    attitude_gradient_deg_per_g,
    bottoming_runs,
)
from suspension_analysis.chassis.vehicle import default_vehicle_path, load_vehicle


def test_static_ride_heights_of_the_bundled_car_by_hand() -> None:
    """The contact patches lie on a plane tilted only in x (left/right symmetric): the road height at a
    point's x is the linear interpolation between the axles' contact z; the ride height is the point's
    z above that (times cos of the 0.38 deg rake)."""
    g = load_vehicle(None).geometry
    xf, zf, xr, zr = 1.4110, -0.3249, -1.6140, -0.3449
    slope = (zf - zr) / (xf - xr)
    expected = []
    for x, z in ((1.211, -0.3145), (1.211, -0.3145), (-1.314, -0.2895), (-1.314, -0.2895)):
        expected.append((z - (zf + slope * (x - xf))) / np.sqrt(1 + slope**2))
    np.testing.assert_allclose(g.static_ride_height_m, expected, rtol=1e-12)
    assert g.static_ride_height_m[0] == pytest.approx(0.0117, abs=1e-4)  # "about 12 mm front"
    assert g.static_ride_height_m[2] == pytest.approx(0.0534, abs=1e-4)  # "53 mm rear"
    assert g.bottoming_ride_height_m == 0.002


def test_bottoming_threshold_is_read_and_checked(tmp_path: Path) -> None:
    data = yaml.safe_load(default_vehicle_path().read_text(encoding="utf-8"))
    for axle in ("front", "rear"):
        data["tyres"]["tir_file"][axle] = str(default_vehicle_path().parent / data["tyres"]["tir_file"][axle])
    del data["geometry"]["bottoming_ride_height_m"]
    path = tmp_path / "car.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    assert load_vehicle(path).geometry.bottoming_ride_height_m == 0.0  # default: the floor on the road
    data["geometry"]["bottoming_ride_height_m"] = "5 mm"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(Exception, match="bottoming_ride_height_m"):
        load_vehicle(path)


def test_absolute_ride_height_and_bottoming_runs() -> None:
    static = np.array([0.012, 0.012, 0.053, 0.053])
    change = np.zeros((10, 4))
    change[2:5, 0] = [-0.011, -0.015, -0.009]  # fl: 1, -3, 3 mm -> one run of two samples at or below 2 mm
    change[7, 0] = -0.010  # fl: exactly 2 mm -> a second run
    change[4, 3] = np.nan  # NaN is not bottoming
    change[:, 2] = -0.06  # rl under the road throughout
    rh = absolute_ride_height(change, static)
    np.testing.assert_allclose(rh[3], [-0.003, 0.012, -0.007, 0.053])
    runs = bottoming_runs(rh, 0.002)
    fl = [r for r in runs if r.corner == 0]
    assert [(r.start, r.end, r.worst) for r in fl] == [(2, 4, 3), (7, 8, 7)]
    assert fl[0].worst_m == pytest.approx(-0.003)
    rl = [r for r in runs if r.corner == 2]
    assert [(r.start, r.end) for r in rl] == [(0, 10)] and rl[0].worst_m == pytest.approx(-0.007)
    assert not [r for r in runs if r.corner in (1, 3)]


def test_gradients_recover_a_known_slope() -> None:
    rng = np.random.default_rng(3)
    ay = rng.uniform(-30.0, 30.0, 4000)
    k_deg_per_g = 1.35
    roll = np.radians(k_deg_per_g * ay / 9.80665) + rng.normal(0.0, 2e-4, ay.size) + 0.001
    assert attitude_gradient_deg_per_g(ay, roll) == pytest.approx(k_deg_per_g, rel=5e-3)
    assert np.isnan(attitude_gradient_deg_per_g(np.full(50, 0.5), np.zeros(50)))  # nothing above 2 m/s^2
