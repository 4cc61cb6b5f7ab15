"""Impact limits: margins, violations and the limits file (tumble_ros.forecast.limits)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from geographiclib.geodesic import Geodesic
from shapely.geometry import Point, Polygon, box

from tumble_ros.forecast.geodesy import enu_to_geodetic
from tumble_ros.forecast.geojson import validate_rfc7946
from tumble_ros.forecast.limits import (
    CORRIDOR,
    KEEP_OUT,
    STATE_COLOURS,
    LimitsError,
    LimitStatus,
    combine_statuses,
    evaluate_limits,
    inscribed_radius_m,
    limit_features,
    limits_from_geojson,
    limits_from_parameters,
    load_limits,
)
from tumble_ros.parameters import default_parameters

WGS84 = Geodesic.WGS84


def _limits(enu_areas, *specs):
    """A LimitSet from (name, kind, ring_enu_m) triples."""
    features = [enu_areas.feature(ring, {"name": n, "kind": k}) for n, k, ring in specs]
    return limits_from_geojson(enu_areas.collection(*features), "test limits")


def _ground_distance_to_ring(origin, point_enu_m, ring_lonlat) -> float:
    """Smallest geodesic distance (geographiclib) from a world point's foot to a ring whose edges
    are straight in longitude and latitude (RFC 7946), sampled every 1/2000 of each edge."""
    lat0, lon0, _ = enu_to_geodetic(*point_enu_m, origin)
    best = math.inf
    for a, b in zip(ring_lonlat[:-1], ring_lonlat[1:], strict=True):
        for f in np.linspace(0.0, 1.0, 2001):
            lon = a[0] + f * (b[0] - a[0])
            lat = a[1] + f * (b[1] - a[1])
            best = min(best, WGS84.Inverse(float(lat0), float(lon0), lat, lon)["s12"])
    return best


def test_a_keep_out_square_around_the_nominal_impact_is_violated(enu_areas, kourou) -> None:
    limits = _limits(enu_areas, ("box", KEEP_OUT, enu_areas.square(40e3, 0.0, 5e3)))
    (status,) = evaluate_limits(limits, kourou, nominal_enu_m=[40e3, 0.0, 0.0])
    assert status.violated and status.nominal_inside
    assert status.iip_inside is None and status.footprint_intersects is None
    # the depth of a point inside is its distance to the edge: 5 km (1 %: the ground distance)
    assert status.margin_m == pytest.approx(-5e3, rel=0.01)


@pytest.mark.parametrize("gap_m", [30e3, 100e3])
def test_a_square_away_is_clear_by_the_ground_distance(enu_areas, kourou, gap_m) -> None:
    nominal = np.array([60e3, 20e3, 0.0])
    ring = enu_areas.square(60e3 + gap_m + 5e3, 20e3, 5e3)
    limits = _limits(enu_areas, ("far", KEEP_OUT, ring))
    (status,) = evaluate_limits(limits, kourou, nominal_enu_m=nominal)
    true = _ground_distance_to_ring(kourou, nominal, enu_areas.ring(ring))
    assert not status.violated and status.nominal_inside is False
    # the tolerance: 1 % of the geodesic distance (the plane is good to 4e-5 here)
    assert status.margin_m == pytest.approx(true, rel=0.01)
    assert status.margin_m == pytest.approx(true, rel=1e-3)


def test_the_margin_covers_every_violator(enu_areas, kourou) -> None:
    # The nominal is clear by 10 km, the IIP by 2 km: the margin is the IIP's.
    limits = _limits(enu_areas, ("box", KEEP_OUT, enu_areas.square(0.0, 0.0, 5e3)))
    (status,) = evaluate_limits(
        limits, kourou, nominal_enu_m=[15e3, 0.0, 0.0], iip_enu_m=[0.0, 7e3, 0.0]
    )
    assert status.margin_m == pytest.approx(2e3, rel=0.01)
    # with the IIP inside by 1 km and the nominal outside, the depth is the IIP's
    (status,) = evaluate_limits(
        limits, kourou, nominal_enu_m=[15e3, 0.0, 0.0], iip_enu_m=[0.0, 4e3, 0.0]
    )
    assert status.violated and status.iip_inside and not status.nominal_inside
    assert status.margin_m == pytest.approx(-1e3, rel=0.01)


def test_a_footprint_overlap_has_the_depth_of_its_inscribed_circle(enu_areas, kourou) -> None:
    # A footprint disk of 10 km cut by a keep-out 5 km inside it: the overlap is a circular
    # segment of height 5 km, whose largest inscribed circle has radius 2.5 km.
    footprint = Point(50e3, 0.0).buffer(10e3, 256)
    keep_out = [(55e3, -30e3), (90e3, -30e3), (90e3, 30e3), (55e3, 30e3)]
    limits = _limits(enu_areas, ("cut", KEEP_OUT, keep_out))
    (status,) = evaluate_limits(limits, kourou, footprint_enu=footprint)
    assert status.footprint_intersects and status.violated
    assert status.margin_m == pytest.approx(-2.5e3, rel=0.01)


def test_corridor_holding_the_footprint_is_clear_and_one_cutting_it_is_violated(
    enu_areas, kourou
) -> None:
    footprint = Point(50e3, 0.0).buffer(10e3, 256)
    wide = _limits(enu_areas, ("wide", CORRIDOR, enu_areas.square(50e3, 0.0, 30e3)))
    (status,) = evaluate_limits(
        wide, kourou, nominal_enu_m=[50e3, 0.0, 0.0], footprint_enu=footprint
    )
    assert not status.violated and status.footprint_intersects and status.nominal_inside
    # the footprint's edge is 20 km from the corridor's
    assert status.margin_m == pytest.approx(20e3, rel=0.01)
    # a corridor 6 km wide on either side cuts 4 km off the disk on both sides
    narrow = _limits(
        enu_areas, ("narrow", CORRIDOR, [(0.0, -6e3), (100e3, -6e3), (100e3, 6e3), (0.0, 6e3)])
    )
    (status,) = evaluate_limits(
        narrow, kourou, nominal_enu_m=[50e3, 0.0, 0.0], footprint_enu=footprint
    )
    assert status.violated and status.nominal_inside
    # a circular segment of height 4 km: inscribed radius 2 km
    assert status.margin_m == pytest.approx(-2e3, rel=0.01)


def test_points_outside_a_corridor_violate_it_by_their_distance(enu_areas, kourou) -> None:
    limits = _limits(
        enu_areas, ("lane", CORRIDOR, [(0.0, -5e3), (100e3, -5e3), (100e3, 5e3), (0.0, 5e3)])
    )
    (status,) = evaluate_limits(limits, kourou, iip_enu_m=[50e3, 8e3, 0.0])
    assert status.violated and status.iip_inside is False
    assert status.margin_m == pytest.approx(-3e3, rel=0.01)
    (status,) = evaluate_limits(limits, kourou, iip_enu_m=[50e3, 1e3, 0.0])
    assert not status.violated and status.margin_m == pytest.approx(4e3, rel=0.01)


def test_touching_is_violating(enu_areas, kourou) -> None:
    # Two squares sharing an edge in lon/lat: the footprint (drawn from the same lon/lat
    # corners) touches the keep-out along it.
    limits = _limits(enu_areas, ("box", KEEP_OUT, enu_areas.square(10e3, 0.0, 5e3)))
    footprint = box(0.0, -5e3, 5e3, 5e3)
    (status,) = evaluate_limits(limits, kourou, footprint_enu=footprint)
    assert status.margin_m is not None and abs(status.margin_m) < 1.0
    assert status.violated == (status.margin_m <= 0.0)


def test_violated_is_exactly_a_non_positive_margin(enu_areas, kourou) -> None:
    rng = np.random.default_rng(3)
    specs = []
    for i in range(12):
        kind = KEEP_OUT if i % 2 else CORRIDOR
        specs.append(
            (f"a{i}", kind, enu_areas.square(*rng.uniform(-40e3, 40e3, 2), rng.uniform(2e3, 30e3)))
        )
    limits = _limits(enu_areas, *specs)
    for _ in range(10):
        centre = rng.uniform(-30e3, 30e3, 2)
        footprint = Point(*centre).buffer(rng.uniform(1e3, 15e3))
        statuses = evaluate_limits(
            limits,
            kourou,
            nominal_enu_m=[*centre, 0.0],
            iip_enu_m=[*(centre + rng.normal(0, 5e3, 2)), 0.0],
            footprint_enu=footprint,
        )
        for status in statuses:
            assert status.violated == (status.margin_m <= 0.0)
            if status.kind == KEEP_OUT and status.footprint_intersects:
                assert status.violated


def test_holes_and_multipolygons(enu_areas, kourou) -> None:
    ring = enu_areas.square(0.0, 0.0, 20e3)
    hole = enu_areas.square(0.0, 0.0, 5e3)[::-1]
    feature = enu_areas.feature(ring, {"name": "donut", "kind": KEEP_OUT}, [hole])
    limits = limits_from_geojson(enu_areas.collection(feature), "test")
    # in the hole: clear by the distance to the hole's edge
    (status,) = evaluate_limits(limits, kourou, nominal_enu_m=[0.0, 2e3, 0.0])
    assert not status.violated and status.margin_m == pytest.approx(3e3, rel=0.01)
    parts = {
        "type": "Feature",
        "properties": {"name": "islands", "kind": KEEP_OUT},
        "geometry": {
            "type": "MultiPolygon",
            "coordinates": [
                [enu_areas.ring(enu_areas.square(-30e3, 0.0, 5e3))],
                [enu_areas.ring(enu_areas.square(30e3, 0.0, 5e3))],
            ],
        },
    }
    limits = limits_from_geojson(enu_areas.collection(parts), "test")
    (status,) = evaluate_limits(limits, kourou, nominal_enu_m=[30e3, 1e3, 0.0])
    assert status.violated and status.margin_m == pytest.approx(-4e3, rel=0.01)


def test_a_corridor_cut_at_the_antimeridian_has_no_edge_there(enu_areas) -> None:
    # A corridor from 179.5 E to 179.5 W along the equator, cut in two at 180 (RFC 7946 3.1.9);
    # the IIP sits on the cut, 10 km inside the southern edge and 50 km from the ends.
    from tumble_ros.forecast.geodesy import GeodeticOrigin

    origin = GeodeticOrigin(0.0, 180.0, 0.0)
    east = [[179.5, -0.2], [180.0, -0.2], [180.0, 0.2], [179.5, 0.2], [179.5, -0.2]]
    west = [[-180.0, -0.2], [-179.5, -0.2], [-179.5, 0.2], [-180.0, 0.2], [-180.0, -0.2]]
    feature = {
        "type": "Feature",
        "properties": {"name": "dateline", "kind": CORRIDOR},
        "geometry": {"type": "MultiPolygon", "coordinates": [[east], [west]]},
    }
    limits = limits_from_geojson({"type": "FeatureCollection", "features": [feature]}, "test")
    iip_south = 0.2 * 110_574.0 - 10e3  # metres north of the southern edge at 0.2 deg S
    (status,) = evaluate_limits(limits, origin, iip_enu_m=[0.0, -iip_south, 0.0])
    assert not status.violated
    assert status.margin_m == pytest.approx(10e3, rel=0.01)


def test_without_limits_or_anything_to_check(enu_areas, kourou) -> None:
    assert evaluate_limits(None, kourou, nominal_enu_m=[0.0, 0.0, 0.0]) == []
    limits = _limits(enu_areas, ("box", KEEP_OUT, enu_areas.square(0.0, 0.0, 1e3)))
    (status,) = evaluate_limits(limits, kourou)
    assert status.margin_m is None and not status.violated
    assert status.as_dict() == {
        "name": "box",
        "kind": KEEP_OUT,
        "nominal_inside": None,
        "iip_inside": None,
        "footprint_intersects": None,
        "violated": False,
        "margin_m": None,
    }


def test_inscribed_radius_of_simple_shapes() -> None:
    assert inscribed_radius_m(box(0, 0, 10, 4)) == pytest.approx(2.0, rel=2e-3)
    assert inscribed_radius_m(Point(0, 0).buffer(7.0, 256)) == pytest.approx(7.0, rel=2e-3)
    assert inscribed_radius_m(Polygon()) == 0.0
    # a sliver thinner than the tolerance (1e-5 of its size: 0.1 m) has its depth from
    # negative buffers, within 2^-12 of the tolerance
    assert inscribed_radius_m(box(0, 0, 1e4, 0.02)) == pytest.approx(0.01, abs=0.1 / 4096)
    # a disk with a sliver tail: the disk's radius
    tailed = shapely.union(Point(0, 0).buffer(50.0, 128), box(0, -1e-3, 5e3, 1e-3))
    assert inscribed_radius_m(tailed) == pytest.approx(50.0, rel=5e-3)


def test_limit_features_are_coloured_geojson(enu_areas, kourou) -> None:
    limits = _limits(
        enu_areas,
        ("near", KEEP_OUT, enu_areas.square(0.0, 0.0, 2e3)),
        ("soon", KEEP_OUT, enu_areas.square(20e3, 0.0, 2e3)),
        ("lane", CORRIDOR, enu_areas.square(0.0, 0.0, 50e3)),
    )
    statuses = evaluate_limits(limits, kourou, nominal_enu_m=[0.0, 0.0, 0.0])
    features = limit_features(limits, statuses, [0.0, 4.0, None], warning_s=10.0)
    validate_rfc7946({"type": "FeatureCollection", "features": features})
    states = [f["properties"]["state"] for f in features]
    assert states == ["violation", "warning", "clear"]
    for feature, state in zip(features, states, strict=True):
        properties = feature["properties"]
        assert properties["kind"] == "limit"
        assert properties["stroke"] == properties["fill"] == STATE_COLOURS[state]
    assert features[2]["properties"]["limit_kind"] == CORRIDOR
    json.dumps(features, allow_nan=False)


def test_shipped_limits_are_synthetic_and_hold_the_demo_ascent(kourou) -> None:
    limits = load_limits("synthetic_limits.geojson")
    assert {area.kind for area in limits.areas} == {KEEP_OUT, CORRIDOR}
    assert all(area.properties.get("synthetic") is True for area in limits.areas)
    assert all("ynthetic" in area.properties.get("description", "") for area in limits.areas)
    from tumble_ros.forecast.ascent import AscentProfile, simulate_ascent
    from tumble_ros.forecast.dispersions import Dispersions
    from tumble_ros.forecast.footprint import containment_polygon
    from tumble_ros.forecast.planar_state import VehicleState
    from tumble_ros.forecast.world_fall import forecast_ensemble
    from tumble_ros.parameters import default_parameters
    from tumble_ros.physics import FallModel

    params = default_parameters()
    model = FallModel.from_parameters(params)
    ascent = simulate_ascent(AscentProfile.from_parameters(params), 60.0, 1.0)
    for k in (10, 40, 60):
        state = VehicleState(
            float(k),
            ascent.position_m[k],
            ascent.velocity_m_s[k],
            ascent.orientation_xyzw[k],
            ascent.angular_velocity_rad_s[k],
        )
        _, impacts = forecast_ensemble(model, state, Dispersions.from_parameters(params), 256, 0)
        dispersed = impacts.impact_enu_m[1:][impacts.impacted[1:]]
        footprint = containment_polygon(dispersed[:, :2], 0.997).polygon
        statuses = evaluate_limits(
            limits, kourou, nominal_enu_m=impacts.impact_enu_m[0], footprint_enu=footprint
        )
        by_name = {status.name: status for status in statuses}
        corridor = by_name["synthetic_flight_corridor"]
        assert corridor.nominal_inside and not corridor.violated and corridor.margin_m > 1e3
        assert not any(status.violated for status in statuses)


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (
            lambda f: f["properties"].update(kind="no_go"),
            r"feature 0 \('a'\): unknown kind 'no_go'",
        ),
        (
            lambda f: f["properties"].pop("name"),
            r"feature 0: needs a non-empty string property 'name'",
        ),
        (lambda f: f["properties"].update(name=""), r"feature 0 \(''\): needs a non-empty"),
        (
            lambda f: f.update(geometry={"type": "Point", "coordinates": [0, 0]}),
            r"feature 0 \('a'\): geometry type 'Point'",
        ),
        (lambda f: f.update(geometry=None), r"feature 0 \('a'\): needs a Polygon or MultiPolygon"),
        (lambda f: f["geometry"]["coordinates"][0].pop(), r"ring 0: ring is not closed"),
        (
            lambda f: f["geometry"]["coordinates"][0].__setitem__(
                slice(1, None), f["geometry"]["coordinates"][0][-2:]
            ),
            r"at least 4 positions",
        ),
        (
            lambda f: f["geometry"]["coordinates"][0][1].__setitem__(1, 95.0),
            r"is not a WGS-84 \[longitude, latitude\]",
        ),
        (
            lambda f: f["geometry"]["coordinates"][0][1].__setitem__(0, "x"),
            r"position 1: expected \[longitude, latitude\] numbers",
        ),
        (lambda f: f.update(type="Thing"), r"feature 0 is not a GeoJSON Feature"),
    ],
)
def test_bad_features_give_one_line_naming_the_feature(enu_areas, mutate, expected) -> None:
    feature = enu_areas.feature(enu_areas.square(0.0, 0.0, 1e3), {"name": "a", "kind": KEEP_OUT})
    mutate(feature)
    with pytest.raises(LimitsError, match=expected) as error:
        limits_from_geojson(enu_areas.collection(feature), "limits.geojson")
    assert "\n" not in str(error.value) and str(error.value).startswith("limits.geojson")


def test_a_self_intersecting_limit_is_refused(enu_areas) -> None:
    bow_tie = [(0.0, 0.0), (1e3, 1e3), (1e3, 0.0), (0.0, 1e3)]
    feature = enu_areas.feature(bow_tie, {"name": "tie", "kind": KEEP_OUT})
    with pytest.raises(
        LimitsError, match=r"feature 0 \('tie'\): the polygon is not valid \(Self-intersection"
    ) as error:
        limits_from_geojson(enu_areas.collection(feature), "limits.geojson")
    assert "\n" not in str(error.value)


def test_duplicate_names_and_bad_documents(enu_areas, tmp_path) -> None:
    a = enu_areas.feature(enu_areas.square(0.0, 0.0, 1e3), {"name": "a", "kind": KEEP_OUT})
    with pytest.raises(
        LimitsError, match=r"feature 1 \('a'\): the name 'a' is used by an earlier area"
    ):
        limits_from_geojson(enu_areas.collection(a, a), "limits.geojson")
    with pytest.raises(LimitsError, match="expected a GeoJSON FeatureCollection"):
        limits_from_geojson(a, "limits.geojson")
    broken = tmp_path / "broken.geojson"
    broken.write_text('{"type": "FeatureCollection", "features": [', encoding="utf-8")
    with pytest.raises(LimitsError, match=r"broken.geojson is not valid JSON \(line 1"):
        load_limits(broken)
    with pytest.raises(LimitsError, match="no file"):
        load_limits(tmp_path / "missing.geojson")


def test_status_entries_are_json_ready(enu_areas, kourou) -> None:
    limits = _limits(enu_areas, ("box", KEEP_OUT, enu_areas.square(0.0, 0.0, 1e3)))
    statuses = evaluate_limits(
        limits,
        kourou,
        nominal_enu_m=[5e3, 0, 0],
        iip_enu_m=[6e3, 0, 0],
        footprint_enu=box(3e3, -1e3, 4e3, 1e3),
    )
    entry = statuses[0].as_dict()
    assert isinstance(statuses[0], LimitStatus)
    assert list(entry) == [
        "name",
        "kind",
        "nominal_inside",
        "iip_inside",
        "footprint_intersects",
        "violated",
        "margin_m",
    ]
    assert json.loads(json.dumps(entry, allow_nan=False)) == entry


def test_limits_from_the_parameters_and_pickling(enu_areas, kourou) -> None:
    import pickle

    params = default_parameters()
    assert limits_from_parameters(params) is None  # limits.geojson: "" by default
    limits = limits_from_parameters({**params, "limits.geojson": "synthetic_limits.geojson"})
    assert limits is not None and len(limits) == 4
    with pytest.raises(
        LimitsError, match=r"^limits.geojson: limits file: no file 'nowhere.geojson'"
    ):
        limits_from_parameters({**params, "limits.geojson": "nowhere.geojson"})
    # the node's worker process receives limit sets by pickle
    copy = pickle.loads(pickle.dumps(limits))
    kwargs = {"nominal_enu_m": [30e3, 2e3, 0.0], "footprint_enu": Point(30e3, 0.0).buffer(4e3)}
    assert evaluate_limits(copy, kourou, **kwargs) == evaluate_limits(limits, kourou, **kwargs)


@pytest.mark.parametrize(
    ("footprint_centre_m", "nominal_m", "iip_m"),
    [
        ((90e3, 0.0), (90e3, 0.0), (20e3, 0.0)),  # all clear: the IIP is nearest
        ((30e3, 0.0), (30e3, 0.0), (80e3, 0.0)),  # the footprint cuts the box, the IIP is clear
        ((90e3, 0.0), (90e3, 0.0), (50e3, 1e3)),  # only the IIP is inside
        ((47e3, 0.0), (50e3, 0.0), (49e3, 0.0)),  # everything inside
    ],
)
def test_two_partial_evaluations_combine_into_the_whole(
    enu_areas, kourou, footprint_centre_m, nominal_m, iip_m
) -> None:
    """The footprint and nominal at one time, the IIP at another: their combination is the
    status against all three (to 1e-4 of the margin: each evaluation has its own plane)."""
    limits = _limits(
        enu_areas,
        ("box", KEEP_OUT, enu_areas.square(50e3, 0.0, 10e3)),
        ("lane", CORRIDOR, [(-20e3, -30e3), (150e3, -30e3), (150e3, 30e3), (-20e3, 30e3)]),
    )
    footprint = Point(*footprint_centre_m).buffer(8e3, 64)
    nominal, iip = [*nominal_m, 0.0], [*iip_m, 0.0]
    held = evaluate_limits(limits, kourou, nominal_enu_m=nominal, footprint_enu=footprint)
    live = evaluate_limits(limits, kourou, iip_enu_m=iip)
    whole = evaluate_limits(
        limits, kourou, nominal_enu_m=nominal, iip_enu_m=iip, footprint_enu=footprint
    )
    for combined in (combine_statuses(live, held), combine_statuses(held, live)):
        for got, want in zip(combined, whole, strict=True):
            assert got.violated == want.violated, (got, want)
            assert (got.nominal_inside, got.iip_inside, got.footprint_intersects) == (
                want.nominal_inside,
                want.iip_inside,
                want.footprint_intersects,
            )
            assert got.margin_m == pytest.approx(want.margin_m, rel=1e-4)


def test_combining_statuses_of_other_areas_is_refused(enu_areas, kourou) -> None:
    one = _limits(enu_areas, ("a", KEEP_OUT, enu_areas.square(50e3, 0.0, 1e3)))
    other = _limits(enu_areas, ("b", KEEP_OUT, enu_areas.square(50e3, 0.0, 1e3)))
    with pytest.raises(ValueError, match="different limit sets"):
        combine_statuses(
            evaluate_limits(one, kourou, iip_enu_m=[0.0, 0.0, 0.0]),
            evaluate_limits(other, kourou, iip_enu_m=[0.0, 0.0, 0.0]),
        )
    # nothing that can violate on either side: no margin
    (status,) = combine_statuses(evaluate_limits(one, kourou), evaluate_limits(one, kourou))
    assert status.margin_m is None and not status.violated
