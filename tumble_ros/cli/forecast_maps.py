"""``tumble-forecast``'s geographic outputs: ``--geojson``, ``--map`` and the ensemble's ``--plot``.

The footprint and the impact points are placed in WGS-84 on the configured earth's ground (on
the round Earth below the origin's tangent plane far away). The ``--map`` page draws the
nominal fall's ground track and impact, the vacuum IIP of the release state, the footprint and
the impact points with ``--ensemble``, the limit areas coloured by their state and the
population areas. Imports no ROS module; folium and matplotlib only when their output is asked.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import shapely.geometry

from tumble_ros.cli.common import UsageError, refusing_plot_errors
from tumble_ros.cli.forecast_outputs import plotted_forecast
from tumble_ros.cli.map_output import write_map
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.geojson import footprint_geojson, to_json
from tumble_ros.forecast.limits import LimitSet, area_state
from tumble_ros.forecast.live_footprint import EnsembleFootprint, FootprintSettings
from tumble_ros.forecast.release_fall import WorldFall
from tumble_ros.forecast.risk import PopulationSet
from tumble_ros.physics import FallModel
from tumble_ros.physics.iip import VacuumImpact
from tumble_ros.report.map_page import footprint_content


def ground_keywords(model: FallModel) -> dict[str, Any]:
    """Where the GeoJSON and the limits put 2-D points (the footprint's vertices): the flat
    ground plane's world z, or the round Earth's ground (``ground_height_m``)."""
    settings = model.settings
    if settings.earth == "round":
        return {"ground_up_m": settings.ground_z_m, "ground_height_m": settings.ground_altitude_m}
    return {"ground_up_m": settings.ground_z_m}


def write_geojson(
    path: str,
    model: FallModel,
    origin: GeodeticOrigin,
    debris: EnsembleFootprint,
    settings: FootprintSettings,
    iip: VacuumImpact,
) -> None:
    """``--geojson``: the footprint, the nominal impact (kind ``iip``, the drag-aware impact
    of the nominal body) and the impact points, with the ensemble's claim and the release
    state's vacuum IIP in the properties."""
    impacts = debris.impacts
    footprint = debris.footprint
    document = footprint_geojson(
        origin,
        footprint.polygon,
        debris.iip_enu_m,
        impacts.impact_enu_m[impacts.impacted],
        {
            "ensemble_size": impacts.size,
            "containment": settings.containment,
            "confidence": settings.confidence,
            "confidence_achieved": footprint.confidence_achieved,
            "warnings": list(footprint.warnings),
            "margin_m": settings.margin_m,
            "model": model.settings.kind,
            "earth": model.settings.earth,
            "fall_modes": impacts.mode_counts(),
            "vacuum_iip": None
            if not iip.is_impact
            else {
                "lat_deg": iip.latitude_deg,
                "lon_deg": iip.longitude_deg,
                "flight_time_s": iip.flight_time_s,
            },
        },
        **ground_keywords(model),
    )
    try:
        Path(path).write_text(to_json(document), encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"--geojson: cannot write {path}: {exc}") from None


def plot_debris(
    path: str, world: WorldFall, debris: EnsembleFootprint, settings: FootprintSettings
) -> None:
    """``--plot`` with ``--ensemble``: the impact points, the footprint and the nominal fall."""
    impacts = debris.impacts
    track = world.track(0.5)
    with refusing_plot_errors(path):
        from tumble_ros.report.map_plots import plot_ensemble_map

        plot_ensemble_map(
            impacts.impact_enu_m,
            debris.footprint.polygon,
            None if track is None else track.position_enu_m,
            plotted_forecast(world),
            path,
            title=f"{impacts.size} members, containment {settings.containment:g}",
        )


def limits_document(limits: LimitSet) -> dict[str, Any]:
    """The limit areas as a FeatureCollection for a map page (``name`` and ``kind``)."""
    return {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "geometry": shapely.geometry.mapping(area.geometry_lonlat),
                "properties": {"name": area.name, "kind": area.kind},
            }
            for area in limits.areas
        ],
    }


def _population_document(population: PopulationSet) -> dict[str, Any]:
    return {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "geometry": shapely.geometry.mapping(area.geometry_lonlat),
                "properties": {"name": area.name, "population": area.population},
            }
            for area in population.areas
        ],
    }


def write_forecast_map(
    path: str,
    tiles: str | None,
    model: FallModel,
    origin: GeodeticOrigin,
    world: WorldFall,
    iip: VacuumImpact,
    debris: EnsembleFootprint | None,
    limits: LimitSet | None = None,
    statuses: Sequence[Mapping[str, Any]] = (),
    population: PopulationSet | None = None,
    title: str = "",
) -> None:
    """``--map``: the offline HTML page of the forecast (module docstring)."""
    track: list[list[float]] = []
    fall = world.track(0.5)
    frame = model.frame
    if fall is not None:
        latitude, longitude, _ = frame.geodetic(frame.points(fall.position_enu_m))
        track = np.column_stack([longitude, latitude]).tolist()
    if debris is not None:
        impacts = debris.impacts
        document = footprint_geojson(
            origin,
            debris.footprint.polygon,
            debris.iip_enu_m,
            impacts.impact_enu_m[impacts.impacted],
            **ground_keywords(model),
        )
    else:
        document = footprint_geojson(
            origin, None, world.impact_enu_m, None, **ground_keywords(model)
        )
    content = footprint_content(document, ground_track=track, title=title)
    states = {
        str(entry["name"]): area_state(bool(entry["violated"]), None, 0.0) for entry in statuses
    }
    content = replace(
        content,
        vacuum_iip_track=[[iip.longitude_deg, iip.latitude_deg]] if iip.is_impact else [],
        limits=None if limits is None else limits_document(limits),
        limit_states=states,
        population=None if population is None else _population_document(population),
    )
    write_map(path, content, tiles)
