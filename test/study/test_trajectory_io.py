"""Reading and checking trajectories: CSV tables and rosbag2 bags (tumble_ros.study.trajectory_io)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tumble_ros.bag.io import add_topic, create_bag, new_typestore, ns_to_stamp, write_message
from tumble_ros.forecast.ascent import AscentProfile, AscentTrajectory, simulate_ascent
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import quaternion_from_heading_pitch
from tumble_ros.parameters import default_parameters
from tumble_ros.study.trajectory_io import (
    CSV_COLUMNS,
    TrajectoryError,
    read_bag_trajectory,
    read_csv_trajectory,
    read_trajectory,
    write_csv_trajectory,
)

START_NS = 1_700_000_000_000_000_000


@pytest.fixture(scope="module")
def ascent() -> AscentTrajectory:
    """Ten seconds of the default vehicle's ascent at 10 Hz, pitching over towards the north-east."""
    profile = AscentProfile.from_parameters(
        default_parameters(), pitch_kick_start_s=2.0, azimuth_deg=45.0
    )
    return simulate_ascent(profile, duration_s=10.0, rate_hz=10.0)


def _write_ascent_csv(path: Path, ascent: AscentTrajectory) -> Path:
    return write_csv_trajectory(
        path,
        ascent.time_s,
        ascent.position_m,
        ascent.velocity_m_s,
        ascent.orientation_xyzw,
        ascent.angular_velocity_rad_s,
    )


def _csv_lines(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").splitlines()


def _replace_value(path: Path, line_number: int, column: str, text: str) -> None:
    """Set one cell of a trajectory CSV (1-based file line number)."""
    lines = _csv_lines(path)
    cells = lines[line_number - 1].split(",")
    cells[CSV_COLUMNS.index(column)] = text
    lines[line_number - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------


def test_csv_round_trip_is_exact(tmp_path: Path, ascent: AscentTrajectory) -> None:
    trajectory = read_csv_trajectory(_write_ascent_csv(tmp_path / "a.csv", ascent))
    assert len(trajectory) == ascent.time_s.size
    np.testing.assert_array_equal(trajectory.time_s, ascent.time_s)
    np.testing.assert_array_equal(trajectory.position_m, ascent.position_m)
    np.testing.assert_array_equal(trajectory.velocity_m_s, ascent.velocity_m_s)
    np.testing.assert_array_equal(trajectory.angular_velocity_rad_s, ascent.angular_velocity_rad_s)
    # normalised on reading: unit already, to round-off
    np.testing.assert_allclose(trajectory.orientation_xyzw, ascent.orientation_xyzw, atol=1e-15)
    assert trajectory.labels[0] == "line 2 (data row 1)"


def test_csv_columns_in_any_order_with_spaces_and_extras(tmp_path: Path) -> None:
    path = tmp_path / "shuffled.csv"
    q = quaternion_from_heading_pitch(0.0, math.pi / 2)
    header = ["mass", *reversed(CSV_COLUMNS)]
    rows = []
    for t in (0.0, 1.0, 2.0):
        values = dict(zip(CSV_COLUMNS, [t, 0, 0, 10 * t, 0, 0, 10, *q, 0, 0, 0], strict=True))
        rows.append(["7", *(str(values[name]) for name in reversed(CSV_COLUMNS))])
    text = "# an ascent\n" + ", ".join(header) + "\n" + "\n".join(", ".join(r) for r in rows)
    path.write_text(text + "\n\n", encoding="utf-8")
    trajectory = read_csv_trajectory(path)
    np.testing.assert_array_equal(trajectory.position_m[:, 2], [0.0, 10.0, 20.0])
    assert trajectory.labels == (
        "line 3 (data row 1)",
        "line 4 (data row 2)",
        "line 5 (data row 3)",
    )


def test_csv_start_time_is_kept_and_times_made_relative(tmp_path: Path, ascent) -> None:
    path = tmp_path / "late.csv"
    write_csv_trajectory(
        path,
        ascent.time_s + 100.0,
        ascent.position_m,
        ascent.velocity_m_s,
        ascent.orientation_xyzw,
        ascent.angular_velocity_rad_s,
    )
    trajectory = read_csv_trajectory(path)
    assert trajectory.start_stamp_s == 100.0
    assert trajectory.time_s[0] == 0.0
    np.testing.assert_allclose(trajectory.time_s, ascent.time_s, atol=1e-12)


@pytest.mark.parametrize("text", ["nan", "inf", "", "-inf"])
def test_csv_nan_row_is_refused_naming_the_line(tmp_path: Path, ascent, text: str) -> None:
    path = _write_ascent_csv(tmp_path / "nan.csv", ascent)
    _replace_value(path, 6, "vy", text)
    with pytest.raises(TrajectoryError, match=r"line 6 \(data row 5\).*not a finite number.*vy"):
        read_csv_trajectory(path)


def test_csv_unsorted_times_are_refused_naming_the_line(tmp_path: Path, ascent) -> None:
    path = _write_ascent_csv(tmp_path / "unsorted.csv", ascent)
    _replace_value(path, 9, "t", "0.35")  # line 9 holds t = 0.7: after 0.6 comes 0.35
    with pytest.raises(TrajectoryError, match=r"not increasing at line 9 \(data row 8\)"):
        read_csv_trajectory(path)


def test_csv_repeated_time_counts_as_unsorted(tmp_path: Path, ascent) -> None:
    path = _write_ascent_csv(tmp_path / "repeat.csv", ascent)
    _replace_value(path, 4, "t", repr(float(ascent.time_s[1])))
    with pytest.raises(TrajectoryError, match=r"not increasing at line 4"):
        read_csv_trajectory(path)


def test_csv_gap_is_refused_naming_the_line(tmp_path: Path, ascent) -> None:
    path = _write_ascent_csv(tmp_path / "gap.csv", ascent)
    lines = _csv_lines(path)
    del lines[20:26]  # data rows 20-25 (t = 1.9 .. 2.4 s): a 0.7 s step after 0.1 s steps
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(TrajectoryError, match=r"gap of 0\.7 s before line 21 \(data row 20\)"):
        read_csv_trajectory(path)


def test_csv_step_just_under_the_gap_limit_is_accepted(tmp_path: Path, ascent) -> None:
    path = _write_ascent_csv(tmp_path / "almost.csv", ascent)
    lines = _csv_lines(path)
    del lines[20:24]  # a 0.5 s step: 5 median steps exactly, not more
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert len(read_csv_trajectory(path)) == ascent.time_s.size - 4


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty trajectory"),
        ("# nothing\n\n", "empty trajectory"),
        (",".join(CSV_COLUMNS) + "\n", "empty trajectory"),
        (",".join(CSV_COLUMNS) + "\n" + ",".join(["0"] * 10 + ["1"] + ["0"] * 3) + "\n", "one"),
        ("t,x,y,z\n0,0,0,0\n", "lacks column.*vx"),
    ],
)
def test_csv_without_samples_is_refused(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "empty.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(TrajectoryError, match=message):
        read_csv_trajectory(path)


def test_csv_bad_cells_are_refused_naming_the_line(tmp_path: Path, ascent) -> None:
    path = _write_ascent_csv(tmp_path / "bad.csv", ascent)
    _replace_value(path, 3, "x", "12 m")
    with pytest.raises(TrajectoryError, match=r"line 3 \(data row 2\): x is not a number"):
        read_csv_trajectory(path)
    path = _write_ascent_csv(tmp_path / "short.csv", ascent)
    lines = _csv_lines(path)
    lines[4] = ",".join(lines[4].split(",")[:-1])
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(TrajectoryError, match=r"line 5 \(data row 4\) has 13 fields"):
        read_csv_trajectory(path)


def test_csv_zero_quaternion_is_refused(tmp_path: Path, ascent) -> None:
    path = _write_ascent_csv(tmp_path / "zero_q.csv", ascent)
    for column in ("qx", "qy", "qz", "qw"):
        _replace_value(path, 7, column, "0")
    with pytest.raises(TrajectoryError, match=r"line 7 .*zero attitude quaternion"):
        read_csv_trajectory(path)


def test_unknown_file_type_and_missing_path_are_refused(tmp_path: Path) -> None:
    other = tmp_path / "ascent.txt"
    other.write_text("t,x\n", encoding="utf-8")
    with pytest.raises(TrajectoryError, match=r"unknown trajectory file type '\.txt'"):
        read_trajectory(other)
    with pytest.raises(TrajectoryError, match="no such file"):
        read_trajectory(tmp_path / "missing.csv")


def test_state_at_interpolates_between_samples(tmp_path: Path, ascent) -> None:
    trajectory = read_trajectory(_write_ascent_csv(tmp_path / "a.csv", ascent))
    sample = trajectory.state_at(float(trajectory.time_s[30]))
    np.testing.assert_array_equal(sample.position_m, ascent.position_m[30])
    middle = trajectory.state_at(0.5 * float(trajectory.time_s[30] + trajectory.time_s[31]))
    np.testing.assert_allclose(
        middle.position_m, 0.5 * (ascent.position_m[30] + ascent.position_m[31]), rtol=1e-12
    )
    assert abs(np.linalg.norm(middle.orientation_xyzw) - 1.0) < 1e-12
    with pytest.raises(ValueError, match="outside"):
        trajectory.state_at(trajectory.duration_s + 0.01)


def test_content_hash_follows_content_not_file(tmp_path: Path, ascent) -> None:
    first = read_trajectory(_write_ascent_csv(tmp_path / "a.csv", ascent))
    second = read_trajectory(_write_ascent_csv(tmp_path / "b.csv", ascent))
    assert first.content_hash() == second.content_hash()
    path = _write_ascent_csv(tmp_path / "c.csv", ascent)
    _replace_value(path, 10, "x", "0.001")
    assert read_trajectory(path).content_hash() != first.content_hash()


# --------------------------------------------------------------------------------------------
# rosbag2
# --------------------------------------------------------------------------------------------


def _write_bag(
    path: Path,
    ascent: AscentTrajectory,
    *,
    stamps_ns: list[int] | None = None,
    twist_frame: str = "map",
    poison: tuple[int, float] | None = None,
    storage: str = "mcap",
) -> Path:
    """A bag of the ascent's pose and twist; ``poison`` = (sample, value) put in pose.position.y."""
    typestore = new_typestore()
    types = typestore.types
    count = ascent.time_s.size
    if stamps_ns is None:
        stamps_ns = [START_NS + round(t * 1e9) for t in ascent.time_s]
    writer = create_bag(path, storage=storage)
    pose_conn = add_topic(writer, "/vehicle/pose", "geometry_msgs/msg/PoseStamped", typestore)
    twist_conn = add_topic(writer, "/vehicle/twist", "geometry_msgs/msg/TwistStamped", typestore)
    for k in range(count):
        stamp = ns_to_stamp(stamps_ns[k], typestore)
        x, y, z = (float(v) for v in ascent.position_m[k])
        if poison is not None and poison[0] == k:
            y = poison[1]
        qx, qy, qz, qw = (float(v) for v in ascent.orientation_xyzw[k])
        velocity = ascent.velocity_m_s[k]
        omega = ascent.angular_velocity_rad_s[k]
        if twist_frame == "base_link":  # world -> body: the transpose of the attitude
            from tumble_ros.forecast.planar_state import quaternion_to_matrix

            rotation = quaternion_to_matrix(ascent.orientation_xyzw[k])
            velocity, omega = rotation.T @ velocity, rotation.T @ omega
        pose = types["geometry_msgs/msg/PoseStamped"](
            header=types["std_msgs/msg/Header"](stamp=stamp, frame_id="map"),
            pose=types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=x, y=y, z=z),
                orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
            ),
        )
        vector = types["geometry_msgs/msg/Vector3"]
        twist = types["geometry_msgs/msg/TwistStamped"](
            header=types["std_msgs/msg/Header"](stamp=stamp, frame_id=twist_frame),
            twist=types["geometry_msgs/msg/Twist"](
                linear=vector(x=float(velocity[0]), y=float(velocity[1]), z=float(velocity[2])),
                angular=vector(x=float(omega[0]), y=float(omega[1]), z=float(omega[2])),
            ),
        )
        log_ns = START_NS + k * 100_000_000  # log in write order, whatever the header says
        write_message(writer, pose_conn, log_ns, pose, typestore)
        write_message(writer, twist_conn, log_ns, twist, typestore)
    writer.close()
    return path


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bag_reads_the_ascent(tmp_path: Path, ascent, storage: str) -> None:
    bag = _write_bag(tmp_path / "flight", ascent, storage=storage)
    trajectory = read_trajectory(bag)
    assert trajectory.start_stamp_s == START_NS / 1e9
    assert trajectory.dropped == 0
    np.testing.assert_allclose(trajectory.time_s, ascent.time_s, atol=1e-9)
    np.testing.assert_array_equal(trajectory.position_m, ascent.position_m)
    np.testing.assert_array_equal(trajectory.velocity_m_s, ascent.velocity_m_s)
    np.testing.assert_array_equal(trajectory.angular_velocity_rad_s, ascent.angular_velocity_rad_s)
    # the bare storage file reads the same
    suffix = ".mcap" if storage == "mcap" else ".db3"
    bare = read_trajectory(next(bag.glob(f"*{suffix}")))
    assert bare.content_hash() == trajectory.content_hash()


def test_bag_twist_in_the_body_frame_is_rotated(tmp_path: Path, ascent) -> None:
    trajectory = read_bag_trajectory(_write_bag(tmp_path / "body", ascent, twist_frame="base_link"))
    np.testing.assert_allclose(trajectory.velocity_m_s, ascent.velocity_m_s, atol=1e-9)
    with pytest.raises(TrajectoryError, match=r"message 0 is in frame 'odom'"):
        read_bag_trajectory(_write_bag(tmp_path / "odom", ascent, twist_frame="odom"))


def test_bag_nan_message_is_refused_naming_index_and_stamp(tmp_path: Path, ascent) -> None:
    bag = _write_bag(tmp_path / "nan", ascent, poison=(17, math.nan))
    with pytest.raises(
        TrajectoryError, match=r"/vehicle/pose message 17 \(stamp 1700000001\.700000000 s\)"
    ):
        read_trajectory(bag)


def test_bag_unsorted_stamps_are_refused_naming_index_and_stamp(tmp_path: Path, ascent) -> None:
    stamps = [START_NS + round(t * 1e9) for t in ascent.time_s]
    stamps[40], stamps[41] = stamps[41], stamps[40]
    bag = _write_bag(tmp_path / "unsorted", ascent, stamps_ns=stamps)
    with pytest.raises(
        TrajectoryError, match=r"not increasing at /vehicle/pose message 41 \(stamp 1700000004\.0"
    ):
        read_trajectory(bag)


def test_bag_gap_is_refused_naming_index_and_stamp(tmp_path: Path, ascent) -> None:
    stamps = [START_NS + round(t * 1e9) for t in ascent.time_s]
    stamps[60:] = [s + 2_000_000_000 for s in stamps[60:]]
    bag = _write_bag(tmp_path / "gap", ascent, stamps_ns=stamps)
    with pytest.raises(
        TrajectoryError, match=r"gap of 2\.1 s before /vehicle/pose message 60 \(stamp 1700000008\."
    ):
        read_trajectory(bag)


def test_bag_without_the_topics_is_refused(tmp_path: Path) -> None:
    typestore = new_typestore()
    writer = create_bag(tmp_path / "other")
    add_topic(writer, "/chatter", "std_msgs/msg/String", typestore)
    writer.close()
    with pytest.raises(TrajectoryError, match=r"no topic /vehicle/pose in the bag"):
        read_trajectory(tmp_path / "other")
    with pytest.raises(TrajectoryError, match="no metadata.yaml"):
        read_trajectory(tmp_path)


# --------------------------------------------------------------------------------------------
# The same flight as Odometry and as GNSS
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def state_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One flight (tumble-flightgen, 60 s at 10 Hz) written with each --state."""
    from tumble_ros.cli import flightgen

    root = tmp_path_factory.mktemp("state_bags")
    bags = {}
    for state in ("pose_twist", "odometry", "gnss"):
        bags[state] = root / state
        args = ["--state", state, "--rate-hz", "10", "--duration", "60", "--no-termination"]
        assert flightgen.main([str(bags[state]), *args]) == 0
    return bags


def test_odometry_bag_gives_the_pose_twist_trajectory(state_bags: dict[str, Path]) -> None:
    reference = read_trajectory(state_bags["pose_twist"])
    odometry = read_trajectory(state_bags["odometry"])  # chosen by the topics present
    assert len(odometry) == len(reference) == 601 and odometry.dropped == 0
    np.testing.assert_array_equal(odometry.time_s, reference.time_s)
    assert odometry.start_stamp_s == reference.start_stamp_s
    np.testing.assert_array_equal(odometry.position_m, reference.position_m)
    np.testing.assert_array_equal(odometry.orientation_xyzw, reference.orientation_xyzw)
    # the twist went to the body frame and back: a few 1e-16 relative of 1 km/s, under 1e-9
    np.testing.assert_allclose(odometry.velocity_m_s, reference.velocity_m_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        odometry.angular_velocity_rad_s, reference.angular_velocity_rad_s, rtol=0, atol=1e-9
    )
    assert odometry.labels[3].startswith("/vehicle/odom message 3 (stamp 1700000000.3")


def test_gnss_bag_gives_the_pose_twist_trajectory(state_bags: dict[str, Path]) -> None:
    origin = GeodeticOrigin.from_parameters(default_parameters())
    reference = read_trajectory(state_bags["pose_twist"])
    gnss = read_trajectory(state_bags["gnss"], origin=origin)
    assert len(gnss) == len(reference) and gnss.dropped == 0
    np.testing.assert_array_equal(gnss.time_s, reference.time_s)
    # the geodetic round trip (0.01 m is the acceptance figure; it is sub-micrometre here)
    np.testing.assert_allclose(gnss.position_m, reference.position_m, rtol=0, atol=0.01)
    np.testing.assert_allclose(gnss.position_m, reference.position_m, rtol=0, atol=1e-6)
    np.testing.assert_allclose(gnss.velocity_m_s, reference.velocity_m_s, rtol=0, atol=1e-9)
    # the attitude through the local ENU axes and back: matrices agree to 1e-12
    from tumble_ros.forecast.planar_state import quaternion_to_matrix

    np.testing.assert_allclose(
        quaternion_to_matrix(gnss.orientation_xyzw),
        quaternion_to_matrix(reference.orientation_xyzw),
        atol=1e-12,
    )
    np.testing.assert_allclose(
        gnss.angular_velocity_rad_s, reference.angular_velocity_rad_s, rtol=0, atol=1e-12
    )
    assert gnss.labels[0].startswith("/vehicle/fix message 0 (stamp 1700000000.0")


def test_state_may_be_named_and_gnss_needs_the_origin(state_bags: dict[str, Path]) -> None:
    with pytest.raises(TrajectoryError, match="needs the geodetic origin"):
        read_trajectory(state_bags["gnss"])
    with pytest.raises(TrajectoryError, match="no topic /vehicle/odom in the bag"):
        read_bag_trajectory(state_bags["pose_twist"], state="odometry")
    with pytest.raises(TrajectoryError, match="state must be one of"):
        read_bag_trajectory(state_bags["pose_twist"], state="radar")
    named = read_bag_trajectory(state_bags["odometry"], state="odometry")
    assert named.content_hash() == read_trajectory(state_bags["odometry"]).content_hash()


def test_odometry_pose_in_another_frame_is_refused(tmp_path: Path) -> None:
    typestore = new_typestore()
    types = typestore.types
    writer = create_bag(tmp_path / "odom")
    conn = add_topic(writer, "/vehicle/odom", "nav_msgs/msg/Odometry", typestore)
    message = types["nav_msgs/msg/Odometry"](
        header=types["std_msgs/msg/Header"](
            stamp=ns_to_stamp(START_NS, typestore), frame_id="odom"
        ),
        child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=np.zeros(36),
        ),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](
                linear=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=1.0),
                angular=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            ),
            covariance=np.zeros(36),
        ),
    )
    write_message(writer, conn, START_NS, message, typestore)
    writer.close()
    with pytest.raises(TrajectoryError, match=r"message 0 .* pose in frame 'odom'"):
        read_trajectory(tmp_path / "odom")


def test_gnss_fixes_without_a_fix_are_counted_as_dropped(tmp_path: Path) -> None:
    """A bag of fix, velocity and IMU at 10 Hz in which every 10th fix has no fix status."""
    from tumble_ros.forecast.simulated_tracker import gnss_readings

    origin = GeodeticOrigin.from_parameters(default_parameters())
    typestore = new_typestore()
    types = typestore.types
    writer = create_bag(tmp_path / "gnss")
    fix_conn = add_topic(writer, "/vehicle/fix", "sensor_msgs/msg/NavSatFix", typestore)
    vel_conn = add_topic(
        writer, "/vehicle/fix_velocity", "geometry_msgs/msg/TwistWithCovarianceStamped", typestore
    )
    imu_conn = add_topic(writer, "/vehicle/imu", "sensor_msgs/msg/Imu", typestore)
    vector, quaternion = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Quaternion"]
    for k in range(50):
        stamp_ns = START_NS + k * 100_000_000
        header = types["std_msgs/msg/Header"](stamp=ns_to_stamp(stamp_ns, typestore), frame_id="")
        r = gnss_readings(
            0.0,
            [10.0 * k, 0.0, 1000.0 + 50.0 * k],
            [100.0, 0.0, 500.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0],
            origin,
        )
        fix = types["sensor_msgs/msg/NavSatFix"](
            header=header,
            status=types["sensor_msgs/msg/NavSatStatus"](
                status=-1 if k % 10 == 5 else 0, service=1
            ),
            latitude=r.fix.latitude_deg,
            longitude=r.fix.longitude_deg,
            altitude=r.fix.altitude_m,
            position_covariance=np.zeros(9),
            position_covariance_type=0,
        )
        v = r.velocity.velocity_enu_m_s
        velocity = types["geometry_msgs/msg/TwistWithCovarianceStamped"](
            header=header,
            twist=types["geometry_msgs/msg/TwistWithCovariance"](
                twist=types["geometry_msgs/msg/Twist"](
                    linear=vector(x=v[0], y=v[1], z=v[2]), angular=vector(x=0.0, y=0.0, z=0.0)
                ),
                covariance=np.zeros(36),
            ),
        )
        q = r.imu.orientation_xyzw
        imu = types["sensor_msgs/msg/Imu"](
            header=header,
            orientation=quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
            orientation_covariance=np.zeros(9),
            angular_velocity=vector(x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=vector(x=0.0, y=0.0, z=0.0),
            linear_acceleration_covariance=np.array([-1.0] + [0.0] * 8),
        )
        for conn, message in ((fix_conn, fix), (vel_conn, velocity), (imu_conn, imu)):
            write_message(writer, conn, stamp_ns, message, typestore)
    writer.close()
    trajectory = read_trajectory(tmp_path / "gnss", origin=origin)
    assert len(trajectory) == 45 and trajectory.dropped == 5
    np.testing.assert_allclose(
        trajectory.position_m[:, 0], [10.0 * k for k in range(50) if k % 10 != 5], atol=1e-6
    )
