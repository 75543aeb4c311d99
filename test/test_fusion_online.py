"""The live door: FusionFilter fed message by message (what imu_gps_fusion runs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from suspension_analysis.fusion.attitude import wrap_angle
from suspension_analysis.fusion.online import FusionFilter, FusionState, replay_causal
from suspension_analysis.fusion.session import FusionConfig, fuse_session
from suspension_analysis.fusion.synthetic import SensorSpec, SyntheticSession, simulate_session
from test.helpers.fusion import replay_errors, session_messages


@pytest.fixture(scope="module")
def session() -> SyntheticSession:
    return simulate_session(40.0, seed=31, sensors=SensorSpec(imu_rate_hz=100.0, gps_latency_s=0.1))


def _replay(
    ses: SyntheticSession, cfg: FusionConfig, delay: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c, e, k = replay_errors(ses, config=cfg, arrival_delay_s=delay)
    ey = np.degrees(wrap_angle(c.yaw_rad - ses.truth_imu.yaw_rad[k]))
    return c.t_s, e, ey


def test_causal_accuracy_with_latency(session: SyntheticSession) -> None:
    cfg = FusionConfig(gps_latency_s=0.1)
    t, e, ey = _replay(session, cfg, delay=0.1)  # stamps 0.1 s late, arriving 0.1 s after the stamp
    gps = np.linalg.norm(session.gps_enu_m[:, :2] - session.truth_gps.position_enu_m[:, :2], axis=1)
    late = t > 10.0
    assert np.sqrt(np.mean(e[late] ** 2)) < 0.9 * np.sqrt(np.mean(gps**2))
    assert np.sqrt(np.mean(ey[late] ** 2)) < 0.5
    # Latency ignored: the fixes are taken 0.1 s late, 2-8 m along the track at these speeds.
    _, e_bad, _ = _replay(session, FusionConfig(), delay=0.1)
    assert np.sqrt(np.mean(e_bad[late] ** 2)) > 2.0 * np.sqrt(np.mean(e[late] ** 2))


def test_bad_messages_leave_the_state_untouched(session: SyntheticSession) -> None:
    ses = session
    clean, dirty = FusionFilter(), FusionFilter()
    j = 0
    n = 1500
    for k in range(n):
        t = float(ses.imu_t_s[k])
        while j < ses.gps_t_s.size and ses.gps_t_s[j] <= t:
            args = (float(ses.gps_t_s[j]), float(ses.lat_deg[j]), float(ses.lon_deg[j]), float(ses.alt_m[j]))
            for flt in (clean, dirty):
                flt.add_gps_fix(*args, ses.gps_cov_m2[j])
                flt.add_gps_velocity(args[0], ses.gps_vel_enu_mps[j], ses.gps_vel_cov_m2ps2[j])
            if j % 7 == 0:
                assert not dirty.add_gps_fix(args[0], math.nan, args[2], args[3])  # NaN
                assert not dirty.add_gps_fix(*args, ses.gps_cov_m2[j])  # duplicate stamp
                assert not dirty.add_gps_fix(args[0] + 0.01, *args[1:], status=-1)  # no fix
                assert not dirty.add_gps_velocity(args[0], [math.inf, 0.0, 0.0])
            j += 1
        s1 = clean.add_imu(t, ses.gyro_radps[k], ses.specific_force_mps2[k])
        s2 = dirty.add_imu(t, ses.gyro_radps[k], ses.specific_force_mps2[k])
        if k % 13 == 0:
            assert dirty.add_imu(t, ses.gyro_radps[k], ses.specific_force_mps2[k]) is None  # duplicate
            assert (
                dirty.add_imu(t - 0.5, ses.gyro_radps[k], ses.specific_force_mps2[k]) is None
            )  # back in time
            assert dirty.add_imu(t + 0.001, [math.nan, 0, 0], ses.specific_force_mps2[k]) is None
            assert dirty.add_imu(t + 0.001, [0.0, 0.0], [0.0, 0.0, 9.8]) is None  # wrong size
        assert (s1 is None) == (s2 is None)
        if s1 is not None and s2 is not None:
            assert np.array_equal(s1.position_enu_m, s2.position_enu_m)
            assert np.array_equal(s1.quaternion_xyzw, s2.quaternion_xyzw)
    d = dirty.diagnostics()
    n_bad = len(range(0, n, 13))
    assert d.imu.out_of_order == 2 * n_bad and d.imu.nonfinite == 2 * n_bad
    assert d.fix.no_fix > 0 and d.fix.nonfinite > 0 and d.fix.out_of_order > 0 and d.vel.nonfinite > 0
    assert d.clock_resets == 0 and d.healthy


def test_clock_jump_back_restarts_the_estimate(session: SyntheticSession) -> None:
    ses = session
    flt = FusionFilter()

    def feed(t_end: float) -> None:
        j = 0
        for k in range(ses.imu_t_s.size):
            t = float(ses.imu_t_s[k])
            if t > t_end:
                break
            while j < ses.gps_t_s.size and ses.gps_t_s[j] <= t:
                flt.add_gps_fix(
                    float(ses.gps_t_s[j]),
                    float(ses.lat_deg[j]),
                    float(ses.lon_deg[j]),
                    float(ses.alt_m[j]),
                    ses.gps_cov_m2[j],
                )
                j += 1
            flt.add_imu(t, ses.gyro_radps[k], ses.specific_force_mps2[k])

    feed(15.0)
    first = flt.state
    feed(15.0)  # looped replay: the same stamps from the start
    d = flt.diagnostics()
    assert d.clock_resets == 1 and d.imu.out_of_order == 0 and d.healthy
    assert first is not None and flt.state is not None
    # Same messages after the restart: the same estimate as the first time round.
    assert np.allclose(flt.state.position_enu_m, first.position_enu_m, atol=1e-9)


def _late_runs(
    ses: SyntheticSession, delay: float, revised: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    out = []
    messages = session_messages(ses)
    for d in (0.0, delay):
        c = replay_causal(
            **messages,
            config=FusionConfig(gps_latency_s=0.1),
            arrival_delay_s=d,
            revised=revised,
        )
        out.append(c)
    a, b = out
    k = np.searchsorted(a.t_s, b.t_s)
    return b.t_s, np.linalg.norm(b.position_enu_m - a.position_enu_m[k], axis=1), np.degrees(
        np.abs(b.roll_rad - a.roll_rad[k])
    )


def test_late_gps_arrival_settles_to_prompt_arrival(session: SyntheticSession) -> None:
    """A GPS message 0.5 s late rewinds the attitude filter with the navigation filter and re-runs the
    IMU steps since (speed/course references, fed-back attitude error, gyro bias), and the first fix
    starts the estimate at its own time: once the messages are in, every step's estimate is the one of
    prompt arrival. (The states published when each IMU sample arrived differ by the 0.5 s longer
    prediction, which no rewind can undo: that is test_late_gps_arrival_matches_prompt_arrival.)
    Rewinding the navigation filter alone would leave 2.4 m / 2.4 deg of roll."""
    t, e, er = _late_runs(session, 0.5, revised=True)
    settled = t > 10.0
    assert settled.sum() > 2000
    assert e[settled].max() < 0.01 and er[settled].max() < 0.01


def test_late_gps_arrival_matches_prompt_arrival(session: SyntheticSession) -> None:
    """GPS messages arriving 0.5 s after the IMU samples of their time (within the 1 s rewind history)
    give the estimate of prompt arrival; the first fix's epoch velocity (arriving after the fix)
    restarts the filter speed x lag further on, and the receiver velocity counts as fresh by its
    arrival, so neither the start nor the gate goes wrong. Beyond the history the late fixes are
    dropped and counted."""
    ses = session
    cfg = FusionConfig(gps_latency_s=0.1)
    messages = session_messages(ses)

    def run(delay: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
        c = replay_causal(
            **messages,
            config=cfg,
            arrival_delay_s=delay,
        )
        return c.t_s, c.position_enu_m, c.roll_rad, c.diagnostics.fixes_rejected, c.diagnostics.late_dropped

    t0, p0, r0, rej0, _ = run(0.0)
    t1, p1, r1, rej1, late1 = run(0.5)
    k = np.searchsorted(t0, t1)
    assert np.array_equal(t0[k], t1)
    e = np.linalg.norm(p1 - p0[k], axis=1)
    # Start: placed at the fix plus velocity x lag, not 0.5 s x 20-80 m/s behind.
    assert e[t1 < 2.0].max() < 8.0
    assert rej1 <= rej0 + 1
    assert late1 <= 10  # only the fixes stamped before the filter started
    # Beyond the history (1 s): every fix too late, dropped and counted, nothing gated or applied.
    _, p2, _, _, late2 = run(1.5)
    assert late2 >= 2 * (ses.gps_t_s.size - 20) and np.all(np.isfinite(p2))  # fixes and velocities


def _feed_by_hand(flt: FusionFilter, ses: SyntheticSession, gps_first: bool = False) -> list[FusionState]:
    """The session's messages into ``flt`` one at a time in stamp order, as the node gets them (an IMU
    sample before the GPS messages of the same stamp; with ``gps_first`` the first IMU sample after
    those of its stamp); the states it returns."""
    out: list[FusionState] = []
    j = 0
    for k in range(ses.imu_t_s.size):
        t = float(ses.imu_t_s[k])
        while j < ses.gps_t_s.size and (ses.gps_t_s[j] < t or (gps_first and k == 0 and ses.gps_t_s[j] == t)):
            tg = float(ses.gps_t_s[j])
            flt.add_gps_fix(tg, float(ses.lat_deg[j]), float(ses.lon_deg[j]), float(ses.alt_m[j]), ses.gps_cov_m2[j])
            flt.add_gps_velocity(tg, ses.gps_vel_enu_mps[j], ses.gps_vel_cov_m2ps2[j])
            j += 1
        s = flt.add_imu(t, ses.gyro_radps[k], ses.specific_force_mps2[k])
        if s is not None:
            out.append(s)
    return out


def test_offline_causal_fusion_is_the_live_filter(session: SyntheticSession) -> None:
    """``fuse_session(smooth=False)`` (the pipeline's causal path) is the live filter: the same states
    as FusionFilter fed the messages by hand, with a GPS latency and a lever arm."""
    cfg = FusionConfig(gps_latency_s=0.1, gps_lever_arm_m=(-0.25, 0.0, 0.68))
    res = fuse_session(**session_messages(session), config=cfg, smooth=False)
    flt = FusionFilter(cfg)
    live = _feed_by_hand(flt, session)
    assert not res.smoothed and res.t_s.size == len(live) > 0.99 * session.imu_t_s.size
    assert np.array_equal(res.t_s, [s.t_s for s in live])
    for name in ("position_enu_m", "velocity_enu_mps", "quaternion_xyzw", "accel_body_mps2"):
        ref = np.array([getattr(s, name) for s in live])
        np.testing.assert_allclose(getattr(res, name), ref, rtol=0.0, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(res.position_cov_m2, [s.position_cov_m2 for s in live], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res.velocity_cov_m2ps2, [s.velocity_cov_m2ps2 for s in live], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res.accel_bias_mps2, [s.accel_bias_mps2 for s in live], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(res.gyro_bias_radps, [s.gyro_bias_radps for s in live], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(res.yaw_rad, [s.yaw_rad for s in live], rtol=0.0, atol=1e-12)
    assert flt.datum == res.datum
    d = flt.diagnostics()
    # Every fix but the one starting the filter went through its gate; gps_accepted counts both.
    assert int(res.gps_accepted.sum()) == d.fixes_accepted + 1


def test_gps_before_the_first_imu_sample_gives_the_same_estimate() -> None:
    """GPS messages arriving just ahead of the first IMU sample (same stamp, other topics) give the
    estimate of arrival after it: the first fix is the datum (as offline: the first kept fix) and
    starts the filter, instead of the ENU origin and the start moving to the next fix (~2 m on)."""
    ses = simulate_session(12.0, seed=32, sensors=SensorSpec(imu_rate_hz=100.0))
    assert ses.gps_t_s[0] == ses.imu_t_s[0]
    imu_first, gps_first = FusionFilter(), FusionFilter()
    a = _feed_by_hand(imu_first, ses)
    b = _feed_by_hand(gps_first, ses, gps_first=True)
    assert gps_first.datum is not None and gps_first.datum == imu_first.datum
    assert (gps_first.datum.lat_deg, gps_first.datum.lon_deg) == (float(ses.lat_deg[0]), float(ses.lon_deg[0]))
    assert len(a) == len(b) == ses.imu_t_s.size - 1
    # The same but for the gravity of the first IMU step (the datum's normal gravity known before it).
    for name in ("position_enu_m", "velocity_enu_mps", "quaternion_xyzw"):
        ref = [getattr(s, name) for s in a]
        np.testing.assert_allclose([getattr(s, name) for s in b], ref, atol=1e-5, err_msg=name)
    assert gps_first.diagnostics().fix == imu_first.diagnostics().fix
