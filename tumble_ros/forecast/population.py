"""The population file of the casualty expectation: polygons of people, read from GeoJSON.

A GeoJSON FeatureCollection of Polygon (or MultiPolygon) features with a ``population`` count
(finite, >= 0), an optional ``sheltered_fraction`` (in [0, 1], default 0) and an optional ``name``.
The exposed people, (1 - sheltered_fraction) x population, are spread uniformly over the polygon,
as census blocks are treated. An invalid polygon is repaired with ``make_valid`` and noted: a
population count is statistics, and its area is what matters. No ROS imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tumble_ros.forecast.area_features import (
    Area,
    AreaFileError,
    GroundAreas,
    area_features,
    read_area_file,
)
from tumble_ros.forecast.planar_state import FloatArray

#: Longest edge of a population polygon in the plane, deg: straight in the plane rather than in
#: longitude and latitude, such an edge moves by at most 1.3 m at 5 deg of latitude (23 m at
#: 60 deg), nothing next to a kernel kilometres wide, and the kernel visits every edge.
POPULATION_EDGE_DEG = 0.25


class PopulationError(AreaFileError):
    """A population file that cannot be used; the one-line message names the file and feature."""


@dataclass(frozen=True)
class PopulationArea:
    """One polygon of people.

    Attributes
    ----------
    name : str
        Its ``name`` property, or ``feature N``.
    population : float
        People in it.
    sheltered_fraction : float
        Fraction of them sheltered, in [0, 1].
    geometry_lonlat : shapely.Polygon or shapely.MultiPolygon
        Valid and oriented, in (longitude, latitude) degrees.
    """

    name: str
    population: float
    sheltered_fraction: float
    geometry_lonlat: Area

    @property
    def exposed(self) -> float:
        """(1 - sheltered_fraction) x population."""
        return (1.0 - self.sheltered_fraction) * self.population


@dataclass(frozen=True)
class PopulationSet:
    """The areas of a population file.

    Attributes
    ----------
    areas : tuple of PopulationArea
        In file order.
    source : str
        Where they came from, for messages.
    notes : tuple of str
        One line per repaired polygon (to be logged).
    """

    areas: tuple[PopulationArea, ...]
    source: str = ""
    notes: tuple[str, ...] = ()
    ground: GroundAreas = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "areas", tuple(self.areas))
        object.__setattr__(
            self,
            "ground",
            GroundAreas([area.geometry_lonlat for area in self.areas], POPULATION_EDGE_DEG),
        )

    def __len__(self) -> int:
        return len(self.areas)

    @property
    def exposed(self) -> FloatArray:
        return np.array([area.exposed for area in self.areas], dtype=np.float64)


def _fraction(value: Any, key: str, where: str, default: float | None) -> float:
    if value is None and default is not None:
        return default
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise PopulationError(f"{where}: {key} must be a finite number (got {value!r})")
    return float(value)


def population_from_geojson(document: Any, source: str) -> PopulationSet:
    """A `PopulationSet` from a parsed population GeoJSON document.

    Raises
    ------
    PopulationError
        One line naming the file and the feature: not a FeatureCollection, a geometry that is not
        a Polygon or MultiPolygon, malformed coordinates, a population that is missing, negative
        or not finite, a sheltered fraction outside [0, 1].
    """
    try:
        features, notes = area_features(document, source, repair=True)
    except AreaFileError as exc:
        raise PopulationError(str(exc)) from None
    areas: list[PopulationArea] = []
    for feature in features:
        where = f"{source}: {feature.label}"
        properties = feature.properties
        if "population" not in properties:
            raise PopulationError(f"{where}: needs a 'population' property")
        population = _fraction(properties["population"], "population", where, None)
        if population < 0.0:
            raise PopulationError(f"{where}: population must be >= 0 (got {population:g})")
        sheltered = _fraction(
            properties.get("sheltered_fraction"), "sheltered_fraction", where, 0.0
        )
        if not 0.0 <= sheltered <= 1.0:
            raise PopulationError(
                f"{where}: sheltered_fraction must be in [0, 1] (got {sheltered:g})"
            )
        name = properties.get("name")
        areas.append(
            PopulationArea(
                name=name if isinstance(name, str) and name else f"feature {feature.index}",
                population=population,
                sheltered_fraction=sheltered,
                geometry_lonlat=feature.geometry,
            )
        )
    return PopulationSet(tuple(areas), source, tuple(notes))


def load_population(path: str | Path) -> PopulationSet:
    """Read a population file (``risk.population_geojson``; a bare name is a shipped file).

    Raises
    ------
    PopulationError
        If the file is missing, is not JSON, or fails `population_from_geojson`.
    """
    try:
        document, resolved = read_area_file(path, "population file")
    except AreaFileError as exc:
        raise PopulationError(str(exc)) from None
    return population_from_geojson(document, str(resolved))
