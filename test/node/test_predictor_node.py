"""The ``predictor`` node end to end: the installed executable, fed over DDS from this process.

The executable is found as ``ros2 run tumble_ros predictor`` finds it and started with the
shipped config on the flat Earth (``model.earth: flat``): these tests hold the node to the planar
conventions, the impact at the vehicle position plus X e with X from ``tumble-forecast`` (on the
round Earth a state away from the origin falls over another part of the ellipsoid than the
command line's release; the round Earth's node path is the core's, test/forecast). The probe
(test/node/conftest.py) publishes vehicle states and terminations and follows every output.

Tolerances:
- impact points against ``tumble-forecast`` for the record's initial conditions: 1e-6 m. The
  node and the command line run the same kernel on the same numbers; the only difference is the
  degree round trip of the angles in the record (1e-16 relative), worth 1e-11 m.
- initial conditions against this module's own computation of the contract's conventions from
  the state sent: 1e-9 deg (a few trigonometric operations apart), heights 1e-6 m.
- on the termination topic the instant is the node's reception time, a float of 1.8e9 s
  (0.24 us resolution), so the position there agrees to about 1e-4 m: 1e-3 m.
"""

from __future__ import annotations

import io
import json
import math
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stdout
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from node_helpers import (
    BODY,
    NS,
    ORIGIN,
    PARAMETERS,
    WORLD,
    seconds,
    stamp_msg,
    stamp_ns_of,
)
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import NavSatFix
from std_msgs.msg import Empty, Header

from tumble_ros.cli.forecast import main as forecast_cli
from tumble_ros.forecast.planar_state import VehicleState, interpolate_states
from tumble_ros.forecast.termination import forecast_termination
from tumble_ros.physics import FallModel

pytestmark = pytest.mark.ros

PREDICTOR_ARGS = ["-p", "model.earth:=flat"]  # appended by conftest's predictor fixture
MODEL = FallModel.from_parameters({**PARAMETERS, "model.earth": "flat"})

IMPACT_TOL_M = 1e-6
ANGLE_TOL_DEG = 1e-9
HEIGHT_TOL_M = 1e-6
LIVE_POSITION_TOL_M = 1e-3


# --------------------------------------------------------------------------------------------
# A flight the node can be fed, and what the contract makes of it (computed here, not by the core)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Flight:
    """A straight, constant-velocity flight with a fixed attitude, rolled about its own axis.

    Interpolation and ballistic propagation are exact on it, so the state the node should use at
    any instant is known in closed form.
    """

    heading_deg: float
    gamma_deg: float
    alpha_deg: float = 12.0
    speed_m_s: float = 420.0
    pitch_rate_deg_s: float = 1.5
    roll_deg: float = 25.0
    start_m: tuple[float, float, float] = (2000.0, -1500.0, 8000.0)
    t0_s: float = 0.0
    rotation: Rotation = field(init=False, repr=False)

    def __post_init__(self) -> None:
        theta = math.radians(self.gamma_deg + self.alpha_deg)
        rotation = Rotation.from_euler(
            "ZYX", [math.radians(self.heading_deg), -theta, math.radians(self.roll_deg)]
        )
        object.__setattr__(self, "rotation", rotation)

    @property
    def e(self) -> np.ndarray:
        psi = math.radians(self.heading_deg)
        return np.array([math.cos(psi), math.sin(psi), 0.0])

    @property
    def velocity(self) -> np.ndarray:
        g = math.radians(self.gamma_deg)
        return self.speed_m_s * (math.cos(g) * self.e + math.sin(g) * np.array([0.0, 0.0, 1.0]))

    @property
    def omega(self) -> np.ndarray:
        """Pitch rate about e x up, plus a yaw rate and a roll rate the planar model ignores."""
        pitch_axis = np.cross(self.e, [0.0, 0.0, 1.0])
        nose = self.rotation.apply([1.0, 0.0, 0.0])
        return (
            math.radians(self.pitch_rate_deg_s) * pitch_axis
            + 0.01 * np.array([0.0, 0.0, 1.0])
            + 0.05 * nose
        )

    @property
    def quaternion(self) -> np.ndarray:
        return self.rotation.as_quat()  # (x, y, z, w)

    def position(self, t_s: float) -> np.ndarray:
        return np.array(self.start_m) + self.velocity * (t_s - self.t0_s)

    def messages(self, stamp_ns: int, twist_frame: str) -> tuple[PoseStamped, TwistStamped]:
        t = seconds(stamp_ns)
        pose = PoseStamped()
        pose.header = Header(stamp=stamp_msg(stamp_ns), frame_id=WORLD)
        p, q = self.position(t), self.quaternion
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, p)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = map(float, q)
        v, w = self.velocity, self.omega
        if twist_frame == BODY:
            v, w = self.rotation.inv().apply(v), self.rotation.inv().apply(w)
        twist = TwistStamped()
        twist.header = Header(stamp=stamp_msg(stamp_ns), frame_id=twist_frame)
        lin, ang = twist.twist.linear, twist.twist.angular
        lin.x, lin.y, lin.z = map(float, v)
        ang.x, ang.y, ang.z = map(float, w)
        return pose, twist


def expected_initial_conditions(
    position: np.ndarray, velocity: np.ndarray, quaternion: np.ndarray, omega: np.ndarray
) -> dict[str, float]:
    """The README's conventions ("From a 3-D state to the planar fall"), computed here from the
    state sent (not by the core)."""
    e = np.array([velocity[0], velocity[1], 0.0])
    e /= np.linalg.norm(e)
    up = np.array([0.0, 0.0, 1.0])
    gamma = math.atan2(velocity @ up, velocity @ e)
    nose = Rotation.from_quat(quaternion).apply([1.0, 0.0, 0.0])
    theta = math.atan2(nose @ up, nose @ e)
    alpha = math.remainder(theta - gamma, 2 * math.pi)
    if alpha == -math.pi:
        alpha = math.pi
    speed = float(np.linalg.norm(velocity))
    pitch_rate = float(omega @ np.cross(e, up))
    gamma_rate = MODEL.flight_path_rate(alpha, speed, gamma, float(position[2]))
    return {
        "alpha0_deg": math.degrees(alpha),
        "alphadot0_deg_s": math.degrees(pitch_rate - gamma_rate),
        "speed_m_s": speed,
        "gamma0_deg": math.degrees(gamma),
        "x0_m": 0.0,
        "z0_m": float(position[2]),
        "heading_deg": math.degrees(math.atan2(e[1], e[0])),
    }


def cli_forecast(ic: dict[str, Any], config: str) -> dict[str, Any]:
    """``tumble-forecast --json`` (in process) for the record's initial conditions, repr precision."""
    out = io.StringIO()
    with redirect_stdout(out):
        code = forecast_cli(cli_arguments(ic, config))
    assert code == 0, out.getvalue()
    return json.loads(out.getvalue())


def cli_arguments(ic: dict[str, Any], config: str) -> list[str]:
    return [
        "--json",
        "--params",
        config,
        f"--alpha0-deg={ic['alpha0_deg']!r}",
        f"--alphadot0-deg-s={ic['alphadot0_deg_s']!r}",
        f"--speed-m-s={ic['speed_m_s']!r}",
        f"--gamma0-deg={ic['gamma0_deg']!r}",
        f"--x0-m={ic['x0_m']!r}",
        f"--z0-m={ic['z0_m']!r}",
        "--model=exact",
        "--set=model.earth=flat",
    ]


def check_against_cli(record: dict[str, Any], config: str) -> dict[str, Any]:
    """The node's impact point is the vehicle position + X e, with X from the command line."""
    ic, impact = record["initial_conditions"], record["nominal_impact"]
    cli = cli_forecast(ic, config)
    assert cli["impact"] is True
    psi = math.radians(ic["heading_deg"])
    start = np.array(record["state"]["position_m"])
    expected = start + cli["impact_x_m"] * np.array([math.cos(psi), math.sin(psi), 0.0])
    expected[2] = PARAMETERS["ground_altitude_m"]
    got = np.array([impact["x_m"], impact["y_m"], impact["z_m"]])
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=IMPACT_TOL_M)
    # 1e-6 s: the CLI gets the initial conditions back from the record's decimal degrees, a
    # last-bit difference that the event polish turns into nanoseconds of fall time
    assert record["fall_time_s"] == pytest.approx(cli["fall_time_s"], abs=1e-6)
    assert record["fall_mode"] == cli["mode"]
    return cli


def check_initial_conditions(
    record: dict[str, Any], expected: dict[str, float], height_tol_m: float
) -> None:
    ic = record["initial_conditions"]
    for key in ("alpha0_deg", "gamma0_deg", "heading_deg"):
        assert ic[key] == pytest.approx(expected[key], abs=ANGLE_TOL_DEG), key
    assert ic["alphadot0_deg_s"] == pytest.approx(expected["alphadot0_deg_s"], abs=ANGLE_TOL_DEG)
    assert ic["speed_m_s"] == pytest.approx(expected["speed_m_s"], rel=1e-12)
    assert ic["x0_m"] == 0.0
    assert ic["z0_m"] == pytest.approx(expected["z0_m"], abs=height_tol_m)
    assert ic["plane_source"] == "velocity"


def same_point(msg_point: Any, impact: dict[str, float]) -> bool:
    return (
        abs(msg_point.x - impact["x_m"]) < 1e-9
        and abs(msg_point.y - impact["y_m"]) < 1e-9
        and abs(msg_point.z - impact["z_m"]) < 1e-9
    )


def terminate_at(probe: Any, stamp_ns: int) -> dict[str, Any]:
    """Publish a stamped termination and wait for its record."""
    before = {r["seq"] for r in probe.records()}
    probe.stamped_pub.publish(Header(stamp=stamp_msg(stamp_ns)))
    return probe.wait_record(
        lambda r: (
            r["seq"] not in before
            and r["termination_stamp_ns"] == stamp_ns
            and r["source"] == "stamped"
        )
    )


@contextmanager
def streaming(
    probe: Any, flight: Flight, twist_frame: str, rate_hz: float = 50.0
) -> Iterator[None]:
    """The flight published at ``rate_hz``, stamped with the probe's clock (the system time)."""

    def publish() -> None:
        pose, twist = flight.messages(probe.node.get_clock().now().nanoseconds, twist_frame)
        probe.pose_pub.publish(pose)
        probe.twist_pub.publish(twist)

    timer = probe.node.create_timer(1.0 / rate_hz, publish)
    try:
        yield
    finally:
        probe.node.destroy_timer(timer)


# --------------------------------------------------------------------------------------------
# Tests, in order: the first one sees the node before any state has arrived.
# --------------------------------------------------------------------------------------------


def test_the_executable_is_where_ros2_run_finds_it(predictor_install: Any, predictor: Any) -> None:
    assert predictor_install.executable.parent.parts[-2:] == ("lib", "tumble_ros")
    assert predictor.command[:4] == [
        str(predictor_install.executable),
        "--ros-args",
        "--params-file",
        str(predictor_install.config),
    ]
    predictor.assert_running()
    assert "ready:" in predictor.log()


def test_without_state_the_diagnostics_warn(probe: Any) -> None:
    level, message, values = probe.wait_diagnostic(lambda level, message, values: True)
    assert level == "WARN" and "no vehicle state" in message
    for key in ("state_age_s", "state_rate_hz", "last_solve_time_ms", "forecasts", "refused"):
        assert key in values
    assert values["ensemble_size"] == "256"  # the shipped ensemble.size


def test_a_termination_without_state_is_recorded_as_no_state(probe: Any) -> None:
    record = terminate_at(probe, 500 * NS)
    assert record["status"] == "no_state" and "no vehicle state" in record["reason"]
    assert record["initial_conditions"] is None and record["nominal_impact"] is None


SCENARIOS = [
    # heading, gamma (+ up, - down), alpha, twist frame
    (30.0, 35.0, 12.0, WORLD),
    (30.0, -25.0, -40.0, BODY),
    (150.0, 35.0, 170.0, BODY),
    (150.0, -25.0, 12.0, WORLD),
    (-100.0, 35.0, -40.0, WORLD),
    (-100.0, -25.0, 170.0, BODY),
    (30.0, 35.0, 12.0, BODY),
    (-100.0, -25.0, 12.0, WORLD),
]
_BATCH = 4  # scenarios per burst: 2 samples each, within the node's keep-last-10 queues


def test_stamped_terminations_match_tumble_forecast(probe: Any, predictor_install: Any) -> None:
    """Up and down, several headings, world- and body-frame twists: the node's impact is the CLI's.

    Each scenario is a 0.1 s segment of its own flight, 1.5 s from the next (beyond the 1 s
    state.max_age_s, so no lookup reaches a neighbour). Even scenarios terminate between the two
    samples (interpolated), odd ones 0.25 s after the second (propagated).
    """
    config = str(predictor_install.config)
    base_ns = 1000 * NS
    for first in range(0, len(SCENARIOS), _BATCH):
        batch = []
        for offset, (heading, gamma, alpha, frame) in enumerate(SCENARIOS[first : first + _BATCH]):
            t0_ns = base_ns + (first + offset) * 1_500_000_000
            flight = Flight(heading, gamma, alpha, t0_s=seconds(t0_ns))
            for stamp_ns in (t0_ns, t0_ns + NS // 10):
                pose, twist = flight.messages(stamp_ns, frame)
                probe.pose_pub.publish(pose)
                probe.twist_pub.publish(twist)
            batch.append((first + offset, flight, frame, t0_ns))
        probe.wait_state_received(seconds(batch[-1][3] + NS // 10))
        for index, flight, frame, t0_ns in batch:
            interpolated = index % 2 == 0
            instant_ns = t0_ns + (40_000_000 if interpolated else 350_000_000)
            record = terminate_at(probe, instant_ns)
            label = f"scenario {index} {SCENARIOS[index]}"
            assert record["status"] == "ok", (label, record)
            state = record["state"]
            assert state["method"] == ("interpolated" if interpolated else "propagated"), label
            expected_poses = [seconds(t0_ns), seconds(t0_ns + NS // 10)]
            assert state["pose_stamps_s"] == (
                expected_poses if interpolated else expected_poses[1:]
            )
            assert state["twist_frame"] == ("body" if frame == BODY else "world")
            instant = seconds(instant_ns)
            expected = expected_initial_conditions(
                flight.position(instant), flight.velocity, flight.quaternion, flight.omega
            )
            check_initial_conditions(record, expected, HEIGHT_TOL_M)
            np.testing.assert_allclose(
                state["position_m"], flight.position(instant), rtol=1e-12, atol=1e-6
            )
            check_against_cli(record, config)
            impact = record["nominal_impact"]
            point = probe.wait_for(
                "debris/nominal_impact", lambda m, impact=impact: same_point(m.point, impact)
            )
            assert point.header.frame_id == WORLD
            # stamped with the termination instant; the predicted impact time is the record's
            assert stamp_ns_of(point.header.stamp) == instant_ns
            fall_s = record["fall_time_s"]
            assert record["nominal_impact"]["stamp_s"] == pytest.approx(
                seconds(instant_ns) + fall_s, abs=1e-6
            )


def test_the_command_line_as_a_process_agrees(probe: Any, predictor_install: Any) -> None:
    """One record through the installed ``tumble-forecast`` executable itself."""
    if not predictor_install.cli.is_file():
        pytest.skip("tumble-forecast is not installed")
    record = next(r for r in reversed(probe.records()) if r["status"] == "ok")
    config = str(predictor_install.config)
    done = subprocess.run(
        [str(predictor_install.cli), *cli_arguments(record["initial_conditions"], config)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == cli_forecast(record["initial_conditions"], config)


def test_a_stamped_termination_in_the_past_uses_the_state_of_that_instant(probe: Any) -> None:
    """A curving, accelerating, rotating trajectory at 10 Hz; terminate between two samples."""
    t0_ns = 2000 * NS
    states: list[VehicleState] = []
    for k in range(6):
        stamp_ns = t0_ns + k * NS // 10
        t = 0.1 * k
        heading = math.radians(20.0 + 15.0 * t)
        gamma = math.radians(30.0 - 20.0 * t)
        speed = 500.0 + 40.0 * t
        velocity = speed * np.array(
            [
                math.cos(gamma) * math.cos(heading),
                math.cos(gamma) * math.sin(heading),
                math.sin(gamma),
            ]
        )
        position = np.array(
            [3000.0 + 480.0 * t, 900.0 + 150.0 * t, 12000.0 + 200.0 * t - 30 * t * t]
        )
        attitude = Rotation.from_euler(
            "ZYX", [heading, -(gamma + math.radians(8.0 + 10.0 * t)), 0.3 * t]
        )
        omega = np.array([0.02, -0.05 - 0.01 * k, 0.004])
        pose = PoseStamped()
        pose.header = Header(stamp=stamp_msg(stamp_ns), frame_id=WORLD)
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, position)
        q = attitude.as_quat()
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = map(float, q)
        twist = TwistStamped()
        twist.header = Header(stamp=stamp_msg(stamp_ns), frame_id=WORLD)
        twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z = map(float, velocity)
        twist.twist.angular.x, twist.twist.angular.y, twist.twist.angular.z = map(float, omega)
        probe.pose_pub.publish(pose)
        probe.twist_pub.publish(twist)
        states.append(VehicleState(seconds(stamp_ns), position, velocity, q, omega))
    probe.wait_state_received(states[-1].stamp_s)

    instant_ns = t0_ns + 230_000_000  # between the samples at 0.2 s and 0.3 s
    record = terminate_at(probe, instant_ns)
    assert record["status"] == "ok", record
    assert record["state"]["method"] == "interpolated"
    assert record["state"]["pose_stamps_s"] == [states[2].stamp_s, states[3].stamp_s]
    expected = forecast_termination(
        interpolate_states(states[2], states[3], seconds(instant_ns)), MODEL, ORIGIN
    )
    assert expected.impact_point_m is not None
    impact = record["nominal_impact"]
    np.testing.assert_allclose(
        [impact["x_m"], impact["y_m"], impact["z_m"]], expected.impact_point_m, atol=IMPACT_TOL_M
    )
    assert record["fall_time_s"] == pytest.approx(expected.forecast.fall_time_s, abs=1e-9)
    assert record["initial_conditions"]["alpha0_deg"] == pytest.approx(
        math.degrees(expected.initial_state.alpha0_rad), abs=ANGLE_TOL_DEG
    )
    # The nearest sample alone would give another answer: the interpolation mattered.
    nearest = forecast_termination(states[2], MODEL, ORIGIN)
    assert nearest.impact_point_m is not None
    assert np.linalg.norm(nearest.impact_point_m - expected.impact_point_m) > 1.0


def test_terminations_out_of_reach_are_refused_as_stale(probe: Any) -> None:
    latest_ns = 2000 * NS + 5 * NS // 10
    late = terminate_at(probe, latest_ns + 3 * NS)
    assert late["status"] == "stale_state" and "state.max_age_s" in late["reason"]
    early = terminate_at(probe, 1990 * NS)
    assert early["status"] == "stale_state" and "before the oldest" in early["reason"]


def test_a_termination_on_the_topic_publishes_every_output(
    probe: Any, predictor_install: Any
) -> None:
    flight = Flight(60.0, 40.0, 15.0, start_m=(-800.0, 400.0, 9000.0), t0_s=time.time())
    with streaming(probe, flight, BODY):
        probe.wait_diagnostic(lambda level, message, values: level == "OK", timeout_s=15.0)
        before = {r["seq"] for r in probe.records()}
        probe.termination_pub.publish(Empty())
        record = probe.wait_record(lambda r: r["seq"] not in before and r["source"] == "topic")
    assert record["status"] == "ok", record
    assert record["state"]["method"] in ("propagated", "interpolated")
    assert record["state"]["age_s"] < 0.5
    instant = seconds(record["termination_stamp_ns"])
    expected = expected_initial_conditions(
        flight.position(instant), flight.velocity, flight.quaternion, flight.omega
    )
    check_initial_conditions(record, expected, LIVE_POSITION_TOL_M)
    check_against_cli(record, str(predictor_install.config))
    impact = record["nominal_impact"]
    fall_ns = round(record["fall_time_s"] * NS)
    impact_ns = record["termination_stamp_ns"] + fall_ns

    point = probe.wait_for("debris/nominal_impact", lambda m: same_point(m.point, impact))
    # Every output of the forecast carries the termination instant in its header (tf2, RViz,
    # message filters); the predicted times are in the path's poses and the record.
    termination_ns = record["termination_stamp_ns"]
    assert stamp_ns_of(point.header.stamp) == termination_ns
    points = probe.wait_for(
        "debris/impact_points", lambda m: m.poses and same_point(m.poses[0].position, impact)
    )
    assert stamp_ns_of(points.header.stamp) == termination_ns
    # nominal first, then every ensemble member that landed (all of them here)
    assert len(points.poses) == record["ensemble_size"] == 256
    fix = probe.wait_for(
        "debris/impact_fix", lambda m: abs(m.latitude - impact["latitude_deg"]) < 1e-12
    )
    assert fix.longitude == pytest.approx(impact["longitude_deg"], abs=1e-12)
    assert fix.altitude == pytest.approx(impact["altitude_m"], abs=1e-9)
    # the ensemble's spread gives the covariance (issue 4)
    assert fix.position_covariance_type == NavSatFix.COVARIANCE_TYPE_KNOWN
    assert stamp_ns_of(fix.header.stamp) == termination_ns
    path = probe.wait_for(
        "debris/path",
        lambda m: (
            m.poses and stamp_ns_of(m.poses[0].header.stamp) == record["termination_stamp_ns"]
        ),
    )
    assert stamp_ns_of(path.header.stamp) == termination_ns
    stamps = [stamp_ns_of(p.header.stamp) for p in path.poses]
    assert stamps == sorted(stamps) and abs(stamps[-1] - impact_ns) <= 1000
    last = path.poses[-1].pose.position
    assert [last.x, last.y, last.z] == pytest.approx(
        [impact["x_m"], impact["y_m"], impact["z_m"]], abs=1e-3
    )
    first = path.poses[0].pose.position
    assert [first.x, first.y, first.z] == pytest.approx(record["state"]["position_m"], abs=1e-6)
    q = path.poses[0].pose.orientation
    assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, rel_tol=1e-12)
    markers = probe.wait_for(
        "debris/markers",
        lambda m: any(f"seq {record['seq']}:" in marker.text for marker in m.markers),
    )
    # the termination's markers, beside the live footprint and IIP once a refresh has run
    assert {(m.ns, m.id) for m in markers.markers} >= {
        ("impact_points", 0),
        ("fall_path", 0),
        ("summary", 0),
    }
    assert all(m.header.frame_id == WORLD for m in markers.markers)

    # Latched: a console that joins now still gets every output of this forecast.
    assert same_point(probe.wait_late("debris/nominal_impact").point, impact)
    assert same_point(probe.wait_late("debris/impact_points").poses[0].position, impact)
    assert probe.wait_late("debris/impact_fix").latitude == fix.latitude
    assert len(probe.wait_late("debris/path").poses) == len(path.poses)
    late_markers = probe.wait_late("debris/markers").markers
    assert any(f"seq {record['seq']}:" in m.text for m in late_markers)
    late_record = json.loads(probe.wait_late("debris/forecast").data)
    assert late_record["seq"] <= record["seq"]  # the oldest of the last 100 comes first


def test_the_service_answers_with_a_summary_or_why_not(probe: Any) -> None:
    flight = Flight(-150.0, -10.0, 5.0, t0_s=time.time())
    with streaming(probe, flight, WORLD):
        probe.wait_diagnostic(lambda level, message, values: level == "OK", timeout_s=15.0)
        answer = probe.call_terminate()
    assert answer.success, answer.message
    record = probe.wait_record(
        lambda r: r["source"] == "service" and f"seq {r['seq']}:" in answer.message
    )
    assert record["status"] == "ok"
    assert "impact at" in answer.message and record["fall_mode"] in answer.message
    # The stream has stopped: after state.max_age_s the state is stale.
    probe.wait_diagnostic(lambda level, message, values: "stale" in message, timeout_s=5.0)
    refused = probe.call_terminate()
    assert not refused.success and "stale_state" in refused.message


def test_bad_input_is_counted_and_warned_without_stopping_the_node(
    probe: Any, predictor: Any
) -> None:
    flight = Flight(0.0, 20.0)
    stamp_ns = int(time.time() * NS)
    nan_pose, twist = flight.messages(stamp_ns, WORLD)
    nan_pose.pose.position.x = math.nan
    zero_pose, _ = flight.messages(stamp_ns, WORLD)
    zero_pose.pose.orientation.x = zero_pose.pose.orientation.y = 0.0
    zero_pose.pose.orientation.z = zero_pose.pose.orientation.w = 0.0
    foreign_pose, foreign_twist = flight.messages(stamp_ns, "odom")
    foreign_pose.header.frame_id = "odom"
    inf_twist = TwistStamped(header=twist.header)
    inf_twist.twist.angular.z = math.inf
    before = probe.wait_diagnostic(lambda level, message, values: True)[2]
    for msg in (nan_pose, zero_pose, foreign_pose):
        probe.pose_pub.publish(msg)
    for msg in (foreign_twist, inf_twist):
        probe.twist_pub.publish(msg)
    rejected = int(before["inputs_rejected"]) + 5
    level, message, values = probe.wait_diagnostic(
        lambda level, message, values: int(values["inputs_rejected"]) >= rejected
    )
    assert level == "WARN" and "rejected" in message
    predictor.wait_for_log("ignoring vehicle state")
    predictor.assert_running()


def test_every_termination_has_its_record(probe: Any) -> None:
    seqs = sorted(r["seq"] for r in probe.records())
    assert seqs == list(range(1, len(seqs) + 1))
    statuses = {r["status"] for r in probe.records()}
    assert {"ok", "no_state", "stale_state"} <= statuses
