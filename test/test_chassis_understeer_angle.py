"""The understeer angle from a logged steering angle (delta - L r / V, SAE J266): the steady-state
bicycle model, a pure transient, the kinematic identity with the axle slip difference (closed form and
the simulator's truth), the live per-sample form, the vehicle file's steering section and the ``steer``
input read from bags."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.chassis.balance import (
    STEER_SPEED_MIN_MPS,
    balance_flag,
    steer_understeer_angle,
    steer_understeer_state,
    understeer_angle,
)
from suspension_analysis.chassis.errors import VehicleFileError
from suspension_analysis.chassis.vehicle import Steering, default_vehicle_path, load_vehicle, vehicle_from_dict
from suspension_analysis.io import SteerArrays, TopicStream, TopicTypeError, read_session, write_bag
from suspension_analysis.io.contract import input_streams
from suspension_analysis.io.writer import stamp_columns
from suspension_analysis.topics import STEER_JOINT_TYPE, STEER_TOPIC
from test.helpers.bags import make_session

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "bags" / "sample_lmp1"

# Linear bicycle model: CoG to front / rear axle, axle cornering stiffness; K > 0 understeers.
MASS_KG, A_M, B_M = 900.0, 1.4, 1.6
L_M = A_M + B_M
CF, CR = 2.0 * 80e3, 2.0 * 120e3
K_RAD_PER_MPS2 = MASS_KG / L_M * (B_M / CF - A_M / CR)


def bicycle_slips(delta: np.ndarray, beta: np.ndarray, r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, 4) slip angles (contract sign: + wheel left of its velocity) of the small-angle bicycle:
    alpha_f = delta - beta - a r / V, alpha_r = -beta + b r / V, both wheels of an axle alike."""
    af = delta - beta - A_M * r / v
    ar = -beta + B_M * r / v
    return np.column_stack([af, af, ar, ar])


@pytest.mark.parametrize("left", [True, False])
@pytest.mark.parametrize(("radius_m", "speed_mps"), [(50.0, 20.0), (150.0, 50.0)])
def test_a_constant_radius_understeering_car_is_positive_in_both_directions(
    left: bool, radius_m: float, speed_mps: float
) -> None:
    sign = 1.0 if left else -1.0
    ay = speed_mps**2 / radius_m
    n = 40
    # steady state of the bicycle model: delta = L / R + K a_y (signed by the turn)
    delta = np.full(n, sign * (L_M / radius_m + K_RAD_PER_MPS2 * ay))
    r = np.full(n, sign * speed_mps / radius_m)
    v = np.full(n, speed_mps)
    u = steer_understeer_angle(delta, r, v, L_M)
    np.testing.assert_allclose(u, K_RAD_PER_MPS2 * ay, rtol=1e-9)
    assert K_RAD_PER_MPS2 > 0 and np.all(u > 0)
    # the axle slip measure of the same car agrees (rear slip from the force balance: beta follows)
    alpha_r = sign * MASS_KG * ay * A_M / L_M / CR
    beta = B_M * r / v - alpha_r
    slip = bicycle_slips(delta, beta, r, v)
    np.testing.assert_allclose(understeer_angle(slip, r), u, rtol=1e-9)


def test_a_pure_transient_of_a_neutral_car_gives_zero() -> None:
    t = np.linspace(0.0, 1.0, 201)
    v = np.full(t.size, 40.0)
    r = 0.6 * np.sin(np.pi * t) + 0.06  # turn-in and unwind
    r_dot = np.gradient(r, t)
    assert np.abs(r_dot).max() > 1.5  # rad/s^2: a yaw moment of ~2 kN*m on a 1200 kg*m^2 car
    s = 0.03 * np.sin(np.pi * t)  # both axles at the same slip: the neutral car
    beta = B_M * r / v - s  # from alpha_r = -beta + b r / V = s
    delta = s + beta + A_M * r / v  # from alpha_f = delta - beta - a r / V = s
    slip = bicycle_slips(delta, beta, r, v)
    np.testing.assert_allclose(slip[:, 0], slip[:, 2], atol=1e-15)
    np.testing.assert_allclose(steer_understeer_angle(delta, r, v, L_M), 0.0, atol=1e-12)
    np.testing.assert_allclose(understeer_angle(slip, r), 0.0, atol=1e-12)
    flag = balance_flag(1200.0 * r_dot, r, threshold_nm=250.0)
    assert (flag == 2).any() and (flag == 1).any()  # while the transient yaw moment flags turn-in and unwind


def test_the_steer_angle_equals_the_axle_slip_difference_at_every_instant() -> None:
    rng = np.random.default_rng(11)
    n = 500
    v = rng.uniform(10.0, 80.0, n)
    r = rng.normal(0.0, 0.5, n)
    beta = rng.normal(0.0, 0.03, n)
    delta = rng.normal(0.0, 0.05, n)
    slip = bicycle_slips(delta, beta, r, v)
    np.testing.assert_allclose(steer_understeer_angle(delta, r, v, L_M), understeer_angle(slip, r), atol=1e-15)


def test_the_simulator_truth_steer_matches_its_kinematic_axle_slips() -> None:
    """The simulator steers its front wheels (truth ``steer_rad``) so that each axle's mean kinematic
    slip is the MF one: the steer angle's understeer is that slip difference to within the small-angle
    approximation (well under 1 mrad)."""
    d = np.genfromtxt(SAMPLE / "truth.csv.gz", delimiter=",", names=True)
    wheelbase = load_vehicle().geometry.wheelbase_m
    kin = np.column_stack([d[f"slip_angle_kin_{c}_rad"] for c in ("fl", "fr", "rl", "rr")])
    u_slip = understeer_angle(kin, d["wz_rps"])
    u_steer = steer_understeer_angle(d["steer_rad"], d["wz_rps"], d["speed_mps"], wheelbase)
    m = np.isfinite(u_slip) & np.isfinite(u_steer) & (np.abs(d["wz_rps"]) > 0.05)
    assert m.sum() > 3000
    assert np.abs(u_slip[m]).max() > 0.02  # the car does understeer in the corners
    assert np.sqrt(np.mean((u_slip[m] - u_steer[m]) ** 2)) < 2e-4
    assert np.abs(u_slip[m] - u_steer[m]).max() < 1e-3


def test_straight_low_speed_and_missing_steer() -> None:
    u = steer_understeer_angle(np.array([0.1, 0.1, np.nan, 0.1, 0.1]), np.array([0.01, 0.3, 0.3, 0.3, np.nan]),
                               np.array([30.0, 1.0, 30.0, 30.0, 30.0]), L_M)
    assert u[0] == 0.0  # straight (|r| below the chassis threshold)
    assert math.isnan(u[1]) and 1.0 < STEER_SPEED_MIN_MPS  # walking pace: L r / V undefined
    assert math.isnan(u[2])  # no steering angle
    assert u[3] == pytest.approx(0.1 - L_M * 0.3 / 30.0)
    assert math.isnan(u[4])


def test_live_per_sample_equals_the_vectorised_form() -> None:
    rng = np.random.default_rng(5)
    n = 400
    delta = rng.normal(0.0, 0.05, n)
    r = rng.normal(0.0, 0.3, n)
    v = rng.uniform(0.0, 60.0, n)
    delta[::37] = np.nan
    v[::41] = np.nan
    vec = steer_understeer_angle(delta, r, v, L_M)
    one = [steer_understeer_state(float(delta[i]), float(r[i]), float(v[i]), L_M) for i in range(n)]
    assert all(isinstance(x, float) for x in one)
    np.testing.assert_array_equal(vec, np.array(one))


def vehicle_doc() -> dict:
    import yaml  # noqa: PLC0415

    return yaml.safe_load(default_vehicle_path().read_text(encoding="utf-8"))


def test_the_vehicle_file_steering_section() -> None:
    doc = vehicle_doc()
    assert vehicle_from_dict(doc).steering == Steering("wheel", 1.0, None)
    del doc["steering"]
    assert vehicle_from_dict(doc).steering == Steering()
    doc["steering"] = {"signal": "handwheel", "ratio": 12.0, "joint_name": "steering_wheel"}
    s = vehicle_from_dict(doc).steering
    assert s == Steering("handwheel", 12.0, "steering_wheel")
    assert s.road_wheel_rad(np.array([1.2, -2.4])).tolist() == pytest.approx([0.1, -0.2])
    assert s.road_wheel_rad(0.6) == pytest.approx(0.05)
    bad = [
        ({"signal": "wheel", "ratio": 12.0}, "steering.ratio: is 12 but signal is wheel"),
        ({"signal": "handwheel"}, "steering.ratio: missing key"),
        ({"signal": "handwheel", "ratio": 0.08}, "steering.ratio: must be >= 1.0"),
        ({"signal": "rack"}, "steering.signal: must be one of wheel, handwheel"),
        ({"signal": "wheel", "ratoi": 1.0}, "steering: unknown key"),
        ({"joint_name": 3}, "steering.joint_name: must be a non-empty string"),
    ]
    for section, needle in bad:
        doc["steering"] = section
        with pytest.raises(VehicleFileError, match=needle):
            vehicle_from_dict(doc, source="car.yaml")


def joint_stream(stamp_ns: np.ndarray, names: list[str], position: np.ndarray, topic: str) -> TopicStream:
    values = stamp_columns(stamp_ns, "base_link")
    values["name"] = names
    values["position"] = position
    values["velocity"] = np.zeros((len(stamp_ns), 0))
    values["effort"] = np.zeros((len(stamp_ns), 0))
    return TopicStream(topic, STEER_JOINT_TYPE, stamp_ns, values)


def test_the_steer_input_is_read_from_float64_and_joint_state(tmp_path: Path) -> None:
    base = make_session()
    t = base.imu.stamp_ns[::4]
    angle = 0.05 * np.sin(np.arange(t.size) * 0.1)
    session = replace(base, steer=SteerArrays(t, angle))
    back = read_session(write_bag(tmp_path / "f64", input_streams(session)))
    assert back.steer is not None and back.topics["steer"] == STEER_TOPIC
    np.testing.assert_array_equal(back.steer.stamp_ns, t)  # Float64: the log time is the stamp
    np.testing.assert_array_equal(back.steer.angle_rad, angle)
    assert back.repairs[STEER_TOPIC]["kept"] == t.size
    assert read_session(write_bag(tmp_path / "none", input_streams(base))).steer is None
    # JointState: the named joint (here the second), and position[0] without a name
    pos = np.column_stack([np.full(t.size, 9.0), angle])
    streams = [*input_streams(base), joint_stream(t, ["throttle", "steering"], pos, "/car/joints")]
    bag = write_bag(tmp_path / "js", streams)
    named = read_session(bag, topics={"steer": "/car/joints"}, steering=Steering("handwheel", 10.0, "steering"))
    assert named.steer is not None
    np.testing.assert_array_equal(named.steer.angle_rad, angle)
    first = read_session(bag, topics={"steer": "/car/joints"})
    assert first.steer is not None and np.all(first.steer.angle_rad == 9.0)
    with pytest.raises(TopicTypeError, match="JointState names hold no 'wheel_angle'.*steering.joint_name"):
        read_session(bag, topics={"steer": "/car/joints"}, steering=Steering(joint_name="wheel_angle"))


def test_the_pipeline_reads_the_steer_of_the_sample_session() -> None:
    """The simulator's truth steer fed as the ``steer`` input of the sample bag: the results' understeer
    angle is the truth's (estimated yaw rate and speed) and NaN without the input; the handwheel ratio
    of the vehicle file scales the signal."""
    from suspension_analysis.pipeline import run_pipeline  # noqa: PLC0415
    from suspension_analysis.report.models import load_models  # noqa: PLC0415

    d = np.genfromtxt(SAMPLE / "truth.csv.gz", delimiter=",", names=True)
    vehicle, tf, tr, _ = load_models(None, None)
    s = read_session(SAMPLE / "bag")
    t0 = int(s.imu.stamp_ns[0])
    steer = SteerArrays(t0 + np.round(d["t_s"] * 1e9).astype(np.int64), d["steer_rad"])
    plain = run_pipeline(s, vehicle, tf, tr).columns
    assert np.isnan(plain["understeer_angle_rad"]).all() and np.isnan(plain["steer_rad"]).all()
    cols = run_pipeline(replace(s, steer=steer), vehicle, tf, tr).columns
    truth = steer_understeer_angle(d["steer_rad"], d["wz_rps"], d["speed_mps"], vehicle.geometry.wheelbase_m)
    est = cols["understeer_angle_rad"]
    ref = np.interp(cols["t_s"], d["t_s"], truth)
    m = np.isfinite(est) & np.isfinite(ref)
    assert m.mean() > 0.9
    assert np.sqrt(np.mean((est[m] - ref[m]) ** 2)) < 5e-4
    # a steering-wheel signal at ratio 12 gives the same road-wheel angle
    hand = replace(vehicle, steering=Steering("handwheel", 12.0))
    cols12 = run_pipeline(replace(s, steer=replace(steer, angle_rad=12.0 * d["steer_rad"])), hand, tf, tr).columns
    np.testing.assert_allclose(cols12["steer_rad"], cols["steer_rad"], rtol=1e-12, equal_nan=True)
