"""tumble-replay and tumble-record over real DDS, with real bags (and their refusals).

The tools run as subprocesses (``python -m tumble_ros.cli.replay`` ...), with the session's DDS
environment from test/conftest.py; the test's own listener is an rclpy node on a private context,
spun in a background thread. Every wait has a timeout, every process and node is shut down.
"""

from __future__ import annotations

import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from tumble_ros.bag import (
    add_topic,
    create_bag,
    new_typestore,
    ns_to_stamp,
    open_bag,
    shift_header_stamp,
    stamp_to_ns,
    write_message,
)
from tumble_ros.cli import flightgen

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.interfaces import QosDurability, QosReliability  # noqa: E402
from rosbags.typesys import get_types_from_msg  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Empty, Header, String  # noqa: E402

pytestmark = pytest.mark.ros

#: The tools run on the session's one copy of the package (test/package_copy.py).
TOOL_ENV = dict(os.environ)
FLIGHT_TOPICS = [
    "/vehicle/pose",
    "/vehicle/twist",
    "/flight_termination",
    "/flight_termination/stamped",
]
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
TOOL_TIMEOUT_S = 30.0


def tool(name: str, *args: str) -> list[str]:
    return [sys.executable, "-m", f"tumble_ros.cli.{name}", *args]


def run_tool(name: str, *args: str, timeout: float = TOOL_TIMEOUT_S) -> subprocess.CompletedProcess:
    return subprocess.run(
        tool(name, *args),
        capture_output=True,
        text=True,
        env=TOOL_ENV,
        timeout=timeout,
        check=False,
    )


@pytest.fixture
def processes() -> Iterator[list[subprocess.Popen]]:
    """Background tool processes, killed at the end if a test left one running."""
    started: list[subprocess.Popen] = []
    yield started
    for process in started:
        if process.poll() is None:
            process.kill()
        process.communicate(timeout=10)


def start_tool(started: list[subprocess.Popen], name: str, *args: str) -> subprocess.Popen:
    process = subprocess.Popen(
        tool(name, *args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=TOOL_ENV,
    )
    started.append(process)
    return process


def stop_tool(
    process: subprocess.Popen, signum: int = signal.SIGINT, timeout: float = 10.0
) -> tuple[int, str, str]:
    """Send ``signum`` (Ctrl-C by default), wait; returns (exit status, stdout, stderr)."""
    process.send_signal(signum)
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


@dataclass
class Arrival:
    wall_ns: int
    message: Any
    sent_s: float  # when the publisher wrote the sample (DDS source timestamp), in seconds


class Listener:
    """A test node on its own context, spinning in a thread, keeping what arrives."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"bag_test_listener_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.arrivals: dict[str, list[Arrival]] = defaultdict(list)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def subscribe(self, key: str, msg_type: type, topic: str, qos: QoSProfile) -> None:
        def keep(message: Any, info: dict[str, int]) -> None:
            sent_s = info["source_timestamp"] * 1e-9
            arrival = Arrival(time.time_ns(), message, sent_s)
            with self._lock:
                self.arrivals[key].append(arrival)

        self.node.create_subscription(msg_type, topic, keep, qos)

    def count(self, key: str) -> int:
        with self._lock:
            return len(self.arrivals[key])

    def wait_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.02)
        return condition()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def listener() -> Iterator[Listener]:
    node = Listener()
    yield node
    node.close()


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """20 s of ascent at 10 Hz, terminated at 15 s: 201 poses and twists, 1 + 1 terminations."""
    out = tmp_path_factory.mktemp("flights") / "flight"
    args = ["--rate-hz", "10", "--duration", "20", "--terminate-at", "15"]
    assert flightgen.main([str(out), *args]) == 0
    return out


def bag_messages(path: Path) -> dict[str, list[tuple[int, Any, bytes]]]:
    """Per topic: (log time, decoded message, bytes)."""
    by_topic: dict[str, list[tuple[int, Any, bytes]]] = defaultdict(list)
    with open_bag(path) as bag:
        for message in bag.messages():
            by_topic[message.topic].append(
                (message.log_time_ns, bag.deserialize(message), message.data)
            )
    return by_topic


def header_stamp_ns(message: Any) -> int:
    header = message if hasattr(message, "frame_id") else message.header
    return stamp_to_ns(header.stamp)


# --------------------------------------------------------------------------------------------
# Replay
# --------------------------------------------------------------------------------------------


def test_replay_keeps_recorded_timing_and_shifts_stamps(flight: Path, listener: Listener) -> None:
    listener.subscribe("pose", PoseStamped, "/vehicle/pose", RELIABLE)
    listener.subscribe("pose_best_effort", PoseStamped, "/vehicle/pose", BEST_EFFORT)
    listener.subscribe("twist", TwistStamped, "/vehicle/twist", RELIABLE)
    listener.subscribe("termination", Empty, "/flight_termination", RELIABLE)
    listener.subscribe("stamped", Header, "/flight_termination/stamped", RELIABLE)
    source = bag_messages(flight)

    result = run_tool("replay", str(flight), "--rate", "10", "--wait-for-subscribers", "10")
    assert result.returncode == 0, result.stderr
    assert "published 404 message(s) on 4 topic(s)" in result.stdout
    counts = {"pose": 201, "twist": 201, "termination": 1, "stamped": 1}
    assert listener.wait_until(
        lambda: all(listener.count(k) >= n for k, n in counts.items()), timeout=5
    ), {k: listener.count(k) for k in counts}
    assert {k: listener.count(k) for k in counts} == counts
    # the reliable publisher matches a best-effort (sensor data) subscription too
    assert listener.count("pose_best_effort") >= 190

    # Timing: poses recorded 0.1 s apart are sent 10 ms apart at --rate 10, the whole 20 s in 2 s.
    # The replay's pacing is read from each sample's DDS source timestamp (when the replay wrote
    # it), so a stall of this test's own listener thread does not count against the tool. On a
    # busy machine a process can still stall for a few 100 ms (messages then go in a burst), so
    # the rate is the median slope over 50-message spans (a wrong rate is off by 10%, we allow
    # 3%), and lateness is measured against the schedule that fits best (median offset): the
    # typical message is on time to 5 ms, 95% to 50 ms, none half a second late.
    poses = listener.arrivals["pose"]
    arrival_s = [a.sent_s - poses[0].sent_s for a in poses]
    slopes = [(arrival_s[k + 50] - arrival_s[k]) / 50 for k in range(len(arrival_s) - 50)]
    assert statistics.median(slopes) == pytest.approx(0.010, rel=0.03)
    schedule_offset = statistics.median(t - 0.01 * k for k, t in enumerate(arrival_s))
    lateness = sorted(abs(t - 0.01 * k - schedule_offset) for k, t in enumerate(arrival_s))
    assert statistics.median(lateness) < 0.005
    assert lateness[int(0.95 * len(lateness))] < 0.05 and lateness[-1] < 0.5
    termination_s = listener.arrivals["termination"][0].sent_s - poses[0].sent_s
    assert termination_s - schedule_offset == pytest.approx(1.5, abs=0.25)

    # Stamps: all moved by one offset (replay start - bag start), content otherwise as recorded.
    offsets = set()
    for key, topic in (("pose", "/vehicle/pose"), ("twist", "/vehicle/twist")):
        for arrival, (_, recorded, _) in zip(listener.arrivals[key], source[topic], strict=True):
            offsets.add(header_stamp_ns(arrival.message) - header_stamp_ns(recorded))
    stamped = listener.arrivals["stamped"][0].message
    offsets.add(
        header_stamp_ns(stamped) - header_stamp_ns(source["/flight_termination/stamped"][0][1])
    )
    assert len(offsets) == 1
    (offset,) = offsets
    # the first pose is stamped (about) when it arrived
    first_stamp = header_stamp_ns(poses[0].message)
    assert abs(first_stamp - poses[0].wall_ns) < 0.5e9
    assert header_stamp_ns(source["/vehicle/pose"][0][1]) + offset == first_stamp
    recorded_pose = source["/vehicle/pose"][150][1].pose
    replayed_pose = poses[150].message.pose
    assert replayed_pose.position.z == recorded_pose.position.z
    assert replayed_pose.orientation.w == recorded_pose.orientation.w
    assert stamped.frame_id == "map"


def test_replay_with_clock_topics_and_remap(flight: Path, listener: Listener) -> None:
    listener.subscribe("pose", PoseStamped, "/replayed/pose", RELIABLE)
    listener.subscribe("twist", TwistStamped, "/vehicle/twist", RELIABLE)
    # as a use_sim_time node subscribes
    listener.subscribe(
        "clock", Clock, "/clock", QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    source = bag_messages(flight)

    result = run_tool(
        "replay",
        str(flight),
        "--rate",
        "20",
        "--topics",
        "vehicle/pose",
        "--remap",
        "/vehicle/pose:=/replayed/pose",
        "--clock",
        "--wait-for-subscribers",
        "10",
    )
    assert result.returncode == 0, result.stderr
    assert listener.wait_until(lambda: listener.count("pose") >= 201, timeout=5)
    assert listener.count("twist") == 0  # not selected
    recorded = [header_stamp_ns(m) for _, m, _ in source["/vehicle/pose"]]
    replayed = [header_stamp_ns(a.message) for a in listener.arrivals["pose"]]
    assert replayed == recorded  # --clock keeps the recorded stamps
    clock = [stamp_to_ns(a.message.clock) for a in listener.arrivals["clock"]]
    assert len(clock) > 40  # 40 Hz over 1 s, and one before every message
    assert all(a <= b for a, b in zip(clock, clock[1:], strict=False))
    assert recorded[0] <= clock[0] and clock[-1] == recorded[-1]


def test_replay_loops_until_ctrl_c(
    tmp_path: Path, listener: Listener, processes: list[subprocess.Popen]
) -> None:
    short = tmp_path / "short"
    args = ["--rate-hz", "10", "--duration", "0.5", "--no-termination"]
    assert flightgen.main([str(short), *args]) == 0  # 6 poses a pass, 0.5 s
    listener.subscribe("pose", PoseStamped, "/vehicle/pose", RELIABLE)
    replay = start_tool(
        processes,
        "replay",
        str(short),
        "--loop",
        "--topics",
        "/vehicle/pose",
        "--wait-for-subscribers",
        "10",
    )
    assert listener.wait_until(lambda: listener.count("pose") >= 15, timeout=40)
    status, out, err = stop_tool(replay)
    assert status == 0, err
    assert "stopped" in out
    stamps = [header_stamp_ns(a.message) for a in listener.arrivals["pose"]]
    # at rate 1 every pass is stamped after the previous one: stamps keep increasing
    assert all(a < b for a, b in zip(stamps, stamps[1:], strict=False))


# --------------------------------------------------------------------------------------------
# Record
# --------------------------------------------------------------------------------------------


def test_record_captures_a_replay(
    flight: Path, tmp_path: Path, processes: list[subprocess.Popen]
) -> None:
    everything = tmp_path / "everything"
    first_five = tmp_path / "first_five"
    recorder = start_tool(processes, "record", str(everything), *FLIGHT_TOPICS)
    counted = start_tool(
        processes,
        "record",
        str(first_five),
        "--storage",
        "sqlite3",
        "--count",
        "5",
        "/vehicle/pose",
        "vehicle/twist",
    )
    result = run_tool(
        "replay",
        str(flight),
        "--rate",
        "10",
        "--wait-for-subscribers",
        "15",
        "--wait-for-all-acked",
        "5",
    )
    assert result.returncode == 0, result.stderr
    assert "no subscriber" not in result.stderr
    out, err = counted.communicate(timeout=10)  # --count: it stops by itself
    assert counted.returncode == 0, err
    status, _, err = stop_tool(recorder, signal.SIGTERM)  # closes the bag properly, too
    assert status == 0, err

    source = bag_messages(flight)
    recorded = bag_messages(everything)
    assert list(recorded) == FLIGHT_TOPICS
    assert {t: len(v) for t, v in recorded.items()} == {t: len(v) for t, v in source.items()}
    typestore = new_typestore()
    offset = header_stamp_ns(recorded["/vehicle/pose"][0][1]) - header_stamp_ns(
        source["/vehicle/pose"][0][1]
    )
    for topic in FLIGHT_TOPICS:
        msgtype = {
            "/vehicle/pose": "geometry_msgs/msg/PoseStamped",
            "/vehicle/twist": "geometry_msgs/msg/TwistStamped",
            "/flight_termination": "std_msgs/msg/Empty",
            "/flight_termination/stamped": "std_msgs/msg/Header",
        }[topic]
        for (_, got, got_bytes), (_, _, want_bytes) in zip(
            recorded[topic], source[topic], strict=True
        ):
            shifted_bytes = shift_header_stamp(want_bytes, msgtype, offset, typestore)
            assert got == typestore.deserialize_cdr(shifted_bytes, msgtype)
            # raw CDR as replay sent it, but for the padding DDS adds to make the payload a
            # multiple of 4 bytes (std_msgs/Empty: 5 -> 8; the encapsulation options count it)
            size = len(shifted_bytes)
            assert got_bytes[4:size] == shifted_bytes[4:]
            assert len(got_bytes) - size < 4 and not any(got_bytes[size:])
    with open_bag(everything) as bag:
        assert bag.storage == "mcap"
        log_times = [m.log_time_ns * 1e-9 for m in bag.messages(["/vehicle/pose"])]
        # the log times are the reception times, at the replay's pace: 10 Hz at --rate 10 is
        # 10 ms apart (the median: the first ones may come in a burst, once the recorder's
        # reader has matched), and the whole 2 s flight takes no longer than 2 s to arrive
        gaps = [b - a for a, b in zip(log_times, log_times[1:], strict=False)]
        assert statistics.median(gaps) == pytest.approx(0.01, abs=0.002)
        assert 1.0 < log_times[-1] - log_times[0] < 2.2
        (offered,) = bag.topics["/flight_termination"].offered_qos  # the replay's publisher
        assert offered.reliability == QosReliability.RELIABLE
        assert offered.durability == QosDurability.VOLATILE

    partial = bag_messages(first_five)
    assert {t: len(v) for t, v in partial.items()} == {"/vehicle/pose": 5, "/vehicle/twist": 5}
    with open_bag(first_five) as bag:
        assert bag.storage == "sqlite3"
    # five consecutive poses of the flight (the recorder may have joined after the first)
    source_stamps = [header_stamp_ns(m) for _, m, _ in source["/vehicle/pose"]]
    got_stamps = [header_stamp_ns(m) - offset for _, m, _ in partial["/vehicle/pose"]]
    start = source_stamps.index(got_stamps[0])
    assert got_stamps == source_stamps[start : start + 5]


def test_record_receives_latched_messages(tmp_path: Path, listener: Listener) -> None:
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    publisher = listener.node.create_publisher(String, "/bag_test/latched", latched)
    publisher.publish(String(data="impact at dawn"))
    out = tmp_path / "latched"
    result = run_tool("record", str(out), "/bag_test/latched", "--count", "1", "--duration", "20")
    assert result.returncode == 0, result.stderr
    messages = bag_messages(out)["/bag_test/latched"]
    assert [m.data for _, m, _ in messages] == ["impact at dawn"]
    with open_bag(out) as bag:
        (offered,) = bag.topics["/bag_test/latched"].offered_qos
        assert offered.durability == QosDurability.TRANSIENT_LOCAL


def test_record_stops_after_its_duration(tmp_path: Path) -> None:
    out = tmp_path / "quiet"
    started = time.monotonic()
    result = run_tool("record", str(out), "/bag_test/nobody", "--duration", "0.5")
    assert result.returncode == 0, result.stderr
    assert time.monotonic() - started < 10
    assert "/bag_test/nobody never had a publisher" in result.stderr
    with open_bag(out) as bag:
        assert bag.message_count == 0 and not bag.topics


# --------------------------------------------------------------------------------------------
# Refusals: one line on stderr, exit status 2, before any DDS
# --------------------------------------------------------------------------------------------


def _mystery_bag(path: Path) -> None:
    typestore = new_typestore()
    name = "tumble_test_msgs/msg/Mystery"
    typestore.register(get_types_from_msg("std_msgs/Header header\nfloat64 level\n", name))
    writer = create_bag(path)
    conn = add_topic(writer, "/mystery", name, typestore)
    header = typestore.types["std_msgs/msg/Header"](
        stamp=ns_to_stamp(10**18, typestore), frame_id=""
    )
    write_message(writer, conn, 10**18, typestore.types[name](header=header, level=1.0), typestore)
    writer.close()


def _truncated(flight: Path, target: Path, storage: str) -> None:
    args = ["--storage", storage, "--rate-hz", "5", "--duration", "2", "--no-termination"]
    assert flightgen.main([str(target), *args]) == 0
    (file,) = [p for p in target.iterdir() if p.name != "metadata.yaml"]
    file.write_bytes(file.read_bytes()[:-100])


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("missing", "no such file or directory"),
        ("no_metadata", "no metadata.yaml"),
        ("truncated_mcap", "truncated MCAP file"),
        ("truncated_sqlite3", "truncated SQLite database"),
        ("unknown_type", "has type tumble_test_msgs/msg/Mystery: this ROS installation has no"),
        ("unknown_topic", "no topic /nope in the bag"),
    ],
)
def test_replay_refusals(flight: Path, tmp_path: Path, case: str, expected: str) -> None:
    bag = tmp_path / case
    extra: list[str] = []
    if case == "no_metadata":
        bag.mkdir()
        (bag / "x.mcap").write_bytes((flight / "flight.mcap").read_bytes())
    elif case.startswith("truncated_"):
        _truncated(flight, bag, case.removeprefix("truncated_"))
    elif case == "unknown_type":
        _mystery_bag(bag)
    elif case == "unknown_topic":
        bag = flight
        extra = ["--topics", "/nope"]
    result = run_tool("replay", str(bag), *extra, "--wait-for-subscribers", "0")
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1, result.stderr
    assert result.stderr.startswith("tumble-replay: error: ")
    assert expected in result.stderr
    assert result.stdout == ""


def test_record_refuses_an_existing_output(tmp_path: Path) -> None:
    (tmp_path / "taken").mkdir()
    result = run_tool("record", str(tmp_path / "taken"), "/vehicle/pose", "--duration", "1")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "exists already" in result.stderr


# --------------------------------------------------------------------------------------------
# The tracker's messages: Odometry, NavSatFix, fix velocity and Imu
# --------------------------------------------------------------------------------------------

TRACKER_TOPICS = {
    "odometry": {"/vehicle/odom": "nav_msgs/msg/Odometry"},
    "gnss": {
        "/vehicle/fix": "sensor_msgs/msg/NavSatFix",
        "/vehicle/fix_velocity": "geometry_msgs/msg/TwistWithCovarianceStamped",
        "/vehicle/imu": "sensor_msgs/msg/Imu",
    },
}


@pytest.fixture(scope="module")
def tracker_flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """5 s at 10 Hz as Odometry and as GNSS: 51 messages per state topic, no termination."""
    root = tmp_path_factory.mktemp("tracker_flights")
    flights = {}
    for state in TRACKER_TOPICS:
        flights[state] = root / state
        args = ["--state", state, "--rate-hz", "10", "--duration", "5", "--no-termination"]
        assert flightgen.main([str(flights[state]), *args]) == 0
    return flights


def test_replay_publishes_the_tracker_messages(
    tracker_flights: dict[str, Path], listener: Listener
) -> None:
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, NavSatFix

    # Reliable readers: the replayer publishes reliable, so every message must arrive. (A
    # best-effort reader, as the node's, may drop some on a loaded machine; the pose/twist
    # replay tests cover that matching.)
    listener.subscribe("odom", Odometry, "/vehicle/odom", RELIABLE)
    listener.subscribe("fix", NavSatFix, "/vehicle/fix", RELIABLE)
    listener.subscribe("velocity", TwistWithCovarianceStamped, "/vehicle/fix_velocity", RELIABLE)
    listener.subscribe("imu", Imu, "/vehicle/imu", RELIABLE)
    for state in TRACKER_TOPICS:
        result = run_tool(
            "replay", str(tracker_flights[state]), "--rate", "10", "--wait-for-subscribers", "10"
        )
        assert result.returncode == 0, result.stderr
        assert f"published {51 * len(TRACKER_TOPICS[state])} message(s)" in result.stdout
    keys = ("odom", "fix", "velocity", "imu")
    assert listener.wait_until(lambda: all(listener.count(k) >= 51 for k in keys), timeout=5)
    assert all(listener.count(k) == 51 for k in keys)  # reliable: all of them, once
    source = bag_messages(tracker_flights["odometry"])["/vehicle/odom"]
    odom = listener.arrivals["odom"][-1].message
    recorded = source[-1][1]
    assert odom.header.frame_id == "map" and odom.child_frame_id == "base_link"
    assert odom.twist.twist.linear.x == recorded.twist.twist.linear.x  # the body-frame twist
    assert list(odom.pose.covariance) == recorded.pose.covariance.tolist()
    fix = listener.arrivals["fix"][-1].message
    assert (
        fix.status.status == 0 and fix.position_covariance_type == NavSatFix.COVARIANCE_TYPE_KNOWN
    )
    assert listener.arrivals["imu"][-1].message.linear_acceleration_covariance[0] == -1.0


def test_record_captures_the_tracker_messages(
    tracker_flights: dict[str, Path], tmp_path: Path, processes: list[subprocess.Popen]
) -> None:
    out = tmp_path / "tracker"
    topics = [topic for group in TRACKER_TOPICS.values() for topic in group]
    recorder = start_tool(processes, "record", str(out), *topics)
    for state in TRACKER_TOPICS:
        result = run_tool(
            "replay",
            str(tracker_flights[state]),
            "--rate",
            "10",
            "--wait-for-subscribers",
            "15",
            "--wait-for-all-acked",
            "5",
        )
        assert result.returncode == 0, result.stderr
        assert "no subscriber" not in result.stderr
    status, _, err = stop_tool(recorder, signal.SIGTERM)
    assert status == 0, err

    recorded = bag_messages(out)
    typestore = new_typestore()
    with open_bag(out) as bag:
        assert {name: info.msgtype for name, info in bag.topics.items()} == {
            topic: msgtype for group in TRACKER_TOPICS.values() for topic, msgtype in group.items()
        }
    for state, group in TRACKER_TOPICS.items():
        source = bag_messages(tracker_flights[state])
        first = next(iter(group))
        # each replay moved its stamps by its own offset
        offset = header_stamp_ns(recorded[first][0][1]) - header_stamp_ns(source[first][0][1])
        for topic, msgtype in group.items():
            assert len(recorded[topic]) == len(source[topic]) == 51
            for (_, got, _), (_, _, want_bytes) in zip(recorded[topic], source[topic], strict=True):
                shifted = shift_header_stamp(want_bytes, msgtype, offset, typestore)
                # covariance arrays make dataclass == ambiguous: compare the canonical CDR
                assert bytes(typestore.serialize_cdr(got, msgtype)) == shifted
