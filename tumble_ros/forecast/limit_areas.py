"""The limits file: keep-out areas and corridors, read from GeoJSON, and the states they take.

A GeoJSON FeatureCollection (RFC 7946, WGS-84) of Polygon or MultiPolygon features with the
properties ``name`` (unique) and ``kind`` (``keep_out`` or ``corridor``). A polygon that is not
valid is refused, not repaired: a limit line is approved safety data. `area_state` names the
state of an area (clear, warning, violation) from its check (`tumble_ros.forecast.limits`) and its
time to violation (`tumble_ros.forecast.alarm`); `STATE_COLOURS` colours it on maps. No ROS
imports.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from tumble_ros.forecast.area_features import (
    Area,
    AreaFileError,
    GroundAreas,
    area_features,
    read_area_file,
)

LimitKind = Literal["keep_out", "corridor"]
KEEP_OUT: LimitKind = "keep_out"
CORRIDOR: LimitKind = "corridor"
LIMIT_KINDS: tuple[LimitKind, ...] = (KEEP_OUT, CORRIDOR)

AreaState = Literal["clear", "warning", "violation"]
CLEAR: AreaState = "clear"
WARNING: AreaState = "warning"
VIOLATION: AreaState = "violation"
#: Stroke and fill colours of the areas by state (simplestyle properties of GeoJSON viewers).
STATE_COLOURS: dict[AreaState, str] = {
    CLEAR: "#2e7d32",
    WARNING: "#f9a825",
    VIOLATION: "#c62828",
}
FILL_OPACITY = 0.25


class LimitsError(AreaFileError):
    """A limits file that cannot be used; the one-line message names the file and the feature."""


@dataclass(frozen=True)
class LimitArea:
    """One area of a limits file.

    Attributes
    ----------
    name : str
        Its ``name`` property (unique in the file).
    kind : str
        ``keep_out`` or ``corridor``.
    geometry_lonlat : shapely.Polygon or shapely.MultiPolygon
        Valid and oriented, in (longitude, latitude) degrees.
    properties : dict
        All of the feature's properties.
    """

    name: str
    kind: LimitKind
    geometry_lonlat: Area
    properties: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LimitSet:
    """The areas of a limits file, ready to be checked.

    Attributes
    ----------
    areas : tuple of LimitArea
        In file order.
    source : str
        Where they came from (a path), for messages.
    """

    areas: tuple[LimitArea, ...]
    source: str = ""
    ground: GroundAreas = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "areas", tuple(self.areas))
        names = [area.name for area in self.areas]
        if len(set(names)) != len(names):
            raise LimitsError(f"{self.source or 'limits'}: area names must be unique")
        object.__setattr__(
            self, "ground", GroundAreas([area.geometry_lonlat for area in self.areas])
        )

    def __len__(self) -> int:
        return len(self.areas)


def limits_from_geojson(document: Any, source: str) -> LimitSet:
    """A `LimitSet` from a parsed limits GeoJSON document.

    Raises
    ------
    LimitsError
        One line naming the file and the feature: not a FeatureCollection, a geometry that is not a
        Polygon or MultiPolygon, malformed or out-of-range coordinates, an invalid polygon, a
        missing or empty ``name``, a name used twice, an unknown ``kind``.
    """
    try:
        features, _ = area_features(document, source, repair=False)
    except AreaFileError as exc:
        raise LimitsError(str(exc)) from None
    areas: list[LimitArea] = []
    seen: set[str] = set()
    for feature in features:
        name = feature.properties.get("name")
        where = f"{source}: {feature.label}"
        if not isinstance(name, str) or not name.strip():
            raise LimitsError(f"{where}: needs a non-empty string property 'name'")
        if name in seen:
            raise LimitsError(f"{where}: the name {name!r} is used by an earlier area")
        seen.add(name)
        kind = feature.properties.get("kind")
        if kind not in LIMIT_KINDS:
            raise LimitsError(
                f"{where}: unknown kind {kind!r} (expected one of {', '.join(LIMIT_KINDS)})"
            )
        areas.append(LimitArea(name, kind, feature.geometry, feature.properties))
    return LimitSet(tuple(areas), source)


def load_limits(path: str | Path) -> LimitSet:
    """Read a limits file (``limits.geojson``; a bare name is looked up in the package data).

    Raises
    ------
    LimitsError
        If the file is missing, is not JSON, or fails `limits_from_geojson`.
    """
    try:
        document, resolved = read_area_file(path, "limits file")
    except AreaFileError as exc:
        raise LimitsError(str(exc)) from None
    return limits_from_geojson(document, str(resolved))


def limits_from_parameters(params: Mapping[str, Any]) -> LimitSet | None:
    """The limits ``limits.geojson`` names, or None for the empty string.

    Raises
    ------
    LimitsError
        If the file cannot be used (the message starts with the parameter's name).
    """
    value = str(params["limits.geojson"])
    if value == "":
        return None
    try:
        return load_limits(value)
    except LimitsError as exc:
        raise LimitsError(f"limits.geojson: {exc}") from None


def area_state(violated: bool, time_to_violation_s: float | None, warning_s: float) -> AreaState:
    """``violation`` if violated, ``warning`` if the time to violation is below ``warning_s``."""
    if violated:
        return VIOLATION
    if time_to_violation_s is not None and time_to_violation_s < warning_s:
        return WARNING
    return CLEAR
