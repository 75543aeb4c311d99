"""Rigid-body chain against analytic cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.rigid_body import (
    CausalDifferentiator,
    angular_acceleration,
    newton_euler,
    parallel_axis,
    point_acceleration,
    point_velocity,
    rotate_inertia,
)

I_LMP1 = np.diag([168.0, 990.0, 1140.0])


def test_rotate_inertia_matches_loop_and_invariants() -> None:
    rot = Rotation.random(50, random_state=1).as_matrix()
    out = rotate_inertia(rot, I_LMP1)
    assert out.shape == (50, 3, 3)
    np.testing.assert_allclose(out[7], rot[7] @ I_LMP1 @ rot[7].T, atol=1e-10)
    # Trace and eigenvalues are invariant under rotation.
    np.testing.assert_allclose(np.trace(out, axis1=1, axis2=2), I_LMP1.trace(), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.eigvalsh(out), np.tile([168.0, 990.0, 1140.0], (50, 1)), rtol=1e-10)
    # A 90 deg yaw swaps the roll and pitch inertias.
    yaw90 = Rotation.from_euler("z", 90, degrees=True).as_matrix()[None]
    np.testing.assert_allclose(np.diag(rotate_inertia(yaw90, I_LMP1)[0]), [990.0, 168.0, 1140.0], atol=1e-9)


@pytest.mark.parametrize("method", ["savgol", "butter"])
def test_angular_acceleration_of_a_sine(method: str) -> None:
    fs, f = 200.0, 1.5
    t = np.arange(0, 4, 1 / fs)
    w = np.stack([np.sin(2 * np.pi * f * t), 0.3 * np.cos(2 * np.pi * f * t), 0.5 * t], axis=1)
    want = np.stack(
        [
            2 * np.pi * f * np.cos(2 * np.pi * f * t),
            -0.3 * 2 * np.pi * f * np.sin(2 * np.pi * f * t),
            np.full_like(t, 0.5),
        ],
        axis=1,
    )
    got = angular_acceleration(t, w, method=method)
    inner = slice(40, -40)
    np.testing.assert_allclose(got[inner], want[inner], atol=0.02 * 2 * np.pi * f)


def test_angular_acceleration_rejects_bad_input() -> None:
    t = np.arange(10) * 0.01
    with pytest.raises(ChassisModelError):
        angular_acceleration(t, np.zeros((9, 3)))
    with pytest.raises(ChassisModelError):
        angular_acceleration(t[::-1], np.zeros((10, 3)))
    with pytest.raises(ChassisModelError):
        angular_acceleration(t, np.zeros((10, 3)), method="magic")


def test_causal_differentiator_chunked_equals_whole_and_tracks_ramp() -> None:
    fs = 200.0
    t = np.arange(0, 2, 1 / fs)
    x = np.stack([2.0 * t, -t, 3 * np.ones_like(t)], axis=1)
    whole = CausalDifferentiator(fs, 10.0).update(t, x)
    d = CausalDifferentiator(fs, 10.0)
    parts = np.concatenate([d.update(t[i : i + 7], x[i : i + 7]) for i in range(0, t.size, 7)])
    np.testing.assert_allclose(parts, whole, atol=1e-12)
    np.testing.assert_allclose(whole[-50:], np.tile([2.0, -1.0, 0.0], (50, 1)), atol=1e-6)


def test_newton_euler_torque_free_and_gyroscopic() -> None:
    rng = np.random.default_rng(3)
    w = rng.normal(size=(20, 3))
    al = rng.normal(size=(20, 3))
    a = rng.normal(size=(20, 3))
    f, m = newton_euler(955.5, a, I_LMP1, w, al)
    np.testing.assert_allclose(f, 955.5 * a)
    i = I_LMP1
    want = np.array([i @ al[k] + np.cross(w[k], i @ w[k]) for k in range(20)])
    np.testing.assert_allclose(m, want, rtol=1e-12)
    # Spin about a principal axis needs no moment.
    _, m0 = newton_euler(1.0, np.zeros((1, 3)), I_LMP1, [[0.0, 0.0, 2.0]], np.zeros((1, 3)))
    np.testing.assert_allclose(m0, 0.0, atol=1e-12)
    # World axes with the rotated tensor give the rotated body moment.
    rot = Rotation.random(20, random_state=4).as_matrix()
    _, m_w = newton_euler(
        1.0, a, rotate_inertia(rot, i), np.einsum("nij,nj->ni", rot, w), np.einsum("nij,nj->ni", rot, al)
    )
    np.testing.assert_allclose(m_w, np.einsum("nij,nj->ni", rot, m), rtol=1e-9, atol=1e-9)


def test_parallel_axis_point_mass_and_symmetry() -> None:
    r = np.array([[1.411, 0.5172, -0.3249], [0.0, 0.0, 0.0]])
    out = parallel_axis(np.zeros((3, 3)), 2.0, r)
    x, y, z = r[0]
    np.testing.assert_allclose(
        out[0],
        2.0
        * np.array(
            [
                [y * y + z * z, -x * y, -x * z],
                [-x * y, x * x + z * z, -y * z],
                [-x * z, -y * z, x * x + y * y],
            ]
        ),
    )
    np.testing.assert_allclose(out[1], 0.0)
    full = parallel_axis(I_LMP1, 955.5, r)
    np.testing.assert_allclose(full, np.transpose(full, (0, 2, 1)))


def test_point_kinematics_rotation_about_z() -> None:
    w = np.array([[0.0, 0.0, 2.0]])
    r = np.array([[1.0, 0.0, 0.0]])
    acc = point_acceleration(np.zeros((1, 3)), w, np.array([[0.0, 0.0, 3.0]]), r)
    np.testing.assert_allclose(acc[0, 0], [-4.0, 3.0, 0.0])  # centripetal -w^2 r, tangential alpha r
    vel = point_velocity(np.array([[10.0, 0.0, 0.0]]), w, r)
    np.testing.assert_allclose(vel[0, 0], [10.0, 2.0, 0.0])


def test_point_acceleration_component_is_that_component_of_the_full_result() -> None:
    """component=c runs the same operations on one axis: bit-equal to the full result's column, and that
    against the explicit cross products a + alpha x r + w x (w x r)."""
    rng = np.random.default_rng(21)
    a, w, al = (rng.normal(0.0, s, (500, 3)) for s in (9.0, 0.8, 6.0))
    r = rng.normal(0.0, 1.5, (4, 3))
    full = point_acceleration(a, w, al, r)
    wb = w[:, None, :]
    want = a[:, None, :] + np.cross(al[:, None, :], r[None]) + np.cross(wb, np.cross(wb, r[None]))
    np.testing.assert_allclose(full, want, rtol=1e-12, atol=1e-12)
    for c in range(3):
        one = point_acceleration(a, w, al, r, component=c)
        assert one.shape == (500, 4)
        assert np.array_equal(one, full[:, :, c])
