"""The impact limits' alarm and the casualty expectation of the running node, over DDS.

The installed predictor runs with a limits file of one keep-out area (``town``) that the
vacuum IIP of a streamed climb reaches about 14 s after the climb starts, and a population file
of one uniform square (density D) that covers the whole spread of the debris. The intact
vehicle is the catalogue (``ensemble.debris_catalogue`` empty), with the live footprint at 256
members to keep the machine's load down. The probe streams the climb at 50 Hz, stamped with the
present, and follows ``debris/alarm`` and ``debris/risk``.

Tolerances:
- the time to violation against the crossing of the streamed climb's own vacuum IIP (found
  here by bisection to 1e-4 s): 0.3 s. The alarm extrapolates the IIP's track of the last
  seconds; the IIP's speed along the track (about 1130 m/s) changes by about 2.3 m/s^2, which
  over the 10 s of ``limits.warning_s`` moves a straight line's crossing by about 115 m, 0.1 s;
  the rest is the 0.1 s between two IIP ticks and the rounding of the alarm's JSON (1 ms).
- Ec against D x the intact vehicle's casualty area (sqrt(0.36 m^2) + sqrt(pi R^2))^2: 5 %, the
  issue's figure; every kernel of the smoothed impact density lies inside the square, so what is
  left is the square's area on the ground against its area in the tangent plane (< 0.1 % at
  150 km) and the rounding of the population's total.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from node_helpers import MODEL, NS, ORIGIN, PARAMETERS, Climb, streaming
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from shapely.geometry import Point, Polygon
from std_msgs.msg import Empty, String

from tumble_ros.forecast.geodesy import enu_to_geodetic
from tumble_ros.node.live_decisions import state_iip

pytestmark = pytest.mark.ros

#: The vacuum IIP of the climb meets the keep-out area's near edge this long after it starts, s.
CROSSING_S = 14.0
AREA_DEPTH_M = 6000.0
AREA_HALF_WIDTH_M = 3000.0
WARNING_S = float(PARAMETERS["limits.warning_s"])
TTV_TOL_S = 0.3
#: People per m^2 of the uniform square (1000 per km^2), and its half side, m.
DENSITY = 1e-3
POPULATION_HALF_SIDE_M = 100e3
EC_REL_TOL = 0.05
PERSON_M2 = 0.36
WAIT_S = 30.0


def _lonlat(east_north_m: list[tuple[float, float]]) -> list[list[float]]:
    """A closed GeoJSON ring through the geodetic positions below ENU (east, north), m."""
    xy = np.asarray(east_north_m, dtype=np.float64)
    lat, lon, _ = enu_to_geodetic(xy[:, 0], xy[:, 1], np.zeros(len(xy)), ORIGIN)
    ring = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
    return ring + [ring[0]]


def _feature(ring: list[list[float]], properties: dict[str, Any]) -> dict[str, Any]:
    return {
        "type": "Feature",
        "properties": properties,
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def _iip_lonlat(vehicle: Climb, t_s: float) -> tuple[float, float]:
    """The vacuum IIP of the climb ``t_s`` after its start, (lon, lat) deg."""
    point = state_iip(MODEL, vehicle.state(round((vehicle.t0_s + t_s) * NS))).enu_m
    assert point is not None
    lat, lon, _ = enu_to_geodetic(point[0], point[1], point[2], ORIGIN)
    return float(lon), float(lat)


def _keep_out(vehicle: Climb) -> list[list[float]]:
    """A rectangle across the IIP's track whose near edge the IIP meets at ``CROSSING_S``."""
    at = state_iip(MODEL, vehicle.state(round((vehicle.t0_s + CROSSING_S) * NS))).enu_m
    before = state_iip(MODEL, vehicle.state(round((vehicle.t0_s + CROSSING_S - 1.0) * NS))).enu_m
    assert at is not None and before is not None
    along = np.asarray(at[:2]) - np.asarray(before[:2])
    along /= np.linalg.norm(along)
    across = np.array([-along[1], along[0]])
    near = np.asarray(at[:2])
    corners = [
        near - AREA_HALF_WIDTH_M * across,
        near + AREA_DEPTH_M * along - AREA_HALF_WIDTH_M * across,
        near + AREA_DEPTH_M * along + AREA_HALF_WIDTH_M * across,
        near + AREA_HALF_WIDTH_M * across,
    ]
    return _lonlat([(float(c[0]), float(c[1])) for c in corners])


def _crossing_s(vehicle: Climb, ring: list[list[float]]) -> float:
    """When the climb's vacuum IIP enters the area, s after the climb's start (bisection)."""
    area = Polygon(ring)
    low, high = CROSSING_S - 3.0, CROSSING_S + 3.0
    assert not area.contains(Point(_iip_lonlat(vehicle, low)))
    assert area.contains(Point(_iip_lonlat(vehicle, high)))
    while high - low > 1e-4:
        middle = 0.5 * (low + high)
        if area.contains(Point(_iip_lonlat(vehicle, middle))):
            high = middle
        else:
            low = middle
    return 0.5 * (low + high)


class Topics:
    """The probe's subscriptions to ``debris/alarm`` and ``debris/risk`` (JSON, latched)."""

    def __init__(self, node: Any) -> None:
        self._node = node
        self._condition = threading.Condition()
        self.received: dict[str, list[dict[str, Any]]] = {"debris/alarm": [], "debris/risk": []}
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.subscriptions = [
            node.create_subscription(String, topic, self._store(topic), qos)
            for topic in self.received
        ]

    def _store(self, topic: str) -> Callable[[String], None]:
        def callback(msg: String) -> None:
            with self._condition:
                self.received[topic].append(json.loads(msg.data))
                self._condition.notify_all()

        return callback

    def wait_matched(self, timeout_s: float = WAIT_S) -> None:
        deadline = time.monotonic() + timeout_s
        while not all(s.get_publisher_count() > 0 for s in self.subscriptions):
            assert time.monotonic() < deadline, "debris/alarm and debris/risk did not match"
            time.sleep(0.02)

    def since(self, topic: str, start: int) -> list[dict[str, Any]]:
        with self._condition:
            return list(self.received[topic][start:])

    def wait_for(
        self, topic: str, predicate: Callable[[dict[str, Any]], bool], start: int = 0
    ) -> dict[str, Any]:
        deadline = time.monotonic() + WAIT_S
        with self._condition:
            while True:
                for message in self.received[topic][start:]:
                    if predicate(message):
                        return message
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f"timed out after {WAIT_S:g} s waiting on {topic}")
                self._condition.wait(timeout=min(remaining, 0.1))

    def close(self) -> None:
        for subscription in self.subscriptions:
            self._node.destroy_subscription(subscription)


@pytest.fixture
def topics(make_probe: Callable[..., Any]) -> Iterator[tuple[Any, Topics]]:
    probe = make_probe()
    subscribed = Topics(probe.node)
    try:
        subscribed.wait_matched()
        yield probe, subscribed
    finally:
        subscribed.close()


def write_files(vehicle: Climb, folder: Path) -> tuple[Path, Path]:
    """The limits and population files of the climb."""
    limits = folder / "limits.geojson"
    keep_out = _keep_out(vehicle)
    limits.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [_feature(keep_out, {"name": "town", "kind": "keep_out"})],
            }
        )
    )
    # The population square, centred near the track, far wider than the debris spread.
    h, c = POPULATION_HALF_SIDE_M, 50e3
    square = [(c - h, c - h), (c + h, c - h), (c + h, c + h), (c - h, c + h)]
    people = DENSITY * (2.0 * h) ** 2
    population = folder / "population.geojson"
    population.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [_feature(_lonlat(square), {"name": "all", "population": people})],
            }
        )
    )
    return limits, population


@pytest.mark.slow
def test_a_climb_towards_a_keep_out_area_warns_then_violates_with_the_risk(
    start_predictor: Callable[..., Any],
    tmp_path: Path,
    request: pytest.FixtureRequest,
) -> None:
    start_predictor(
        "alarm",
        [
            "-p",
            f"audit.path:={tmp_path / 'audit.jsonl'}",
            "-p",
            "ensemble.debris_catalogue:=''",
            "-p",
            "footprint.ensemble_size:=256",
        ],
    )
    probe, topics = request.getfixturevalue("topics")
    # The files are given at run time (the node reloads them). They depend on the climb's track
    # relative to its start only, so the climb itself starts once the node has them.
    limits, population = write_files(Climb(t0_s=0.0), tmp_path)
    results = probe.set_parameters(
        [
            Parameter("limits.geojson", value=str(limits)),
            Parameter("risk.population_geojson", value=str(population)),
        ]
    )
    assert all(r.successful for r in results), [r.reason for r in results]
    alarms_start = len(topics.since("debris/alarm", 0))
    risks_start = len(topics.since("debris/risk", 0))
    vehicle = Climb()
    (area,) = json.loads(limits.read_text())["features"]
    crossing = _crossing_s(vehicle, area["geometry"]["coordinates"][0])
    with streaming(probe, vehicle):
        topics.wait_for("debris/alarm", lambda m: m["state"] == "violation", alarms_start)
        # A termination while the IIP is inside the area: its record carries the alarm.
        before = {r["seq"] for r in probe.records()}
        probe.termination_pub.publish(Empty())
        record = probe.wait_record(lambda r: r["seq"] not in before, timeout_s=WAIT_S)
        risk = topics.wait_for("debris/risk", lambda m: m["stamp_s"] > vehicle.t0_s, risks_start)
        level, message, values = probe.wait_diagnostic(
            lambda level, message, values: values.get("risk_ec") not in (None, "")
        )
        # the alarm's state in the diagnostics: ERROR while an area is violated
        alarm_level, alarm_message, _ = probe.wait_diagnostic(
            lambda level, message, values: values.get("alarm_state") == "violation"
        )

    alarms = [m for m in topics.since("debris/alarm", alarms_start) if m["stamp_s"] is not None]
    alarms = [m for m in alarms if m["stamp_s"] >= vehicle.t0_s]
    states = [m["state"] for m in alarms]
    collapsed = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    last = collapsed.index("violation")
    assert collapsed[: last + 1] in (["warning", "violation"], ["clear", "warning", "violation"])

    # On the way in, the time to violation decreases and follows the IIP's own crossing.
    warnings = [m for m in alarms[: states.index("violation")] if m["state"] == "warning"]
    assert warnings, states
    times = []
    for alarm in warnings:
        (entry,) = alarm["limits"]
        assert entry["name"] == "town" and entry["kind"] == "keep_out" and not entry["violated"]
        ttv = entry["time_to_violation_s"]
        # below limits.warning_s, as the message gives it: rounded to the millisecond, so a
        # time a fraction of a millisecond short of it reads as limits.warning_s itself
        assert ttv is not None and 0.0 < ttv <= WARNING_S
        truth = crossing - (alarm["stamp_s"] - vehicle.t0_s)
        assert abs(ttv - truth) < TTV_TOL_S, (ttv, truth)
        times.append(ttv)
    # The heartbeat may repeat an alarm of the same IIP sample: the same stamp, the same time.
    by_stamp: dict[float, set[float]] = {}
    for alarm, ttv in zip(warnings, times, strict=True):
        by_stamp.setdefault(alarm["stamp_s"], set()).add(ttv)
    assert all(len(values) == 1 for values in by_stamp.values()), by_stamp
    ordered = [next(iter(by_stamp[stamp])) for stamp in sorted(by_stamp)]
    assert len(ordered) >= 3 and all(b < a for a, b in zip(ordered, ordered[1:], strict=False)), (
        ordered
    )
    violation = alarms[states.index("violation")]
    (entry,) = violation["limits"]
    assert entry["violated"] and entry["margin_m"] <= 0.0 and entry["time_to_violation_s"] == 0.0
    # Reported within one IIP period of the IIP's crossing; the footprint, which also holds the
    # states footprint.lead_s ahead, may reach the area first.
    iip_period_s = 1.0 / float(PARAMETERS["iip.rate_hz"])
    assert violation["stamp_s"] - vehicle.t0_s <= crossing + iip_period_s + 1e-3

    # The risk: over a uniform density that covers the spread, Ec = D x the casualty area.
    reference_area = math.pi * float(PARAMETERS["vehicle.radius_m"]) ** 2
    casualty_area = (math.sqrt(PERSON_M2) + math.sqrt(reference_area)) ** 2
    assert risk["casualty_area_m2_total"] == pytest.approx(casualty_area, rel=1e-12)
    assert risk["ec"] == pytest.approx(DENSITY * casualty_area, rel=EC_REL_TOL)
    assert risk["by_area"][0]["name"] == "all" and risk["exceeds"] is (risk["ec"] > risk["limit"])
    assert risk["exceeds"]  # 1000 per km^2 over a 29 m^2 casualty area: about 0.03 > 0.01
    assert level in ("WARN", "ERROR") and "risk: conditional expected casualties" in message
    assert float(values["risk_ec"]) == pytest.approx(DENSITY * casualty_area, rel=EC_REL_TOL)

    assert alarm_level == "ERROR" and "alarm violation: town" in alarm_message

    # The termination's record: the alarm, the areas and the risk as they stood.
    assert record["alarm"]["state"] == "violation"
    (limit,) = record["limits"]
    assert limit["name"] == "town" and limit["violated"] and limit["margin_m"] <= 0.0
    assert record["risk"]["ec"] == pytest.approx(DENSITY * casualty_area, rel=EC_REL_TOL)
    assert record["footprint"] is not None and "confidence_achieved" in record["footprint"]
