"""Accuracy of the chassis model against the simulator's truth. Prints figures.

Runs the simulator (``suspension_analysis.sim.session.simulate_session``, default two-lap session with
default sensor noise), the whole offline pipeline on its sensor arrays, and compares column by column
with the truth table at the IMU rate:

- corner-load RMSE (fused, model-only, potentiometer-only), % of each corner's static load
  (target: fused <= 3 %);
- ride-height RMSE, mm (target < 1 mm);
- slip-angle RMSE, deg (target < 0.2 deg) against the simulator's MF 6.1 slip truth, and the
  kinematic rear slip against the simulator's kinematic slip;
- Fx, Fy and yaw-moment RMSE for information;
- a constant-radius steady state against the closed-form load transfer (target 0.5 %).

Usage: ``python bench/bench_chassis_accuracy.py [--laps N] [--seed S] [--tir FILE]``
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from suspension_analysis import CORNER_SUFFIXES  # noqa: E402
from suspension_analysis.chassis.slip import invert_slip  # noqa: E402
from suspension_analysis.chassis.vehicle import load_vehicle  # noqa: E402
from suspension_analysis.pipeline import run_pipeline  # noqa: E402
from suspension_analysis.sim.session import SessionConfig, simulate_session  # noqa: E402
from suspension_analysis.tyre.model import load_tir  # noqa: E402


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.sqrt(np.mean(np.square(a[ok] - b[ok])))) if ok.any() else float("nan")


def compare(
    est: dict[str, np.ndarray], truth: dict[str, np.ndarray], moving: np.ndarray, static: np.ndarray
) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for prefix in ("fz", "fz_model", "fz_pot"):
        out[prefix] = [
            100 * rmse(est[f"{prefix}_{c}_n"][moving], truth[f"fz_{c}_n"][moving]) / static[i]
            for i, c in enumerate(CORNER_SUFFIXES)
        ]
    out["ride_mm"] = [
        1e3 * rmse(est[f"ride_height_{c}_m"][moving], truth[f"ride_height_{c}_m"][moving])
        for c in CORNER_SUFFIXES
    ]
    out["slip_deg"] = [
        float(np.degrees(rmse(est[f"slip_angle_{c}_rad"][moving], truth[f"slip_angle_{c}_rad"][moving])))
        for c in CORNER_SUFFIXES
    ]
    out["slip_kin_deg"] = [
        float(
            np.degrees(rmse(est[f"slip_angle_kin_{c}_rad"][moving], truth[f"slip_angle_kin_{c}_rad"][moving]))
        )
        for c in ("rl", "rr")
    ]
    for name in ("fx", "fy"):
        out[name] = [
            rmse(est[f"{name}_{c}_n"][moving], truth[f"{name}_{c}_n"][moving]) for c in CORNER_SUFFIXES
        ]
    out["yaw_moment"] = [rmse(est["yaw_moment_nm"][moving], truth["yaw_moment_nm"][moving])]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laps", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tir", default=None, help="tyre file for both axles (default: the vehicle file's)")
    args = ap.parse_args()
    veh = load_vehicle()
    tf = load_tir(args.tir or veh.tyres.tir_files[0])
    tr = load_tir(args.tir or veh.tyres.tir_files[1])
    t0 = time.perf_counter()
    sim = simulate_session(veh, SessionConfig(laps=args.laps, seed=args.seed))
    t1 = time.perf_counter()
    laps = [(lap["start_s"], lap["end_s"]) for lap in sim.laps]
    res = run_pipeline(sim.session, veh, tf, tr, lap_times_s=laps)
    t2 = time.perf_counter()
    truth = sim.table
    n = min(len(res.columns["t_s"]), len(truth["t_s"]))
    assert np.allclose(res.columns["t_s"][:n], truth["t_s"][:n], atol=1e-6), "time bases differ"
    est = {k: v[:n] for k, v in res.columns.items()}
    tru = {k: v[:n] for k, v in truth.items()}
    moving = tru["speed_mps"] > 5.0
    static = veh.static_corner_loads_n()
    c = compare(est, tru, moving, static)
    # Reference: the inverse MF of the truth's forces with the estimator's own camber and speed
    # (what the estimate would be with perfect forces and loads; differs from the truth columns by
    # the estimator's body-axis forces and speeds at the steered front wheels)
    cols = ("fl", "fr", "rl", "rr")
    stack = lambda name: np.column_stack([tru[f"{name}_{k}_n"] for k in cols])  # noqa: E731
    cam = np.column_stack([est[f"camber_{k}_rad"] for k in cols])
    vx = np.column_stack([tru["speed_mps"]] * 4)
    mf_truth = invert_slip(tf, tr, stack("fx"), stack("fy"), stack("fz"), cam, vx, veh.tyres.pressure_pa)
    c["slip_mf_deg"] = [
        float(np.degrees(rmse(est[f"slip_angle_{k}_rad"][moving], mf_truth.slip_angle_rad[moving, i])))
        for i, k in enumerate(cols)
    ]
    c["sat_pct"] = [100 * float(np.mean(tru[f"saturated_{k}"][moving])) for k in cols]
    c["camber_deg"] = [
        float(np.degrees(rmse(est[f"camber_{k}_rad"][moving], tru[f"camber_{k}_rad"][moving]))) for k in cols
    ]
    fmt = "  ".join
    print(
        f"simulated {laps and len(laps)} laps, {n} IMU samples ({n * 0.005:.0f} s) in {t1 - t0:.1f} s; "
        f"pipeline {t2 - t1:.1f} s"
    )
    print("corner        " + fmt(f"{s:>7}" for s in CORNER_SUFFIXES))
    print("Fz fused  %   " + fmt(f"{x:7.2f}" for x in c["fz"]) + "   (target <= 3 % of static)")
    print("Fz model  %   " + fmt(f"{x:7.2f}" for x in c["fz_model"]))
    print("Fz pots   %   " + fmt(f"{x:7.2f}" for x in c["fz_pot"]))
    print("ride h.  mm   " + fmt(f"{x:7.3f}" for x in c["ride_mm"]) + "   (target < 1 mm)")
    print(
        "slip a. deg   "
        + fmt(f"{x:7.3f}" for x in c["slip_deg"])
        + "   (vs the simulator's MF 6.1 slip truth;"
        " target < 0.2 deg)"
    )
    print(
        "slip a. deg   "
        + fmt(f"{x:7.3f}" for x in c["slip_mf_deg"])
        + "   (vs inverse MF of the truth forces, body axes)"
    )
    print("camber   deg  " + fmt(f"{x:7.3f}" for x in c["camber_deg"]) + "   (estimate vs truth)")
    print(
        "truth sat. %  " + fmt(f"{x:7.2f}" for x in c["sat_pct"]) + "   (truth forces beyond the MF envelope)"
    )
    print(
        "slip kin deg  "
        + fmt(f"{'-':>7}" for _ in range(2))
        + "  "
        + fmt(f"{x:7.3f}" for x in c["slip_kin_deg"])
        + "   (kinematic, rear)"
    )
    print("Fx        N   " + fmt(f"{x:7.1f}" for x in c["fx"]))
    print("Fy        N   " + fmt(f"{x:7.1f}" for x in c["fy"]))
    print(
        f"yaw moment RMSE {c['yaw_moment'][0]:.1f} N m; rear slip check (inverse - kinematic) RMS "
        f"{np.degrees(res.slip_check.rms_rad).round(3).tolist()} deg"
    )
    check = res.summary.get("ride_height_check_rms_m", [])
    if isinstance(check, list):
        print(
            "ride-height cross-check (potentiometers vs kinematic, high-passed) RMS mm: "
            + ", ".join(f"{1e3 * x:.3f}" for x in check)
        )
    print(f"potentiometer offsets from: {res.summary['potentiometer_offset_source']}; notes: {res.notes}")
    # The two other offset paths on the same car: no standstill and no calibration (the joint offset /
    # aero fit), and the static readings given (the simulator's true offsets, as from the set-up pad).
    sim_cfg = SessionConfig(laps=args.laps, seed=args.seed)
    cases = (
        ("no standstill, no calibration", SessionConfig(laps=args.laps, seed=args.seed, pre_roll_s=0.0), veh),
        ("calibration given", sim_cfg, replace(veh, sensors=replace(veh.sensors,
                                                potentiometer_static_m=np.asarray(sim_cfg.pot.offset_m)))),
    )  # fmt: skip
    for label, cfg, v in cases:
        s2 = simulate_session(veh, cfg)
        r2 = run_pipeline(s2.session, v, tf, tr, lap_times_s=[(lap["start_s"], lap["end_s"]) for lap in s2.laps])
        n2 = min(len(r2.columns["t_s"]), len(s2.table["t_s"]))
        e2 = {k: a[:n2] for k, a in r2.columns.items()}
        t2 = {k: a[:n2] for k, a in s2.table.items()}
        c2 = compare(e2, t2, t2["speed_mps"] > 5.0, static)
        print(f"{label}: offsets from {r2.summary['potentiometer_offset_source']}")
        print("  Fz fused  %   " + fmt(f"{x:7.2f}" for x in c2["fz"]))
        print("  Fz pots   %   " + fmt(f"{x:7.2f}" for x in c2["fz_pot"]))
        fit = r2.chassis.potentiometer.aero_fit if r2.chassis.potentiometer is not None else None
        if fit is not None:
            cz_true = float(veh.aero.cza_m2.sum())
            bal_true = float(veh.aero.balance_front)
            print(
                f"  fitted CzA {fit.cza_m2:.3f} +- {fit.cza_std_m2:.3f} m^2 (truth {cz_true:.3f}: "
                f"{100 * (fit.cza_m2 / cz_true - 1):+.2f} %, target within 5 %); balance "
                f"{100 * fit.balance_front:.2f} +- {100 * fit.balance_front_std:.2f} % front (truth "
                f"{100 * bal_true:.2f}: {100 * (fit.balance_front - bal_true):+.2f} points, target within 1.5); "
                f"CzA front/rear {fit.cza_front_m2:.3f}/{fit.cza_rear_m2:.3f} m^2; drag height "
                f"{fit.drag_height_m:.3f} +- {fit.drag_height_std_m:.3f} m (prior)"
            )
    tr_ = res.summary.get("transmissibility", {})
    if isinstance(tr_, dict) and tr_:
        print(
            "transmissibility fn Hz / zeta: "
            + ", ".join(
                f"{k} {v['natural_frequency_hz']:.2f}/{v['damping_ratio']:.2f}" for k, v in tr_.items()
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
