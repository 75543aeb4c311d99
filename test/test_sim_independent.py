"""The independent load truth (sim.independent): the rigid-car formula and its potentiometer travel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.chassis.loads import suspension_loads
from suspension_analysis.chassis.model import arb_roll_stiffness
from suspension_analysis.chassis.vehicle import STANDARD_GRAVITY, Vehicle, load_vehicle
from suspension_analysis.sim.independent import (
    RigidCar,
    formula_travel,
    raceline_path,
    rigid_car_loads,
    unsprung_direct_loads,
)

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def veh() -> Vehicle:
    return load_vehicle(DATA / "vehicle_tumftm_f1.yaml")


def test_formula_by_hand_at_one_point(veh: Vehicle) -> None:
    # F1_Shanghai.ini: m 733, lf 1.968, lr 1.632, h 0.335, s 1.6, CzA 2.20 / 2.68, rho 1.18, g 9.81;
    # 50 m/s braking at 20 m/s^2 in a 15 m/s^2 left turn
    car = RigidCar(733.0, 0.335, 1.968, 1.632, 1.6, 1.6, 2.20, 2.68, 1.18, 9.81)
    # the vehicle file carries the same car (its balance 0.450820 rounds CzA front to 2.2000016)
    np.testing.assert_allclose(rigid_car_loads(RigidCar.from_vehicle(veh), [50.0], [-20.0], [15.0]),
                               rigid_car_loads(car, [50.0], [-20.0], [15.0]), rtol=1e-6)
    fz = rigid_car_loads(car, [50.0], [-20.0], [15.0])[0]
    m, lf, lr, h, s, g = 733.0, 1.968, 1.632, 0.335, 1.6, 9.81
    q = 0.5 * 1.18 * 50.0**2
    fl = m * g * lr / 3.6 / 2 + m * h * 20 / 3.6 / 2 - m * 15 * h * lr / 3.6 / s + q * 2.20 / 2
    rr = m * g * lf / 3.6 / 2 - m * h * 20 / 3.6 / 2 + m * 15 * h * lf / 3.6 / s + q * 2.68 / 2
    np.testing.assert_allclose(fz[[0, 3]], [fl, rr], rtol=1e-12)


def test_formula_balances_weight_and_downforce(veh: Vehicle) -> None:
    car = RigidCar.from_vehicle(veh)
    rng = np.random.default_rng(1)
    v, ax, ay = rng.uniform(0, 80, 50), rng.uniform(-15, 10, 50), rng.uniform(-15, 15, 50)
    fz = rigid_car_loads(car, v, ax, ay)
    np.testing.assert_allclose(fz.sum(axis=1), 733.0 * 9.81 + 0.5 * 1.18 * 4.88 * v**2, rtol=1e-12)
    # lateral transfer split as the static weight: front share lr / l of the roll moment m a_y h
    d_front = (fz[:, 1] - fz[:, 0]) / 2 * 1.6
    np.testing.assert_allclose(d_front, 733.0 * ay * 0.335 * 1.632 / 3.6, rtol=1e-12)
    # and never below 30 N
    assert rigid_car_loads(car, [0.0], [0.0], [60.0]).min() == pytest.approx(30.0)


def test_travel_gives_back_the_loads_through_the_potentiometer_balance(veh: Vehicle) -> None:
    # a slow manoeuvre: the project's potentiometer force balance (spring, bar, damper, unsprung direct
    # inertia) on the formula's travel returns the formula's loads (quasi-static: no wheel acceleration)
    fs = 200.0
    t = np.arange(0, 20, 1 / fs)
    ax = 10 * np.sin(0.4 * t)
    ay = 12 * np.sin(0.3 * t + 1.0)
    v = 40 + 20 * np.sin(0.2 * t)
    fz = rigid_car_loads(RigidCar.from_vehicle(veh, STANDARD_GRAVITY), v, ax, ay)
    xd = formula_travel(veh, fz, ax, ay, fs)
    xw = xd * veh.suspension.motion_ratio
    vw = np.gradient(xw, t, axis=0)
    geo = veh.geometry
    back = suspension_loads(
        xw, vw, np.zeros_like(xw), veh.static_corner_loads_n(), veh.suspension.wheel_rate_n_per_m,
        veh.mass.unsprung_corner_kg(), np.full_like(xw, STANDARD_GRAVITY),
        (float(geo.track_m[0]), float(geo.track_m[1])), arb_roll_stiffness(veh),
        wheel_damping_n_s_per_m=veh.suspension.damping_n_s_per_m,
        unsprung_height_m=np.repeat(veh.tyres.loaded_radius_m, 2),
        specific_force_xy=np.column_stack([ax, ay]), wheelbase_m=geo.wheelbase_m)
    assert np.max(np.abs(back - fz)[int(fs):]) < 2.0  # N, after the first second
    # the unsprung direct part is real and carried outside the springs
    assert np.max(np.abs(unsprung_direct_loads(veh, ax, ay))) > 10.0


def test_raceline_is_closed_and_of_shanghai_length() -> None:
    line = raceline_path(DATA / "tumftm_shanghai_raceline.csv")
    assert 5200 < line.length_m < 5500  # Shanghai International Circuit: 5.451 km (centreline)
    np.testing.assert_allclose(line.position(np.array([0.0]))[0], line.position(np.array([line.length_m]))[0],
                               atol=1e-6)
