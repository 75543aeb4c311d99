"""The bundled LMP1 tyre reproduces the study's pure-slip peaks at its nominal load and the vehicle's static
camber, and is physically plausible at zero slip (no large built-in side force)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from suspension_analysis.chassis.model import ISO_CAMBER_SIGN
from suspension_analysis.tyre import TyreModel, load_tir
from suspension_analysis.tyre.curves import peaks_vs_load

CONFIG = Path(__file__).resolve().parents[1] / "config"
TIR = CONFIG / "lmp1_tyre.tir"
DEG = math.pi / 180.0
FORCE_RTOL = 0.005  # 0.5 % of the peak value (the study's figures are read off plots)
SLIP_TOL_DEG = 0.1  # slip at the peak within 0.1 deg (0.002 in slip ratio)
ZERO_SLIP_FY_MAX = 0.05  # |Fy(alpha = 0, kappa = 0)| / Fz: ply steer + conicity (+ camber thrust) of a real tyre
ZERO_FORCE_ALPHA_MAX_DEG = 0.3  # slip angle of zero lateral force


def _front_right_static_camber() -> float:
    """ISO-W inclination of the right front tyre at the vehicle file's static camber (rad): the camber the
    study's curves are read at (scripts/fit_lmp1_tyre.py explains the choice)."""
    doc = yaml.safe_load((CONFIG / "vehicle_lmp1.yaml").read_text(encoding="utf-8"))
    return float(ISO_CAMBER_SIGN[1]) * float(doc["suspension"]["static_camber_rad"]["front"])


GAMMA = _front_right_static_camber()


@pytest.fixture(scope="module")
def model() -> TyreModel:
    return load_tir(TIR)


@pytest.fixture(scope="module")
def peaks(model: TyreModel) -> dict[str, tuple[float, float]]:
    fz = model.fz_nominal_n
    t = peaks_vs_load(model, np.array([fz]), GAMMA)
    a = np.linspace(-0.2, 0.2, 40001)
    mz = model.steady_state(fz, 0.0, a, GAMMA).mz_nm
    neg = np.where(a < 0, mz, np.inf).argmin()
    pos = np.where(a > 0, mz, -np.inf).argmax()
    return {
        "fx": (t.fx_peak_neg_n[0], t.kappa_at_fx_peak_neg[0]),
        "fy+": (t.fy_peak_pos_n[0], t.alpha_at_fy_peak_pos_rad[0]),
        "fy-": (t.fy_peak_neg_n[0], t.alpha_at_fy_peak_neg_rad[0]),
        "mz-": (mz[neg], a[neg]),
        "mz+": (mz[pos], a[pos]),
    }


def test_fit_camber_is_the_right_front_static_camber() -> None:
    assert GAMMA == pytest.approx(-3.0 * DEG, abs=1e-4)  # top inboard on the right = top towards +y


# Study figures, slip signs flipped to ISO-W (see scripts/fit_lmp1_tyre.py)
@pytest.mark.parametrize(
    ("name", "value", "slip", "slip_is_angle"),
    [
        ("fx", -7587.0, -0.12, False),
        ("fy+", 5749.0, -4.3 * DEG, True),
        ("fy-", -4691.0, 6.4 * DEG, True),
        ("mz-", -110.0, -3.2 * DEG, True),
        ("mz+", 94.0, 2.5 * DEG, True),
    ],
)
def test_lmp1_peaks(peaks: dict[str, tuple[float, float]], name: str, value: float, slip: float,
                    slip_is_angle: bool) -> None:
    got_value, got_slip = peaks[name]
    assert abs(got_value / value - 1.0) < FORCE_RTOL
    tol = SLIP_TOL_DEG * DEG if slip_is_angle else 0.002
    assert abs(got_slip - slip) < tol


@pytest.mark.parametrize("gamma", [0.0, GAMMA, -GAMMA], ids=["zero_camber", "static_right", "static_left"])
def test_lmp1_zero_slip_force_is_small(model: TyreModel, gamma: float) -> None:
    # A real tyre's force at zero slip (ply steer, conicity, camber thrust) is a few percent of Fz; the first
    # version of this file gave 0.7 Fz through a 1 deg horizontal shift, and the simulated car crabbed.
    fz = model.fz_nominal_n
    fy0 = float(model.steady_state(fz, 0.0, 0.0, gamma).fy_n)
    assert abs(fy0) < ZERO_SLIP_FY_MAX * fz
    a = np.linspace(-2.0 * DEG, 2.0 * DEG, 4001)
    fy = model.steady_state(fz, 0.0, a, gamma).fy_n
    assert np.all(np.diff(fy) < 0)  # monotonic through zero: one zero-force slip angle on this range
    alpha0 = float(np.interp(0.0, -fy, a))
    assert abs(alpha0) < ZERO_FORCE_ALPHA_MAX_DEG * DEG


def test_lmp1_shift_coefficients_are_plausible(model: TyreModel) -> None:
    # ply steer / conicity shifts of a real tyre: |PHY1| <~ 0.003 rad, |PVY1| <~ 0.03 (same for Fx)
    k = model.params
    for key, limit in (("PHY1", 0.003), ("PVY1", 0.03), ("PHX1", 0.003), ("PVX1", 0.03)):
        assert abs(k[key]) <= limit, key  # absent keys read as 0 (MF default)


def test_lmp1_is_mirror_symmetric_in_camber(model: TyreModel) -> None:
    # No camber-independent asymmetry: the left tyre (mirrored ISO-W camber) is the right tyre mirrored,
    # so the car has the same grip in left and right turns with one file on all four corners.
    fz = model.fz_nominal_n
    a = np.linspace(-0.2, 0.2, 401)
    right = model.steady_state(fz, 0.0, a, GAMMA)
    left = model.steady_state(fz, 0.0, -a, -GAMMA)
    np.testing.assert_allclose(left.fy_n, -right.fy_n, atol=1e-6 * fz)
    np.testing.assert_allclose(left.mz_nm, -right.mz_nm, atol=1e-6 * fz)


def test_lmp1_file_is_plausible(model: TyreModel) -> None:
    out = model.steady_state(model.fz_nominal_n, 0.0, 0.0)
    assert out.kya_nprad < 0  # ISO-W sign, as MF-Tyre files
    assert 1.5 < out.mux < 2.2 and 1.1 < out.muy < 1.8  # racing slick friction
    assert 0.3 < out.re_m < model.params["UNLOADED_RADIUS"]
