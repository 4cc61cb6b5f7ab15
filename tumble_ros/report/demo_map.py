"""The demo's offline map page (``results/forecast.html``) from its recorded output bag.

The page (:mod:`tumble_ros.report.map_page`) shows what the predictor published during the
replayed flight: the vacuum IIP's track (``debris/iip`` at each of its refreshes), the
drag-aware IIP's (``debris/iip_drag``), the latest footprint and the termination's impact
points, nominal impact and nominal fall, the limit areas coloured by the state the node gave
them at the termination and the population areas. Positions the node gives in its world frame
(exact ENU of the origin) are converted to WGS-84 with the demo's ``origin.*``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic
from tumble_ros.forecast.limits import area_state
from tumble_ros.report.map_content import MapContent, geojson_features
from tumble_ros.report.map_page import write_map_page


def lonlat_of_enu(points_enu_m: np.ndarray, origin: GeodeticOrigin) -> list[list[float]]:
    """World ENU points, shape (n, 3) m, as ``[lon, lat]`` pairs in degrees."""
    points = np.asarray(points_enu_m, dtype=np.float64).reshape(-1, 3)
    if not points.shape[0]:
        return []
    latitude, longitude, _ = enu_to_geodetic(points[:, 0], points[:, 1], points[:, 2], origin)
    return np.column_stack([longitude, latitude]).tolist()


def _point_track(messages: Sequence[Any]) -> np.ndarray:
    """The points of a sequence of ``geometry_msgs/PointStamped``, shape (n, 3) m."""
    return np.array([(m.point.x, m.point.y, m.point.z) for m in messages], dtype=float).reshape(
        -1, 3
    )


def limit_states(record: Mapping[str, Any], warning_s: float) -> dict[str, str]:
    """Each limit area's state at the termination, by name, from the record's ``limits``
    entries (`tumble_ros.forecast.limits.area_state`; ``warning_s`` is ``limits.warning_s``)."""
    return {
        str(entry["name"]): area_state(
            bool(entry.get("violated")), entry.get("time_to_violation_s"), warning_s
        )
        for entry in record.get("limits") or []
    }


def demo_map_content(
    messages: Mapping[str, Sequence[Any]],
    record: Mapping[str, Any],
    origin: GeodeticOrigin,
    limits: Mapping[str, Any] | None,
    population: Mapping[str, Any] | None,
    warning_s: float,
) -> MapContent:
    """What the demo's page shows.

    Parameters
    ----------
    messages : mapping of str to sequence
        The output bag's deserialised messages by topic, without the leading slash.
    record : mapping
        The termination's audit record.
    origin : GeodeticOrigin
        The world frame's origin.
    limits, population : mapping, optional
        The limits and population FeatureCollections the node was given.
    warning_s : float
        ``limits.warning_s``, s.
    """
    footprint = None
    geojson = messages.get("debris/footprint_geojson", [])
    if geojson:
        document = json.loads(geojson[-1].data)
        parts = [
            f
            for f in geojson_features(document, "debris/footprint_geojson")
            if (f.get("properties") or {}).get("kind") == "footprint"
        ]
        footprint = {"type": "FeatureCollection", "features": parts} if parts else None
    impact_points = latest_impact_points(messages)
    fall = latest_fall_path(messages)
    nominal = record.get("nominal_impact") or {}
    nominal_lonlat = (
        [float(nominal["longitude_deg"]), float(nominal["latitude_deg"])]
        if nominal.get("latitude_deg") is not None
        else None
    )
    alarm = (record.get("alarm") or {}).get("state")
    risk = record.get("risk")
    title = f"tumble-demo: termination {record.get('seq')}"
    if alarm is not None:
        title += f", alarm {alarm}"
    if risk is not None:
        title += f", Ec {float(risk['ec']):.1e}"
    return MapContent(
        footprint=footprint,
        impact_points=lonlat_of_enu(impact_points[1:], origin),
        nominal_impact=nominal_lonlat,
        iip_track=lonlat_of_enu(_point_track(messages.get("debris/iip_drag", [])), origin),
        vacuum_iip_track=lonlat_of_enu(_point_track(messages.get("debris/iip", [])), origin),
        ground_track=lonlat_of_enu(fall, origin),
        limits=limits,
        limit_states=limit_states(record, warning_s),
        population=population,
        title=title,
    )


def write_demo_map(
    path: Path,
    messages: Mapping[str, Sequence[Any]],
    record: Mapping[str, Any],
    origin: GeodeticOrigin,
    limits: Mapping[str, Any] | None = None,
    population: Mapping[str, Any] | None = None,
    warning_s: float = 10.0,
) -> Path:
    """Write the page of `demo_map_content` to ``path``; returns the path."""
    content = demo_map_content(messages, record, origin, limits, population, warning_s)
    return write_map_page(path, content)


def latest_impact_points(messages: Mapping[str, Sequence[Any]]) -> np.ndarray:
    """The last ``debris/impact_points`` message's points, (n, 3) world ENU m; (0, 3) without
    one. ``messages``: the output bag's deserialised messages by topic, no leading slash."""
    impacts = messages.get("debris/impact_points", [])
    if not impacts:
        return np.empty((0, 3))
    poses = impacts[-1].poses
    return np.array([(p.position.x, p.position.y, p.position.z) for p in poses]).reshape(-1, 3)


def latest_fall_path(messages: Mapping[str, Sequence[Any]]) -> np.ndarray:
    """The last ``debris/path`` message's positions, (n, 3) world ENU m; (0, 3) without one."""
    paths = messages.get("debris/path", [])
    if not paths:
        return np.empty((0, 3))
    poses = paths[-1].poses
    return np.array(
        [(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in poses]
    ).reshape(-1, 3)
