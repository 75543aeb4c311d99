"""Accuracy of the whole offline chain against the simulator's truth, with margin.

One simulated lap with the default sensor noise (seeded), the pipeline on its sensor arrays, and the
truth table compared column by column while the car moves. Targets: fused corner loads <= 3 % of the
static corner load, ride heights < 1 mm, slip angle < 0.2 deg; asserted here at 80 % of each target.
The slip angle is compared with the simulator's own truth columns (the slips the vehicle file's MF 6.1
tyres need for the truth forces), and the kinematic rear slip with the simulator's kinematic truth.
"""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.pipeline import PipelineResult, run_pipeline
from suspension_analysis.sim.session import SessionConfig, SimResult, simulate_session
from suspension_analysis.tyre.model import load_tir

MARGIN = 0.8


@pytest.fixture(scope="module")
def run() -> tuple[SimResult, PipelineResult, dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray]:
    veh = load_vehicle()
    sim = simulate_session(veh, SessionConfig(laps=1, seed=3))
    tyre_f, tyre_r = load_tir(veh.tyres.tir_files[0]), load_tir(veh.tyres.tir_files[1])
    res = run_pipeline(sim.session, veh, tyre_f, tyre_r)
    n = min(len(res.columns["t_s"]), len(sim.table["t_s"]))
    est = {k: v[:n] for k, v in res.columns.items()}
    tru = {k: v[:n] for k, v in sim.table.items()}
    np.testing.assert_allclose(est["t_s"], tru["t_s"], atol=1e-6)
    return sim, res, est, tru, tru["speed_mps"] > 5.0


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a - b))))


def test_corner_loads_within_3_percent_of_static(run: tuple) -> None:
    _, res, est, tru, mv = run
    static = load_vehicle().static_corner_loads_n()
    for i, c in enumerate(CORNER_SUFFIXES):
        err = rmse(est[f"fz_{c}_n"][mv], tru[f"fz_{c}_n"][mv]) / static[i]
        assert err < MARGIN * 0.03, (c, err)
        # The fused estimate carries a standard deviation of the right order (not a guess).
        ratio = np.median(est[f"fz_std_{c}_n"][mv]) / (err * static[i])
        assert 0.3 < ratio < 3.0, (c, ratio)
    assert res.summary["potentiometer_offset_source"] == "window"


def test_ride_heights_within_1_mm(run: tuple) -> None:
    _, _, est, tru, mv = run
    for c in CORNER_SUFFIXES:
        assert rmse(est[f"ride_height_{c}_m"][mv], tru[f"ride_height_{c}_m"][mv]) < MARGIN * 1e-3, c
    heave = np.mean([tru[f"ride_height_{c}_m"] for c in CORNER_SUFFIXES], axis=0)
    assert rmse(est["heave_m"][mv], heave[mv]) < MARGIN * 1e-3


def test_slip_angles_within_0_2_deg(run: tuple) -> None:
    _, _, est, tru, mv = run
    for c in CORNER_SUFFIXES:
        ok = mv & np.isfinite(est[f"slip_angle_{c}_rad"]) & np.isfinite(tru[f"slip_angle_{c}_rad"])
        assert ok.mean() > 0.9 * mv.mean()
        err = np.degrees(rmse(est[f"slip_angle_{c}_rad"][ok], tru[f"slip_angle_{c}_rad"][ok]))
        assert err < MARGIN * 0.2, (c, err)
        # same camber physics in the estimate and the truth (static + roll relative to the road): the
        # error is well below the roll-induced camber itself (a wrong roll sign would double it)
        roll_part = tru[f"camber_{c}_rad"][mv] - np.median(tru[f"camber_{c}_rad"][mv])
        assert rmse(est[f"camber_{c}_rad"][mv], tru[f"camber_{c}_rad"][mv]) < 0.5 * np.sqrt(
            np.mean(roll_part**2)
        )


def test_kinematic_rear_slip_within_0_2_deg(run: tuple) -> None:
    _, _, est, tru, mv = run
    for c in ("rl", "rr"):
        err = np.degrees(rmse(est[f"slip_angle_kin_{c}_rad"][mv], tru[f"slip_angle_kin_{c}_rad"][mv]))
        assert err < MARGIN * 0.2, (c, err)


def test_forces_and_yaw_moment_follow_the_truth(run: tuple) -> None:
    _, _, est, tru, mv = run
    for c in CORNER_SUFFIXES:
        assert rmse(est[f"fy_{c}_n"][mv], tru[f"fy_{c}_n"][mv]) < 0.05 * np.std(tru[f"fy_{c}_n"][mv])
        assert rmse(est[f"fx_{c}_n"][mv], tru[f"fx_{c}_n"][mv]) < 0.05 * np.std(tru[f"fx_{c}_n"][mv])
    # Izz r' from the differentiated gyro: its noise floor is about a quarter of the signal's spread.
    assert rmse(est["yaw_moment_nm"][mv], tru["yaw_moment_nm"][mv]) < 0.4 * np.std(tru["yaw_moment_nm"][mv])


def test_transmissibility_matches_the_truth_signals(run: tuple) -> None:
    """Wheel-to-body transmissibility from the estimates against the same H1 of the truth's motions."""
    from suspension_analysis.chassis.transmissibility import transmissibility

    sim, res, _, tru, _ = run
    assert res.chassis.transmissibility is not None
    for i, c in enumerate(CORNER_SUFFIXES):
        want = transmissibility(200.0, tru[f"wheel_{c}_m"], tru[f"body_corner_{c}_m"])
        got = res.chassis.transmissibility[i]
        band = (want.frequency_hz > 1.0) & (want.frequency_hz < 10.0)
        np.testing.assert_allclose(got.magnitude[band], want.magnitude[band], rtol=0.2, err_msg=c)
        # The fitted resonance exists and lies in the ride band (the curve has more than one mode, so
        # its peak and fit are not compared one to one with the truth's).
        assert 1.0 < got.natural_frequency_hz < 15.0 and 0.05 < got.damping_ratio < 1.5, c


def test_potentiometer_downforce_against_the_simulators(run: tuple) -> None:
    """The axle downforce the potentiometers see (standstill offsets) against the simulator's truth
    columns, on 0.25 s means at speed: within 3 % of the top-speed downforce per axle."""
    _, res, _, tru, _ = run
    n = len(tru["t_s"])
    meas = res.chassis.downforce_pot_n[:n]
    fast = tru["speed_mps"] > 30.0
    for k, name in enumerate(("downforce_front_n", "downforce_rear_n")):
        win = 50  # 0.25 s at 200 Hz
        m = np.convolve(np.nan_to_num(meas[:, k]), np.ones(win) / win, "same")
        t = np.convolve(tru[name], np.ones(win) / win, "same")
        scale = float(np.max(tru[name]))
        assert rmse(m[fast], t[fast]) < 0.03 * scale, (name, rmse(m[fast], t[fast]) / scale)


def test_no_standstill_fit_recovers_the_simulators_aero() -> None:
    """No standstill and no calibration: the joint fit's CzA within 5 % and aero balance within 1.5
    points of the simulated car's (the vehicle file's, which the simulator drives), and the fused loads
    within the 5 % target."""
    veh = load_vehicle()
    sim = simulate_session(veh, SessionConfig(laps=1, seed=3, pre_roll_s=0.0))
    tyre_f, tyre_r = load_tir(veh.tyres.tir_files[0]), load_tir(veh.tyres.tir_files[1])
    res = run_pipeline(sim.session, veh, tyre_f, tyre_r)
    pot = res.chassis.potentiometer
    assert pot is not None and pot.offset_source == "aero_fit" and pot.aero_fit is not None
    fit = pot.aero_fit
    assert abs(fit.cza_m2 / veh.aero.cza_m2.sum() - 1.0) < 0.05
    assert abs(fit.balance_front - veh.aero.balance_front) < 0.015
    assert fit.identified["cza_front"] and fit.identified["cza_rear"] and not fit.identified["drag_height"]
    n = min(len(res.columns["t_s"]), len(sim.table["t_s"]))
    mv = sim.table["speed_mps"][:n] > 5.0
    static = veh.static_corner_loads_n()
    for i, c in enumerate(CORNER_SUFFIXES):
        err = rmse(res.columns[f"fz_{c}_n"][:n][mv], sim.table[f"fz_{c}_n"][:n][mv]) / static[i]
        assert err < 0.05, (c, err)
