"""Lifted wheels and the vehicle-file fit warnings against constructed loads."""

from __future__ import annotations

import numpy as np

from suspension_analysis.chassis.plausibility import lifted_loads, vehicle_fit_warnings


def test_negative_loads_are_lifted_wheels_and_a_wrong_sign_is_named() -> None:
    rng = np.random.default_rng(2)
    n = 2000
    static = np.array([2600.0, 2600.0, 2300.0, 2300.0])
    dyn = rng.normal(0.0, 800.0, (n, 4))
    model = static + dyn
    pot = model.copy()
    pot[:, 1] = static[1] - dyn[:, 1] * 3.5  # front right: potentiometer sign (and scale) wrong
    std = np.full((n, 4), 200.0)
    fused = 0.5 * (model + pot)
    fz, lifted = lifted_loads(fused)
    assert (fz >= 0).all() and (lifted == (fused < 0)).all() and (fz[~lifted] == fused[~lifted]).all()
    warn = vehicle_fit_warnings(fused, model, std, pot, std, static)
    assert warn and all(w.startswith("front_right") for w in warn)
    assert any("potentiometer sign" in w for w in warn)
    # a 30 % too-light car file: every corner's model below the potentiometers by a constant (> 2 sigma)
    pot2 = model + 0.3 * static
    warn2 = vehicle_fit_warnings(0.5 * (model + pot2), model, std, pot2, std, static)
    assert len(warn2) == 4 and all("mass or CoG" in w for w in warn2)
    assert vehicle_fit_warnings(model, model, std, model + rng.normal(0, 100.0, (n, 4)), std, static) == []


def test_live_monitor_per_sample_equals_chunks_and_offline() -> None:
    """The live per-sample path (buffered rows), the chunk path and the offline causal check give the
    same vehicle-fit sums and warnings (random inputs: the bookkeeping, not the physics)."""
    from suspension_analysis.chassis.live import LiveChassisEstimator
    from suspension_analysis.chassis.model import ChassisOptions, analyse_chassis
    from suspension_analysis.chassis.vehicle import load_vehicle
    from test.helpers.drives import random_drive

    veh = load_vehicle()
    t, w, f, rot, v_body, x = random_drive(1200, seed=8)
    opt = ChassisOptions()
    fs = 1.0 / float(np.median(np.diff(t)))
    stepped, chunked = LiveChassisEstimator(veh, opt, fs), LiveChassisEstimator(veh, opt, fs)
    for i in range(t.size):
        stepped.step(float(t[i]), w[i].tolist(), f[i].tolist(), rot[i, 2].tolist(), v_body[i].tolist(), x[i].tolist())
    for i in range(0, t.size, 64):
        s = slice(i, i + 64)
        chunked.update(t[s], w[s], f[s], rot[s], v_body[s], x[s])
    warn = stepped.vehicle_fit_warnings()
    np.testing.assert_allclose(stepped.fit_monitor.sums, chunked.fit_monitor.sums, rtol=1e-9, atol=1e-6)
    assert warn and warn == chunked.vehicle_fit_warnings()
    v_enu = np.einsum("nij,nj->ni", rot, v_body)
    assert analyse_chassis(veh, t, w, f, rot, v_enu, x, opt, causal=True).warnings == warn


def test_simulator_with_its_own_file_fits_and_too_stiff_springs_are_named() -> None:
    """On the simulator the vehicle file fits (no warning, no lifted wheel); with wheel rates 40 % too
    stiff in the file the potentiometers swing 1.4 x the model's and every corner names the scale."""
    from dataclasses import replace

    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.pipeline import run_pipeline
    from suspension_analysis.sim.session import SessionConfig, simulate_session
    from suspension_analysis.tyre.model import load_tir

    veh = load_vehicle()
    sim = simulate_session(veh, SessionConfig(laps=1, seed=4))
    tf, tr = load_tir(veh.tyres.tir_files[0]), load_tir(veh.tyres.tir_files[1])
    good = run_pipeline(sim.session, veh, tf, tr).chassis
    assert good.warnings == [] and not good.lifted.any()
    stiff = replace(veh, suspension=replace(veh.suspension, wheel_rate_n_per_m=veh.suspension.wheel_rate_n_per_m * 1.4))
    warn = run_pipeline(sim.session, stiff, tf, tr).chassis.warnings
    assert {w_.split(":")[0] for w_ in warn} == {"front_left", "front_right", "rear_left", "rear_right"}
    assert all("potentiometer scale, wheel rate or motion ratio" in w_ for w_ in warn), warn
