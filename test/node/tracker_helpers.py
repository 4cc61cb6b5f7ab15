"""Helpers of the node tests of the trackers' inputs (``state.source`` odometry and gnss).

Not a test module and no fixtures. The messages are built from a :class:`~node_helpers.Flight`
state at a stamp, as a tracker would publish it: an Odometry with its twist in the body frame
(REP-105), or a NavSatFix, a fix velocity and an IMU sample
(:func:`tumble_ros.forecast.state_sources.gnss_readings`, the converter's inverse).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped
from lifecycle_msgs.msg import Transition
from nav_msgs.msg import Odometry
from node_helpers import BODY, ORIGIN, WORLD, Flight, latest_diagnostic, stamp_msg, until
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Header

from tumble_ros.forecast.simulated_tracker import covariance_6x6, gnss_readings, world_to_body

#: The probe's publishers of the tracker topics: reliable, deep (as the probe's pose publisher).
_PUB_DEPTH = 100


class TrackerPublishers:
    """Publishers of ``vehicle/odom``, ``vehicle/fix``, ``vehicle/fix_velocity`` and
    ``vehicle/imu`` on a probe's node."""

    def __init__(self, probe: Any) -> None:
        # reliable: the node's best-effort subscriptions (node.qos.STATE_QOS) match it
        qos = QoSProfile(depth=_PUB_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        node = probe.node
        self.odom = node.create_publisher(Odometry, "vehicle/odom", qos)
        self.fix = node.create_publisher(NavSatFix, "vehicle/fix", qos)
        self.fix_velocity = node.create_publisher(
            TwistWithCovarianceStamped, "vehicle/fix_velocity", qos
        )
        self.imu = node.create_publisher(Imu, "vehicle/imu", qos)


def _xyz(target: Any, values: Sequence[float]) -> None:
    target.x, target.y, target.z = map(float, values)


def odometry_msg(
    flight: Flight,
    stamp_ns: int,
    position_covariance: np.ndarray | None = None,
    velocity_covariance: np.ndarray | None = None,
    body_twist: bool = True,
) -> Odometry:
    """The flight's state as ``nav_msgs/Odometry``: pose in the world frame, twist (linear and
    angular) in the body frame (REP-105), or in the world frame with ``body_twist`` False.

    The covariances (3x3, world axes for the position; the twist's frame for the velocity) go
    into the translational blocks; None leaves them zero (unknown).
    """
    msg = Odometry()
    msg.header = Header(stamp=stamp_msg(stamp_ns), frame_id=WORLD)
    msg.child_frame_id = BODY if body_twist else WORLD
    _xyz(msg.pose.pose.position, flight.position(stamp_ns))
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = map(float, flight.quaternion)
    linear, angular = flight.velocity, flight.omega
    if body_twist:
        linear = world_to_body(flight.quaternion, linear)
        angular = world_to_body(flight.quaternion, angular)
    _xyz(msg.twist.twist.linear, linear)
    _xyz(msg.twist.twist.angular, angular)
    msg.pose.covariance = covariance_6x6(position_covariance)
    msg.twist.covariance = covariance_6x6(velocity_covariance)
    return msg


def gnss_msgs(
    flight: Flight,
    stamp_ns: int,
    position_covariance: np.ndarray | None = None,
    velocity_covariance: np.ndarray | None = None,
    orientation_covariance: Sequence[float] | None = None,
    status: int = NavSatStatus.STATUS_FIX,
) -> tuple[NavSatFix, TwistWithCovarianceStamped, Imu]:
    """The flight's state as a GNSS receiver and an IMU publish it, all three at ``stamp_ns``.

    Covariances in world axes (rotated into the ENU axes at the vehicle, as a receiver gives
    them); ``orientation_covariance`` is the IMU's 9 values as sent (zeros by default: unknown,
    the orientation still used).
    """
    readings = gnss_readings(
        stamp_ns * 1e-9,
        flight.position(stamp_ns),
        flight.velocity,
        flight.quaternion,
        flight.omega,
        ORIGIN,
        position_covariance_m2=position_covariance,
        velocity_covariance_m2_s2=velocity_covariance,
    )
    header = Header(stamp=stamp_msg(stamp_ns), frame_id=BODY)
    fix = NavSatFix(header=header)
    fix.status = NavSatStatus(status=status, service=NavSatStatus.SERVICE_GPS)
    fix.latitude = readings.fix.latitude_deg
    fix.longitude = readings.fix.longitude_deg
    fix.altitude = readings.fix.altitude_m
    fix.position_covariance = [float(v) for v in readings.fix.position_covariance]
    fix.position_covariance_type = int(readings.fix.covariance_type)
    velocity = TwistWithCovarianceStamped(header=header)
    _xyz(velocity.twist.twist.linear, readings.velocity.velocity_enu_m_s)
    velocity.twist.covariance = [float(v) for v in readings.velocity.covariance]
    imu = Imu(header=header)
    o = imu.orientation
    o.x, o.y, o.z, o.w = map(float, readings.imu.orientation_xyzw)
    imu.orientation_covariance = [float(v) for v in (orientation_covariance or [0.0] * 9)]
    _xyz(imu.angular_velocity, readings.imu.angular_velocity_rad_s)
    imu.angular_velocity_covariance = [0.0] * 9
    imu.linear_acceleration_covariance = [-1.0] + [0.0] * 8  # not given
    return fix, velocity, imu


def source_in_use(probe: Any) -> str:
    """``state_source`` of the predictor's diagnostics (the input its subscriptions are for)."""
    return latest_diagnostic(probe)["state_source"]


def use_source(probe: Any, source: str) -> None:
    """Make the predictor take ``source``: set ``state.source`` and configure it again
    (deactivate, cleanup, configure, activate), as the README says a new source takes effect."""
    if source_in_use(probe) == source:
        return
    (result,) = probe.set_parameters([Parameter("state.source", value=source)])
    assert result.successful, result.reason
    for transition in (
        Transition.TRANSITION_DEACTIVATE,
        Transition.TRANSITION_CLEANUP,
        Transition.TRANSITION_CONFIGURE,
        Transition.TRANSITION_ACTIVATE,
    ):
        assert probe.change_state(transition), f"transition {transition} refused"
    until(
        lambda: probe.wait_diagnostic(lambda *_: True)[2]["state_source"] == source,
        20.0,
        f"state_source {source} in the diagnostics",
    )
