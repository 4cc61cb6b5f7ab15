"""Recorded flights through the running node: tumble-replay into the predictor.

The last 15 s of the bundled demo bag (its stamped termination among them) are replayed at 5x
into the installed node twice: the whole 140 s ascent would only add states long before the
termination instant, which the node keeps but does not use for it. The stamped termination fixes the instant whatever the DDS delivery order, so both
replays must give the same forecast, equal to the core's offline forecast of the recorded
state at that instant.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from node_helpers import replay_bag

from tumble_ros.bag.io import add_topic, create_bag, demo_flight_path, open_bag
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.state_history import PoseSample, StateHistory, TwistSample
from tumble_ros.forecast.termination import forecast_termination
from tumble_ros.parameters import default_parameters
from tumble_ros.physics import FallModel

RATE = 5.0
#: How much of the end of the demo bag is replayed, s.
TAIL_S = 15.0


def _stamp(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _offline_forecast() -> tuple[float, np.ndarray]:
    """The recorded stamped termination instant (relative to the first pose) and the core's
    impact point for the recorded state at that instant, relative to the first pose."""
    history = StateHistory(max_age_s=float(default_parameters()["state.max_age_s"]))
    first_pose = None
    instant = None
    with open_bag(demo_flight_path()) as bag:
        for message in bag.messages():
            msg = bag.deserialize(message)
            if message.topic == "/vehicle/pose":
                p, q = msg.pose.position, msg.pose.orientation
                stamp = _stamp(msg.header.stamp)
                first_pose = stamp if first_pose is None else first_pose
                history.add_pose(PoseSample(stamp, [p.x, p.y, p.z], [q.x, q.y, q.z, q.w]))
            elif message.topic == "/vehicle/twist":
                v, w = msg.twist.linear, msg.twist.angular
                history.add_twist(
                    TwistSample(_stamp(msg.header.stamp), [v.x, v.y, v.z], [w.x, w.y, w.z])
                )
            elif message.topic == "/flight_termination/stamped":
                instant = _stamp(msg.stamp)
    assert first_pose is not None and instant is not None
    params = default_parameters()
    origin = GeodeticOrigin.from_parameters(params)
    state = history.lookup(instant).state
    result = forecast_termination(state, FallModel.from_parameters(params), origin)
    assert result.impact_point_m is not None
    return instant - first_pose, np.asarray(result.impact_point_m)


def _tail_of_demo(directory: Path) -> Path:
    """The demo bag's last ``TAIL_S`` seconds of messages, copied byte for byte into a new bag."""
    out = directory / "demo_tail"
    copied = 0
    with open_bag(demo_flight_path()) as bag:
        assert bag.end_ns is not None
        begin_ns = bag.end_ns - int(TAIL_S * 1e9)
        writer = create_bag(out)
        try:
            connections = {
                name: add_topic(writer, name, info.msgtype, bag.typestore, info.offered_qos)
                for name, info in bag.topics.items()
            }
            for message in bag.messages():
                if message.log_time_ns >= begin_ns:
                    writer.write(connections[message.topic], message.log_time_ns, message.data)
                    copied += 1
        finally:
            writer.close()
    assert copied > 0
    return out


def _stamped_record(probe: Any, seen: int) -> dict[str, Any]:
    """The newest 'ok' record of a stamped termination after the first ``seen`` records."""

    def fresh_stamped(record: dict[str, Any]) -> bool:
        return record["seq"] > seen and record["source"] == "stamped" and record["status"] == "ok"

    return probe.wait_record(fresh_stamped, timeout_s=30.0)


def _impact(record: dict[str, Any]) -> np.ndarray:
    impact = record["nominal_impact"]
    return np.array([impact["x_m"], impact["y_m"], impact["z_m"]])


@pytest.mark.slow
def test_two_replays_give_the_same_forecast_as_the_core_offline(probe: Any, tmp_path: Path) -> None:
    tail = _tail_of_demo(tmp_path)
    probe.wait_connected()
    seen = max((r["seq"] for r in probe.records()), default=0)
    replay_bag(tail, RATE)
    first = _stamped_record(probe, seen)
    seen = max(r["seq"] for r in probe.records())
    replay_bag(tail, RATE)
    second = _stamped_record(probe, seen)

    # identical forecasts: the stamped instant picks the same interpolated state each time
    # (stamps are shifted by the replay; positions are not), to the float rounding of the shift
    np.testing.assert_allclose(_impact(first), _impact(second), rtol=0, atol=1e-6)
    assert first["fall_mode"] == second["fall_mode"]
    assert first["fall_time_s"] == pytest.approx(second["fall_time_s"], abs=1e-9)

    # the core's offline forecast of the recorded state at the recorded instant
    _, offline = _offline_forecast()
    # 1e-3 m: the replay shifts stamps by a whole offset in integer nanoseconds, which moves
    # the interpolation fraction by at most ~1e-9 of a 0.1 s step (positions < 1e-4 m)
    np.testing.assert_allclose(_impact(first), offline, rtol=0, atol=1e-3)
