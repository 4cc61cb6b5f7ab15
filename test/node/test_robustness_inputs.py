"""Bad vehicle state over DDS: the running ``predictor`` refuses or corrects it, says why, and
the next good input is forecast correctly (docs/robustness.md, "Inputs").

Each test feeds its own 0.1 s segment of a straight flight, 2 s after the previous one (beyond
``state.max_age_s``, within the 10 s history), so no lookup reaches a neighbour. Rejections share
one rate-limited log line (2 s), so each test checks the reason in the diagnostics
(``last_rejection``), and one test checks that the log is rate-limited.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from node_helpers import (
    BODY,
    NS,
    WORLD,
    Flight,
    assert_impact,
    assert_latched,
    forecast_good_state,
    latest_diagnostic,
    rejected_count,
    seconds,
    terminate_at,
    terminate_once_received,
    until,
    uses_poses,
    wait_diagnostic_since,
    wait_log_count,
    wait_rejections,
)

from tumble_ros.forecast.planar_state import interpolate_states

pytestmark = pytest.mark.ros

BASE_NS = 20_000 * NS
SEGMENT_NS = 2 * NS
_segments = iter(range(1, 10_000))


def next_segment() -> int:
    """The start stamp of a fresh segment, 2 s after the previous one."""
    return BASE_NS + next(_segments) * SEGMENT_NS


def reject_one(
    probe: Any, publish: Any, words: str, predictor: Any | None = None
) -> dict[str, str]:
    """Publish one bad message; the diagnostics count it and give its reason."""
    before = rejected_count(probe)
    publish()
    level, message, values = probe.wait_diagnostic(
        lambda level, message, values: (
            int(values["inputs_rejected"]) > before and words in values["last_rejection"]
        )
    )
    assert int(values["inputs_rejected"]) == before + 1, values
    if predictor is not None:
        predictor.assert_running()
    return values


def test_the_first_rejection_is_logged_and_warned(probe: Any, predictor: Any) -> None:
    flight = Flight(next_segment())
    bad = flight.pose(flight.t0_ns)
    bad.pose.position.y = math.nan
    before = rejected_count(probe)
    start = len(probe.messages("/diagnostics"))
    probe.pose_pub.publish(bad)
    # published at once (on change): WARN until the next status
    level, message, values = wait_diagnostic_since(
        probe, start, lambda level, message, values: "rejected" in message
    )
    assert level == "WARN" and "vehicle state messages rejected" in message
    assert int(values["inputs_rejected"]) == before + 1
    assert "position_m is not finite" in values["last_rejection"]
    predictor.wait_for_log("ignoring vehicle state: vehicle/pose: position_m is not finite")
    forecast_good_state(probe, next_segment())


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("position.x", math.nan, "vehicle/pose: position_m is not finite"),
        ("orientation.w", math.inf, "vehicle/pose: orientation_xyzw is not finite"),
    ],
)
def test_a_pose_with_nan_or_inf_is_rejected(
    probe: Any, predictor: Any, field: str, value: float, words: str
) -> None:
    flight = Flight(next_segment())
    bad = flight.pose(flight.t0_ns)
    part, name = field.split(".")
    setattr(getattr(bad.pose, part), name, value)
    reject_one(probe, lambda: probe.pose_pub.publish(bad), words, predictor)
    forecast_good_state(probe, next_segment())


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("linear.y", math.nan, "vehicle/twist: linear_m_s is not finite"),
        ("angular.x", -math.inf, "vehicle/twist: angular_rad_s is not finite"),
    ],
)
def test_a_twist_with_nan_or_inf_is_rejected(
    probe: Any, predictor: Any, field: str, value: float, words: str
) -> None:
    flight = Flight(next_segment())
    bad = flight.twist(flight.t0_ns)
    part, name = field.split(".")
    setattr(getattr(bad.twist, part), name, value)
    reject_one(probe, lambda: probe.twist_pub.publish(bad), words, predictor)
    forecast_good_state(probe, next_segment())


@pytest.mark.parametrize(
    ("quaternion", "words"),
    [
        ((0.0, 0.0, 0.0, 0.0), "orientation_xyzw is a zero quaternion"),
        ((1e-13, 0.0, 0.0, 0.0), "orientation_xyzw is a zero quaternion"),
        ((1e200, 0.0, 0.0, 1e200), "orientation_xyzw is too large to normalise"),
    ],
    ids=["zero", "near-zero", "overflowing"],
)
def test_a_zero_or_unnormalisable_quaternion_is_rejected(
    probe: Any, predictor: Any, quaternion: tuple[float, ...], words: str
) -> None:
    flight = Flight(next_segment())
    bad = flight.pose(flight.t0_ns)
    o = bad.pose.orientation
    o.x, o.y, o.z, o.w = quaternion
    reject_one(probe, lambda: probe.pose_pub.publish(bad), words, predictor)
    forecast_good_state(probe, next_segment())


def test_a_non_normalised_quaternion_is_normalised_and_forecast(probe: Any, predictor: Any) -> None:
    """Twice the unit quaternion (exactly the same attitude once normalised): logged, used."""
    flight = Flight(next_segment(), heading_deg=-60.0)
    second = flight.t0_ns + NS // 10
    poses = [flight.pose(flight.t0_ns), flight.pose(second)]
    for pose in poses:
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = 2 * o.x, 2 * o.y, 2 * o.z, 2 * o.w
        probe.pose_pub.publish(pose)
        probe.twist_pub.publish(
            flight.twist(pose.header.stamp.sec * NS + pose.header.stamp.nanosec)
        )
    instant = flight.t0_ns + 50_000_000
    record = terminate_once_received(probe, instant, uses_poses(flight.t0_ns, second))
    predictor.assert_running()  # said in the log and the diagnostics: see the "not-unit" case below
    expected = interpolate_states(
        flight.state(flight.t0_ns), flight.state(second), seconds(instant)
    )
    assert_impact(record, expected)


def test_zero_speed_is_forecast_from_the_speed_floor(probe: Any) -> None:
    """At rest at 4 km, nose 60 deg up: released at 0.01 m/s, plane from the body axis."""
    flight = Flight(next_segment(), speed_m_s=0.0, heading_deg=110.0, gamma_deg=0.0, alpha_deg=60.0)
    second = flight.t0_ns + NS // 10
    for stamp_ns in (flight.t0_ns, second):
        probe.pose_pub.publish(flight.pose(stamp_ns))
        probe.twist_pub.publish(flight.twist(stamp_ns))
    record = terminate_once_received(
        probe, flight.t0_ns + 50_000_000, uses_poses(flight.t0_ns, second)
    )
    assert record["status"] == "ok", record
    initial = record["initial_conditions"]
    assert initial["speed_floor_applied"] is True and initial["speed_m_s"] == 0.01
    assert initial["plane_source"] == "body_axis"
    assert initial["heading_deg"] == pytest.approx(110.0, abs=1e-9)
    assert_impact(record, flight.state(flight.t0_ns + 50_000_000))
    forecast_good_state(probe, next_segment())


def test_a_twist_in_an_unknown_frame_is_rejected(probe: Any, predictor: Any) -> None:
    flight = Flight(next_segment())
    bad = flight.twist(flight.t0_ns, frame_id="odom")
    values = reject_one(
        probe, lambda: probe.twist_pub.publish(bad), "vehicle/twist in frame 'odom'", predictor
    )
    assert f"expected {WORLD!r} (world) or {BODY!r} (body)" in values["last_rejection"]
    forecast_good_state(probe, next_segment())


@pytest.mark.parametrize("frame", ["odom", ""])
def test_a_pose_in_a_frame_other_than_the_world_frame_is_rejected(
    probe: Any, predictor: Any, frame: str
) -> None:
    flight = Flight(next_segment())
    bad = flight.pose(flight.t0_ns, frame_id=frame)
    values = reject_one(
        probe, lambda: probe.pose_pub.publish(bad), f"vehicle/pose in frame {frame!r}", predictor
    )
    assert f"expected the world frame {WORLD!r}" in values["last_rejection"]
    forecast_good_state(probe, next_segment())


@pytest.mark.parametrize(
    ("sec", "nanosec", "words"),
    [(0, 0, "header.stamp is zero (unset)"), (-5, 0, "header.stamp is negative")],
    ids=["zero", "negative"],
)
def test_a_zero_or_negative_stamp_is_rejected(
    probe: Any, predictor: Any, sec: int, nanosec: int, words: str
) -> None:
    """Before this change, one zero-stamped sample cleared the whole state history."""
    good = forecast_good_state(probe, next_segment())
    for bad, publisher in (
        (Flight(0).pose(0), probe.pose_pub),
        (Flight(0).twist(0), probe.twist_pub),
    ):
        bad.header.stamp.sec, bad.header.stamp.nanosec = sec, nanosec
        reject_one(probe, lambda bad=bad, publisher=publisher: publisher.publish(bad), words)
    # the history is intact: the same termination again gives the same forecast
    again = terminate_at(probe, good["termination_stamp_ns"])
    assert again["nominal_impact"] == good["nominal_impact"]
    forecast_good_state(probe, next_segment())


def test_samples_out_of_order_are_sorted_in(probe: Any) -> None:
    """Stamps 0, 0.2, then 0.1: a termination at 0.13 interpolates between 0.1 and 0.2."""
    flight = Flight(next_segment(), heading_deg=200.0)
    for offset in (0, 2, 1):
        stamp = flight.t0_ns + offset * NS // 10
        probe.pose_pub.publish(flight.pose(stamp))
        probe.twist_pub.publish(flight.twist(stamp))
    instant = flight.t0_ns + 130_000_000
    first, second = flight.t0_ns + NS // 10, flight.t0_ns + 2 * NS // 10
    record = terminate_once_received(probe, instant, uses_poses(first, second))
    assert_impact(
        record, interpolate_states(flight.state(first), flight.state(second), seconds(instant))
    )


def test_a_duplicated_stamp_replaces_the_sample(probe: Any) -> None:
    """The same stamp twice, the second from another flight: the second is used."""
    first = Flight(next_segment(), heading_deg=10.0)
    second = Flight(first.t0_ns, heading_deg=80.0, speed_m_s=250.0)
    for flight in (first, second):
        probe.pose_pub.publish(flight.pose(flight.t0_ns))
        probe.twist_pub.publish(flight.twist(flight.t0_ns))
    speed = second.speed_m_s
    record = terminate_once_received(
        probe,
        first.t0_ns,
        lambda r: (
            r.get("state") is not None
            and abs(math.hypot(*r["state"]["velocity_m_s"]) - speed) < 1e-9
        ),
    )
    assert record["state"]["method"] == "sample"
    assert_impact(record, second.state(first.t0_ns))


def test_a_lone_sample_far_in_the_future_does_not_wipe_the_history(probe: Any) -> None:
    """Before this change one sample stamped an hour ahead pushed every other sample out."""
    good = forecast_good_state(probe, next_segment())
    wild = Flight(good["termination_stamp_ns"] + 3600 * NS)
    probe.pose_pub.publish(wild.pose(wild.t0_ns))
    # the next good input (on the same topic, so after the wild one) ...
    forecast_good_state(probe, good["termination_stamp_ns"] + 2 * NS)
    # ... and the earlier state is still there: the same termination, the same answer
    again = terminate_at(probe, good["termination_stamp_ns"])
    assert again["nominal_impact"] == good["nominal_impact"]


def test_a_stream_stamped_ahead_of_the_clock_is_used(probe: Any) -> None:
    """A replay faster than real time without use_sim_time runs ahead of the node's clock: its
    stamped terminations are forecast all the same."""
    ahead_ns = probe.node.get_clock().now().nanoseconds + 30 * NS
    record = forecast_good_state(probe, ahead_ns, heading_deg=-20.0)
    assert record["status"] == "ok"
    forecast_good_state(probe, next_segment())  # and back: the clock went back 30 s


def test_pose_and_twist_far_apart_in_time_give_no_usable_state(probe: Any) -> None:
    flight = Flight(next_segment())
    counts = probe.wait_diagnostic(lambda level, message, values: True)[2]
    probe.pose_pub.publish(flight.pose(flight.t0_ns))
    probe.twist_pub.publish(flight.twist(flight.t0_ns + 1_500_000_000))
    probe.wait_diagnostic(
        lambda level, message, values: (
            int(values["poses_received"]) > int(counts["poses_received"])
            and int(values["twists_received"]) > int(counts["twists_received"])
        )
    )
    record = terminate_at(probe, flight.t0_ns)
    assert record["status"] == "stale_state", record
    assert record["initial_conditions"] is None
    forecast_good_state(probe, next_segment())


def test_rejections_are_rate_limited_in_the_log(probe: Any, predictor: Any) -> None:
    """50 bad poses within 0.1 s: counted, at most a couple of log lines (one per 2 s).

    (The node's best-effort keep-last-10 subscription may lose some of a burst: not the point.)
    """
    text = "ignoring vehicle state"
    lines_before = predictor.log().count(text)
    before = rejected_count(probe)
    flight = Flight(next_segment())
    for k in range(50):
        bad = flight.pose(flight.t0_ns + k * 1_000_000)
        bad.pose.position.x = math.nan
        probe.pose_pub.publish(bad)
        time.sleep(0.002)
    # a loaded machine's best-effort reader may drop most of the burst: enough to count
    wait_rejections(probe, before + 10)
    assert predictor.log().count(text) - lines_before <= 2
    forecast_good_state(probe, next_segment())


# -- said in the log and the diagnostics ------------------------------------------------------------


def _out_of_order(probe: Any, flight: Flight) -> None:
    # Only the poses out of order, and only once the node holds the twists: pose and twist come
    # on two readers, whose waiting samples the executor may take poses first, and a pose with no
    # twist near it is noted too ("no twist within ..."), ahead of "out of order" in the note.
    twists = int(latest_diagnostic(probe)["twists_received"])
    for offset in (0, 1, 2):
        probe.twist_pub.publish(flight.twist(flight.t0_ns + offset * NS // 10))
    until(
        lambda: int(latest_diagnostic(probe)["twists_received"]) >= twists + 3,
        10.0,
        "the node to take the three twists",
    )
    for offset in (0, 2, 1):
        probe.pose_pub.publish(flight.pose(flight.t0_ns + offset * NS // 10))


def _duplicate(probe: Any, flight: Flight) -> None:
    probe.pose_pub.publish(flight.pose(flight.t0_ns))
    for _ in range(2):
        probe.twist_pub.publish(flight.twist(flight.t0_ns))


def _ahead(probe: Any, flight: Flight) -> None:
    now_ns = probe.node.get_clock().now().nanoseconds
    probe.pose_pub.publish(Flight(now_ns + 30 * NS).pose(now_ns + 30 * NS))


def _not_unit(probe: Any, flight: Flight) -> None:
    probe.twist_pub.publish(flight.twist(flight.t0_ns))
    pose = flight.pose(flight.t0_ns)
    pose.pose.orientation.w *= 3.0
    probe.pose_pub.publish(pose)


def _far_apart(probe: Any, flight: Flight) -> None:
    probe.pose_pub.publish(flight.pose(flight.t0_ns))
    probe.twist_pub.publish(flight.twist(flight.t0_ns + 1_500_000_000))


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (_out_of_order, "vehicle/pose: out of order (0.100 s older than the newest pose)"),
        (_duplicate, "vehicle/twist: same stamp as a twist held"),
        (_ahead, "s ahead of the clock"),
        (_not_unit, "not a unit quaternion"),
        (_far_apart, "vehicle/twist: no pose within state.max_age_s"),
    ],
    ids=["out-of-order", "duplicated", "ahead-of-the-clock", "not-unit", "far-apart"],
)
def test_unusual_input_is_said_in_the_log_and_the_diagnostics(
    probe: Any, predictor: Any, make: Any, words: str
) -> None:
    values = probe.wait_diagnostic(lambda level, message, values: True)[2]
    assert "inputs_noted" in values, "node change A: no inputs_noted in the diagnostics"
    before = int(values["inputs_noted"])
    start = len(probe.messages("/diagnostics"))
    make(probe, Flight(next_segment()))
    level, message, values = wait_diagnostic_since(
        probe,
        start,
        lambda level, message, values: (
            int(values["inputs_noted"]) > before and words in values["last_note"]
        ),
    )
    assert level == "WARN" and "see last_note" in message
    wait_log_count(predictor, "[predictor]: vehicle state: ", 1)
    forecast_good_state(probe, next_segment())


# -- last ---------------------------------------------------------------------------------------


def test_after_all_that_the_last_good_forecast_is_latched(probe: Any, predictor: Any) -> None:
    good = forecast_good_state(probe, next_segment(), heading_deg=75.0)
    bad = Flight(next_segment()).pose(0)
    bad.header.stamp.sec = 0
    probe.pose_pub.publish(bad)
    assert_latched(probe, good)
    predictor.assert_running()
