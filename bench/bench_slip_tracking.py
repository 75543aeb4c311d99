"""Benchmark of the live slip_inversion node per sample, in-process (no DDS traffic): tracker vs batch path.

Run (ROS environment needed: ``source scripts/env.sh``)::

    PYTHONPATH=. python bench/bench_slip_tracking.py [--samples 2000] [--noise 30] [--repeats 3]

A simulated 1 kHz session (smooth slips per corner, loads, camber from the body roll, speed; forces from
the MF 6.1 model plus ``--noise`` N of white noise) is serialised into the node's input message (the
corner loads with the odometry's twist; no road roll: the static camber) and fed to a
:class:`~suspension_analysis.nodes.slip_inversion.SlipInversion` node built in this process
(callbacks called directly, nothing spun; publishing goes through rclpy/rmw without subscribers). CPU
time (``time.process_time``, best of ``--repeats``) per sample, split into

* loads decode + buffer, taking the buffered samples (``_take_ready``),
* math (``SlipTracker.step``, resp. ``invert_slip``), encode + input preparation, publish;

for "tracker" (the per-sample tracker, the node as shipped) and "batch" (every pair through the
vectorised ``invert_slip`` path). Then the vectorised batch cost against k tracked samples (the
``batch_min_samples`` break-even) and the numpy/float evaluation costs that make the tracker evaluate MF 6.1
on plain floats. The machine is shared: compare figures within one run.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

TARGET_US = 150.0  # math budget per sample (30 % of a core at 1 kHz for the whole node)


def _session(n: int, noise_n: float, seed: int = 0) -> tuple[list[bytes], list[bytes], dict[str, np.ndarray]]:
    """Serialised (odometry, corner loads) of a simulated 1 kHz session, and its truth."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from scipy.spatial.transform import Rotation
    from suspension_analysis_msgs.msg import CornerLoads

    from suspension_analysis.chassis.model import ISO_CAMBER_SIGN
    from suspension_analysis.chassis.vehicle import load_vehicle
    from suspension_analysis.tyre.model import load_tir

    veh = load_vehicle(None)
    files = veh.tyres.tir_files
    front, rear = load_tir(files[0]), load_tir(files[1])
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    ph = rng.uniform(0, 2 * np.pi, (1, 4))
    kappa = 0.03 * np.sin(2 * np.pi * 0.7 * t[:, None] + ph) + 0.01
    alpha = 0.05 * np.sin(2 * np.pi * 0.5 * t[:, None] + 2 * ph)
    fz = 5000 + 2000 * np.sin(2 * np.pi * 1.3 * t[:, None] + ph)
    roll = 0.01 * np.sin(2 * np.pi * 0.5 * t)
    v = 40 + 5 * np.sin(0.3 * t)
    wz = 0.3 * np.sin(2 * np.pi * 0.2 * t)
    vx = v[:, None] - wz[:, None] * veh.geometry.corners_m[None, :, 1]
    gamma = (ISO_CAMBER_SIGN * veh.suspension.static_camber_rad)[None, :] + roll[:, None]
    fx, fy = np.empty((n, 4)), np.empty((n, 4))
    p = veh.tyres.pressure_pa
    for sl, m in ((slice(0, 2), front), (slice(2, 4), rear)):
        fx[:, sl], fy[:, sl] = m.fx_fy(fz[:, sl], kappa[:, sl], -alpha[:, sl], gamma[:, sl], vx=vx[:, sl], p=p[sl])
    fx += rng.normal(0, noise_n, fx.shape)
    fy += rng.normal(0, noise_n, fy.shape)
    quat = Rotation.from_euler("ZYX", np.stack([np.zeros(n), np.zeros(n), roll], 1)).as_quat()
    odom, loads = [], []
    for i in range(n):
        ns = 1_000_000_000 + i * 1_000_000
        od = Odometry()
        od.header.stamp.sec, od.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        od.header.frame_id, od.child_frame_id = "map", "base_link"
        o = od.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in quat[i])
        od.twist.twist.linear.x = float(v[i])
        od.twist.twist.angular.z = float(wz[i])
        cl = CornerLoads()
        cl.header.stamp, cl.header.frame_id = od.header.stamp, "base_link"
        cl.fz_n, cl.fx_n, cl.fy_n = fz[i].tolist(), fx[i].tolist(), fy[i].tolist()
        cl.fz_std_n, cl.fx_std_n, cl.fy_std_n = [300.0] * 4, [50.0] * 4, [80.0] * 4
        cl.fz_model_n, cl.fz_potentiometer_n = fz[i].tolist(), fz[i].tolist()
        cl.velocity_mps = [float(v[i]), 0.0, 0.0]  # the odometry's twist, as the load estimator matches it
        cl.angular_velocity_radps = [0.0, 0.0, float(wz[i])]
        cl.roll_road_rad = float("nan")  # no road roll: the static camber
        odom.append(serialize_message(od))
        loads.append(serialize_message(cl))
    return odom, loads, {"alpha": alpha, "kappa": kappa}


class _Timer:
    """Accumulates the CPU time of the wrapped callables by name."""

    def __init__(self) -> None:
        self.total: dict[str, float] = {}

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total[name] = self.total.get(name, 0.0) + time.process_time() - t0

        return timed


def _run_node(odom: list[bytes], loads: list[bytes], batch_path: bool) -> tuple[dict[str, float], Any]:
    """Feed the session to a fresh node; CPU us per sample by phase, and the node."""
    from suspension_analysis.nodes import slip_inversion as mod

    node = mod.SlipInversion()
    node.batch_worker.stop_event.set()  # the worker thread would only poll; keep the process single-threaded
    node.batch_worker.join(timeout=2.0)
    tm = _Timer()
    if batch_path:
        node.batch_min = 1  # every pair through the vectorised path
    saved = mod.invert_slip
    mod.invert_slip = tm.wrap("math", saved)
    node.tracker.step = tm.wrap("math", node.tracker.step)  # type: ignore[method-assign]
    node._take_ready = tm.wrap("pairing", node._take_ready)  # type: ignore[method-assign]
    node._invert = tm.wrap("invert", node._invert)  # type: ignore[method-assign]
    node._inline = tm.wrap("inline", node._inline)  # type: ignore[method-assign]
    node.pub.publish = tm.wrap("publish", node.pub.publish)  # type: ignore[method-assign]
    on_loads = tm.wrap("loads", node.on_loads_raw)
    try:
        for c in loads:
            on_loads(c)
    finally:
        mod.invert_slip = saved
    n = len(loads)
    t = tm.total
    us = {
        "loads decode+buffer": t.get("loads", 0.0) - t.get("inline", 0.0),
        "pairing": t.get("pairing", 0.0),
        "math": t.get("math", 0.0),
        "encode+prep": t.get("invert", 0.0) - t.get("math", 0.0) - t.get("publish", 0.0),
        "publish": t.get("publish", 0.0),
    }
    us = {k: v / n * 1e6 for k, v in us.items()}
    us["total"] = sum(us.values())
    return us, node


def _best_of(repeats: int, fn: Callable[[], tuple[dict[str, float], Any]]) -> tuple[dict[str, float], Any]:
    best: dict[str, float] | None = None
    node = None
    for _ in range(repeats):
        us, nd = fn()
        if node is not None:
            node.destroy_node()
        node = nd
        best = us if best is None else {k: min(best[k], us[k]) for k in us}
    assert best is not None
    return best, node


def _cpu(fn: Callable[[], object], n: int, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(n):
            fn()
        best = min(best, (time.process_time() - t0) / n)
    return best * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=2000, help="samples of the session (1 kHz)")
    parser.add_argument("--before-samples", type=int, default=150, help="samples through the batch path")
    parser.add_argument("--noise", type=float, default=30.0, help="white noise on Fx, Fy, N")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    import rclpy

    from suspension_analysis.chassis.slip import invert_slip
    from suspension_analysis.tyre import mf61
    from suspension_analysis.tyre.inverse import inverse_combined
    from suspension_analysis.tyre.tracking import ScalarMF61

    rclpy.init()
    try:
        print(f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores); CPU time, best of {args.repeats}")
        odom, loads, _ = _session(args.samples, args.noise)
        after, node = _best_of(args.repeats, lambda: _run_node(odom, loads, batch_path=False))
        nb = min(args.before_samples, args.samples)
        before, node_b = _best_of(args.repeats, lambda: _run_node(odom[:nb], loads[:nb], batch_path=True))
        print(f"\nper sample, us (tracker: {args.samples} samples, noise {args.noise:g} N; batch: {nb} samples)")
        print(f"  {'phase':<22}{'batch':>10}{'tracker':>10}")
        for k in after:
            print(f"  {k:<22}{before[k]:>10.1f}{after[k]:>10.1f}")
        c = node.tracker.counts
        done = max(c["tracked"] + c["solved"] + c["full"], 1)
        print(
            f"  corners tracked {c['tracked']} ({100 * c['tracked'] / done:.1f} %), solved by the scalar offline "
            f"method {c['solved']}, vectorised {c['full']}, undefined {c['undefined']}"
        )
        print(
            f"  math target <= {TARGET_US:.0f} us/sample: "
            f"{'met' if after['math'] <= TARGET_US else 'MISSED'} ({after['math']:.0f} us)"
        )
        speedup = (before["math"] / after["math"], before["total"] / after["total"])
        print(f"  speed-up of the math {speedup[0]:.0f}x, of the node {speedup[1]:.0f}x")

        # the break-even of the vectorised batch path (batch_min_samples)
        tf, tr, p = node.tyre_front, node.tyre_rear, node.vehicle.tyres.pressure_pa
        rng = np.random.default_rng(1)
        per_track = after["math"]
        print("\nvectorised invert_slip on k samples vs k tracked samples (us):")
        for nk in (1, 8, 32, 64, 128):
            fz = rng.uniform(3000, 7000, (nk, 4))
            fx, fy = rng.uniform(-1500, 1500, (nk, 4)), rng.uniform(-3000, 3000, (nk, 4))
            g, vx = np.full((nk, 4), 0.01), np.full((nk, 4), 40.0)
            s = np.full((nk, 4), 50.0)
            t_b = _cpu(partial(invert_slip, tf, tr, fx, fy, fz, g, vx, p, s, s), 5, args.repeats)
            print(f"  k={nk:<4} batch {t_b:9.0f}   tracked {nk * per_track:9.0f}")

        # why a scalar copy of MF 6.1: numpy's per-call cost on 4 and 12 rows
        mode = mf61.Mode()
        coeffs = tf.coefficients(mode)
        r4, r12, k12 = np.full(4, 5000.0), np.full(12, 5000.0), np.full(12, 0.02)
        e4 = _cpu(
            lambda: mf61.evaluate(coeffs, r4, 0.02, 0.03, 0.01, 0.0, 40.0, 1.85e5, mode=mode, forces_only=True),
            200,
            args.repeats,
        )
        e12 = _cpu(
            lambda: mf61.evaluate(coeffs, r12, k12, 0.03, 0.01, 0.0, 40.0, 1.85e5, mode=mode, forces_only=True),
            200,
            args.repeats,
        )
        smf = ScalarMF61(tf)
        co = smf.coefficients(5000.0, 0.01, 40.0, 1.85e5)
        assert co is not None
        # one corner without a warm start: the offline method on floats vs the vectorised call
        print("\none corner without a warm start (us): scalar offline method vs vectorised inverse_combined")
        for label, tx, ty in (("inside the envelope", 1500.0, 4000.0), ("saturated", 6000.0, 9000.0)):
            pk = (*smf.pure_peak(co, "x", tx)[:2], *smf.pure_peak(co, "y", ty)[:2])
            e_solve = _cpu(partial(smf.inverse, co, tx, ty, pk), 50, args.repeats)
            sat = smf.inverse(co, tx, ty, pk)[2]
            one = partial(inverse_combined, tf, np.array([tx]), np.array([ty]), np.array([5000.0]), 0.01, 40.0, 1.85e5)
            e_full = _cpu(one, 10, args.repeats)
            print(f"  {label:<20} (saturated {sat}): {e_solve:7.0f} vs {e_full:7.0f}")
        e_s = _cpu(lambda: smf.forces_jac(co, 0.02, 0.03), 2000, args.repeats)
        e_c = _cpu(lambda: smf.coefficients(5000.0, 0.01, 40.0, 1.85e5), 2000, args.repeats)
        print("\nMF 6.1 evaluation cost (us):")
        print(f"  mf61.evaluate forces, 4 rows {e4:.0f}; 12 rows (4 corners x base + 2 perturbations) {e12:.0f}")
        print(f"  ScalarMF61 per corner: coefficients {e_c:.1f}, forces + analytic Jacobian {e_s:.1f}")
        node.destroy_node()
        node_b.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
