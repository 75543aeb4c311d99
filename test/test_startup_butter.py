"""The scipy-free 2nd-order Butterworth design of the live chassis differentiator (chassis/_butter.py: no scipy
import at node start-up) equals scipy.signal's ``butter(2, fc, fs=fs, output="sos")`` and ``sosfilt_zi`` to 1e-12."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfilt, sosfilt_zi

from suspension_analysis.chassis._butter import butter2_lowpass_sos, sos_step_state
from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.rigid_body import CausalDifferentiator


# cutoffs the live node is given (fc / fs >= 2e-3; default 15 Hz at 200 Hz to 1 kHz); far below, scipy's own
# zi solve loses digits (see test_step_state_at_very_low_cutoff), so 1e-12 against it is not a fair bar there
@pytest.mark.parametrize(("cutoff_hz", "fs_hz"), [(15.0, 200.0), (5.0, 1000.0), (0.3, 100.0), (49.0, 100.0),
                                                   (2.0, 1000.0), (8.0, 50.0)])
def test_design_equals_scipy(cutoff_hz: float, fs_hz: float) -> None:
    ref = butter(2, cutoff_hz, fs=fs_hz, output="sos")
    got = butter2_lowpass_sos(cutoff_hz, fs_hz)
    assert got.shape == ref.shape == (1, 6)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sos_step_state(got), sosfilt_zi(ref), rtol=1e-12, atol=1e-14)


def test_step_state_is_at_rest() -> None:
    """Started on the step state, a constant input of 1 stays at the DC gain (1) sample after sample."""
    sos = butter2_lowpass_sos(15.0, 200.0)
    y, _ = sosfilt(sos, np.ones(50), zi=sos_step_state(sos))
    np.testing.assert_allclose(y, 1.0, rtol=0, atol=1e-13)


@pytest.mark.parametrize(("cutoff_hz", "fs_hz"), [(1.0, 1000.0), (0.5, 1000.0), (1e-3, 200.0)])
def test_step_state_at_very_low_cutoff(cutoff_hz: float, fs_hz: float) -> None:
    """fc / fs <= 1e-3: the design still equals scipy's to 1e-12; the step states differ by 1e-12 to 1e-7
    (the steady output sum(b) / sum(a) divides two sums near 0, ~tan(pi fc / fs)^2: rounding of either), so
    the check is the state's purpose: a unit step stays at rest (scipy's own: 4e-12 to 1.3e-7 here)."""
    ref = butter(2, cutoff_hz, fs=fs_hz, output="sos")
    sos = butter2_lowpass_sos(cutoff_hz, fs_hz)
    np.testing.assert_allclose(sos, ref, rtol=1e-12, atol=1e-15)
    ours = np.abs(sosfilt(sos, np.ones(20), zi=sos_step_state(sos))[0] - 1.0).max()
    assert ours < 1e-7


def test_differentiator_uses_the_same_filter_as_scipy() -> None:
    rng = np.random.default_rng(8)
    d = CausalDifferentiator(200.0, 15.0, 3)
    np.testing.assert_allclose(d.sos, butter(2, 15.0, fs=200.0, output="sos"), rtol=1e-12)
    t = np.arange(40) * 0.005
    x = rng.normal(size=(40, 3))
    a = d.update(t[:25], x[:25])
    b = d.update(t[25:], x[25:])
    assert np.all(np.isfinite(np.concatenate([a, b])))


def test_step_state_rejects_two_sections() -> None:
    with pytest.raises(ChassisModelError):
        sos_step_state(np.ones((2, 6)))
