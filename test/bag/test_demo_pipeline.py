"""The README's demo pipeline (tumble-demo) on a shortened flight: every result is made.

The demo replays at its own rate (5x) on the bag's clock, the node given the shipped synthetic
limits and population; its summary carries the node's alarm state and Ec, its map page the
footprint and the IIP track, with nothing from the network.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tumble_ros.bag.io import open_bag
from tumble_ros.forecast.geojson import validate_rfc7946
from tumble_ros.report.map_page import network_resources

OUTPUT_TOPICS = {
    "/debris/nominal_impact",
    "/debris/impact_points",
    "/debris/path",
    "/debris/forecast",
    "/debris/impact_fix",
    "/debris/markers",
    "/debris/iip",
    "/debris/footprint",
    "/debris/footprint_geojson",
    "/diagnostics",
}


@pytest.mark.slow
def test_demo_pipeline_on_a_short_flight(tmp_path: Path) -> None:
    flight = tmp_path / "short_ascent"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "tumble_ros.cli.flightgen",
            str(flight),
            "--rate-hz",
            "10",
            "--duration",
            "14",
            "--terminate-at",
            "11",
        ],
        check=True,
        timeout=60,
    )
    out = tmp_path / "results"
    result = subprocess.run(
        [sys.executable, "-m", "tumble_ros.cli.demo", "--bag", str(flight), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert result.returncode == 0, result.stdout + result.stderr

    summary = (out / "summary.txt").read_text()
    for field in (
        "termination time",
        "impact point",
        "fall time",
        "fall mode",
        "footprint area",
        "alarm state",
        "Ec",
    ):
        assert field in summary
    assert "status           : ok" in summary
    # on the bag's clock: the flight's own instant, whatever the replay's rate
    assert re.search(r"termination time : 11\.00 s into the flight", summary), summary

    document = json.loads((out / "forecast.geojson").read_text())
    validate_rfc7946(document)
    png = (out / "forecast.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    page = (out / "forecast.html").read_text()
    assert network_resources(page) == []
    for drawn in ("footprint", "IIP (vacuum)", "synthetic_flight_corridor", "population"):
        assert drawn in page, drawn

    with open_bag(out / "demo_outputs") as bag:
        assert OUTPUT_TOPICS <= set(bag.topics)
        counts = {name: info.message_count for name, info in bag.topics.items()}
        records = [json.loads(bag.deserialize(m).data) for m in bag.messages(["/debris/forecast"])]
        stamps = [bag.deserialize(m).header.stamp.sec for m in bag.messages(["/debris/footprint"])]
    # two terminations in the bag (plain and stamped): two audit records, seq 1 and 2
    assert sorted(r["seq"] for r in records) == [1, 2]
    assert {r["status"] for r in records} <= {"ok", "coalesced", "stale_state"}
    assert any(r["status"] == "ok" for r in records)
    # one forecast (or two): each latched output at least once; footprints refreshed meanwhile.
    # How many depends on the machine: at 5x the 14 s flight takes 2.8 s, and the footprint's
    # worker, at idle priority, skips the ticks it is too busy for while the termination's
    # ensemble runs (test/node/test_predictor_footprint.py tests the rate itself). In CI, from a
    # cold numba cache, 4 came out where a warm run gives 5 or more.
    for topic in ("/debris/nominal_impact", "/debris/impact_points", "/debris/path"):
        assert 1 <= counts[topic] <= 2, (topic, counts[topic])
    assert counts["/debris/footprint"] >= 2
    # the footprint refreshed on the bag's clock (flightgen's --start-time 1700000000)
    assert min(stamps) >= 1_700_000_000
    # the node's decisions at the termination, as the summary shows them
    (stamped,) = [r for r in records if r["status"] == "ok"][-1:]
    if "alarm" in stamped:  # a node that publishes debris/alarm and debris/risk
        assert stamped["alarm"]["state"] in summary
        assert f"{stamped['risk']['ec']:.2e}" in summary
