"""Messages to core objects and back: the only place that knows both.

Incoming: stamps, ``geometry_msgs/PoseStamped`` and ``TwistStamped`` to the samples of
:mod:`tumble_ros.forecast.state_history`. Outgoing: a
:class:`~tumble_ros.forecast.termination.TerminationForecast` to the messages of the interface
contract (impact point, impact points, fall path, WGS-84 fix, RViz markers), the audit record to
``std_msgs/String`` and the node's health to ``diagnostic_msgs/DiagnosticArray``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Point,
    PointStamped,
    Pose,
    PoseArray,
    PoseStamped,
    Quaternion,
    TwistStamped,
)
from nav_msgs.msg import Path
from sensor_msgs.msg import NavSatFix, NavSatStatus
from std_msgs.msg import ColorRGBA, Header, String
from visualization_msgs.msg import Marker, MarkerArray

from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_covariance_to_navsat
from tumble_ros.forecast.planar_state import StateError
from tumble_ros.forecast.state_history import PoseSample, TwistSample
from tumble_ros.forecast.termination import FallPath, TerminationForecast
from tumble_ros.forecast.termination_record import record_json

_NS_PER_S = 1_000_000_000

#: Marker namespaces; each holds one marker of id 0, replaced on every update. The footprint and
#: the IIP of a later issue get their own namespaces beside these.
MARKER_NS_IMPACTS = "impact_points"
MARKER_NS_PATH = "fall_path"
MARKER_NS_SUMMARY = "summary"
MARKER_ID = 0

_IMPACT_SPHERE_M = 60.0  # diameter of the impact sphere markers
_PATH_WIDTH_M = 8.0
_TEXT_HEIGHT_M = 80.0
_TEXT_RISE_M = 250.0  # the summary floats this far above the impact point
_RED = ColorRGBA(r=1.0, g=0.15, b=0.1, a=0.9)
_ORANGE = ColorRGBA(r=1.0, g=0.6, b=0.0, a=0.9)
_WHITE = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)


# --------------------------------------------------------------------------------------------
# Time
# --------------------------------------------------------------------------------------------


def time_to_nanoseconds(stamp: TimeMsg) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def time_to_seconds(stamp: TimeMsg) -> float:
    """A ``builtin_interfaces/Time`` as float seconds (sub-microsecond precision today)."""
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9


def nanoseconds_to_seconds(nanoseconds: int) -> float:
    """Integer nanoseconds as float seconds, rounded exactly as `time_to_seconds` rounds."""
    sec, nanosec = divmod(int(nanoseconds), _NS_PER_S)
    return sec + nanosec * 1e-9


def nanoseconds_to_time(nanoseconds: int) -> TimeMsg:
    """Integer nanoseconds as a ``builtin_interfaces/Time`` (negative times clamp to zero)."""
    nanoseconds = max(0, int(nanoseconds))
    sec, nanosec = divmod(nanoseconds, _NS_PER_S)
    return TimeMsg(sec=sec, nanosec=nanosec)


# --------------------------------------------------------------------------------------------
# Incoming state
# --------------------------------------------------------------------------------------------


def sample_stamp_s(stamp: TimeMsg) -> float:
    """The stamp of an incoming state sample, s.

    Raises
    ------
    StateError
        If the stamp is zero (``header.stamp`` left unset) or negative: no instant to put the
        sample at, and a stamp that far from the others would only push them out.
    """
    if stamp.sec < 0:
        raise StateError(f"header.stamp is negative ({stamp.sec} s {stamp.nanosec} ns)")
    if stamp.sec == 0 and stamp.nanosec == 0:
        raise StateError("header.stamp is zero (unset)")
    return time_to_seconds(stamp)


def pose_sample(msg: PoseStamped) -> PoseSample:
    """The pose of a ``PoseStamped`` (frame checked by the caller).

    Raises
    ------
    StateError
        If a value is not finite, the quaternion is zero (or too large to normalise), or the
        stamp is zero or negative.
    """
    p, q = msg.pose.position, msg.pose.orientation
    return PoseSample(
        stamp_s=sample_stamp_s(msg.header.stamp),
        position_m=np.array([p.x, p.y, p.z]),
        orientation_xyzw=np.array([q.x, q.y, q.z, q.w]),
    )


def twist_sample(msg: TwistStamped, in_body_frame: bool) -> TwistSample:
    """The twist of a ``TwistStamped``, world or body frame as the caller decided from its frame.

    Raises
    ------
    StateError
        If a value is not finite, or the stamp is zero or negative.
    """
    v, w = msg.twist.linear, msg.twist.angular
    return TwistSample(
        stamp_s=sample_stamp_s(msg.header.stamp),
        linear_m_s=np.array([v.x, v.y, v.z]),
        angular_rad_s=np.array([w.x, w.y, w.z]),
        in_body_frame=in_body_frame,
    )


# --------------------------------------------------------------------------------------------
# Outgoing forecast
# --------------------------------------------------------------------------------------------


def _point(xyz: Sequence[float] | np.ndarray) -> Point:
    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def _quaternion(xyzw: Sequence[float] | np.ndarray | None) -> Quaternion:
    if xyzw is None:
        return Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    return Quaternion(x=float(xyzw[0]), y=float(xyzw[1]), z=float(xyzw[2]), w=float(xyzw[3]))


@dataclass(frozen=True)
class OutputStamps:
    """The stamps of one forecast, ns: the termination instant and the predicted impact.

    Every message of a forecast carries the termination instant in ``header.stamp``: the
    instant the forecast is for, as tf2, RViz and message filters read a stamp. The predicted
    times are data: each pose of ``debris/path``, the record's ``nominal_impact.stamp_s``.
    """

    termination_ns: int
    impact_ns: int | None

    @classmethod
    def of(cls, result: TerminationForecast, termination_ns: int) -> OutputStamps:
        fall_time = result.forecast.fall_time_s
        impact_ns = None
        if result.impact_point_m is not None and fall_time is not None:
            impact_ns = termination_ns + round(fall_time * _NS_PER_S)
        return cls(termination_ns, impact_ns)

    def header(self, frame_id: str) -> Header:
        """The header of every message of the forecast: the termination instant."""
        return Header(stamp=nanoseconds_to_time(self.termination_ns), frame_id=frame_id)


def nominal_impact_msg(
    result: TerminationForecast, stamps: OutputStamps, frame_id: str
) -> PointStamped:
    """``debris/nominal_impact``: the impact point, stamped with the termination instant."""
    assert result.impact_point_m is not None
    return PointStamped(header=stamps.header(frame_id), point=_point(result.impact_point_m))


def impact_points_msg(
    result: TerminationForecast, stamps: OutputStamps, frame_id: str
) -> PoseArray:
    """``debris/impact_points``: every member's impact point, nominal first.

    The nominal carries its attitude at impact; later members (the ensemble) identity.
    """
    poses = []
    for index, point in enumerate(result.impact_points_m):
        attitude = result.impact_attitude_xyzw if index == 0 else None
        poses.append(Pose(position=_point(point), orientation=_quaternion(attitude)))
    return PoseArray(header=stamps.header(frame_id), poses=poses)


def path_msg(path: FallPath, stamps: OutputStamps, frame_id: str) -> Path:
    """``debris/path``: the nominal fall, each pose stamped with its predicted time."""
    poses = []
    # Fields are set on default-constructed messages: about twice as fast as keyword
    # construction, which matters for a path of hundreds of poses published after the impact.
    for elapsed, position, orientation in zip(
        path.elapsed_s.tolist(),
        path.positions_m.tolist(),
        path.orientations_xyzw.tolist(),
        strict=True,
    ):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        sec, nanosec = divmod(max(0, stamps.termination_ns + round(elapsed * _NS_PER_S)), _NS_PER_S)
        pose.header.stamp.sec, pose.header.stamp.nanosec = sec, nanosec
        point = pose.pose.position
        point.x, point.y, point.z = position
        attitude = pose.pose.orientation
        attitude.x, attitude.y, attitude.z, attitude.w = orientation
        poses.append(pose)
    return Path(header=stamps.header(frame_id), poses=poses)


def impact_fix_msg(
    result: TerminationForecast, stamps: OutputStamps, frame_id: str, origin: GeodeticOrigin
) -> NavSatFix:
    """``debris/impact_fix``: the nominal impact point in WGS-84.

    The position covariance is the ensemble's spread, rotated from the world frame's axes (ENU
    at the origin) into the ENU axes at the fix, as NavSatFix defines it, m^2; without a spread
    it is unknown.
    """
    geodetic, covariance_m2 = result.impact_geodetic, result.impact_covariance_m2
    assert geodetic is not None and result.impact_point_m is not None
    fix = NavSatFix(
        header=stamps.header(frame_id),
        status=NavSatStatus(status=NavSatStatus.STATUS_FIX, service=0),
        latitude=geodetic.latitude_deg,
        longitude=geodetic.longitude_deg,
        altitude=geodetic.altitude_m,
    )
    if covariance_m2 is None:
        fix.position_covariance = [0.0] * 9
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
    else:
        fix.position_covariance = enu_covariance_to_navsat(
            covariance_m2, origin, result.impact_point_m
        )
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
    return fix


def _marker(ns: str, kind: int, header: Header) -> Marker:
    marker = Marker(header=header, ns=ns, id=MARKER_ID, type=kind, action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.lifetime = DurationMsg(sec=0, nanosec=0)  # forever: replaced by the next update
    return marker


def _deleted(ns: str, header: Header) -> Marker:
    return Marker(header=header, ns=ns, id=MARKER_ID, action=Marker.DELETE)


def markers_msg(
    result: TerminationForecast, stamps: OutputStamps, frame_id: str, summary: str
) -> MarkerArray:
    """``debris/markers``: impact spheres, the fall path and the summary text, for RViz/Foxglove.

    One marker per namespace, id 0: every update replaces the previous one; a part that does not
    exist this time (no impact, no path) is deleted.
    """
    header = stamps.header(frame_id)
    markers: list[Marker] = []
    if result.impact_points_m.shape[0] > 0:
        spheres = _marker(MARKER_NS_IMPACTS, Marker.SPHERE_LIST, header)
        spheres.scale.x = spheres.scale.y = spheres.scale.z = _IMPACT_SPHERE_M
        spheres.color = _RED
        spheres.points = [_point(p) for p in result.impact_points_m]
        markers.append(spheres)
    else:
        markers.append(_deleted(MARKER_NS_IMPACTS, header))
    if result.path is not None and result.path.positions_m.shape[0] >= 2:
        line = _marker(MARKER_NS_PATH, Marker.LINE_STRIP, header)
        line.scale.x = _PATH_WIDTH_M
        line.color = _ORANGE
        line.points = [_point(p) for p in result.path.positions_m]
        markers.append(line)
    else:
        markers.append(_deleted(MARKER_NS_PATH, header))
    text = _marker(MARKER_NS_SUMMARY, Marker.TEXT_VIEW_FACING, header)
    anchor = (
        result.impact_point_m
        if result.impact_point_m is not None
        else result.vehicle_state.position_m
    )
    text.pose.position = _point(anchor)
    text.pose.position.z += _TEXT_RISE_M
    text.scale.z = _TEXT_HEIGHT_M
    text.color = _WHITE
    text.text = summary
    markers.append(text)
    return MarkerArray(markers=markers)


def record_msg(record: Mapping[str, object]) -> String:
    """``debris/forecast``: one audit record as strict JSON."""
    return String(data=record_json(record))


def record_line_msg(line: str) -> String:
    """``debris/forecast``: one audit record already encoded (`record_json`)."""
    return String(data=line)


# --------------------------------------------------------------------------------------------
# Diagnostics
# --------------------------------------------------------------------------------------------

LEVELS = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR}


def diagnostics_msg(
    stamp: TimeMsg,
    name: str,
    level: str,
    message: str,
    values: Mapping[str, object],
    hardware_id: str = "tumble_ros",
) -> DiagnosticArray:
    """One ``DiagnosticStatus`` in a ``DiagnosticArray``; values as strings (None as "")."""
    status = DiagnosticStatus(
        level=LEVELS[level],
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[
            KeyValue(key=key, value="" if value is None else str(value))
            for key, value in values.items()
        ],
    )
    return DiagnosticArray(header=Header(stamp=stamp), status=[status])
