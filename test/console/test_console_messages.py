"""Plain data to Foxglove's messages (tumble_ros.console.messages), and the JSON Schemas.

Messages are decoded from their protobuf bytes with their own schema (the FileDescriptorSet
Foxglove ships), so the checks read what the app reads.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from foxglove.messages import LocationFix, SceneUpdate
from foxglove_client import decode_with
from json_schema import SchemaViolationError, validate
from shapely.geometry import Point

from tumble_ros.console import messages, schemas
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.geojson import footprint_geojson
from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.forecast.termination import forecast_termination
from tumble_ros.forecast.termination_ensemble import EnsembleSpec, with_ensemble
from tumble_ros.forecast.termination_record import RecordContext, termination_record
from tumble_ros.parameters import default_parameters
from tumble_ros.physics.fall import FallModel
from tumble_ros.report.styles import (
    LIMIT_COLOURS,
    LIMIT_STATES,
    STYLES,
    limit_state,
    limit_style,
)

ORIGIN = GeodeticOrigin(5.2394, -52.7685, 0.0)


def decoded(message: LocationFix | SceneUpdate) -> dict:
    schema = message.get_schema()
    return decode_with(schema.name, schema.data, message.encode())


def core_document(points: int = 50) -> dict:
    """The core's FeatureCollection: a 2 km disc footprint, an IIP and ``points`` impacts."""
    rng = np.random.default_rng(3)
    impacts = np.column_stack([rng.normal(5000, 300, points), rng.normal(0, 300, points)])
    return footprint_geojson(
        ORIGIN,
        Point(5000.0, 0.0).buffer(2000.0),
        np.array([5000.0, 0.0, 0.0]),
        impacts,
        {"containment": 0.997, "stamp_s": 100.0},
    )


# --------------------------------------------------------------------------------------------
# Location fixes
# --------------------------------------------------------------------------------------------


def test_a_location_fix_carries_the_position_stamp_and_enu_covariance() -> None:
    covariance = np.array([[400.0, 30.0, 0.0], [30.0, 900.0, 0.0], [0.0, 0.0, 1.0]])
    fix = messages.location_fix(
        5.3, -52.6, 12.5, 1234.25, "map", covariance_enu_m2=covariance, colour="#ff0000"
    )
    fields = decoded(fix)
    assert (fields["latitude"], fields["longitude"], fields["altitude"]) == (5.3, -52.6, 12.5)
    assert fields["timestamp"] == {"seconds": 1234, "nanos": 250_000_000}
    assert fields["frame_id"] == "map"
    # Foxglove's LocationFix covariance is ENU row-major, as NavSatFix's: passed as is
    assert fields["position_covariance"] == covariance.reshape(-1).tolist()
    assert fields["position_covariance_type"] == 3  # KNOWN
    assert fields["color"] == {"r": 1.0, "a": 1.0}  # zero fields are not on the wire


def test_a_fix_without_covariance_says_unknown() -> None:
    fields = decoded(messages.location_fix(0.5, 0.5, 0.0, 1.0, "map"))
    assert fields.get("position_covariance_type", 0) == 0  # UNKNOWN (proto3 default)


@pytest.mark.parametrize(
    ("latitude", "longitude", "altitude", "message"),
    [
        (91.0, 0.0, 0.0, "latitude_deg 91"),
        (0.0, -181.0, 0.0, "longitude_deg -181"),
        (math.nan, 0.0, 0.0, "latitude_deg must be finite"),
        (0.0, 0.0, math.inf, "altitude_m must be finite"),
    ],
)
def test_a_fix_out_of_range_is_refused(
    latitude: float, longitude: float, altitude: float, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        messages.location_fix(latitude, longitude, altitude, 0.0, "map")


def test_timestamps_round_to_the_nanosecond_and_refuse_nan() -> None:
    stamp = messages.timestamp(1.0000000004)
    assert (stamp.sec, stamp.nsec) == (1, 0)
    assert (messages.timestamp(-3.0).sec, messages.timestamp(-3.0).nsec) == (0, 0)
    with pytest.raises(ValueError, match="finite"):
        messages.timestamp(math.nan)


# --------------------------------------------------------------------------------------------
# The map's GeoJSON
# --------------------------------------------------------------------------------------------


def test_every_feature_is_styled_and_named_for_the_map_panel() -> None:
    document = messages.map_geojson(core_document(), vacuum_iip=(5.25, -52.70))
    kinds = [f["properties"]["kind"] for f in document["features"]]
    assert kinds == ["footprint", "iip", "impact_points", "vacuum_iip"]
    for feature in document["features"]:
        properties = feature["properties"]
        assert properties["style"] == STYLES[properties["kind"]]
        assert isinstance(properties["name"], str) and properties["name"]
    footprint = document["features"][0]["properties"]
    # the disc's area, pi r^2 = 12.6 km^2 less the polygon's chords (shapely's 16 segments
    # per quadrant: 0.16 %), printed to 3 figures
    assert footprint["name"] == "footprint (containment 0.997, 12.5 km\u00b2)"
    assert document["features"][3]["geometry"] == {"type": "Point", "coordinates": [-52.7, 5.25]}
    assert document["properties"]["stamp_s"] == 100.0
    json.dumps(document, allow_nan=False)  # strict JSON


def test_impact_points_are_thinned_evenly_keeping_the_first_and_last() -> None:
    source = core_document(points=1000)
    points = source["features"][2]["geometry"]["coordinates"]
    document = messages.map_geojson(source, max_points=100)
    kept = document["features"][2]["geometry"]["coordinates"]
    assert len(kept) == 100
    assert kept[0] == points[0] and kept[-1] == points[-1]
    assert document["features"][2]["properties"]["name"] == "impact points (100 of 1000)"
    # the source document is not changed
    assert len(source["features"][2]["geometry"]["coordinates"]) == 1000


def test_features_without_geometry_are_left_out_and_json_text_is_accepted() -> None:
    source = footprint_geojson(ORIGIN, None, None, None)
    assert messages.map_geojson(json.dumps(source))["features"] == []
    assert messages.map_geojson(None)["features"] == []


def test_a_document_that_is_not_a_feature_collection_is_refused() -> None:
    with pytest.raises(ValueError, match="FeatureCollection"):
        messages.map_geojson({"type": "Feature"})
    with pytest.raises(ValueError, match="latitude_deg 95"):
        messages.map_geojson(None, vacuum_iip=(95.0, 0.0))


def _limits() -> dict:
    def square(name: str, kind: str, west: float) -> dict:
        ring = [[west, 5.0], [west + 0.1, 5.0], [west + 0.1, 5.1], [west, 5.1], [west, 5.0]]
        return {
            "type": "Feature",
            "geometry": {"type": "Polygon", "coordinates": [ring]},
            "properties": {"name": name, "kind": kind},
        }

    return {
        "type": "FeatureCollection",
        "features": [
            square("town", "keep_out", -52.7),
            square("lane", "keep_out", -52.5),
            square("range", "corridor", -53.0),
            square("unlisted", "keep_out", -52.0),
        ],
    }


def test_limits_are_coloured_by_their_state_and_drawn_first() -> None:
    alarm = {
        "state": "violation",
        "stamp_s": 1.0,
        "limits": [
            {"name": "town", "kind": "keep_out", "violated": True, "margin_m": -120.0},
            {"name": "lane", "violated": False, "time_to_violation_s": 4.0, "margin_m": 800.0},
            {"name": "range", "violated": False, "time_to_violation_s": None},
        ],
    }
    document = messages.map_geojson(core_document(), limits=_limits(), alarm=alarm, warning_s=10)
    limits = document["features"][:4]
    assert [f["properties"]["state"] for f in limits] == ["violation", "warning", "clear", "clear"]
    assert [f["properties"]["style"]["color"] for f in limits] == [
        LIMIT_COLOURS["violation"],
        LIMIT_COLOURS["warning"],
        LIMIT_COLOURS["clear"],
        LIMIT_COLOURS["clear"],
    ]
    assert limits[0]["properties"]["name"] == "town (keep-out, violation)"
    assert limits[0]["properties"]["margin_m"] == -120.0
    assert limits[2]["properties"]["limit_kind"] == "corridor"
    assert document["features"][4]["properties"]["kind"] == "footprint"


def test_the_limit_state_rule() -> None:
    assert limit_state({"violated": True, "time_to_violation_s": 2.0}, 10.0) == "violation"
    assert limit_state({"violated": False, "time_to_violation_s": 10.0}, 10.0) == "warning"
    assert limit_state({"violated": False, "time_to_violation_s": 10.5}, 10.0) == "clear"
    assert limit_state({"violated": False, "time_to_violation_s": None}, 10.0) == "clear"
    assert limit_state({"violated": True, "state": "warning"}, 10.0) == "warning"  # its own
    assert [limit_style(s)["color"] for s in LIMIT_STATES] == list(LIMIT_COLOURS.values())
    with pytest.raises(ValueError, match="not one of clear, warning, violation"):
        limit_style("amber")


# --------------------------------------------------------------------------------------------
# The 3-D scene
# --------------------------------------------------------------------------------------------


def test_the_scene_has_one_entity_per_part_in_the_world_frame() -> None:
    path = np.column_stack([np.linspace(0, 5000, 20), np.zeros(20), np.linspace(2000, 0, 20)])
    impacts = np.column_stack([np.linspace(4000, 6000, 30), np.zeros(30), np.zeros(30)])
    entities, deleted = messages.scene_update(
        7.5,
        "map",
        fall_path_enu=path,
        impact_points_enu=impacts,
        footprint_outline_en=[[4000.0, -500.0], [6000.0, -500.0], [5000.0, 800.0]],
        ground_z_m=-3.0,
        vehicle_enu=[0.0, 0.0, 2000.0],
    )
    assert deleted == []
    assert list(entities) == ["fall_path", "impact_points", "footprint", "vehicle"]
    scene = decoded(messages.scene_message(7.5, entities))
    by_id = {e["id"]: e for e in scene["entities"]}
    assert all(e["frame_id"] == "map" for e in scene["entities"])
    line = by_id["fall_path"]["lines"][0]
    assert len(line["points"]) == 20 and line["scale_invariant"] is True
    assert line["points"][0] == {"z": 2000.0} and line["points"][-1] == {"x": 5000.0}
    assert len(by_id["impact_points"]["spheres"]) == 30
    ring = by_id["footprint"]["lines"][0]
    assert ring.get("type") == 1  # LINE_LOOP: closed without repeating the first point
    assert [p.get("z") for p in ring["points"]] == [-3.0, -3.0, -3.0]
    assert by_id["vehicle"]["spheres"][0]["pose"]["position"] == {"z": 2000.0}
    assert by_id["vehicle"]["timestamp"] == {"seconds": 7, "nanos": 500_000_000}


def test_empty_parts_are_deleted_and_absent_parts_untouched() -> None:
    entities, deleted = messages.scene_update(
        1.0, "map", fall_path_enu=np.empty((0, 3)), impact_points_enu=[]
    )
    assert entities == {} and deleted == ["fall_path", "impact_points"]
    scene = decoded(messages.scene_message(1.0, entities, deleted))
    assert [d["id"] for d in scene["deletions"]] == ["fall_path", "impact_points"]


def test_scene_points_are_thinned_and_non_finite_rows_dropped() -> None:
    impacts = np.zeros((5000, 3))
    impacts[::2, 0] = np.nan
    entities, _ = messages.scene_update(1.0, "map", impact_points_enu=impacts, max_points=100)
    spheres = decoded(messages.scene_message(1.0, entities))["entities"][0]["spheres"]
    assert len(spheres) == 100


@pytest.mark.parametrize(
    ("part", "value", "message"),
    [
        ("fall_path_enu", np.zeros((4, 2)), r"fall_path_enu must have shape \(n, 3\)"),
        ("footprint_outline_en", np.zeros((4, 3)), r"footprint_outline_en must have shape"),
        ("vehicle_enu", [1.0, 2.0], r"vehicle_enu must have shape \(3,\)"),
    ],
)
def test_scene_parts_of_the_wrong_shape_are_refused(part: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        messages.scene_update(1.0, "map", **{part: value})


# --------------------------------------------------------------------------------------------
# JSON Schemas of the JSON channels
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def records() -> list[dict]:
    """Real audit records: an ensemble forecast, and a refused termination."""
    params = default_parameters()
    model = FallModel.from_parameters(params)
    state = VehicleState(
        stamp_s=1000.0,
        position_m=np.array([0.0, 0.0, 3000.0]),
        velocity_m_s=np.array([250.0, 0.0, 50.0]),
        orientation_xyzw=quaternion_from_heading_pitch(0.0, 0.3),
        angular_velocity_rad_s=np.zeros(3),
    )
    result = with_ensemble(
        forecast_termination(state, model, ORIGIN),
        model,
        EnsembleSpec.from_parameters({**params, "ensemble.size": 16}),
    )
    context = RecordContext("exact", None, "abs", 0, "0123456789abcdef", "map", 16)
    lookup = StateAtInstant(state, 1000.0, "sample", (1000.0,), (1000.0,), False, 0.0)
    common = {"termination_stamp_s": 1000.0, "termination_stamp_ns": 1_000_000_000_000}
    forecast = termination_record(
        seq=1, status="ok", reason=None, source="topic", context=context, lookup=lookup,
        result=result, latency_s=0.01, **common,
    )  # fmt: skip
    refused = termination_record(
        seq=2, status="no_state", reason="no pose yet", source="service", context=context,
        **common,
    )  # fmt: skip
    return [json.loads(json.dumps(forecast)), json.loads(json.dumps(refused))]


def test_real_audit_records_match_the_forecast_schema(records: list[dict]) -> None:
    for record in records:
        validate(record, schemas.FORECAST_SCHEMA)
    assert records[0]["nominal_impact"] is not None and records[0]["impact_spread"] is not None


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (lambda r: r.update(status="maybe"), r"\$.status"),
        (lambda r: r.pop("seq"), "missing required 'seq'"),
        (lambda r: r["nominal_impact"].update(latitude_deg="5"), r"nominal_impact.latitude_deg"),
        (lambda r: r["state"].update(position_m=[1.0, 2.0]), r"position_m: fewer than 3"),
        (lambda r: r["fall_modes"].update(RM=-1), r"fall_modes.RM"),
        (lambda r: r.update(warnings="none"), r"\$.warnings"),
    ],
)
def test_the_forecast_schema_refuses_a_broken_record(
    records: list[dict], change: object, where: str
) -> None:
    record = copy.deepcopy(records[0])
    change(record)  # type: ignore[operator]
    with pytest.raises(SchemaViolationError, match=where):
        validate(record, schemas.FORECAST_SCHEMA)


def test_newer_fields_are_allowed_in_a_record(records: list[dict]) -> None:
    validate({**records[1], "alarm_state": "clear", "ec": 1e-6}, schemas.FORECAST_SCHEMA)


ALARM = {
    "state": "warning",
    "stamp_s": 12.0,
    "limits": [
        {
            "name": "town",
            "kind": "keep_out",
            "nominal_inside": False,
            "iip_inside": False,
            "footprint_intersects": None,
            "violated": False,
            "margin_m": 2500.0,
            "time_to_violation_s": 6.5,
        }
    ],
}
RISK = {
    "stamp_s": 12.0,
    "ec": 2.5e-5,
    "casualty_area_m2_total": 84.0,
    "by_area": [{"name": "town", "ec": 2.5e-5}],
    "limit": 1e-4,
    "exceeds": False,
}


def test_alarm_and_risk_records_match_their_schemas() -> None:
    validate(ALARM, schemas.ALARM_SCHEMA)
    validate(RISK, schemas.RISK_SCHEMA)
    validate({**RISK, "ec": None, "exceeds": None}, schemas.RISK_SCHEMA)  # no population


@pytest.mark.parametrize(
    ("schema", "record", "where"),
    [
        (schemas.ALARM_SCHEMA, {**ALARM, "state": "amber"}, r"\$.state"),
        (schemas.ALARM_SCHEMA, {**ALARM, "limits": [{"name": "x"}]}, "missing required"),
        (
            schemas.ALARM_SCHEMA,
            {**ALARM, "limits": [{**ALARM["limits"][0], "kind": "zone"}]},
            r"limits\[0\].kind",
        ),
        (schemas.RISK_SCHEMA, {**RISK, "ec": -1.0}, r"\$.ec"),
        (schemas.RISK_SCHEMA, {k: v for k, v in RISK.items() if k != "limit"}, "'limit'"),
    ],
)
def test_broken_alarm_and_risk_records_are_refused(schema: dict, record: dict, where: str) -> None:
    with pytest.raises(SchemaViolationError, match=where):
        validate(record, schema)


def test_the_schemas_are_advertised_as_compact_json_with_their_names() -> None:
    for topic, name in schemas.JSON_SCHEMA_NAMES.items():
        schema = json.loads(schemas.schema_bytes(topic))
        assert schema["title"] == name and schema["type"] == "object"
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
