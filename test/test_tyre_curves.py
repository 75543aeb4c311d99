"""Tests of the characteristic-curve data functions.

References: the MF 6.1 pure-slip factors written out from the ``.tir`` coefficients (test/helpers/tyre.py),
themselves pinned to MFeval's Kya, Kxk, muy and mux columns; fine sweeps of the model where a curve is
defined as an extremum of it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.tyre import TyreModel, curves
from test.helpers import tyre as mf


@pytest.fixture(scope="module")
def model(shared_data: Callable[..., Path]) -> TyreModel:
    return TyreModel.from_tir(shared_data("tyre", "MagicFormula61_Parameters.tir"))


def _within_grid_of(sampled: np.ndarray, peak: np.ndarray) -> None:
    """A sweep's sampled extreme reaches the analytic peak to the grid's resolution and never passes it."""
    assert np.all(np.abs(sampled) <= np.abs(peak) * (1 + 1e-12))
    np.testing.assert_allclose(sampled, peak, rtol=5e-4)


def test_sweeps_shapes_and_pure_curve(model: TyreModel) -> None:
    k = model.params.values
    s = curves.fy_alpha(model, 6752.0)
    assert s.fy_n.shape == (3, s.slip.size) and s.family_name == "kappa"
    np.testing.assert_array_equal(s.fy_n[0], model.steady_state(6752.0, 0.0, s.slip).fy_n)
    # The pure curve spans the Magic Formula's peaks SV +- D of the file's coefficients.
    y = mf.lateral(k, np.array([6752.0]))
    _within_grid_of(s.fy_n[0].max(keepdims=True), y.sv + y.d)
    _within_grid_of(s.fy_n[0].min(keepdims=True), y.sv - y.d)
    assert np.abs(s.fy_n[1]).max() < np.abs(s.fy_n[0]).max()  # combined slip reduces the lateral peak
    x = curves.fx_kappa(model, 6752.0)
    assert x.fx_n.shape == (3, x.slip.size)
    xx = mf.longitudinal(k, np.array([6752.0]))
    _within_grid_of(x.fx_n[0].max(keepdims=True), xx.sv + xx.d)
    _within_grid_of(x.fx_n[0].min(keepdims=True), xx.sv - xx.d)
    assert np.abs(x.fx_n[2]).max() < np.abs(x.fx_n[0]).max()
    ls = curves.load_sweep(model)
    assert ls.family.max() <= model.fz_range_n[1] and np.all(np.diff(np.abs(ls.fy_n).max(axis=1)) > 0)
    yl = mf.lateral(k, ls.family)
    _within_grid_of(ls.fy_n.max(axis=1), yl.sv + yl.d)
    _within_grid_of(ls.fy_n.min(axis=1), yl.sv - yl.d)
    assert curves.mz_alpha(model, 5000.0).mz_nm.shape[0] == 3


def test_analytic_factors_match_mfeval(shared_data: Callable[..., Path]) -> None:
    """The written-out reference of these tests against MFeval's own cornering/slip stiffness and peak
    friction columns, at zero slip and camber, three loads and three inflation pressures."""
    tir = shared_data("tyre", "MagicFormula61_Parameters.tir")
    inputs = np.loadtxt(shared_data("tyre", "mfeval_mf61_mode111_inputs.csv"), delimiter=",", skiprows=1)
    ref = np.genfromtxt(shared_data("tyre", "mfeval_mf61_mode111.csv"), delimiter=",", names=True)
    rows = (inputs[:, 1] == 0) & (inputs[:, 2] == 0) & (inputs[:, 3] == 0)  # kappa, alpha, gamma
    assert rows.sum() == 9
    k = TyreModel.from_tir(tir).params.values
    fz, p = inputs[rows, 0], inputs[rows, 6]
    for got, name in [
        (mf.lateral(k, fz, p).stiffness, "Kya"),
        (mf.lateral(k, fz, p).mu, "muy"),
        (mf.longitudinal(k, fz, p).stiffness, "Kxk"),
        (mf.longitudinal(k, fz, p).mu, "mux"),
    ]:
        np.testing.assert_allclose(got, ref[name][rows], rtol=1e-12, err_msg=name)


def test_peaks_vs_load_match_a_fine_sweep(model: TyreModel) -> None:
    fz = np.array([3000.0, 6752.0, 11000.0])
    t = curves.peaks_vs_load(model, fz)
    a = np.linspace(-0.5, 0.5, 20001)
    fy = model.steady_state(fz[:, None], 0.0, a[None, :]).fy_n
    np.testing.assert_allclose(t.fy_peak_pos_n, fy.max(axis=1), rtol=1e-7)
    np.testing.assert_allclose(t.alpha_at_fy_peak_pos_rad, a[fy.argmax(axis=1)], atol=1e-4)
    k = np.linspace(-0.5, 0.5, 20001)
    fx = model.steady_state(fz[:, None], k[None, :], 0.0).fx_n
    np.testing.assert_allclose(t.fx_peak_neg_n, fx.min(axis=1), rtol=1e-7)
    np.testing.assert_allclose(t.kappa_at_fx_peak_neg, k[fx.argmin(axis=1)], atol=1e-4)
    assert np.all(t.muy_peak > 0.8) and np.all(np.diff(t.muy_peak) < 0)  # load sensitivity
    # The peaks are the Magic Formula's SV + D and SV - D: half their span is the D factor mu Fz.
    y, x = mf.lateral(model.params.values, fz), mf.longitudinal(model.params.values, fz)
    np.testing.assert_allclose((t.fy_peak_pos_n - t.fy_peak_neg_n) / 2, y.d, rtol=1e-9)
    np.testing.assert_allclose((t.fy_peak_pos_n + t.fy_peak_neg_n) / 2, y.sv, rtol=1e-9)
    np.testing.assert_allclose((t.fx_peak_pos_n - t.fx_peak_neg_n) / 2, x.d, rtol=1e-9)
    np.testing.assert_allclose((t.fx_peak_pos_n + t.fx_peak_neg_n) / 2, x.sv, rtol=1e-9)
    np.testing.assert_allclose(t.muy_peak, (y.d + np.abs(y.sv)) / fz, rtol=1e-9)
    np.testing.assert_allclose(t.mux_peak, (x.d + np.abs(x.sv)) / fz, rtol=1e-9)


def test_stiffness_vs_load_is_the_slope_at_zero_slip(model: TyreModel) -> None:
    st = curves.stiffness_vs_load(model, np.array([3000.0, 6752.0, 10000.0]))
    y, x = mf.lateral(model.params.values, st.fz_n), mf.longitudinal(model.params.values, st.fz_n)
    # The slope at zero slip, where the Magic Formula's argument is the horizontal shift SH (analytic).
    np.testing.assert_allclose(st.cornering_stiffness_n_per_rad, mf.slope_at_zero(y), rtol=1e-7)
    np.testing.assert_allclose(st.longitudinal_stiffness_n, mf.slope_at_zero(x), rtol=1e-7)
    # K = BCD is the slope at the shifted origin; this file's small shifts put the two within 0.3 %.
    np.testing.assert_allclose(st.cornering_stiffness_n_per_rad, y.stiffness, rtol=3e-3)
    np.testing.assert_allclose(st.longitudinal_stiffness_n, x.stiffness, rtol=3e-3)
    assert np.all(st.cornering_stiffness_n_per_rad < 0)


def test_friction_ellipse_envelope(model: TyreModel) -> None:
    e = curves.friction_ellipse(model, 6752.0, n_directions=16)
    t = curves.peaks_vs_load(model, np.array([6752.0]))
    i0 = np.argmin(np.abs(e.direction_rad))  # pure traction direction
    assert abs(e.fx_n[i0] - t.fx_peak_pos_n[0]) / t.fx_peak_pos_n[0] < 0.02
    r = np.hypot(e.fx_n, e.fy_n)
    assert np.all(r > 0.8 * min(abs(t.fy_peak_neg_n[0]), t.fx_peak_pos_n[0]))
    direction = np.arctan2(e.fy_n, e.fx_n)
    np.testing.assert_allclose(np.angle(np.exp(1j * (direction - e.direction_rad))), 0.0, atol=2e-3)
