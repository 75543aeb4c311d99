"""The live (causal) fusion through a 10 s GPS outage at racing speed (target: under 3 m at its end).

FusionFilter is fed message by message (replay_causal, as the node) on the analytic synthetic session
with its default sensor errors (gyro turn-on bias 0.17 deg/s per axis, accelerometer bias 0.05 m/s^2),
the outage placed in the second lap, after a lap of driving with GPS (as in a race: the filter has
been running). Truth is exact, so the error at the end of the outage is the coasting error.
"""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.fusion.online import CausalTrack
from suspension_analysis.fusion.synthetic import SensorSpec, SyntheticSession, SyntheticTrack, simulate_session
from test.helpers.fusion import replay_errors

OUTAGE_S = 10.0


def _window(kind: str) -> float:
    """Start (s) of the 10 s of the second lap with the highest mean speed ("fast") or mean |yaw rate|
    ("corners"), on a 0.1 s grid of the analytic truth."""
    tr = SyntheticTrack().truth(np.arange(0.0, 180.0, 0.1))
    x = np.linalg.norm(tr.velocity_enu_mps, axis=1) if kind == "fast" else np.abs(tr.gyro_radps[:, 2])
    w = int(OUTAGE_S / 0.1)
    mean = np.convolve(x, np.ones(w) / w, "valid")
    first = 1000  # after 100 s (more than a lap) of driving
    return float(tr.t_s[first + int(np.argmax(mean[first : first + 800]))])


def _run(start: float, seed: int) -> tuple[SyntheticSession, CausalTrack, np.ndarray]:
    ses = simulate_session(
        start + 20.0, seed=seed, sensors=SensorSpec(imu_rate_hz=100.0, outages=((start, start + OUTAGE_S),))
    )
    c, e, _ = replay_errors(ses)
    return ses, c, e


@pytest.mark.parametrize(("kind", "limit_m"), [("fast", 2.0), ("corners", 2.7)])
def test_live_error_after_10_s_outage(kind: str, limit_m: float) -> None:
    start = _window(kind)
    ses, c, e = _run(start, seed=13)
    tr = ses.truth_imu
    inside_truth = (tr.t_s >= start) & (tr.t_s < start + OUTAGE_S)
    speed = np.linalg.norm(tr.velocity_enu_mps[inside_truth], axis=1)
    if kind == "fast":
        assert speed.mean() > 60.0  # racing speed: some 700 m without GPS
    else:
        assert np.degrees(np.abs(tr.gyro_radps[inside_truth, 2])).mean() > 10.0  # a corner sequence
    inside = (c.t_s >= start) & (c.t_s < start + OUTAGE_S)
    first, last = np.flatnonzero(inside)[[0, -1]]
    # Target 3 m at the end of the outage, with margin.
    assert e[last] < limit_m
    # The filter knows it is coasting: the covariance grows and the error stays within 3 sigma.
    sig = np.sqrt(c.position_cov_m2[:, 0, 0] + c.position_cov_m2[:, 1, 1])
    assert sig[last] > 5.0 * sig[first - 1]
    assert e[last] < 3.0 * sig[last]
    # GPS back: accepted (no gate lock-out) and the error collapses again.
    after = (c.t_s > start + OUTAGE_S + 3.0) & (c.t_s < start + OUTAGE_S + 10.0)
    assert np.max(e[after]) < 1.2
    assert c.diagnostics.fixes_rejected < 0.02 * c.diagnostics.fixes_accepted
