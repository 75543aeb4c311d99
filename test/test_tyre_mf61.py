"""Parity of the MF 6.1 model with MFeval 4.3.1 reference tables, and API behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.tyre import TyreModel, mfeval
from suspension_analysis.tyre.compat import MFEVAL_COLUMNS
from suspension_analysis.tyre.errors import TyreInputError
from test.helpers.paths import shared_path

TIR = shared_path("tyre", "MagicFormula61_Parameters.tir")
DATA = TIR.parent

FORCE_COLUMNS = {"Fx", "Fy", "Fz", "Mx", "My", "Mz", "Mzr"}


@pytest.fixture(scope="module")
def model() -> TyreModel:
    return TyreModel.from_tir(TIR)


@pytest.mark.parametrize("use_mode", [111, 121, 112])
def test_parity_with_mfeval_tables(model: TyreModel, use_mode: int) -> None:
    inputs = np.loadtxt(DATA / f"mfeval_mf61_mode{use_mode}_inputs.csv", delimiter=",", skiprows=1)
    ref = np.genfromtxt(DATA / f"mfeval_mf61_mode{use_mode}.csv", delimiter=",", skip_header=1)
    assert ref.shape == (inputs.shape[0], 30)
    out = mfeval(model, inputs, use_mode)
    checked = 0
    for j, name in enumerate(MFEVAL_COLUMNS):
        finite = np.isfinite(ref[:, j])
        if name == "instKya" or not finite.any():
            continue
        err = np.abs(out[finite, j] - ref[finite, j])
        if name in FORCE_COLUMNS:
            bad = err > 1e-3  # N or N·m
        else:
            bad = err / np.maximum(1.0, np.abs(ref[finite, j])) > 1e-6
        assert not bad.any(), (
            f"mode {use_mode} column {name}: max error {err.max():.3g} at rows "
            f"{np.flatnonzero(finite)[bad][:5]}"
        )
        checked += int(finite.sum())
    assert checked > 25 * inputs.shape[0] - 10
    # Turn-slip rows with phit = 0 are NaN in the reference (0/0); ours are finite
    assert np.all(np.isfinite(out[:, :28]))


def test_path_and_model_entry_points_agree(model: TyreModel) -> None:
    x = np.array([[4000.0, 0.05, 0.05, 0.01, 0.0, 20.0, 0.0]])
    assert np.array_equal(mfeval(str(TIR), x, 111), mfeval(model, x, 111))


def test_steady_state_matches_mfeval_and_broadcasts(model: TyreModel) -> None:
    alpha = np.linspace(-0.2, 0.2, 9)
    out = model.steady_state(5000.0, 0.03, alpha[:, None], gamma=np.array([-0.02, 0.0, 0.02]), vx=25.0)
    assert out.fy_n.shape == (9, 3) and out.re_m.shape == (9, 3)
    rows = np.column_stack(
        [
            np.full(9, 5000.0),
            np.full(9, 0.03),
            alpha,
            np.full(9, 0.02),
            np.zeros(9),
            np.full(9, 25.0),
            np.zeros(9),
        ]
    )
    ref = mfeval(model, rows, 111)
    np.testing.assert_allclose(out.fy_n[:, 2], ref[:, 1], rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(out.mz_nm[:, 2], ref[:, 5], rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(out.omega_radps[:, 2], ref[:, 18], rtol=1e-13)


def test_fast_path_equals_full_model(model: TyreModel) -> None:
    rng = np.random.default_rng(4)
    n = 40000  # several chunks
    fz = rng.uniform(500, 12000, n)
    kappa = rng.uniform(-0.3, 0.3, n)
    alpha = rng.uniform(-0.3, 0.3, n)
    gamma = rng.uniform(-0.05, 0.05, n)
    vx = rng.uniform(0.2, 80, n)  # includes the low-speed band
    fx, fy = model.fx_fy(fz, kappa, alpha, gamma, vx=vx)
    full = model.steady_state(fz, kappa, alpha, gamma, vx=vx)
    np.testing.assert_array_equal(fx, full.fx_n)
    np.testing.assert_array_equal(fy, full.fy_n)
    fx1, _ = model.fx_fy(6000.0, kappa[:10], 0.0)
    np.testing.assert_array_equal(fx1, model.steady_state(6000.0, kappa[:10], 0.0).fx_n)


def test_signs_and_friction_scaling(model: TyreModel) -> None:
    out = model.steady_state(6752.0, np.array([0.1, -0.1, 0.0, 0.0]), np.array([0.0, 0.0, 0.05, -0.05]))
    assert out.fx_n[0] > 0 > out.fx_n[1]  # traction positive
    assert out.fy_n[2] < 0 < out.fy_n[3]  # this file: PKY1 < 0
    assert out.kya_nprad[2] < 0
    wet = model.with_scaling(LMUX=0.6, LMUY=0.6)
    peak_dry = np.abs(model.steady_state(6752.0, 0.0, np.linspace(0, 0.3, 61)).fy_n).max()
    peak_wet = np.abs(wet.steady_state(6752.0, 0.0, np.linspace(0, 0.3, 61)).fy_n).max()
    assert 0.55 < peak_wet / peak_dry < 0.65


def test_low_speed_and_standstill(model: TyreModel) -> None:
    out = model.steady_state(6000.0, 0.1, 0.1, vx=np.array([0.0, 0.5, 1.0, 2.0]))
    assert np.all(np.isfinite(out.fx_n)) and np.all(np.isfinite(out.mz_nm))
    assert out.my_nm[0] == 0.0 and out.alpha_rad[0] == 0.0
    assert abs(out.fx_n[0]) < abs(out.fx_n[1]) < abs(out.fx_n[3])  # forces fade out towards standstill


def test_bad_inputs(model: TyreModel) -> None:
    with pytest.raises(TyreInputError):
        mfeval(model, np.zeros((3, 5)), 111)
    with pytest.raises(TyreInputError):
        mfeval(model, np.zeros((3, 7)), 131)
    with pytest.raises(TyreInputError):
        mfeval(model, np.zeros((3, 7)), 11)
    with pytest.raises(TyreInputError):
        model.steady_state(np.ones(3), np.ones(4), 0.0)
    with pytest.raises(TyreInputError):
        model.fx_fy("a", 0.0, 0.0)
