"""A small random session (every contract topic) for the bag reading, writing and replay tests."""

from __future__ import annotations

import numpy as np

from suspension_analysis.io import ImuArrays, NavSatFixArrays, SessionArrays, TravelArrays, TwistArrays

T0 = 1_700_000_000_000_000_000
"""First stamp (ns) of the sessions made here."""


def make_session(n: int = 600, seed: int = 1) -> SessionArrays:
    """``n`` IMU and potentiometer samples at 200 Hz with a GPS fix and velocity every 20th, seeded noise."""
    rng = np.random.default_rng(seed)
    t = T0 + np.arange(n, dtype=np.int64) * 5_000_000
    tg = t[::20]
    ng = len(tg)
    cov = np.zeros((ng, 9))
    cov[:, [0, 4, 8]] = [0.25, 0.25, 1.0]
    return SessionArrays(
        imu=ImuArrays(t, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) + [0, 0, 9.81], frame_id="imu_link"),
        fix=NavSatFixArrays(tg, 52.07 + rng.normal(size=ng) * 1e-5, -1.01 + rng.normal(size=ng) * 1e-5,
                            150 + rng.normal(size=ng), position_covariance=cov,
                            position_covariance_type=np.full(ng, 2, np.uint8)),
        vel=TwistArrays(tg, rng.normal(size=(ng, 3))),
        travel=TravelArrays(t, rng.normal(size=(n, 4)) * 0.01),
    )
