"""Whole pipeline (fusion -> chassis -> tyre) on a constant-radius steady-state session, in closed form.

The car drives a circle at constant speed: lateral acceleration v^2/R, yaw rate v/R, no roll or pitch. Its
steady-state corner loads follow the textbook load transfer (static + lateral transfer split by the
roll stiffness of suspension and tyres in series + aero per axle) computed here independently of the
chassis code; the potentiometers read the wheel travels that carry those loads through springs and
anti-roll bars. The fused loads must match to 0.5 %.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle
from suspension_analysis.fusion.geodesy import Datum, enu_to_geodetic, normal_gravity
from suspension_analysis.io.arrays import ImuArrays, NavSatFixArrays, SessionArrays, TravelArrays, TwistArrays
from suspension_analysis.pipeline import RESULTS_COLUMNS, PipelineResult, run_pipeline
from suspension_analysis.tyre.model import TyreModel, load_tir
from test.helpers.chassis import STATIC_TRAVEL, closed_form_loads, wheel_travel_for

DATUM = Datum(47.0, 8.0, 400.0)
RADIUS, SPEED = 120.0, 40.0
T0, T_RAMP = 5.0, 10.0


def speed_profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standstill for T0 s, a cosine ramp to SPEED over T_RAMP s, then constant: (distance, speed, accel)."""
    tau = np.clip(t - T0, 0.0, T_RAMP)
    v = 0.5 * SPEED * (1 - np.cos(np.pi * tau / T_RAMP))
    a = np.where(
        (t > T0) & (t < T0 + T_RAMP), 0.5 * SPEED * np.pi / T_RAMP * np.sin(np.pi * tau / T_RAMP), 0.0
    )
    s = 0.5 * SPEED * (tau - T_RAMP / np.pi * np.sin(np.pi * tau / T_RAMP)) + SPEED * np.clip(
        t - T0 - T_RAMP, 0, None
    )
    return s, v, a


def steady_session(veh: Vehicle, duration_s: float = 50.0) -> tuple[SessionArrays, np.ndarray]:
    """The session (standstill, ramp, steady circle) and the closed-form steady-state corner loads."""
    g = normal_gravity(DATUM.lat_deg, DATUM.alt_m)
    t = np.arange(0.0, duration_s, 0.005)
    s, v, a = speed_profile(t)
    ns = (t * 1e9).astype(np.int64) + 1_000_000_000
    f = np.stack([a, v * v / RADIUS, np.full_like(t, g)], axis=1)
    gyro = np.stack([np.zeros_like(t), np.zeros_like(t), v / RADIUS], axis=1)
    imu = ImuArrays(ns, gyro, f)
    tg = np.arange(0.0, duration_s, 0.1)
    sg, vg, _ = speed_profile(tg)
    th = sg / RADIUS - np.pi / 2  # start at (0, -R) heading east
    enu = np.stack([RADIUS * np.cos(th), RADIUS * np.sin(th) + RADIUS, np.zeros_like(tg)], axis=1)
    yaw_g = th + np.pi / 2
    lever = veh.geometry.gps_lever_arm_m
    ant = enu + np.stack(
        [
            np.cos(yaw_g) * lever[0] - np.sin(yaw_g) * lever[1],
            np.sin(yaw_g) * lever[0] + np.cos(yaw_g) * lever[1],
            np.full_like(tg, lever[2]),
        ],
        axis=1,
    )
    lat, lon, alt = enu_to_geodetic(ant, DATUM)
    cov = np.tile(np.diag([0.01, 0.01, 0.04]).ravel(), (tg.size, 1))
    fix = NavSatFixArrays(
        (tg * 1e9).astype(np.int64) + 1_000_000_000,
        lat,
        lon,
        alt,
        position_covariance=cov,
        position_covariance_type=np.full(tg.size, 2, np.uint8),
    )
    vel_enu = vg[:, None] * np.stack([np.cos(yaw_g), np.sin(yaw_g), np.zeros_like(tg)], axis=1)
    vel = TwistArrays(
        fix.stamp_ns.copy(),
        vel_enu,
        covariance=np.tile(np.diag([0.01, 0.01, 0.01, 0, 0, 0]).ravel(), (tg.size, 1)),
    )
    fz_ss = closed_form_loads(veh, SPEED**2 / RADIUS, SPEED, g)
    # Potentiometers: the travel that carries the closed-form loads at every sample (longitudinal
    # transfer m a h / L during the ramp included).
    c = veh.geometry.corners_m
    d_long = veh.mass.total_kg * a * (-c[:, 2].mean()) / (c[0, 0] - c[2, 0])
    travel_m = np.empty((t.size, 4))
    for k in np.unique(np.round(v, 9), return_index=True)[1]:  # one solve per distinct speed
        sel = np.round(v, 9) == np.round(v[k], 9)
        fz_k = closed_form_loads(veh, v[k] ** 2 / RADIUS, v[k], g)
        for j in np.flatnonzero(sel):
            fz_j = fz_k + 0.5 * d_long[j] * np.array([-1.0, -1.0, 1.0, 1.0])
            xw_j = wheel_travel_for(veh, fz_j - veh.static_corner_loads_n(g), v[k] ** 2 / RADIUS, a[j])
            travel_m[j] = STATIC_TRAVEL + xw_j / veh.suspension.motion_ratio
    travel = TravelArrays(ns.copy(), travel_m)
    return SessionArrays(imu, fix, vel, travel), fz_ss


@pytest.fixture(scope="module")
def tyre(shared_data: Callable[..., Path]) -> TyreModel:
    return load_tir(shared_data("tyre", "MagicFormula61_Parameters.tir"))


@pytest.fixture(scope="module")
def result(tyre: TyreModel) -> tuple[PipelineResult, np.ndarray, Vehicle]:
    veh = load_vehicle()
    session, fz = steady_session(veh)
    return run_pipeline(session, veh, tyre, tyre, lap_times_s=[(5.0, 25.0)]), fz, veh


def test_columns_are_the_contract(result: tuple[PipelineResult, np.ndarray, Vehicle]) -> None:
    res = result[0]
    assert tuple(res.columns)[: len(RESULTS_COLUMNS)] == RESULTS_COLUMNS
    n = res.columns["t_s"].size
    assert n > 7000 and all(v.shape == (n,) for v in res.columns.values())
    assert res.columns["t_s"][0] == pytest.approx(0.0)
    assert len(res.laps) == 1 and res.laps[0]["time_s"] == pytest.approx(20.0)


def test_steady_state_loads_match_closed_form(result: tuple[PipelineResult, np.ndarray, Vehicle]) -> None:
    res, fz, _ = result
    mid = (res.columns["t_s"] > 20) & (res.columns["t_s"] < 45)
    static = result[2].static_corner_loads_n()
    for i, c in enumerate(CORNER_SUFFIXES):
        for prefix in ("fz", "fz_pot"):
            got = np.median(res.columns[f"{prefix}_{c}_n"][mid])
            assert got == pytest.approx(fz[i], rel=0.005), (prefix, c)
        # The model alone sees the fusion's small residual acceleration errors: 0.5 % of the static load.
        assert np.median(res.columns[f"fz_model_{c}_n"][mid]) == pytest.approx(fz[i], abs=0.005 * static[i])


def test_steady_state_forces_slip_and_balance(
    result: tuple[PipelineResult, np.ndarray, Vehicle], tyre: TyreModel
) -> None:
    res, fz, veh = result
    mid = (res.columns["t_s"] > 20) & (res.columns["t_s"] < 45)
    fy = np.array([np.median(res.columns[f"fy_{c}_n"][mid]) for c in CORNER_SUFFIXES])
    assert fy.sum() == pytest.approx(veh.mass.total_kg * SPEED**2 / RADIUS, rel=0.01)
    assert np.median(np.abs(res.columns["yaw_moment_nm"][mid])) < 250.0
    assert np.all(res.columns["balance"][mid] == 0)
    sa = np.array([np.median(res.columns[f"slip_angle_{c}_rad"][mid]) for c in CORNER_SUFFIXES])
    assert np.all(sa > 0)  # pushed left (Fy > 0): the wheels point left of their velocity
    ride = np.array([np.median(res.columns[f"ride_height_{c}_m"][mid]) for c in CORNER_SUFFIXES])
    assert ride[0] > ride[1] and ride[2] > ride[3]  # left turn: the car rolls onto its right side
    assert res.summary["potentiometer_offset_source"] == "window"
