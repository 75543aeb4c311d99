"""Corner loads against a truth this project did not write. Prints figures.

The car is TUMFTM laptime-simulation's F1 (``test/data/vehicle_tumftm_f1.yaml``, its
``F1_Shanghai.ini`` in this project's schema), driven around TUMFTM racetrack-database's Shanghai racing
line (``test/data/tumftm_shanghai_raceline.csv``) by the project's simulator (quasi-steady lap,
kinematics, IMU, GPS, road roughness, sensor noise). The load truth is TUMFTM's rigid-car wheel-load
formula (``suspension_analysis.sim.independent``, which states its simplifications), and the damper
potentiometers follow that formula's assumptions. The offline pipeline runs on the sensor arrays with
the car's vehicle file; the fused corner loads are compared with the formula on 0.25 s averages (moving,
speed > 5 m/s), RMSE in % of each corner's static load:

- calibration given (``sensors.potentiometer_static_m`` = the simulated offsets), target <= 3 %;
- no standstill and no calibration (offsets fitted jointly with the aero), target <= 5 %.

Usage: ``python bench/bench_independent_loads.py [--laps N] [--seed S]``
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from suspension_analysis import CORNER_SUFFIXES  # noqa: E402
from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle  # noqa: E402
from suspension_analysis.pipeline import PipelineResult, run_pipeline  # noqa: E402
from suspension_analysis.sim.independent import independent_session, raceline_path  # noqa: E402
from suspension_analysis.sim.session import SessionConfig  # noqa: E402
from suspension_analysis.tyre.model import load_tir  # noqa: E402

DATA = ROOT / "test" / "data"
VEHICLE_FILE = DATA / "vehicle_tumftm_f1.yaml"
RACELINE_FILE = DATA / "tumftm_shanghai_raceline.csv"
WINDOW_S = 0.25
TARGET_CALIBRATED_PCT = 3.0
TARGET_FITTED_PCT = 5.0


@dataclass
class CaseResult:
    """One pipeline run against the formula: RMSE per corner, % of static, on 0.25 s averages."""

    label: str
    offset_source: str
    fused_pct: list[float]
    model_pct: list[float]
    pot_pct: list[float]
    sim_truth_pct: list[float]
    result: PipelineResult


def window_means(t_s: np.ndarray, x: np.ndarray, window_s: float = WINDOW_S) -> np.ndarray:
    """Means of ``x`` (N, ...) over consecutive ``window_s`` blocks of ``t_s`` (complete blocks only)."""
    dt = float(np.median(np.diff(t_s)))
    k = max(int(round(window_s / dt)), 1)
    m = (len(x) // k) * k
    return np.asarray(x[:m].reshape(m // k, k, *x.shape[1:]).mean(axis=1))


def averaged_rmse_pct(t_s: np.ndarray, est: np.ndarray, truth: np.ndarray, moving: np.ndarray,
                      static_n: np.ndarray) -> list[float]:
    """RMSE (4,) of 0.25 s averages of ``est`` against ``truth`` (N, 4), % of ``static_n``, over the
    windows that are moving throughout."""
    e, tr = window_means(t_s, est), window_means(t_s, truth)
    keep = window_means(t_s, moving.astype(float)) == 1.0
    keep &= np.all(np.isfinite(e), axis=1) & np.all(np.isfinite(tr), axis=1)
    err = e[keep] - tr[keep]
    return [float(100 * np.sqrt(np.mean(err[:, i] ** 2)) / static_n[i]) for i in range(4)]


def run_case(label: str, vehicle: Vehicle, cfg: SessionConfig, calibrated: bool) -> CaseResult:
    """Simulate with the formula truth and run the pipeline; calibrated: give the true static readings."""
    line = raceline_path(RACELINE_FILE, smooth_m=10.0)
    ind = independent_session(vehicle, line, cfg)
    sim = ind.sim
    v = vehicle
    if calibrated:
        v = replace(vehicle, sensors=replace(vehicle.sensors, potentiometer_static_m=np.asarray(cfg.pot.offset_m)))
    tf, tr = (load_tir(p) for p in vehicle.tyres.tir_files)
    res = run_pipeline(sim.session, v, tf, tr, lap_times_s=[(lap["start_s"], lap["end_s"]) for lap in sim.laps])
    n = min(len(res.columns["t_s"]), len(sim.table["t_s"]))
    t = sim.table["t_s"][:n]
    moving = sim.table["speed_mps"][:n] > 5.0
    static = vehicle.static_corner_loads_n()
    truth = np.column_stack([sim.table[f"fz_{c}_n"][:n] for c in CORNER_SUFFIXES])

    def cols(prefix: str) -> np.ndarray:
        return np.column_stack([res.columns[f"{prefix}_{c}_n"][:n] for c in CORNER_SUFFIXES])

    sim_truth = np.column_stack([sim.table[f"fz_sim_{c}_n"][:n] for c in CORNER_SUFFIXES])
    return CaseResult(
        label, str(res.summary["potentiometer_offset_source"]),
        averaged_rmse_pct(t, cols("fz"), truth, moving, static),
        averaged_rmse_pct(t, cols("fz_model"), truth, moving, static),
        averaged_rmse_pct(t, cols("fz_pot"), truth, moving, static),
        averaged_rmse_pct(t, sim_truth, truth, moving, static),
        res,
    )


def cases(laps: int = 2, seed: int = 0) -> list[CaseResult]:
    """The two offset paths on the independent car: calibration given; no standstill, no calibration."""
    veh = load_vehicle(VEHICLE_FILE)
    return [
        run_case("calibration given", veh, SessionConfig(laps=laps, seed=seed), calibrated=True),
        run_case("no standstill, no calibration", veh, SessionConfig(laps=laps, seed=seed, pre_roll_s=0.0),
                 calibrated=False),
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laps", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    veh = load_vehicle(VEHICLE_FILE)
    t0 = time.perf_counter()
    out = cases(args.laps, args.seed)
    t1 = time.perf_counter()
    fmt = "  ".join
    print(f"{veh.name} on Shanghai (TUMFTM racetrack-database racing line), {args.laps} laps, seed {args.seed}; "
          f"{t1 - t0:.1f} s")
    print(f"static corner loads N: {fmt(f'{x:7.1f}' for x in veh.static_corner_loads_n())}")
    print("corner RMSE, % of static, 0.25 s averages      " + fmt(f"{s:>7}" for s in CORNER_SUFFIXES) + "      max")
    for c, target in zip(out, (TARGET_CALIBRATED_PCT, TARGET_FITTED_PCT), strict=True):
        print(f"{c.label} (offsets from {c.offset_source}):")
        for name, vals in (("fused", c.fused_pct), ("model only", c.model_pct), ("potentiometers", c.pot_pct),
                           ("simulator's own loads", c.sim_truth_pct)):
            extra = f"   (target <= {target:.0f} %)" if name == "fused" else ""
            print(f"  {name:<44}" + fmt(f"{x:7.2f}" for x in vals) + f"  {max(vals):7.2f}" + extra)
        fit = c.result.chassis.potentiometer.aero_fit if c.result.chassis.potentiometer is not None else None
        if fit is not None:
            cz, bal = float(veh.aero.cza_m2.sum()), float(veh.aero.balance_front)
            print(f"  fitted CzA {fit.cza_m2:.3f} +- {fit.cza_std_m2:.3f} m^2 (truth {cz:.3f}: "
                  f"{100 * (fit.cza_m2 / cz - 1):+.2f} %); balance {100 * fit.balance_front:.2f} +- "
                  f"{100 * fit.balance_front_std:.2f} % front (truth {100 * bal:.2f}); drag height "
                  f"{fit.drag_height_m:.3f} +- {fit.drag_height_std_m:.3f} m (truth 0)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
