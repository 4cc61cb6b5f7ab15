"""Tracker messages to the readings of the state sources (:mod:`tumble_ros.forecast.state_sources`,
:mod:`tumble_ros.forecast.gnss_readings`): fields only.

``nav_msgs/Odometry``, ``sensor_msgs/NavSatFix``, ``geometry_msgs/TwistWithCovarianceStamped``
and ``sensor_msgs/Imu`` are read by attribute (duck typing): rclpy's message classes and the
``rosbags`` objects a bag decodes to have the same fields, so the node and the bag reader
(:mod:`tumble_ros.study.trajectory_io`) convert with the same code. This module imports no ROS
package; the stamp is given by the caller (the node's ``conversions.sample_stamp_s``, which
refuses an unset stamp; the bag reader's own clock), and subscriptions live in the node.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tumble_ros.forecast.gnss_readings import EnuVelocityReading, ImuReading, NavSatReading
from tumble_ros.forecast.planar_state import FloatArray, StateError
from tumble_ros.forecast.state_sources import ODOMETRY_TOPIC, Converted, odometry_samples


def _xyz(vector: Any) -> FloatArray:
    return np.array([vector.x, vector.y, vector.z], dtype=np.float64)


def _xyzw(quaternion: Any) -> FloatArray:
    return np.array([quaternion.x, quaternion.y, quaternion.z, quaternion.w], dtype=np.float64)


def _values(array: Any) -> FloatArray:
    return np.array([float(value) for value in array], dtype=np.float64)


def odometry_frames(msg: Any, world_frame: str, body_frame: str) -> bool:
    """Check an Odometry's frames (REP-105); returns whether its twist is in the body frame.

    The pose must be in the world frame (``header.frame_id``); the twist is in
    ``child_frame_id``: the body frame as REP-105 has it, or the world frame, which some
    publishers use.

    Raises
    ------
    StateError
        For a pose not in the world frame, or a twist in neither frame.
    """
    frame, child = str(msg.header.frame_id), str(msg.child_frame_id)
    if frame != world_frame:
        raise StateError(
            f"pose in frame {frame!r} (header.frame_id), expected the world frame {world_frame!r}"
        )
    if child == body_frame:
        return True
    if child == world_frame:
        return False
    raise StateError(
        f"twist in frame {child!r} (child_frame_id), expected {body_frame!r} (body, REP-105) "
        f"or {world_frame!r} (world)"
    )


def odometry(
    msg: Any, stamp_s: float, world_frame: str, body_frame: str, name: str = ODOMETRY_TOPIC
) -> Converted:
    """One ``nav_msgs/Odometry`` as a pose and a twist (same stamp), with their covariances.

    Parameters
    ----------
    msg : nav_msgs/Odometry (rclpy or rosbags)
        The message.
    stamp_s : float
        Its ``header.stamp``, s.
    world_frame, body_frame : str
        The ``world_frame`` and ``body_frame`` parameters.
    name : str, optional
        The topic, for the notes.

    Raises
    ------
    StateError
        For frames other than REP-105's (see :func:`odometry_frames`), a value that is not
        finite, or a zero quaternion.
    """
    in_body = odometry_frames(msg, world_frame, body_frame)
    pose, twist = msg.pose, msg.twist
    return odometry_samples(
        stamp_s,
        _xyz(pose.pose.position),
        _xyzw(pose.pose.orientation),
        _values(pose.covariance),
        _xyz(twist.twist.linear),
        _xyz(twist.twist.angular),
        _values(twist.covariance),
        twist_in_body_frame=in_body,
        name=name,
    )


def navsat_reading(msg: Any, stamp_s: float) -> NavSatReading:
    """The fields of a ``sensor_msgs/NavSatFix`` (status checked by the converter)."""
    return NavSatReading(
        stamp_s=stamp_s,
        latitude_deg=float(msg.latitude),
        longitude_deg=float(msg.longitude),
        altitude_m=float(msg.altitude),
        status=int(msg.status.status),
        position_covariance=_values(msg.position_covariance),
        covariance_type=int(msg.position_covariance_type),
    )


def fix_velocity_reading(msg: Any, stamp_s: float) -> EnuVelocityReading:
    """The fields of a GNSS ``geometry_msgs/TwistWithCovarianceStamped`` (ENU at the vehicle).

    Raises
    ------
    StateError
        If the velocity is not finite.
    """
    return EnuVelocityReading(
        stamp_s=stamp_s,
        velocity_enu_m_s=_xyz(msg.twist.twist.linear),
        covariance=_values(msg.twist.covariance),
    )


def imu_reading(msg: Any, stamp_s: float) -> ImuReading:
    """The fields of a ``sensor_msgs/Imu`` the state uses (not the linear acceleration)."""
    return ImuReading(
        stamp_s=stamp_s,
        orientation_xyzw=_xyzw(msg.orientation),
        orientation_covariance=_values(msg.orientation_covariance),
        angular_velocity_rad_s=_xyz(msg.angular_velocity),
        angular_velocity_covariance=_values(msg.angular_velocity_covariance),
    )
