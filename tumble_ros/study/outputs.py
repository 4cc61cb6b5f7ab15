"""A finished study as text: the markdown summary, the per-time CSV table and the GeoJSON.

The GeoJSON is a FeatureCollection (RFC 7946, WGS-84) of the safety area, the ascent, the IIP
track, every termination time's footprint and a budget of impact points; the offline map page
(:func:`tumble_ros.report.map_page.safety_area_content`) draws it.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely

from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic
from tumble_ros.forecast.geojson import DEGREE_DECIMALS, HEIGHT_DECIMALS, footprint_geojson
from tumble_ros.forecast.planar_state import FloatArray
from tumble_ros.study.runner import SafetyAreaResult
from tumble_ros.study.summary import SafetyAreaSummary, along_across


def summary_markdown(summary: SafetyAreaSummary, result: SafetyAreaResult | None = None) -> str:
    """The summary as a markdown table (and the run's figures when ``result`` is given)."""
    rows = [
        "| quantity | value | driven by termination at |",
        "| --- | --- | --- |",
        f"| safety area | {summary.area_m2 / 1e6:.3f} km^2 | |",
        f"| ascent azimuth | {summary.azimuth_deg:.1f} deg from north | |",
    ]
    for edge in summary.edges:
        rows.append(
            f"| {edge.direction} extent | {edge.distance_m / 1e3:.3f} km | t = {edge.t_s:g} s |"
        )
    rows += [
        f"| largest footprint | {summary.largest_footprint_m2 / 1e6:.3f} km^2 "
        f"| t = {summary.largest_footprint_t_s:g} s |",
        f"| termination times | {summary.times} (t = {summary.first_t_s:g} .. "
        f"{summary.last_t_s:g} s, every {summary.every_s:g} s) | |",
        f"| members per time | {summary.ensemble_size} "
        f"({summary.times * summary.ensemble_size} trajectories) | |",
        f"| members failed / without impact | {summary.members_failed} / "
        f"{summary.members_without_impact} | |",
    ]
    if result is not None:
        run = f"{result.computed_batches} batches computed"
        if result.computed_times and result.wall_time_s > 0.0:
            rate = result.computed_trajectories / result.wall_time_s
            run += f" in {result.wall_time_s:.1f} s ({rate:.0f} trajectories/s)"
        if result.reused_times:
            run += f", {result.reused_times} times from the checkpoint"
        rows.append(f"| run | {run} | |")
    return "\n".join(rows)


def footprint_table_csv(result: SafetyAreaResult, summary: SafetyAreaSummary) -> str:
    """One row per termination time: state, footprint area and reach, fall modes, IIP."""
    downrange = np.asarray(summary.downrange_unit)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        [
            "t_s",
            "altitude_m",
            "speed_m_s",
            "area_m2",
            "downrange_max_m",
            "uprange_max_m",
            "cross_left_max_m",
            "cross_right_max_m",
            "RM",
            "OM",
            "failed",
            "iip_east_m",
            "iip_north_m",
        ]
    )
    for footprint in result.footprints:
        reach = [math.nan] * 4
        if footprint.polygon is not None:
            along, across = along_across(shapely.get_coordinates(footprint.polygon), downrange)
            reach = [along.max(), -along.min(), across.max(), -across.min()]
        modes = footprint.mode_counts()
        iip = footprint.iip_enu_m if footprint.iip_enu_m is not None else [math.nan] * 3
        writer.writerow(
            [
                f"{footprint.t_s:g}",
                f"{footprint.position_m[2]:.3f}",
                f"{float(np.linalg.norm(footprint.velocity_m_s)):.3f}",
                f"{footprint.area_m2:.1f}",
                *(f"{value:.1f}" for value in reach),
                modes.get("RM", 0),
                modes.get("OM", 0),
                int(np.count_nonzero(footprint.failed)),
                f"{iip[0]:.1f}",
                f"{iip[1]:.1f}",
            ]
        )
    return buffer.getvalue()


def _line_string(
    points_enu: FloatArray, origin: GeodeticOrigin, *, height: bool = True
) -> dict[str, Any] | None:
    points = points_enu[np.all(np.isfinite(points_enu), axis=1)]
    if points.shape[0] < 2:
        return None
    latitude, longitude, altitude = enu_to_geodetic(
        points[:, 0], points[:, 1], points[:, 2], origin
    )
    columns = [np.round(longitude, DEGREE_DECIMALS), np.round(latitude, DEGREE_DECIMALS)]
    if height:
        columns.append(np.round(altitude, HEIGHT_DECIMALS))
    return {"type": "LineString", "coordinates": np.column_stack(columns).tolist()}


def _subsample(result: SafetyAreaResult, max_points: int) -> list[FloatArray]:
    """Each time's landed impact points, thinned (fixed seed) to ``max_points`` in all."""
    landed = [f.impact_enu_m[f.impacted] for f in result.footprints]
    total = sum(points.shape[0] for points in landed)
    if total <= max_points:
        return landed
    keep = np.zeros(total, dtype=bool)
    if max_points > 0:
        keep[np.random.default_rng(0).choice(total, size=max_points, replace=False)] = True
    bounds = np.cumsum([0, *(points.shape[0] for points in landed)])
    return [points[keep[a:b]] for points, a, b in zip(landed, bounds[:-1], bounds[1:], strict=True)]


@dataclass(frozen=True)
class GeoJsonOptions:
    """How the GeoJSON is made: the world's geodetic origin and ground, and the point budget.

    ``ground_up_m`` is the flat ground's world z; ``ground_height_m`` (round Earth: the
    ground's height above the ellipsoid) puts the footprints on the ellipsoid's ground.
    """

    origin: GeodeticOrigin
    ground_up_m: float = 0.0
    ground_height_m: float | None = None
    max_points: int = 20000
    extra: Mapping[str, Any] = field(default_factory=dict)


def safety_area_geojson(
    result: SafetyAreaResult, summary: SafetyAreaSummary, options: GeoJsonOptions
) -> dict[str, Any]:
    """A FeatureCollection (RFC 7946, WGS-84) of the study.

    Features, each with a ``kind`` property: ``safety_area`` (the union; area, azimuth, edges);
    ``ascent`` (LineString of the trajectory with heights); ``iip_track`` (LineString of the
    nominal impact points in time order); one ``footprint`` per termination time (``t_s``,
    ``area_m2``, ``fall_modes``, ``iip`` as [lon, lat], altitude and speed); and one
    ``impact_points`` MultiPoint per time with its share of at most ``max_points`` points.
    """
    origin, ground = options.origin, options.ground_up_m
    edges = {
        edge.direction.replace(" ", "_").replace("-", "_"): {
            "distance_m": round(edge.distance_m, 3) if math.isfinite(edge.distance_m) else None,
            "t_s": edge.t_s if math.isfinite(edge.distance_m) else None,
        }
        for edge in summary.edges
    }
    shared = {
        "ensemble_size": summary.ensemble_size,
        "every_s": summary.every_s,
        **dict(options.extra),
    }
    area_feature = footprint_geojson(
        origin,
        result.safety_area,
        None,
        None,
        ground_up_m=ground,
        ground_height_m=options.ground_height_m,
    )["features"][0]
    area_feature["properties"] = {
        "kind": "safety_area",
        "area_m2": round(summary.area_m2, 3),
        "area_km2": round(summary.area_m2 / 1e6, 6),
        "azimuth_deg": round(summary.azimuth_deg, 6),
        "edges": edges,
        "termination_times": summary.times,
        "first_t_s": summary.first_t_s,
        "last_t_s": summary.last_t_s,
        **shared,
    }
    features: list[dict[str, Any]] = [area_feature]
    trajectory = result.study.trajectory
    features.append(
        {
            "type": "Feature",
            "geometry": _line_string(trajectory.position_m, origin),
            "properties": {"kind": "ascent", "samples": len(trajectory)},
        }
    )
    iips = np.array(
        [f.iip_enu_m if f.iip_enu_m is not None else [np.nan] * 3 for f in result.footprints]
    )
    features.append(
        {
            "type": "Feature",
            "geometry": _line_string(iips, origin, height=False),
            "properties": {"kind": "iip_track"},
        }
    )
    point_features = []
    for footprint, points in zip(
        result.footprints, _subsample(result, options.max_points), strict=True
    ):
        properties = {
            "t_s": footprint.t_s,
            "altitude_m": round(float(footprint.position_m[2]), 3),
            "speed_m_s": round(float(np.linalg.norm(footprint.velocity_m_s)), 3),
            "fall_modes": footprint.mode_counts(),
            "members_failed": int(np.count_nonzero(footprint.failed)),
            **shared,
        }
        document = footprint_geojson(
            origin,
            footprint.polygon,
            footprint.iip_enu_m,
            points,
            properties,
            ground_up_m=ground,
            ground_height_m=options.ground_height_m,
        )
        outline, iip, cloud = document["features"]
        outline["properties"]["iip"] = (
            None if iip["geometry"] is None else iip["geometry"]["coordinates"][:2]
        )
        features.append(outline)
        if cloud["geometry"] is not None:
            cloud["properties"] = {
                "kind": "impact_points",
                "t_s": footprint.t_s,
                "count": cloud["properties"]["count"],
                "landed": int(np.count_nonzero(footprint.impacted)),
            }
            point_features.append(cloud)
    return {
        "type": "FeatureCollection",
        "features": features + point_features,
        "properties": area_feature["properties"],
    }
