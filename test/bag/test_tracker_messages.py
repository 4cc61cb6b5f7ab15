"""Tracker messages to state samples: the same state as Pose + Twist, as Odometry and as GNSS.

The acceptance of the node's three state sources, at the converter level: one flight sent as
PoseStamped + TwistStamped, as Odometry (body-frame twist, REP-105) and as NavSatFix +
fix_velocity + Imu gives the same VehicleState at every instant, within 1e-6 m (Odometry: the
position is passed through; the velocity is rotated to the body frame and back, a few 1e-16
relative) and within 0.01 m (GNSS: the geodetic round trip; it comes out well under 1e-6 m).
The messages are rclpy's, built as a tracker would publish them; the same functions read the
rosbags objects a bag decodes to (last test).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")  # the messages are rclpy's (CI requires ROS: test/conftest.py)

from geometry_msgs.msg import PoseStamped, TwistStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from tumble_ros.bag import tracker_messages as tracker_inputs
from tumble_ros.bag.io import new_typestore
from tumble_ros.forecast.covariance import select_state_covariance
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.gnss_converter import GnssStateConverter
from tumble_ros.forecast.planar_state import StateError, VehicleState, quaternion_to_matrix
from tumble_ros.forecast.simulated_tracker import (
    GnssReadings,
    covariance_6x6,
    gnss_readings,
    world_to_body,
)
from tumble_ros.forecast.state_history import StateHistory
from tumble_ros.forecast.state_sources import Converted
from tumble_ros.node import conversions

ORIGIN = GeodeticOrigin(5.2394, -52.7685, 0.0)
WORLD, BODY = "map", "base_link"
START_NS = 1_700_000_000 * 10**9
P0 = np.array([90e3, -20e3, 45e3])
VELOCITY = np.array([1800.0, -300.0, 600.0])
OMEGA_WORLD = np.array([0.0, -0.04, 0.003])
Q0 = Rotation.from_euler("zyx", [-10.0, -35.0, 2.0], degrees=True)
POSITION_COV = np.diag([400.0, 400.0, 900.0])
VELOCITY_COV = np.diag([1.0, 1.0, 4.0])
MAX_AGE_S = 1.0
TIMES_S = [0.02 * k for k in range(30)]  # 50 Hz


def truth(t_s: float) -> VehicleState:
    attitude = Rotation.from_rotvec(OMEGA_WORLD * t_s) * Q0
    return VehicleState(t_s, P0 + VELOCITY * t_s, VELOCITY, attitude.as_quat(), OMEGA_WORLD)


def stamp(t_s: float):
    return conversions.nanoseconds_to_time(START_NS + round(t_s * 1e9))


def set_xyz(target, values) -> None:
    target.x, target.y, target.z = (float(v) for v in values)


def set_xyzw(target, values) -> None:
    target.x, target.y, target.z, target.w = (float(v) for v in values)


def pose_twist_messages(t_s: float) -> tuple[PoseStamped, TwistStamped]:
    s = truth(t_s)
    pose, twist = PoseStamped(), TwistStamped()
    pose.header.stamp = twist.header.stamp = stamp(t_s)
    pose.header.frame_id = twist.header.frame_id = WORLD
    set_xyz(pose.pose.position, s.position_m)
    set_xyzw(pose.pose.orientation, s.orientation_xyzw)
    set_xyz(twist.twist.linear, s.velocity_m_s)
    set_xyz(twist.twist.angular, s.angular_velocity_rad_s)
    return pose, twist


def odometry_message(t_s: float, pose_cov=None) -> Odometry:
    s = truth(t_s)
    msg = Odometry()
    msg.header.stamp = stamp(t_s)
    msg.header.frame_id, msg.child_frame_id = WORLD, BODY
    set_xyz(msg.pose.pose.position, s.position_m)
    set_xyzw(msg.pose.pose.orientation, s.orientation_xyzw)
    msg.pose.covariance = covariance_6x6(POSITION_COV if pose_cov is None else pose_cov)
    to_body = quaternion_to_matrix(s.orientation_xyzw).T
    set_xyz(msg.twist.twist.linear, world_to_body(s.orientation_xyzw, s.velocity_m_s))
    set_xyz(msg.twist.twist.angular, world_to_body(s.orientation_xyzw, s.angular_velocity_rad_s))
    msg.twist.covariance = covariance_6x6(to_body @ VELOCITY_COV @ to_body.T)
    return msg


def gnss_messages(t_s: float) -> tuple[NavSatFix, TwistWithCovarianceStamped, Imu]:
    s = truth(t_s)
    r: GnssReadings = gnss_readings(
        t_s,
        s.position_m,
        s.velocity_m_s,
        s.orientation_xyzw,
        s.angular_velocity_rad_s,
        ORIGIN,
        position_covariance_m2=POSITION_COV,
        velocity_covariance_m2_s2=VELOCITY_COV,
        orientation_covariance_rad2=1e-6 * np.eye(3),
        rate_covariance_rad2_s2=1e-8 * np.eye(3),
    )
    fix = NavSatFix()
    fix.header.stamp, fix.header.frame_id = stamp(t_s), BODY
    fix.status.status, fix.status.service = NavSatStatus.STATUS_FIX, NavSatStatus.SERVICE_GPS
    fix.latitude, fix.longitude, fix.altitude = (
        r.fix.latitude_deg,
        r.fix.longitude_deg,
        r.fix.altitude_m,
    )
    fix.position_covariance = r.fix.position_covariance.tolist()
    fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
    velocity = TwistWithCovarianceStamped()
    velocity.header.stamp, velocity.header.frame_id = stamp(t_s), BODY
    set_xyz(velocity.twist.twist.linear, r.velocity.velocity_enu_m_s)
    velocity.twist.covariance = r.velocity.covariance.tolist()
    imu = Imu()
    imu.header.stamp, imu.header.frame_id = stamp(t_s), BODY
    set_xyzw(imu.orientation, r.imu.orientation_xyzw)
    imu.orientation_covariance = r.imu.orientation_covariance.tolist()
    set_xyz(imu.angular_velocity, r.imu.angular_velocity_rad_s)
    imu.angular_velocity_covariance = r.imu.angular_velocity_covariance.tolist()
    imu.linear_acceleration_covariance = [-1.0] + [0.0] * 8  # no acceleration estimate
    return fix, velocity, imu


def stamp_s(msg) -> float:
    return conversions.sample_stamp_s(msg.header.stamp)


def feed(history: StateHistory, converted: Converted) -> None:
    for pose in converted.poses:
        history.add_pose(pose)
    for twist in converted.twists:
        history.add_twist(twist)


@pytest.fixture(scope="module")
def histories() -> dict[str, StateHistory]:
    """The flight through each source's conversion into a state history."""
    pose_twist, odometry, gnss = (StateHistory(MAX_AGE_S) for _ in range(3))
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    for t in TIMES_S:
        pose, twist = pose_twist_messages(t)
        pose_twist.add_pose(conversions.pose_sample(pose))
        pose_twist.add_twist(conversions.twist_sample(twist, in_body_frame=False))
        odom = odometry_message(t)
        converted = tracker_inputs.odometry(odom, stamp_s(odom), WORLD, BODY)
        assert converted.notes == ()
        feed(odometry, converted)
        fix, velocity, imu = gnss_messages(t)
        for result in (
            converter.add_fix(tracker_inputs.navsat_reading(fix, stamp_s(fix))),
            converter.add_fix_velocity(
                tracker_inputs.fix_velocity_reading(velocity, stamp_s(velocity))
            ),
            converter.add_imu(tracker_inputs.imu_reading(imu, stamp_s(imu))),
        ):
            assert result.notes == ()
            feed(gnss, result)
    assert converter.waiting == 0
    return {"pose_twist": pose_twist, "odometry": odometry, "gnss": gnss}


@pytest.mark.parametrize(("source", "position_atol"), [("odometry", 1e-6), ("gnss", 0.01)])
@pytest.mark.parametrize("t_s", [0.1, 0.13, 0.59, 0.9])  # sample, interpolated, propagated x2
def test_each_source_gives_the_state_of_pose_and_twist(
    histories: dict[str, StateHistory], source: str, position_atol: float, t_s: float
) -> None:
    at = conversions.nanoseconds_to_seconds(START_NS + round(t_s * 1e9))
    want, got = histories["pose_twist"].lookup(at), histories[source].lookup(at)
    assert got.method == want.method and got.stamp_s == want.stamp_s
    np.testing.assert_allclose(
        got.state.position_m, want.state.position_m, rtol=0, atol=position_atol
    )
    # in fact far closer than the acceptance figures
    np.testing.assert_allclose(got.state.position_m, want.state.position_m, rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.state.velocity_m_s, want.state.velocity_m_s, atol=1e-9)
    np.testing.assert_allclose(
        quaternion_to_matrix(got.state.orientation_xyzw),
        quaternion_to_matrix(want.state.orientation_xyzw),
        atol=1e-9,
    )
    np.testing.assert_allclose(
        got.state.angular_velocity_rad_s, want.state.angular_velocity_rad_s, atol=1e-12
    )
    # Pose + Twist carries no covariance: the parameters; the others carry the tracker's
    assert want.position_covariance_m2 is None
    chosen = select_state_covariance(
        "auto", got.position_covariance_m2, got.velocity_covariance_m2_s2, got.covariance_notes
    )
    assert chosen.source == "message"
    grown = POSITION_COV
    if got.method == "propagated":
        dt = at - got.pose_stamps_s[0]
        grown = POSITION_COV + dt * dt * VELOCITY_COV
    np.testing.assert_allclose(chosen.position_m2, grown, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(chosen.velocity_m2_s2, VELOCITY_COV, rtol=1e-9, atol=1e-9)


def test_odometry_frames_follow_rep_105() -> None:
    msg = odometry_message(0.0)
    assert tracker_inputs.odometry_frames(msg, WORLD, BODY) is True
    msg.child_frame_id = WORLD
    assert tracker_inputs.odometry_frames(msg, WORLD, BODY) is False
    msg.child_frame_id = "imu_link"
    with pytest.raises(StateError, match="child_frame_id"):
        tracker_inputs.odometry(msg, 1.0, WORLD, BODY)
    msg.child_frame_id, msg.header.frame_id = BODY, "odom"
    with pytest.raises(StateError, match="expected the world frame 'map'"):
        tracker_inputs.odometry(msg, 1.0, WORLD, BODY)


def test_odometry_bad_covariance_is_a_note_and_the_state_flows() -> None:
    msg = odometry_message(0.0, pose_cov=np.diag([1.0, math.nan, 1.0]))
    converted = tracker_inputs.odometry(msg, stamp_s(msg), WORLD, BODY)
    assert len(converted.poses) == 1 and converted.poses[0].position_covariance_m2 is None
    (note,) = converted.notes
    assert "vehicle/odom pose covariance" in note and "not finite" in note


def test_the_readers_take_rosbags_objects_too() -> None:
    typestore = new_typestore()

    from rclpy.serialization import serialize_message

    fix, velocity, imu = gnss_messages(0.3)
    odom = odometry_message(0.3)
    for msg, msgtype, read in (
        (fix, "sensor_msgs/msg/NavSatFix", tracker_inputs.navsat_reading),
        (
            velocity,
            "geometry_msgs/msg/TwistWithCovarianceStamped",
            tracker_inputs.fix_velocity_reading,
        ),
        (imu, "sensor_msgs/msg/Imu", tracker_inputs.imu_reading),
    ):
        decoded = typestore.deserialize_cdr(serialize_message(msg), msgtype)
        from_rclpy, from_bag = read(msg, 1.0), read(decoded, 1.0)
        for name in from_rclpy.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(from_bag, name), getattr(from_rclpy, name))
    decoded = typestore.deserialize_cdr(serialize_message(odom), "nav_msgs/msg/Odometry")
    a = tracker_inputs.odometry(odom, 1.0, WORLD, BODY)
    b = tracker_inputs.odometry(decoded, 1.0, WORLD, BODY)
    np.testing.assert_array_equal(a.poses[0].position_m, b.poses[0].position_m)
    np.testing.assert_array_equal(a.twists[0].linear_m_s, b.twists[0].linear_m_s)
    np.testing.assert_array_equal(
        a.twists[0].linear_covariance_m2_s2, b.twists[0].linear_covariance_m2_s2
    )
