"""Helpers of the node tests over DDS: stamps, the shipped parameters and model, and for the
robustness tests (test_robustness_*.py) a flight to feed, the forecast it should get, stamped
terminations, and the checks that follow every bad input.

Not a test module and no fixtures: the fixtures are test/node/conftest.py's ``predictor`` and
``probe``. Every wait is bounded (the probe's waits fail the test on timeout).

Tolerance of "forecast correctly": the node's impact point against ``forecast_termination`` run
here on the same state, 1e-6 m (the same kernel on the same numbers; the state is interpolated
between two samples of a straight line, exact to rounding).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from std_msgs.msg import Header

from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import (
    VehicleState,
    interpolate_states,
    quaternion_from_heading_pitch,
)
from tumble_ros.forecast.termination import forecast_termination
from tumble_ros.node import conversions
from tumble_ros.parameters import default_parameters
from tumble_ros.physics.fall import FallModel

NS = 1_000_000_000
WORLD, BODY = "map", "base_link"
IMPACT_TOL_M = 1e-6
PARAMETERS = default_parameters()
MODEL = FallModel.from_parameters(PARAMETERS)
ORIGIN = GeodeticOrigin.from_parameters(PARAMETERS)


#: Stamps as the node converts them (tumble_ros.node.conversions): integer ns to a message's
#: stamp, a message's stamp to integer ns, integer ns to the float seconds the node computes with.
stamp_msg = conversions.nanoseconds_to_time
stamp_ns_of = conversions.time_to_nanoseconds
seconds = conversions.nanoseconds_to_seconds


@dataclass(frozen=True)
class Flight:
    """A straight, constant-velocity flight with a fixed attitude (heading, pitch, no roll).

    ``t0_ns`` is the stamp of ``start_m``; interpolation and propagation are exact on it.
    """

    t0_ns: int
    heading_deg: float = 30.0
    gamma_deg: float = 35.0
    alpha_deg: float = 12.0
    speed_m_s: float = 300.0
    start_m: tuple[float, float, float] = (1000.0, -500.0, 6000.0)
    pitch_rate_deg_s: float = 2.0
    body_heading_deg: float | None = None  # the body axis's heading; None: the flight's

    @property
    def velocity(self) -> np.ndarray:
        g, psi = math.radians(self.gamma_deg), math.radians(self.heading_deg)
        return self.speed_m_s * np.array(
            [math.cos(g) * math.cos(psi), math.cos(g) * math.sin(psi), math.sin(g)]
        )

    @property
    def quaternion(self) -> np.ndarray:
        theta = math.radians(self.gamma_deg + self.alpha_deg)
        heading = self.heading_deg if self.body_heading_deg is None else self.body_heading_deg
        return np.asarray(quaternion_from_heading_pitch(math.radians(heading), theta))

    @property
    def omega(self) -> np.ndarray:
        psi = math.radians(self.heading_deg)
        pitch_axis = np.cross([math.cos(psi), math.sin(psi), 0.0], [0.0, 0.0, 1.0])
        return math.radians(self.pitch_rate_deg_s) * pitch_axis

    def position(self, stamp_ns: int) -> np.ndarray:
        return np.array(self.start_m) + self.velocity * ((stamp_ns - self.t0_ns) / NS)

    def state(self, stamp_ns: int) -> VehicleState:
        return VehicleState(
            seconds(stamp_ns), self.position(stamp_ns), self.velocity, self.quaternion, self.omega
        )

    def pose(self, stamp_ns: int, frame_id: str = WORLD) -> PoseStamped:
        msg = PoseStamped()
        msg.header = Header(stamp=stamp_msg(stamp_ns), frame_id=frame_id)
        p = msg.pose.position
        p.x, p.y, p.z = map(float, self.position(stamp_ns))
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = map(float, self.quaternion)
        return msg

    def twist(self, stamp_ns: int, frame_id: str = WORLD) -> TwistStamped:
        msg = TwistStamped()
        msg.header = Header(stamp=stamp_msg(stamp_ns), frame_id=frame_id)
        v, w = msg.twist.linear, msg.twist.angular
        v.x, v.y, v.z = map(float, self.velocity)
        w.x, w.y, w.z = map(float, self.omega)
        return msg


def publish_poses(probe: Any, poses: Iterable[PoseStamped]) -> None:
    for msg in poses:
        probe.pose_pub.publish(msg)


def publish_twists(probe: Any, twists: Iterable[TwistStamped]) -> None:
    for msg in twists:
        probe.twist_pub.publish(msg)


def feed(probe: Any, flight: Flight, stamps_ns: list[int]) -> None:
    """Publish pose and twist at each stamp; wait until the node holds the last."""
    for stamp_ns in stamps_ns:
        probe.pose_pub.publish(flight.pose(stamp_ns))
        probe.twist_pub.publish(flight.twist(stamp_ns))
    probe.wait_state_received(seconds(max(stamps_ns)))


def known_seqs(probe: Any) -> set[int]:
    return {r["seq"] for r in probe.records()}


def terminate_at(probe: Any, stamp_ns: int, timeout_s: float = 10.0) -> dict[str, Any]:
    """Publish a stamped termination and return its record."""
    before = known_seqs(probe)
    probe.stamped_pub.publish(Header(stamp=stamp_msg(stamp_ns)))
    return probe.wait_record(
        lambda r: (
            r["seq"] not in before
            and r["termination_stamp_ns"] == stamp_ns
            and r["source"] == "stamped"
        ),
        timeout_s=timeout_s,
    )


def assert_impact(record: dict[str, Any], expected_state: VehicleState) -> None:
    """The record's impact is the forecast of ``expected_state`` (IMPACT_TOL_M)."""
    assert record["status"] == "ok", record
    expected = forecast_termination(expected_state, MODEL, ORIGIN, record_path=False)
    assert expected.impact_point_m is not None
    impact = record["nominal_impact"]
    np.testing.assert_allclose(
        [impact["x_m"], impact["y_m"], impact["z_m"]],
        expected.impact_point_m,
        rtol=0.0,
        atol=IMPACT_TOL_M,
    )


def uses_poses(*stamps_ns: int) -> Callable[[dict[str, Any]], bool]:
    """A record predicate: answered from the poses of these stamps."""
    wanted = [seconds(stamp) for stamp in stamps_ns]
    return lambda record: (
        record.get("state") is not None and record["state"]["pose_stamps_s"] == wanted
    )


def terminate_once_received(
    probe: Any,
    instant_ns: int,
    accept: Callable[[dict[str, Any]], bool],
    attempts: int = 50,
) -> dict[str, Any]:
    """A stamped termination at ``instant_ns`` whose record ``accept`` s (say `uses_poses`).

    Samples and terminations travel on different topics, handled by different callback groups:
    a termination published right after the samples may be looked up before they are in. The
    node says when it has them only in its 1 Hz diagnostics; terminating again (every 20 ms, a
    record each) until the record names those poses is quicker. Every attempt is a termination
    with its own record, which the audit trail counts like any other.
    """
    record: dict[str, Any] = {}
    for _ in range(attempts):
        time.sleep(0.02)
        record = terminate_at(probe, instant_ns)
        if accept(record):
            return record
    raise AssertionError(f"no acceptable record after {attempts} terminations: {record}")


def terminate_in_segment(probe: Any, flight: Flight) -> dict[str, Any]:
    """Publish the flight's samples at ``t0`` and ``t0 + 0.1 s``; return the record of a
    termination between them (at ``t0 + 40 ms``), whatever its status."""
    second = flight.t0_ns + NS // 10
    for stamp_ns in (flight.t0_ns, second):
        probe.pose_pub.publish(flight.pose(stamp_ns))
        probe.twist_pub.publish(flight.twist(stamp_ns))
    return terminate_once_received(
        probe, flight.t0_ns + 40_000_000, uses_poses(flight.t0_ns, second)
    )


def forecast_good_state(probe: Any, t0_ns: int, **flight: Any) -> dict[str, Any]:
    """The next good input is forecast correctly: a fresh 2-sample segment at ``t0_ns``, a
    termination between its samples, the impact checked against the core."""
    segment = Flight(t0_ns=t0_ns, **flight)
    record = terminate_in_segment(probe, segment)
    assert record["state"]["method"] == "interpolated", record
    second = t0_ns + NS // 10
    instant = seconds(t0_ns + 40_000_000)
    expected = interpolate_states(segment.state(t0_ns), segment.state(second), instant)
    assert_impact(record, expected)
    return record


def latest_diagnostic(probe: Any) -> dict[str, str]:
    """The values of the newest status received (waits for one only if there is none yet)."""
    received = diagnostics_since(probe, 0)
    if received:
        return received[-1][2]
    return probe.wait_diagnostic(lambda level, message, values: True)[2]


def rejected_count(probe: Any) -> int:
    """``inputs_rejected`` as last reported (it only grows: a lower bound of the current one)."""
    return int(latest_diagnostic(probe)["inputs_rejected"])


def wait_rejections(probe: Any, at_least: int) -> tuple[str, str, dict[str, str]]:
    """The diagnostics once ``inputs_rejected`` reaches ``at_least``."""
    return probe.wait_diagnostic(
        lambda level, message, values: int(values["inputs_rejected"]) >= at_least
    )


def wait_log_count(predictor: Any, text: str, count: int, timeout_s: float = 10.0) -> None:
    """Until ``text`` appears at least ``count`` times in the predictor's log."""
    deadline = time.monotonic() + timeout_s
    while predictor.log().count(text) < count:
        predictor.assert_running()
        if time.monotonic() > deadline:
            raise AssertionError(f"{text!r} not {count} times in the log:\n{predictor.log()}")
        time.sleep(0.05)


def latched_summary_seq(probe: Any) -> int:
    """The seq of the termination the latched ``debris/markers`` summary text is about."""
    markers = probe.wait_late("debris/markers")
    texts = [m.text for m in markers.markers if m.text.startswith("seq ")]
    assert texts, [m.ns for m in markers.markers]
    return int(texts[0].split(":")[0].split()[1])


def assert_latched(probe: Any, record: dict[str, Any]) -> None:
    """Every latched output of the forecast still holds the forecast of ``record``."""
    impact = record["nominal_impact"]
    point = probe.wait_late("debris/nominal_impact").point
    assert [point.x, point.y, point.z] == pytest.approx(
        [impact["x_m"], impact["y_m"], impact["z_m"]], abs=1e-9
    )
    first = probe.wait_late("debris/impact_points").poses[0].position
    assert [first.x, first.y] == pytest.approx([impact["x_m"], impact["y_m"]], abs=1e-9)
    fix = probe.wait_late("debris/impact_fix")
    assert fix.latitude == pytest.approx(impact["latitude_deg"], abs=1e-12)
    path = probe.wait_late("debris/path")
    stamp = path.poses[0].header.stamp
    assert stamp.sec * NS + stamp.nanosec == record["termination_stamp_ns"]
    assert latched_summary_seq(probe) == record["seq"]


def records_since(probe: Any, first_seq: int) -> list[dict[str, Any]]:
    return sorted((r for r in probe.records() if r["seq"] >= first_seq), key=lambda r: r["seq"])


def json_records(messages: Iterable[Any]) -> list[dict[str, Any]]:
    return [json.loads(m.data) for m in messages]


_LEVELS = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR", b"\x03": "STALE"}


def diagnostics_since(probe: Any, start: int) -> list[tuple[str, str, dict[str, str]]]:
    """The predictor's ``/diagnostics`` statuses received after the first ``start`` messages,
    as (level, message, values)."""
    found = []
    for msg in probe.messages("/diagnostics")[start:]:
        for status in msg.status:
            if status.name.startswith(f"{probe.target}:"):
                values = {kv.key: kv.value for kv in status.values}
                found.append((_LEVELS.get(bytes(status.level), "?"), status.message, values))
    return found


def wait_diagnostic_since(
    probe: Any,
    start: int,
    predicate: Callable[[str, str, dict[str, str]], bool],
    timeout_s: float = 10.0,
) -> tuple[str, str, dict[str, str]]:
    """The first status since ``start`` (see `diagnostics_since`) that satisfies ``predicate``:
    unlike the probe's ``wait_diagnostic``, it also sees one published before this call."""
    deadline = time.monotonic() + timeout_s
    while True:
        for status in diagnostics_since(probe, start):
            if predicate(*status):
                return status
        if time.monotonic() > deadline:
            raise AssertionError(f"no such diagnostic within {timeout_s:g} s")
        time.sleep(0.05)


def until(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(0.05)


#: Python, rclpy and the physics imports, then configure fails: a few seconds at most.
CONFIGURE_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 10.0


def run_until_configure_fails(executable: Path, config: Path, log_path: Path) -> tuple[str, int]:
    """Start the predictor on ``config``; once it says configure failed (or exits, or the time
    runs out) stop it with SIGINT. Returns its output and exit code.

    Its audit file is its own, beside the log: runs at the same time would otherwise share the
    default one, whose lock the first holds (and the others say so instead of their reason)."""
    audit = log_path.with_name(log_path.stem + ".audit.jsonl")
    with log_path.open("wb") as log:
        process = subprocess.Popen(
            [
                str(executable),
                "--ros-args",
                "--params-file",
                str(config),
                "-p",
                f"audit.path:={audit}",
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=dict(os.environ),
        )
        try:
            deadline = time.monotonic() + CONFIGURE_TIMEOUT_S
            while time.monotonic() < deadline and process.poll() is None:
                if "configure failed" in log_path.read_text(errors="replace"):
                    time.sleep(0.5)  # it stays up: still running half a second later
                    break
                time.sleep(0.05)
            running = process.poll() is None
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=STOP_TIMEOUT_S)
        finally:
            if process.poll() is None:
                process.kill()
    output = log_path.read_text(errors="replace")
    assert running, f"the predictor exited instead of staying unconfigured:\n{output}"
    return output, process.returncode


# A live vehicle (stamped with the present), for the footprint and the lifecycle tests


@dataclass(frozen=True)
class Climb:
    """A straight climb at constant velocity (or at a constant acceleration), nose 5 deg above
    the initial flight path."""

    heading_deg: float = 45.0
    gamma_deg: float = 20.0
    speed_m_s: float = 800.0
    start_m: tuple[float, float, float] = (0.0, 0.0, 12000.0)
    t0_s: float = field(default_factory=time.time)
    acceleration_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def horizontal(self) -> np.ndarray:
        psi = math.radians(self.heading_deg)
        return np.array([math.cos(psi), math.sin(psi)])

    @property
    def velocity(self) -> np.ndarray:
        g = math.radians(self.gamma_deg)
        e = np.array([*self.horizontal, 0.0])
        return self.speed_m_s * (math.cos(g) * e + math.sin(g) * np.array([0.0, 0.0, 1.0]))

    def state(self, now_ns: int) -> VehicleState:
        """The state the messages of ``now_ns`` carry (the node's seconds of that stamp)."""
        t = now_ns / NS - self.t0_s
        q = quaternion_from_heading_pitch(
            math.radians(self.heading_deg), math.radians(self.gamma_deg + 5.0)
        )
        a = np.array(self.acceleration_m_s2)
        position = np.array(self.start_m) + self.velocity * t + 0.5 * a * t * t
        velocity = self.velocity + a * t
        return VehicleState(seconds(now_ns), position, velocity, np.asarray(q), np.zeros(3))

    def messages(self, now_ns: int) -> tuple[PoseStamped, TwistStamped]:
        state = self.state(now_ns)
        position, q = state.position_m, state.orientation_xyzw
        sec, nanosec = divmod(now_ns, NS)
        pose = PoseStamped()
        pose.header.frame_id = WORLD
        pose.header.stamp.sec, pose.header.stamp.nanosec = sec, nanosec
        p, o = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z = map(float, position)
        o.x, o.y, o.z, o.w = map(float, q)
        twist = TwistStamped()
        twist.header = Header(stamp=pose.header.stamp, frame_id=WORLD)
        v = twist.twist.linear
        v.x, v.y, v.z = map(float, state.velocity_m_s)
        return pose, twist


@contextmanager
def streaming(probe: Any, vehicle: Climb, rate_hz: float = 50.0) -> Iterator[None]:
    def publish() -> None:
        pose, twist = vehicle.messages(probe.node.get_clock().now().nanoseconds)
        probe.pose_pub.publish(pose)
        probe.twist_pub.publish(twist)

    timer = probe.node.create_timer(1.0 / rate_hz, publish)
    try:
        yield
    finally:
        probe.node.destroy_timer(timer)


def replay_command(bag: Path | str, rate: float, *extra: str) -> list[str]:
    """``tumble-replay BAG --rate R`` (as a module of this interpreter) that waits up to 30 s for
    its subscribers and 2 s for every message to be acknowledged, with ``extra`` flags."""
    return [
        sys.executable,
        "-m",
        "tumble_ros.cli.replay",
        str(bag),
        "--rate",
        f"{rate:g}",
        "--wait-for-subscribers",
        "30",
        "--wait-for-all-acked",
        "2",
        *extra,
    ]


def replay_bag(bag: Path | str, rate: float) -> None:
    """Replay a bag to the end (`replay_command`); a failed replay fails the test."""
    subprocess.run(replay_command(bag, rate), check=True, timeout=120, capture_output=True)
