"""The joint fit of potentiometer offsets and aero coefficients against rows made with known truth."""

from __future__ import annotations

import numpy as np

from suspension_analysis.chassis.aero_fit import (
    DRAG_HEIGHT_PRIOR_STD_M,
    AeroOffsetFit,
    AeroPrior,
    fit_design,
    fit_summary,
)
from suspension_analysis.chassis.loads import drag_pitch_transfer, offset_jacobian


def _session(n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Rows of the fit's equation from a truth: offsets, CzA 2.6 / 3.2 m^2, drag height 0.40 m, CdA
    1.3 m^2, speeds 0-85 m/s, a lateral-transfer split 4 % of the roll moment more to the front than the
    model's on a circuit turning mostly left, model errors red (AR(1), 250 N) as a real model's are."""
    rng = np.random.default_rng(seed)
    jac = offset_jacobian(np.array([1.4, 1.4, 1.3, 1.3]), np.array([350e3, 350e3, 210e3, 210e3]), (1.03, 0.99),
                          (60e3, 40e3))  # fmt: skip
    x0 = np.array([0.021, 0.0235, 0.028, 0.0265])
    speed = 42.5 + 42.5 * np.sin(np.linspace(0.0, 12 * np.pi, n))
    q = 0.5 * 1.2 * speed**2
    drag = 1.3 * q
    wheelbase = 3.025
    front, rear = np.array([1.0, 1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, 1.0])
    fy = 2.0 + 12.0 * np.sin(np.linspace(0.0, 40 * np.pi, n))  # m/s^2, mean 2 (mostly left turns)
    roll = 955.0 * 0.335 * fy
    tracks = (1.03, 0.99)
    # independent truth: loads written out, not through fit_design
    aero = 0.5 * q[:, None] * (2.6 * front + 3.2 * rear) + 0.5 * drag_pitch_transfer(drag, 0.40, wheelbase)[:, None] * (
        rear - front
    )
    d_front = 0.04 * roll / tracks[0]  # per wheel of the front axle, to the right wheel in a left turn
    d_rear = 0.04 * roll / tracks[1]
    aero += np.column_stack([-d_front, d_front, d_rear, -d_rear])
    e = np.zeros((n, 4))
    white = rng.normal(0.0, 250.0 * np.sqrt(1 - 0.9**2), (n, 4))
    for i in range(1, n):  # AR(1) with rho 0.9
        e[i] = 0.9 * e[i - 1] + white[i]
    y = x0 @ jac.T + aero + e
    return jac, x0, q, drag, y, wheelbase, roll, tracks


def test_fit_recovers_offsets_and_cza_and_says_the_drag_height_is_not_identified() -> None:
    n = 6000
    jac, x0, q, drag, y, wheelbase, roll, tracks = _session(n, 3)
    # the prior's drag height is the truth: then CzA front / rear are identified individually
    fit = AeroOffsetFit(jac, wheelbase, AeroPrior.of(2.0, 4.0, 0.40), 5.0, tracks)
    complete = np.ones(n, bool)
    w = np.full((n, 4), 1.0 / 250.0**2)
    fit.update(complete, y, w, q, drag, roll)
    r = fit_summary(fit, complete, y, w, q, drag, roll)
    np.testing.assert_allclose(r.offsets_m, x0, atol=4 * r.offsets_std_m.max())
    assert r.offsets_std_m.max() < 2e-4
    assert abs(r.cza_front_m2 - 2.6) < 4 * r.cza_front_std_m2 and abs(r.cza_rear_m2 - 3.2) < 4 * r.cza_rear_std_m2
    assert abs(r.cza_m2 - 5.8) < 0.05 * 5.8
    assert abs(r.balance_front - 2.6 / 5.8) < 0.015
    assert r.identified["cza_front"] and r.identified["offset_fl"] and not r.identified["drag_height"]
    assert abs(r.lateral_shift_front - 0.04) < max(4 * r.lateral_shift_front_std, 0.004)
    assert r.identified["lateral_shift"]
    assert r.drag_height_std_m > 0.9 * DRAG_HEIGHT_PRIOR_STD_M  # the prior alone
    assert 3.0 < r.samples_per_residual < 40.0  # red residuals measured (AR(1) 0.9: 19)
    # a drag-height prior 0.1 m low moves CdA * 0.1 / L from the front CzA to the rear, the total not at all
    fit2 = AeroOffsetFit(jac, wheelbase, AeroPrior.of(2.0, 4.0, 0.30), 5.0, tracks)
    fit2.update(complete, y, w, q, drag, roll)
    r2 = fit_summary(fit2, complete, y, w, q, drag, roll)
    shift = 1.3 * 0.1 / wheelbase
    assert abs((r.cza_front_m2 - r2.cza_front_m2) - shift) < 0.1 * shift  # a lower drag: less front
    assert abs(r2.cza_m2 - r.cza_m2) < 0.01


def test_recursion_is_batch_least_squares_row_by_row_and_in_chunks() -> None:
    n = 500
    jac, _, q, drag, y, wheelbase, roll, tracks = _session(n, 4)
    prior = AeroPrior.of(2.0, 4.0, 0.33)
    w = np.full((n, 4), 1.0 / 250.0**2)
    complete = np.ones(n, bool)
    complete[::17] = False
    chunked = AeroOffsetFit(jac, wheelbase, prior, 2.0, tracks)
    stepped = AeroOffsetFit(jac, wheelbase, prior, 2.0, tracks)
    th = np.concatenate([chunked.update(complete[i : i + 50], y[i : i + 50], w[i : i + 50], q[i : i + 50],
                                        drag[i : i + 50], roll[i : i + 50])[0] for i in range(0, n, 50)])  # fmt: skip
    rows = np.array([stepped.step(bool(complete[i]), y[i], w[i], float(q[i]), float(drag[i]), float(roll[i]))[0]
                     for i in range(n)])  # fmt: skip
    np.testing.assert_allclose(rows, th, rtol=1e-12, atol=1e-12)
    # batch reference: numpy's lstsq of the stacked, weighted rows and the prior rows
    a = fit_design(jac, q, drag, wheelbase, roll, tracks)[complete].reshape(-1, 8) * np.sqrt(w[0, 0] / 2.0)
    b = y[complete].reshape(-1) * np.sqrt(w[0, 0] / 2.0)
    pa = np.diag(np.concatenate([np.full(4, 1e-3), 1.0 / prior.std]))  # offsets (mm): sigma 1 m
    pm = np.concatenate([np.zeros(4), prior.mean / prior.std])
    ref = np.linalg.lstsq(np.vstack([a, pa]), np.concatenate([b, pm]), rcond=None)[0]
    np.testing.assert_allclose(th[-1], ref, rtol=1e-8, atol=1e-9)


def test_vehicle_file_keys_and_the_drag_pitch_moment() -> None:
    """``sensors.potentiometer_static_m`` ({front, rear}) and ``aero.drag_height_m`` parsed; the drag at
    h_d moves D h_d / L to the rear axle (moments about the contact line), at rest on level ground."""
    import yaml

    from suspension_analysis.chassis.loads import model_corner_loads
    from suspension_analysis.chassis.model import load_transfer_params
    from suspension_analysis.chassis.vehicle import default_vehicle_path, vehicle_from_dict

    data = yaml.safe_load(default_vehicle_path().read_text())
    data["sensors"]["potentiometer_static_m"] = {"front": 0.02, "rear": 0.03}
    data["aero"]["drag_height_m"] = 0.6
    veh = vehicle_from_dict(data, folder=default_vehicle_path().parent)
    assert veh.sensors.potentiometer_static_m is not None
    np.testing.assert_allclose(veh.sensors.potentiometer_static_m, [0.02, 0.02, 0.03, 0.03])
    assert veh.drag_height_m() == 0.6
    p = load_transfer_params(veh)
    v = np.array([60.0])
    f = np.array([[0.0, 0.0, 9.80665]])
    lo = model_corner_loads(f, v, p).longitudinal_n[0]
    drag = 0.5 * veh.aero.air_density_kg_per_m3 * veh.aero.cda_m2 * 60.0**2
    want = 0.5 * drag * 0.6 / veh.geometry.wheelbase_m
    np.testing.assert_allclose(lo, [-want, -want, want, want], rtol=1e-12)
