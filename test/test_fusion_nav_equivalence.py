"""The navigation filter three ways on the same measurements: filterpy's ``KalmanFilter`` stepped per
IMU sample with F, Q, H written here from the equations of ``nav_model``'s docstring (the independent
reference), the live ring-buffer filter (``live_nav.LiveNavigationFilter``, on-time and late
measurements) and the offline forward pass at the GPS rate (``kalman.forward_pass``). State,
covariance and every gate decision must agree."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis.fusion.kalman import filter_session, forward_pass
from suspension_analysis.fusion.live_nav import LiveNavigationFilter
from test.helpers.nav import GRAVITY, FilterpyNavigation, Scenario, make_scenario, scenario_measurements

TOL = 1e-9


def run_reference(sc: Scenario) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    """filterpy per IMU step: posteriors (N, 15), (N, 15, 15) after each step (0 = initial), decisions."""
    ref = FilterpyNavigation(sc.cfg, float(sc.t[0]), sc.x0, sc.p0)
    xs, ps, acc = [ref.x], [ref.P], []
    j = 0
    for k in range(1, sc.t.size):
        here = []
        while j < len(sc.meas) and sc.meas[j].t_m <= sc.t[k]:
            here.append(sc.meas[j])
            j += 1
        acc += ref.step(float(sc.t[k]), 0.5 * (sc.accel[k - 1] + sc.accel[k]), sc.rot[k], here)
        xs.append(ref.x)
        ps.append(ref.P)
    return np.array(xs), np.array(ps), acc


def run_live(sc: Scenario, delay_s: float = 0.0) -> tuple[np.ndarray, np.ndarray, list[bool], LiveNavigationFilter]:
    """The live filter, each measurement submitted ``delay_s`` after its time (0: before the step it
    belongs to is predicted; > 0: after later steps, so it rewinds). States after each step; when
    late, the states of the history as finally re-run are only in the filter, the last one returned."""
    nav = LiveNavigationFilter(sc.cfg)
    nav.initialise(float(sc.t[0]), sc.x0[0:3], sc.x0[3:6], sc.p0[0:3, 0:3], sc.p0[3:6, 3:6])
    assert np.array_equal(nav.P, sc.p0)
    xs, ps = [nav.x], [nav.P]
    handles = []
    j = 0
    for k in range(1, sc.t.size):
        while j < len(sc.meas) and sc.meas[j].t_m + delay_s <= sc.t[k - 1 if delay_s > 0 else k]:
            m = sc.meas[j]
            upd = nav.update_position if m.is_pos else nav.update_velocity
            handles.append(upd(m.t_m, m.z, m.cov))
            j += 1
        nav.predict(float(sc.t[k]), 0.5 * (sc.accel[k - 1] + sc.accel[k]), sc.rot[k], gravity_mps2=GRAVITY)
        xs.append(nav.x)
        ps.append(nav.P)
    for m in sc.meas[j:]:
        (nav.update_position if m.is_pos else nav.update_velocity)(m.t_m, m.z, m.cov)
    return np.array(xs), np.array(ps), [h.accepted for h in handles], nav


def assert_close(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """|a - b| <= TOL (1 + |b|) elementwise (absolute near 0, relative on large values)."""
    err = np.max(np.abs(a - b) / (1.0 + np.abs(b)))
    assert err <= TOL, f"{what}: {err:.3g}"


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return make_scenario()


@pytest.fixture(scope="module")
def reference(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    return run_reference(scenario)


def test_reference_scenario_exercises_the_gate(reference: tuple[np.ndarray, np.ndarray, list[bool]]) -> None:
    _, _, acc = reference
    assert not acc[14]  # the single outlier (position 7)
    assert acc[60:64] == [False, False, False, True]  # three rejected in a row, then forced
    assert np.mean(acc) > 0.9


def test_live_filter_equals_filterpy(scenario: Scenario, reference: tuple[np.ndarray, np.ndarray, list[bool]]) -> None:
    x_ref, p_ref, acc_ref = reference
    x, p, acc, nav = run_live(scenario)
    assert acc == acc_ref
    assert nav.counters.forced_accepts >= 1
    assert_close(x, x_ref, "live state")
    assert_close(p, p_ref, "live covariance")


def test_live_filter_with_late_measurements_equals_filterpy(
    scenario: Scenario, reference: tuple[np.ndarray, np.ndarray, list[bool]]
) -> None:
    # Every measurement arrives 0.25 s (about 50 IMU steps) after its time: each one rewinds the
    # filter and re-runs the steps since; the final state is the on-time one.
    x_ref, p_ref, acc_ref = reference
    _, _, acc, nav = run_live(scenario, delay_s=0.25)
    assert nav.counters.too_late == 0
    assert acc == acc_ref[: len(acc)]
    assert_close(nav.x, x_ref[-1], "late live state")
    assert_close(nav.P, p_ref[-1], "late live covariance")


def test_offline_forward_pass_equals_filterpy(
    scenario: Scenario, reference: tuple[np.ndarray, np.ndarray, list[bool]]
) -> None:
    sc = scenario
    x_ref, p_ref, acc_ref = reference
    meas = scenario_measurements(sc)
    fp = forward_pass(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY)
    assert fp.accepted.tolist() == acc_ref
    assert fp.knots.size < sc.t.size / 5  # it does run at the GPS rate
    assert_close(fp.run.x_post, x_ref[fp.knots], "offline state at the epochs")
    assert_close(fp.run.p_post, p_ref[fp.knots], "offline covariance at the epochs")
    # Between the epochs the forward state is the prediction: the per-step filter's at every sample.
    track = filter_session(sc.t, sc.accel, sc.rot, meas, sc.x0, sc.p0, sc.cfg, GRAVITY, smooth=False)
    assert_close(track.x, x_ref, "offline state at every sample")
