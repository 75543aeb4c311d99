"""The bundled LMP1 tyre reproduces the study's pure-slip peaks at its nominal load."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.tyre import load_tir
from suspension_analysis.tyre.curves import peaks_vs_load

TIR = Path(__file__).resolve().parents[1] / "config" / "lmp1_tyre.tir"
DEG = math.pi / 180.0
FORCE_RTOL = 0.005  # 0.5 % of the peak value (the study's figures are read off plots)
SLIP_TOL_DEG = 0.1  # slip at the peak within 0.1 deg (0.002 in slip ratio)


@pytest.fixture(scope="module")
def peaks() -> dict[str, tuple[float, float]]:
    model = load_tir(TIR)
    fz = model.fz_nominal_n
    t = peaks_vs_load(model, np.array([fz]))
    a = np.linspace(-0.2, 0.2, 40001)
    mz = model.steady_state(fz, 0.0, a).mz_nm
    neg = np.where(a < 0, mz, np.inf).argmin()
    pos = np.where(a > 0, mz, -np.inf).argmax()
    return {
        "fx": (t.fx_peak_neg_n[0], t.kappa_at_fx_peak_neg[0]),
        "fy+": (t.fy_peak_pos_n[0], t.alpha_at_fy_peak_pos_rad[0]),
        "fy-": (t.fy_peak_neg_n[0], t.alpha_at_fy_peak_neg_rad[0]),
        "mz-": (mz[neg], a[neg]),
        "mz+": (mz[pos], a[pos]),
    }


# Study figures (issue 4, item 7), slip signs flipped to ISO-W (see scripts/fit_lmp1_tyre.py)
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


def test_lmp1_file_is_plausible() -> None:
    model = load_tir(TIR)
    out = model.steady_state(model.fz_nominal_n, 0.0, 0.0)
    assert out.kya_nprad < 0  # ISO-W sign, as MF-Tyre files
    assert 1.5 < out.mux < 2.2 and 1.1 < out.muy < 1.8  # racing slick friction
    assert 0.3 < out.re_m < model.params["UNLOADED_RADIUS"]
