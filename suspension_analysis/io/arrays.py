"""Per-topic numpy containers: the offline path's view of a bag.

Every container holds ``N`` messages of one topic as columns. Stamps are ``int64`` nanoseconds
(``header.stamp``, or the bag's log time where the stamp is zero, as the contract says);
``log_time_ns`` is when the bag recorded the message. Units and frames follow
``../shared/docs/interfaces.md``: SI, body frame ``base_link`` (x forward, y left, z up), ENU.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from suspension_analysis import CORNERS

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


def _check_rows(obj: object, n: int) -> None:
    """Raise ValueError unless every array field of ``obj`` has ``n`` rows."""
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray) and value.shape[:1] != (n,):
            raise ValueError(f"{type(obj).__name__}.{f.name} has shape {value.shape}, expected {n} rows")


def nan_rows(n: int, width: int) -> F64:
    """An ``(n, width)`` float array of NaN (unknown values)."""
    return np.full((n, width), np.nan)


def _no_orientation(n: int) -> F64:
    """Orientation covariances saying "no orientation given" (``[0] == -1``, REP-145)."""
    cov = np.zeros((n, 9))
    cov[:, 0] = -1.0
    return cov


class _TopicArrays:
    """Shared behaviour of the per-topic containers.

    Optional fields left empty are filled for the ``N`` messages by ``_FILL`` (field -> maker of
    ``n`` rows); an empty ``log_time_ns`` becomes a copy of ``stamp_ns``; then every array field
    must have ``N`` rows.
    """

    _FILL: ClassVar[dict[str, Callable[[int], npt.NDArray[Any]]]] = {}
    stamp_ns: I64
    log_time_ns: I64

    def __post_init__(self) -> None:
        n = len(self.stamp_ns)
        if n:
            for name, make in self._FILL.items():
                if len(getattr(self, name)) == 0:
                    setattr(self, name, make(n))
            if len(self.log_time_ns) == 0:
                self.log_time_ns = np.asarray(self.stamp_ns, np.int64).copy()
        _check_rows(self, n)

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class ImuArrays(_TopicArrays):
    """``sensor_msgs/msg/Imu`` messages.

    Attributes:
        stamp_ns: (N,) measurement time, ns.
        angular_velocity: (N, 3) body rates about x, y, z, rad/s, body frame.
        linear_acceleration: (N, 3) specific force, m/s^2, body frame (about +9.81 on z when level).
        orientation: (N, 4) quaternion x, y, z, w (meaningless where ``orientation_covariance[:, 0] == -1``).
        *_covariance: (N, 9) row-major 3x3 covariances as in the message.
        log_time_ns: (N,) time the bag recorded each message, ns.
        frame_id: frame of the first message.
    """

    stamp_ns: I64
    angular_velocity: F64
    linear_acceleration: F64
    orientation: F64 = field(default_factory=lambda: np.zeros((0, 4)))
    orientation_covariance: F64 = field(default_factory=lambda: np.zeros((0, 9)))
    angular_velocity_covariance: F64 = field(default_factory=lambda: np.zeros((0, 9)))
    linear_acceleration_covariance: F64 = field(default_factory=lambda: np.zeros((0, 9)))
    log_time_ns: I64 = field(default_factory=lambda: np.zeros(0, np.int64))
    frame_id: str = "base_link"

    _FILL: ClassVar[dict[str, Callable[[int], npt.NDArray[Any]]]] = {
        "orientation": lambda n: np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
        "orientation_covariance": _no_orientation,
        "angular_velocity_covariance": lambda n: np.zeros((n, 9)),
        "linear_acceleration_covariance": lambda n: np.zeros((n, 9)),
    }


# sensor_msgs/NavSatStatus and NavSatFix constants, copied from the message definitions.
NAVSAT_STATUS_NO_FIX = -1
NAVSAT_STATUS_FIX = 0
NAVSAT_SERVICE_GPS = 1
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_DIAGONAL_KNOWN = 2
COVARIANCE_TYPE_KNOWN = 3


@dataclass
class NavSatFixArrays(_TopicArrays):
    """``sensor_msgs/msg/NavSatFix`` messages.

    Attributes:
        stamp_ns: (N,) measurement time, ns.
        latitude_deg, longitude_deg: (N,) WGS84, degrees.
        altitude_m: (N,) height above the WGS84 ellipsoid, m.
        status: (N,) ``status.status`` (< 0 means no fix).
        service: (N,) ``status.service`` bit mask.
        position_covariance: (N, 9) ENU position covariance, m^2, row-major.
        position_covariance_type: (N,) one of the ``COVARIANCE_TYPE_*`` constants.
    """

    stamp_ns: I64
    latitude_deg: F64
    longitude_deg: F64
    altitude_m: F64
    status: npt.NDArray[np.int8] = field(default_factory=lambda: np.zeros(0, np.int8))
    service: npt.NDArray[np.uint16] = field(default_factory=lambda: np.zeros(0, np.uint16))
    position_covariance: F64 = field(default_factory=lambda: np.zeros((0, 9)))
    position_covariance_type: npt.NDArray[np.uint8] = field(default_factory=lambda: np.zeros(0, np.uint8))
    log_time_ns: I64 = field(default_factory=lambda: np.zeros(0, np.int64))
    frame_id: str = "gps"

    _FILL: ClassVar[dict[str, Callable[[int], npt.NDArray[Any]]]] = {
        "status": lambda n: np.full(n, NAVSAT_STATUS_FIX, np.int8),
        "service": lambda n: np.full(n, NAVSAT_SERVICE_GPS, np.uint16),
        "position_covariance": lambda n: np.zeros((n, 9)),
        "position_covariance_type": lambda n: np.full(n, COVARIANCE_TYPE_UNKNOWN, np.uint8),
    }


@dataclass
class TwistArrays(_TopicArrays):
    """``geometry_msgs/msg/TwistWithCovarianceStamped`` messages (GPS velocity).

    Attributes:
        stamp_ns: (N,) measurement time, ns.
        linear: (N, 3) velocity, m/s, ENU for ``/gps/vel``.
        angular: (N, 3) rad/s.
        covariance: (N, 36) row-major 6x6 covariance of (linear, angular).
    """

    stamp_ns: I64
    linear: F64
    angular: F64 = field(default_factory=lambda: np.zeros((0, 3)))
    covariance: F64 = field(default_factory=lambda: np.zeros((0, 36)))
    log_time_ns: I64 = field(default_factory=lambda: np.zeros(0, np.int64))
    frame_id: str = "map"

    _FILL: ClassVar[dict[str, Callable[[int], npt.NDArray[Any]]]] = {
        "angular": lambda n: np.zeros((n, 3)),
        "covariance": lambda n: np.zeros((n, 36)),
    }


@dataclass
class TravelArrays(_TopicArrays):
    """``sensor_msgs/msg/JointState`` messages of ``/suspension/travel``, reordered by name.

    Attributes:
        stamp_ns: (N,) measurement time, ns.
        position_m: (N, 4) damper (potentiometer) displacement, m, positive in bump, columns in the
            fixed corner order front_left, front_right, rear_left, rear_right (NaN where a message
            lacked that corner).
        velocity_mps: (N, 4) damper velocity, m/s, NaN where the message carried none.
    """

    stamp_ns: I64
    position_m: F64
    velocity_mps: F64 = field(default_factory=lambda: np.zeros((0, 4)))
    log_time_ns: I64 = field(default_factory=lambda: np.zeros(0, np.int64))
    frame_id: str = "base_link"
    names: tuple[str, ...] = CORNERS

    _FILL: ClassVar[dict[str, Callable[[int], npt.NDArray[Any]]]] = {"velocity_mps": lambda n: nan_rows(n, 4)}


@dataclass
class SteerArrays(_TopicArrays):
    """Steering-angle messages (``std_msgs/msg/Float64`` or one joint of ``sensor_msgs/msg/JointState``).

    Attributes:
        stamp_ns: (N,) measurement time, ns (the bag's log time for Float64, which has no header).
        angle_rad: (N,) the logged angle, rad, positive steering left: the road-wheel or the
            steering-wheel angle as the vehicle file's ``steering.signal`` says (not yet divided by
            ``steering.ratio``).
    """

    stamp_ns: I64
    angle_rad: F64
    log_time_ns: I64 = field(default_factory=lambda: np.zeros(0, np.int64))
    frame_id: str = ""


@dataclass
class SessionArrays:
    """Every contract input topic of one bag (``None`` where the topic is absent)."""

    imu: ImuArrays
    fix: NavSatFixArrays
    vel: TwistArrays | None = None
    travel: TravelArrays | None = None
    warnings: list[str] = field(default_factory=list)
    """Problems met while reading (for example a truncated file), for the report."""
    topics: dict[str, str] = field(default_factory=dict)
    """The bag topic each input role (``imu``, ``fix``, ``vel``, ``travel``, ``steer``) was read from."""
    repairs: dict[str, dict[str, Any]] = field(default_factory=dict)
    """What the intake stage (``io.intake``) repaired: topic -> counts per kind (``summary.json``'s
    ``input_repairs``); empty for arrays that did not come through it."""
    steer: SteerArrays | None = None
    """The optional steering angle (role ``steer``)."""
