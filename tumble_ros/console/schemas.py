"""The console's channels and the JSON Schemas of its JSON channels.

Each JSON channel carries one record per message, as on the ROS topic of the same name: the
audit record of a termination (``tumble_ros.Forecast``, built by
:func:`tumble_ros.forecast.termination_record.termination_record`), the alarm of the impact limits
(``tumble_ros.Alarm``) and the conditional casualty expectation (``tumble_ros.Risk``). The
schemas follow JSON Schema draft 2020-12; the app uses them to offer the fields in its message
paths. Records may carry fields beyond those listed (a newer node), so objects stay open.

This module imports nothing but the standard library.
"""

from __future__ import annotations

import json
from typing import Any

FOOTPRINT_TOPIC = "/debris/footprint"
IIP_TOPIC = "/debris/iip"
NOMINAL_IMPACT_TOPIC = "/debris/nominal_impact"
VEHICLE_TOPIC = "/vehicle/location"
SCENE_TOPIC = "/debris/scene"
FORECAST_TOPIC = "/debris/forecast"
ALARM_TOPIC = "/debris/alarm"
RISK_TOPIC = "/debris/risk"

FOXGLOVE_SCHEMAS = {
    FOOTPRINT_TOPIC: "foxglove.GeoJSON",
    IIP_TOPIC: "foxglove.LocationFix",
    NOMINAL_IMPACT_TOPIC: "foxglove.LocationFix",
    VEHICLE_TOPIC: "foxglove.LocationFix",
    SCENE_TOPIC: "foxglove.SceneUpdate",
}
"""The channels in Foxglove's own (protobuf) schemas, which its panels draw as they are."""

JSON_SCHEMA_NAMES = {
    FORECAST_TOPIC: "tumble_ros.Forecast",
    ALARM_TOPIC: "tumble_ros.Alarm",
    RISK_TOPIC: "tumble_ros.Risk",
}
"""The channels of message encoding ``json``, and their schema names."""

TOPICS = (*FOXGLOVE_SCHEMAS, *JSON_SCHEMA_NAMES)

_DRAFT = "https://json-schema.org/draft/2020-12/schema"
_NUMBER_OR_NULL = {"type": ["number", "null"]}
_INTEGER_OR_NULL = {"type": ["integer", "null"]}
_STRING_OR_NULL = {"type": ["string", "null"]}
_BOOLEAN_OR_NULL = {"type": ["boolean", "null"]}


def _vector(size: int, description: str) -> dict[str, Any]:
    return {
        "type": "array",
        "items": _NUMBER_OR_NULL,
        "minItems": size,
        "maxItems": size,
        "description": description,
    }


def _object(
    properties: dict[str, Any], description: str, *, nullable: bool = False
) -> dict[str, Any]:
    return {
        "type": ["object", "null"] if nullable else "object",
        "description": description,
        "properties": properties,
        "required": list(properties),
    }


def _described(schema: dict[str, Any], description: str) -> dict[str, Any]:
    return {**schema, "description": description}


FORECAST_SCHEMA: dict[str, Any] = {
    "$schema": _DRAFT,
    "title": JSON_SCHEMA_NAMES[FORECAST_TOPIC],
    **_object(
        {
            "seq": {"type": "integer", "minimum": 0, "description": "termination sequence"},
            "status": {
                "enum": ["ok", "stale_state", "no_state", "coalesced", "no_impact", "error"],
                "description": "outcome of the termination",
            },
            "reason": _described(_STRING_OR_NULL, "why, when the status is not ok"),
            "source": {
                "enum": ["topic", "stamped", "service"],
                "description": "how the termination arrived",
            },
            "termination_stamp_s": _described(_NUMBER_OR_NULL, "termination instant, ROS s"),
            "termination_stamp_ns": {"type": "integer", "description": "the same, ns"},
            "coalesced_into": _described(
                _INTEGER_OR_NULL, "seq of the forecast that answers a coalesced termination"
            ),
            "frame_id": {"type": "string", "description": "world frame of the ENU values"},
            "state": _object(
                {
                    "method": {"enum": ["sample", "interpolated", "propagated"]},
                    "pose_stamps_s": {"type": "array", "items": {"type": "number"}},
                    "twist_stamps_s": {"type": "array", "items": {"type": "number"}},
                    "twist_frame": {"enum": ["body", "world"]},
                    "age_s": _NUMBER_OR_NULL,
                    "position_m": _vector(3, "ENU position, m"),
                    "velocity_m_s": _vector(3, "ENU velocity, m/s"),
                    "orientation_xyzw": _vector(4, "attitude quaternion"),
                    "angular_velocity_rad_s": _vector(3, "world-frame angular velocity, rad/s"),
                },
                "the vehicle state at the termination instant",
                nullable=True,
            ),
            "initial_conditions": _object(
                {
                    "alpha0_deg": _NUMBER_OR_NULL,
                    "alphadot0_deg_s": _NUMBER_OR_NULL,
                    "speed_m_s": _NUMBER_OR_NULL,
                    "gamma0_deg": _NUMBER_OR_NULL,
                    "x0_m": _NUMBER_OR_NULL,
                    "z0_m": _NUMBER_OR_NULL,
                    "heading_deg": _NUMBER_OR_NULL,
                    "plane_source": {"type": "string"},
                    "pitch_rate_deg_s": _NUMBER_OR_NULL,
                    "out_of_plane_deg": _NUMBER_OR_NULL,
                    "speed_floor_applied": {"type": "boolean"},
                },
                "planar release conditions of the fall model (deg, m, m/s)",
                nullable=True,
            ),
            "model": {"type": "string"},
            "root": _STRING_OR_NULL,
            "wake": {"type": "string"},
            "earth": {"enum": ["round", "flat", None], "description": "the earth model"},
            "wind_profile_hash": _described(
                _STRING_OR_NULL, "the wind profile file's hash; null for still air"
            ),
            "debris_catalogue": _described(
                _STRING_OR_NULL, "where the ensemble's pieces come from"
            ),
            "ensemble_size": {"type": "integer", "minimum": 0},
            "ensemble_seed": {"type": "integer"},
            "parameters_hash": {"type": "string"},
            "nominal_impact": _object(
                {
                    "x_m": {"type": "number"},
                    "y_m": {"type": "number"},
                    "z_m": {"type": "number"},
                    "downrange_m": _NUMBER_OR_NULL,
                    "latitude_deg": {"type": "number", "minimum": -90, "maximum": 90},
                    "longitude_deg": {"type": "number", "minimum": -180, "maximum": 180},
                    "altitude_m": {"type": "number"},
                    "stamp_s": _NUMBER_OR_NULL,
                    "speed_m_s": _NUMBER_OR_NULL,
                },
                "the nominal body's impact point: ENU m and WGS-84",
                nullable=True,
            ),
            "fall_time_s": _NUMBER_OR_NULL,
            "fall_mode": _STRING_OR_NULL,
            "period_s": _NUMBER_OR_NULL,
            "members_failed": _INTEGER_OR_NULL,
            "members_without_impact": _INTEGER_OR_NULL,
            "impact_spread": _object(
                {
                    "members_landed": {"type": "integer", "minimum": 0},
                    "sigma_east_m": _NUMBER_OR_NULL,
                    "sigma_north_m": _NUMBER_OR_NULL,
                    "max_radius_m": _NUMBER_OR_NULL,
                },
                "spread of the ensemble's impact points, m",
                nullable=True,
            ),
            "fall_modes": {
                "type": ["object", "null"],
                "additionalProperties": {"type": "integer", "minimum": 0},
                "description": "members per fall mode among those that landed",
            },
            "solve_time_s": _NUMBER_OR_NULL,
            "ensemble_solve_time_s": _NUMBER_OR_NULL,
            "iip": _object(
                {
                    "lat_deg": {"type": "number", "minimum": -90, "maximum": 90},
                    "lon_deg": {"type": "number", "minimum": -180, "maximum": 180},
                    "flight_time_s": {"type": "number", "minimum": 0},
                },
                "the state's vacuum instantaneous impact point; null without an impact",
                nullable=True,
            ),
            "state_covariance": {
                "type": ["object", "null"],
                "description": "which covariance the ensemble's state errors came from",
            },
            "footprint": {
                "type": ["object", "null"],
                "description": "the live footprint's claim at the termination",
            },
            "limits": {"type": ["array", "null"], "items": {"type": "object"}},
            "risk": {
                "type": ["object", "null"],
                "description": "the conditional casualty expectation at the termination",
            },
            "alarm": {
                "type": ["object", "null"],
                "description": "the impact limits' alarm at the termination (state, stamp_s)",
            },
            "latency_s": _NUMBER_OR_NULL,
            "warnings": {"type": "array", "items": {"type": "string"}},
        },
        "the audit record of one termination (debris/forecast)",
    ),
}

_LIMIT_ENTRY = _object(
    {
        "name": {"type": "string"},
        "kind": {"enum": ["keep_out", "corridor"]},
        "nominal_inside": _BOOLEAN_OR_NULL,
        "iip_inside": _BOOLEAN_OR_NULL,
        "footprint_intersects": _BOOLEAN_OR_NULL,
        "violated": {"type": "boolean"},
        "margin_m": _described(_NUMBER_OR_NULL, "signed ground distance, m: > 0 clear"),
        "time_to_violation_s": _described(
            _NUMBER_OR_NULL, "until the IIP's track crosses, s; null: not within the horizon"
        ),
    },
    "one impact limit",
)

ALARM_SCHEMA: dict[str, Any] = {
    "$schema": _DRAFT,
    "title": JSON_SCHEMA_NAMES[ALARM_TOPIC],
    **_object(
        {
            "state": {"enum": ["clear", "warning", "violation"]},
            "stamp_s": _described(_NUMBER_OR_NULL, "instant of the state it was computed for, s"),
            "limits": {"type": "array", "items": _LIMIT_ENTRY},
        },
        "the impact limits' alarm (debris/alarm)",
    ),
}

RISK_SCHEMA: dict[str, Any] = {
    "$schema": _DRAFT,
    "title": JSON_SCHEMA_NAMES[RISK_TOPIC],
    **_object(
        {
            "stamp_s": _NUMBER_OR_NULL,
            "ec": _described(
                {"type": ["number", "null"], "minimum": 0},
                "conditional expected casualties if the flight were terminated now",
            ),
            "casualty_area_m2_total": {"type": ["number", "null"], "minimum": 0},
            "by_area": {
                "type": "array",
                "items": _object(
                    {"name": {"type": "string"}, "ec": {"type": ["number", "null"], "minimum": 0}},
                    "Ec of one population area",
                ),
            },
            "limit": {"type": ["number", "null"], "minimum": 0},
            "exceeds": _BOOLEAN_OR_NULL,
        },
        "the conditional casualty expectation (debris/risk)",
    ),
}

JSON_SCHEMAS = {FORECAST_TOPIC: FORECAST_SCHEMA, ALARM_TOPIC: ALARM_SCHEMA, RISK_TOPIC: RISK_SCHEMA}


def schema_bytes(topic: str) -> bytes:
    """The JSON Schema of a JSON channel as the UTF-8 text the server advertises."""
    return json.dumps(JSON_SCHEMAS[topic], separators=(",", ":")).encode("utf-8")
