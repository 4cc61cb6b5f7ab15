"""A trajectory from a rosbag2 recording of the vehicle state, paired and checked.

The bag (a directory, or a bare ``.mcap`` / ``.db3`` file) holds the vehicle state in one of the
shapes the node's ``state.source`` takes, chosen by the topics present (``state`` to say which):
``vehicle/pose`` (geometry_msgs/msg/PoseStamped) and ``vehicle/twist``
(geometry_msgs/msg/TwistStamped); else ``vehicle/odom`` (nav_msgs/msg/Odometry: its pose and its
twist, in ``child_frame_id``); else ``vehicle/fix`` (sensor_msgs/msg/NavSatFix),
``vehicle/fix_velocity`` (geometry_msgs/msg/TwistWithCovarianceStamped) and ``vehicle/imu``
(sensor_msgs/msg/Imu), converted to poses and world-frame twists exactly as the node does
(:class:`~tumble_ros.forecast.gnss_converter.GnssStateConverter`, WGS-84 relative to the world
frame's ``origin``). Each pose is paired with the twist nearest in header stamp, within half the
median pose step; poses left without one are dropped (and counted, with fixes not used). A twist
in the body frame is rotated into the world frame with its pose's attitude, as the node does.

A refusal names the topic, the message index and the stamp. No ROS imports (bags are read with
the ``rosbags`` library through :mod:`tumble_ros.bag.io`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import FloatArray, body_to_world
from tumble_ros.study.trajectory import (
    Trajectory,
    TrajectoryError,
    check_quaternion,
    check_values,
    trajectory_from_rows,
)

POSE_TOPIC = "/vehicle/pose"
TWIST_TOPIC = "/vehicle/twist"
ODOM_TOPIC = "/vehicle/odom"
FIX_TOPIC = "/vehicle/fix"
FIX_VELOCITY_TOPIC = "/vehicle/fix_velocity"
IMU_TOPIC = "/vehicle/imu"
#: What ``state`` of :func:`read_bag_trajectory` takes: ``auto`` chooses by the topics present.
BAG_STATES = ("auto", "pose_twist", "odometry", "gnss")
_POSE_TYPE = "geometry_msgs/msg/PoseStamped"
_TWIST_TYPE = "geometry_msgs/msg/TwistStamped"
_ODOM_TYPE = "nav_msgs/msg/Odometry"
_FIX_TYPE = "sensor_msgs/msg/NavSatFix"
_FIX_VELOCITY_TYPE = "geometry_msgs/msg/TwistWithCovarianceStamped"
_IMU_TYPE = "sensor_msgs/msg/Imu"
#: The GNSS converter's ``max_age_s`` (the node's default ``state.max_age_s``), s.
GNSS_MAX_AGE_S = 1.0
_NS_PER_S = 1_000_000_000

_POSE_NAMES = ("x", "y", "z", "qx", "qy", "qz", "qw")
_TWIST_NAMES = ("vx", "vy", "vz", "wx", "wy", "wz")


@dataclass(frozen=True)
class _Sample:
    stamp_ns: int
    index: int
    values: FloatArray
    frame_id: str


def _stamp_text(stamp_ns: int) -> str:
    """Seconds since the epoch, exact to the nanosecond (float64 would round it)."""
    seconds, nanoseconds = divmod(int(stamp_ns), _NS_PER_S)
    return f"{seconds}.{nanoseconds:09d}"


def _check_topic(bag: Any, topic: str, msgtype: str, where: str) -> None:
    info = bag.topics.get(topic)
    if info is None:
        raise TrajectoryError(
            f"{where}: no topic {topic} in the bag (it has {', '.join(bag.topics) or 'none'})"
        )
    if info.msgtype != msgtype:
        raise TrajectoryError(f"{where}: {topic} is {info.msgtype}, expected {msgtype}")


def _check_increasing(
    samples: list[_Sample], stamp_ns: int, topic: str, label: str, where: str
) -> None:
    if samples and stamp_ns <= samples[-1].stamp_ns:
        previous = samples[-1]
        raise TrajectoryError(
            f"{where}: stamps are not increasing at {label}: after "
            f"{topic} message {previous.index} (stamp {_stamp_text(previous.stamp_ns)} s)"
        )


def _topic_samples(bag: Any, topic: str, msgtype: str, where: str) -> list[_Sample]:
    """Decoded samples of one topic in log order, checked for finite values and stamp order."""
    from tumble_ros.bag.io import stamp_to_ns

    _check_topic(bag, topic, msgtype, where)
    names = _POSE_NAMES if msgtype == _POSE_TYPE else _TWIST_NAMES
    samples: list[_Sample] = []
    for index, raw in enumerate(bag.messages([topic])):
        message = bag.deserialize(raw)
        stamp_ns = stamp_to_ns(message.header.stamp)
        label = f"{topic} message {index} (stamp {_stamp_text(stamp_ns)} s)"
        if msgtype == _POSE_TYPE:
            p, q = message.pose.position, message.pose.orientation
            values = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=np.float64)
        else:
            v, w = message.twist.linear, message.twist.angular
            values = np.array([v.x, v.y, v.z, w.x, w.y, w.z], dtype=np.float64)
        check_values(values, names, where, label)
        if msgtype == _POSE_TYPE:
            check_quaternion(values[3:7], where, label)
        _check_increasing(samples, stamp_ns, topic, label, where)
        samples.append(_Sample(stamp_ns, index, values, str(message.header.frame_id)))
    return samples


def _odometry_samples(
    bag: Any, topic: str, where: str, world_frame: str
) -> tuple[list[_Sample], list[_Sample]]:
    """Poses and twists of an Odometry topic; the twist's frame is ``child_frame_id``."""
    from tumble_ros.bag.io import stamp_to_ns

    _check_topic(bag, topic, _ODOM_TYPE, where)
    poses: list[_Sample] = []
    twists: list[_Sample] = []
    for index, raw in enumerate(bag.messages([topic])):
        message = bag.deserialize(raw)
        stamp_ns = stamp_to_ns(message.header.stamp)
        label = f"{topic} message {index} (stamp {_stamp_text(stamp_ns)} s)"
        if message.header.frame_id not in (world_frame, ""):
            raise TrajectoryError(
                f"{where}: {label} has its pose in frame {message.header.frame_id!r}, not the "
                f"world frame {world_frame!r}"
            )
        p, q = message.pose.pose.position, message.pose.pose.orientation
        v, w = message.twist.twist.linear, message.twist.twist.angular
        pose = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=np.float64)
        twist = np.array([v.x, v.y, v.z, w.x, w.y, w.z], dtype=np.float64)
        check_values(pose, _POSE_NAMES, where, label)
        check_values(twist, _TWIST_NAMES, where, label)
        check_quaternion(pose[3:7], where, label)
        _check_increasing(poses, stamp_ns, topic, label, where)
        poses.append(_Sample(stamp_ns, index, pose, str(message.header.frame_id)))
        twists.append(_Sample(stamp_ns, index, twist, str(message.child_frame_id)))
    return poses, twists


def _gnss_samples(
    bag: Any,
    topics: tuple[str, str, str],
    where: str,
    world_frame: str,
    origin: GeodeticOrigin | None,
    max_age_s: float,
) -> tuple[list[_Sample], list[_Sample], int]:
    """Poses and world-frame twists of GNSS + IMU topics, and the fixes not used."""
    from tumble_ros.bag import tracker_messages as tracker_inputs
    from tumble_ros.bag.io import stamp_to_ns
    from tumble_ros.forecast.gnss_converter import GnssStateConverter
    from tumble_ros.forecast.planar_state import StateError
    from tumble_ros.forecast.state_sources import Converted

    fix_topic, velocity_topic, imu_topic = topics
    for topic, msgtype in zip(topics, (_FIX_TYPE, _FIX_VELOCITY_TYPE, _IMU_TYPE), strict=True):
        _check_topic(bag, topic, msgtype, where)
    if origin is None:
        raise TrajectoryError(
            f"{where}: a GNSS bag needs the geodetic origin of the world frame (origin.*)"
        )
    decoded = []
    indices: dict[str, int] = dict.fromkeys(topics, 0)
    for raw in bag.messages(list(topics)):
        message = bag.deserialize(raw)
        decoded.append((raw.topic, indices[raw.topic], stamp_to_ns(message.header.stamp), message))
        indices[raw.topic] += 1
    if not decoded:
        return [], [], 0
    # Stamps relative to the first, in float seconds: epoch seconds as float64 keep ~0.2 us.
    first_ns = min(stamp_ns for _, _, stamp_ns, _ in decoded)
    converter = GnssStateConverter(origin, max_age_s)
    results: list[Converted] = []
    fix_index: dict[int, int] = {}
    for topic, index, stamp_ns, message in decoded:
        label = f"{topic} message {index} (stamp {_stamp_text(stamp_ns)} s)"
        relative_s = (stamp_ns - first_ns) / _NS_PER_S
        try:
            if topic == fix_topic:
                fix_index[stamp_ns - first_ns] = index
                reading = tracker_inputs.navsat_reading(message, relative_s)
                results.append(converter.add_fix(reading, topic))
            elif topic == velocity_topic:
                velocity = tracker_inputs.fix_velocity_reading(message, relative_s)
                results.append(converter.add_fix_velocity(velocity, topic))
            else:
                imu = tracker_inputs.imu_reading(message, relative_s)
                results.append(converter.add_imu(imu, topic))
        except StateError as exc:
            raise TrajectoryError(f"{where}: {label}: {' '.join(str(exc).split())}") from None
    results.append(converter.flush())
    converted_poses = [pose for result in results for pose in result.poses]
    converted_twists = [twist for result in results for twist in result.twists]

    def stamp_of(relative_s: float) -> int:
        return first_ns + round(relative_s * _NS_PER_S)

    poses: list[_Sample] = []
    for pose in sorted(converted_poses, key=lambda p: p.stamp_s):
        stamp_ns = stamp_of(pose.stamp_s)
        values = np.concatenate([pose.position_m, pose.orientation_xyzw])
        _check_increasing(
            poses, stamp_ns, fix_topic, f"{fix_topic} at {_stamp_text(stamp_ns)} s", where
        )
        poses.append(_Sample(stamp_ns, fix_index.get(stamp_ns - first_ns, -1), values, world_frame))
    twists: list[_Sample] = []
    for twist in sorted(converted_twists, key=lambda t: t.stamp_s):
        stamp_ns = stamp_of(twist.stamp_s)
        values = np.concatenate([twist.linear_m_s, twist.angular_rad_s])
        _check_increasing(
            twists,
            stamp_ns,
            velocity_topic,
            f"{velocity_topic} at {_stamp_text(stamp_ns)} s",
            where,
        )
        twists.append(_Sample(stamp_ns, len(twists), values, world_frame))
    not_used = converter.fixes_not_used + converter.given_up
    return poses, twists, not_used


def _choose_state(bag: Any, state: str, topics: dict[str, tuple[str, ...]], where: str) -> str:
    """The state source of a bag: ``state``, or with ``auto`` the first whose topics it has."""
    if state not in BAG_STATES:
        raise TrajectoryError(
            f"{where}: state must be one of {', '.join(BAG_STATES)} (got {state!r})"
        )
    if state != "auto":
        return state
    for candidate in ("pose_twist", "odometry", "gnss"):
        if all(topic in bag.topics for topic in topics[candidate]):
            return candidate
    return "pose_twist"  # whose refusal names the topics the bag has


def read_bag_trajectory(
    path: str | os.PathLike[str],
    *,
    state: str = "auto",
    pose_topic: str = POSE_TOPIC,
    twist_topic: str = TWIST_TOPIC,
    odom_topic: str = ODOM_TOPIC,
    fix_topic: str = FIX_TOPIC,
    fix_velocity_topic: str = FIX_VELOCITY_TOPIC,
    imu_topic: str = IMU_TOPIC,
    world_frame: str = "map",
    body_frame: str = "base_link",
    origin: GeodeticOrigin | None = None,
) -> Trajectory:
    """Read and check the ascent of a rosbag2 bag (see the module docstring).

    Parameters
    ----------
    path : path-like
        Bag directory (with metadata.yaml), or a ``.mcap`` / ``.db3`` storage file.
    state : {'auto', 'pose_twist', 'odometry', 'gnss'}
        Which topics hold the state; ``auto``: pose and twist if the bag has them, else
        Odometry, else GNSS.
    pose_topic, twist_topic : str
        The PoseStamped and TwistStamped topics (``vehicle/pose`` is ``/vehicle/pose``).
    odom_topic : str
        The Odometry topic.
    fix_topic, fix_velocity_topic, imu_topic : str
        The NavSatFix, TwistWithCovarianceStamped and Imu topics.
    world_frame, body_frame : str
        Frame ids of the world (ENU) and body frames; a twist in another frame is refused (an
        empty frame id is taken as the world frame).
    origin : GeodeticOrigin, optional
        The world frame's origin: needed for GNSS.

    Raises
    ------
    TrajectoryError
        For a bag that cannot be read, a missing topic, or a bad sample (topic, message index and
        stamp named).
    """
    from tumble_ros.bag.io import BagError, normalize_topic, open_bag

    where = str(path)
    names = {
        "pose_twist": (normalize_topic(pose_topic), normalize_topic(twist_topic)),
        "odometry": (normalize_topic(odom_topic),),
        "gnss": (
            normalize_topic(fix_topic),
            normalize_topic(fix_velocity_topic),
            normalize_topic(imu_topic),
        ),
    }
    not_used = 0
    try:
        with open_bag(path) as bag:
            chosen = _choose_state(bag, state, names, where)
            if chosen == "pose_twist":
                poses = _topic_samples(bag, names["pose_twist"][0], _POSE_TYPE, where)
                twists = _topic_samples(bag, names["pose_twist"][1], _TWIST_TYPE, where)
            elif chosen == "odometry":
                poses, twists = _odometry_samples(bag, names["odometry"][0], where, world_frame)
            else:
                fix, velocity, imu = names["gnss"]
                poses, twists, not_used = _gnss_samples(
                    bag, (fix, velocity, imu), where, world_frame, origin, GNSS_MAX_AGE_S
                )
    except BagError as exc:
        raise TrajectoryError(" ".join(str(exc).split())) from None
    pose_name, twist_name = {
        "pose_twist": names["pose_twist"],
        "odometry": names["odometry"] * 2,
        "gnss": names["gnss"][:2],
    }[chosen]
    return _paired(where, poses, twists, pose_name, twist_name, world_frame, body_frame, not_used)


def _paired(
    where: str,
    poses: list[_Sample],
    twists: list[_Sample],
    pose_topic: str,
    twist_topic: str,
    world_frame: str,
    body_frame: str,
    not_used: int = 0,
) -> Trajectory:
    """Each pose with the twist nearest in stamp (module docstring), as a trajectory."""
    if not poses or not twists:
        raise TrajectoryError(
            f"{where}: empty trajectory ({len(poses)} poses, {len(twists)} twists)"
        )

    pose_ns = np.array([sample.stamp_ns for sample in poses], dtype=np.int64)
    twist_ns = np.array([sample.stamp_ns for sample in twists], dtype=np.int64)
    tolerance_ns = 0.5 * float(np.median(np.diff(pose_ns))) if pose_ns.size > 1 else 0.0
    after = np.clip(np.searchsorted(twist_ns, pose_ns), 0, twist_ns.size - 1)
    before = np.clip(after - 1, 0, twist_ns.size - 1)
    nearest = np.where(
        np.abs(twist_ns[before] - pose_ns) <= np.abs(twist_ns[after] - pose_ns), before, after
    )
    paired = np.abs(twist_ns[nearest] - pose_ns) <= tolerance_ns

    rows: list[FloatArray] = []
    labels: list[str] = []
    stamps_ns: list[int] = []
    for pose, twist_index, ok in zip(poses, nearest.tolist(), paired.tolist(), strict=True):
        if not ok:
            continue
        twist = twists[twist_index]
        linear, angular = twist.values[:3], twist.values[3:]
        quaternion = pose.values[3:7]
        if twist.frame_id == body_frame:
            linear = body_to_world(quaternion, linear)
            angular = body_to_world(quaternion, angular)
        elif twist.frame_id not in (world_frame, ""):
            raise TrajectoryError(
                f"{where}: {twist_topic} message {twist.index} is in frame "
                f"{twist.frame_id!r}, neither the world frame {world_frame!r} nor the body "
                f"frame {body_frame!r}"
            )
        rows.append(np.concatenate([pose.values[:3], linear, quaternion, angular]))
        where_in_bag = f"message {pose.index}" if pose.index >= 0 else "sample"
        labels.append(f"{pose_topic} {where_in_bag} (stamp {_stamp_text(pose.stamp_ns)} s)")
        stamps_ns.append(pose.stamp_ns)
    if not rows:
        raise TrajectoryError(f"{where}: empty trajectory (no pose has a twist near its stamp)")
    first_ns = stamps_ns[0]
    # Relative to the first stamp in integer ns: epoch seconds as float64 keep only ~0.2 us.
    times = (np.asarray(stamps_ns, dtype=np.int64) - first_ns) / _NS_PER_S
    dropped = len(poses) - len(rows) + not_used
    return trajectory_from_rows(
        where, times, np.vstack(rows), labels, first_ns / _NS_PER_S, dropped
    )
