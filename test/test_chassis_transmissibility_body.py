"""The corner transmissibility from logged signals and the vehicle file's expected curve.

- the sprung body is the simulator's (independent code: ``sim/ride.py``), its modes analytic on a symmetric car;
- the wheel acceleration formed in the frequency domain recovers a base-excited single-degree-of-freedom
  system sampled at 50 Hz (where differencing the travel twice in time lifts the fitted frequency);
- the angular-acceleration term formed from the gyro gives what the exact corner acceleration gives;
- on the bundled simulator session the pipeline's natural frequencies are those of the truth's own
  wheel and body motions, and the expected curve of the vehicle file follows the truth's.
"""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.transmissibility import (
    SprungBody,
    corner_transmissibilities,
    sprung_body,
    transmissibilities,
)
from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.report.analysis import analyse_bag
from suspension_analysis.sim.ride import build_ride_model
from test.helpers.paths import ROOT, missing_data

SAMPLE = ROOT / "bags" / "sample_lmp1"


def test_sprung_body_is_the_simulators() -> None:
    veh = load_vehicle()
    body = sprung_body(veh)
    sim = build_ride_model(veh)
    np.testing.assert_allclose(body.mass, sim.mass[:3, :3])
    np.testing.assert_allclose(body.j, -sim.d_matrix[:, :3])
    np.testing.assert_allclose(body.stiffness, sim.k_susp)
    np.testing.assert_allclose(body.damping, sim.c_susp)


def test_symmetric_body_modes_and_limits() -> None:
    """x = +-1.5 m, y = +-0.8 m, k = 1e5 N/m at each corner: heave sqrt(4k/m), roll sqrt(4k y^2/Ixx), pitch
    sqrt(4k x^2/Iyy); the body follows a slow planar wheel motion and is isolated from a fast one."""
    x, y, k = 1.5, 0.8, 1e5
    j = np.array([[1, y, -x], [1, -y, -x], [1, y, x], [1, -y, x]], float)
    m, ixx, iyy = 600.0, 150.0, 800.0
    body = SprungBody(np.diag([m, ixx, iyy]), j, np.eye(4) * k, np.eye(4) * 3000.0)
    want = np.sort(np.sqrt([4 * k / m, 4 * k * y * y / ixx, 4 * k * x * x / iyy])) / (2 * np.pi)
    np.testing.assert_allclose(body.mode_frequencies_hz(), want, rtol=1e-12)
    plane = j @ np.array([0.01, 0.02, -0.005])
    np.testing.assert_allclose(body.response(1e-4)[0] @ plane, plane, rtol=1e-6, atol=1e-9)
    assert np.abs(body.response(200.0)[0] @ plane).max() < 0.05 * np.abs(plane).max()


def _multisine(t: np.ndarray, f: np.ndarray, amp: np.ndarray, phase: np.ndarray, deriv: int = 0) -> np.ndarray:
    """sum_k amp_k sin(w_k t + phase_k) and its ``deriv``-th time derivative (exact)."""
    w = 2 * np.pi * f
    arg = np.outer(t, w) + phase
    rot = (np.sin, np.cos, lambda u: -np.sin(u), lambda u: -np.cos(u))[deriv]
    return np.asarray(rot(arg) @ (amp * w**deriv))


def test_frequency_domain_wheel_acceleration_recovers_a_sdof_at_50_hz() -> None:
    fs, fn, zeta = 50.0, 6.0, 0.3
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 240.0, 1.0 / fs)
    f = np.linspace(0.3, 22.0, 700)
    amp = 1e-3 / (1.0 + f)  # a road: falling with frequency
    phase = rng.uniform(0, 2 * np.pi, f.size)
    # body on a spring/damper over the wheel: Z_c / Z_w = (k + i c w) / (k - m w^2 + i c w), per harmonic
    wn, w = 2 * np.pi * fn, 2 * np.pi * f
    h = (wn**2 + 2j * zeta * wn * w) / (wn**2 - w**2 + 2j * zeta * wn * w)
    zw = _multisine(t, f, amp, phase)
    zc = _multisine(t, f, amp * np.abs(h), phase + np.angle(h))
    ac = _multisine(t, f, amp * np.abs(h), phase + np.angle(h), deriv=2)
    travel = zw - zc
    out = corner_transmissibilities(fs, np.tile(ac[:, None], 4), np.tile(travel[:, None], 4))
    for tr in out:
        assert tr.natural_frequency_hz == pytest.approx(fn, rel=0.03)
        assert tr.damping_ratio == pytest.approx(zeta, rel=0.1)
    # the time-domain second difference of the travel: the same fit lands well above the resonance
    acc_w = np.gradient(np.gradient(travel, t), t)
    (old,) = transmissibilities(fs, (ac + acc_w)[:, None], ac[:, None])
    assert old.natural_frequency_hz > 1.08 * fn


def test_angular_term_from_the_gyro_equals_the_exact_corner_acceleration() -> None:
    fs = 50.0
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 120.0, 1.0 / fs)
    f = np.linspace(0.3, 20.0, 400)
    heave = [rng.uniform(0, 2 * np.pi, f.size), 2e-3 / (1 + f)]
    roll = [rng.uniform(0, 2 * np.pi, f.size), 4e-3 / (1 + f)]
    pitch = [rng.uniform(0, 2 * np.pi, f.size), 2e-3 / (1 + f)]
    corners = load_vehicle().geometry.corners_m
    # corner accel = heave'' + (alpha x r)_z = heave'' + roll'' y - pitch'' x (small angles, body axes)
    h2 = _multisine(t, f, heave[1], heave[0], 2)
    r1, r2 = _multisine(t, f, roll[1], roll[0], 1), _multisine(t, f, roll[1], roll[0], 2)
    p1, p2 = _multisine(t, f, pitch[1], pitch[0], 1), _multisine(t, f, pitch[1], pitch[0], 2)
    exact = h2[:, None] + r2[:, None] * corners[None, :, 1] - p2[:, None] * corners[None, :, 0]
    omega = np.column_stack([r1, p1, np.zeros_like(t)])
    travel = 0.3 * np.column_stack([_multisine(t, f, heave[1], rng.uniform(0, 2 * np.pi, f.size)) for _ in range(4)])
    want = corner_transmissibilities(fs, exact, travel)
    got = corner_transmissibilities(fs, np.tile(h2[:, None], 4), travel, omega, corners)
    for w, g in zip(want, got, strict=True):
        band = (w.frequency_hz > 1.0) & (w.frequency_hz < 15.0)
        np.testing.assert_allclose(g.magnitude[band], w.magnitude[band], rtol=0.03)


@pytest.fixture(scope="module")
def truth() -> dict[str, np.ndarray]:
    path = SAMPLE / "truth.csv.gz"
    if not path.is_file():
        missing_data(f"sample truth not found at {path}")
    with gzip.open(path, "rt") as fh:
        head = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {h: data[:, i] for i, h in enumerate(head)}


def test_pipeline_natural_frequency_is_the_truths_and_the_expected_curve_follows(truth: dict[str, np.ndarray]) -> None:
    """The bundled simulator session (IMU and potentiometers at 50 Hz): the fitted natural frequency of
    each corner within 4 % of the same H1 fit on the simulator's own wheel and body-corner motions, and the
    vehicle file's expected curve for those wheel motions within 20 % of the truth's over 3-10 Hz (aero
    and the manoeuvre's load transfer are not in it) with its fitted frequency within 12 %."""
    veh = load_vehicle()
    t = truth["t_s"]
    fs = 1.0 / float(np.median(np.diff(t)))
    wheel = np.column_stack([truth[f"wheel_{c}_m"] for c in CORNER_SUFFIXES])
    corner = np.column_stack([truth[f"body_corner_{c}_m"] for c in CORNER_SUFFIXES])
    want = transmissibilities(fs, wheel, corner, body=sprung_body(veh))
    got = analyse_bag(SAMPLE / "bag").result.chassis.transmissibility
    assert got is not None
    for c, w, g in zip(CORNER_SUFFIXES, want, got, strict=True):
        assert g.natural_frequency_hz == pytest.approx(w.natural_frequency_hz, rel=0.04), c
        assert g.damping_ratio == pytest.approx(w.damping_ratio, rel=0.1), c
        band = (w.frequency_hz > 3.0) & (w.frequency_hz < 10.0)
        np.testing.assert_allclose(w.expected_magnitude[band], w.magnitude[band], rtol=0.2, err_msg=c)
        assert w.expected_natural_frequency_hz == pytest.approx(w.natural_frequency_hz, rel=0.12), c
        # and the tyre is not in this path: above the file's ride frequency (tyre in series)
        assert g.natural_frequency_hz > 1.15 * veh.ride_frequency_hz()[CORNER_SUFFIXES.index(c)], c
