"""Consistency of the simulator's truth: kinematics, load sums and steady-state load transfer."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.vehicle import STANDARD_GRAVITY, load_vehicle
from suspension_analysis.sim.lapsim import SpeedProfile
from suspension_analysis.sim.road import RoadParams, iso8608_profile
from suspension_analysis.sim.session import SessionConfig, SimResult, simulate_session
from suspension_analysis.sim.states import Truth, simulate_truth
from suspension_analysis.sim.track import circle_track

G = STANDARD_GRAVITY


@pytest.fixture(scope="module")
def session() -> SimResult:
    return simulate_session(load_vehicle(), SessionConfig(laps=1, duration_s=60.0, seed=3))


def test_integrated_acceleration_reproduces_velocity_and_position(session: SimResult) -> None:
    tr = session.truth
    v = tr.velocity_mps[0] + cumulative_trapezoid(tr.acceleration_mps2, tr.t_s, axis=0, initial=0)
    p = tr.position_m[0] + cumulative_trapezoid(tr.velocity_mps, tr.t_s, axis=0, initial=0)
    assert np.abs(v - tr.velocity_mps).max() < 0.01    # m/s after 60 s at up to 90 m/s
    assert np.abs(p - tr.position_m).max() < 0.005     # m


def test_body_rates_reproduce_attitude(session: SimResult) -> None:
    tr = session.truth
    rot = tr.rotation()
    # relative rotation between samples vs the mean body rate times dt (midpoint rule)
    dt = np.diff(tr.t_s)
    step = (rot[:-1].inv() * rot[1:]).as_rotvec()
    mid = 0.5 * (tr.omega_body_rps[:-1] + tr.omega_body_rps[1:]) * dt[:, None]
    assert np.abs(step - mid).max() < 2e-6
    # and integrating the gyro truth over the whole run keeps the attitude within 0.05 deg
    r = rot[0]
    for k in range(0, len(mid), 1):  # one composition per sample: the rotation chain is sequential
        r = r * Rotation.from_rotvec(mid[k])
    assert np.degrees((r.inv() * rot[-1]).magnitude()) < 0.05


def test_specific_force_is_acceleration_minus_gravity(session: SimResult) -> None:
    tr = session.truth
    f = tr.rotation().apply(tr.specific_force_body_mps2)
    np.testing.assert_allclose(f, tr.acceleration_mps2 - [0, 0, -G], atol=1e-9)
    # at rest on the start line the accelerometer reads +g on z (level road, small rake)
    assert np.linalg.norm(tr.specific_force_body_mps2[0]) == pytest.approx(G, rel=1e-9)


def test_loads_sum_to_weight_plus_downforce_plus_inertia(session: SimResult) -> None:
    tr = session.truth
    v = load_vehicle()
    fz_road = tr.extra["specific_force_road_mps2"][:, 2]
    mu = v.mass.unsprung_corner_kg()
    expect = (v.mass.total_kg * fz_road + tr.downforce_n.sum(1) + v.mass.sprung_total_kg
              * tr.extra["heave_accel_mps2"] + tr.extra["unsprung_accel_mps2"] @ mu)
    np.testing.assert_allclose(tr.fz_n.sum(1), expect, rtol=1e-6)
    # at rest: the static loads (to 0.05 %: the start line's 0.4 % grade shifts a little load rearward)
    np.testing.assert_allclose(tr.fz_n[0], v.static_corner_loads_n(G), rtol=5e-4)


def _circle_truth(radius: float, speed: float, duration: float = 6.0) -> Truth:
    veh = load_vehicle()
    line = circle_track(radius, ds_m=0.5).centreline
    t = np.linspace(0.0, duration + 1.0, 200)
    prof = SpeedProfile(s_m=speed * t, v_mps=np.full_like(t, speed), t_s=t, ax_mps2=np.zeros_like(t),
                        v_limit_mps=np.full_like(t, speed))
    road = iso8608_profile(line.length_m, RoadParams(gd_n0_m3=0.0), np.random.default_rng(0))
    return simulate_truth(veh, line, prof, road, 500.0, 0.0, duration)


def test_constant_radius_lateral_load_transfer_matches_steady_state() -> None:
    v = load_vehicle()
    radius, speed = 100.0, 40.0
    tr = _circle_truth(radius, speed)
    late = tr.t_s > tr.t_s[-1] - 1.0   # ride transients (4 Hz, 35 % damping) have died out
    fz = tr.fz_n[late].mean(0)
    ay = speed**2 / radius
    m, ms = v.mass.total_kg, v.mass.sprung_total_kg
    h = v.geometry.cog_height_m
    r = v.tyres.loaded_radius_m
    mu_axle = v.mass.unsprung_kg
    hs = (m * h - mu_axle @ r) / ms
    # closed form: elastic transfer m_s ay h_s split by the series (suspension + tyre) roll stiffness,
    # plus each axle's unsprung mass transferring its own m_u ay r directly
    ks = v.suspension.roll_stiffness_n_m_per_rad
    kt = v.tyres.vertical_stiffness_n_per_m[[0, 2]] * v.geometry.track_m**2 / 2
    keff = ks * kt / (ks + kt)
    share = keff / keff.sum()
    dfz = (ms * ay * hs * share + mu_axle * ay * r) / v.geometry.track_m
    got = np.array([fz[1] - fz[0], fz[3] - fz[2]]) / 2  # right (outer in a left turn) minus left, halved
    np.testing.assert_allclose(got, dfz, rtol=5e-3)
    # and the body roll: m_s ay h_s / (K_f + K_r) with the series stiffnesses
    assert tr.ride_roll_rad[late].mean() == pytest.approx(ms * ay * hs / keff.sum(), rel=5e-3)
    # loads sum to weight + downforce in the steady state on a flat circle
    w = m * G
    assert fz.sum() == pytest.approx(w + v.aero.downforce_n(speed).sum(), rel=1e-6)


def test_truth_table_columns_and_rate(session: SimResult) -> None:
    from suspension_analysis.sim.session import RESULT_COLUMNS
    names = list(session.table)
    assert tuple(names[:len(RESULT_COLUMNS)]) == RESULT_COLUMNS
    t = session.table["t_s"]
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), 1 / 200.0, atol=1e-9)
    speed = np.hypot(np.hypot(session.table["vx_mps"], session.table["vy_mps"]), session.table["vz_mps"])
    np.testing.assert_allclose(speed, session.table["speed_mps"], rtol=1e-12)
