"""Plain data to Foxglove's messages: the map's GeoJSON, location fixes and the 3-D scene.

Pure functions (no server, no thread, no ROS): the console thread calls them, and tests call
them directly. Inputs are numbers, numpy arrays in the ENU world frame (m) and the GeoJSON
documents of :mod:`tumble_ros.forecast.geojson`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from foxglove.messages import (
    Color,
    LinePrimitive,
    LinePrimitiveLineType,
    LocationFix,
    LocationFixPositionCovarianceType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.geodesy import enu_covariance_to_navsat
from tumble_ros.report.styles import LABELS, STYLES, limit_state, limit_style, thin_evenly

MAX_MAP_POINTS = 300
"""Impact points kept on the map: the Map panel draws each as a marker, so a 10,000-member
ensemble is thinned evenly to this many (the footprint carries the whole ensemble)."""
MAX_SCENE_POINTS = 500
"""Impact points kept in the 3-D scene, thinned evenly: one sphere each, and each sphere is a
few Python objects to build on the console thread (which shares the interpreter with the
node), so the scene shows the spread and the footprint's outline its extent."""

SCENE_ENTITIES = ("fall_path", "impact_points", "footprint", "vehicle")
"""The ids of the scene's entities; each update replaces the entities it names."""

_NS_PER_S = 1_000_000_000
_IMPACT_SPHERE_M = 60.0
_VEHICLE_SPHERE_M = 400.0
_LINE_PX = 3.0  # scale-invariant lines: pixels, visible from metres to hundreds of km
_LABEL_PX = 14.0
_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def timestamp(stamp_s: float) -> Timestamp:
    """A stamp in seconds as a Foxglove Timestamp (ns resolution; negative clamps to 0)."""
    if not math.isfinite(stamp_s):
        raise ValueError(f"stamp must be finite (got {stamp_s})")
    sec, nsec = divmod(max(0, round(stamp_s * _NS_PER_S)), _NS_PER_S)
    return Timestamp(sec=sec, nsec=nsec)


def _colour(hex_colour: str, alpha: float = 1.0) -> Color:
    value = hex_colour.lstrip("#")
    r, g, b = (int(value[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
    return Color(r=r, g=g, b=b, a=alpha)


def check_position(latitude_deg: float, longitude_deg: float, altitude_m: float) -> None:
    """Refuse a geodetic position that is not finite or out of range.

    Raises
    ------
    ValueError
        Naming the coordinate.
    """
    for name, value in (
        ("latitude_deg", latitude_deg),
        ("longitude_deg", longitude_deg),
        ("altitude_m", altitude_m),
    ):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite (got {value})")
    if not -90.0 <= latitude_deg <= 90.0:
        raise ValueError(f"latitude_deg {latitude_deg} is outside [-90, 90]")
    if not -180.0 <= longitude_deg <= 180.0:
        raise ValueError(f"longitude_deg {longitude_deg} is outside [-180, 180]")


def location_fix(
    latitude_deg: float,
    longitude_deg: float,
    altitude_m: float,
    stamp_s: float,
    frame_id: str,
    *,
    covariance_enu_m2: ArrayLike | None = None,
    colour: str | None = None,
) -> LocationFix:
    """A ``foxglove.LocationFix`` of a WGS-84 position.

    Parameters
    ----------
    latitude_deg, longitude_deg : float
        WGS-84 position, deg.
    altitude_m : float
        Height above the ellipsoid, m.
    stamp_s : float
        The instant the position is for, s.
    frame_id : str
        Frame of the fix (the world frame).
    covariance_enu_m2 : array_like, shape (3, 3), optional
        Position covariance in east/north/up, m^2 (the ensemble's spread for the nominal
        impact); unknown without it.
    colour : str, optional
        CSS hex colour the Map panel draws the fix in.

    Raises
    ------
    ValueError
        For a position out of range or not finite, or a covariance that is not a 3x3
        covariance matrix.
    """
    check_position(latitude_deg, longitude_deg, altitude_m)
    if covariance_enu_m2 is None:
        covariance = [0.0] * 9
        kind = LocationFixPositionCovarianceType.Unknown
    else:
        covariance = enu_covariance_to_navsat(covariance_enu_m2)
        kind = LocationFixPositionCovarianceType.Known
    return LocationFix(
        timestamp=timestamp(stamp_s),
        frame_id=frame_id,
        latitude=float(latitude_deg),
        longitude=float(longitude_deg),
        altitude=float(altitude_m),
        position_covariance=covariance,
        position_covariance_type=kind,
        color=None if colour is None else _colour(colour),
    )


# --------------------------------------------------------------------------------------------
# The map: one FeatureCollection, each feature styled for Foxglove's Map panel
# --------------------------------------------------------------------------------------------


def _styled(kind: str, feature: Mapping[str, Any], name: str) -> dict[str, Any]:
    properties = dict(feature.get("properties") or {})
    properties.update(kind=kind, name=name, style=dict(STYLES[kind]))
    return {"type": "Feature", "geometry": feature.get("geometry"), "properties": properties}


def _footprint_name(properties: Mapping[str, Any]) -> str:
    parts = []
    containment = properties.get("containment")
    if isinstance(containment, int | float):
        parts.append(f"containment {containment:g}")
    area = properties.get("area_m2")
    if isinstance(area, int | float):
        parts.append(f"{area / 1e6:.3g} km\u00b2")
    return LABELS["footprint"] + (f" ({', '.join(parts)})" if parts else "")


def _limit_features(
    limits: Mapping[str, Any], alarm: Mapping[str, Any] | None, warning_s: float
) -> list[dict[str, Any]]:
    if limits.get("type") != "FeatureCollection" or not isinstance(limits.get("features"), list):
        raise ValueError("limits: expected a GeoJSON FeatureCollection")
    entries = {}
    if alarm is not None:
        for entry in alarm.get("limits") or []:
            if isinstance(entry, Mapping) and isinstance(entry.get("name"), str):
                entries[entry["name"]] = entry
    features = []
    for index, feature in enumerate(limits["features"]):
        properties = dict(feature.get("properties") or {})
        name = str(properties.get("name", f"limit {index}"))
        entry = entries.get(name)
        state = limit_state(entry, warning_s) if entry is not None else "clear"
        kind = str(properties.get("kind", "limit"))
        properties.update(
            name=f"{name} ({kind.replace('_', '-')}, {state})",
            limit_kind=kind,
            kind="limit",
            state=state,
            style=limit_style(state),
        )
        if entry is not None and entry.get("margin_m") is not None:
            properties["margin_m"] = entry["margin_m"]
        features.append(
            {"type": "Feature", "geometry": feature.get("geometry"), "properties": properties}
        )
    return features


def map_geojson(
    footprint_geojson: Mapping[str, Any] | str | None,
    *,
    vacuum_iip: Sequence[float] | None = None,
    limits: Mapping[str, Any] | None = None,
    alarm: Mapping[str, Any] | None = None,
    warning_s: float = 10.0,
    max_points: int = MAX_MAP_POINTS,
) -> dict[str, Any]:
    """The ``/debris/footprint`` document: every map feature, styled for the Map panel.

    Each feature gets ``properties.style`` (Leaflet path options: the Map panel's styling) and
    ``properties.name`` (its tooltip), from :mod:`tumble_ros.report.styles`.

    Parameters
    ----------
    footprint_geojson : mapping or str or None
        The FeatureCollection of :func:`tumble_ros.forecast.geojson.footprint_geojson` (or its
        JSON text): features of ``kind`` ``footprint``, ``iip`` (the drag-aware IIP) and
        ``impact_points``; features without a geometry are left out, and the impact points are
        thinned to ``max_points``.
    vacuum_iip : sequence of float, optional
        ``(latitude_deg, longitude_deg)`` or with the height, m: the vacuum IIP.
    limits : mapping, optional
        The limits FeatureCollection (features with ``name`` and ``kind``), each drawn in the
        colour of its state.
    alarm : mapping, optional
        The alarm record whose ``limits`` entries (matched by ``name``) give the states; a
        limit without an entry is ``clear``.
    warning_s : float
        Time to violation at or under which a limit is in ``warning``, s.
    max_points : int
        Impact points kept, at most.

    Returns
    -------
    dict
        A FeatureCollection; its ``properties`` are those of ``footprint_geojson``.

    Raises
    ------
    ValueError
        For a document that is not a FeatureCollection, or a vacuum IIP out of range.
    """
    source: Mapping[str, Any] | None = (
        json.loads(footprint_geojson) if isinstance(footprint_geojson, str) else footprint_geojson
    )
    features: list[dict[str, Any]] = []
    shared: dict[str, Any] = {}
    if source is not None:
        if source.get("type") != "FeatureCollection":
            raise ValueError("footprint GeoJSON: expected a FeatureCollection")
        shared = dict(source.get("properties") or {})
        for feature in source.get("features") or []:
            geometry = feature.get("geometry")
            kind = (feature.get("properties") or {}).get("kind")
            if geometry is None or kind not in ("footprint", "iip", "impact_points"):
                continue
            if kind == "impact_points" and geometry.get("type") == "MultiPoint":
                points = geometry["coordinates"]
                keep = thin_evenly(len(points), max_points)
                geometry = {"type": "MultiPoint", "coordinates": [points[i] for i in keep]}
                feature = {**feature, "geometry": geometry}
                name = f"{LABELS['impact_points']} ({len(keep)} of {len(points)})"
            elif kind == "footprint":
                name = _footprint_name(feature.get("properties") or {})
            else:
                name = LABELS[kind]
            features.append(_styled(kind, feature, name))
    if vacuum_iip is not None:
        latitude, longitude = float(vacuum_iip[0]), float(vacuum_iip[1])
        height = float(vacuum_iip[2]) if len(vacuum_iip) > 2 else 0.0
        check_position(latitude, longitude, height)
        point = {"type": "Point", "coordinates": [longitude, latitude]}
        features.append(_styled("vacuum_iip", {"geometry": point}, LABELS["vacuum_iip"]))
    if limits is not None:
        # under the footprint: the Map panel draws features in order
        features[:0] = _limit_features(limits, alarm, warning_s)
    return {"type": "FeatureCollection", "features": features, "properties": shared}


# --------------------------------------------------------------------------------------------
# The 3-D scene in the world frame
# --------------------------------------------------------------------------------------------


def _points(values: ArrayLike, name: str, columns: int = 3) -> FloatArray:
    points = np.array(values, dtype=np.float64)
    if points.size == 0:
        return np.empty((0, columns))
    points = np.atleast_2d(points)
    if points.ndim != 2 or points.shape[1] != columns:
        raise ValueError(f"{name} must have shape (n, {columns}), got {points.shape}")
    return points[np.all(np.isfinite(points), axis=1)]


def _point3(xyz: Sequence[float]) -> Point3:
    return Point3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def _pose(xyz: Sequence[float] | FloatArray) -> Pose:
    return Pose(
        position=Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
        orientation=_IDENTITY,
    )


def _line(points: FloatArray, kind: LinePrimitiveLineType, style: str) -> LinePrimitive:
    return LinePrimitive(
        type=kind,
        pose=_pose((0.0, 0.0, 0.0)),
        thickness=_LINE_PX,
        scale_invariant=True,
        points=[_point3(p) for p in points.tolist()],
        color=_colour(STYLES[style]["color"]),
    )


def scene_update(
    stamp_s: float,
    frame_id: str,
    *,
    fall_path_enu: ArrayLike | None = None,
    impact_points_enu: ArrayLike | None = None,
    footprint_outline_en: ArrayLike | None = None,
    ground_z_m: float = 0.0,
    vehicle_enu: ArrayLike | None = None,
    max_points: int = MAX_SCENE_POINTS,
) -> tuple[dict[str, SceneEntity], list[str]]:
    """The scene entities of the parts given, and the ids of the parts given empty.

    A part left at None is not touched; a part given with no points is deleted. Entity ids are
    :data:`SCENE_ENTITIES`, so an update replaces the previous entity of the same part.

    Parameters
    ----------
    stamp_s : float
        The instant the parts are for, s.
    frame_id : str
        The world frame (ENU).
    fall_path_enu : array_like, shape (n, 3), optional
        The nominal fall, m: a line.
    impact_points_enu : array_like, shape (n, 3), optional
        The ensemble's impact points, m, nominal first: spheres, thinned to ``max_points``.
    footprint_outline_en : array_like, shape (n, 2), optional
        The footprint's outline (east, north), m: a closed line at ``ground_z_m``.
    ground_z_m : float
        World z of the ground, m.
    vehicle_enu : array_like, shape (3,), optional
        The vehicle's position, m: a sphere and a label.
    max_points : int
        Impact points kept, at most.

    Returns
    -------
    (dict, list)
        Entity id to ``foxglove.SceneEntity``, and the ids to delete.

    Raises
    ------
    ValueError
        For an array of the wrong shape.
    """
    stamp = timestamp(stamp_s)
    entities: dict[str, SceneEntity] = {}
    deleted: list[str] = []

    def entity(entity_id: str, **primitives: Any) -> None:
        entities[entity_id] = SceneEntity(
            timestamp=stamp, frame_id=frame_id, id=entity_id, **primitives
        )

    if fall_path_enu is not None:
        path = _points(fall_path_enu, "fall_path_enu")
        if path.shape[0] >= 2:
            entity("fall_path", lines=[_line(path, LinePrimitiveLineType.LineStrip, "fall_path")])
        else:
            deleted.append("fall_path")
    if impact_points_enu is not None:
        points = _points(impact_points_enu, "impact_points_enu")
        if points.shape[0]:
            points = points[thin_evenly(points.shape[0], max_points)]
            colour = _colour(STYLES["impact_points"]["color"], 0.85)
            size = Vector3(x=_IMPACT_SPHERE_M, y=_IMPACT_SPHERE_M, z=_IMPACT_SPHERE_M)
            spheres = [
                SpherePrimitive(pose=_pose(p), size=size, color=colour) for p in points.tolist()
            ]
            entity("impact_points", spheres=spheres)
        else:
            deleted.append("impact_points")
    if footprint_outline_en is not None:
        outline = _points(footprint_outline_en, "footprint_outline_en", columns=2)
        if outline.shape[0] >= 3:
            ring = np.column_stack([outline, np.full(outline.shape[0], float(ground_z_m))])
            entity("footprint", lines=[_line(ring, LinePrimitiveLineType.LineLoop, "footprint")])
        else:
            deleted.append("footprint")
    if vehicle_enu is not None:
        position = np.array(vehicle_enu, dtype=np.float64).reshape(-1)
        if position.shape != (3,):
            raise ValueError(f"vehicle_enu must have shape (3,), got {position.shape}")
        if np.all(np.isfinite(position)):
            size = Vector3(x=_VEHICLE_SPHERE_M, y=_VEHICLE_SPHERE_M, z=_VEHICLE_SPHERE_M)
            label = TextPrimitive(
                pose=_pose(position + [0.0, 0.0, _VEHICLE_SPHERE_M]),
                billboard=True,
                font_size=_LABEL_PX,
                scale_invariant=True,
                color=_colour("#ffffff"),
                text="vehicle",
            )
            sphere = SpherePrimitive(
                pose=_pose(position), size=size, color=_colour(STYLES["ground_track"]["color"])
            )
            entity("vehicle", spheres=[sphere], texts=[label])
        else:
            deleted.append("vehicle")
    return entities, deleted


def scene_message(
    stamp_s: float, entities: Mapping[str, SceneEntity], deleted: Sequence[str] = ()
) -> SceneUpdate:
    """A SceneUpdate that deletes ``deleted`` and adds (or replaces) ``entities``."""
    stamp = timestamp(stamp_s)
    deletions = [
        SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.MatchingId, id=i)
        for i in deleted
    ]
    return SceneUpdate(deletions=deletions, entities=list(entities.values()))
