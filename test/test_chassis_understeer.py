"""The understeer angle (front minus rear axle slip, signed by the turn) against the steady-state
bicycle model, a pure transient, and the live per-sample form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from suspension_analysis.chassis.balance import (
    PHASE_APEX,
    PHASE_ENTRY,
    PHASE_EXIT,
    PHASE_NONE,
    balance_flag,
    phase_understeer,
    understeer_angle,
    understeer_state,
)

# A car with more rear than front cornering stiffness per axle load: understeer gradient K > 0.
MASS_KG, A_M, B_M = 900.0, 1.5, 1.5  # CoG to front axle, to rear axle
WHEELBASE_M = A_M + B_M
CF_N_PER_RAD, CR_N_PER_RAD = 2.0 * 80e3, 2.0 * 120e3  # axle cornering stiffness
K_RAD_PER_MPS2 = MASS_KG / WHEELBASE_M * (B_M / CF_N_PER_RAD - A_M / CR_N_PER_RAD)


def steady_corner(radius_m: float, speed_mps: float, left: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """(N, 4) slip angles and (N,) yaw rate of the linear bicycle model on a circle of ``radius_m``."""
    sign = 1.0 if left else -1.0
    ay = sign * speed_mps**2 / radius_m
    # steady state: axle forces balance m * ay about the CoG (Fy_f * a = Fy_r * b)
    alpha_f = MASS_KG * ay * B_M / WHEELBASE_M / CF_N_PER_RAD
    alpha_r = MASS_KG * ay * A_M / WHEELBASE_M / CR_N_PER_RAD
    n = 50
    slip = np.tile([alpha_f, alpha_f, alpha_r, alpha_r], (n, 1))
    return slip, np.full(n, sign * speed_mps / radius_m), abs(ay)


@pytest.mark.parametrize("left", [True, False])
@pytest.mark.parametrize(("radius_m", "speed_mps"), [(50.0, 20.0), (120.0, 45.0)])
def test_a_constant_radius_understeering_car_is_positive_in_both_directions(
    left: bool, radius_m: float, speed_mps: float
) -> None:
    slip, r, ay = steady_corner(radius_m, speed_mps, left)
    assert K_RAD_PER_MPS2 > 0
    u = understeer_angle(slip, r)
    # delta - L/R = K * a_y: the understeer angle of the bicycle model
    np.testing.assert_allclose(u, K_RAD_PER_MPS2 * ay, rtol=1e-12)
    assert np.all(u > 0)


def test_an_oversteering_car_is_negative_in_both_directions() -> None:
    for left in (True, False):
        slip, r, _ = steady_corner(60.0, 25.0, left)
        swapped = slip[:, [2, 3, 0, 1]]  # rear needs more slip than the front
        assert np.all(understeer_angle(swapped, r) < 0)


def test_a_pure_transient_gives_zero_understeer_while_the_yaw_moment_flags_it() -> None:
    t = np.linspace(0.0, 1.0, 201)
    r = 0.5 * np.sin(np.pi * t) + 0.06  # turn-in and unwind
    r_dot = np.gradient(r, t)
    izz = 1200.0
    slip = np.tile(0.03 * np.sin(np.pi * t)[:, None], (1, 4))  # zero front-minus-rear difference
    np.testing.assert_array_equal(understeer_angle(slip, r), np.zeros(t.size))
    flag = balance_flag(izz * r_dot, r, threshold_nm=250.0)
    assert (flag == 2).any() and (flag == 1).any()  # the transient yaw moment marks turn-in and unwind


def test_straight_is_zero_and_missing_slip_is_nan() -> None:
    slip = np.array([[0.02, 0.02, 0.01, 0.01], [np.nan, 0.02, 0.01, 0.01]])
    u = understeer_angle(slip, np.array([0.01, 0.3]), yaw_rate_min_rps=0.05)
    assert u[0] == 0.0 and math.isnan(u[1])


def test_live_per_sample_equals_the_vectorised_form() -> None:
    rng = np.random.default_rng(7)
    slip = rng.normal(0.0, 0.05, (300, 4))
    r = rng.normal(0.0, 0.3, 300)
    vec = understeer_angle(slip, r, 0.05)
    one = [understeer_state(*map(float, slip[i]), float(r[i]), 0.05) for i in range(300)]
    assert all(isinstance(x, float) for x in one)
    np.testing.assert_array_equal(vec, np.array(one))


def test_phase_means_are_time_weighted_and_skip_nan() -> None:
    t = np.arange(10) * 0.1
    phase = np.array([PHASE_NONE, PHASE_ENTRY, PHASE_ENTRY, PHASE_APEX, PHASE_APEX, PHASE_APEX, PHASE_EXIT,
                      PHASE_EXIT, PHASE_NONE, PHASE_NONE])
    u = np.array([9.0, 0.01, 0.03, 0.02, 0.02, np.nan, -0.01, -0.03, 9.0, 9.0])
    np.testing.assert_allclose(phase_understeer(t, phase, u), [0.02, 0.02, -0.02])
    assert np.isnan(phase_understeer(t, np.full(10, PHASE_NONE), u)).all()
