"""The contract topics (``../shared/docs/interfaces.md``) as typed arrays, in and out of bags."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from suspension_analysis import CORNERS
from suspension_analysis.chassis.vehicle import PotentiometerMap, Steering
from suspension_analysis.io.arrays import (
    ImuArrays,
    NavSatFixArrays,
    SessionArrays,
    SteerArrays,
    TravelArrays,
    TwistArrays,
)
from suspension_analysis.io.errors import EmptyBagError, MissingTopicError, TopicTypeError
from suspension_analysis.io.intake import clean_session
from suspension_analysis.io.reader import Bag, TopicData, read_bag
from suspension_analysis.io.writer import TopicStream, stamp_columns, write_bag
from suspension_analysis.topics import (  # noqa: F401  (re-exported: the contract's names)
    FIX_TOPIC,
    FIX_TYPE,
    IMU_TOPIC,
    IMU_TYPE,
    INPUT_TYPES,
    OUTPUT_TYPES,
    REQUIRED_ROLES,
    REQUIRED_TOPICS,
    ROLE_TOPICS,
    ROLE_TYPES,
    STEER_JOINT_TYPE,
    STEER_TOPIC,
    STEER_TYPE,
    TRAVEL_TOPIC,
    TRAVEL_TYPE,
    VEL_TOPIC,
    VEL_TWIST_TYPE,
    VEL_TYPE,
)


def _frame(data: TopicData) -> str:
    col = data.columns.get("header.frame_id")
    return str(col[0]) if col is not None and len(col) else ""


def _imu(data: TopicData) -> ImuArrays:
    c = data.columns
    return ImuArrays(
        stamp_ns=data.stamp_ns(),
        angular_velocity=data.vector("angular_velocity"),
        linear_acceleration=data.vector("linear_acceleration"),
        orientation=data.vector("orientation", "xyzw"),
        orientation_covariance=np.asarray(c["orientation_covariance"], float),
        angular_velocity_covariance=np.asarray(c["angular_velocity_covariance"], float),
        linear_acceleration_covariance=np.asarray(c["linear_acceleration_covariance"], float),
        log_time_ns=data.log_time_ns,
        frame_id=_frame(data),
    )


def _fix(data: TopicData) -> NavSatFixArrays:
    c = data.columns
    return NavSatFixArrays(
        stamp_ns=data.stamp_ns(),
        latitude_deg=np.asarray(c["latitude"], float),
        longitude_deg=np.asarray(c["longitude"], float),
        altitude_m=np.asarray(c["altitude"], float),
        status=np.asarray(c["status.status"], np.int8),
        service=np.asarray(c["status.service"], np.uint16),
        position_covariance=np.asarray(c["position_covariance"], float),
        position_covariance_type=np.asarray(c["position_covariance_type"], np.uint8),
        log_time_ns=data.log_time_ns,
        frame_id=_frame(data),
    )


def _vel(data: TopicData) -> TwistArrays:
    """GPS velocity from TwistWithCovarianceStamped, or TwistStamped (covariance all zero: unknown)."""
    if data.msgtype == VEL_TWIST_TYPE:
        return TwistArrays(stamp_ns=data.stamp_ns(), linear=data.vector("twist.linear"),
                           angular=data.vector("twist.angular"), log_time_ns=data.log_time_ns,
                           frame_id=_frame(data))
    return TwistArrays(
        stamp_ns=data.stamp_ns(),
        linear=data.vector("twist.twist.linear"),
        angular=data.vector("twist.twist.angular"),
        covariance=np.asarray(data.columns["twist.covariance"], float),
        log_time_ns=data.log_time_ns,
        frame_id=_frame(data),
    )


def _travel(data: TopicData, path: Path, potentiometers: PotentiometerMap | None = None) -> TravelArrays:
    """Reorder JointState columns by name into the fixed corner order (NaN where absent); with
    ``potentiometers`` (the vehicle file's map) the logger's own names are looked for and the values
    converted to damper travel in m (:meth:`PotentiometerMap.to_travel_m`: scale and sign)."""
    pots = potentiometers or PotentiometerMap()
    wanted = tuple(pots.joint_names)
    n = len(data)
    c = data.columns
    position = np.full((n, 4), np.nan)
    velocity = np.full((n, 4), np.nan)
    pos_col = np.asarray(c.get("position", np.zeros((n, 0))), float).reshape(n, -1)
    vel_col = np.asarray(c.get("velocity", np.zeros((n, 0))), float).reshape(n, -1)
    k = 0
    found = False
    while f"name[{k}]" in c:
        names = c[f"name[{k}]"]
        for corner_index, corner in enumerate(wanted):
            rows = np.flatnonzero(names == corner)
            if len(rows) and k < pos_col.shape[1]:
                found = True
                position[rows, corner_index] = pos_col[rows, k]
                if k < vel_col.shape[1]:
                    velocity[rows, corner_index] = vel_col[rows, k]
        k += 1
    if n and not found:
        logged = sorted({str(v) for j in range(k) for v in np.unique(c[f"name[{j}]"])})
        raise TopicTypeError(path, f"{data.topic}: JointState names hold none of {', '.join(wanted)} "
                                   f"(it has {', '.join(logged) or 'no names'}; map the car's own names in "
                                   "the vehicle file's sensors.potentiometers.joint_names)")
    if not pots.identity:
        position, velocity = pots.to_travel_m(position), pots.to_travel_m(velocity)
    return TravelArrays(stamp_ns=data.stamp_ns(), position_m=position, velocity_mps=velocity,
                        log_time_ns=data.log_time_ns, frame_id=_frame(data))


def _steer(data: TopicData, path: Path, steering: Steering | None = None) -> SteerArrays:
    """The logged steering angle: ``data`` of a Float64, or of a JointState the joint
    ``steering.joint_name`` (NaN in a message without it), else ``position[0]``."""
    n = len(data)
    c = data.columns
    if data.msgtype != STEER_JOINT_TYPE:
        angle = np.asarray(c["data"], float).reshape(n)
        return SteerArrays(stamp_ns=data.stamp_ns(), angle_rad=angle, log_time_ns=data.log_time_ns)
    pos = np.asarray(c.get("position", np.zeros((n, 0))), float).reshape(n, -1)
    joint = steering.joint_name if steering is not None else None
    angle = np.full(n, np.nan)
    if joint is None:
        if n and pos.shape[1] == 0:
            raise TopicTypeError(path, f"{data.topic}: JointState messages carry no position (the steering "
                                       "angle is read from position[0])")
        angle = pos[:, 0].copy()
    else:
        k = 0
        while f"name[{k}]" in c and k < pos.shape[1]:
            rows = np.flatnonzero(c[f"name[{k}]"] == joint)
            angle[rows] = pos[rows, k]
            k += 1
        if n and np.isnan(angle).all():
            logged = sorted({str(v) for j in range(k) for v in np.unique(c[f"name[{j}]"])})
            raise TopicTypeError(path, f"{data.topic}: JointState names hold no {joint!r} (it has "
                                       f"{', '.join(logged) or 'no names'}; set the vehicle file's "
                                       "steering.joint_name)")
    return SteerArrays(stamp_ns=data.stamp_ns(), angle_rad=angle, log_time_ns=data.log_time_ns,
                       frame_id=_frame(data))


def check_types(bag: Bag, expected: dict[str, str]) -> None:
    """Raise :class:`TopicTypeError` for any present topic whose type differs from ``expected``."""
    for topic, want in expected.items():
        if topic in bag.topics and bag.topics[topic].msgtype != want:
            raise TopicTypeError(bag.path, f"topic {topic} has type {bag.topics[topic].msgtype}, expected {want}")


def topic_map(topics: Mapping[str, str] | None) -> dict[str, str]:
    """``{role: topic}`` for every role: the contract's names, replaced by those of ``topics``.

    Raises ValueError for an unknown role.
    """
    unknown = sorted(set(topics or {}) - set(ROLE_TOPICS))
    if unknown:
        raise ValueError(f"unknown input role(s) {', '.join(unknown)} (roles: {', '.join(ROLE_TOPICS)})")
    return {**ROLE_TOPICS, **(topics or {})}


def bag_topics_line(available: Mapping[str, str]) -> str:
    """``"/a (pkg/msg/A), /b (pkg/msg/B)"``: the topics a bag has, sorted, for one-line messages."""
    return ", ".join(f"{t} ({m or 'type unknown'})" for t, m in sorted(available.items())) or "no topics"


def _missing(path: Path, role: str, topic: str, available: Mapping[str, str], empty: bool) -> MissingTopicError:
    what = "has no messages" if empty else "is not in the bag"
    hint = "" if topic != ROLE_TOPICS[role] else f" (map it with --topic {role}=NAME)"
    return MissingTopicError(
        path, f"required {role} topic {topic} ({' or '.join(ROLE_TYPES[role])}) {what}{hint}; "
              f"the bag has: {bag_topics_line(available)}")


def session_from_bag(bag: Bag, topics: Mapping[str, str] | None = None, intake: bool = True,
                     potentiometers: PotentiometerMap | None = None,
                     steering: Steering | None = None) -> SessionArrays:
    """Contract input arrays from a decoded bag (types checked, required topics present).

    ``topics``: ``{role: topic}`` for inputs on other names than the contract's (roles ``imu``, ``fix``,
    ``vel``, ``travel``, ``steer``; :func:`topic_map`). ``intake``: pass every stream through
    :func:`suspension_analysis.io.intake.clean_session` (stamp order, duplicates, non-finite values,
    clock jumps, gaps; counted in ``repairs``); ``False`` gives the messages as logged.
    ``potentiometers``: the vehicle file's potentiometer names, scale and sign (default: the contract's
    corner names in metres). ``steering``: the vehicle file's ``steering`` (the JointState joint of the
    steering angle; default ``position[0]``).
    """
    names = topic_map(topics)
    t = bag.topics
    for role, topic in names.items():
        if topic in t and t[topic].msgtype and t[topic].msgtype not in ROLE_TYPES[role]:
            raise TopicTypeError(bag.path, f"{role} topic {topic} has type {t[topic].msgtype}, "
                                           f"expected {' or '.join(ROLE_TYPES[role])}")
    for role in REQUIRED_ROLES:
        topic = names[role]
        if topic not in t or not len(t[topic]):
            raise _missing(bag.path, role, topic, bag.available or {k: v.msgtype for k, v in t.items()},
                           empty=topic in t or topic in bag.available)

    def present(role: str) -> TopicData | None:
        data = t.get(names[role])
        return data if data is not None and len(data) else None

    vel, travel, steer = present("vel"), present("travel"), present("steer")
    session = SessionArrays(
        imu=_imu(t[names["imu"]]),
        fix=_fix(t[names["fix"]]),
        vel=_vel(vel) if vel is not None else None,
        travel=_travel(travel, bag.path, potentiometers) if travel is not None else None,
        warnings=list(bag.warnings),
        topics=names,
        steer=_steer(steer, bag.path, steering) if steer is not None else None,
    )
    return clean_session(session) if intake else session


def read_session(path: str | Path, strict: bool = False, topics: Mapping[str, str] | None = None,
                 intake: bool = True, potentiometers: PotentiometerMap | None = None,
                 steering: Steering | None = None) -> SessionArrays:
    """Read the input topics of a bag into :class:`SessionArrays`, through the intake stage unless
    ``intake`` is False (:func:`session_from_bag`).

    ``topics``: ``{role: topic}`` where the bag's inputs have other names than the contract's (roles
    ``imu``, ``fix``, ``vel``, ``travel``). The GPS velocity may be TwistWithCovarianceStamped or
    TwistStamped (ENU). ``potentiometers``: the vehicle file's ``sensors.potentiometers`` (the car's
    own JointState names, scale, sign; :class:`~suspension_analysis.chassis.vehicle.PotentiometerMap`).
    ``steering``: the vehicle file's ``steering`` (which JointState joint holds the steering angle).

    Raises the errors of :func:`read_bag`, :class:`TopicTypeError` for a topic of the wrong type
    and :class:`MissingTopicError` when the IMU or fix topic is absent (naming the role, the topic looked
    for and every topic of the bag with its type).
    """
    names = topic_map(topics)
    try:
        bag = read_bag(path, topics=set(names.values()), strict=strict)
    except EmptyBagError as exc:
        if set(exc.available) <= set(names.values()):  # nothing else in the bag: it is empty
            raise
        role = next((r for r in REQUIRED_ROLES if names[r] not in exc.available), REQUIRED_ROLES[0])
        raise _missing(Path(path), role, names[role], exc.available,
                       empty=names[role] in exc.available) from None
    return session_from_bag(bag, names, intake, potentiometers, steering)


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------
def imu_stream(imu: ImuArrays, topic: str = IMU_TOPIC) -> TopicStream:
    values: dict[str, Any] = stamp_columns(imu.stamp_ns, imu.frame_id)
    for prefix, arr, axes in (("orientation", imu.orientation, "xyzw"),
                              ("angular_velocity", imu.angular_velocity, "xyz"),
                              ("linear_acceleration", imu.linear_acceleration, "xyz")):
        for i, axis in enumerate(axes):
            values[f"{prefix}.{axis}"] = arr[:, i]
    values["orientation_covariance"] = imu.orientation_covariance
    values["angular_velocity_covariance"] = imu.angular_velocity_covariance
    values["linear_acceleration_covariance"] = imu.linear_acceleration_covariance
    return TopicStream(topic, IMU_TYPE, imu.log_time_ns, values)


def fix_stream(fix: NavSatFixArrays, topic: str = FIX_TOPIC) -> TopicStream:
    values: dict[str, Any] = stamp_columns(fix.stamp_ns, fix.frame_id)
    values.update({
        "status.status": fix.status, "status.service": fix.service, "latitude": fix.latitude_deg,
        "longitude": fix.longitude_deg, "altitude": fix.altitude_m,
        "position_covariance": fix.position_covariance, "position_covariance_type": fix.position_covariance_type,
    })
    return TopicStream(topic, FIX_TYPE, fix.log_time_ns, values)


def vel_stream(vel: TwistArrays, topic: str = VEL_TOPIC) -> TopicStream:
    values: dict[str, Any] = stamp_columns(vel.stamp_ns, vel.frame_id)
    for i, axis in enumerate("xyz"):
        values[f"twist.twist.linear.{axis}"] = vel.linear[:, i]
        values[f"twist.twist.angular.{axis}"] = vel.angular[:, i]
    values["twist.covariance"] = vel.covariance
    return TopicStream(topic, VEL_TYPE, vel.log_time_ns, values)


def travel_stream(travel: TravelArrays, topic: str = TRAVEL_TOPIC) -> TopicStream:
    values: dict[str, Any] = stamp_columns(travel.stamp_ns, travel.frame_id)
    values["name"] = list(CORNERS)
    values["position"] = travel.position_m
    velocity = travel.velocity_mps
    if not np.all(np.isnan(velocity)):
        values["velocity"] = velocity
    values["effort"] = np.zeros((len(travel), 0))
    return TopicStream(topic, TRAVEL_TYPE, travel.log_time_ns, values)


def steer_stream(steer: SteerArrays, topic: str = STEER_TOPIC) -> TopicStream:
    """``std_msgs/msg/Float64`` (no header: the messages are logged at their stamps)."""
    return TopicStream(topic, STEER_TYPE, np.asarray(steer.stamp_ns, np.int64), {"data": steer.angle_rad})


def input_streams(session: SessionArrays) -> list[TopicStream]:
    """The contract input topics of ``session`` as streams for :func:`write_bag`."""
    streams = [imu_stream(session.imu), fix_stream(session.fix)]
    if session.vel is not None:
        streams.append(vel_stream(session.vel))
    if session.travel is not None:
        streams.append(travel_stream(session.travel))
    if session.steer is not None:
        streams.append(steer_stream(session.steer))
    return streams


def write_input_bag(path: str | Path, session: SessionArrays, storage: str = "mcap",
                    overwrite: bool = False, extra: Iterable[TopicStream] = (), compress: bool = True) -> Path:
    """Write ``session`` as a contract bag (``/imu/data``, ``/gps/fix``, ``/gps/vel``,
    ``/suspension/travel``, ``/vehicle/steering_angle``) into a new rosbag2 folder; returns its path."""
    return write_bag(path, [*input_streams(session), *extra], storage=storage, overwrite=overwrite,
                     compress=compress)
