"""The simulator's tyre truth is the MF 6.1 model of the vehicle file: its slips reproduce its forces."""

from __future__ import annotations

import numpy as np
import pytest

from suspension_analysis import CORNER_SUFFIXES
from suspension_analysis.chassis.vehicle import load_vehicle
from suspension_analysis.sim.lapsim import tyre_grip_params
from suspension_analysis.sim.sensors import ImuParams
from suspension_analysis.sim.session import SessionConfig, SimResult, simulate_session
from suspension_analysis.sim.states import nan_mean
from suspension_analysis.tyre.model import load_tir


@pytest.fixture(scope="module")
def sim() -> SimResult:
    # 40 s: standstill, standing start and the first corners (traction, braking and both turn directions)
    return simulate_session(
        load_vehicle(), SessionConfig(duration_s=40.0, seed=2, imu=ImuParams(rate_hz=100.0))
    )


def test_truth_slips_through_the_forward_mf_give_the_truth_forces(sim: SimResult) -> None:
    """Wherever the tyre is loaded above the file's FZMIN (and inside its envelope) the slip truth, put
    through the forward MF 6.1, gives back the truth forces to 0.5 N."""
    veh = load_vehicle()
    tr = sim.truth
    ex = tr.extra
    drive = (tr.speed_mps > 5.0)[:, None] & (ex["saturated"] == 0)
    assert drive.mean() > 0.5
    for j, path in enumerate(veh.tyres.tir_files):
        sl = slice(2 * j, 2 * j + 2)
        fzmin = load_tir(path).fz_range_n[0]
        assert fzmin > 0
        # the contract's slip angle is -alpha_MF: negate once, as chassis.slip.invert_slip does
        fx, fy = load_tir(path).fx_fy(
            tr.fz_n[:, sl],
            tr.slip_ratio[:, sl],
            -tr.slip_angle_rad[:, sl],
            ex["camber_rad"][:, sl],
            vx=ex["vx_wheel_mps"][:, sl],
            p=veh.tyres.pressure_pa[sl],
        )
        m = drive[:, sl] & (tr.fz_n[:, sl] > fzmin)
        np.testing.assert_allclose(fx[m], ex["fx_wheel_n"][:, sl][m], atol=0.5)
        np.testing.assert_allclose(fy[m], ex["fy_wheel_n"][:, sl][m], atol=0.5)


def test_a_lifted_wheel_has_no_load_no_force_and_no_slip(sim: SimResult) -> None:
    """A tyre cannot pull on the road: where the inner front wheel lifts in this session's right-hander
    its load and forces are 0, its slips undefined (NaN, saturated set), and the axle's other wheel
    carries the axle's whole force (the axle totals are those of the rigid-body balance)."""
    tr = sim.truth
    ex = tr.extra
    lift = ex["wheel_lift"] == 1
    assert lift.any()  # this 40 s session lifts the inner front wheel (as the sample bag's does)
    assert np.all(tr.fz_n >= 0.0)
    for arr in (tr.fz_n, tr.fx_n, tr.fy_n, ex["fx_wheel_n"], ex["fy_wheel_n"]):
        assert np.all(arr[lift] == 0.0)
    assert np.all(np.isnan(tr.slip_angle_rad[lift])) and np.all(np.isnan(tr.slip_ratio[lift]))
    assert np.all(ex["saturated"][lift] == 1)
    assert np.all(np.isfinite(tr.slip_angle_rad[~lift])) and np.all(np.isfinite(tr.slip_ratio[~lift]))
    # the other wheel of the axle takes the axle's force: its share of the axle total is 1
    rows, cols = np.nonzero(lift)
    other = cols ^ 1  # fl <-> fr, rl <-> rr
    assert not np.any(lift[rows, other])
    axle = 2 * (cols // 2)
    for f in (tr.fx_n, tr.fy_n):
        total = f[rows, axle] + f[rows, axle + 1]
        np.testing.assert_array_equal(f[rows, other], total)
    # lateral balance of the whole car holds through the lift: sum of Fy = m f_y (body axes)
    veh = load_vehicle()
    m = veh.mass.total_kg
    np.testing.assert_allclose(tr.fy_n[rows].sum(axis=1), m * tr.specific_force_body_mps2[rows, 1], rtol=1e-9)


def test_slip_angle_sign_follows_the_contract(sim: SimResult) -> None:
    """Turning the wheel further left of its velocity (alpha up, contract sign) pushes further left
    (Fy up) at every unsaturated truth point: the truth sits on the contract's side of the curve. (The
    file's zero-slip force is large, about 0.7 Fz, so the sign of alpha alone is not that of Fy.)"""
    veh = load_vehicle()
    tr = sim.truth
    ok = (tr.speed_mps > 5.0)[:, None] & (tr.extra["saturated"] == 0)  # (lifted wheels are saturated)
    h = 1e-4
    for j, path in enumerate(veh.tyres.tir_files):
        sl = slice(2 * j, 2 * j + 2)
        cam, vx, p = tr.extra["camber_rad"][:, sl], tr.extra["vx_wheel_mps"][:, sl], veh.tyres.pressure_pa[sl]
        tyre = load_tir(path)
        _, up = tyre.fx_fy(tr.fz_n[:, sl], tr.slip_ratio[:, sl], -(tr.slip_angle_rad[:, sl] + h), cam, vx, p)
        _, dn = tyre.fx_fy(tr.fz_n[:, sl], tr.slip_ratio[:, sl], -(tr.slip_angle_rad[:, sl] - h), cam, vx, p)
        assert np.all((up - dn)[ok[:, sl]] > 0)


def test_axle_kinematic_slip_equals_the_mf_slip(sim: SimResult) -> None:
    """Sideslip and steer are iterated so each axle's mean kinematic slip is its mean MF slip."""
    tr = sim.truth
    mv = tr.speed_mps > 10.0

    def gap_deg(sl: slice) -> float:
        # a lifted wheel has no MF slip (NaN): the axle's mean is its other wheel's
        gap = nan_mean(tr.extra["slip_angle_kin_rad"][:, sl] - tr.slip_angle_rad[:, sl])[mv]
        return float(np.degrees(np.sqrt(np.mean(gap**2))))

    assert gap_deg(slice(0, 2)) < 0.05  # front: the steer, sample by sample, from the previous pass
    # rear: through the sideslip, which is smoothed (BETA_SMOOTH_S = 0.1 s), so the MF slip's faster
    # content (loads over the road roughness) is not followed
    assert gap_deg(slice(2, 4)) < 0.3
    assert tr.extra["beta_last_change_rad"][0] < 0.01


def test_truth_table_has_the_tyre_columns(sim: SimResult) -> None:
    tab = sim.table
    for c in CORNER_SUFFIXES:
        for name in (
            f"slip_angle_{c}_rad",
            f"slip_ratio_{c}",
            f"saturated_{c}",
            f"wheel_lift_{c}",
            f"camber_{c}_rad",
            f"slip_angle_kin_{c}_rad",
        ):
            lifted_ok = name in (f"slip_angle_{c}_rad", f"slip_ratio_{c}")  # NaN (undefined) at lift
            on_ground = tab[f"wheel_lift_{c}"] == 0 if lifted_ok else slice(None)
            assert np.all(np.isfinite(tab[name][on_ground])), name
        assert set(np.unique(tab[f"saturated_{c}"])) <= {0.0, 1.0}
        assert set(np.unique(tab[f"wheel_lift_{c}"])) <= {0.0, 1.0}
    assert "MF 6.1" in sim.meta["slip_truth_tyre"]["model"]


def test_lapsim_grip_is_the_tyres_peak_grip() -> None:
    """mu0 at the static load from a plain forward scan of the tyre (independent of the inverse)."""
    veh = load_vehicle()
    tyre = load_tir(veh.tyres.tir_files[0])
    assert veh.tyres.tir_files[0] == veh.tyres.tir_files[1]
    p = tyre_grip_params(veh, tyre, tyre, grip_margin=1.0, load_factors=(0.99, 1.0, 1.01))
    fz0 = veh.static_corner_loads_n()
    gamma = np.array([1.0, -1.0, 1.0, -1.0]) * -veh.suspension.static_camber_rad
    alpha = np.linspace(-0.3, 0.3, 6001)
    peak_pos = peak_neg = peak_x = 0.0
    kappa = np.linspace(-0.4, 0.4, 8001)
    for i in range(4):
        _, fy = tyre.fx_fy(fz0[i], 0.0, alpha, gamma[i], vx=60.0, p=veh.tyres.pressure_pa[i])
        fx, _ = tyre.fx_fy(fz0[i], kappa, 0.0, gamma[i], vx=60.0, p=veh.tyres.pressure_pa[i])
        peak_pos, peak_neg = peak_pos + fy.max(), peak_neg - fy.min()
        peak_x += min(fx.max(), -fx.min())
    w = fz0.sum()
    assert p.mu_y == pytest.approx(peak_pos / w, rel=2e-3)
    assert p.mu_y_negative == pytest.approx(peak_neg / w, rel=2e-3)
    assert p.mu_x == pytest.approx(peak_x / w, rel=2e-3)
    assert 0.0 < p.load_sensitivity < 0.2  # the tyre loses grip per load as it is loaded
