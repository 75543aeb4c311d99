"""Accuracy of the IMU/GPS fusion, printed as a table.

Cases:
* the vehicle simulator (``suspension_analysis.sim``), two laps with its default sensor noise, full
  IMU rate; the same with a 10 s GPS outage at racing speed (the fastest 10 s of the flying lap), and
  with one in the corner sequence with the highest mean yaw rate;
* the bundled sample bag ``bags/sample_lmp1`` (50 Hz IMU) against its truth.csv.gz;
* the real comma2k19 segment in ``../shared/data/comma2k19_seg40`` (60 s of highway), IMU converted
  from forward-right-down to forward-left-up, u-blox fixes; its own INS/GNSS/vision pose is the
  reference (not an independent truth).

For each: horizontal position RMSE, speed RMSE, heading RMSE of the smoothed (offline) and of the
live estimate (the causal path ``fuse_session(smooth=False)``: the node's FusionFilter, message by
message), each next to the raw GPS error on the same data (GPS fix vs truth
antenna position; GPS speed; GPS course vs truth heading above 5 m/s).
The position error is also split into its mean over the case and the rest: the mean-removed RMSE
next to the raw GPS's (their ratio), and the norm of the mean next to the raw GPS error's
(the floor: the receiver's session-mean error, which no IMU/GPS fusion can observe).

Run: ``python bench/bench_fusion_accuracy.py [--no-sim] [--no-bag] [--no-comma]``.
"""

from __future__ import annotations

import argparse
import gzip
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from suspension_analysis.fusion.attitude import wrap_angle  # noqa: E402
from suspension_analysis.fusion.geodesy import Datum, ecef_to_enu, ecef_to_enu_rotation, geodetic_to_enu  # noqa: E402
from suspension_analysis.fusion.online import replay_causal  # noqa: E402
from suspension_analysis.fusion.session import FusionConfig, fuse_session  # noqa: E402

F64 = NDArray[np.float64]


@dataclass
class Case:
    name: str
    t_ref: F64  # reference stamps (same clock as the fusion input), s
    p_ref: F64  # reference CoG position ENU (N, 3)
    speed_ref: F64
    yaw_ref: F64
    gps_t: F64
    gps_enu: F64  # raw fixes (antenna)
    gps_ref_enu: F64  # reference antenna position at the fixes
    gps_speed: F64 | None
    gps_course: F64 | None
    gps_ref_speed: F64
    gps_ref_yaw: F64
    inputs: dict[str, object]
    config: FusionConfig
    outage: tuple[float, float] | None = None


def _rms(x: F64) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def _evaluate(case: Case, res: Any) -> dict[str, float]:
    """Errors of an estimate with ``t_s``, ``position_enu_m``, ``speed_mps``, ``yaw_rad`` against the case."""
    k = np.clip(np.searchsorted(res.t_s, case.t_ref), 1, res.t_s.size - 1)
    k = np.where(np.abs(res.t_s[k - 1] - case.t_ref) < np.abs(res.t_s[k] - case.t_ref), k - 1, k)
    inside = (case.t_ref >= res.t_s[0]) & (case.t_ref <= res.t_s[-1])
    e = np.linalg.norm(res.position_enu_m[k, :2] - case.p_ref[:, :2], axis=1)
    es = res.speed_mps[k] - case.speed_ref
    moving = case.speed_ref > 5.0
    ey = np.degrees(wrap_angle(res.yaw_rad[k] - case.yaw_ref))
    ev = res.position_enu_m[k, :2] - case.p_ref[:, :2]
    ev_mean = ev[inside].mean(axis=0)
    ev = ev[inside] - ev_mean
    ey_m = ey[inside & moving]
    out = {
        "pos": _rms(e[inside]),
        "speed": _rms(es[inside]),
        "heading": _rms(ey_m),
        "pos_sd": _rms(np.linalg.norm(ev, axis=1)),
        "pos_mean": float(np.linalg.norm(ev_mean)),
        "heading_sd": float(np.std(ey_m)),
    }
    if case.outage is not None:
        a, b = case.outage
        w = inside & (case.t_ref >= a) & (case.t_ref < b)
        out["outage_end"] = float(e[np.flatnonzero(w)[-1]]) if np.any(w) else float("nan")
        out["outage_max"] = float(np.max(e[w])) if np.any(w) else float("nan")
    return out


def _raw(case: Case) -> dict[str, float]:
    d = case.gps_enu[:, :2] - case.gps_ref_enu[:, :2]
    e = np.linalg.norm(d, axis=1)
    out = {
        "pos": _rms(e),
        "speed": float("nan"),
        "heading": float("nan"),
        "pos_sd": _rms(np.linalg.norm(d - d.mean(axis=0), axis=1)),
        "pos_mean": float(np.linalg.norm(d.mean(axis=0))),
    }
    if case.gps_speed is not None:
        out["speed"] = _rms(case.gps_speed - case.gps_ref_speed)
    if case.gps_course is not None:
        moving = case.gps_ref_speed > 5.0
        out["heading"] = _rms(np.degrees(wrap_angle(case.gps_course - case.gps_ref_yaw))[moving])
    return out


def _antenna(p: F64, roll: F64, pitch: F64, yaw: F64, lever: F64) -> F64:
    return p + Rotation.from_euler("ZYX", np.stack([yaw, pitch, roll], axis=1)).apply(lever)


def _truth_case(
    name: str,
    session: object,
    table: dict[str, F64],
    datum: Datum,
    lever: F64,
    latency: float,
    outage: tuple[float, float] | None = None,
) -> Case:
    imu, fix, vel = session.imu, session.fix, session.vel  # type: ignore[attr-defined]
    t0 = int(imu.stamp_ns[0])

    def rel(ns: NDArray[np.int64]) -> F64:
        return (np.asarray(ns, np.int64) - t0).astype(np.float64) * 1e-9

    tt = table["t_s"]
    p = np.stack([table["x_m"], table["y_m"], table["z_m"]], axis=1)
    ok = fix.status >= 0
    tg = rel(fix.stamp_ns)[ok] - latency
    gps_enu = geodetic_to_enu(fix.latitude_deg[ok], fix.longitude_deg[ok], fix.altitude_m[ok], datum)
    ant = _antenna(p, table["roll_rad"], table["pitch_rad"], table["yaw_rad"], lever)
    gps_ref = np.stack([np.interp(tg, tt, ant[:, i]) for i in range(3)], axis=1)
    yaw_u = np.unwrap(table["yaw_rad"])
    gps_ref_yaw = np.interp(tg, tt, yaw_u)
    gps_ref_speed = np.interp(tg, tt, table["speed_mps"])
    gspeed = gcourse = None
    inputs: dict[str, object] = dict(
        imu_t_s=rel(imu.stamp_ns),
        gyro_radps=imu.angular_velocity,
        specific_force_mps2=imu.linear_acceleration,
        gps_t_s=rel(fix.stamp_ns),
        lat_deg=fix.latitude_deg,
        lon_deg=fix.longitude_deg,
        alt_m=fix.altitude_m,
        gps_cov_m2=np.asarray(fix.position_covariance).reshape(-1, 3, 3),
        gps_status=fix.status,
    )
    if vel is not None and len(vel.stamp_ns):
        tv = rel(vel.stamp_ns) - latency
        vv = np.asarray(vel.linear)
        inputs.update(
            gps_vel_t_s=rel(vel.stamp_ns),
            gps_vel_enu_mps=vv,
            gps_vel_cov_m2ps2=np.asarray(vel.covariance).reshape(-1, 6, 6)[:, :3, :3].copy(),
        )
        gspeed = np.interp(tg, tv, np.linalg.norm(vv, axis=1))
        gcourse = np.interp(tg, tv, np.unwrap(np.arctan2(vv[:, 1], vv[:, 0])))
    cfg = FusionConfig(datum=datum, gps_latency_s=latency, gps_lever_arm_m=tuple(float(v) for v in lever))  # type: ignore[arg-type]
    return Case(
        name,
        tt,
        p,
        table["speed_mps"],
        table["yaw_rad"],
        tg,
        gps_enu,
        gps_ref,
        gspeed,
        gcourse,
        gps_ref_speed,
        gps_ref_yaw,
        inputs,
        cfg,
        outage,
    )


def sim_cases() -> list[Case]:
    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.sim.sensors import GpsParams
    from suspension_analysis.sim.session import SessionConfig, simulate_session

    vehicle = load_vehicle()
    lever = np.asarray(vehicle.geometry.gps_lever_arm_m, dtype=np.float64)
    latency = float(vehicle.sensors.gps_latency_s)
    cases = []
    base = SessionConfig(laps=2, seed=3)
    res = simulate_session(vehicle, base)
    d = res.meta["datum"]
    datum = Datum(d["latitude_deg"], d["longitude_deg"], d["height_m"])
    cases.append(_truth_case("sim 2 laps 200 Hz", res.session, res.table, datum, lever, latency))
    # 10 s outage at racing speed: the fastest 10 s of the flying lap.
    tt, sp = res.table["t_s"], res.table["speed_mps"]
    dt = float(np.median(np.diff(tt)))
    w = int(round(10.0 / dt))
    mean = np.convolve(sp, np.ones(w) / w, "valid")
    half = len(mean) // 2
    k = half + int(np.argmax(mean[half:]))
    # The same in a corner sequence: the 10 s of the flying lap with the highest mean |yaw rate| (the
    # attitude is hardest there: sideslip biases the gravity reference, tilt and heading errors rotate
    # the large horizontal acceleration).
    yr = np.convolve(np.abs(res.table["wz_rps"]), np.ones(w) / w, "valid")
    kc = half + int(np.argmax(yr[half:]))
    for k0, name in (
        (k, f"sim outage 10 s @ {mean[k]:.0f} m/s"),
        (kc, f"sim outage 10 s corners @ {np.mean(sp[kc:kc + w]):.0f} m/s"),
    ):
        start = float(tt[k0])
        cfg = replace(base, gps=GpsParams(outages=((start, 10.0),)))
        res_o = simulate_session(vehicle, cfg)
        cases.append(
            _truth_case(name, res_o.session, res_o.table, datum, lever, latency, outage=(start, start + 10.0))
        )
    return cases


def bag_case() -> Case | None:
    folder = ROOT / "bags" / "sample_lmp1"
    if not (folder / "bag").exists():
        return None
    import json

    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.io.contract import read_session

    session = read_session(folder / "bag")
    meta = json.loads((folder / "truth_meta.json").read_text())
    with gzip.open(folder / "truth.csv.gz", "rt") as fh:
        header = fh.readline().strip().split(",")
        data = np.loadtxt(fh, delimiter=",")
    table = {h: data[:, i] for i, h in enumerate(header)}
    d = meta["datum"]
    vehicle = load_vehicle()
    return _truth_case(
        "sample bag (50 Hz IMU)",
        session,
        table,
        Datum(d["latitude_deg"], d["longitude_deg"], d["height_m"]),
        np.asarray(vehicle.geometry.gps_lever_arm_m, dtype=np.float64),
        float(meta.get("gps_latency_s", 0.0)),
    )


def comma_case() -> Case | None:
    base = (
        Path(os.environ.get("SUSPENSION_SHARED_DATA", ROOT.parents[0] / "shared" / "data"))
        / "comma2k19_seg40"
    )
    if not base.exists():
        return None

    def load(rel: str) -> F64:
        return np.asarray(np.load(base / rel, allow_pickle=False), dtype=np.float64)

    ti = load("processed_log/IMU/gyro/t")
    gyro_frd = load("processed_log/IMU/gyro/value")
    acc_frd = load("processed_log/IMU/accelerometer/value")
    ta = load("processed_log/IMU/accelerometer/t")
    # forward-right-down -> forward-left-up: (x, -y, -z) for vectors.
    frd_to_flu = np.array([1.0, -1.0, -1.0])
    gyro = gyro_frd * frd_to_flu
    acc = np.stack([np.interp(ti, ta, acc_frd[:, i]) for i in range(3)], axis=1) * frd_to_flu
    tg = load("processed_log/GNSS/live_gnss_ublox/t")
    g = load("processed_log/GNSS/live_gnss_ublox/value")
    lat, lon, speed, _, alt, bearing = (g[:, i] for i in range(6))
    datum = Datum(float(lat[0]), float(lon[0]), float(alt[0]))
    # Bearing: degrees clockwise from north -> ENU velocity.
    b = np.radians(bearing)
    v_enu = np.stack([speed * np.sin(b), speed * np.cos(b), np.zeros_like(speed)], axis=1)
    # Reference: the dataset's fused pose (ECEF) of the camera, 20 Hz.
    tf = load("global_pose/frame_times")
    p_ref = ecef_to_enu(load("global_pose/frame_positions"), datum)
    m = ecef_to_enu_rotation(datum)
    v_ref = load("global_pose/frame_velocities") @ m.T
    speed_ref = np.linalg.norm(v_ref, axis=1)
    # Orientation: Hamilton quaternion (w, x, y, z) rotating ECEF into the camera frame (FRD);
    # camera forward axis in ECEF = first row of that rotation matrix.
    qw = load("global_pose/frame_orientations")
    r_ecef_to_cam = Rotation.from_quat(qw[:, [1, 2, 3, 0]]).as_matrix()
    fwd_enu = np.einsum("ij,nj->ni", m, r_ecef_to_cam[:, :, 0])
    yaw_q = np.arctan2(fwd_enu[:, 1], fwd_enu[:, 0])
    course_ref = np.arctan2(v_ref[:, 1], v_ref[:, 0])
    # Pick the interpretation of the quaternion that agrees with the driving direction.
    fwd_alt = np.einsum("ij,nj->ni", m, r_ecef_to_cam[:, 0, :])
    yaw_alt = np.arctan2(fwd_alt[:, 1], fwd_alt[:, 0])
    if _rms(wrap_angle(yaw_alt - course_ref)) < _rms(wrap_angle(yaw_q - course_ref)):
        yaw_q = yaw_alt
    gps_enu = geodetic_to_enu(lat, lon, alt, datum)
    gps_ref = np.stack([np.interp(tg, tf, p_ref[:, i]) for i in range(3)], axis=1)
    inputs: dict[str, object] = dict(
        imu_t_s=ti,
        gyro_radps=gyro,
        specific_force_mps2=acc,
        gps_t_s=tg,
        lat_deg=lat,
        lon_deg=lon,
        alt_m=alt,
        gps_vel_t_s=tg,
        gps_vel_enu_mps=v_enu,
        gps_vel_cov_m2ps2=np.broadcast_to(np.diag([0.3**2, 0.3**2, 1.0]), (tg.size, 3, 3)).copy(),
    )
    # The u-blox (single frequency) fixes come out of the receiver's own filter: a white part of
    # about 1.5 m, and an atmospheric/orbit error that changes over tens of minutes (correlation time
    # 600 s; the minute of highway holds about one value of it).
    cfg = FusionConfig(
        datum=datum,
        filter=replace(
            FusionConfig().filter,
            gps_sigma_h_m=1.5,
            gps_sigma_v_m=3.0,
            gps_slow_error_tau_s=600.0,
            accel_noise_mps2_rthz=0.2,
        ),
    )
    return Case(
        "comma2k19 seg 40 (ref: dataset pose)",
        tf,
        p_ref,
        speed_ref,
        yaw_q,
        tg,
        gps_enu,
        gps_ref,
        speed,
        np.unwrap(np.arctan2(v_enu[:, 1], v_enu[:, 0])),
        np.interp(tg, tf, speed_ref),
        np.interp(tg, tf, np.unwrap(yaw_q)),
        inputs,
        cfg,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-sim", action="store_true")
    ap.add_argument("--no-bag", action="store_true")
    ap.add_argument("--no-comma", action="store_true")
    args = ap.parse_args()
    cases: list[Case] = []
    if not args.no_sim:
        cases += sim_cases()
    if not args.no_bag:
        c = bag_case()
        if c is not None:
            cases.append(c)
    if not args.no_comma:
        c = comma_case()
        if c is not None:
            cases.append(c)
    head = (
        f"{'case':38s} {'estimate':9s} {'pos RMSE m':>10s} {'GPS m':>7s} {'speed m/s':>10s} {'GPS':>7s} "
        f"{'head deg':>9s} {'GPS':>7s} | {'pos sd':>6s} {'GPS sd':>6s} {'sd/GPS':>6s} {'mean m':>6s} "
        f"{'floor m':>7s} {'mean/floor':>10s} {'head sd':>7s} {'run s':>6s}  outage end/max m"
    )
    print(head)
    print("-" * len(head))
    for case in cases:
        raw = _raw(case)
        for kind in ("smoothed", "live"):
            t0 = time.perf_counter()
            # live: the causal path, fuse_session(smooth=False), which is the node's FusionFilter fed the
            # messages one at a time (GPS arriving at its stamp; test_fusion_online pins it equal).
            res: Any = fuse_session(**case.inputs, config=case.config, smooth=kind == "smoothed")  # type: ignore[arg-type]
            run = time.perf_counter() - t0
            ev = _evaluate(case, res)
            extra = ""
            if "outage_end" in ev:
                extra = f"{ev['outage_end']:.2f} / {ev['outage_max']:.2f}"
            print(
                f"{case.name:38s} {kind:9s} "
                f"{ev['pos']:10.3f} {raw['pos']:7.3f} "
                f"{ev['speed']:10.4f} {raw['speed']:7.4f} {ev['heading']:9.3f} {raw['heading']:7.3f} | "
                f"{ev['pos_sd']:6.3f} {raw['pos_sd']:6.3f} {ev['pos_sd'] / raw['pos_sd']:6.2f} "
                f"{ev['pos_mean']:6.3f} {raw['pos_mean']:7.3f} {ev['pos_mean'] / raw['pos_mean']:10.2f} "
                f"{ev['heading_sd']:7.3f} {run:6.1f}  {extra}"
            )
    if cases:
        # CPU per IMU sample of the live filter (process time, best of 2) on the first case: GPS arriving
        # at its stamp, and 0.1 s late (every GPS message then rewinds both filters by 0.1 s and re-runs
        # the IMU steps since).
        case = cases[0]
        n = len(case.inputs["imu_t_s"])  # type: ignore[arg-type]
        for delay in (0.0, 0.1):
            best = np.inf
            for _ in range(2):
                c0 = time.process_time()
                replay_causal(**case.inputs, config=case.config, arrival_delay_s=delay)  # type: ignore[arg-type]
                best = min(best, time.process_time() - c0)
            print(
                f"live filter, {case.name}, GPS arriving {delay:.1f} s after its stamp: "
                f"{best / n * 1e6:.1f} us per IMU sample"
            )
    print(
        "\nGPS columns: the raw receiver on the same data (fix vs reference antenna position, receiver speed,"
        " receiver course vs heading above 5 m/s).\n'sd' columns: the same errors with their mean over"
        " the case removed (a constant GPS or mounting offset that no IMU/GPS fusion can observe); sd/GPS their"
        " ratio.\n'mean m': the norm of the fused horizontal error's mean over the case; 'floor m': the same of the"
        " raw GPS error (the receiver's session-mean error, which the fusion cannot observe)."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
