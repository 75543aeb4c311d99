"""``estimators``: the three analysis nodes in one process (``trackside --single-process``).

``imu_gps_fusion``, ``load_estimator`` and ``slip_inversion``, each the same class as when it runs alone
(``ros2 run suspension_analysis <node>``), built in that order in one rclpy context and spun by one
executor (:func:`suspension_analysis.nodes.common.run_nodes`: rclpy's form of composition). They keep
their names, topics, parameters and diagnostics; parameters come per node from parameter files keyed by
node name (``--ros-args --params-file config/<node>.yaml ...``: a ``-p`` would reach all three). The
nodes share one DDS participant, so the 1 kHz links between them (odometry, corner loads, chassis
state) are delivered inside the process instead of over loopback UDP, and one interpreter, its imports
and its heap serve the three: for a small machine. The callbacks then share one thread: the graph's
CPU per sample is the three nodes' sum on one core.
"""

from __future__ import annotations

if __name__ == "__main__":  # run as a process: DDS discovery starts while the modules below import
    from suspension_analysis.nodes.common import early_init

    early_init("estimators")

from collections.abc import Sequence

from suspension_analysis.nodes.common import run_nodes
from suspension_analysis.nodes.imu_gps_fusion import PREFETCH, ImuGpsFusion
from suspension_analysis.nodes.load_estimator import LoadEstimator
from suspension_analysis.nodes.slip_inversion import SlipInversion

NODES = ("imu_gps_fusion", "load_estimator", "slip_inversion")
"""The nodes of this process, in build order (trackside's ``GRAPH_NODES``)."""


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of the ``estimators`` executable (``ros2 run suspension_analysis estimators``;
    ``trackside --single-process`` starts it)."""
    return run_nodes([ImuGpsFusion, LoadEstimator, SlipInversion], args, prefetch=PREFETCH)


if __name__ == "__main__":
    raise SystemExit(main())
