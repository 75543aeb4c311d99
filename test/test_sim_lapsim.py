"""QSS lap simulation against closed-form cornering speeds."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle
from suspension_analysis.sim.errors import SimError
from suspension_analysis.sim.lapsim import LapSimParams, constant_radius_speed, speed_profile
from suspension_analysis.sim.track import circle_track


def _wide(v: Vehicle) -> Vehicle:
    """The LMP1 with 2 m tracks and a 0.2 m CoG so that grip, not wheel lift, limits cornering."""
    c = v.geometry.corners_m.copy()
    c[:, 1] = np.sign(c[:, 1]) * 1.0
    c[:, 2] = -0.2
    rh = v.geometry.ride_height_points_m.copy()
    rh[:, 2] = -0.15
    # no drag or rolling resistance: on a circle they would take longitudinal grip from the ellipse
    return replace(v, geometry=replace(v.geometry, corners_m=c, ride_height_points_m=rh),
                   aero=replace(v.aero, cda_m2=0.0))


@pytest.mark.parametrize("radius", [30.0, 60.0, 100.0])
@pytest.mark.parametrize("sens", [0.0, 0.12])
def test_constant_radius_speed_matches_analytic(radius: float, sens: float) -> None:
    v = _wide(load_vehicle())
    p = LapSimParams(mu_y=1.9, load_sensitivity=sens, lift_margin=0.0, rolling_resistance=0.0)
    prof = speed_profile(circle_track(radius).centreline, v, p, n_laps=1)
    expect = constant_radius_speed(radius, v, 1.9, sens, p.g)
    # closed form with aero, written out independently: m v^2 / R = mu (m g + 0.5 rho CzA v^2) (sens = 0)
    if sens == 0.0:
        cza = v.aero.cza_m2.sum() * v.aero.air_density_kg_per_m3 / 2
        m = v.mass.total_kg
        assert expect == pytest.approx(np.sqrt(1.9 * m * p.g / (m / radius - 1.9 * cza)), rel=1e-12)
    np.testing.assert_allclose(prof.v_mps, expect, rtol=2e-3)
    # constant speed: the forward/backward passes change nothing
    assert np.ptp(prof.v_mps) < 1e-3 * expect


def test_downforce_raises_corner_speed() -> None:
    v = _wide(load_vehicle())
    no_aero = replace(v, aero=replace(v.aero, cza_m2=np.zeros(2)))
    p = LapSimParams(load_sensitivity=0.0, lift_margin=0.0, rolling_resistance=0.0)
    r = 150.0
    v0 = speed_profile(circle_track(r).centreline, no_aero, p).v_mps.mean()
    assert v0 == pytest.approx(np.sqrt(p.mu_y * p.g * r), rel=2e-3)  # v^2 / R = mu g
    assert speed_profile(circle_track(r).centreline, v, p).v_mps.mean() > 1.2 * v0


def test_wheel_lift_limit_on_narrow_track() -> None:
    """With the study's tracks the inner wheel would lift before the tyres saturate in a slow corner."""
    v = load_vehicle()
    p = LapSimParams(mu_y=1.9, load_sensitivity=0.0, lift_margin=0.3)
    r = 25.0
    vq = speed_profile(circle_track(r).centreline, v, p).v_mps.mean()
    assert vq < constant_radius_speed(r, v, 1.9) * 0.99
    # at that speed the critical axle's inner wheel keeps exactly 30 % of its load (share from roll stiffness)
    share = np.array([v.roll_stiffness_share_front(), 1 - v.roll_stiffness_share_front()])
    axle = v.static_corner_loads_n(p.g).reshape(2, 2).sum(1) + v.aero.downforce_n(vq)[0]
    inner = axle / 2 - share * v.mass.total_kg * vq**2 / r * v.geometry.cog_height_m / v.geometry.track_m
    assert np.min(inner / (axle / 2)) == pytest.approx(0.3, abs=5e-3)


def test_standing_start_and_braking_limits() -> None:
    v = load_vehicle()
    prof = speed_profile(circle_track(400.0).centreline, v, LapSimParams(), n_laps=1, v_start_mps=0.0)
    assert prof.v_mps[0] == 0.0
    assert np.all(np.diff(prof.t_s) > 0)
    # launch: traction limit of the rear axle, below mu_x g
    assert 0.5 * 9.81 < prof.ax_mps2[5] < 1.8 * 9.81


def test_bad_params() -> None:
    with pytest.raises(SimError, match="mu_y"):
        LapSimParams(mu_y=0.0)
    with pytest.raises(SimError, match="n_laps"):
        speed_profile(circle_track(100.0).centreline, load_vehicle(), LapSimParams(), n_laps=0)
