#!/usr/bin/env python3
"""CPU of the live chassis model per sample: ``LiveChassisEstimator.step``, the load_estimator node's model.

A session is simulated at the live bench's rates (IMU and potentiometers 1 kHz, 5 s standstill then
driving; ``--duration`` s) and fed sample by sample to :meth:`LiveChassisEstimator.step` as the node
feeds it: body rates and specific force from the simulated IMU, the world up axis and the body velocity
from the simulator's attitude and velocity (the node takes them from the fusion's odometry), the four
damper readings of the same stamp. The figure is the CPU time of this thread (``time.thread_time``) over
the samples after the first ``--warmup`` (the calibration at the standstill and the first filter samples
are then behind), divided by their number, in us; best and median of ``--repeats`` runs, each on a fresh
estimator. Cases:

* ``static``: the standstill calibrates the potentiometer offsets (the node's normal path);
* ``aero_fit``: the session from its first moving sample, no standstill: the offsets come from the
  running joint fit with the aero coefficients (its recursive least squares runs on every sample);
* ``no_travel``: without potentiometers (model loads, kinematic ride heights).

Target: <= 25 us a sample (static). The machine and its load average (``uptime``) are printed with the
figures: on a shared machine compare CPU per sample, not wall time.

Usage: ``python bench/bench_chassis_step.py [--duration 30] [--repeats 3] [--warmup 2000]``
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_offline import machine  # noqa: E402

from suspension_analysis.chassis.live import LiveChassisEstimator  # noqa: E402
from suspension_analysis.chassis.model import ChassisOptions  # noqa: E402
from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle  # noqa: E402

TARGET_US = 25.0


@dataclass
class Inputs:
    """Per-sample inputs of :meth:`LiveChassisEstimator.step`, as the node passes them (plain lists)."""

    t: list[float]
    omega: list[list[float]]
    force: list[list[float]]
    up: list[list[float]]
    velocity: list[list[float]]
    travel: list[list[float]]
    moving_from: int  # first sample after the standstill


def load() -> str:
    """The load averages (1, 5, 15 min) as ``uptime`` prints them."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}"


def simulate(vehicle: Vehicle, duration_s: float, rate_hz: float) -> Inputs:
    """The simulator's session at ``rate_hz`` (IMU and potentiometers), as the node's per-sample inputs."""
    from scipy.spatial.transform import Rotation

    from suspension_analysis.sim.sensors import GpsParams, ImuParams, PotParams
    from suspension_analysis.sim.session import SessionConfig, simulate_session

    cfg = SessionConfig(laps=1, duration_s=duration_s, seed=0)
    cfg = replace(cfg, imu=ImuParams(rate_hz=rate_hz), pot=PotParams(rate_hz=rate_hz), gps=GpsParams(rate_hz=20.0))
    result = simulate_session(vehicle, cfg)
    imu, travel, table = result.session.imu, result.session.travel, result.table
    if travel is None or len(travel) != len(imu) or not np.array_equal(travel.stamp_ns, imu.stamp_ns):
        raise SystemExit("bench_chassis_step: the simulated potentiometers are not on the IMU stamps")
    n = len(imu)
    t = (imu.stamp_ns - imu.stamp_ns[0]).astype(np.float64) * 1e-9
    rot = Rotation.from_euler("ZYX", np.column_stack([table["yaw_rad"], table["pitch_rad"], table["roll_rad"]]))
    mat = rot.as_matrix()[:n]
    v_enu = np.column_stack([table["vx_mps"], table["vy_mps"], table["vz_mps"]])[:n]
    v_body = np.einsum("nji,nj->ni", mat, v_enu)  # R^T v, as the fusion's odometry twist
    moving = int(np.argmax(np.asarray(table["speed_mps"])[:n] > 1.0))
    return Inputs(
        t.tolist(),
        np.asarray(imu.angular_velocity).tolist(),
        np.asarray(imu.linear_acceleration).tolist(),
        mat[:, 2, :].tolist(),
        v_body.tolist(),
        np.asarray(travel.position_m).tolist(),
        moving,
    )


def run(vehicle: Vehicle, inputs: Inputs, case: str, warmup: int, fs_hz: float) -> tuple[float, int]:
    """CPU us per sample of one pass over the inputs (after ``warmup`` samples) and the samples timed."""
    est = LiveChassisEstimator(vehicle, ChassisOptions(model_mean_after_s=2.0), fs_hz)
    start = inputs.moving_from if case == "aero_fit" else 0
    with_travel = case != "no_travel"
    t, w, f, up, v, x = inputs.t, inputs.omega, inputs.force, inputs.up, inputs.velocity, inputs.travel
    step = est.step
    n = len(t)
    cpu0 = 0.0
    for i in range(start, n):
        if i == start + warmup:
            cpu0 = time.thread_time()
        step(t[i], w[i], f[i], up[i], v[i], x[i] if with_travel else None)
    timed = n - start - warmup
    want = {"static": "static", "aero_fit": "aero_fit", "no_travel": "none"}[case]
    if est.calibration_source != want:
        raise SystemExit(f"bench_chassis_step: case {case} ended on offsets {est.calibration_source!r}")
    return 1e6 * (time.thread_time() - cpu0) / timed, timed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated session, s (5 s standstill)")
    ap.add_argument("--rate", type=float, default=1000.0, help="IMU and potentiometer rate, Hz")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=2000, help="samples before the timing starts")
    ap.add_argument("--cases", default="static,aero_fit,no_travel")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    vehicle = load_vehicle()
    tick = time.perf_counter()
    inputs = simulate(vehicle, args.duration, args.rate)
    print(f"simulated {args.duration:.0f} s at {args.rate:.0f} Hz ({len(inputs.t)} samples) in "
          f"{time.perf_counter() - tick:.1f} s; {load()}")
    worst = 0.0
    for case in args.cases.split(","):
        figures = []
        timed = 0
        for _ in range(args.repeats):
            us, timed = run(vehicle, inputs, case, args.warmup, args.rate)
            figures.append(us)
        best, med = min(figures), statistics.median(figures)
        worst = max(worst, med) if case == "static" else worst
        print(f"step CPU {case:9s}: best {best:6.1f} us, median {med:6.1f} us a sample over {timed} samples "
              f"x {args.repeats} ({', '.join(f'{u:.1f}' for u in figures)}); {load()}", flush=True)
    if "static" in args.cases.split(","):
        verdict = "meets" if worst <= TARGET_US else "misses"
        print(f"target <= {TARGET_US:g} us a sample (static, median): {verdict}")
    return 0 if math.isfinite(worst) else 1


if __name__ == "__main__":
    raise SystemExit(main())
