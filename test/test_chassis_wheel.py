"""Contact-point speed and camber (chassis.wheel), the attitude helpers of the live node (chassis.frames),
and the live and offline paths on a banked road: one set of equations, camber from the roll relative
to the road."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.frames import roll_pitch, up_in_body
from suspension_analysis.chassis.live import LiveChassisEstimator
from suspension_analysis.chassis.model import ChassisOptions, analyse_chassis
from suspension_analysis.chassis.rigid_body import point_velocity
from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.chassis.wheel import ISO_CAMBER_SIGN, WheelKinematics
from test.helpers.drives import BANK, FS, RADIUS, SPEED, SPRING_ROLL, STATIC, banked_circle

G = 9.80665


def test_frames_equal_scipy() -> None:
    rng = np.random.default_rng(7)
    euler = np.stack([rng.uniform(-np.pi, np.pi, 500), rng.uniform(-1.2, 1.2, 500), rng.uniform(-1, 1, 500)], 1)
    rot = Rotation.from_euler("ZYX", euler)
    q = rot.as_quat()
    got_up = np.array([up_in_body(tuple(x)) for x in q])
    np.testing.assert_allclose(got_up, rot.as_matrix()[:, 2, :], rtol=0, atol=1e-12)
    got_rp = np.array([roll_pitch(tuple(x)) for x in q])
    ref = rot.as_euler("ZYX")
    np.testing.assert_allclose(got_rp, ref[:, [2, 1]], rtol=0, atol=1e-9)


def test_contact_speed_is_the_contact_point_velocity_both_ways() -> None:
    veh = load_vehicle()
    wheels = WheelKinematics.of(veh)
    rng = np.random.default_rng(11)
    v, w = rng.normal(0, 20, (50, 3)), rng.normal(0, 1, (50, 3))
    vec = wheels.contact_speed(v, w)
    np.testing.assert_allclose(vec, point_velocity(v, w, veh.geometry.corners_m)[:, :, 0], rtol=1e-13, atol=1e-12)
    per_sample = np.array([wheels.contact_speed_sample(tuple(a), tuple(b)) for a, b in zip(v, w, strict=True)])
    np.testing.assert_array_equal(per_sample, vec)  # the same expression: bit for bit
    roll = np.r_[rng.normal(0, 0.02, 49), np.nan]
    cam = wheels.camber(roll)
    np.testing.assert_array_equal(np.array([wheels.camber_sample(r) for r in roll]), cam)
    np.testing.assert_allclose(cam[-1], ISO_CAMBER_SIGN * veh.suspension.static_camber_rad)  # NaN: static



def test_live_and_offline_camber_and_contact_speed_agree_on_a_banked_road() -> None:
    veh = load_vehicle()
    n = 1200
    opt = ChassisOptions(static_damper_travel_m=tuple(STATIC))  # type: ignore[arg-type]
    c = veh.geometry.corners_m

    def road_roll(s: dict[str, np.ndarray], fz: np.ndarray) -> np.ndarray:
        """Roll of the plane through the corner heights above the road, dz = -x_w - (Fz - Fz0) / k_t
        (least squares, fitted here with lstsq): the chassis' roll relative to the road."""
        xw = (s["travel"] - STATIC) * veh.suspension.motion_ratio
        dz = -xw - (fz - veh.static_corner_loads_n()) / veh.tyres.vertical_stiffness_n_per_m
        return np.asarray(np.arctan(np.linalg.lstsq(np.column_stack([np.ones(4), c[:, :2]]), dz.T, rcond=None)[0][2]))

    # The attitude that goes with the travels: world roll = bank + the roll above the road, which holds
    # the tyres' deflection under the loads the model finds (a fixed point, two passes to 1e-5 rad).
    roll = SPRING_ROLL
    for _ in range(3):
        s = banked_circle(n, roll)
        off = analyse_chassis(veh, s["t"], s["w"], s["f"], s["rot"], s["v"], s["travel"], opt)
        roll = float(road_roll(s, off.fz_n).mean())
    wheels = WheelKinematics.of(veh, opt.camber_roll_factor)
    static = ISO_CAMBER_SIGN * veh.suspension.static_camber_rad
    world_roll = Rotation.from_matrix(s["rot"]).as_euler("ZYX")[:, 2]
    assert SPRING_ROLL < roll < SPRING_ROLL + 0.03
    # Camber: static plus the roll relative to the road, i.e. the world roll less the road's bank
    np.testing.assert_allclose(off.camber_rad, static + road_roll(s, off.fz_n)[:, None], rtol=0, atol=1e-12)
    np.testing.assert_allclose(off.camber_rad - static, (world_roll - BANK)[:, None] * np.ones(4), atol=1e-4)
    assert np.all(np.abs(off.camber_rad - static - world_roll[:, None]) > 0.9 * BANK)  # not the world's roll

    # The live path: the load estimator's per-sample model gives the roll relative to the road that
    # /chassis/state carries; the slip node turns it and the odometry twist (body axes) into camber and
    # contact speeds with WheelKinematics' per-sample methods.
    live = LiveChassisEstimator(veh, opt, FS)
    v_body = np.einsum("nji,nj->ni", s["rot"], s["v"])
    cam_live, vx_live = np.empty((n, 4)), np.empty((n, 4))
    for i in range(n):
        st = live.step(s["t"][i], s["w"][i], s["f"][i], up_in_body(tuple(s["quat"][i])), v_body[i], s["travel"][i])
        cam_live[i] = wheels.camber_sample(st.roll_road_rad)
        vx_live[i] = wheels.contact_speed_sample(v_body[i], s["w"][i])
    settled = slice(int(FS), None)  # after the causal filters' start (1 s)
    np.testing.assert_allclose(cam_live[settled], off.camber_rad[settled], rtol=0, atol=1e-9)
    vx_off = wheels.contact_speed(v_body, s["w"])  # what run_pipeline inverts the tyres at
    np.testing.assert_array_equal(vx_live, vx_off)
    np.testing.assert_allclose(vx_off, off.wheel_velocity_mps[:, :, 0], rtol=1e-12)
    # on a left-hand circle the outside (right) contact points run faster, by yaw rate x track
    track = c[0, 1] - c[1, 1]
    np.testing.assert_allclose(vx_off[:, 1] - vx_off[:, 0], np.cos(world_roll) * SPEED / RADIUS * track,
                               rtol=1e-9)


@pytest.mark.parametrize("factor", [0.0, 0.6])
def test_camber_roll_factor_scales_the_road_roll(factor: float) -> None:
    veh = load_vehicle()
    wheels = WheelKinematics.of(veh, factor)
    np.testing.assert_allclose(
        wheels.camber(np.array([0.01])), (ISO_CAMBER_SIGN * veh.suspension.static_camber_rad + factor * 0.01)[None]
    )


def test_live_roll_without_potentiometers_is_the_road_relative_one() -> None:
    """No potentiometers (the load estimator's ``no_travel`` samples): /chassis/state's roll is the
    kinematic one, relative to the road, not the odometry's world roll, which holds the bank.

    Reference, independent of the implementation: the ride-height points' exact world heights
    ``(R r_i)_z`` less their start (the integral of their vertical velocity), high-passed by scipy's causal
    2nd-order Butterworth at the cut-off, and the roll of their least-squares plane (lstsq). Tolerances:
    against it, the trapezoid rule's error on the 2 Hz wobble at 200 Hz, ``(omega h)^2 / 12 = 3.3e-4`` of
    its 0.02 rad: 6.6e-6 rad, taken as 1e-5. Against the road-relative roll high-passed the same way: the
    plane's slope is ``sin(BANK + phi)``, whose change is ``cos(BANK) phi - sin(BANK) phi^2 / 2 + ...``:
    ``(1 - cos BANK) |phi|`` = 1.0e-4 plus ``BANK |phi|^2 / 2`` = 4.1e-5 at |phi| = 0.02 (wobble) + 0.012
    (SPRING_ROLL, removed as it is steady), plus the trapezoid's 7e-6: 1.5e-4, taken as 2e-4 rad. The
    world roll is off by BANK = 0.08 rad.
    """
    from scipy.signal import butter, sosfilt

    veh = load_vehicle()
    n = int(8 * FS)
    s = banked_circle(n, SPRING_ROLL, wobble_rad=0.02, wobble_hz=2.0)
    opt = ChassisOptions()
    live = LiveChassisEstimator(veh, opt, FS)
    v_body = np.einsum("nji,nj->ni", s["rot"], s["v"])
    rows = [
        live.step(s["t"][i], s["w"][i], s["f"][i], up_in_body(tuple(s["quat"][i])), v_body[i], None)
        for i in range(n)
    ]
    roll = np.array([r.roll_road_rad for r in rows])
    pitch = np.array([r.pitch_road_rad for r in rows])
    p = veh.geometry.ride_height_points_m
    z = np.einsum("nj,ij->ni", s["rot"][:, 2, :], p)  # (R r_i)_z, (N, 4)
    sos = butter(2, opt.kinematic_highpass_hz, "highpass", fs=FS, output="sos")
    zh = sosfilt(sos, z - z[0], axis=0)
    coef = np.linalg.lstsq(np.column_stack([np.ones(4), p[:, :2]]), zh.T, rcond=None)[0]
    np.testing.assert_allclose(roll, np.arctan(coef[2]), rtol=0, atol=1e-5)
    np.testing.assert_allclose(pitch, np.arctan(-coef[1]), rtol=0, atol=1e-5)
    road = sosfilt(sos, s["roll_road"] - s["roll_road"][0])
    np.testing.assert_allclose(roll, road, rtol=0, atol=2e-4)
    world = np.array([roll_pitch(tuple(q))[0] for q in s["quat"]])
    assert np.all(np.abs(roll - world) > 0.9 * BANK)  # not the world's roll
    settled = slice(int(3 * FS), None)  # the 0.5 Hz high-pass's start, ~10 time constants of 0.3 s
    assert np.ptp(roll[settled]) > 0.9 * 2 * 0.02  # the wobble is there, with its amplitude
