"""The causal, chunked live estimator: chunking does not change results; steady state matches closed form."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.chassis.live import LiveChassisEstimator
from suspension_analysis.chassis.model import ChassisOptions
from suspension_analysis.chassis.model_errors import ChassisModelError
from test.helpers.chassis import steady


def test_live_chunks_equal_whole_and_steady_state() -> None:
    veh, t, w, f, rot, vb, travel, fz = steady()
    whole = LiveChassisEstimator(veh, ChassisOptions(calibration_samples=100)).update(t, w, f, rot, vb, travel)
    est = LiveChassisEstimator(veh, ChassisOptions(calibration_samples=100))
    parts = [
        est.update(
            t[i : i + 10], w[i : i + 10], f[i : i + 10], rot[i : i + 10], vb[i : i + 10], travel[i : i + 10]
        )
        for i in range(0, t.size, 10)
    ]
    fz_chunked = np.concatenate([p.fz_n for p in parts])
    late = slice(-200, None)
    np.testing.assert_allclose(fz_chunked[late], whole.fz_n[late], rtol=1e-9)
    # Steady state: model, potentiometers and fusion all at the closed-form loads.
    np.testing.assert_allclose(whole.fz_potentiometer_n[-1], fz, rtol=0.005)
    np.testing.assert_allclose(whole.fz_model_n[-1], fz, rtol=0.005)
    np.testing.assert_allclose(whole.fz_n[-1], fz, rtol=0.005)
    assert np.all(np.isfinite(whole.fz_std_n[-1])) and np.all(whole.fz_std_n[-1] < whole.fz_std_n[0] * 10)
    assert whole.fy_n[-1].sum() == pytest.approx(veh.mass.total_kg * 40.0**2 / 120.0, rel=1e-3)
    assert whole.ride_height_m[-1, 0] > whole.ride_height_m[-1, 1]  # left turn: rolls onto the right side
    assert whole.ay_mps2[-1] == pytest.approx(40.0**2 / 120.0, rel=1e-6)


def test_live_without_calibration_publishes_model_only() -> None:
    veh, t, w, f, rot, vb, travel, _ = steady(n_still=0, n_turn=100)
    out = LiveChassisEstimator(veh).update(t, w, f, rot, vb, travel)
    assert np.all(np.isnan(out.fz_potentiometer_n))
    np.testing.assert_allclose(out.fz_n, out.fz_model_n)


def test_live_rejects_bad_time() -> None:
    veh, t, w, f, rot, vb, travel, _ = steady(n_still=10, n_turn=10)
    with pytest.raises(ChassisModelError):
        LiveChassisEstimator(veh).update(t[::-1], w, f, rot, vb, travel)


def test_live_fitted_offsets_without_standstill() -> None:
    """A car already turning when the node starts: after model_mean_after_s the potentiometer loads use
    the running joint offset / aero fit (the offline fallback), and in a steady turn they are the
    closed-form loads; the offsets equal the offline ones."""
    from suspension_analysis.chassis.model import analyse_chassis

    veh, t, w, f, rot, vb, travel, fz = steady(n_still=0, n_turn=800)
    est = LiveChassisEstimator(veh, ChassisOptions(model_mean_after_s=1.0), fs_hz=200.0)
    out = est.update(t, w, f, rot, vb, travel)
    assert est.calibration_source == "aero_fit"
    before = t < 1.0 - 0.005
    assert np.all(np.isnan(out.fz_potentiometer_n[before]))
    np.testing.assert_allclose(out.fz_n[before], out.fz_model_n[before])
    assert np.all(np.isfinite(out.fz_potentiometer_n[~before]))
    np.testing.assert_allclose(out.fz_potentiometer_n[-1], fz, rtol=0.005)
    v_enu = np.einsum("nij,nj->ni", rot, vb)
    offline = analyse_chassis(veh, t, w, f, rot, v_enu, travel)
    assert offline.potentiometer is not None and offline.potentiometer.offset_source == "aero_fit"
    np.testing.assert_allclose(est.potentiometer_offsets_m, offline.potentiometer.static_damper_travel_m, atol=2e-5)
