"""The live safety picture of the running node, and the ensemble at a termination.

The installed predictor runs with ``footprint.rate_hz`` 5 and a live footprint of 256 members
(``footprint.ensemble_size``, as many as the termination's ``ensemble.size``) of the intact
vehicle (``ensemble.debris_catalogue`` empty: the load these timings were set for; the pieces
of the breakup take about 13 times the integration, docs/model.md), computed in the node's
worker process; the shipped config otherwise (``iip.rate_hz`` 10). The probe streams a vehicle
climbing north-east at 50 Hz, stamped with the present, and follows ``debris/iip`` (the vacuum
IIP, at its own rate), ``debris/iip_drag`` (the drag-aware one, with each refresh),
``debris/footprint`` and ``debris/footprint_geojson`` with each message's source timestamp (the
node's publication time, from DDS), so that the order of two publications on different topics
can be told apart from their arrival.

Tolerances:
- the refresh rate: 5 Hz over 3 s of publication stamps is 15 refreshes; +-2 allows for the
  scheduler of a loaded test machine (a refresh is tens of ms of a 200 ms period). The vacuum
  IIP at 10 Hz over the same 3 s: 30, +-4 (a tick that finds no new state publishes nothing).
- the vacuum IIP against `vacuum_iip` of the streamed state at the message's stamp: 1e-3 m (the
  same closed form on the same numbers; the state is a sample, sent as float64).
- the fix's covariance against the impact points received, turned into the ENU axes at the fix:
  1e-6 of its largest element. The node computes it from the same float64 points (the wire
  carries them as float64 too) and turns it with the same closed-form ENU axes.

The test at the bottom needs no DDS: the outline of a footprint. The worker process and its
client alone are test_live_worker.py's.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, PolygonStamped, PoseArray
from node_helpers import NS, ORIGIN, PARAMETERS, WORLD, Climb, stamp_ns_of, streaming
from rclpy.parameter import Parameter
from sensor_msgs.msg import NavSatFix
from shapely.geometry import MultiPolygon, Polygon
from std_msgs.msg import Empty, String
from visualization_msgs.msg import Marker

from tumble_ros.forecast.geodesy import enu_to_geodetic, geodetic_to_enu
from tumble_ros.forecast.geojson import validate_rfc7946
from tumble_ros.node.footprint_worker import footprint_outline
from tumble_ros.node.live_decisions import state_iip
from tumble_ros.physics.fall import FallModel

pytestmark = pytest.mark.ros

RATE_HZ = 5.0
ENSEMBLE_SIZE = 256
PREDICTOR_ARGS = [
    "-p",
    f"footprint.rate_hz:={RATE_HZ}",
    "-p",
    f"footprint.ensemble_size:={ENSEMBLE_SIZE}",
    "-p",
    "ensemble.debris_catalogue:=''",
]
COUNT_PERIOD_S = 3.0
COUNT_TOLERANCE = 2
IIP_RATE_HZ = float(PARAMETERS["iip.rate_hz"])
IIP_COUNT_TOLERANCE = 4
IIP_TOL_M = 1e-3
MODEL = FallModel.from_parameters(PARAMETERS)
#: Members of a refresh that takes a while (about a second on two cores).
LARGE_ENSEMBLE = 20000
GROUND_M = float(PARAMETERS["ground_altitude_m"])
WAIT_S = 20.0


# --------------------------------------------------------------------------------------------
# The probe's view of the live outputs
# --------------------------------------------------------------------------------------------


def _qos(depth: int, transient_local: bool) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if transient_local
        else DurabilityPolicy.VOLATILE,
    )


@dataclass
class Received:
    """A message and when the node published it (DDS source timestamp, ns)."""

    msg: Any
    published_ns: int
    arrived_s: float = field(default_factory=time.monotonic)


#: Topic: type, reader depth, transient local. The node's latched writers keep the last 1 (a late
#: reader gets that one); the readers keep up to 100 unread, so that a loaded test process whose
#: executor falls behind still sees every message (a depth of 1 overwrote unread ones).
LIVE_TOPICS: dict[str, tuple[type, int, bool]] = {
    "debris/iip": (PointStamped, 100, True),
    "debris/iip_drag": (PointStamped, 100, True),
    "debris/footprint": (PolygonStamped, 100, True),
    "debris/footprint_geojson": (String, 100, True),
    "debris/nominal_impact": (PointStamped, 100, True),
    "debris/impact_points": (PoseArray, 100, True),
    "debris/forecast": (String, 100, True),
}


class LivePicture:
    """Subscriptions of the probe's node that keep every message with its publication time."""

    def __init__(self, probe: Any) -> None:
        self._node = probe.node
        self._condition = threading.Condition()
        self._received: dict[str, list[Received]] = {topic: [] for topic in LIVE_TOPICS}
        self._subscriptions = [
            self._node.create_subscription(
                msg_type, topic, self._store(topic), _qos(depth, transient_local)
            )
            for topic, (msg_type, depth, transient_local) in LIVE_TOPICS.items()
        ]

    def _store(self, topic: str) -> Callable[[Any, Any], None]:
        def callback(msg: Any, info: Any) -> None:
            with self._condition:
                self._received[topic].append(Received(msg, int(info["source_timestamp"])))
                self._condition.notify_all()

        return callback

    def close(self) -> None:
        for subscription in self._subscriptions:
            self._node.destroy_subscription(subscription)

    def count(self, topic: str) -> int:
        with self._condition:
            return len(self._received[topic])

    def since(self, topic: str, start: int = 0) -> list[Received]:
        with self._condition:
            return list(self._received[topic][start:])

    def wait_published(
        self, topic: str, after_ns: int, timeout_s: float = WAIT_S, start: int = 0
    ) -> Received:
        """The first message from index ``start`` on published at ``after_ns`` or later."""
        deadline = time.monotonic() + timeout_s
        with self._condition:
            while True:
                for item in self._received[topic][start:]:
                    if item.published_ns >= after_ns:
                        return item
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f"timed out after {timeout_s:g} s waiting on {topic}")
                self._condition.wait(timeout=min(remaining, 0.1))

    def wait_for(
        self,
        topic: str,
        predicate: Callable[[Any], bool],
        timeout_s: float = WAIT_S,
        start: int = 0,
    ) -> Received:
        """The first message from index ``start`` on (received or to come) that satisfies it."""
        deadline = time.monotonic() + timeout_s
        with self._condition:
            while True:
                for item in self._received[topic][start:]:
                    if predicate(item.msg):
                        return item
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f"timed out after {timeout_s:g} s waiting on {topic}")
                self._condition.wait(timeout=min(remaining, 0.1))


@pytest.fixture(scope="module")
def live(probe: Any) -> Iterator[LivePicture]:
    picture = LivePicture(probe)
    try:
        yield picture
    finally:
        picture.close()


def enu_axes(latitude_deg: float, longitude_deg: float) -> np.ndarray:
    """East, north and up at a geodetic position, as rows of Earth-fixed unit vectors."""
    lat, lon = math.radians(latitude_deg), math.radians(longitude_deg)
    return np.array(
        [
            [-math.sin(lon), math.cos(lon), 0.0],
            [-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
            [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)],
        ]
    )


def geojson(item: Received) -> dict[str, Any]:
    return json.loads(item.msg.data)


def props(item: Received) -> dict[str, Any]:
    return geojson(item)["properties"]


# --------------------------------------------------------------------------------------------
# A vehicle to follow
# --------------------------------------------------------------------------------------------


def set_parameters(probe: Any, **values: Any) -> None:
    parameters = [Parameter(name.replace("__", "."), value=value) for name, value in values.items()]
    results = probe.set_parameters(parameters)
    assert all(r.successful for r in results), [r.reason for r in results]


def terminate(probe: Any) -> dict[str, Any]:
    """A termination on the topic; its record."""
    before = {r["seq"] for r in probe.records()}
    probe.termination_pub.publish(Empty())
    return probe.wait_record(lambda r: r["seq"] not in before, timeout_s=WAIT_S)


# --------------------------------------------------------------------------------------------
# Over DDS
# --------------------------------------------------------------------------------------------


def test_footprints_and_iips_come_at_the_rate_and_move_with_the_vehicle(
    probe: Any, live: LivePicture
) -> None:
    vehicle = Climb()
    start = {topic: live.count(topic) for topic in LIVE_TOPICS}
    with streaming(probe, vehicle):
        first = live.wait_for(
            "debris/footprint_geojson", lambda m: True, start=start["debris/footprint_geojson"]
        )
        end_ns = first.published_ns + round(COUNT_PERIOD_S * NS)
        # The first refresh published after the period: the period's have arrived before it.
        live.wait_published(
            "debris/footprint_geojson", end_ns, start=start["debris/footprint_geojson"]
        )
    period: dict[str, list[Received]] = {
        topic: [
            item
            for item in live.since(topic, start[topic])
            if first.published_ns <= item.published_ns < end_ns
        ]
        for topic in (
            "debris/footprint_geojson",
            "debris/iip_drag",
            "debris/footprint",
            "debris/iip",
        )
    }
    expected = round(RATE_HZ * COUNT_PERIOD_S)
    for topic in ("debris/footprint_geojson", "debris/iip_drag", "debris/footprint"):
        assert abs(len(period[topic]) - expected) <= COUNT_TOLERANCE, (topic, len(period[topic]))
    # the vacuum IIP: with every state, throttled by iip.rate_hz
    iip_expected = round(IIP_RATE_HZ * COUNT_PERIOD_S)
    assert abs(len(period["debris/iip"]) - iip_expected) <= IIP_COUNT_TOLERANCE
    documents = [geojson(item) for item in period["debris/footprint_geojson"]]
    for document in documents:
        validate_rfc7946(document)
        p = document["properties"]
        assert p["ensemble_size"] == ENSEMBLE_SIZE and p["model"] == "exact"
        assert p["containment"] == PARAMETERS["footprint.containment"]
        landed = ENSEMBLE_SIZE - p["members_without_impact"]
        assert sum(p["fall_modes"].values()) == landed
        kinds = [f["properties"]["kind"] for f in document["features"]]
        assert kinds == ["footprint", "iip", "iip_drag", "impact_points"]
        assert document["features"][3]["properties"]["count"] == landed
        assert p["iip_status"] == "impact" and p["iip_fall_time_s"] > 0.0
        assert p["iip_impact_stamp_s"] == pytest.approx(p["stamp_s"] + p["iip_fall_time_s"])
        assert p["iip_drag_impact_stamp_s"] == pytest.approx(
            p["stamp_s"] + p["iip_drag_fall_time_s"]
        )
        # no limits, no population configured
        assert p["limits_state"] is None and p["risk"] is None
        assert p["refresh_started_s"] <= p["refresh_computed_s"]
    seqs = [d["properties"]["refresh_seq"] for d in documents]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)

    # Each refresh's drag-aware IIP and footprint carry its state's instant; the drag-aware IIP
    # is the GeoJSON's iip_drag.
    by_stamp = {round(d["properties"]["stamp_s"] * NS): d for d in documents}
    iips = period["debris/iip_drag"]
    for item in iips:
        assert item.msg.header.frame_id == WORLD
        # exact ENU of the origin: on the round Earth's ground, below the tangent plane far out
        point = item.msg.point
        _, _, ground_height = enu_to_geodetic(point.x, point.y, point.z, ORIGIN)
        assert abs(float(ground_height) - GROUND_M) < 1e-5
        document = by_stamp.get(stamp_ns_of(item.msg.header.stamp))
        if document is not None:
            lon, lat, height = document["features"][2]["geometry"]["coordinates"]
            east, north, _ = geodetic_to_enu(lat, lon, height, ORIGIN)
            assert math.hypot(east - item.msg.point.x, north - item.msg.point.y) < 0.01
    # The vacuum IIP is the closed form of the streamed state at its stamp (the GeoJSON's iip
    # likewise for the refresh's state); it lands beyond the drag-aware one (no air).
    for item in period["debris/iip"]:
        stamp_ns = stamp_ns_of(item.msg.header.stamp)
        expected = state_iip(MODEL, vehicle.state(stamp_ns)).enu_m
        assert expected is not None and item.msg.header.frame_id == WORLD
        got = [item.msg.point.x, item.msg.point.y, item.msg.point.z]
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=IIP_TOL_M)
    for document in documents:
        lon, lat, height = document["features"][1]["geometry"]["coordinates"]
        east, north, _ = geodetic_to_enu(lat, lon, height, ORIGIN)
        stamp_ns = round(document["properties"]["stamp_s"] * NS)
        expected = state_iip(MODEL, vehicle.state(stamp_ns)).enu_m
        assert expected is not None
        assert math.hypot(east - expected[0], north - expected[1]) < 0.01
    drag = np.array([iips[-1].msg.point.x, iips[-1].msg.point.y])
    vacuum = period["debris/iip"][-1].msg.point
    assert np.hypot(vacuum.x, vacuum.y) > np.hypot(*drag)
    footprints = period["debris/footprint"]
    for item in footprints:
        points = item.msg.polygon.points
        assert len(points) >= 3 and all(point.z == GROUND_M for point in points)

    # Both move with the vehicle: along its horizontal velocity, at least as far as it went.
    e = vehicle.horizontal
    elapsed_s = (iips[-1].published_ns - iips[0].published_ns) / NS
    travelled = vehicle.speed_m_s * math.cos(math.radians(vehicle.gamma_deg)) * elapsed_s
    shift = np.array(
        [iips[-1].msg.point.x - iips[0].msg.point.x, iips[-1].msg.point.y - iips[0].msg.point.y]
    )
    assert shift @ e > 0.99 * np.linalg.norm(shift) and shift @ e > travelled

    def centroid(item: Received) -> np.ndarray:
        polygon = Polygon([(p.x, p.y) for p in item.msg.polygon.points])
        return np.array(polygon.centroid.coords[0])

    # From the footprints a second into the period on: the look-ahead's acceleration is measured
    # over the states of the second before each tick, fewer at the stream's start, and a CI run
    # saw the first two footprints 500 m ahead of the third (a look-ahead from two samples).
    settled = [item for item in footprints if item.published_ns >= first.published_ns + NS]
    assert len(settled) >= 3, len(settled)
    moved = centroid(settled[-1]) - centroid(settled[0])
    assert moved @ e > 0.9 * np.linalg.norm(moved) and moved @ e > 0.0, (
        [centroid(item).round(1).tolist() for item in footprints],
        [(d["properties"]["stamp_s"], d["properties"].get("area_m2")) for d in documents],
    )

    # The markers hold the live picture: a closed outline and the IIP sphere.
    markers = probe.wait_for(
        "debris/markers", lambda m: any(k.ns == "footprint" for k in m.markers)
    ).markers
    kinds = {(m.ns, m.id): m for m in markers}
    outline, iip, iip_drag = kinds[("footprint", 0)], kinds[("iip", 0)], kinds[("iip_drag", 0)]
    assert outline.type == Marker.LINE_STRIP and outline.points[0] == outline.points[-1]
    assert iip.type == Marker.SPHERE and iip_drag.type == Marker.SPHERE

    _, _, values = probe.wait_diagnostic(
        lambda level, message, values: int(values.get("footprint_refreshes", "0")) > 0
    )
    assert values["ensemble_size"] == str(ENSEMBLE_SIZE)
    assert float(values["footprint_rate_hz"]) == RATE_HZ
    assert float(values["footprint_last_refresh_ms"]) > 0.0
    for key in ("footprint_refreshes_skipped", "footprint_last_refresh_started_s"):
        assert key in values


def test_a_termination_publishes_the_ensemble_after_the_nominal(
    probe: Any, live: LivePicture
) -> None:
    start = {topic: live.count(topic) for topic in LIVE_TOPICS}
    with streaming(probe, Climb()):
        live.wait_for(
            "debris/footprint_geojson", lambda m: True, start=start["debris/footprint_geojson"]
        )
        record = terminate(probe)
    assert record["status"] == "ok", record
    assert record["ensemble_size"] == ENSEMBLE_SIZE and record["members_failed"] == 0
    spread = record["impact_spread"]
    assert spread["members_landed"] == ENSEMBLE_SIZE, "every member lands in this fall"
    assert sum(record["fall_modes"].values()) == ENSEMBLE_SIZE
    assert spread["sigma_east_m"] > 0.0 and spread["sigma_north_m"] > 0.0

    impact = record["nominal_impact"]

    def is_nominal(point: Any) -> bool:
        return abs(point.x - impact["x_m"]) < 1e-9 and abs(point.y - impact["y_m"]) < 1e-9

    nominal = live.wait_for(
        "debris/nominal_impact", lambda m: is_nominal(m.point), start=start["debris/nominal_impact"]
    )
    points = live.wait_for(
        "debris/impact_points",
        lambda m: bool(m.poses) and is_nominal(m.poses[0].position),
        start=start["debris/impact_points"],
    )
    assert len(points.msg.poses) == ENSEMBLE_SIZE
    assert nominal.published_ns <= points.published_ns  # the nominal first

    fix = probe.wait_for(
        "debris/impact_fix", lambda m: abs(m.latitude - impact["latitude_deg"]) < 1e-12
    )
    assert fix.position_covariance_type == NavSatFix.COVARIANCE_TYPE_KNOWN
    # The spread of the impact points, in the world frame's axes (ENU at the origin), turned
    # into the ENU axes at the fix as NavSatFix has it.
    xyz = np.array([[p.position.x, p.position.y, p.position.z] for p in points.msg.poses])
    turn = (
        enu_axes(fix.latitude, fix.longitude)
        @ enu_axes(ORIGIN.latitude_deg, ORIGIN.longitude_deg).T
    )
    expected = turn @ np.cov(xyz.T) @ turn.T
    np.testing.assert_allclose(
        np.reshape(fix.position_covariance, (3, 3)),
        expected,
        rtol=0.0,
        atol=1e-6 * float(np.max(np.abs(expected))),
    )
    assert fix.position_covariance[8] > 0.0  # the world's ground plane is not level at the fix
    markers = probe.wait_for(
        "debris/markers",
        lambda m: any(f"seq {record['seq']}:" in k.text for k in m.markers),
    ).markers
    spheres = next(m for m in markers if m.ns == "impact_points")
    assert spheres.type == Marker.SPHERE_LIST and len(spheres.points) == ENSEMBLE_SIZE


def test_a_termination_during_a_refresh_is_answered_before_that_refresh_goes_out(
    probe: Any, live: LivePicture
) -> None:
    """An ordering check: the refresh's own stamps show the termination arrived while it was
    computing; then the record must have been published before that refresh's messages. (On a
    loaded machine the termination may come between two refreshes: then try again. The latched
    writers keep one message: one that the probe missed while a large GeoJSON was in transit
    is not sent again, so an attempt whose drag-aware IIP and polygon both went missing is tried
    again.)"""
    ATTEMPTS = 8  # noqa: N806
    set_parameters(probe, footprint__ensemble_size=LARGE_ENSEMBLE)
    try:
        with streaming(probe, Climb()):
            for _ in range(ATTEMPTS):
                start = live.count("debris/footprint_geojson")
                live.wait_for(
                    "debris/footprint_geojson",
                    lambda m: json.loads(m.data)["properties"]["ensemble_size"] == LARGE_ENSEMBLE,
                    start=start,
                )
                # The next refresh starts at the next tick, on a whole period of the node's
                # clock (the system clock here): terminate just after that tick, while the
                # refresh it started computes (it takes longer than a period). A sleep, not a
                # wait on a condition: what is placed here is the trigger's instant.
                period_s = 1.0 / RATE_HZ
                now_s = time.time()
                time.sleep(math.ceil(now_s / period_s) * period_s - now_s + 0.1 * period_s)
                record = terminate(probe)
                # the first refresh computed after the termination arrived
                during = live.wait_for(
                    "debris/footprint_geojson",
                    lambda m, t=record["termination_stamp_s"]: (
                        json.loads(m.data)["properties"]["refresh_computed_s"] > t
                    ),
                    start=start,
                )
                p = props(during)
                if p["refresh_started_s"] >= record["termination_stamp_s"]:
                    continue
                stamp = round(p["stamp_s"] * NS)
                same_refresh = [
                    item.published_ns
                    for topic in ("debris/footprint", "debris/iip_drag")
                    for item in live.since(topic)
                    if stamp_ns_of(item.msg.header.stamp) == stamp
                ]
                if same_refresh:
                    break
            else:
                pytest.fail(f"no termination arrived during a refresh in {ATTEMPTS} attempts")
        # the termination's own ensemble (ensemble.size), not the footprint's
        assert record["status"] == "ok" and record["ensemble_size"] == ENSEMBLE_SIZE
        published = live.wait_for(
            "debris/forecast", lambda m: json.loads(m.data)["seq"] == record["seq"]
        ).published_ns
        assert published < min(during.published_ns, *same_refresh)
    finally:
        set_parameters(probe, footprint__ensemble_size=ENSEMBLE_SIZE)


def test_parameter_changes_take_effect_at_the_next_refresh(probe: Any, live: LivePicture) -> None:
    with streaming(probe, Climb()):
        set_parameters(
            probe, footprint__containment=0.95, footprint__margin_m=500.0, footprint__window_s=0.0
        )
        try:
            start = live.count("debris/footprint_geojson")
            current = live.wait_for(
                "debris/footprint_geojson",
                lambda m: json.loads(m.data)["properties"]["containment"] == 0.95,
                start=start,
            )
            assert props(current)["margin_m"] == 500.0
            assert props(current)["states_in_window"] == 1  # window 0: this state's own
            set_parameters(probe, footprint__window_s=10.0)
            start = live.count("debris/footprint_geojson")
            grown = live.wait_for(
                "debris/footprint_geojson",
                lambda m: json.loads(m.data)["properties"]["states_in_window"] >= 3,
                start=start,
            )
            assert props(grown)["window_s"] == 10.0
        finally:
            set_parameters(
                probe,
                footprint__containment=PARAMETERS["footprint.containment"],
                footprint__margin_m=PARAMETERS["footprint.margin_m"],
                footprint__window_s=PARAMETERS["footprint.window_s"],
            )


def test_stale_state_skips_the_refresh_and_rate_zero_turns_it_off(
    probe: Any, live: LivePicture
) -> None:
    # No state flows now: refreshes are skipped, and the diagnostics say why.
    _, _, values = probe.wait_diagnostic(
        lambda level, message, values: "state.max_age_s" in values["footprint_last_skip_reason"]
    )
    skipped = int(values["footprint_refreshes_skipped"])
    probe.wait_diagnostic(
        lambda level, message, values: int(values["footprint_refreshes_skipped"]) > skipped
    )
    set_parameters(probe, footprint__rate_hz=0.0)
    try:
        with streaming(probe, Climb()):
            _, _, values = probe.wait_diagnostic(
                lambda level, message, values: (
                    values["footprint_rate_hz"] == "0"
                    and values["state_age_s"] != ""
                    and float(values["state_age_s"]) < 0.5
                )
            )
            start = live.count("debris/footprint_geojson")
            refreshes = values["footprint_refreshes"]
            # Two more diagnostics (about 2 s) with fresh state and no refresh.
            for _ in range(2):
                _, _, values = probe.wait_diagnostic(lambda level, message, values: True)
            assert values["footprint_refreshes"] == refreshes
            assert live.count("debris/footprint_geojson") == start
            set_parameters(probe, footprint__rate_hz=RATE_HZ)
            live.wait_for("debris/footprint_geojson", lambda m: True, start=start)
    finally:
        set_parameters(probe, footprint__rate_hz=RATE_HZ)


# --------------------------------------------------------------------------------------------
# No DDS
# --------------------------------------------------------------------------------------------


def test_the_outline_holds_every_part_of_the_footprint() -> None:
    assert footprint_outline(None).shape == (0, 2)
    square = Polygon([(0, 0), (0, 10), (10, 10), (10, 0)], holes=[[(4, 4), (6, 4), (6, 6)]])
    outline = footprint_outline(square)
    assert outline.shape == (4, 2) and Polygon(outline).exterior.is_ccw
    assert Polygon(outline).area == 100.0  # the hole is filled
    parts = MultiPolygon([square, Polygon([(20, 0), (30, 0), (30, 10)])])
    hull = Polygon(footprint_outline(parts))
    assert hull.exterior.is_ccw and hull.covers(parts)
    assert not np.array_equal(footprint_outline(parts)[0], footprint_outline(parts)[-1])
