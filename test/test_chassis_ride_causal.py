"""The causal kinematic ride heights (chassis.ride_height.CausalKinematicRideHeights): the offline
kinematic equations (point velocities, cumulative trapezoid, 2nd-order Butterworth high-pass) with the
high-pass run forwards only; chunks of any length and the per-sample recursion give the same result."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.signal import butter, sosfilt
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.ride_height import (
    CausalKinematicRideHeights,
    butter2_highpass_sos,
    kinematic_plane,
    point_vertical_velocity,
    road_attitude,
)
from suspension_analysis.chassis.vehicle import load_vehicle


@pytest.mark.parametrize(("fc", "fs"), [(0.5, 200.0), (0.5, 1000.0), (3.0, 100.0), (40.0, 100.0)])
def test_highpass_section_is_scipys(fc: float, fs: float) -> None:
    np.testing.assert_allclose(
        butter2_highpass_sos(fc, fs), butter(2, fc, "highpass", fs=fs, output="sos"), rtol=1e-12, atol=1e-14
    )


def test_highpass_rejects_a_cutoff_above_nyquist() -> None:
    with pytest.raises(ChassisModelError):
        butter2_highpass_sos(60.0, 100.0)


def _drive(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    t = 3.0 + np.arange(n) * 5e-3 + rng.uniform(0.0, 1e-3, n)
    rot = Rotation.from_euler("ZYX", np.cumsum(rng.normal(0.0, 0.01, (n, 3)), axis=0)).as_matrix()
    w = rng.normal(0.0, 0.4, (n, 3))
    v = rng.normal([20.0, 3.0, 0.0], [5.0, 1.0, 0.3], (n, 3))
    return t, v, w, rot


def test_causal_is_the_trapezoid_integral_then_scipys_forward_highpass_in_any_chunks() -> None:
    p = load_vehicle().geometry.ride_height_points_m
    t, v, w, rot = _drive(700, seed=5)
    z = cumulative_trapezoid(point_vertical_velocity(v, w, rot, p), t, axis=0, initial=0.0)
    want = kinematic_plane(sosfilt(butter(2, 0.5, "highpass", fs=200.0, output="sos"), z, axis=0), p)
    whole = CausalKinematicRideHeights(200.0, p, 0.5).update(t, v, w, rot)
    np.testing.assert_allclose(whole.ride_height_m, want.ride_height_m, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(whole.roll_rad, want.roll_rad, rtol=1e-9, atol=1e-12)
    chunked = CausalKinematicRideHeights(200.0, p, 0.5)
    cuts = [0, 1, 2, 50, 51, 300, 700]
    parts = [chunked.update(t[a:b], v[a:b], w[a:b], rot[a:b]) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    for name in ("ride_height_m", "heave_m", "rake_m", "roll_rad", "pitch_rad"):
        got = np.concatenate([getattr(q, name) for q in parts])
        np.testing.assert_allclose(got, getattr(whole, name), rtol=1e-9, atol=1e-12, err_msg=name)
    stepper = CausalKinematicRideHeights(200.0, p, 0.5)
    rows = [
        stepper.step(float(t[i]), float(v[i, 2]), np.cross(rot[i, 2], w[i]).tolist()) for i in range(t.size)
    ]
    np.testing.assert_allclose(np.array(rows), whole.ride_height_m, rtol=1e-9, atol=1e-12)
    stepper.reset()  # starts again: the integral and the filter at rest
    assert stepper.step(float(t[0]), 1.0, [0.0, 0.0, 0.0]) == [0.0] * 4


def test_road_attitude_takes_the_potentiometer_plane_where_known() -> None:
    roll, pitch = road_attitude(np.array([0.01, np.nan]), np.array([np.nan, 0.02]), np.array([1.0, 2.0]),
                                np.array([3.0, 4.0]))  # fmt: skip
    np.testing.assert_array_equal(roll, [0.01, 2.0])
    np.testing.assert_array_equal(pitch, [3.0, 0.02])
