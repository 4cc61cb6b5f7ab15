"""The vehicle state from Odometry and from GNSS + IMU, against the same state as Pose + Twist.

The flight: a straight line 150-180 km downrange and 60 km up (the local ENU axes there are
about 1.5 deg from the world's), the body turning at a constant rate about a fixed world axis.

Tolerances. Odometry: the body-frame twist is the world twist rotated twice (a few 1e-16
relative per rotation), so 1e-9 m/s on 3 km/s and 1e-6 m (the acceptance figure) on positions,
which are passed through untouched. GNSS: the position makes the geodetic round trip world ->
WGS-84 -> world (Bowring's latitude, sub-micrometre at 60 km up); 0.01 m is the acceptance
figure, and the round trip is held to 1e-6 m here. The attitude between IMU samples is a slerp of
a rotation that is not quite of constant rate (the local axes turn as the vehicle moves): 1e-9.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tumble_ros.forecast.covariance import select_state_covariance
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.gnss_converter import GnssStateConverter
from tumble_ros.forecast.gnss_readings import (
    EnuVelocityReading,
    ImuReading,
    NavSatReading,
    fix_position,
    geodetic_to_world,
    world_to_geodetic,
)
from tumble_ros.forecast.planar_state import StateError, VehicleState, quaternion_to_matrix
from tumble_ros.forecast.simulated_tracker import covariance_6x6, gnss_readings, world_to_body
from tumble_ros.forecast.state_history import PoseSample, StateHistory, TwistSample
from tumble_ros.forecast.state_sources import Converted, odometry_samples

ORIGIN = GeodeticOrigin(5.2394, -52.7685, 12.0)
START_S = 1_700_000_000.0
P0 = np.array([150e3, 40e3, 60e3])
VELOCITY = np.array([2500.0, 700.0, 300.0])
OMEGA_WORLD = np.array([0.02, -0.05, 0.01])
Q0 = Rotation.from_euler("zyx", [15.0, -50.0, 5.0], degrees=True)
POSITION_COV = np.array([[400.0, 30.0, 0.0], [30.0, 100.0, -10.0], [0.0, -10.0, 900.0]])
VELOCITY_COV = np.array([[4.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.0, 9.0]])
MAX_AGE_S = 1.0


def truth(t_s: float) -> VehicleState:
    """The state t_s seconds after START_S."""
    attitude = Rotation.from_rotvec(OMEGA_WORLD * t_s) * Q0
    return VehicleState(
        START_S + t_s, P0 + VELOCITY * t_s, VELOCITY, attitude.as_quat(), OMEGA_WORLD
    )


def pose_twist_history(times: list[float]) -> StateHistory:
    history = StateHistory(MAX_AGE_S)
    for t in times:
        s = truth(t)
        history.add_pose(PoseSample(s.stamp_s, s.position_m, s.orientation_xyzw, POSITION_COV))
        history.add_twist(
            TwistSample(
                s.stamp_s,
                s.velocity_m_s,
                s.angular_velocity_rad_s,
                linear_covariance_m2_s2=VELOCITY_COV,
            )
        )
    return history


def feed(history: StateHistory, converted: Converted) -> None:
    for pose in converted.poses:
        history.add_pose(pose)
    for twist in converted.twists:
        history.add_twist(twist)


def same_attitude(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    np.testing.assert_allclose(quaternion_to_matrix(a), quaternion_to_matrix(b), atol=atol)


def assert_same_state(a: VehicleState, b: VehicleState, position_atol: float) -> None:
    assert a.stamp_s == b.stamp_s
    np.testing.assert_allclose(a.position_m, b.position_m, rtol=0, atol=position_atol)
    np.testing.assert_allclose(a.velocity_m_s, b.velocity_m_s, rtol=0, atol=1e-9)
    same_attitude(a.orientation_xyzw, b.orientation_xyzw, atol=1e-9)
    np.testing.assert_allclose(a.angular_velocity_rad_s, b.angular_velocity_rad_s, atol=1e-12)


# -- odometry -------------------------------------------------------------------------------


def odometry(t_s: float, pose_cov: list[float] | None = None, twist_cov=None) -> Converted:
    s = truth(t_s)
    body_cov = Rotation.from_quat(s.orientation_xyzw).inv().as_matrix()
    return odometry_samples(
        s.stamp_s,
        s.position_m,
        s.orientation_xyzw,
        covariance_6x6(POSITION_COV, 1e-4 * np.eye(3)) if pose_cov is None else pose_cov,
        world_to_body(s.orientation_xyzw, s.velocity_m_s),
        world_to_body(s.orientation_xyzw, s.angular_velocity_rad_s),
        covariance_6x6(body_cov @ VELOCITY_COV @ body_cov.T) if twist_cov is None else twist_cov,
        twist_in_body_frame=True,
    )


def test_odometry_gives_the_state_of_pose_and_twist() -> None:
    times = [0.0, 0.1, 0.2, 0.3]
    reference = pose_twist_history(times)
    history = StateHistory(MAX_AGE_S)
    for t in times:
        converted = odometry(t)
        assert converted.notes == ()
        feed(history, converted)
    for t in (0.1, 0.15, 0.45):  # a sample, interpolated, propagated
        want, got = reference.lookup(START_S + t), history.lookup(START_S + t)
        assert got.method == want.method and got.twist_in_body_frame
        assert_same_state(got.state, want.state, position_atol=1e-6)
        np.testing.assert_allclose(
            got.position_covariance_m2, want.position_covariance_m2, rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(
            got.velocity_covariance_m2_s2, want.velocity_covariance_m2_s2, rtol=1e-12, atol=1e-12
        )


@pytest.mark.parametrize(
    ("block", "expected"),
    [
        (np.full((3, 3), np.nan), "not finite"),
        (np.diag([1.0, -4.0, 1.0]), "negative variance"),
        (POSITION_COV + np.triu(np.full((3, 3), 5.0), 1), "not symmetric"),
        (np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "positive semi-definite"),
    ],
    ids=["nan", "negative-diagonal", "asymmetric", "not-psd"],
)
def test_odometry_bad_covariance_is_noted_and_falls_back(block: np.ndarray, expected: str) -> None:
    converted = odometry(0.0, pose_cov=covariance_6x6(block))
    (note,) = converted.notes
    assert expected in note and "vehicle/odom pose covariance" in note
    (pose,) = converted.poses
    assert pose.position_covariance_m2 is None and pose.covariance_note == note
    history = StateHistory(MAX_AGE_S)
    feed(history, converted)
    found = history.lookup(START_S)
    chosen = select_state_covariance(
        "auto",
        found.position_covariance_m2,
        found.velocity_covariance_m2_s2,
        found.covariance_notes,
    )
    assert chosen.position_source == "parameters" and chosen.velocity_source == "message"
    assert expected in chosen.reason
    # the state itself is the same as with a good covariance
    assert_same_state(found.state, pose_twist_history([0.0]).lookup(START_S).state, 1e-6)


def test_odometry_zero_covariance_is_unknown_not_a_diagnostic() -> None:
    converted = odometry(0.0, pose_cov=[0.0] * 36, twist_cov=[0.0] * 36)
    assert converted.notes == ()
    history = StateHistory(MAX_AGE_S)
    feed(history, converted)
    found = history.lookup(START_S)
    chosen = select_state_covariance(
        "auto",
        found.position_covariance_m2,
        found.velocity_covariance_m2_s2,
        found.covariance_notes,
    )
    assert chosen.source == "parameters" and "all zeros" in chosen.reason


def test_odometry_world_frame_twist() -> None:
    s = truth(0.0)
    converted = odometry_samples(
        s.stamp_s,
        s.position_m,
        s.orientation_xyzw,
        [0.0] * 36,
        s.velocity_m_s,
        s.angular_velocity_rad_s,
        [0.0] * 36,
        twist_in_body_frame=False,
    )
    np.testing.assert_array_equal(converted.twists[0].linear_m_s, VELOCITY)
    assert not converted.twists[0].in_body_frame


def test_odometry_notes_a_quaternion_that_is_not_unit() -> None:
    s = truth(0.0)
    converted = odometry_samples(
        s.stamp_s,
        s.position_m,
        2.0 * s.orientation_xyzw,
        [0.0] * 36,
        VELOCITY,
        OMEGA_WORLD,
        [0.0] * 36,
    )
    assert converted.notes == ("vehicle/odom orientation is not a unit quaternion: normalised",)


def test_odometry_non_finite_state_is_refused() -> None:
    with pytest.raises(StateError):
        odometry_samples(
            0.0, [math.nan, 0, 0], [0, 0, 0, 1], [0.0] * 36, [0, 0, 0], [0, 0, 0], [0.0] * 36
        )


# -- GNSS ----------------------------------------------------------------------------------


def readings(t_s: float, *, covariance: bool = True):
    s = truth(t_s)
    return gnss_readings(
        s.stamp_s,
        s.position_m,
        s.velocity_m_s,
        s.orientation_xyzw,
        s.angular_velocity_rad_s,
        ORIGIN,
        position_covariance_m2=POSITION_COV if covariance else None,
        velocity_covariance_m2_s2=VELOCITY_COV if covariance else None,
        orientation_covariance_rad2=1e-6 * np.eye(3),
        rate_covariance_rad2_s2=1e-8 * np.eye(3),
    )


def test_geodetic_round_trip_of_a_far_point() -> None:
    latitude, longitude, height = world_to_geodetic(P0, ORIGIN)
    assert height > 60e3  # the Earth curves away below the tangent plane
    np.testing.assert_allclose(
        geodetic_to_world(latitude, longitude, height, ORIGIN), P0, rtol=0, atol=1e-6
    )


def test_gnss_gives_the_state_of_pose_and_twist() -> None:
    times = [round(0.1 * k, 1) for k in range(6)]
    reference = pose_twist_history(times)
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    history = StateHistory(MAX_AGE_S)
    for t in times:
        r = readings(t)
        for converted in (
            converter.add_fix(r.fix),
            converter.add_fix_velocity(r.velocity),
            converter.add_imu(r.imu),
        ):
            assert converted.notes == ()
            feed(history, converted)
    assert converter.waiting == 0  # every IMU sample shares its fix's stamp: nothing waits
    for t in (0.2, 0.25, 0.7):
        want, got = reference.lookup(START_S + t), history.lookup(START_S + t)
        assert got.method == want.method
        assert_same_state(got.state, want.state, position_atol=1e-6)
        np.testing.assert_allclose(
            got.position_covariance_m2, want.position_covariance_m2, rtol=1e-9, atol=1e-9
        )
        np.testing.assert_allclose(
            got.velocity_covariance_m2_s2, want.velocity_covariance_m2_s2, rtol=1e-9, atol=1e-9
        )


def test_the_imu_is_interpolated_to_the_fix_stamp() -> None:
    # GNSS at 10 Hz, the IMU at 100 Hz offset by 3 ms: no IMU sample at a fix's stamp
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    history = StateHistory(MAX_AGE_S)
    events = []
    for k in range(10):
        events.append((0.1 * k, "gnss"))
    for k in range(101):
        events.append((0.003 + 0.01 * k, "imu"))
    for t, kind in sorted(events):
        r = readings(t)
        if kind == "gnss":
            feed(history, converter.add_fix(r.fix))
            feed(history, converter.add_fix_velocity(r.velocity))
        else:
            feed(history, converter.add_imu(r.imu))
    feed(history, converter.flush())
    assert converter.given_up == 0 and converter.waiting == 0
    # the first fix (t = 0) is before the first IMU sample: held from that sample (3 ms later)
    for t in (0.3, 0.5, 0.9):
        got = history.lookup(START_S + t)
        assert got.method == "sample"
        assert_same_state(got.state, truth(t), position_atol=1e-6)


def test_streams_in_any_order_give_the_same_samples() -> None:
    events = []
    for k in range(20):
        t = 0.05 * k
        events += [(t, "fix"), (t, "velocity"), (t + 0.004, "imu"), (t + 0.029, "imu")]

    def run(order: list[tuple[float, str]]) -> dict[float, tuple]:
        converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
        poses, twists = {}, {}
        for t, kind in order:
            r = readings(t)
            if kind == "fix":
                converted = converter.add_fix(r.fix)
            elif kind == "velocity":
                converted = converter.add_fix_velocity(r.velocity)
            else:
                converted = converter.add_imu(r.imu)
            poses.update({p.stamp_s: p for p in converted.poses})
            twists.update({w.stamp_s: w for w in converted.twists})
        flushed = converter.flush()
        poses.update({p.stamp_s: p for p in flushed.poses})
        twists.update({w.stamp_s: w for w in flushed.twists})
        return {stamp: (poses[stamp], twists[stamp]) for stamp in poses}

    in_order = run(sorted(events))
    rng = random.Random(5)
    shuffled = sorted(events)
    # delivery out of order by up to 0.2 s (blocks of 16 events shuffled within)
    for start in range(0, len(shuffled), 16):
        block = shuffled[start : start + 16]
        rng.shuffle(block)
        shuffled[start : start + 16] = block
    assert shuffled != sorted(events)
    out_of_order = run(shuffled)
    assert sorted(out_of_order) == sorted(in_order) and len(in_order) == 20
    for stamp, (pose, twist) in in_order.items():
        other_pose, other_twist = out_of_order[stamp]
        np.testing.assert_array_equal(pose.position_m, other_pose.position_m)
        same_attitude(pose.orientation_xyzw, other_pose.orientation_xyzw, atol=1e-9)
        np.testing.assert_allclose(twist.linear_m_s, other_twist.linear_m_s, atol=1e-9)
        np.testing.assert_allclose(twist.angular_rad_s, other_twist.angular_rad_s, atol=1e-12)


def test_a_fix_without_a_fix_status_is_noted_and_not_used() -> None:
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    r = readings(0.0)
    for status in (-1, -2):
        bad = NavSatReading(
            r.fix.stamp_s,
            r.fix.latitude_deg,
            r.fix.longitude_deg,
            r.fix.altitude_m,
            status,
            r.fix.position_covariance,
            r.fix.covariance_type,
        )
        converted = converter.add_fix(bad)
        assert converted.poses == () and converter.waiting == 0
        (note,) = converted.notes
        assert f"status {status} is below STATUS_FIX: not used" in note
    assert converter.fixes_not_used == 2


def test_imu_orientation_rule() -> None:
    r = readings(0.0)

    def with_covariance(values: list[float]) -> ImuReading:
        return ImuReading(
            r.imu.stamp_s,
            r.imu.orientation_xyzw,
            values,
            r.imu.angular_velocity_rad_s,
            r.imu.angular_velocity_covariance,
        )

    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    converter.add_fix(r.fix)
    refused = converter.add_imu(with_covariance([-1.0] + [0.0] * 8))
    assert refused.poses == () and "orientation refused" in refused.notes[0]
    assert "-1 (no estimate)" in refused.notes[0]
    nan = converter.add_imu(with_covariance([math.nan] * 9))
    assert nan.poses == () and "not finite" in nan.notes[0]
    assert converter.imu_refused == 2 and converter.waiting == 1
    # all zeros: the covariance is unknown, the orientation is data: used
    used = converter.add_imu(with_covariance([0.0] * 9))
    assert used.notes == () and len(used.poses) == 1


def test_a_fix_with_no_imu_is_given_up_once_every_stream_has_moved_on() -> None:
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    assert converter.add_fix(readings(0.0).fix).poses == ()
    assert converter.add_fix(readings(0.5).fix).notes == ()  # still within max_age_s
    converted = converter.add_fix(readings(1.2).fix)
    (note,) = converted.notes
    assert "no IMU sample within state.max_age_s = 1 s" in note
    assert converter.given_up == 1 and converter.waiting == 2


def test_a_velocity_waits_for_a_fix_to_place_it() -> None:
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    r = readings(0.0)
    assert converter.add_fix_velocity(r.velocity).twists == ()
    assert converter.add_imu(r.imu).twists == ()  # the IMU is there, the axes are not
    converted = converter.add_fix(r.fix)
    assert len(converted.poses) == 1 and len(converted.twists) == 1
    np.testing.assert_allclose(converted.twists[0].linear_m_s, VELOCITY, atol=1e-9)


def test_bad_gnss_covariances_are_noted_and_the_state_still_flows() -> None:
    r = readings(0.0)
    fix = NavSatReading(
        r.fix.stamp_s,
        r.fix.latitude_deg,
        r.fix.longitude_deg,
        r.fix.altitude_m,
        0,
        np.diag([1.0, -1.0, 1.0]).reshape(9),
        3,
    )
    velocity = EnuVelocityReading(
        r.velocity.stamp_s, r.velocity.velocity_enu_m_s, np.full(36, np.nan)
    )
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    notes = converter.add_fix(fix).notes + converter.add_fix_velocity(velocity).notes
    assert "negative variance" in notes[0] and "vehicle/fix" in notes[0]
    assert "not finite" in notes[1] and "vehicle/fix_velocity" in notes[1]
    converted = converter.add_imu(r.imu)
    assert converted.poses[0].position_covariance_m2 is None
    assert converted.twists[0].linear_covariance_m2_s2 is None
    unknown = readings(0.0, covariance=False)
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    converter.add_fix(unknown.fix)
    converter.add_fix_velocity(unknown.velocity)
    (pose,) = converter.add_imu(unknown.imu).poses
    assert "COVARIANCE_TYPE_UNKNOWN" in (pose.covariance_note or "")


def test_a_fix_without_altitude_is_refused() -> None:
    r = readings(0.0)
    fix = NavSatReading(
        r.fix.stamp_s,
        r.fix.latitude_deg,
        r.fix.longitude_deg,
        math.nan,
        0,
        r.fix.position_covariance,
        3,
    )
    with pytest.raises(StateError, match="altitude"):
        fix_position(fix, ORIGIN)


def test_a_clock_jump_restarts_the_converter() -> None:
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    r = readings(0.0)
    converter.add_fix(r.fix)
    converter.add_fix_velocity(r.velocity)
    converter.add_imu(r.imu)
    later = readings(100.0)
    held = converter.add_fix(later.fix)
    assert held.poses == () and "held back" in held.notes[0]
    restarted = converter.add_imu(later.imu)
    assert "the clock jumped" in restarted.notes[0] and converter.clock_resets == 1
    assert len(restarted.poses) == 1
    assert_same_state(_state_of(restarted.poses[0], later), truth(100.0), position_atol=1e-6)


def _state_of(pose: PoseSample, r) -> VehicleState:
    s = truth(round(pose.stamp_s - START_S, 6))
    return VehicleState(
        pose.stamp_s,
        pose.position_m,
        s.velocity_m_s,
        pose.orientation_xyzw,
        s.angular_velocity_rad_s,
    )


def test_a_velocity_between_fixes_takes_the_axes_of_the_position_between_them() -> None:
    # Velocities at 0.05 s past the fixes: the ENU axes at the vehicle then are those of the
    # position interpolated between the fixes (on this straight line, the true position). The
    # stamps near 1.7e9 s are float64 to 2.4e-7 s: the interpolated position is off by up to
    # 2.4e-7 / 0.1 of the 260 m step, the axes (1.6e-7 rad per m) by 1e-10 rad: 1e-6 m/s.
    converter = GnssStateConverter(ORIGIN, MAX_AGE_S)
    twists = []
    for k in range(5):
        t = 0.1 * k
        fix_reading, velocity_reading = readings(t), readings(t + 0.05)
        for converted in (
            converter.add_fix(fix_reading.fix),
            converter.add_imu(fix_reading.imu),
            converter.add_fix_velocity(velocity_reading.velocity),
            converter.add_imu(velocity_reading.imu),
        ):
            twists += converted.twists
    twists += converter.flush().twists
    assert [round(w.stamp_s - START_S, 6) for w in twists] == [0.05, 0.15, 0.25, 0.35, 0.45]
    for twist in twists:  # the last is past the last fix: placed by moving on with its velocity
        np.testing.assert_allclose(twist.linear_m_s, VELOCITY, rtol=0, atol=1e-6)
