"""Impact limits: keep-out areas and corridors, and how far a forecast is from violating each.

The limits file (`tumble_ros.forecast.limit_areas`, whose names this module re-exports) is a
GeoJSON FeatureCollection (RFC 7946, WGS-84) of Polygon or MultiPolygon features with the
properties ``name`` (unique) and ``kind``:

- ``keep_out``: a town, a ship lane, an installation; violated when debris can land inside;
- ``corridor``: the impact-limit lines around the allowed impact region; violated when the IIP,
  the nominal impact or the footprint leaves it.

For each area and one forecast (`check_limits`): ``nominal_inside`` and ``iip_inside`` (the point
in the area, its edge included), ``footprint_intersects`` (the footprint meets the area; None
without a footprint), and a signed ``margin_m``, positive when clear, over everything that can
violate the area (the footprint, the nominal impact and the IIP):

- clear keep-out area: the smallest distance from the footprint and the points to the area;
- clear corridor: the smallest distance from the footprint and the points to the corridor's edge;
- violated: minus the depth, the largest over the violators of: for the footprint's part inside a
  keep-out area or outside a corridor, the radius of the largest circle inside that part (its pole
  of inaccessibility, shapely's ``polylabel``); for a point in the wrong place, its distance to the
  edge.

``violated`` is exactly ``margin_m <= 0`` (touching counts as violating). Distances are in metres on
the ground, taken in a `LocalPlane` centred on the forecast (within 1e-4 of the geodesic ones up to
200 km from it, 1 % at 1500 km). No ROS imports.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import polylabel

from tumble_ros.forecast.area_features import first_edges, ring_distances, ring_edges
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.geodesy import ground_up_m as ground_up_m_of
from tumble_ros.forecast.limit_areas import (
    CLEAR,
    CORRIDOR,
    FILL_OPACITY,
    KEEP_OUT,
    LIMIT_KINDS,
    STATE_COLOURS,
    VIOLATION,
    WARNING,
    AreaState,
    LimitArea,
    LimitKind,
    LimitsError,
    LimitSet,
    area_state,
    limits_from_geojson,
    limits_from_parameters,
    load_limits,
)
from tumble_ros.forecast.local_plane import LocalPlane

# polylabel's tolerance, as a fraction of the part's area / perimeter: that ratio is at most the
# inscribed radius of a convex part (equal for a long strip, half of it for a disk), so the
# depth is found to within 0.5 % of itself.
_DEPTH_RTOL = 5e-3
# ... and never finer than this fraction of the part's size. polylabel refines cells down to its
# tolerance wherever they could still hold a deeper point: along a sliver (two areas touching
# along an edge, say) that is the whole sliver's length, which a tolerance of nanometres makes
# endless (shapely 2.0's polylabel is pure Python and grids the bounding box by its thinner
# side). A part thinner than the tolerance everywhere has its depth from negative buffers.
_DEPTH_SIZE_FRACTION = 1e-5
# Bisection steps on negative buffers for a part thinner than the tolerance: 2^-12 of it.
_THIN_DEPTH_STEPS = 12
_DEGREE_DECIMALS = 8


@dataclass(frozen=True)
class LimitStatus:
    """How one area stands against one forecast (JSON-ready through `as_dict`).

    Attributes
    ----------
    name, kind : str
        The area's.
    nominal_inside, iip_inside : bool or None
        The nominal impact / the vacuum IIP is in the area (edge included); None without it.
    footprint_intersects : bool or None
        The footprint meets the area; None without a footprint.
    violated : bool
        ``margin_m <= 0``.
    margin_m : float or None
        Signed margin, m (module docstring); None when nothing can violate (no footprint and no
        point).
    """

    name: str
    kind: LimitKind
    nominal_inside: bool | None
    iip_inside: bool | None
    footprint_intersects: bool | None
    violated: bool
    margin_m: float | None

    def as_dict(self) -> dict[str, Any]:
        """The entry of the ``limits`` list (CLI JSON, ``debris/alarm``)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "nominal_inside": self.nominal_inside,
            "iip_inside": self.iip_inside,
            "footprint_intersects": self.footprint_intersects,
            "violated": self.violated,
            "margin_m": None if self.margin_m is None else round(self.margin_m, 3),
        }


@dataclass(frozen=True)
class LimitsInPlane:
    """The areas of a `LimitSet` mapped into one `LocalPlane` (x east, y north, m).

    ``edge_start``, ``edge_end`` and ``edge_area`` are the areas' edges
    (`tumble_ros.forecast.area_features.ring_edges`), area j's being ``first_edge[j]`` to
    ``first_edge[j + 1]``.
    """

    plane: LocalPlane
    names: tuple[str, ...]
    kinds: tuple[LimitKind, ...]
    geometries: np.ndarray
    edge_start: np.ndarray
    edge_end: np.ndarray
    edge_area: np.ndarray
    first_edge: np.ndarray

    @property
    def is_corridor(self) -> np.ndarray:
        return np.array([kind == CORRIDOR for kind in self.kinds], dtype=bool)

    @property
    def boundaries(self) -> np.ndarray:
        """The areas' boundaries (shapely geometries)."""
        return np.asarray(shapely.boundary(self.geometries), dtype=object)


def limits_in_plane(limits: LimitSet, plane: LocalPlane) -> LimitsInPlane:
    """Map the areas into ``plane``."""
    geometries, start, end, edge_area = limits.ground.projected_with_edges(plane)
    return LimitsInPlane(
        plane=plane,
        names=tuple(area.name for area in limits.areas),
        kinds=tuple(area.kind for area in limits.areas),
        geometries=geometries,
        edge_start=np.ascontiguousarray(start),
        edge_end=np.ascontiguousarray(end),
        edge_area=edge_area,
        first_edge=first_edges(edge_area, geometries.size),
    )


def inscribed_radius_m(geometry: Any) -> float:
    """Radius of the largest circle inside a (multi)polygon, m (0 for no area).

    The pole of inaccessibility of each polygonal part (shapely's ``polylabel``) and its distance
    to that part's boundary; the largest over the parts. Lines and points count as no area.
    """
    radius = 0.0
    for part in shapely.get_parts(geometry):
        if not isinstance(part, Polygon) or part.is_empty or part.area <= 0.0:
            continue
        min_x, min_y, max_x, max_y = part.bounds
        size = float(np.hypot(max_x - min_x, max_y - min_y))
        tolerance = max(_DEPTH_RTOL * part.area / part.length, _DEPTH_SIZE_FRACTION * size)
        # a point inside, farther than the tolerance from the edge, shows the part is not
        # thinner than the tolerance without the negative buffer
        inside = part.representative_point()
        if part.boundary.distance(inside) <= tolerance and part.buffer(-tolerance).is_empty:
            radius = max(radius, _thin_depth(part, tolerance))
            continue
        centre = polylabel(part, tolerance=tolerance)
        radius = max(radius, float(part.boundary.distance(centre)))
    return radius


def _thin_depth(part: Polygon, upper_m: float) -> float:
    """Inscribed radius of a part thinner than ``upper_m`` everywhere, m.

    The largest inward offset that leaves some of the part is its inscribed radius; it lies in
    (0, upper_m), found by bisection on negative buffers (each a GEOS call, cheap on a sliver).
    """
    low, high = 0.0, upper_m
    for _ in range(_THIN_DEPTH_STEPS):
        middle = 0.5 * (low + high)
        if part.buffer(-middle).is_empty:
            high = middle
        else:
            low = middle
    return 0.5 * (low + high)


def _footprint_part(footprint: Any) -> Polygon | MultiPolygon | None:
    if footprint is None or footprint.is_empty:
        return None
    if not footprint.is_valid:
        footprint = shapely.make_valid(footprint)
    parts = [p for p in shapely.get_parts(footprint) if isinstance(p, Polygon) and p.area > 0.0]
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


def _to_edges(
    limits: LimitsInPlane, start: np.ndarray, end: np.ndarray, areas: np.ndarray
) -> np.ndarray:
    """The distance from edges (start, end) to each listed area's edge, m."""
    return ring_distances(start, end, limits.edge_start, limits.edge_end, limits.first_edge, areas)


def check_limits(
    limits: LimitsInPlane,
    *,
    nominal_xy: ArrayLike | None = None,
    iip_xy: ArrayLike | None = None,
    footprint: Polygon | MultiPolygon | None = None,
) -> list[LimitStatus]:
    """Every area's status against one forecast given in the areas' plane.

    Parameters
    ----------
    limits : LimitsInPlane
        The areas.
    nominal_xy, iip_xy : array_like, shape (2,), optional
        The nominal impact point and the vacuum IIP in the plane, m (None or NaN: not available).
    footprint : shapely.Polygon or shapely.MultiPolygon, optional
        The footprint in the plane, m.

    Returns
    -------
    list of LimitStatus
        One per area, in the file's order.
    """
    count = len(limits.names)
    if count == 0:
        return []
    geometries = limits.geometries
    corridor = limits.is_corridor
    # the deepest violation (-inf: none) and the smallest clearance (inf: nothing to clear)
    depth = np.full(count, -np.inf)
    clearance = np.full(count, np.inf)

    area_polygon = _footprint_part(footprint)
    footprint_intersects: np.ndarray | None = None
    if area_polygon is not None:
        footprint_intersects = np.asarray(shapely.intersects(area_polygon, geometries))
        covered = np.asarray(shapely.covers(geometries, area_polygon))
        # clear of a keep-out area (disjoint) or inside a corridor: the distance to the edge
        clear = np.where(corridor, covered, ~footprint_intersects)
        if np.any(clear):
            start, end, _ = ring_edges(np.array([area_polygon], dtype=object))
            clearance[clear] = _to_edges(limits, start, end, np.flatnonzero(clear))
        for violated in np.flatnonzero(~clear):
            part = (
                shapely.difference(area_polygon, geometries[violated])
                if corridor[violated]
                else shapely.intersection(area_polygon, geometries[violated])
            )
            depth[violated] = inscribed_radius_m(part)

    inside: dict[str, np.ndarray | None] = {}
    for label, xy in (("nominal", nominal_xy), ("iip", iip_xy)):
        point = None if xy is None else np.asarray(xy, dtype=np.float64).reshape(2)
        if point is None or not np.all(np.isfinite(point)):
            inside[label] = None
            continue
        is_inside = np.asarray(shapely.intersects_xy(geometries, point[0], point[1]))
        inside[label] = is_inside
        # inside or out, a point's distance to the area or to its edge is the one to the edge
        to_edge = _to_edges(limits, point[None, :], point[None, :], np.arange(count))
        wrong = is_inside != corridor  # inside a keep-out area, or outside a corridor
        depth = np.where(wrong, np.maximum(depth, to_edge), depth)
        clearance = np.where(wrong, clearance, np.minimum(clearance, to_edge))

    def flags(values: np.ndarray | None) -> list[bool | None]:
        return [None] * count if values is None else [bool(v) for v in values.tolist()]

    statuses: list[LimitStatus] = []
    for name, kind, deepest, nearest, nominal_in, iip_in, meets in zip(
        limits.names,
        limits.kinds,
        depth.tolist(),
        clearance.tolist(),
        flags(inside["nominal"]),
        flags(inside["iip"]),
        flags(footprint_intersects),
        strict=True,
    ):
        margin: float | None
        if deepest > -math.inf:
            margin = -deepest + 0.0  # + 0.0: no negative zero
        elif nearest < math.inf:
            margin = nearest
        else:
            margin = None
        statuses.append(
            LimitStatus(
                name=name,
                kind=kind,
                nominal_inside=nominal_in,
                iip_inside=iip_in,
                footprint_intersects=meets,
                violated=margin is not None and margin <= 0.0,
                margin_m=margin,
            )
        )
    return statuses


@dataclass(frozen=True)
class ForecastInPlane:
    """One forecast's nominal impact, IIP and footprint mapped into a `LocalPlane`."""

    plane: LocalPlane
    nominal_xy: np.ndarray | None
    iip_xy: np.ndarray | None
    footprint: Polygon | MultiPolygon | None


def _finite_point(point_enu_m: ArrayLike | None) -> np.ndarray | None:
    if point_enu_m is None:
        return None
    point = np.asarray(point_enu_m, dtype=np.float64).ravel()
    if point.shape != (3,):
        raise ValueError(f"a world point must have 3 coordinates, got {point.shape}")
    return point if np.all(np.isfinite(point)) else None


def forecast_in_plane(
    origin: GeodeticOrigin,
    *,
    nominal_enu_m: ArrayLike | None = None,
    iip_enu_m: ArrayLike | None = None,
    footprint_enu: Polygon | MultiPolygon | None = None,
    ground_up_m: float = 0.0,
    plane: LocalPlane | None = None,
    ground_height_m: float | None = None,
) -> ForecastInPlane:
    """Map a forecast from the world frame into a plane centred on it.

    Parameters
    ----------
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.
    nominal_enu_m, iip_enu_m : array_like, shape (3,), optional
        The nominal impact and the vacuum IIP, world ENU m (None or NaN: not available).
    footprint_enu : shapely.Polygon or shapely.MultiPolygon, optional
        The footprint in the world's ENU east/north plane, m; its vertices are taken at world
        z = ``ground_up_m``, as the GeoJSON output places them.
    ground_up_m : float
        World z of the ground plane, m (flat Earth).
    ground_height_m : float, optional
        Round Earth: the ground's ellipsoidal height, m, where the footprint's vertices lie
        instead (`tumble_ros.forecast.geodesy.ground_up_m`).
    plane : LocalPlane, optional
        The plane to use; by default centred at the IIP, else the nominal impact, else the
        footprint's centroid, else the origin.
    """
    nominal = _finite_point(nominal_enu_m)
    iip = _finite_point(iip_enu_m)
    footprint = _footprint_part(footprint_enu)
    if plane is None:
        centre = iip if iip is not None else nominal
        if centre is None and footprint is not None:
            c = footprint.centroid
            centre = np.array([c.x, c.y, ground_up_m])
        if centre is None:
            plane = LocalPlane(origin.latitude_deg, origin.longitude_deg)
        else:
            plane = LocalPlane.about_world_point(centre, origin)

    def to_plane(xy: np.ndarray) -> np.ndarray:
        up = np.full(xy.shape[0], float(ground_up_m))
        if ground_height_m is not None:
            up = ground_up_m_of(xy[:, 0], xy[:, 1], origin, ground_height_m)
        return plane.from_world(np.column_stack([xy[:, 0], xy[:, 1], up]), origin)

    mapped = None if footprint is None else _footprint_part(shapely.transform(footprint, to_plane))
    return ForecastInPlane(
        plane=plane,
        nominal_xy=None if nominal is None else plane.from_world(nominal[None, :], origin)[0],
        iip_xy=None if iip is None else plane.from_world(iip[None, :], origin)[0],
        footprint=mapped,
    )


def evaluate_limits(
    limits: LimitSet | None,
    origin: GeodeticOrigin,
    *,
    nominal_enu_m: ArrayLike | None = None,
    iip_enu_m: ArrayLike | None = None,
    footprint_enu: Polygon | MultiPolygon | None = None,
    ground_up_m: float = 0.0,
    ground_height_m: float | None = None,
) -> list[LimitStatus]:
    """Every area's status against one forecast given in the world frame.

    The command line's entry point: ``[]`` without limits. Without ``footprint_enu`` (no
    ensemble) only the nominal impact and the IIP count and ``footprint_intersects`` is None.
    See `forecast_in_plane` for the parameters and `check_limits` for the result.
    """
    if limits is None or len(limits) == 0:
        return []
    forecast = forecast_in_plane(
        origin,
        nominal_enu_m=nominal_enu_m,
        iip_enu_m=iip_enu_m,
        footprint_enu=footprint_enu,
        ground_up_m=ground_up_m,
        ground_height_m=ground_height_m,
    )
    return check_limits(
        limits_in_plane(limits, forecast.plane),
        nominal_xy=forecast.nominal_xy,
        iip_xy=forecast.iip_xy,
        footprint=forecast.footprint,
    )


def _rounded_rings(polygon: Polygon) -> list[list[list[float]]]:
    return [
        np.round(np.asarray(ring.coords)[:, :2], _DEGREE_DECIMALS).tolist()
        for ring in (polygon.exterior, *polygon.interiors)
    ]


def limit_features(
    limits: LimitSet,
    statuses: Sequence[LimitStatus] | None = None,
    times_to_violation_s: Sequence[float | None] | None = None,
    warning_s: float = 10.0,
) -> list[dict[str, Any]]:
    """The areas as GeoJSON features coloured by state, for the footprint GeoJSON and maps.

    Each feature has the properties ``kind: "limit"``, ``name``, ``limit_kind``, ``state``
    (``clear``, ``warning``, ``violation``), ``margin_m`` and ``time_to_violation_s`` (null when
    unknown), and the simplestyle ``stroke``, ``fill`` and ``fill-opacity``. Positions are
    [longitude, latitude] rounded to 1e-8 deg, rings oriented as RFC 7946 3.1.6 asks.

    Parameters
    ----------
    limits : LimitSet
        The areas.
    statuses : sequence of LimitStatus, optional
        Their statuses (`check_limits`), in the same order; without them every area is clear.
    times_to_violation_s : sequence of float or None, optional
        Their times to violation, s (``tumble_ros.forecast.alarm``).
    warning_s : float
        Below this time to violation an area is in ``warning``, s.
    """
    features: list[dict[str, Any]] = []
    for j, area in enumerate(limits.areas):
        status = None if statuses is None else statuses[j]
        time_s = None if times_to_violation_s is None else times_to_violation_s[j]
        state = area_state(status is not None and status.violated, time_s, warning_s)
        geometry = area.geometry_lonlat
        if isinstance(geometry, Polygon):
            shape: dict[str, Any] = {"type": "Polygon", "coordinates": _rounded_rings(geometry)}
        else:
            shape = {
                "type": "MultiPolygon",
                "coordinates": [_rounded_rings(part) for part in geometry.geoms],
            }
        margin = None if status is None else status.as_dict()["margin_m"]
        features.append(
            {
                "type": "Feature",
                "geometry": shape,
                "properties": {
                    "kind": "limit",
                    "name": area.name,
                    "limit_kind": area.kind,
                    "state": state,
                    "margin_m": margin,
                    "time_to_violation_s": None if time_s is None else round(time_s, 3),
                    "stroke": STATE_COLOURS[state],
                    "fill": STATE_COLOURS[state],
                    "fill-opacity": FILL_OPACITY,
                },
            }
        )
    return features


def combine_statuses(
    first: Sequence[LimitStatus], second: Sequence[LimitStatus]
) -> list[LimitStatus]:
    """Each area's status against everything two evaluations looked at between them.

    The node evaluates the footprint and the nominal impact at each refresh of the footprint, and
    the vacuum IIP at the IIP's own rate; this is the status against all three. The margin over
    several violators is the smaller of their margins whatever each one's sign (clear: the
    smallest distance; violated: minus the largest depth, and a violation beats any clearance),
    so the combined margin is the smaller of the two (None counts as nothing that can violate);
    the flags are taken from the evaluation that has them (the first's when both do).

    Parameters
    ----------
    first, second : sequence of LimitStatus
        Statuses of the same areas in the same order (`check_limits` of one limit set).

    Raises
    ------
    ValueError
        If the two do not list the same areas.
    """
    if [s.name for s in first] != [s.name for s in second]:
        raise ValueError(
            "statuses of different limit sets: "
            f"{[s.name for s in first]} and {[s.name for s in second]}"
        )
    combined = []
    for a, b in zip(first, second, strict=True):
        margins = [m for m in (a.margin_m, b.margin_m) if m is not None]
        margin = min(margins) if margins else None
        combined.append(
            LimitStatus(
                name=a.name,
                kind=a.kind,
                nominal_inside=a.nominal_inside
                if a.nominal_inside is not None
                else b.nominal_inside,
                iip_inside=a.iip_inside if a.iip_inside is not None else b.iip_inside,
                footprint_intersects=a.footprint_intersects
                if a.footprint_intersects is not None
                else b.footprint_intersects,
                violated=margin is not None and margin <= 0.0,
                margin_m=margin,
            )
        )
    return combined


__all__ = [
    "CLEAR",
    "CORRIDOR",
    "FILL_OPACITY",
    "KEEP_OUT",
    "LIMIT_KINDS",
    "STATE_COLOURS",
    "VIOLATION",
    "WARNING",
    "AreaState",
    "ForecastInPlane",
    "LimitArea",
    "LimitKind",
    "LimitSet",
    "LimitStatus",
    "LimitsError",
    "LimitsInPlane",
    "area_state",
    "check_limits",
    "combine_statuses",
    "evaluate_limits",
    "forecast_in_plane",
    "inscribed_radius_m",
    "limit_features",
    "limits_from_geojson",
    "limits_from_parameters",
    "limits_in_plane",
    "load_limits",
]
