"""The per-sample path LiveChassisEstimator.step equals the vectorised update on one-row chunks (1e-9)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from suspension_analysis.chassis.forces import tyre_forces
from suspension_analysis.chassis.live import LiveChassisEstimator
from suspension_analysis.chassis.model import ChassisOptions
from suspension_analysis.chassis.vehicle import load_vehicle
from test.helpers.drives import map_vehicle, random_drive

G = 9.80665


def compare(est_step: LiveChassisEstimator, est_vec: LiveChassisEstimator, drive: tuple, travel: bool) -> int:
    t, w, f, rot, v, x = drive
    compared = 0
    for i in range(t.size):
        xs = x[i] if travel else None
        a = est_step.step(float(t[i]), w[i].tolist(), f[i].tolist(), rot[i, 2].tolist(), v[i].tolist(),
                          None if xs is None else xs.tolist())
        b = est_vec.update(t[i : i + 1], w[i : i + 1], f[i : i + 1], rot[i : i + 1], v[i : i + 1],
                           None if xs is None else xs[None])
        for fld in fields(b):
            got = np.asarray(getattr(a, fld.name), np.float64)
            want = np.asarray(getattr(b, fld.name), np.float64)[0]
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9, err_msg=f"{fld.name} at sample {i}")
        compared += int(np.isfinite(np.asarray(a.fz_potentiometer_n)).any())
    return compared


@pytest.mark.parametrize(("coupling", "aero_map"), [(False, False), (True, False), (False, True)])
def test_step_equals_update_with_calibration_and_missing_travel(coupling: bool, aero_map: bool) -> None:
    veh = map_vehicle() if aero_map else load_vehicle()
    opt = ChassisOptions(fx_yaw_coupling=coupling, calibration_samples=100)
    drive = random_drive(400, seed=3 + coupling, nan_every=20)
    est_step = LiveChassisEstimator(veh, opt, 1000.0)
    est_vec = LiveChassisEstimator(veh, opt, 1000.0)
    with_pot = compare(est_step, est_vec, drive, travel=True)
    assert est_step.static_travel is not None and est_vec.static_travel is not None
    assert est_step.static_travel.tolist() == est_vec.static_travel.tolist()
    assert with_pot > 200  # the potentiometer branch was exercised, not only the model


def test_step_equals_update_without_travel_and_after_a_jump_back() -> None:
    veh = load_vehicle()
    opt = ChassisOptions(static_damper_travel_m=(0.03, 0.03, 0.031, 0.031))
    t, w, f, rot, v, x = random_drive(400, seed=11)
    t = np.concatenate([t[:200], t[200:] - 5.0])  # the clock jumps back: both paths restart their filters
    est_step = LiveChassisEstimator(veh, opt, 1000.0)
    est_vec = LiveChassisEstimator(veh, opt, 1000.0)
    compare(est_step, est_vec, (t, w, f, rot, v, x), travel=False)
    compare(est_step, est_vec, (t[:100] + 100.0, w[:100], f[:100], rot[:100], v[:100], x[:100]), travel=True)


@pytest.mark.parametrize("aero_map", [False, True])
def test_step_equals_update_with_fitted_offsets(aero_map: bool) -> None:
    """No standstill at all (a node started on a running car): both paths take the fitted offsets
    after model_mean_after_s of complete readings, and agree sample by sample through missing ones."""
    veh = map_vehicle() if aero_map else load_vehicle()
    t, w, f, rot, v, x = random_drive(600, seed=5, nan_every=25)
    moving = slice(150, None)  # drop random_drive's standstill
    drive = (t[moving], w[moving], f[moving], rot[moving], v[moving], x[moving])
    est_step = LiveChassisEstimator(veh, ChassisOptions(model_mean_after_s=0.1), 1000.0)
    est_vec = LiveChassisEstimator(veh, ChassisOptions(model_mean_after_s=0.1), 1000.0)
    assert est_step.calibration_source == "none"
    with_pot = compare(est_step, est_vec, drive, travel=True)
    assert est_step.static_travel is None and est_vec.static_travel is None
    assert est_step.calibration_source == est_vec.calibration_source == "aero_fit"
    assert with_pot > 250


@pytest.mark.parametrize("coupling", [False, True])
def test_per_sample_tyre_forces_equal_tyre_forces_at_the_edges(coupling: bool) -> None:
    """The per-sample split (split_tyre_forces on plain floats) against forces.tyre_forces (on arrays)
    where its branches turn: a corner off the ground (negative load), an axle carrying nothing (equal
    halves), traction and braking, zero net force."""
    veh = load_vehicle()
    est = LiveChassisEstimator(veh, ChassisOptions(fx_yaw_coupling=coupling), 1000.0)
    rng = np.random.default_rng(12)
    fz = rng.uniform(-2000.0, 9000.0, (64, 4))
    fz[0] = [0.0, 0.0, 3000.0, 3500.0]
    fz[1] = [-100.0, -50.0, 0.0, 0.0]
    f = rng.normal(0.0, 10.0, (64, 3))
    speed = rng.uniform(0.0, 80.0, 64)
    speed[2], f[2, 0] = 0.0, 0.0  # zero net longitudinal force: the traction branch (fx_total >= 0)
    mz = rng.normal(0.0, 3000.0, 64)
    want = tyre_forces(f, mz, speed, fz, veh.mass.total_kg, veh.geometry.corners_m, veh.aero.cda_m2,
                       veh.aero.air_density_kg_per_m3, veh.drivetrain.drive_front_fraction,
                       veh.drivetrain.brake_balance_front, fx_yaw_coupling=coupling)  # fmt: skip
    for i in range(64):
        got = est._tyre_forces(float(f[i, 0]), float(f[i, 1]), float(mz[i]), float(speed[i]), fz[i].tolist())  # noqa: SLF001
        for g, w in zip(got, (want.fx_n, want.fy_n, want.fx_std_n, want.fy_std_n), strict=True):
            np.testing.assert_allclose(g, w[i], rtol=1e-12, atol=1e-9, err_msg=f"row {i}")
