"""Footprint GeoJSON (RFC 7946) and its validator (tumble_ros.forecast.geojson)."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import MultiPolygon, Point, Polygon

from tumble_ros.forecast.footprint import RollingFootprint, containment_polygon
from tumble_ros.forecast.geodesy import GeodeticOrigin, geodetic_to_enu
from tumble_ros.forecast.geojson import (
    footprint_geojson,
    polygon_area_m2,
    to_json,
    utc_iso8601,
    validate_rfc7946,
)

EQUATOR = GeodeticOrigin(latitude_deg=0.3, longitude_deg=9.5, altitude_m=5.0)
KOUROU = GeodeticOrigin(latitude_deg=5.2390, longitude_deg=-52.7683, altitude_m=12.0)
ANDOYA = GeodeticOrigin(latitude_deg=69.2943, longitude_deg=16.0205, altitude_m=30.0)
SVALBARD = GeodeticOrigin(latitude_deg=78.92, longitude_deg=11.93, altitude_m=0.0)
ORIGINS = {"equator": EQUATOR, "kourou": KOUROU, "andoya": ANDOYA, "svalbard": SVALBARD}

PROPERTIES = {
    "stamp_s": 1_767_225_600.25,
    "window_s": 10.0,
    "ensemble_size": 256,
    "containment": 0.997,
    "margin_m": 100.0,
    "model": "exact",
    "fall_mode_counts": {"RM": 200, "OM": 56},
}


def impact_cloud(seed: int, n: int = 400, downrange_m: float = 150_000.0) -> np.ndarray:
    """Impacts 150 km north-east of the origin (far enough for the Earth's curvature to count:
    the ground plane is 1.8 km above the ellipsoid there), a few hundred metres across."""
    rng = np.random.default_rng(seed)
    bearing = math.radians(40.0)
    centre = downrange_m * np.array([math.sin(bearing), math.cos(bearing)])
    return centre + rng.normal(size=(n, 2)) * [600.0, 250.0]


def document_for(origin: GeodeticOrigin, seed: int = 0) -> tuple[dict, np.ndarray, Polygon]:
    points = impact_cloud(seed)
    footprint = containment_polygon(points, margin_m=100.0).polygon
    assert footprint is not None
    iip = np.median(points, axis=0)
    document = footprint_geojson(origin, footprint, iip, points, PROPERTIES)
    return document, points, footprint


def feature(document: dict, kind: str) -> dict:
    (found,) = [f for f in document["features"] if f["properties"]["kind"] == kind]
    return found


def to_enu(positions: list, origin: GeodeticOrigin) -> np.ndarray:
    array = np.asarray(positions, dtype=np.float64)
    east, north, up = geodetic_to_enu(array[:, 1], array[:, 0], array[:, 2], origin)
    return np.column_stack([east, north, up])


@pytest.mark.parametrize("origin", ORIGINS.values(), ids=ORIGINS.keys())
def test_document_validates_and_maps_back_to_the_enu_points(origin: GeodeticOrigin) -> None:
    # 1 cm: far below what a footprint resolves (metres), and above what the output loses.
    # Rounding to 1e-8 deg moves a point by at most 0.8 mm, the height by 0.5 mm, and the
    # geodesy round trip is good to far below that.
    document, points, footprint = document_for(origin)
    validate_rfc7946(document)
    validate_rfc7946(json.loads(to_json(document)))

    impacts = to_enu(feature(document, "impact_points")["geometry"]["coordinates"], origin)
    np.testing.assert_allclose(impacts[:, :2], points, atol=0.01)
    np.testing.assert_allclose(impacts[:, 2], 0.0, atol=0.01)
    iip = to_enu([feature(document, "iip")["geometry"]["coordinates"]], origin)[0]
    np.testing.assert_allclose(iip[:2], np.median(points, axis=0), atol=0.01)

    geometry = feature(document, "footprint")["geometry"]
    assert geometry["type"] == "Polygon"
    (exterior,) = geometry["coordinates"]
    vertices = to_enu(exterior, origin)
    np.testing.assert_allclose(vertices[:, 2], 0.0, atol=0.01)  # on the ground plane
    distances = shapely.distance(footprint.exterior, shapely.points(vertices[:, :2]))
    assert np.max(distances) < 0.01
    # every vertex of the ENU footprint is there: a ring mapped, not resampled
    assert len(exterior) == len(footprint.exterior.coords)


@pytest.mark.parametrize("origin", ORIGINS.values(), ids=ORIGINS.keys())
def test_rings_are_closed_counter_clockwise_and_in_lon_lat_order(origin: GeodeticOrigin) -> None:
    document, points, _ = document_for(origin)
    (exterior,) = feature(document, "footprint")["geometry"]["coordinates"]
    assert exterior[0] == exterior[-1] and len(exterior) >= 4
    assert shapely.LinearRing([p[:2] for p in exterior]).is_ccw
    # lon/lat order: the impacts are north-east of the origin, so both grow
    iip = feature(document, "iip")["geometry"]["coordinates"]
    assert iip[0] > origin.longitude_deg and iip[1] > origin.latitude_deg
    # 8 decimals of a degree (about 1 mm), 3 of a metre
    for position in exterior:
        assert position[0] == round(position[0], 8) and position[1] == round(position[1], 8)
        assert position[2] == round(position[2], 3)


def test_holes_are_clockwise() -> None:
    shell = [(-2000.0, -2000.0), (2000.0, -2000.0), (2000.0, 2000.0), (-2000.0, 2000.0)]
    hole = [(-500.0, -500.0), (-500.0, 500.0), (500.0, 500.0), (500.0, -500.0)]
    ring_with_hole = Polygon(shell[::-1], [hole[::-1]])  # both orientations wrong on purpose
    document = footprint_geojson(KOUROU, ring_with_hole, None, None, PROPERTIES)
    validate_rfc7946(document)
    exterior, interior = feature(document, "footprint")["geometry"]["coordinates"]
    assert shapely.LinearRing([p[:2] for p in exterior]).is_ccw
    assert not shapely.LinearRing([p[:2] for p in interior]).is_ccw


def test_a_multipolygon_union_serialises() -> None:
    rolling = RollingFootprint(window_s=10.0)
    for stamp, downrange in ((0.0, 150_000.0), (1.0, 170_000.0)):  # two far-apart states
        footprint = containment_polygon(impact_cloud(1, downrange_m=downrange)).polygon
        rolling.add(stamp, footprint)
    union = rolling.union()
    assert isinstance(union, MultiPolygon)
    document = footprint_geojson(ANDOYA, union, None, None, PROPERTIES)
    validate_rfc7946(json.loads(to_json(document)))
    footprint = feature(document, "footprint")
    assert footprint["geometry"]["type"] == "MultiPolygon"
    assert len(footprint["geometry"]["coordinates"]) == 2
    # area_m2 is the ENU union's, rounded to 1e-3 m^2
    assert footprint["properties"]["area_m2"] == pytest.approx(union.area, abs=1e-3)
    assert polygon_area_m2(union) == union.area and polygon_area_m2(None) == 0.0


def test_a_footprint_across_the_antimeridian_is_cut_in_two() -> None:
    origin = GeodeticOrigin(latitude_deg=-33.9, longitude_deg=180.0, altitude_m=50.0)
    footprint = Point(0.0, 0.0).buffer(3000.0)  # 0.03 deg of longitude each way
    document = footprint_geojson(origin, footprint, [0.0, 0.0], None, PROPERTIES)
    validate_rfc7946(document)
    geometry = feature(document, "footprint")["geometry"]
    assert geometry["type"] == "MultiPolygon" and len(geometry["coordinates"]) == 2
    longitudes = [p[0] for polygon in geometry["coordinates"] for p in polygon[0]]
    assert max(longitudes) == 180.0 and min(longitudes) == -180.0
    # a disc centred on the antimeridian: two mirror halves. 1e-6: their lon/lat areas differ
    # by the 1e-8 deg snapping along a 0.05 deg edge, and by the buffer's vertex placement
    east, west = (Polygon([p[:2] for p in polygon[0]]) for polygon in geometry["coordinates"])
    assert east.area == pytest.approx(west.area, rel=1e-6)


def test_properties_are_on_every_feature_and_plain_json() -> None:
    properties = dict(PROPERTIES, extra=np.float64(math.nan), count=np.int64(3))
    document = footprint_geojson(KOUROU, None, None, None, properties)
    for item in (*document["features"], document):
        props = item["properties"]
        assert props["stamp_iso"] == "2026-01-01T00:00:00.250Z"
        assert props["fall_mode_counts"] == {"RM": 200, "OM": 56}
        assert props["extra"] is None  # NaN has no JSON form
    assert feature(document, "impact_points")["properties"]["count"] == 0
    assert utc_iso8601(0.0) == "1970-01-01T00:00:00.000Z"
    with pytest.raises(TypeError):
        footprint_geojson(KOUROU, None, None, None, {"bad": object()})


def test_missing_parts_have_null_geometries() -> None:
    document = footprint_geojson(KOUROU, None, None, np.full((3, 2), np.nan), None)
    validate_rfc7946(document)
    assert [f["geometry"] for f in document["features"]] == [None, None, None]


def test_positions_without_height() -> None:
    points = impact_cloud(2)
    footprint = containment_polygon(points).polygon
    document = footprint_geojson(EQUATOR, footprint, points[0], points, None, with_height=False)
    validate_rfc7946(document)
    assert len(feature(document, "iip")["geometry"]["coordinates"]) == 2
    exterior = feature(document, "footprint")["geometry"]["coordinates"][0]
    assert {len(p) for p in exterior} == {2}


def test_to_json_is_compact_and_refuses_nan() -> None:
    text = to_json({"type": "Point", "coordinates": [1.5, 2.5]})
    assert text == '{"type":"Point","coordinates":[1.5,2.5]}'
    with pytest.raises(ValueError):
        to_json({"type": "Point", "coordinates": [math.nan, 2.5]})


# ---------------------------------------------------------------- the validator itself


@pytest.fixture
def valid() -> dict:
    document, _, _ = document_for(KOUROU)
    validate_rfc7946(document)
    return document


def footprint_ring(document: dict) -> list:
    return feature(document, "footprint")["geometry"]["coordinates"][0]


def test_validator_rejects_a_clockwise_exterior(valid: dict) -> None:
    ring = footprint_ring(valid)
    ring.reverse()
    with pytest.raises(ValueError, match="counter-clockwise"):
        validate_rfc7946(valid)


def test_validator_rejects_an_open_ring(valid: dict) -> None:
    footprint_ring(valid).pop()
    with pytest.raises(ValueError, match="not closed"):
        validate_rfc7946(valid)


def test_validator_rejects_a_ring_of_three_positions(valid: dict) -> None:
    geometry = feature(valid, "footprint")["geometry"]
    ring = geometry["coordinates"][0]
    geometry["coordinates"][0] = [ring[0], ring[1], ring[0]]
    with pytest.raises(ValueError, match="at least 4 positions"):
        validate_rfc7946(valid)


def test_validator_rejects_swapped_latitude_and_longitude() -> None:
    # East of 90 deg a longitude read as a latitude is out of range.
    origin = GeodeticOrigin(latitude_deg=40.9, longitude_deg=100.3, altitude_m=1000.0)  # Jiuquan
    document, _, _ = document_for(origin)
    validate_rfc7946(document)
    for item in document["features"]:
        geometry = item["geometry"]
        if geometry["type"] == "Point":
            geometry["coordinates"] = [geometry["coordinates"][1], geometry["coordinates"][0]]
    with pytest.raises(ValueError, match=r"latitude 10\d\.\d+ is outside"):
        validate_rfc7946(document)


def test_validator_rejects_a_hole_counter_clockwise(valid: dict) -> None:
    shell = footprint_ring(valid)
    centre = np.mean([p[:2] for p in shell[:-1]], axis=0)
    hole = [[centre[0] + dx, centre[1] + dy, 0.0] for dx, dy in [(0, 0), (1e-4, 0), (0, 1e-4)]]
    feature(valid, "footprint")["geometry"]["coordinates"].append([*hole, hole[0]])
    with pytest.raises(ValueError, match="hole must be clockwise"):
        validate_rfc7946(valid)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.pop("features"), "features"),
        (lambda d: d.update(type="Collection"), "unknown GeoJSON type"),
        (lambda d: d["features"][0].pop("properties"), "'properties' member"),
        (lambda d: d["features"][1]["geometry"].update(type="Circle"), "unknown geometry"),
        (lambda d: d["features"][1]["geometry"].pop("coordinates"), "'coordinates' member"),
        (lambda d: d["features"][1]["geometry"].update(coordinates=[200.0, 10.0]), "longitude"),
        (lambda d: d["features"][1]["geometry"].update(coordinates=[1.0]), "2 or 3 numbers"),
        (lambda d: d["features"][1]["geometry"].update(coordinates=[1.0, True]), "finite numbers"),
        (lambda d: d["features"][1]["geometry"].update(coordinates=[1.0, math.inf]), "finite"),
        (lambda d: d["features"][0].update(id=[1]), "string or a number"),
        (lambda d: d.update(bbox=[1.0, 2.0]), "bbox"),
    ],
)
def test_validator_rejects_broken_structure(valid: dict, mutate, message: str) -> None:
    broken = copy.deepcopy(valid)
    mutate(broken)
    with pytest.raises(ValueError, match=message):
        validate_rfc7946(broken)


def test_validator_rejects_a_ring_jumping_across_the_antimeridian() -> None:
    ring = [[179.9, -10.0], [-179.9, -10.0], [-179.9, -10.1], [179.9, -10.1], [179.9, -10.0]]
    with pytest.raises(ValueError, match="antimeridian"):
        validate_rfc7946({"type": "Polygon", "coordinates": [ring]})


def test_validator_rejects_a_document_that_is_not_an_object() -> None:
    with pytest.raises(ValueError, match="object"):
        validate_rfc7946([])
