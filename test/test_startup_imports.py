"""A restarted node must publish within 1 s, so importing a live node module must not
import the heavy offline-only libraries (scipy.stats/signal/optimize/interpolate/integrate/sparse/spatial,
filterpy, numba: together ~3.5 s of CPU on the 2-core target). Checked in a fresh interpreter through
``sys.modules`` (what was imported, not how long it took)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

HEAVY = (
    "filterpy",
    "scipy.stats",
    "scipy.signal",
    "scipy.optimize",
    "scipy.interpolate",
    "scipy.integrate",
    "scipy.sparse",
    "scipy.spatial",
    "scipy.linalg",
    "matplotlib",
    "numba",
)

NODES = (
    "suspension_analysis.nodes.imu_gps_fusion",
    "suspension_analysis.nodes.load_estimator",
    "suspension_analysis.nodes.slip_inversion",
)


def imported_after(code: str) -> list[str]:
    """Names of the heavy modules in ``sys.modules`` after running ``code`` in a fresh interpreter."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(m for m in sys.modules if m.startswith({HEAVY!r}))))"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    out = subprocess.run([sys.executable, "-c", probe], env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=120, check=False)
    if out.returncode != 0:
        pytest.fail(f"probe failed: {out.stderr[-2000:]}")
    return list(json.loads(out.stdout.strip().splitlines()[-1]))


def _ros_available() -> bool:
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.skipif(not _ros_available(), reason="rclpy is not importable (ROS environment not sourced)")
def test_node_modules_import_no_offline_library() -> None:
    """The three live node modules, imported one after the other in one interpreter (each import could only
    add heavy modules, so an empty set at the end holds for each)."""
    assert imported_after("\n".join(f"import {m}" for m in NODES)) == []


def test_live_construction_needs_no_offline_library() -> None:
    """What the nodes build before their first output stays free of the offline libraries: the public names
    of the subpackages (lazy or not), the live chassis estimator from the vehicle YAML (its causal
    differentiators) stepped a few times, and the fusion's offline module imported but not run."""
    code = (
        "from suspension_analysis.fusion import FusionConfig, FusionFilter, fuse_session, Datum\n"
        "from suspension_analysis.fusion.live_nav import LiveNavigationFilter\n"
        "from suspension_analysis.fusion.attitude import integrate_gyro, segment_sums\n"
        "from suspension_analysis.chassis.rigid_body import CausalDifferentiator, angular_acceleration\n"
        "from suspension_analysis.tyre import load_tir, mfeval\n"
        "from suspension_analysis.tyre.tracking import SlipTracker\n"
        "from suspension_analysis.chassis.live import LiveChassisEstimator\n"
        "from suspension_analysis.chassis.vehicle import load_vehicle\n"
        "est = LiveChassisEstimator(load_vehicle(None), fs_hz=200.0)\n"
        "for k in range(5):\n"
        "    est.step(0.005 * k, [0.0, 0.0, 0.1], [0.0, 0.0, 9.81], [0.0, 0.0, 1.0], [20.0, 0.0, 0.0],"
        " [0.0, 0.0, 0.0, 0.0])\n"
    )
    assert imported_after(code) == []


def test_offline_paths_still_import_their_libraries() -> None:
    """The function-level imports run: the offline helpers that need scipy get it when called."""
    code = (
        "import numpy as np\n"
        "from suspension_analysis.fusion.attitude import segment_sums, integrate_gyro\n"
        "segment_sums(np.ones((4, 2)), np.array([0, 2]))\n"
        "integrate_gyro(np.arange(4) * 0.01, np.zeros((4, 3)))\n"
    )
    mods = imported_after(code)
    assert "scipy.sparse" in mods
    assert "scipy.spatial" in mods


@pytest.mark.skipif(not _ros_available(), reason="rclpy is not importable (ROS environment not sourced)")
def test_prefetch_imports_on_a_thread() -> None:
    """run_node's prefetch: the named module is imported by the thread (and only then); a name already
    imported starts no thread; a missing module does not raise on the thread."""
    code = (
        "import sys\n"
        "from suspension_analysis.nodes.common import prefetch_modules\n"
        "assert 'scipy.spatial.transform' not in sys.modules\n"
        "th = prefetch_modules(['scipy.spatial.transform', 'suspension_analysis_no_such_module'])\n"
        "assert th is not None\n"
        "th.join(60.0)\n"
        "assert 'scipy.spatial.transform' in sys.modules\n"
        "assert prefetch_modules(['scipy.spatial.transform']) is None\n"
    )
    assert "scipy.spatial" in imported_after(code)
