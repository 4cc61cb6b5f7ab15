"""The predictor's Foxglove console over DDS and WebSocket (README, "A live console").

The installed predictor runs with the console on a free port, a 5 Hz live footprint of 256
members; the probe streams a vehicle climbing north-east at 50 Hz, stamped with the present
(node_helpers.Climb), and a WebSocket client speaking ``foxglove.sdk.v1`` (as the Foxglove app
does) follows the console.

Tolerances:
- the vehicle's location against the flight's position at the fix's stamp: 1e-5 deg (about
  1 m): the node looks the state up at its clock's now, between two samples 20 ms apart or
  propagated ballistically past the newest (0.5 g dt^2 < 2 mm), and the fix goes through
  WGS-84 (1e-9 m).
- the nominal impact on the console against the record: 1e-9 deg, the same float64 numbers.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from console_helpers import WAIT_S, FoxgloveClient, connect, decode_protobuf, decoded, free_port
from node_helpers import ORIGIN, Climb, streaming
from std_msgs.msg import Empty

from tumble_ros.console import schemas
from tumble_ros.forecast.gnss_readings import world_to_geodetic

pytestmark = pytest.mark.ros

PORT = free_port()
PREDICTOR_ARGS = [
    "-p",
    f"console.port:={PORT}",
    "-p",
    "footprint.rate_hz:=5.0",
    "-p",
    "footprint.ensemble_size:=256",
]
VEHICLE = Climb()
LOCATION_TOL_DEG = 1e-5


@pytest.fixture(scope="module")
def client(probe: Any) -> Iterator[FoxgloveClient]:
    """A client connected from the start, subscribed to every channel."""
    connected = connect(PORT)
    try:
        yield connected
    finally:
        connected.close()


@pytest.fixture(scope="module")
def vehicle(probe: Any) -> Iterator[Climb]:
    """The vehicle streaming for the whole module."""
    with streaming(probe, VEHICLE):
        yield VEHICLE


def _terminate(probe: Any) -> dict[str, Any]:
    before = {r["seq"] for r in probe.records()}
    probe.termination_pub.publish(Empty())
    return probe.wait_record(
        lambda r: r["seq"] not in before and r["status"] == "ok", timeout_s=WAIT_S
    )


def _latest(client: FoxgloveClient, topic: str, predicate: Any = lambda decoded: True) -> Any:
    """The newest decoded message on a protobuf channel that satisfies ``predicate``, once
    one has arrived."""

    def matching() -> list[dict[str, Any]]:
        return [
            m
            for m in (
                decode_protobuf(client.channels[topic], r.payload) for r in client.received(topic)
            )
            if predicate(m)
        ]

    client.wait_for(lambda: bool(matching()), WAIT_S)
    return matching()[-1]


def _stamp_s(message: dict[str, Any]) -> float:
    stamp = message["timestamp"]
    return stamp.get("seconds", 0) + stamp.get("nanos", 0) * 1e-9


def test_the_channels_and_schemas_are_advertised(probe: Any) -> None:
    late = connect(PORT, subscribe=False)
    try:
        assert set(late.channels) == set(schemas.TOPICS)
        for topic, name in schemas.FOXGLOVE_SCHEMAS.items():
            channel = late.channels[topic]
            assert (channel["schemaName"], channel["encoding"]) == (name, "protobuf"), topic
        for topic, name in schemas.JSON_SCHEMA_NAMES.items():
            channel = late.channels[topic]
            assert (channel["schemaName"], channel["encoding"]) == (name, "json"), topic
            assert channel["schemaEncoding"] == "jsonschema"
            assert json.loads(channel["schema"]) == schemas.JSON_SCHEMAS[topic]
        values = probe.wait_diagnostic(lambda *_: True)[2]
        assert values["console_url"] == f"ws://127.0.0.1:{PORT}"
    finally:
        late.close()


def test_footprint_iip_and_vehicle_arrive_while_state_flows(
    client: FoxgloveClient, vehicle: Climb
) -> None:
    document = json.loads(decoded(client, schemas.FOOTPRINT_TOPIC)["geojson"])
    kinds = {f["properties"]["kind"] for f in document["features"]}
    assert {"footprint", "iip", "impact_points"} <= kinds, kinds
    assert all("style" in f["properties"] for f in document["features"])
    iip = decoded(client, schemas.IIP_TOPIC)
    assert -90.0 <= iip["latitude"] <= 90.0 and iip["frame_id"] == "map"

    location = _latest(client, schemas.VEHICLE_TOPIC)
    t = _stamp_s(location) - vehicle.t0_s
    expected = world_to_geodetic(np.array(vehicle.start_m) + vehicle.velocity * t, ORIGIN)
    assert location["latitude"] == pytest.approx(expected[0], abs=LOCATION_TOL_DEG)
    assert location["longitude"] == pytest.approx(expected[1], abs=LOCATION_TOL_DEG)
    assert location["altitude"] == pytest.approx(expected[2], abs=1.0)
    scene = _latest(
        client, schemas.SCENE_TOPIC, lambda m: any(e["id"] == "vehicle" for e in m["entities"])
    )
    assert scene["entities"][0]["frame_id"] == "map"


def test_a_termination_reaches_the_console(
    probe: Any, client: FoxgloveClient, vehicle: Climb
) -> None:
    record = _terminate(probe)
    nominal = record["nominal_impact"]

    def is_it(m: dict[str, Any]) -> bool:
        return abs(m["latitude"] - nominal["latitude_deg"]) < 1e-9

    fix = _latest(client, schemas.NOMINAL_IMPACT_TOPIC, is_it)
    assert fix["longitude"] == pytest.approx(nominal["longitude_deg"], abs=1e-9)
    assert _stamp_s(fix) == pytest.approx(nominal["stamp_s"], abs=1e-6)  # the impact's time
    assert any(v != 0.0 for v in fix["position_covariance"])  # the ensemble's
    client.wait_for(
        lambda: any(
            json.loads(r.payload)["seq"] == record["seq"]
            for r in client.received(schemas.FORECAST_TOPIC)
        ),
        WAIT_S,
    )
    scene = _latest(
        client, schemas.SCENE_TOPIC, lambda m: any(e["id"] == "fall_path" for e in m["entities"])
    )
    ids = {e["id"] for e in scene["entities"]}
    assert {"fall_path", "impact_points"} <= ids


def test_a_client_that_connects_after_the_termination_still_gets_it(
    probe: Any, vehicle: Climb, client: FoxgloveClient
) -> None:
    record = _terminate(probe)
    # The record reaches the probe over DDS and the console by its own way: once the client
    # connected from the start has this termination's forecast, the console has sent it, and
    # what a client connecting now gets is what the console kept for late joiners.
    client.wait_for(
        lambda: any(
            json.loads(r.payload)["seq"] == record["seq"]
            for r in client.received(schemas.FORECAST_TOPIC)
        ),
        WAIT_S,
    )
    late = connect(PORT)
    try:
        fix = decoded(late, schemas.NOMINAL_IMPACT_TOPIC)
        assert fix["latitude"] == pytest.approx(record["nominal_impact"]["latitude_deg"], abs=1e-9)
        forecast = json.loads(late.next_message(schemas.FORECAST_TOPIC, WAIT_S).payload)
        assert forecast["seq"] == record["seq"]
        scene = decoded(late, schemas.SCENE_TOPIC)
        assert {"fall_path", "impact_points"} <= {e["id"] for e in scene["entities"]}
    finally:
        late.close()


def test_killing_a_client_mid_stream_leaves_the_node_forecasting(
    probe: Any, vehicle: Climb
) -> None:
    doomed = connect(PORT)
    doomed.next_message(schemas.VEHICLE_TOPIC, WAIT_S)  # mid-stream
    doomed.abort()  # a TCP reset, as a killed process leaves
    record = _terminate(probe)
    assert record["status"] == "ok"
    after = connect(PORT)
    try:
        fix = decoded(after, schemas.NOMINAL_IMPACT_TOPIC)
        assert fix["latitude"] == pytest.approx(record["nominal_impact"]["latitude_deg"], abs=1e-9)
        assert after.next_message(schemas.VEHICLE_TOPIC, WAIT_S).log_time_ns > 0
    finally:
        after.close()
    values = probe.wait_diagnostic(lambda *_: True)[2]
    assert values["console_failed"] == "0", values.get("console_last_error")
    assert int(values["faults"]) == 0, values["last_fault"]


def test_the_scene_of_a_termination_is_stamped_with_its_instant(
    probe: Any, client: FoxgloveClient, vehicle: Climb
) -> None:
    record = _terminate(probe)
    _latest(
        client,
        schemas.SCENE_TOPIC,
        lambda m: any(
            e["id"] == "fall_path" and abs(_stamp_s(e) - record["termination_stamp_s"]) < 1e-6
            for e in m["entities"]
        ),
    )
