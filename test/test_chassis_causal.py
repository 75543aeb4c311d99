"""One set of rate equations and one offset rule, live and offline.

The offline causal path (``analyse_chassis(..., causal=True)``, what ``bag_to_report`` runs without the
smoother) equals the live per-sample path (:meth:`LiveChassisEstimator.step`) sample by sample; the
causal and zero-phase travel rates are the same filter, checked against analytic derivatives; the
whole-session offsets are the limit of the causal ones.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfilt, sosfiltfilt
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.aero_fit import AeroOffsetFit, AeroPrior
from suspension_analysis.chassis.live import LiveChassisEstimator
from suspension_analysis.chassis.loads import (
    CausalRates,
    FitRows,
    OffsetCalibration,
    hold_missing,
    offset_jacobian,
    rate_cutoff_hz,
    session_offsets,
    zero_phase_rates,
)
from suspension_analysis.chassis.model import ChassisOptions, analyse_chassis
from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle
from test.helpers.drives import BANK, FS, SPRING_ROLL, banked_circle, map_vehicle, random_drive


def live_vs_causal(
    opt: ChassisOptions, drive: tuple, travel: bool = True, vehicle: Vehicle | None = None
) -> tuple[np.ndarray, ...]:
    """(live fz, causal fz, live pot, causal pot, live ride, causal ride), each (N, 4)."""
    veh = vehicle or load_vehicle()
    t, w, f, rot, v_body, x = drive
    fs = 1.0 / float(np.median(np.diff(t)))
    est = LiveChassisEstimator(veh, opt, fs)
    rows = [
        est.step(float(t[i]), w[i].tolist(), f[i].tolist(), rot[i, 2].tolist(), v_body[i].tolist(),
                 x[i].tolist() if travel else None)
        for i in range(t.size)
    ]  # fmt: skip
    v_enu = np.einsum("nij,nj->ni", rot, v_body)
    off = analyse_chassis(veh, t, w, f, rot, v_enu, x if travel else None, opt, causal=True)
    pot = off.potentiometer
    live = [np.array([getattr(r, k) for r in rows]) for k in ("fz_n", "fz_potentiometer_n", "ride_height_m")]
    offline = [off.fz_n, np.full_like(off.fz_n, np.nan) if pot is None else pot.total_n, off.ride.ride_height_m]
    return live[0], offline[0], live[1], offline[1], live[2], offline[2]


def assert_same(a: np.ndarray, b: np.ndarray, what: str) -> None:
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=f"{what}: NaN pattern")
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-7, err_msg=what)


@pytest.mark.parametrize("cutoff", [60.0, 30.0])
def test_offline_causal_equals_live_with_a_standstill_and_missing_travel(cutoff: float) -> None:
    drive = random_drive(700, seed=21, nan_every=15)
    fz_l, fz_o, pot_l, pot_o, rh_l, rh_o = live_vs_causal(ChassisOptions(travel_cutoff_hz=cutoff), drive)
    assert_same(fz_l, fz_o, "fz")
    assert_same(pot_l, pot_o, "potentiometer fz")
    assert_same(rh_l, rh_o, "ride height")
    # calibrated on the standstill (100 of its 150 samples), then the potentiometers carry the loads
    assert np.isnan(pot_o[:99]).all() and np.isfinite(pot_o[99:150]).all()
    assert np.isfinite(pot_o).mean() > 0.7


def test_offline_causal_equals_live_without_a_standstill() -> None:
    t, w, f, rot, v, x = random_drive(900, seed=22, nan_every=30)
    moving = slice(150, None)
    drive = (t[moving], w[moving], f[moving], rot[moving], v[moving], x[moving])
    opt = ChassisOptions(model_mean_after_s=0.1)
    fz_l, fz_o, pot_l, pot_o, rh_l, rh_o = live_vs_causal(opt, drive)
    assert_same(fz_l, fz_o, "fz")
    assert_same(pot_l, pot_o, "potentiometer fz")
    assert_same(rh_l, rh_o, "ride height")
    assert np.isnan(pot_o[:95]).all() and np.isfinite(pot_o[-200:]).mean() > 0.8  # model-mean after 0.1 s


def test_offline_causal_equals_live_with_given_offsets_and_without_travel() -> None:
    drive = random_drive(300, seed=23)
    opt = ChassisOptions(static_damper_travel_m=(0.03, 0.0305, 0.029, 0.031))
    fz_l, fz_o, pot_l, pot_o, *_ = live_vs_causal(opt, drive)
    assert_same(fz_l, fz_o, "fz")
    assert np.isfinite(pot_o).all()
    fz_l, fz_o, *_ = live_vs_causal(ChassisOptions(), drive, travel=False)
    assert_same(fz_l, fz_o, "fz without travel")


@pytest.mark.parametrize("standstill", [True, False])
def test_offline_causal_equals_live_with_an_aero_map(standstill: bool) -> None:
    """A vehicle with a ride-height aero map: the live path evaluates the same map at the same ride
    heights as analyse_chassis (with a standstill, and on model-mean offsets matched twice without one);
    the map moves the loads well beyond the tolerance, so a path ignoring it would fail."""
    t, w, f, rot, v, x = random_drive(900, seed=24, nan_every=20)
    keep = slice(0 if standstill else 150, None)
    drive = (t[keep], w[keep], f[keep], rot[keep], v[keep], x[keep])
    opt = ChassisOptions(model_mean_after_s=0.1)
    veh = map_vehicle()
    fz_l, fz_o, pot_l, pot_o, rh_l, rh_o = live_vs_causal(opt, drive, vehicle=veh)
    assert_same(fz_l, fz_o, "fz")
    assert_same(pot_l, pot_o, "potentiometer fz")
    assert_same(rh_l, rh_o, "ride height")
    assert np.isfinite(pot_o).mean() > 0.7
    fz_const, *_ = live_vs_causal(opt, drive, vehicle=load_vehicle())
    assert np.nanmax(np.abs(fz_const - fz_o)) > 100.0
    # the map's CzA at the potentiometer ride heights, not the constant one
    v_enu = np.einsum("nij,nj->ni", drive[3], drive[4])
    off = analyse_chassis(veh, drive[0], drive[1], drive[2], drive[3], v_enu, drive[5], opt, causal=True)
    speed2 = np.sum(np.square(drive[4]), axis=1)
    cza_front = 4.0 * off.model.aero_n[:, 0] / (veh.aero.air_density_kg_per_m3 * np.maximum(speed2, 1e-9))
    moving = speed2 > 100.0
    assert np.ptp(cza_front[moving]) > 0.05 * veh.aero.cza_m2[0]


@pytest.mark.parametrize("travel", [False, True])
def test_offline_causal_equals_live_roll_pitch_and_ride_heights_on_a_banked_road(travel: bool) -> None:
    """A banked circle with a 2 Hz roll wobble: without potentiometers the ride heights, roll and pitch
    are the causal kinematic ones, live per sample and offline causal alike; with them (offsets from the
    first 100 standstill-free samples' model mean), the roll and pitch are the kinematic ones until the
    offsets are known, then the potentiometer plane's. The kinematic roll carries the wobble (its band),
    so a path without it (NaN, or the world roll with the bank) fails."""
    s = banked_circle(1200, SPRING_ROLL, wobble_rad=0.02, wobble_hz=2.0)
    veh = load_vehicle()
    opt = ChassisOptions(model_mean_after_s=0.5)
    v_body = np.einsum("nji,nj->ni", s["rot"], s["v"])
    est = LiveChassisEstimator(veh, opt, FS)
    rows = [
        est.step(float(s["t"][i]), s["w"][i].tolist(), s["f"][i].tolist(), s["rot"][i, 2].tolist(),
                 v_body[i].tolist(), s["travel"][i].tolist() if travel else None)
        for i in range(s["t"].size)
    ]  # fmt: skip
    off = analyse_chassis(veh, s["t"], s["w"], s["f"], s["rot"], s["v"], s["travel"] if travel else None, opt,
                          causal=True)  # fmt: skip
    ride = off.ride
    for name, want in (
        ("ride_height_m", ride.ride_height_m), ("heave_m", ride.heave_m), ("rake_m", ride.rake_m),
        ("roll_road_rad", ride.roll_rad), ("pitch_road_rad", ride.pitch_rad),
    ):  # fmt: skip
        got = np.array([getattr(r, name) for r in rows])
        assert_same(got, want, name)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=name)  # radians and metres
    assert np.isfinite(ride.roll_rad).all() and np.isfinite(ride.pitch_rad).all()
    kin = slice(0, 99) if travel else slice(None)  # kinematic throughout, or before the offsets
    assert np.ptp(ride.roll_rad[kin][60:]) > 0.01  # the wobble, not a constant
    world = Rotation.from_matrix(s["rot"]).as_euler("ZYX")[:, 2]
    assert np.all(np.abs(ride.roll_rad - world) > 0.8 * BANK)  # relative to the road, not the world
    if travel:
        assert np.isnan(off.potentiometer.total_n[:99]).all() and np.isfinite(off.potentiometer.total_n[101:]).all()
    else:
        assert np.isfinite(ride.ride_height_m).all()
        # the chunked live path gives the same (one chunk per 100 samples)
        est_c = LiveChassisEstimator(veh, opt, FS)
        chunks = [
            est_c.update(s["t"][i : i + 100], s["w"][i : i + 100], s["f"][i : i + 100], s["rot"][i : i + 100],
                         v_body[i : i + 100])
            for i in range(0, 1200, 100)
        ]  # fmt: skip
        assert_same(np.concatenate([c.roll_road_rad for c in chunks]), ride.roll_rad, "chunked roll")
        assert_same(np.concatenate([c.ride_height_m for c in chunks]), ride.ride_height_m, "chunked ride")


def test_live_rejects_a_calibration_window() -> None:
    with pytest.raises(ChassisModelError):
        LiveChassisEstimator(load_vehicle(), ChassisOptions(calibration_window_s=(0.0, 1.0)))


def test_causal_rates_are_scipys_filter_and_backward_differences_in_any_chunks() -> None:
    """Reference: scipy's own butter + sosfilt (started at rest on the first value), then np.diff."""
    rng = np.random.default_rng(4)
    fs, n = 500.0, 400
    t = np.arange(n) / fs
    x = np.cumsum(rng.normal(0.0, 1e-3, (n, 4)), axis=0)
    sos = butter(2, 60.0, fs=fs, output="sos")
    y = sosfilt(sos, x - x[0], axis=0) + x[0]  # at rest on x[0]: the filter's DC gain is 1
    v_ref = np.vstack([np.zeros((1, 4)), np.diff(y, axis=0) * fs])
    a_ref = np.vstack([np.zeros((2, 4)), np.diff(v_ref[1:], axis=0) * fs])
    v, a = CausalRates(fs, 60.0).update(t, x)
    np.testing.assert_allclose(v, v_ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a, a_ref, rtol=1e-9, atol=1e-6)
    chunked, stepped = CausalRates(fs, 60.0), CausalRates(fs, 60.0)
    parts = [chunked.update(t[i : i + 7], x[i : i + 7]) for i in range(0, n, 7)]
    np.testing.assert_allclose(np.concatenate([p[0] for p in parts]), v, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.concatenate([p[1] for p in parts]), a, rtol=1e-12, atol=1e-9)
    rows = [stepped.step(float(t[i]), x[i].tolist()) for i in range(n)]
    np.testing.assert_allclose(np.array([r[0] for r in rows]), v, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.array([r[1] for r in rows]), a, rtol=1e-12, atol=1e-9)


def test_zero_phase_and_causal_rates_of_a_sine() -> None:
    """A 5 Hz wheel motion at 200 Hz, 60 Hz cut-off: the zero-phase rates are the analytic ones to the
    central differences' error; the causal ones lag by the filter's group delay plus half a sample per
    difference, and their amplitude is right (the same filter)."""
    fs, f0, amp = 200.0, 5.0, 0.002
    t = np.arange(2000) / fs
    x = amp * np.sin(2 * np.pi * f0 * t)[:, None]
    om = 2 * np.pi * f0
    fc = rate_cutoff_hz(fs, 60.0)
    assert fc == 60.0 and rate_cutoff_hz(50.0, 60.0) == 20.0
    v, a = zero_phase_rates(t, x, fc)
    inner = slice(50, -50)
    np.testing.assert_allclose(v[inner, 0], amp * om * np.cos(om * t[inner]), atol=0.01 * amp * om)
    np.testing.assert_allclose(a[inner, 0], -amp * om**2 * np.sin(om * t[inner]), atol=0.02 * amp * om**2)
    vc, ac = CausalRates(fs, fc, 1).update(t, x)
    k = np.exp(1j * om * t[500:])
    lag_v = -np.angle(np.sum(vc[500:, 0] * np.conj(k)) / np.sum(v[500:, 0] * np.conj(k))) / om
    lag_a = -np.angle(np.sum(ac[500:, 0] * np.conj(k)) / np.sum(a[500:, 0] * np.conj(k))) / om
    sos = butter(2, fc, fs=fs, output="sos")
    group = -np.angle(np.sum(sosfilt(sos, np.exp(1j * om * t))[500:] * np.conj(k))) / om
    assert lag_v == pytest.approx(group + 0.5 / fs, rel=0.02)
    assert lag_a == pytest.approx(group + 1.0 / fs, rel=0.02)
    assert np.std(vc[500:, 0]) == pytest.approx(np.std(v[500:, 0]), rel=0.01)
    # the zero-phase filter is the forward-backward run of the same section, and its acceleration the
    # causal stencil one sample earlier (uniform grid)
    y = sosfiltfilt(sos, x, axis=0)
    np.testing.assert_allclose(v, np.gradient(y, t, axis=0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a[1:-1, 0], (y[2:, 0] - 2 * y[1:-1, 0] + y[:-2, 0]) * fs**2, rtol=1e-6, atol=1e-9)
    yc = sosfilt(sos, x - x[0], axis=0) + x[0]
    np.testing.assert_allclose(ac[2:, 0], (yc[2:, 0] - 2 * yc[1:-1, 0] + yc[:-2, 0]) * fs**2, rtol=1e-6, atol=1e-9)


def test_zero_phase_rates_bridge_gaps() -> None:
    t = np.arange(300) * 0.005
    x = np.column_stack([0.5 * 3.0 * t**2] * 2)
    x[100:104, 1] = np.nan
    v, a = zero_phase_rates(t, x, 40.0)
    assert np.isnan(v[100:104, 1]).all() and np.isnan(a[100:104, 1]).all()
    np.testing.assert_allclose(v[20:-20, 0], 3.0 * t[20:-20], rtol=1e-6)
    np.testing.assert_allclose(a[20:-20, 0], 3.0, rtol=1e-6)
    assert hold_missing(x[98:106], np.zeros(2))[:, 1].tolist() == [x[98, 1], x[99, 1]] + [x[99, 1]] * 4 + [
        x[104, 1],
        x[105, 1],
    ]


def test_offset_rule_causal_and_whole_session() -> None:
    """Standstill: the first K complete samples live, all of them offline (equal on a steady offset);
    without one: the running joint fit ends at the whole-session one; given offsets win."""
    jac = offset_jacobian(np.array([1.4, 1.4, 1.3, 1.3]), np.array([350e3, 350e3, 210e3, 210e3]), (1.0, 0.98),
                          (60e3, 40e3))  # fmt: skip
    n = 400
    rng = np.random.default_rng(9)
    x0 = np.array([0.02, 0.021, 0.019, 0.022])
    xd = x0 + rng.normal(0.0, 1e-5, (n, 4))
    xd[10, 2] = np.nan
    speed = np.linspace(0.0, 80.0, n)
    q = 0.5 * 1.2 * speed**2
    rows = FitRows(rng.normal(0.0, 50.0, (n, 4)), np.full((n, 4), 250.0), q, q * 1.3, rng.normal(0.0, 5000.0, n))
    base = rng.normal(0.0, 50.0, (n, 4))

    def fit() -> AeroOffsetFit:
        return AeroOffsetFit(jac, 3.0, AeroPrior.of(2.7, 3.1, 0.33), 10.0, (1.0, 0.98))

    still = np.zeros(n, bool)
    still[50:200] = True
    rule = OffsetCalibration(jac, 100, 20, None, fit())
    off, on_fit, var = rule.update(still, xd, base, rows)
    done = 50 + 99
    assert on_fit[:done].all() and not on_fit[done:].any() and rule.source == "static"
    np.testing.assert_allclose(off[done:], np.tile(np.median(xd[50:150], axis=0), (n - done, 1)))
    assert (var[done:] == 0).all() and (var[20:done] > 0).all()
    whole, source, _ = session_offsets(still, xd, base, jac, 100, None, fit(), rows)
    assert source == "window"
    np.testing.assert_allclose(whole, off[-1], atol=3e-6)
    # running fit (complete rows only) before the standstill, NaN for the first 19 complete rows
    assert np.isnan(off[:20]).all() and np.isfinite(off[20:done]).all()
    rule2 = OffsetCalibration(jac, 100, 20, None, fit())
    off2, _, _ = rule2.update(np.zeros(n, bool), xd, base, rows)
    whole2, source2, result = session_offsets(np.zeros(n, bool), xd, base, jac, 100, None, fit(), rows)
    assert source2 == "aero_fit" and rule2.source == "aero_fit" and result is not None
    np.testing.assert_allclose(off2[-1], whole2, rtol=1e-12)
    given = np.array([0.01, 0.01, 0.01, 0.01])
    assert session_offsets(still, xd, base, jac, 100, given)[1] == "given"
    assert (OffsetCalibration(jac, 100, 20, given, fit()).update(still, xd, base, rows)[0] == given).all()
    # one sample at a time = the arrays at once
    rule3 = OffsetCalibration(jac, 100, 20, None, fit())
    out = [
        rule3.step(bool(still[i]), xd[i], base[i],
                   FitRows(rows.model_n[i : i + 1], rows.model_std_n[i : i + 1], q[i : i + 1], rows.drag_n[i : i + 1],
                           rows.roll_moment_nm[i : i + 1]))
        for i in range(n)
    ]  # fmt: skip
    np.testing.assert_allclose(np.array([r[0] for r in out]), off, rtol=1e-12)
    assert [r[1] for r in out] == on_fit.tolist()
    np.testing.assert_allclose(np.array([r[2] for r in out]), var, rtol=1e-9)
