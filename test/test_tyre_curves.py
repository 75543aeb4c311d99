"""Tests of the characteristic-curve data functions."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.tyre import TyreModel, curves


@pytest.fixture(scope="module")
def model(shared_data: Callable[..., Path]) -> TyreModel:
    return TyreModel.from_tir(shared_data("tyre", "MagicFormula61_Parameters.tir"))


def test_sweeps_shapes_and_pure_curve(model: TyreModel) -> None:
    s = curves.fy_alpha(model, 6752.0)
    assert s.fy_n.shape == (3, s.slip.size) and s.family_name == "kappa"
    np.testing.assert_array_equal(s.fy_n[0], model.steady_state(6752.0, 0.0, s.slip).fy_n)
    assert np.abs(s.fy_n[1]).max() < np.abs(s.fy_n[0]).max()  # combined slip reduces the lateral peak
    x = curves.fx_kappa(model, 6752.0)
    assert x.fx_n.shape == (3, x.slip.size)
    assert np.abs(x.fx_n[2]).max() < np.abs(x.fx_n[0]).max()
    ls = curves.load_sweep(model)
    assert ls.family.max() <= model.fz_range_n[1] and np.all(np.diff(np.abs(ls.fy_n).max(axis=1)) > 0)
    assert curves.mz_alpha(model, 5000.0).mz_nm.shape[0] == 3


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


def test_stiffness_vs_load_close_to_model_stiffness(model: TyreModel) -> None:
    st = curves.stiffness_vs_load(model, np.array([3000.0, 6752.0, 10000.0]))
    ref = model.steady_state(st.fz_n, 0.0, 0.0)
    # Kya/Kxk are slopes at the shifted origin; the small shifts of this file move them by < 3 %
    np.testing.assert_allclose(st.cornering_stiffness_n_per_rad, ref.kya_nprad, rtol=0.03)
    np.testing.assert_allclose(st.longitudinal_stiffness_n, ref.kxk_n, rtol=0.03)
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
