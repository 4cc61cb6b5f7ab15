"""The live picture's messages: the IIPs, footprint polygon, GeoJSON text, and the RViz markers.

``debris/markers`` is latched (keep last 1), so each MarkerArray published must be the whole
picture for a console that joins late: :class:`MarkerBoard` keeps the termination's markers
(impact points, fall path, summary: :func:`tumble_ros.node.conversions.markers_msg`), the live
ones (footprint, vacuum IIP, drag-aware IIP: :func:`live_markers`) and the limit areas coloured
by their alarm state (:func:`limit_markers`), and publishes all of them whenever one changes.
Every marker has a namespace of its own and id 0, so an update replaces it in RViz/Foxglove.

Stamps: the IIPs, the footprint and their markers carry the instant of the state they were
computed for (the predicted impact times are in the GeoJSON's properties). A refresh arrives
here as the footprint worker process's :class:`~tumble_ros.node.footprint_process.LiveUpdate`;
the vacuum IIP of the node's own ticks as a :class:`~tumble_ros.node.live_decisions.StateIip`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence

import numpy as np
from builtin_interfaces.msg import Duration as DurationMsg
from geometry_msgs.msg import Point, Point32, PointStamped, PolygonStamped
from shapely.geometry import MultiPolygon
from std_msgs.msg import ColorRGBA, Header, String
from visualization_msgs.msg import Marker, MarkerArray

from tumble_ros.forecast.geodesy import GeodeticOrigin, geodetic_to_enu
from tumble_ros.forecast.limits import STATE_COLOURS, LimitSet
from tumble_ros.forecast.planar_state import FloatArray
from tumble_ros.node import conversions
from tumble_ros.node.footprint_process import LiveUpdate
from tumble_ros.node.live_decisions import StateIip

MARKER_NS_FOOTPRINT = "footprint"
MARKER_NS_IIP = "iip"
MARKER_NS_IIP_DRAG = "iip_drag"
#: One LINE_LIST per alarm state, holding the edges of every area in that state.
MARKER_NS_LIMITS = {state: f"limits_{state}" for state in STATE_COLOURS}
MARKER_ID = conversions.MARKER_ID

_FOOTPRINT_WIDTH_M = 25.0
_IIP_SPHERE_M = 150.0
_LIMIT_WIDTH_M = 200.0
_YELLOW = ColorRGBA(r=1.0, g=0.9, b=0.1, a=1.0)
_MAGENTA = ColorRGBA(r=0.9, g=0.1, b=0.9, a=0.9)
_ORANGE = ColorRGBA(r=1.0, g=0.55, b=0.0, a=0.9)


def _colour(hex_rgb: str) -> ColorRGBA:
    value = int(hex_rgb.lstrip("#"), 16)
    return ColorRGBA(
        r=((value >> 16) & 255) / 255.0,
        g=((value >> 8) & 255) / 255.0,
        b=(value & 255) / 255.0,
        a=1.0,
    )


def update_header(update: LiveUpdate, frame_id: str) -> Header:
    """The header of a refresh's messages: the state's instant, the world frame."""
    stamp_ns = round(update.stamp_s * 1e9)
    return Header(stamp=conversions.nanoseconds_to_time(stamp_ns), frame_id=frame_id)


def _point_stamped(point: FloatArray, header: Header) -> PointStamped:
    return PointStamped(
        header=header, point=Point(x=float(point[0]), y=float(point[1]), z=float(point[2]))
    )


def iip_msg(iip: StateIip, frame_id: str) -> PointStamped | None:
    """``debris/iip``: the vacuum IIP of a state, stamped with the state's instant; None
    without an impact (orbit, escape)."""
    point = iip.enu_m
    if point is None:
        return None
    stamp = conversions.nanoseconds_to_time(round(iip.stamp_s * 1e9))
    return _point_stamped(point, Header(stamp=stamp, frame_id=frame_id))


def iip_drag_msg(update: LiveUpdate, header: Header) -> PointStamped | None:
    """``debris/iip_drag``: the nominal body's impact point (member 0 of the refresh's
    ensemble) for the refresh's state, or None."""
    point = update.iip_drag_enu_m
    return None if point is None else _point_stamped(point, header)


def footprint_msg(update: LiveUpdate, header: Header) -> PolygonStamped:
    """``debris/footprint``: the outline of the rolling footprint at ground level.

    The outline is `footprint_outline` (exterior, or convex hull of separate parts); without a
    footprint the polygon has no points. ``geometry_msgs/Polygon`` closes itself: the first
    vertex is not repeated.
    """
    msg = PolygonStamped(header=header)
    z = float(update.ground_altitude_m)
    msg.polygon.points = [
        Point32(x=float(east), y=float(north), z=z) for east, north in update.outline_enu_m.tolist()
    ]
    return msg


def geojson_msg(update: LiveUpdate) -> String:
    """``debris/footprint_geojson``: the refresh's FeatureCollection."""
    return String(data=update.geojson)


def _marker(ns: str, kind: int, header: Header) -> Marker:
    marker = Marker(header=header, ns=ns, id=MARKER_ID, type=kind, action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.lifetime = DurationMsg(sec=0, nanosec=0)  # until replaced
    return marker


def _deleted(ns: str, header: Header) -> Marker:
    return Marker(header=header, ns=ns, id=MARKER_ID, action=Marker.DELETE)


def _ring_points(outline_enu_m: FloatArray, z: float) -> list[Point]:
    points = [Point(x=float(e), y=float(n), z=z) for e, n in outline_enu_m.tolist()]
    return [*points, points[0]]  # a LINE_STRIP is open: close it


def _sphere(ns: str, point: FloatArray | None, colour: ColorRGBA, header: Header) -> Marker:
    if point is None:
        return _deleted(ns, header)
    sphere = _marker(ns, Marker.SPHERE, header)
    sphere.pose.position = Point(x=float(point[0]), y=float(point[1]), z=float(point[2]))
    sphere.scale.x = sphere.scale.y = sphere.scale.z = _IIP_SPHERE_M
    sphere.color = colour
    return sphere


def live_markers(update: LiveUpdate, header: Header) -> list[Marker]:
    """The footprint's outline (closed LINE_STRIP), the vacuum IIP of the refresh's state
    (magenta SPHERE) and the drag-aware IIP (orange SPHERE); each deleted when absent."""
    markers: list[Marker] = []
    if update.outline_enu_m.shape[0] >= 3:
        line = _marker(MARKER_NS_FOOTPRINT, Marker.LINE_STRIP, header)
        line.scale.x = _FOOTPRINT_WIDTH_M
        line.color = _YELLOW
        line.points = _ring_points(update.outline_enu_m, float(update.ground_altitude_m))
        markers.append(line)
    else:
        markers.append(_deleted(MARKER_NS_FOOTPRINT, header))
    markers.append(_sphere(MARKER_NS_IIP, update.decisions.iip.enu_m, _MAGENTA, header))
    markers.append(_sphere(MARKER_NS_IIP_DRAG, update.iip_drag_enu_m, _ORANGE, header))
    return markers


def limit_rings_enu(
    limits: LimitSet, origin: GeodeticOrigin, ground_altitude_m: float
) -> list[list[FloatArray]]:
    """Each area's rings (exteriors and holes) as world ENU points on the ground, m.

    Exact ENU of the origin at the ground's ellipsoid height (a far area lies below the origin's
    tangent plane, as every ENU output of the node); edges are drawn straight between the
    file's vertices.
    """
    rings: list[list[FloatArray]] = []
    for area in limits.areas:
        geometry = area.geometry_lonlat
        polygons = list(geometry.geoms) if isinstance(geometry, MultiPolygon) else [geometry]
        area_rings = []
        for polygon in polygons:
            for ring in (polygon.exterior, *polygon.interiors):
                lonlat = np.asarray(ring.coords)[:, :2]
                east, north, up = geodetic_to_enu(
                    lonlat[:, 1], lonlat[:, 0], np.full(lonlat.shape[0], ground_altitude_m), origin
                )
                area_rings.append(np.column_stack([east, north, up]))
        rings.append(area_rings)
    return rings


def limit_markers(
    rings: Sequence[Sequence[FloatArray]], states: Sequence[str], header: Header
) -> list[Marker]:
    """The limit areas' outlines, one LINE_LIST per alarm state in its colour (green clear,
    amber warning, red violation, as the GeoJSON's); a state no area is in is deleted."""
    markers = []
    for state, ns in MARKER_NS_LIMITS.items():
        points: list[Point] = []
        for area_rings, area_state in zip(rings, states, strict=True):
            if area_state != state:
                continue
            for ring in area_rings:
                for a, b in zip(ring[:-1], ring[1:], strict=True):
                    points.append(Point(x=float(a[0]), y=float(a[1]), z=float(a[2])))
                    points.append(Point(x=float(b[0]), y=float(b[1]), z=float(b[2])))
        if not points:
            markers.append(_deleted(ns, header))
            continue
        lines = _marker(ns, Marker.LINE_LIST, header)
        lines.scale.x = _LIMIT_WIDTH_M
        lines.color = _colour(STATE_COLOURS[state])  # type: ignore[index]
        lines.points = points
        markers.append(lines)
    return markers


class MarkerBoard:
    """The whole ``debris/markers`` picture, published whole on every change; thread-safe.

    Parameters
    ----------
    publish : callable
        Publishes a MarkerArray; called under the board's lock, so that the last one published
        (the latched one) is the newest picture.
    """

    def __init__(self, publish: Callable[[MarkerArray], None]) -> None:
        self._publish = publish
        self._lock = threading.Lock()
        self._termination: list[Marker] = []
        self._live: list[Marker] = []
        self._limits: list[Marker] = []

    def _publish_all(self) -> None:
        self._publish(MarkerArray(markers=[*self._termination, *self._live, *self._limits]))

    def show_termination(self, markers: Sequence[Marker]) -> None:
        """Replace the termination's markers (impact points, fall path, summary) and publish."""
        with self._lock:
            self._termination = list(markers)
            self._publish_all()

    def show_live(self, markers: Sequence[Marker]) -> None:
        """Replace the live markers (footprint, IIPs) and publish."""
        with self._lock:
            self._live = list(markers)
            self._publish_all()

    def show_limits(self, markers: Sequence[Marker]) -> None:
        """Replace the limit areas' markers and publish."""
        with self._lock:
            self._limits = list(markers)
            self._publish_all()
