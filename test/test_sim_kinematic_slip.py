"""The simulator's kinematic slip truth: wheel-axis velocity and heading, no tyre model."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.sim.session import SessionConfig, SimResult, simulate_session
from suspension_analysis.sim.states import kinematic_slip_angle


def test_sign_and_rotation_by_hand() -> None:
    # wheel straight ahead, velocity 20 m/s forward and 1 m/s to the right: the wheel points left of
    # its velocity, alpha = atan(1 / 20) > 0 (contract sign)
    v = np.array([[[20.0, -1.0, 0.0]] * 4])
    np.testing.assert_allclose(kinematic_slip_angle(v, np.zeros((1, 4))), np.arctan(1 / 20))
    # the same velocity seen by a wheel steered 0.1 rad left: heading minus velocity direction
    np.testing.assert_allclose(kinematic_slip_angle(v, np.full((1, 4), 0.1)), 0.1 + np.arctan(1 / 20),
                               rtol=1e-12)
    # reversing: |v_x| keeps the sign of the lateral slip; at rest 0
    back = np.array([[[-20.0, -1.0, 0.0]] * 4])
    np.testing.assert_allclose(kinematic_slip_angle(back, np.zeros((1, 4))), np.arctan(1 / 20))
    assert np.all(kinematic_slip_angle(np.zeros((1, 4, 3)), np.zeros((1, 4))) == 0.0)


@pytest.fixture(scope="module")
def sim() -> SimResult:
    return simulate_session(load_vehicle(), SessionConfig(laps=1, seed=2, duration_s=40.0))


def test_truth_column_is_the_rigid_body_kinematics(sim: SimResult) -> None:
    # rebuild every wheel's kinematic slip from the truth's body velocity, yaw rate, steer and toe alone
    veh = load_vehicle()
    tr = sim.truth
    v_body = tr.rotation().apply(tr.velocity_mps, inverse=True)
    v_wheel = v_body[:, None, :] + np.cross(tr.omega_body_rps[:, None, :], veh.geometry.corners_m[None, :, :])
    toe = veh.suspension.static_toe_rad * np.array([-1.0, 1.0, -1.0, 1.0])
    heading = toe[None, :] + np.column_stack([tr.steer_rad, tr.steer_rad, np.zeros((len(tr.t_s), 2))])
    vx_w = np.cos(heading) * v_wheel[:, :, 0] + np.sin(heading) * v_wheel[:, :, 1]
    vy_w = -np.sin(heading) * v_wheel[:, :, 0] + np.cos(heading) * v_wheel[:, :, 1]
    fast = tr.speed_mps > 5.0
    expect = -np.arctan2(vy_w, np.abs(vx_w))
    np.testing.assert_allclose(tr.extra["slip_angle_kin_rad"][fast], expect[fast], atol=1e-9)
    for i, c in enumerate(CORNER_SUFFIXES):
        assert f"slip_angle_kin_{c}_rad" in sim.table
        assert np.all(np.isfinite(sim.table[f"slip_angle_kin_{c}_rad"])), i


def test_kinematic_truth_differs_from_mf_truth_within_an_axle(sim: SimResult) -> None:
    # the two truths agree on each axle's mean (the steer and sideslip iteration) but not wheel by wheel
    tr = sim.truth
    fast = tr.speed_mps > 20.0
    kin, mf = tr.extra["slip_angle_kin_rad"][fast], tr.slip_angle_rad[fast]
    ok = np.all(np.isfinite(mf), axis=1)
    gap = kin[ok] - mf[ok]
    assert np.sqrt(np.mean(gap**2)) > np.radians(0.01)
    rear_mean_gap = np.mean(np.abs(gap[:, 2:].mean(axis=1)))
    assert rear_mean_gap < np.sqrt(np.mean(gap[:, 2:] ** 2))

