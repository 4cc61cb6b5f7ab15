"""The predictor's parameters over the ROS parameter services, and coalesced terminations.

Descriptors come from the schema; a bad value is refused with a reason, logged, and the old value
kept; a good one rebuilds the model for the next forecast. Terminations that arrive while a slow
forecast runs are coalesced into the next one, each with its own record.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from node_helpers import NS, stamp_msg
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from std_msgs.msg import Header

pytestmark = pytest.mark.ros

SEGMENT_NS = 100 * NS  # the state used throughout: samples at 100.0 s and 100.1 s


def feed_state(probe: Any) -> None:
    """A vehicle climbing east-north-east at 300 m/s from 5 km, world-frame twist."""
    gamma, theta, heading = math.radians(40.0), math.radians(50.0), math.radians(20.0)
    for stamp_ns in (SEGMENT_NS, SEGMENT_NS + NS // 10):
        t = (stamp_ns - SEGMENT_NS) / NS
        velocity = [
            300 * math.cos(gamma) * math.cos(heading),
            300 * math.cos(gamma) * math.sin(heading),
            300 * math.sin(gamma),
        ]
        pose = PoseStamped()
        pose.header = Header(stamp=stamp_msg(stamp_ns), frame_id="map")
        pose.pose.position.x = velocity[0] * t
        pose.pose.position.y = velocity[1] * t
        pose.pose.position.z = 5000.0 + velocity[2] * t
        # heading then pitch up by theta: q = qz(heading) * qy(-theta)
        cz, sz = math.cos(heading / 2), math.sin(heading / 2)
        cy, sy = math.cos(-theta / 2), math.sin(-theta / 2)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = -sz * sy, cz * sy, sz * cy, cz * cy
        twist = TwistStamped()
        twist.header = Header(stamp=stamp_msg(stamp_ns), frame_id="map")
        twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z = velocity
        probe.pose_pub.publish(pose)
        probe.twist_pub.publish(twist)
    probe.wait_state_received((SEGMENT_NS + NS // 10) / NS)


def terminate(probe: Any, offset_ms: int) -> dict[str, Any]:
    stamp_ns = SEGMENT_NS + offset_ms * 1_000_000
    before = {r["seq"] for r in probe.records()}
    probe.stamped_pub.publish(Header(stamp=stamp_msg(stamp_ns)))
    return probe.wait_record(
        lambda r: r["seq"] not in before and r["termination_stamp_ns"] == stamp_ns
    )


def test_descriptors_come_from_the_schema(probe: Any) -> None:
    names = [
        "vehicle.mass_kg",
        "origin.latitude_deg",
        "ensemble.size",
        "model.kind",
    ]
    mass, latitude, size, kind = probe.describe(names)
    assert mass.type == ParameterType.PARAMETER_DOUBLE
    assert "[kg]" in mass.description and mass.additional_constraints == "> 0"
    assert mass.floating_point_range[0].from_value == 0.0
    assert not mass.read_only
    assert (
        latitude.floating_point_range[0].from_value,
        latitude.floating_point_range[0].to_value,
    ) == (
        -90.0,
        90.0,
    )
    assert (size.integer_range[0].from_value, size.integer_range[0].to_value) == (1, 100000)
    assert kind.type == ParameterType.PARAMETER_STRING
    assert kind.additional_constraints == "one of exact, free_fall"


@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("vehicle.mass_kg", -5.0, "must be > 0 kg"),  # refused by the descriptor's range
        ("vehicle.mass_kg", 0.0, "must be > 0 kg"),  # inside the range, refused by the schema
        ("vehicle.mass_kg", "heavy", "expected a double"),
        ("model.kind", "warp", "must be one of exact, free_fall"),
        ("ensemble.debris_catalogue", "/no/such/catalogue.csv", "ensemble.debris_catalogue"),
        # the 3-D model of the default round Earth refuses the printed, signed wake
        ("model.wake", "signed", "signed"),
        ("vehicle.aero_table", "/no/such/table.csv", "cannot read aero table"),
    ],
)
def test_a_bad_value_is_refused_and_the_old_one_kept(
    probe: Any, predictor: Any, name: str, value: Any, words: str
) -> None:
    old = probe.get_parameter(name)
    (result,) = probe.set_parameters([Parameter(name, value=value)])
    assert not result.successful
    assert result.reason  # rclpy's (type, range) or the schema's own
    assert probe.get_parameter(name) == old
    predictor.wait_for_log(f"parameter change refused: {name}")
    assert words in predictor.log()


def test_a_change_rebuilds_the_model_for_the_next_forecast(probe: Any) -> None:
    feed_state(probe)
    exact = terminate(probe, 50)
    assert exact["status"] == "ok" and exact["model"] == "exact" and exact["root"] is None
    results = probe.set_parameters(
        [Parameter("model.kind", value="free_fall"), Parameter("model.root", value="plus")]
    )
    assert all(r.successful for r in results), [r.reason for r in results]
    try:
        free_fall = terminate(probe, 50)
        assert free_fall["status"] == "ok"
        assert (free_fall["model"], free_fall["root"]) == ("free_fall", "plus")
        assert free_fall["parameters_hash"] != exact["parameters_hash"]
        assert free_fall["nominal_impact"]["x_m"] != exact["nominal_impact"]["x_m"]
    finally:
        probe.set_parameters(
            [Parameter("model.kind", value="exact"), Parameter("model.root", value="physical")]
        )
    assert terminate(probe, 50)["parameters_hash"] == exact["parameters_hash"]


def test_an_integer_for_a_double_is_taken_as_that_double(probe: Any) -> None:
    (result,) = probe.set_parameters([Parameter("vehicle.mass_kg", value=700000)])
    try:
        assert result.successful, result.reason
        value = probe.get_parameter("vehicle.mass_kg")
        assert isinstance(value, float) and value == 700000.0
    finally:
        probe.set_parameters([Parameter("vehicle.mass_kg", value=780000.0)])


def test_terminations_during_a_forecast_are_coalesced_never_dropped(probe: Any) -> None:
    """With a 2 ms step limit a forecast takes about half a second: a burst piles up. (The
    ensemble is cut to 16 members meanwhile: at that step the default 256 take seconds each.)"""
    feed_state(probe)
    results = probe.set_parameters(
        [Parameter("model.max_step_s", value=0.002), Parameter("ensemble.size", value=16)]
    )
    assert all(r.successful for r in results), [r.reason for r in results]
    try:
        first_seq = max((r["seq"] for r in probe.records()), default=0) + 1
        stamps = [SEGMENT_NS + k * 10_000_000 for k in range(1, 7)]
        for stamp_ns in stamps:
            probe.stamped_pub.publish(Header(stamp=stamp_msg(stamp_ns)))
        seqs = range(first_seq, first_seq + len(stamps))
        burst = [probe.wait_record(lambda r, s=seq: r["seq"] == s, timeout_s=30.0) for seq in seqs]
        assert [r["termination_stamp_ns"] for r in burst] == stamps
        assert burst[-1]["status"] == "ok"  # the newest is always forecast
        coalesced = [r for r in burst if r["status"] == "coalesced"]
        assert coalesced, "a burst during a half-second forecast must coalesce"
        answered = {r["seq"]: r for r in burst if r["status"] == "ok"}
        for record in coalesced:
            assert record["coalesced_into"] in answered
            assert record["coalesced_into"] > record["seq"]
            assert str(record["coalesced_into"]) in record["reason"]
    finally:
        probe.set_parameters(
            [Parameter("model.max_step_s", value=0.0), Parameter("ensemble.size", value=256)]
        )
