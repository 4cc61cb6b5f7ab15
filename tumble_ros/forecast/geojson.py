"""The footprint, the IIP and the impact points as GeoJSON (RFC 7946) for GIS consoles.

Positions are ``[longitude, latitude, height]``: WGS-84 degrees rounded to 1e-8 (about 1 mm) and the
height above the ellipsoid in metres rounded to 1 mm. The height is that of the world (ENU) point,
so ``geodetic_to_enu`` maps a position back onto the ENU point it came from within a few mm, at any
distance from the origin; the footprint lies in the world's ground plane ``z = ground_up_m``, which
away from the origin is above the ellipsoid (the tangent plane: about 0.8 km at 100 km).

Polygon rings are closed, exterior rings counter-clockwise and holes clockwise in lon/lat
(RFC 7946 3.1.6), and a footprint across the antimeridian is cut in two there (3.1.9).
``validate_rfc7946`` checks those rules and the document's structure.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely import affinity
from shapely.geometry import LinearRing, MultiPolygon, Polygon
from shapely.geometry import box as shapely_box
from shapely.geometry.polygon import orient

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.geodesy import (
    GeodeticOrigin,
    enu_to_geodetic,
    geodetic_to_enu,
    ground_up_m,
)

DEGREE_DECIMALS = 8
"""Decimals kept of a longitude or latitude (1e-8 deg: 1.1 mm of latitude)."""
HEIGHT_DECIMALS = 3
"""Decimals kept of a height, m."""

_GEOMETRY_TYPES = frozenset(
    {
        "Point",
        "MultiPoint",
        "LineString",
        "MultiLineString",
        "Polygon",
        "MultiPolygon",
        "GeometryCollection",
    }
)
# How deep the "coordinates" arrays of each geometry type nest (a position is depth 0).
_COORDINATE_DEPTH = {
    "Point": 0,
    "MultiPoint": 1,
    "LineString": 1,
    "MultiLineString": 2,
    "Polygon": 2,
    "MultiPolygon": 3,
}


def utc_iso8601(stamp_s: float) -> str:
    """A POSIX time as ISO 8601 UTC with milliseconds, e.g. ``2024-05-01T12:00:00.250Z``."""
    moment = datetime.fromtimestamp(float(stamp_s), tz=UTC)
    return moment.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def polygon_area_m2(footprint: Polygon | MultiPolygon | None) -> float:
    """Area of an ENU footprint, m^2 (planar, holes subtracted; 0 for None)."""
    return 0.0 if footprint is None else float(footprint.area)


def _json_value(value: Any, path: str) -> Any:
    """A property value as plain JSON: numpy scalars and arrays unwrapped, NaN/inf as null."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.generic):
        return _json_value(value.item(), path)
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(key): _json_value(item, f"{path}.{key}") for key, item in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_json_value(item, f"{path}[{i}]") for i, item in enumerate(value)]
    raise TypeError(f"property {path} is not JSON data: {value!r}")


def _ground_height_m(
    latitude_deg: FloatArray, longitude_deg: FloatArray, origin: GeodeticOrigin, up_m: float
) -> FloatArray:
    """Ellipsoidal height at which (lat, lon) meets the world plane z = up_m.

    The world z of a geodetic point is affine in its height (the height runs along the local
    normal, a straight line in ECEF), so two evaluations solve it exactly.
    """
    _, _, up_at_zero = geodetic_to_enu(latitude_deg, longitude_deg, 0.0, origin)
    _, _, up_at_one = geodetic_to_enu(latitude_deg, longitude_deg, 1.0, origin)
    return (up_m - up_at_zero) / (up_at_one - up_at_zero)


def _positions(
    longitude_deg: FloatArray, latitude_deg: FloatArray, height_m: FloatArray | None
) -> list[list[float]]:
    longitude = np.round(longitude_deg, DEGREE_DECIMALS).tolist()
    latitude = np.round(latitude_deg, DEGREE_DECIMALS).tolist()
    if height_m is None:
        return [[lon, lat] for lon, lat in zip(longitude, latitude, strict=True)]
    height = np.round(height_m, HEIGHT_DECIMALS).tolist()
    return [[lon, lat, h] for lon, lat, h in zip(longitude, latitude, height, strict=True)]


def _ground_ups(
    east: FloatArray,
    north: FloatArray,
    origin: GeodeticOrigin,
    plane_up_m: float,
    ground_height_m: float | None,
) -> FloatArray:
    """World z of 2-D points: the flat ground plane's, or the round Earth's ground below them."""
    if ground_height_m is None:
        return np.full(np.shape(east), float(plane_up_m))
    return ground_up_m(east, north, origin, ground_height_m)


def _point_positions(
    points_enu: ArrayLike,
    origin: GeodeticOrigin,
    ground_up_m: float,
    with_height: bool,
    ground_height_m: float | None = None,
) -> list[list[float]]:
    """(n, 2) or (n, 3) ENU points (NaN rows skipped; 2-D ones on the ground) as positions."""
    points = np.asarray(points_enu, dtype=np.float64)
    if points.size == 0:
        return []
    points = np.atleast_2d(points)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"ENU points must have shape (n, 2) or (n, 3), got {points.shape}")
    points = points[np.all(np.isfinite(points), axis=1)]
    if points.shape[0] == 0:
        return []
    up = (
        points[:, 2]
        if points.shape[1] == 3
        else _ground_ups(points[:, 0], points[:, 1], origin, ground_up_m, ground_height_m)
    )
    latitude, longitude, height = enu_to_geodetic(points[:, 0], points[:, 1], up, origin)
    return _positions(longitude, latitude, height if with_height else None)


def _polygons_lonlat(
    footprint: Polygon | MultiPolygon,
    origin: GeodeticOrigin,
    ground_up_m: float,
    ground_height_m: float | None = None,
) -> list[Polygon]:
    """The ENU footprint in lon/lat: cut at the antimeridian, snapped to the 1e-8 deg grid and
    oriented (exterior counter-clockwise, holes clockwise)."""

    def to_lonlat(coordinates: FloatArray) -> FloatArray:
        up = _ground_ups(coordinates[:, 0], coordinates[:, 1], origin, ground_up_m, ground_height_m)
        latitude, longitude, _ = enu_to_geodetic(coordinates[:, 0], coordinates[:, 1], up, origin)
        # Continuous across the antimeridian: within 180 deg of the origin's longitude.
        longitude = (
            origin.longitude_deg + (longitude - origin.longitude_deg + 180.0) % 360.0 - 180.0
        )
        return np.column_stack([longitude, latitude])

    geometry = shapely.transform(footprint, to_lonlat)
    west, _, east, _ = geometry.bounds
    if west < -180.0 or east > 180.0:
        pieces: list[Polygon] = []
        for shift in (0.0, -360.0, 360.0):
            window = shapely_box(-180.0 - shift, -90.0, 180.0 - shift, 90.0)
            part = affinity.translate(geometry.intersection(window), xoff=shift)
            pieces.extend(p for p in shapely.get_parts(part) if isinstance(p, Polygon))
        geometry = MultiPolygon(pieces)
    geometry = shapely.set_precision(geometry, 10.0**-DEGREE_DECIMALS)
    # orient() part by part: shapely.orient_polygons needs shapely 2.1, the floor is 2.0.
    return [
        orient(p, sign=1.0)
        for p in shapely.get_parts(geometry)
        if isinstance(p, Polygon) and not p.is_empty
    ]


def _polygon_coordinates(
    polygon: Polygon,
    origin: GeodeticOrigin,
    ground_up_m: float,
    with_height: bool,
    ground_height_m: float | None = None,
) -> list[list[list[float]]]:
    rings = []
    for ring in (polygon.exterior, *polygon.interiors):
        lonlat = np.asarray(ring.coords)[:, :2]
        height: FloatArray | None = None
        if with_height and ground_height_m is not None:
            height = np.full(lonlat.shape[0], float(ground_height_m))
        elif with_height:
            height = _ground_height_m(
                np.round(lonlat[:, 1], DEGREE_DECIMALS),
                np.round(lonlat[:, 0], DEGREE_DECIMALS),
                origin,
                ground_up_m,
            )
        rings.append(_positions(lonlat[:, 0], lonlat[:, 1], height))
    return rings


def footprint_geojson(
    origin: GeodeticOrigin,
    footprint: Polygon | MultiPolygon | None,
    iip_enu: ArrayLike | None,
    impact_points_enu: ArrayLike | None,
    properties: Mapping[str, Any] | None = None,
    *,
    ground_up_m: float = 0.0,
    with_height: bool = True,
    ground_height_m: float | None = None,
) -> dict[str, Any]:
    """A FeatureCollection of the footprint, the IIP and the impact points, in WGS-84.

    Three features, in this order, each with a ``kind`` property: ``"footprint"`` (Polygon or
    MultiPolygon, with ``area_m2`` computed here from the ENU polygon), ``"iip"`` (Point) and
    ``"impact_points"`` (MultiPoint, with ``count``). A missing part has a null geometry. Every
    feature, and the collection itself (a foreign member ``properties``), carries ``properties``.

    Parameters
    ----------
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.
    footprint : shapely.Polygon or shapely.MultiPolygon or None
        The footprint in the ENU east/north plane, m.
    iip_enu : array_like, shape (2,) or (3,), or None
        The instantaneous impact point, ENU m.
    impact_points_enu : array_like, shape (n, 2) or (n, 3), or None
        The latest impact points, ENU m; rows with a NaN are skipped.
    properties : mapping, optional
        JSON data for the properties; expected keys: ``stamp_s`` (POSIX s: ``stamp_iso`` is added
        from it), ``window_s``, ``ensemble_size``, ``containment``, ``margin_m``, ``model``,
        ``fall_mode_counts`` (e.g. ``{"RM": 200, "OM": 56}``). Numpy values are unwrapped, NaN and
        infinities become null.
    ground_up_m : float
        World z of the ground plane, m: the height of the footprint and of 2-D points (flat
        Earth).
    ground_height_m : float, optional
        The round Earth: the ground's height above the ellipsoid, m. The footprint's vertices
        and 2-D points are then the ground points with their world east and north (below the
        tangent plane far from the origin, `ground_up_m`), and ``ground_up_m`` is not used.
    with_height : bool
        Give positions a third element, the height above the ellipsoid (m); without it
        ``geodetic_to_enu`` cannot map them back exactly far from the origin.

    Returns
    -------
    dict
        The FeatureCollection, ready for ``to_json``.

    Raises
    ------
    ValueError
        If the IIP or the points have the wrong shape.
    TypeError
        If a property is not JSON data.
    """
    shared = _json_value(dict(properties or {}), "properties")
    if isinstance(shared.get("stamp_s"), int | float) and "stamp_iso" not in shared:
        shared["stamp_iso"] = utc_iso8601(shared["stamp_s"])

    footprint_geometry: dict[str, Any] | None = None
    if footprint is not None and not footprint.is_empty:
        polygons = _polygons_lonlat(footprint, origin, ground_up_m, ground_height_m)
        rings = [
            _polygon_coordinates(p, origin, ground_up_m, with_height, ground_height_m)
            for p in polygons
        ]
        if len(rings) == 1:
            footprint_geometry = {"type": "Polygon", "coordinates": rings[0]}
        elif rings:
            footprint_geometry = {"type": "MultiPolygon", "coordinates": rings}

    iip_geometry: dict[str, Any] | None = None
    if iip_enu is not None:
        iip = np.asarray(iip_enu, dtype=np.float64)
        if iip.shape not in ((2,), (3,)):
            raise ValueError(f"iip_enu must have shape (2,) or (3,), got {iip.shape}")
        positions = _point_positions(
            iip[None, :], origin, ground_up_m, with_height, ground_height_m
        )
        if positions:
            iip_geometry = {"type": "Point", "coordinates": positions[0]}

    impacts: list[list[float]] = []
    if impact_points_enu is not None:
        impacts = _point_positions(
            impact_points_enu, origin, ground_up_m, with_height, ground_height_m
        )
    impacts_geometry = {"type": "MultiPoint", "coordinates": impacts} if impacts else None

    def feature(kind: str, geometry: dict[str, Any] | None, **extra: Any) -> dict[str, Any]:
        return {
            "type": "Feature",
            "geometry": geometry,
            "properties": {**shared, "kind": kind, **extra},
        }

    return {
        "type": "FeatureCollection",
        "features": [
            feature(
                "footprint",
                footprint_geometry,
                area_m2=round(polygon_area_m2(footprint), HEIGHT_DECIMALS),
            ),
            feature("iip", iip_geometry),
            feature("impact_points", impacts_geometry, count=len(impacts)),
        ],
        "properties": shared,
    }


def to_json(document: Mapping[str, Any]) -> str:
    """Compact JSON text of a GeoJSON document (NaN or infinity is an error, as JSON has none)."""
    return json.dumps(document, separators=(",", ":"), allow_nan=False)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _check_position(position: Any, path: str) -> None:
    if not isinstance(position, list | tuple) or len(position) not in (2, 3):
        raise ValueError(f"{path}: a position is an array of 2 or 3 numbers, got {position!r}")
    if not all(_is_number(value) for value in position):
        raise ValueError(f"{path}: position elements must be finite numbers, got {position!r}")
    longitude, latitude = position[0], position[1]
    if not -180.0 <= longitude <= 180.0:
        raise ValueError(f"{path}: longitude {longitude} is outside [-180, 180] (lon, lat order?)")
    if not -90.0 <= latitude <= 90.0:
        raise ValueError(f"{path}: latitude {latitude} is outside [-90, 90] (lon, lat order?)")


def _check_ring(ring: Any, path: str, exterior: bool) -> None:
    if not isinstance(ring, list) or len(ring) < 4:
        raise ValueError(f"{path}: a linear ring needs at least 4 positions (RFC 7946 3.1.6)")
    for i, position in enumerate(ring):
        _check_position(position, f"{path}[{i}]")
    if list(ring[0]) != list(ring[-1]):
        raise ValueError(f"{path}: ring is not closed (first and last positions differ)")
    longitudes = np.array([position[0] for position in ring], dtype=np.float64)
    if np.any(np.abs(np.diff(longitudes)) > 180.0):
        raise ValueError(f"{path}: ring jumps across the antimeridian; cut it (RFC 7946 3.1.9)")
    planar = LinearRing([(position[0], position[1]) for position in ring])
    if Polygon(planar).area == 0.0:
        raise ValueError(f"{path}: ring encloses no area")
    if planar.is_ccw != exterior:
        wanted = "counter-clockwise" if exterior else "clockwise"
        role = "exterior ring" if exterior else "hole"
        raise ValueError(f"{path}: {role} must be {wanted} (RFC 7946 3.1.6 right-hand rule)")


def _check_coordinates(kind: str, coordinates: Any, path: str) -> None:
    if not isinstance(coordinates, list):
        raise ValueError(f"{path}: coordinates must be an array")
    if not coordinates:  # RFC 7946 3.1: an empty geometry, which processors may read as null
        return
    if kind == "Point":
        _check_position(coordinates, path)
    elif kind in ("MultiPoint", "LineString"):
        for i, position in enumerate(coordinates):
            _check_position(position, f"{path}[{i}]")
        if kind == "LineString" and len(coordinates) < 2:
            raise ValueError(f"{path}: a LineString needs at least 2 positions")
    elif kind == "MultiLineString":
        for i, line in enumerate(coordinates):
            _check_coordinates("LineString", line, f"{path}[{i}]")
    elif kind == "Polygon":
        for i, ring in enumerate(coordinates):
            _check_ring(ring, f"{path}[{i}]", exterior=i == 0)
    else:  # MultiPolygon
        for i, polygon in enumerate(coordinates):
            if not isinstance(polygon, list) or not polygon:
                raise ValueError(f"{path}[{i}]: a polygon is a non-empty array of rings")
            _check_coordinates("Polygon", polygon, f"{path}[{i}]")


def _check_bbox(obj: Mapping[str, Any], path: str) -> None:
    if "bbox" in obj:
        bbox = obj["bbox"]
        if (
            not isinstance(bbox, list)
            or len(bbox) not in (4, 6)
            or not all(_is_number(v) for v in bbox)
        ):
            raise ValueError(f"{path}.bbox: must be an array of 4 or 6 numbers")


def _check_geometry(geometry: Any, path: str) -> None:
    if not isinstance(geometry, Mapping):
        raise ValueError(f"{path}: a geometry must be an object, got {geometry!r}")
    kind = geometry.get("type")
    if kind not in _GEOMETRY_TYPES:
        raise ValueError(f"{path}.type: unknown geometry type {kind!r}")
    _check_bbox(geometry, path)
    if kind == "GeometryCollection":
        members = geometry.get("geometries")
        if not isinstance(members, list):
            raise ValueError(f"{path}.geometries: must be an array")
        for i, member in enumerate(members):
            _check_geometry(member, f"{path}.geometries[{i}]")
        return
    if "coordinates" not in geometry:
        raise ValueError(f"{path}: a {kind} needs a 'coordinates' member")
    _check_coordinates(kind, geometry["coordinates"], f"{path}.coordinates")


def _check_feature(feature: Any, path: str) -> None:
    if not isinstance(feature, Mapping) or feature.get("type") != "Feature":
        raise ValueError(f"{path}: expected an object of type 'Feature'")
    _check_bbox(feature, path)
    for member in ("geometry", "properties"):
        if member not in feature:
            raise ValueError(f"{path}: a Feature needs a '{member}' member (null allowed)")
    if feature["properties"] is not None and not isinstance(feature["properties"], Mapping):
        raise ValueError(f"{path}.properties: must be an object or null")
    if "id" in feature and not (isinstance(feature["id"], str) or _is_number(feature["id"])):
        raise ValueError(f"{path}.id: must be a string or a number")
    if feature["geometry"] is not None:
        _check_geometry(feature["geometry"], f"{path}.geometry")


def validate_rfc7946(obj: Any) -> None:
    """Check a GeoJSON document (a FeatureCollection, a Feature or a geometry) against RFC 7946.

    Checked: the members each type needs; positions of 2 or 3 finite numbers with the longitude
    in [-180, 180] and the latitude in [-90, 90]; linear rings closed, with at least 4 positions
    and some area, not jumping across the antimeridian, exterior rings counter-clockwise and holes
    clockwise (signed area in lon/lat); ``bbox`` when present.

    Raises
    ------
    ValueError
        At the first violation, naming where it is (``$.features[0].geometry...``).
    """
    if not isinstance(obj, Mapping):
        raise ValueError(f"$: a GeoJSON document is an object, got {type(obj).__name__}")
    kind = obj.get("type")
    if kind == "FeatureCollection":
        _check_bbox(obj, "$")
        features = obj.get("features")
        if not isinstance(features, list):
            raise ValueError("$.features: a FeatureCollection needs a 'features' array")
        for i, feature in enumerate(features):
            _check_feature(feature, f"$.features[{i}]")
    elif kind == "Feature":
        _check_feature(obj, "$")
    elif kind in _GEOMETRY_TYPES:
        _check_geometry(obj, "$")
    else:
        raise ValueError(f"$.type: unknown GeoJSON type {kind!r}")
