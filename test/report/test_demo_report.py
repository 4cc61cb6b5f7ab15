"""The demo's map page and summary lines (tumble_ros.report.demo_map, demo_report) from the
messages and the record a demo run records; tumble-demo's inputs (tumble_ros.cli.demo).

The messages are built here with the fields the report reads (the ROS message classes are not
needed: the report reads attributes). The whole pipeline, node and all, is
test/bag/test_demo_pipeline.py.
"""

from __future__ import annotations

import json
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from shapely.geometry import Point, shape

from tumble_ros.cli.demo import DEFAULT_LIMITS, DEFAULT_POPULATION, DemoError, demo_parameters
from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic, geodetic_to_enu
from tumble_ros.report.demo_map import demo_map_content, lonlat_of_enu, write_demo_map
from tumble_ros.report.demo_report import alarm_line, risk_line
from tumble_ros.report.map_page import network_resources

ORIGIN = GeodeticOrigin(5.2394, -52.7685, 0.0)


def point_msg(x: float, y: float, z: float) -> Any:
    return SimpleNamespace(point=SimpleNamespace(x=x, y=y, z=z))


def pose(x: float, y: float, z: float) -> Any:
    return SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=z))


def footprint_document(centre_lonlat: tuple[float, float], half_deg: float) -> str:
    lon, lat = centre_lonlat
    ring = [
        [lon - half_deg, lat - half_deg],
        [lon + half_deg, lat - half_deg],
        [lon + half_deg, lat + half_deg],
        [lon - half_deg, lat + half_deg],
        [lon - half_deg, lat - half_deg],
    ]
    return json.dumps(
        {
            "type": "FeatureCollection",
            "features": [
                {
                    "type": "Feature",
                    "geometry": {"type": "Polygon", "coordinates": [ring]},
                    "properties": {"kind": "footprint", "area_m2": 1e8},
                },
                {
                    "type": "Feature",
                    "geometry": {"type": "Point", "coordinates": [lon, lat]},
                    "properties": {"kind": "iip"},
                },
            ],
        }
    )


#: A record as the node writes it with limits and a population (the fields the report reads).
RECORD = {
    "seq": 2,
    "status": "ok",
    "nominal_impact": {"x_m": 400e3, "y_m": 0.0, "latitude_deg": 5.2, "longitude_deg": -49.2},
    "alarm": {"state": "warning", "stamp_s": 135.0},
    "limits": [
        {
            "name": "synthetic_flight_corridor",
            "kind": "corridor",
            "violated": False,
            "margin_m": 2500.0,
            "time_to_violation_s": 4.0,
        },
        {
            "name": "synthetic_town",
            "kind": "keep_out",
            "violated": False,
            "margin_m": 400e3,
            "time_to_violation_s": None,
        },
    ],
    "risk": {
        "ec": 3.2e-7,
        "casualty_area_m2_total": 1234.4,
        "by_area": [],
        "limit": 1e-2,
        "exceeds": False,
    },
}


def test_enu_to_lonlat_is_the_geodesy_inverse() -> None:
    lat, lon, height = 5.0, -50.0, -1200.0
    enu = np.column_stack(geodetic_to_enu(lat, lon, height, ORIGIN))
    (got,) = lonlat_of_enu(enu, ORIGIN)
    # pymap3d's round trip: ~1e-9 deg
    assert got == pytest.approx([lon, lat], abs=1e-8)
    assert lonlat_of_enu(np.empty((0, 3)), ORIGIN) == []


def test_the_page_shows_the_vacuum_and_drag_aware_iip_tracks_and_the_footprint(tmp_path) -> None:
    # a vacuum IIP moving downrange, a drag-aware one short of it, around a footprint
    vacuum = [point_msg(1000.0 * k, 10.0 * k, -5.0 * k) for k in range(50)]
    drag = [point_msg(800.0 * k, 8.0 * k, -4.0 * k) for k in range(20)]
    lat, lon, _ = enu_to_geodetic(30e3, 0.0, -70.0, ORIGIN)
    messages = {
        "debris/iip": vacuum,
        "debris/iip_drag": drag,
        "debris/footprint_geojson": [
            SimpleNamespace(data=footprint_document((float(lon), float(lat)), 0.05))
        ],
        "debris/impact_points": [
            SimpleNamespace(poses=[pose(30e3, 0.0, -70.0), pose(30.5e3, 100.0, -70.0)])
        ],
        "debris/path": [],
    }
    limits = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "geometry": json.loads(footprint_document((-52.0, 5.2), 0.5))["features"][0][
                    "geometry"
                ],
                "properties": {"name": "synthetic_flight_corridor", "kind": "corridor"},
            }
        ],
    }
    content = demo_map_content(messages, RECORD, ORIGIN, limits, None, warning_s=10.0)
    assert len(content.vacuum_iip_track) == 50 and len(content.iip_track) == 20
    assert content.vacuum_iip_track[-1] == pytest.approx(
        lonlat_of_enu(np.array([49e3, 490.0, -245.0]), ORIGIN)[0]
    )
    assert content.footprint is not None
    (part,) = content.footprint["features"]  # the footprint alone, not the GeoJSON's iip
    assert shape(part["geometry"]).contains(Point(float(lon), float(lat)))
    assert len(content.impact_points) == 1  # the dispersed members: the nominal is apart
    assert content.nominal_impact == [-49.2, 5.2]
    # 4 s to the corridor's edge, below limits.warning_s: the record's alarm state is warning
    assert content.limit_states == {
        "synthetic_flight_corridor": "warning",
        "synthetic_town": "clear",
    }
    assert "alarm warning" in content.title and "Ec 3.2e-07" in content.title

    page = write_demo_map(tmp_path / "forecast.html", messages, RECORD, ORIGIN, limits).read_text()
    assert network_resources(page) == []
    assert "IIP (vacuum)" in page and "IIP (drag-aware)" in page and "footprint" in page


def test_summary_lines_of_the_alarm_and_the_risk() -> None:
    assert alarm_line(RECORD) == (
        "warning (2 areas; least margin 2.5 km, synthetic_flight_corridor)"
    )
    violated = dict(RECORD, limits=[dict(RECORD["limits"][1], violated=True, margin_m=-300.0)])
    assert alarm_line(dict(violated, alarm={"state": "violation"})) == (
        "violation (1 areas; violated: synthetic_town)"
    )
    assert risk_line(RECORD) == (
        "3.20e-07 if terminated (limit 1e-02: below; casualty area 1234 m^2)"
    )
    # the instants the node's alarm and risk are of, into the flight
    assert alarm_line(RECORD, 100.0).startswith("warning at 35.0 s (2 areas")
    with_stamp = dict(RECORD, risk=dict(RECORD["risk"], stamp_s=168.5))
    assert risk_line(with_stamp, 100.0).startswith("3.20e-07 if terminated at 68.5 s (limit")
    without: dict[str, Any] = {"alarm": None, "limits": None, "risk": None}
    assert alarm_line(without).startswith("n/a")
    assert risk_line(without).startswith("n/a")


def test_the_demo_gives_the_node_the_shipped_synthetic_files() -> None:
    params = demo_parameters(DEFAULT_LIMITS, DEFAULT_POPULATION)
    assert params["limits.geojson"] == "synthetic_limits.geojson"
    assert params["risk.population_geojson"] == "synthetic_population.geojson"
    with pytest.raises(DemoError, match="limits.geojson: .*no_such.geojson"):
        demo_parameters("no_such.geojson", DEFAULT_POPULATION)
    with pytest.raises(DemoError, match="risk.population_geojson"):
        demo_parameters(DEFAULT_LIMITS, "no_such.geojson")
    assert demo_parameters("", "")["limits.geojson"] == ""
    shipped = params["footprint.ensemble_size"]
    assert demo_parameters("", "", 500)["footprint.ensemble_size"] == 500 != shipped
