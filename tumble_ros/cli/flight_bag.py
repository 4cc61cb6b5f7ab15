"""The messages of a synthetic flight and the rosbag2 bag they are written to.

For each sample of an :class:`~tumble_ros.forecast.ascent_model.AscentTrajectory`, the state as
the predictor's ``state.source`` takes it (``pose_twist``, ``odometry`` or ``gnss``; the GNSS
readings from :mod:`tumble_ros.forecast.simulated_tracker`), with the covariance of a tracking
radar at the site for Odometry and GNSS (:func:`tracking_covariance`), and the termination pair;
:func:`write_flight` writes them with ``rosbags`` (log times equal header stamps, nothing
random). ``tumble-flightgen`` (:mod:`tumble_ros.cli.flightgen`) is the command line. No ROS
imports.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from tumble_ros.bag.io import (
    DEFAULT_METADATA_VERSION,
    DEFAULT_STORAGE,
    NANOSECONDS_PER_SECOND,
    add_topic,
    create_bag,
    new_typestore,
    ns_to_stamp,
    write_message,
)
from tumble_ros.bag.qos import RELIABLE_KEEP_LAST_10
from tumble_ros.forecast.ascent import (
    AscentTrajectory,
)
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import quaternion_to_matrix
from tumble_ros.forecast.simulated_tracker import covariance_6x6, gnss_readings, world_to_body
from tumble_ros.forecast.state_sources import STATE_SOURCES

POSE_TOPIC = "/vehicle/pose"
TWIST_TOPIC = "/vehicle/twist"
TERMINATION_TOPIC = "/flight_termination"
TERMINATION_STAMPED_TOPIC = "/flight_termination/stamped"

POSE_TYPE = "geometry_msgs/msg/PoseStamped"
TWIST_TYPE = "geometry_msgs/msg/TwistStamped"
EMPTY_TYPE = "std_msgs/msg/Empty"
HEADER_TYPE = "std_msgs/msg/Header"

#: The topics and types of each ``--state`` (``state.source``), fully qualified.
STATE_TOPICS: dict[str, tuple[tuple[str, str], ...]] = {
    state: tuple(("/" + topic, msgtype) for topic, msgtype in topics)
    for state, topics in STATE_SOURCES.items()
}
ODOM_TOPIC, FIX_TOPIC, FIX_VELOCITY_TOPIC, IMU_TOPIC = (
    topic for state in ("odometry", "gnss") for topic, _ in STATE_TOPICS[state]
)
ODOM_TYPE, FIX_TYPE, FIX_VELOCITY_TYPE, IMU_TYPE = (
    msgtype for state in ("odometry", "gnss") for _, msgtype in STATE_TOPICS[state]
)
DEFAULT_STATE = "pose_twist"

# The tracking covariance of --state odometry and gnss (tracking_covariance): a precision
# tracking radar at the site. Angle noise 0.2 mrad and range noise 5 m for the position, angle
# rate noise 0.05 mrad/s and range-rate (Doppler) noise 0.1 m/s for the velocity, each with a
# floor (2 m, 0.2 m/s) for what the tracker's filter cannot do better than.
TRACKING_RANGE_SIGMA_M = 5.0
TRACKING_ANGLE_SIGMA_RAD = 2e-4
TRACKING_POSITION_FLOOR_M = 2.0
TRACKING_RANGE_RATE_SIGMA_M_S = 0.1
TRACKING_ANGLE_RATE_SIGMA_RAD_S = 5e-5
TRACKING_VELOCITY_FLOOR_M_S = 0.2
#: 1-sigma attitude (rad) and body-rate (rad/s) errors of the IMU (and of the Odometry's pose).
ATTITUDE_SIGMA_RAD = 1.7e-3
RATE_SIGMA_RAD_S = 1e-3

TOPIC_TYPES = {
    POSE_TOPIC: POSE_TYPE,
    TWIST_TOPIC: TWIST_TYPE,
    TERMINATION_TOPIC: EMPTY_TYPE,
    TERMINATION_STAMPED_TOPIC: HEADER_TYPE,
    **{topic: msgtype for topics in STATE_TOPICS.values() for topic, msgtype in topics},
}


def tracking_covariance(position_m: Any) -> tuple[np.ndarray, np.ndarray]:
    """World-frame covariances of position (m^2) and velocity ((m/s)^2) tracked from the site.

    A radar at the world origin measures range along the line of sight ``u`` and two angles
    across it: ``P = s_r^2 u u^T + s_c^2 (I - u u^T)`` with ``s_r^2 = floor^2 + s_range^2`` and
    ``s_c^2 = floor^2 + (s_angle r)^2`` at range ``r``; the velocity alike, with the range-rate
    and angle-rate noises. Below 1 m of range (on the pad) ``u`` is up.

    Parameters
    ----------
    position_m : array_like, shape (3,)
        World position of the vehicle, m.
    """
    position = np.asarray(position_m, dtype=np.float64)
    distance = float(np.linalg.norm(position))
    line_of_sight = position / distance if distance > 1.0 else np.array([0.0, 0.0, 1.0])
    along = np.outer(line_of_sight, line_of_sight)
    across = np.eye(3) - along

    def model(floor: float, along_sigma: float, across_sigma: float) -> np.ndarray:
        return np.asarray(
            (floor**2 + along_sigma**2) * along + (floor**2 + across_sigma**2) * across
        )

    return (
        model(
            TRACKING_POSITION_FLOOR_M, TRACKING_RANGE_SIGMA_M, TRACKING_ANGLE_SIGMA_RAD * distance
        ),
        model(
            TRACKING_VELOCITY_FLOOR_M_S,
            TRACKING_RANGE_RATE_SIGMA_M_S,
            TRACKING_ANGLE_RATE_SIGMA_RAD_S * distance,
        ),
    )


_ATTITUDE_COV = ATTITUDE_SIGMA_RAD**2 * np.eye(3)
_RATE_COV = RATE_SIGMA_RAD_S**2 * np.eye(3)
_NO_ESTIMATE = np.array([-1.0] + [0.0] * 8)  # sensor_msgs/Imu: no linear acceleration given


def _tracker_messages(
    k: int,
    trajectory: AscentTrajectory,
    typestore: Typestore,
    world_header: Any,
    body_header: Any,
    state: str,
    body_frame: str,
    origin: GeodeticOrigin | None,
) -> Iterator[tuple[str, Any]]:
    """Sample ``k`` as ``--state odometry`` or ``gnss`` writes it: (topic, message).

    The headers (std_msgs/Header of the sample's stamp) in the world and the body frame.
    """
    types = typestore.types
    vector3, quaternion = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Quaternion"]
    position, velocity = trajectory.position_m[k], trajectory.velocity_m_s[k]
    attitude, omega = trajectory.orientation_xyzw[k], trajectory.angular_velocity_rad_s[k]
    position_cov, velocity_cov = tracking_covariance(position)

    def vec(values: Any) -> Any:
        x, y, z = (float(v) for v in values)
        return vector3(x=x, y=y, z=z)

    def quat(values: Any) -> Any:
        x, y, z, w = (float(v) for v in values)
        return quaternion(x=x, y=y, z=z, w=w)

    if state == "odometry":
        to_body = quaternion_to_matrix(attitude).T
        pose = types["geometry_msgs/msg/PoseWithCovariance"](
            pose=types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](*(float(v) for v in position)),
                orientation=quat(attitude),
            ),
            covariance=np.array(covariance_6x6(position_cov, _ATTITUDE_COV)),
        )
        twist = types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](
                linear=vec(world_to_body(attitude, velocity)),
                angular=vec(world_to_body(attitude, omega)),
            ),
            covariance=np.array(covariance_6x6(to_body @ velocity_cov @ to_body.T, _RATE_COV)),
        )
        odometry = types[ODOM_TYPE](
            header=world_header, child_frame_id=body_frame, pose=pose, twist=twist
        )
        yield ODOM_TOPIC, odometry
        return
    assert origin is not None  # flight_messages refuses gnss without it
    readings = gnss_readings(
        0.0,
        position,
        velocity,
        attitude,
        omega,
        origin,
        position_covariance_m2=position_cov,
        velocity_covariance_m2_s2=velocity_cov,
        orientation_covariance_rad2=_ATTITUDE_COV,
        rate_covariance_rad2_s2=_RATE_COV,
    )
    fix = readings.fix
    yield (
        FIX_TOPIC,
        types[FIX_TYPE](
            header=body_header,
            status=types["sensor_msgs/msg/NavSatStatus"](status=fix.status, service=1),  # GPS
            latitude=fix.latitude_deg,
            longitude=fix.longitude_deg,
            altitude=fix.altitude_m,
            position_covariance=np.array(fix.position_covariance),
            position_covariance_type=fix.covariance_type,
        ),
    )
    yield (
        FIX_VELOCITY_TOPIC,
        types[FIX_VELOCITY_TYPE](
            header=body_header,
            twist=types["geometry_msgs/msg/TwistWithCovariance"](
                twist=types["geometry_msgs/msg/Twist"](
                    linear=vec(readings.velocity.velocity_enu_m_s), angular=vec((0.0, 0.0, 0.0))
                ),
                covariance=np.array(readings.velocity.covariance),
            ),
        ),
    )
    imu = readings.imu
    yield (
        IMU_TOPIC,
        types[IMU_TYPE](
            header=body_header,
            orientation=quat(imu.orientation_xyzw),
            orientation_covariance=np.array(imu.orientation_covariance),
            angular_velocity=vec(imu.angular_velocity_rad_s),
            angular_velocity_covariance=np.array(imu.angular_velocity_covariance),
            linear_acceleration=vec((0.0, 0.0, 0.0)),
            linear_acceleration_covariance=_NO_ESTIMATE.copy(),
        ),
    )


def flight_messages(
    trajectory: AscentTrajectory,
    typestore: Typestore,
    *,
    start_ns: int,
    rate_hz: float,
    terminate_at_s: float | None,
    frame_id: str,
    state: str = DEFAULT_STATE,
    body_frame: str = "base_link",
    origin: GeodeticOrigin | None = None,
) -> Iterator[tuple[str, int, Any]]:
    """The flight as (topic, log time in ns, rosbags message), in log-time order.

    Sample k is stamped ``start_ns + round(k * 1e9 / rate_hz)`` (exact rational arithmetic); the
    termination pair is logged at ``start_ns + round(terminate_at_s * 1e9)``, after the samples of
    that instant or earlier. Header stamps equal log times. ``state`` is the ``--state``
    (``body_frame`` for the Odometry's child frame and the GNSS headers, ``origin`` for the
    fixes: needed with ``gnss``).
    """
    types = typestore.types
    header_type, point, quaternion, vector3 = (
        types[HEADER_TYPE],
        types["geometry_msgs/msg/Point"],
        types["geometry_msgs/msg/Quaternion"],
        types["geometry_msgs/msg/Vector3"],
    )

    def header(stamp_ns: int, frame: str = frame_id) -> Any:
        return header_type(stamp=ns_to_stamp(stamp_ns, typestore), frame_id=frame)

    if state not in STATE_TOPICS:
        raise ValueError(f"state must be one of {', '.join(STATE_TOPICS)}, got {state!r}")
    if state == "gnss" and origin is None:
        raise ValueError("state gnss needs the origin of the world frame")

    period_ns = Fraction(NANOSECONDS_PER_SECOND) / Fraction(rate_hz)
    termination_ns = (
        None
        if terminate_at_s is None
        else start_ns + round(Fraction(terminate_at_s) * NANOSECONDS_PER_SECOND)
    )
    for k in range(trajectory.time_s.size):
        stamp_ns = start_ns + round(k * period_ns)
        if termination_ns is not None and termination_ns < stamp_ns:
            yield TERMINATION_TOPIC, termination_ns, types[EMPTY_TYPE]()
            yield TERMINATION_STAMPED_TOPIC, termination_ns, header(termination_ns)
            termination_ns = None
        if state != DEFAULT_STATE:
            for topic, message in _tracker_messages(
                k,
                trajectory,
                typestore,
                header(stamp_ns),
                header(stamp_ns, body_frame),
                state,
                body_frame,
                origin,
            ):
                yield topic, stamp_ns, message
            continue
        x, y, z = (float(v) for v in trajectory.position_m[k])
        qx, qy, qz, qw = (float(v) for v in trajectory.orientation_xyzw[k])
        vx, vy, vz = (float(v) for v in trajectory.velocity_m_s[k])
        wx, wy, wz = (float(v) for v in trajectory.angular_velocity_rad_s[k])
        pose = types["geometry_msgs/msg/Pose"](
            position=point(x=x, y=y, z=z), orientation=quaternion(x=qx, y=qy, z=qz, w=qw)
        )
        twist = types["geometry_msgs/msg/Twist"](
            linear=vector3(x=vx, y=vy, z=vz), angular=vector3(x=wx, y=wy, z=wz)
        )
        yield POSE_TOPIC, stamp_ns, types[POSE_TYPE](header=header(stamp_ns), pose=pose)
        yield TWIST_TOPIC, stamp_ns, types[TWIST_TYPE](header=header(stamp_ns), twist=twist)
    if termination_ns is not None:
        yield TERMINATION_TOPIC, termination_ns, types[EMPTY_TYPE]()
        yield TERMINATION_STAMPED_TOPIC, termination_ns, header(termination_ns)


def write_flight(
    out: Path,
    trajectory: AscentTrajectory,
    *,
    start_ns: int,
    rate_hz: float,
    terminate_at_s: float | None,
    frame_id: str,
    storage: str = DEFAULT_STORAGE,
    metadata_version: int = DEFAULT_METADATA_VERSION,
    state: str = DEFAULT_STATE,
    body_frame: str = "base_link",
    origin: GeodeticOrigin | None = None,
) -> int:
    """Write ``trajectory`` (sampled at ``rate_hz``) to the new bag ``out``; returns the count.

    See :func:`flight_messages` for the stamps and ``state``. On failure the partial bag is
    removed.
    """
    typestore = new_typestore()
    topics = [topic for topic, _ in STATE_TOPICS[state]]
    if terminate_at_s is not None:
        topics += [TERMINATION_TOPIC, TERMINATION_STAMPED_TOPIC]
    written = 0
    writer = create_bag(out, storage=storage, metadata_version=metadata_version)
    try:
        connections = {
            topic: add_topic(writer, topic, TOPIC_TYPES[topic], typestore, [RELIABLE_KEEP_LAST_10])
            for topic in topics
        }
        for topic, log_time_ns, message in flight_messages(
            trajectory,
            typestore,
            start_ns=start_ns,
            rate_hz=rate_hz,
            terminate_at_s=terminate_at_s,
            frame_id=frame_id,
            state=state,
            body_frame=body_frame,
            origin=origin,
        ):
            write_message(writer, connections[topic], log_time_ns, message, typestore)
            written += 1
        writer.close()
    except BaseException:
        writer.abort()
        shutil.rmtree(out, ignore_errors=True)  # the directory is ours: create_bag made it
        raise
    return written
