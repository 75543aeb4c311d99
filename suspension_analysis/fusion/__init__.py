"""IMU/GPS fusion: attitude, drift-free ENU velocity and position, laps (pure numpy/scipy/pymap3d).

Offline door: :func:`~suspension_analysis.fusion.session.fuse_session` (whole arrays in,
:class:`~suspension_analysis.fusion.session.FusionResult` at the IMU rate out, RTS-smoothed; with
``smooth=False`` the live filter's causal estimate).
Live door: :class:`~suspension_analysis.fusion.online.FusionFilter` (one message at a time; what the
``imu_gps_fusion`` node calls) and :func:`~suspension_analysis.fusion.online.replay_causal`.
Laps and curve data: :mod:`~suspension_analysis.fusion.laps`. Building blocks: :mod:`.attitude`
(exact gyro integration, complementary filter), :mod:`.nav_model` (the navigation filter's model,
gate and update), :mod:`.live_nav` (its live ring-buffer filter), :mod:`.kalman` (its offline run at
the GPS rate, RTS smoother),
:mod:`.geodesy` (WGS84 <-> ENU), :mod:`.synthetic` (analytic test trajectories).
"""

from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.geodesy import Datum, enu_to_geodetic, geodetic_to_enu
from suspension_analysis.fusion.laps import (
    LapComparison,
    Laps,
    StartFinishLine,
    attitude_view,
    compare_laps,
    detect_laps,
    track_map,
)
from suspension_analysis.fusion.online import FusionFilter, FusionState, replay_causal
from suspension_analysis.fusion.session import FusionConfig, FusionResult, fuse_session

__all__ = [
    "Datum",
    "FusionConfig",
    "FusionError",
    "FusionFilter",
    "FusionResult",
    "FusionState",
    "LapComparison",
    "Laps",
    "StartFinishLine",
    "attitude_view",
    "compare_laps",
    "detect_laps",
    "enu_to_geodetic",
    "fuse_session",
    "geodetic_to_enu",
    "replay_causal",
    "track_map",
]
