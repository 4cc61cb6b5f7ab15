"""What the node publishes: the forecast outputs (``debris/*``) and the audit records.

:class:`ForecastOutputs` owns the ``debris/*`` publishers, lifecycle publishers made at
``configure`` and released at ``cleanup``: silent outside ``active`` (a message handed to them
then is built and dropped, which is how the warm-up of ``configure`` runs the real conversions
without publishing). It publishes a termination's outputs in their order (the nominal impact
first, then the ensemble's impact points and fix, the path, the markers) and the live picture
of a footprint refresh (IIP, footprint, GeoJSON, markers). A new output is one publisher here
and its conversion (:mod:`tumble_ros.node.conversions`, :mod:`tumble_ros.node.markers`). With a
console (:class:`~tumble_ros.node.console_sink.ConsoleSink`), what went out while active is then
handed to it, which only enqueues: the ROS messages first, the console after.

:class:`RecordOutputs` takes every termination's record: the durable audit file
(:mod:`tumble_ros.forecast.audit_log`, written and fsynced on its own thread), then
``debris/forecast`` (an ordinary publisher, live in every state), published by that thread once
the file holds the record, and handed to the console (when there is one) at the same moment. It
is made at construction, before the first termination can arrive, and lives as long as the node.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from geometry_msgs.msg import PointStamped, PolygonStamped, PoseArray
from nav_msgs.msg import Path as PathMsg
from rclpy.lifecycle import LifecycleNode
from sensor_msgs.msg import NavSatFix
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from tumble_ros.forecast.audit_log import AuditLog, AuditLogError, AuditWriter
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.termination import TerminationForecast
from tumble_ros.forecast.termination_record import record_json
from tumble_ros.node import conversions
from tumble_ros.node.console_sink import ConsoleSink
from tumble_ros.node.footprint_process import LiveUpdate
from tumble_ros.node.markers import (
    MarkerBoard,
    footprint_msg,
    geojson_msg,
    iip_msg,
    live_markers,
    update_header,
)
from tumble_ros.node.qos import AUDIT_QOS, LATCHED_QOS
from tumble_ros.parameters import ParameterValue, number

#: ``audit.path`` that means the default file under the ROS log directory.
AUDIT_AUTO = "auto"
#: Where ``auto`` puts the file, under the ROS log directory.
AUDIT_DEFAULT_NAME = Path("tumble_ros") / "audit.jsonl"


def ros_log_directory() -> Path:
    """The ROS log directory: ``ROS_LOG_DIR``, else ``ROS_HOME/log``, else ``~/.ros/log`` (the
    order rcl uses)."""
    if os.environ.get("ROS_LOG_DIR"):
        return Path(os.environ["ROS_LOG_DIR"]).expanduser()
    if os.environ.get("ROS_HOME"):
        return Path(os.environ["ROS_HOME"]).expanduser() / "log"
    return Path.home() / ".ros" / "log"


def audit_file(path: str) -> Path | None:
    """The file of ``audit.path``: None when empty (no file), the default one for ``auto``."""
    if not path:
        return None
    if path == AUDIT_AUTO:
        return ros_log_directory() / AUDIT_DEFAULT_NAME
    return Path(path).expanduser()


class ForecastOutputs:
    """The ``debris/*`` lifecycle publishers of a configured node.

    Parameters
    ----------
    node : LifecycleNode
        The node; its ``on_activate``/``on_deactivate`` enable and disable the publishers.
    console : ConsoleSink, optional
        The Foxglove console, handed what was published while active.
    """

    def __init__(self, node: LifecycleNode, console: ConsoleSink | None = None) -> None:
        self._node = node
        self._console = console

        def publisher(msg_type: type, topic: str) -> Any:
            return node.create_lifecycle_publisher(msg_type, topic, LATCHED_QOS)

        self._nominal_impact = publisher(PointStamped, "debris/nominal_impact")
        self._impact_points = publisher(PoseArray, "debris/impact_points")
        self._path = publisher(PathMsg, "debris/path")
        self._impact_fix = publisher(NavSatFix, "debris/impact_fix")
        self._markers = publisher(MarkerArray, "debris/markers")
        self._iip = publisher(PointStamped, "debris/iip")
        self._footprint = publisher(PolygonStamped, "debris/footprint")
        self._footprint_geojson = publisher(String, "debris/footprint_geojson")
        self._publishers = [
            self._nominal_impact,
            self._impact_points,
            self._path,
            self._impact_fix,
            self._markers,
            self._iip,
            self._footprint,
            self._footprint_geojson,
        ]
        self._board = MarkerBoard(self._markers.publish)

    @property
    def active(self) -> bool:
        """Whether the publishers publish (the node is active)."""
        return bool(self._nominal_impact.is_activated)

    def forget_pictures(self) -> None:
        """Start the marker picture afresh (after the warm-up's pass)."""
        self._board = MarkerBoard(self._markers.publish)

    def nominal_impact(
        self, result: TerminationForecast, stamps: conversions.OutputStamps, frame: str
    ) -> None:
        """``debris/nominal_impact``: first, before the ensemble."""
        self._nominal_impact.publish(conversions.nominal_impact_msg(result, stamps, frame))

    def forecast(
        self,
        result: TerminationForecast,
        stamps: conversions.OutputStamps,
        frame: str,
        summary: str,
        origin: GeodeticOrigin,
    ) -> None:
        """What follows the nominal impact point: the ensemble's, then path and markers."""
        if result.impact_point_m is not None:
            self._impact_points.publish(conversions.impact_points_msg(result, stamps, frame))
            if result.impact_geodetic is not None:
                self._impact_fix.publish(conversions.impact_fix_msg(result, stamps, frame, origin))
        if result.path is not None:
            self._path.publish(conversions.path_msg(result.path, stamps, frame))
        markers = conversions.markers_msg(result, stamps, frame, summary)
        self._board.show_termination(markers.markers)
        if self._console is not None and self.active:
            self._console.forecast(result)

    def live(self, update: LiveUpdate, frame: str, pause: Callable[[], object]) -> None:
        """One footprint refresh: IIP, footprint, GeoJSON, then the markers.

        ``pause()`` is called before the markers, the longest conversion, so that a
        termination received meanwhile goes first.
        """
        header = update_header(update, frame)
        iip = iip_msg(update, header)
        if iip is not None:
            self._iip.publish(iip)
        self._footprint.publish(footprint_msg(update, header))
        self._footprint_geojson.publish(geojson_msg(update))
        pause()
        self._board.show_live(live_markers(update, header))
        if self._console is not None and self.active:
            self._console.live(update)

    def destroy(self) -> None:
        """Release the publishers (``cleanup``)."""
        for publisher in self._publishers:
            self._node.destroy_lifecycle_publisher(publisher)
        self._publishers = []


class RecordOutputs:
    """Every termination's record: on ``debris/forecast`` and in the audit file.

    Parameters
    ----------
    node : LifecycleNode
        The node (the ordinary publisher of ``debris/forecast``).
    on_audit_error : callable
        ``on_audit_error(seq, reason)``: a record the file did not take (health, log).
    """

    def __init__(self, node: LifecycleNode, on_audit_error: Callable[[int | None, str], None]):
        self._publisher = node.create_publisher(String, "debris/forecast", AUDIT_QOS)
        self._on_audit_error = on_audit_error
        self._lock = threading.Lock()
        self._writer: AuditWriter | None = None
        self._settings: tuple[str, int, int] | None = None
        self.problem = ""
        #: The Foxglove console of the configuration, handed each record as it is published.
        self.console: ConsoleSink | None = None

    # -- the audit file ------------------------------------------------------------------
    def open(self, values: Mapping[str, ParameterValue]) -> str | None:
        """Open (or keep, or switch to) the audit file of ``audit.*``.

        Returns
        -------
        str or None
            What to log about it: the file opened and the seq it continues, a damaged tail kept
            aside; None when nothing changed.

        Raises
        ------
        AuditLogError
            If the file cannot be opened (the previous one, if any, is kept).
        """
        settings = (
            str(values["audit.path"]),
            int(number(values, "audit.max_bytes")),
            int(number(values, "audit.keep")),
        )
        with self._lock:
            if settings == self._settings:
                return None
            path = audit_file(settings[0])
            writer = None
            if path is not None:
                log = AuditLog(path, max_bytes=settings[1], keep=settings[2])
                writer = AuditWriter(log, self._on_audit_error)
            previous, self._writer, self._settings = self._writer, writer, settings
        if previous is not None:
            previous.close()
        self.problem = ""
        if writer is None:
            return "audit file off (audit.path is empty): records go to debris/forecast only"
        recovered = writer.log.recovered
        text = f"audit file {writer.log.path}: continuing after seq {recovered.last_seq}"
        if recovered.corrupt_bytes:
            text += (
                f"; its last {recovered.corrupt_bytes} bytes were not a whole record (a write cut "
                f"short): kept aside in {recovered.corrupt_path}"
            )
        return text

    def fail_open(self, reason: str) -> None:
        """Say why the file of ``audit.*`` is not open (diagnostics)."""
        self.problem = reason

    @property
    def last_seq(self) -> int:
        """The largest seq the audit file holds (0 without a file)."""
        writer = self._writer
        return 0 if writer is None else writer.log.last_seq

    def status(self) -> dict[str, object]:
        writer = self._writer
        return {
            "audit_path": "" if writer is None else str(writer.log.path),
            "audit_records_written": 0 if writer is None else writer.written,
            "audit_records_failed": 0 if writer is None else writer.failed,
            "audit_problem": self.problem,
        }

    # -- records -------------------------------------------------------------------------
    def record(self, record: Mapping[str, object]) -> None:
        """Append a record to the audit file, then publish it; returns at once.

        The writer's thread publishes it once the file holds it (or has failed to take it, which
        is reported), so that the topic never shows a record the file may not have.
        """
        line = record_json(record)
        number = record.get("seq")
        seq = number if isinstance(number, int) else None
        message = conversions.record_line_msg(line)
        console = self.console

        def publish() -> None:
            self._publisher.publish(message)
            if console is not None:
                console.record(record)

        writer = self._writer
        if writer is not None and writer.submit(line, seq, publish):
            return
        if writer is not None:
            self._on_audit_error(seq, "audit file closed")
        publish()

    def close(self, timeout_s: float) -> bool:
        """Write what is queued to the file and release it."""
        with self._lock:
            writer, self._writer = self._writer, None
            self._settings = None
        return True if writer is None else writer.close(timeout_s)


__all__ = ["AuditLogError", "ForecastOutputs", "RecordOutputs", "audit_file", "ros_log_directory"]
