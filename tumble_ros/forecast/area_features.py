"""Ground areas from GeoJSON: Polygon and MultiPolygon features in WGS-84, checked one by one.

The limits file and the population file share this reader. It takes a FeatureCollection (RFC 7946),
checks each feature's geometry and turns it into a shapely geometry in (longitude, latitude)
degrees, oriented as RFC 7946 3.1.6 asks (exterior rings counter-clockwise, holes clockwise). Ring
orientation in the file is not held against it: RFC 7946 asks parsers not to reject a polygon for
its winding. Every problem is one line that names the file and the feature (its index and, when it
has one, its name).

A polygon that is not valid (a self-intersecting ring, a hole outside its shell) is either refused,
with the reason the geometry library gives, or repaired with shapely's ``make_valid`` (its polygonal
part kept) and the repair reported as a note: the caller chooses (``repair``). No ROS imports.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np
import shapely
from numba import njit
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.data_files import DataFileError, resolve_data_file
from tumble_ros.forecast.local_plane import LocalPlane, ground_ecef

Area: TypeAlias = Polygon | MultiPolygon


class AreaFileError(ValueError):
    """A GeoJSON area file that cannot be used; the one-line message names the file and feature."""


@dataclass(frozen=True)
class AreaFeature:
    """One polygon feature of an area file.

    Attributes
    ----------
    index : int
        Position of the feature in the file's ``features`` array.
    label : str
        How messages name it: ``feature 3 ('town')`` or ``feature 3``.
    properties : dict
        The feature's properties (an empty dict for null).
    geometry : shapely.Polygon or shapely.MultiPolygon
        Valid, oriented, in (longitude, latitude) degrees.
    """

    index: int
    label: str
    properties: dict[str, Any]
    geometry: Area


def read_json(path: str | Path, what: str) -> Any:
    """Parse a JSON file; one-line errors name the file (``what`` says what it is)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise AreaFileError(f"cannot read {what} {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise AreaFileError(f"{what} {path} is not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise AreaFileError(
            f"{what} {path} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None


def read_area_file(path: str | Path, what: str) -> tuple[Any, Path]:
    """The parsed JSON of the area file a parameter names, and where it was found.

    A bare name is a shipped file (`tumble_ros.forecast.data_files.resolve_data_file`).

    Raises
    ------
    AreaFileError
        One line naming the file (``what`` says what it is): no path given, no such file, not
        readable, not JSON.
    """
    try:
        resolved = resolve_data_file(str(path), what)
    except DataFileError as exc:
        raise AreaFileError(str(exc)) from None
    if resolved is None:
        raise AreaFileError(f"{what}: no path given")
    return read_json(resolved, what), resolved


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _ring(ring: Any, where: str) -> list[tuple[float, float]]:
    if not isinstance(ring, list) or len(ring) < 4:
        raise AreaFileError(f"{where}: a linear ring needs at least 4 positions (RFC 7946 3.1.6)")
    positions: list[tuple[float, float]] = []
    for i, position in enumerate(ring):
        if (
            not isinstance(position, list)
            or len(position) not in (2, 3)
            or not all(_is_number(v) and math.isfinite(v) for v in position)
        ):
            raise AreaFileError(
                f"{where}, position {i}: expected [longitude, latitude] numbers, got {position!r}"
            )
        longitude, latitude = float(position[0]), float(position[1])
        if not -180.0 <= longitude <= 180.0 or not -90.0 <= latitude <= 90.0:
            raise AreaFileError(
                f"{where}, position {i}: [{longitude}, {latitude}] is not a WGS-84 "
                "[longitude, latitude] (RFC 7946 order is longitude first)"
            )
        positions.append((longitude, latitude))
    if positions[0] != positions[-1]:
        raise AreaFileError(f"{where}: ring is not closed (first and last positions differ)")
    longitudes = np.array([p[0] for p in positions])
    if np.any(np.abs(np.diff(longitudes)) > 180.0):
        raise AreaFileError(f"{where}: ring jumps across the antimeridian; cut it (RFC 7946 3.1.9)")
    return positions


def _polygon(coordinates: Any, where: str) -> Polygon:
    if not isinstance(coordinates, list) or not coordinates:
        raise AreaFileError(f"{where}: a polygon is a non-empty array of rings")
    rings = [_ring(ring, f"{where}, ring {i}") for i, ring in enumerate(coordinates)]
    return Polygon(rings[0], rings[1:])


def _geometry(geometry: Any, where: str) -> Area:
    if not isinstance(geometry, Mapping):
        raise AreaFileError(f"{where}: needs a Polygon or MultiPolygon geometry, got {geometry!r}")
    kind = geometry.get("type")
    coordinates = geometry.get("coordinates")
    if kind == "Polygon":
        return _polygon(coordinates, where)
    if kind == "MultiPolygon":
        if not isinstance(coordinates, list) or not coordinates:
            raise AreaFileError(f"{where}: a MultiPolygon needs a non-empty array of polygons")
        return MultiPolygon(
            [_polygon(part, f"{where}, polygon {i}") for i, part in enumerate(coordinates)]
        )
    raise AreaFileError(f"{where}: geometry type {kind!r} is not Polygon or MultiPolygon")


def _polygonal_part(geometry: Any) -> Area | None:
    parts = [p for p in shapely.get_parts(geometry) if isinstance(p, Polygon) and p.area > 0.0]
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


def _oriented(geometry: Area) -> Area:
    if isinstance(geometry, Polygon):
        return orient(geometry, 1.0)
    return MultiPolygon([orient(part, 1.0) for part in geometry.geoms])


def area_features(
    document: Any, source: str, *, repair: bool
) -> tuple[list[AreaFeature], list[str]]:
    """The polygon features of a GeoJSON FeatureCollection, checked.

    Parameters
    ----------
    document : object
        The parsed JSON.
    source : str
        How messages name the file.
    repair : bool
        Repair an invalid polygon with ``make_valid`` (and report it in the notes) instead of
        refusing it.

    Returns
    -------
    features : list of AreaFeature
        In file order.
    notes : list of str
        One line per repaired feature.

    Raises
    ------
    AreaFileError
        For a document that is not a FeatureCollection, a feature without a Polygon or
        MultiPolygon geometry, malformed coordinates, a polygon without area, or an invalid
        polygon when ``repair`` is false.
    """
    if not isinstance(document, Mapping) or document.get("type") != "FeatureCollection":
        raise AreaFileError(f"{source}: expected a GeoJSON FeatureCollection")
    features = document.get("features")
    if not isinstance(features, list):
        raise AreaFileError(f"{source}: a FeatureCollection needs a 'features' array")
    result: list[AreaFeature] = []
    notes: list[str] = []
    for index, feature in enumerate(features):
        if not isinstance(feature, Mapping) or feature.get("type") != "Feature":
            raise AreaFileError(f"{source}: feature {index} is not a GeoJSON Feature")
        properties = feature.get("properties")
        if properties is None:
            properties = {}
        if not isinstance(properties, Mapping):
            raise AreaFileError(f"{source}: feature {index}: properties must be an object")
        name = properties.get("name")
        label = f"feature {index} ({name!r})" if isinstance(name, str) else f"feature {index}"
        where = f"{source}: {label}"
        geometry = _geometry(feature.get("geometry"), where)
        if not geometry.is_valid:
            reason = shapely.is_valid_reason(geometry)
            if not repair:
                raise AreaFileError(
                    f"{where}: the polygon is not valid ({reason}); fix the file, "
                    "limits are not repaired"
                )
            repaired = _polygonal_part(shapely.make_valid(geometry))
            if repaired is None:
                raise AreaFileError(f"{where}: the polygon is not valid ({reason}) and has no area")
            notes.append(f"{where}: the polygon was not valid ({reason}); repaired with make_valid")
            geometry = repaired
        if geometry.area <= 0.0:
            raise AreaFileError(f"{where}: the polygon encloses no area")
        result.append(AreaFeature(index, label, dict(properties), _oriented(geometry)))
    return result, notes


def crosses_antimeridian(geometry: Area) -> bool:
    """Whether an area has vertices on both sides of the antimeridian (cut there, RFC 7946 3.1.9)."""
    west, _, east, _ = geometry.bounds
    return west <= -180.0 + 1e-9 and east >= 180.0 - 1e-9


def ring_coordinates(geometry: Area) -> Sequence[np.ndarray]:
    """The rings of an area as (k, 2) closed coordinate arrays, exteriors and holes in order."""
    rings: list[np.ndarray] = []
    for part in shapely.get_parts(geometry):
        rings.append(np.asarray(part.exterior.coords)[:, :2])
        rings.extend(np.asarray(hole.coords)[:, :2] for hole in part.interiors)
    return rings


#: Longest edge kept in longitude/latitude, deg. RFC 7946 edges are straight in longitude and
#: latitude; the plane's edges are straight in metres. Cut at 0.05 deg (5.6 km), the two part by
#: at most L^2 tan(latitude) / (8 R): 5 cm at 5 deg of latitude, 1 m at 60 deg.
MAX_EDGE_DEG = 0.05
# Grid (m) to which the two halves of an area cut at the antimeridian are snapped before their
# union in the plane, so that the cut line, which is no edge, disappears.
_MERGE_GRID_M = 1e-3


class GroundAreas:
    """Areas in longitude/latitude, ready to be mapped into any `LocalPlane`.

    The vertices' ECEF positions are computed once (after densifying the edges to
    `MAX_EDGE_DEG`); mapping into a plane is then one matrix product and the projection's arc
    correction, whatever the plane.

    Parameters
    ----------
    geometries : sequence of shapely.Polygon or shapely.MultiPolygon
        Valid areas in (longitude, latitude) degrees.
    max_edge_deg : float
        Longest edge kept, deg (default `MAX_EDGE_DEG`).
    """

    def __init__(self, geometries: Sequence[Area], max_edge_deg: float = MAX_EDGE_DEG) -> None:
        dense = shapely.segmentize(np.asarray(list(geometries), dtype=object), max_edge_deg)
        self.geometries_lonlat: np.ndarray = np.asarray(dense, dtype=object)
        lonlat = shapely.get_coordinates(self.geometries_lonlat)
        self._vertex_ecef = ground_ecef(lonlat[:, 0], lonlat[:, 1])
        self._antimeridian = [crosses_antimeridian(g) for g in self.geometries_lonlat]
        # the edges as pairs of vertices, the same in every plane (ring_edges' order)
        self._edge_vertex, self._edge_area = _edge_vertices(self.geometries_lonlat)

    def __len__(self) -> int:
        return int(self.geometries_lonlat.size)

    def projected(self, plane: LocalPlane) -> np.ndarray:
        """The areas in a `LocalPlane` (x east, y north, m), as an object array of geometries."""
        return self.projected_with_edges(plane)[0]

    def projected_with_edges(
        self, plane: LocalPlane
    ) -> tuple[np.ndarray, FloatArray, FloatArray, NDArray[np.int64]]:
        """The areas in a `LocalPlane` and their edges there (`ring_edges` of the areas)."""
        if len(self) == 0:
            empty = np.zeros((0, 2))
            return np.empty(0, dtype=object), empty, empty, np.zeros(0, dtype=np.int64)
        xy = plane.project_ecef(self._vertex_ecef)
        geometries = self._in_plane(xy)
        if any(self._antimeridian):
            start, end, edge_area = ring_edges(geometries)
            return geometries, start, end, edge_area
        return geometries, xy[self._edge_vertex], xy[self._edge_vertex + 1], self._edge_area

    def _in_plane(self, xy: FloatArray) -> np.ndarray:
        geometries = shapely.transform(self.geometries_lonlat, lambda _: xy)
        for i, cut in enumerate(self._antimeridian):
            if cut:
                snapped = shapely.set_precision(geometries[i], _MERGE_GRID_M)
                merged = _polygonal_part(shapely.union_all(shapely.get_parts(snapped)))
                geometries[i] = geometries[i] if merged is None else _oriented(merged)
        return np.asarray(geometries, dtype=object)


def _ring_vertices(geometries: np.ndarray) -> tuple[FloatArray, NDArray[np.int64], np.ndarray]:
    """The vertices of the areas' rings (``shapely.get_coordinates`` of them), the index of each
    edge's first vertex (the second is the next one) and each edge's area. A MultiPolygon's
    polygons are taken part by part: ``shapely.get_rings`` gives nothing for a MultiPolygon."""
    parts, part_area = shapely.get_parts(geometries, return_index=True)
    rings, ring_part = shapely.get_rings(parts, return_index=True)
    coordinates, coordinate_ring = shapely.get_coordinates(rings, return_index=True)
    first = np.flatnonzero(coordinate_ring[1:] == coordinate_ring[:-1]).astype(np.int64)
    return coordinates, first, part_area[ring_part][coordinate_ring[first]]


def _edge_vertices(geometries: np.ndarray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Each edge of the areas' rings as the index of its first vertex in
    ``shapely.get_coordinates(geometries)`` (the second is the next one), and its area."""
    _, first, area = _ring_vertices(geometries)
    return first, area.astype(np.int64)


def first_edges(area_index: ArrayLike, count: int) -> NDArray[np.int64]:
    """Where each of ``count`` areas' edges start in edges sorted by area (``area_index``, as
    `ring_edges` gives it): area j's are first_edges[j] to first_edges[j + 1], shape (count + 1,)."""
    return np.searchsorted(np.asarray(area_index), np.arange(count + 1)).astype(np.int64)


def ring_edges(geometries: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every edge of every ring of an array of areas (Polygons or MultiPolygons).

    Returns
    -------
    start, end : numpy.ndarray, shape (E, 2)
        The edges' end points, in the order the rings run (exteriors counter-clockwise, holes
        clockwise for oriented areas: the area is on each edge's left).
    area_index : numpy.ndarray, shape (E,)
        Which geometry each edge belongs to (sorted).
    """
    coordinates, first, area = _ring_vertices(geometries)
    return coordinates[first], coordinates[first + 1], area


@njit(cache=True, nogil=True)
def _point_segment_distance(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> float:
    """Distance from P to the segment AB (as GEOS's Distance::pointToSegment)."""
    dx = bx - ax
    dy = by - ay
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return math.hypot(px - ax, py - ay)
    r = ((px - ax) * dx + (py - ay) * dy) / length2
    if r <= 0.0:
        return math.hypot(px - ax, py - ay)
    if r >= 1.0:
        return math.hypot(px - bx, py - by)
    return abs((ay - py) * dx - (ax - px) * dy) / math.sqrt(length2)


@njit(cache=True, nogil=True)
def _segment_distance(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float
) -> float:
    """Distance between the segments AB and CD: 0 if they cross, else the least of the four
    end points' distances to the other segment."""
    o1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    o2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    o3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    o4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and (
        (o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)
    ):
        return 0.0
    return min(
        _point_segment_distance(ax, ay, cx, cy, dx, dy),
        _point_segment_distance(bx, by, cx, cy, dx, dy),
        _point_segment_distance(cx, cy, ax, ay, bx, by),
        _point_segment_distance(dx, dy, ax, ay, bx, by),
    )


@njit(cache=True, nogil=True)
def _box_gap(
    low_x: float,
    low_y: float,
    high_x: float,
    high_y: float,
    other_low_x: float,
    other_low_y: float,
    other_high_x: float,
    other_high_y: float,
) -> float:
    """Distance between two axis-aligned boxes (0 if they meet): a lower bound of the distance
    between anything inside them."""
    gap_x = max(0.0, max(other_low_x - high_x, low_x - other_high_x))
    gap_y = max(0.0, max(other_low_y - high_y, low_y - other_high_y))
    return math.sqrt(gap_x * gap_x + gap_y * gap_y)


# `ring_distances` looks at the edges it measures from in runs of this many, each run
# skipped whole when its bounding box is no nearer than the least distance so far.
_RUN = 8


@njit(cache=True, nogil=True)
def _rings_distance(
    start: np.ndarray,
    end: np.ndarray,
    runs: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    first: int,
    last: int,
) -> float:
    """Least distance between the edges (start, end), whose runs of `_RUN` have the bounding
    boxes ``runs`` (the last row: all of them), and the edges first to last of an area."""
    best = np.inf
    edges = last - first
    lower = np.empty(edges)
    nearest = 0
    for i in range(edges):
        e = first + i
        lower[i] = _box_gap(
            min(edge_start[e, 0], edge_end[e, 0]),
            min(edge_start[e, 1], edge_end[e, 1]),
            max(edge_start[e, 0], edge_end[e, 0]),
            max(edge_start[e, 1], edge_end[e, 1]),
            runs[-1, 0],
            runs[-1, 1],
            runs[-1, 2],
            runs[-1, 3],
        )
        if lower[i] < lower[nearest]:
            nearest = i
    # the edge nearest the box first, for a small bound; then every edge that may beat it
    for sweep in range(2):
        for i in range(edges):
            if (sweep == 0 and i != nearest) or (sweep == 1 and i == nearest):
                continue
            if lower[i] >= best:
                continue
            e = first + i
            cx = edge_start[e, 0]
            cy = edge_start[e, 1]
            dx = edge_end[e, 0]
            dy = edge_end[e, 1]
            low_x = min(cx, dx)
            low_y = min(cy, dy)
            high_x = max(cx, dx)
            high_y = max(cy, dy)
            for run in range(runs.shape[0] - 1):
                if (
                    _box_gap(
                        runs[run, 0],
                        runs[run, 1],
                        runs[run, 2],
                        runs[run, 3],
                        low_x,
                        low_y,
                        high_x,
                        high_y,
                    )
                    >= best
                ):
                    continue
                for f in range(run * _RUN, min((run + 1) * _RUN, start.shape[0])):
                    ax = start[f, 0]
                    ay = start[f, 1]
                    bx = end[f, 0]
                    by = end[f, 1]
                    if (
                        _box_gap(
                            min(ax, bx),
                            min(ay, by),
                            max(ax, bx),
                            max(ay, by),
                            low_x,
                            low_y,
                            high_x,
                            high_y,
                        )
                        >= best
                    ):
                        continue
                    best = min(best, _segment_distance(ax, ay, bx, by, cx, cy, dx, dy))
    return best


@njit(cache=True, nogil=True)
def _rings_distances(
    start: np.ndarray,
    end: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    first_edge: np.ndarray,
    areas: np.ndarray,
) -> np.ndarray:
    count = -(-start.shape[0] // _RUN)
    runs = np.empty((count + 1, 4))
    for run in range(count + 1):
        lo = run * _RUN if run < count else 0
        hi = min(lo + _RUN, start.shape[0]) if run < count else start.shape[0]
        runs[run, 0] = min(start[lo:hi, 0].min(), end[lo:hi, 0].min())
        runs[run, 1] = min(start[lo:hi, 1].min(), end[lo:hi, 1].min())
        runs[run, 2] = max(start[lo:hi, 0].max(), end[lo:hi, 0].max())
        runs[run, 3] = max(start[lo:hi, 1].max(), end[lo:hi, 1].max())
    out = np.empty(areas.size)
    for i in range(areas.size):
        j = areas[i]
        out[i] = _rings_distance(
            start, end, runs, edge_start, edge_end, first_edge[j], first_edge[j + 1]
        )
    return out


def ring_distances(
    start: np.ndarray,
    end: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    first_edge: np.ndarray,
    areas: ArrayLike,
) -> FloatArray:
    """Least distance between some edges and the edges (rings) of each of some areas, m.

    Parameters
    ----------
    start, end : numpy.ndarray, shape (F, 2)
        The edges' end points (`ring_edges` of one geometry; a point is an edge of no length),
        F >= 1.
    edge_start, edge_end : numpy.ndarray, shape (E, 2)
        The areas' edges (`ring_edges`), area j's being first_edge[j] to first_edge[j + 1].
    first_edge : numpy.ndarray, shape (J + 1,)
    areas : array_like of int
        Which areas.

    Returns
    -------
    numpy.ndarray
        Per area listed, the least distance between two edges (0 where edges cross or touch):
        the distance between the two geometries' boundaries, as shapely's ``distance`` of the
        two boundaries gives it. Exact: an edge is skipped only when its bounding box is no
        nearer than the least distance found so far.
    """
    return np.asarray(
        _rings_distances(
            np.ascontiguousarray(start, dtype=np.float64),
            np.ascontiguousarray(end, dtype=np.float64),
            edge_start,
            edge_end,
            first_edge,
            np.asarray(areas, dtype=np.int64).reshape(-1),
        )
    )
