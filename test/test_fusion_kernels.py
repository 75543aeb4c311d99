"""The compiled fusion loops (``fusion/kernels.py``) against the numpy paths they stand for: the GPS-rate
forward filter (``kalman.filter_knots`` against ``filter_knots_python``, which calls
``nav_model.apply_measurement`` as the live filter does) and the RTS recursion, on the navigation
scenario with outliers, a forced accept and an outage, and the attitude's block loop
(``attitude._block_pass``) on a noisy synthetic track (fixed seeds)."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from suspension_analysis.fusion import attitude, kalman
from suspension_analysis.fusion.attitude import estimate_attitude
from suspension_analysis.fusion.kalman import filter_session, forward_pass, rts_smooth_adjoint
from suspension_analysis.fusion.synthetic import SyntheticTrack
from test.helpers.fusion import noisy_attitude_inputs
from test.helpers.nav import GRAVITY, make_scenario, scenario_measurements

RTOL = 1e-12


@pytest.fixture(autouse=True)
def compiled_at_any_size(monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernels run on these short scenarios too (the callers keep Python below a size)."""
    monkeypatch.setattr(kalman, "COMPILED_MIN_EPOCHS", 0)
    monkeypatch.setattr(attitude, "COMPILED_MIN_BLOCKS", 0)


def _close(a: np.ndarray, b: np.ndarray, rtol: float = RTOL) -> None:
    """Equal to ``rtol`` of each array's largest magnitude (entries near zero compared at that scale)."""
    scale = max(float(np.max(np.abs(b))), 1e-300)
    assert np.max(np.abs(a - b)) <= rtol * scale, float(np.max(np.abs(a - b)) / scale)


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_knot_filter_equals_the_numpy_loop(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    sc = make_scenario(seed=seed)
    meas = scenario_measurements(sc)
    compiled = forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    monkeypatch.setattr(kalman, "filter_knots", kalman.filter_knots_python)
    python = forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    a, b = compiled.run, python.run
    assert a.accepted.tolist() == b.accepted.tolist()
    assert not a.accepted.all() and a.counters.forced_accepts >= 1  # the gate and the forced accept ran
    assert dataclasses.asdict(a.counters) == dataclasses.asdict(b.counters)
    for got, want in ((a.x_prior, b.x_prior), (a.x_post, b.x_post)):
        for i in range(got.shape[1]):  # per state component (metres next to radians)
            _close(got[:, i], want[:, i])
    _close(a.p_prior, b.p_prior)
    _close(a.p_post, b.p_post)


def test_knot_filter_rejects_a_non_positive_innovation_covariance(monkeypatch: pytest.MonkeyPatch) -> None:
    """An S that is not positive definite (a negative measurement covariance) is rejected and counted,
    as ``apply_measurement`` does."""
    sc = make_scenario(seed=21)
    meas = scenario_measurements(sc)
    cov = meas.cov.copy()
    cov[5] = -1e6 * np.eye(3)
    meas = dataclasses.replace(meas, cov=cov)
    compiled = forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    monkeypatch.setattr(kalman, "filter_knots", kalman.filter_knots_python)
    python = forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    assert not compiled.accepted[5]
    assert compiled.accepted.tolist() == python.accepted.tolist()
    assert dataclasses.asdict(compiled.run.counters) == dataclasses.asdict(python.run.counters)
    _close(compiled.run.p_post, python.run.p_post)


def test_size_thresholds_choose_the_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """Below the thresholds the Python paths run (no numba), from them the kernels, unless numba is not
    installed."""
    sc = make_scenario(seed=21)
    meas = scenario_measurements(sc)
    called: list[str] = []
    python = kalman.filter_knots_python
    monkeypatch.setattr(kalman, "filter_knots_python", lambda *a: called.append("python") or python(*a))
    monkeypatch.setattr(kalman, "COMPILED_MIN_EPOCHS", 10**9)
    forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    assert called == ["python"]
    monkeypatch.setattr(kalman, "COMPILED_MIN_EPOCHS", 0)
    forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    assert called == ["python"]
    monkeypatch.setattr(kalman, "jit_available", lambda: False)  # numba not installed: Python at any size
    forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    assert called == ["python", "python"]


def test_rts_recursion_equals_the_numpy_loop() -> None:
    sc = make_scenario(seed=22)
    run = forward_pass(sc.t, sc.accel, sc.rot, scenario_measurements(sc), sc.x0, sc.p0, sc.cfg, GRAVITY)
    phi = np.concatenate([np.eye(15)[None], run.phi], axis=0)
    args = (run.run.x_post, run.run.p_post, run.run.x_prior, run.run.p_prior, phi)
    xs_c, ps_c, lam_c = rts_smooth_adjoint(*args, compiled=True)
    xs_n, ps_n, lam_n = rts_smooth_adjoint(*args, compiled=False)
    for i in range(15):
        _close(xs_c[:, i], xs_n[:, i])
        _close(lam_c[:, i], lam_n[:, i], 1e-9)  # lambda = P^-1 dx: the difference of near-equal states
    _close(ps_c, ps_n)


def test_session_filter_compiled_equals_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """The smoothed IMU-rate trajectory and covariances through both paths."""
    sc = make_scenario(seed=23)
    meas = scenario_measurements(sc)
    compiled = filter_session(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY, smooth=True)
    monkeypatch.setattr(kalman, "filter_knots", kalman.filter_knots_python)
    original = kalman.rts_smooth_adjoint
    monkeypatch.setattr(kalman, "rts_smooth_adjoint", lambda *a: original(*a, compiled=False))
    python = filter_session(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY, smooth=True)
    assert compiled.accepted.tolist() == python.accepted.tolist()
    for i in range(15):
        _close(compiled.x[:, i], python.x[:, i], 1e-11)
    _close(compiled.position_cov_m2, python.position_cov_m2)


@pytest.mark.parametrize("smooth", [False, True])
def test_attitude_block_pass_equals_the_python_loop(smooth: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """The block filter (three passes when smoothed) on a noisy, biased 60 s of the synthetic track."""
    tr = SyntheticTrack().truth(np.arange(0.0, 60.0, 0.01))
    gyro, f, kw = noisy_attitude_inputs(tr)

    def run() -> tuple[np.ndarray, np.ndarray]:
        est = estimate_attitude(tr.t_s, gyro, f, smooth=smooth, **kw)
        return est.quaternion_xyzw, est.gyro_bias_radps

    q_c, b_c = run()
    monkeypatch.setattr(attitude, "_block_pass", functools.partial(attitude._block_pass, compiled=False))
    q_p, b_p = run()
    _close(q_c, q_p)
    _close(b_c, b_p)
