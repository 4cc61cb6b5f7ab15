"""The Foxglove console in the node: what the node publishes, mirrored to a WebSocket console.

:class:`ConsoleSink` holds the :class:`~tumble_ros.console.server.ConsoleServer` of
``console.port`` and ``console.host`` from ``configure`` to ``cleanup`` (none when the port is
0). The node's outputs hand it the objects they have just published (:mod:`tumble_ros.node.
outputs`): a termination's forecast, each footprint refresh, each record once the audit file
holds it, and the vacuum IIP, the alarm and the risk as they go out (`ConsoleSink.vacuum_iip`,
`ConsoleSink.alarm`, `ConsoleSink.risk`). The sink picks out plain numbers and arrays and enqueues them on the console; the
console's own thread builds, serialises and sends the Foxglove messages. So the termination
path only enqueues, after its ROS messages are out, and a slow or vanished client costs the
node nothing (the console drops its oldest messages).

The channels (:mod:`tumble_ros.console.schemas`), from the node's outputs:

- ``/debris/footprint`` (foxglove.GeoJSON): each refresh's footprint GeoJSON with its IIP and
  impact points, the vacuum IIP, and the limits (``limits.geojson``) coloured by the alarm;
- ``/debris/iip`` (foxglove.LocationFix): the IIP of ``debris/iip``, at its rate;
- ``/debris/nominal_impact`` (foxglove.LocationFix): the last termination's nominal impact, with
  the ensemble's covariance, stamped with the predicted impact time;
- ``/vehicle/location`` (foxglove.LocationFix): the vehicle from its state, at
  `VEHICLE_RATE_HZ` of the node's clock while the node is active;
- ``/debris/scene`` (foxglove.SceneUpdate): the nominal fall path and the impact points of the
  last termination, the footprint's outline, the vehicle;
- ``/debris/forecast``, ``/debris/alarm``, ``/debris/risk`` (JSON): the records, the alarm and
  the risk, as on the ROS topics.

A console that cannot listen (the port taken: 8765 is also foxglove_bridge's default) is a
WARN in the diagnostics and a log line; the node forecasts as ever. No work here is on the
executor's state or termination callbacks.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from tumble_ros.console.server import ConsoleError, ConsoleServer
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.gnss_readings import world_to_geodetic
from tumble_ros.forecast.limits import LimitSet, limit_features
from tumble_ros.forecast.planar_state import StateError
from tumble_ros.forecast.state_history import StateAtInstant, StateUnavailableError
from tumble_ros.forecast.termination import TerminationForecast
from tumble_ros.node.footprint_process import LiveUpdate
from tumble_ros.parameters import ParameterValue

#: Rate of ``/vehicle/location`` and the scene's vehicle, Hz of the node's clock: smooth on the
#: map, and a few microseconds of the node's time per second.
VEHICLE_RATE_HZ = 5.0


def limits_document(limits: LimitSet | None) -> dict[str, Any] | None:
    """The limits as the console's map takes them: a FeatureCollection whose features have
    ``name`` and ``kind`` (``keep_out``, ``corridor``); None without limits."""
    if limits is None:
        return None
    features = []
    for feature in limit_features(limits):
        properties = feature["properties"]
        features.append(
            {
                "type": "Feature",
                "geometry": feature["geometry"],
                "properties": {"name": properties["name"], "kind": properties["limit_kind"]},
            }
        )
    return {"type": "FeatureCollection", "features": features}


class ConsoleSink:
    """The node's outputs, mirrored to a Foxglove console (see the module docstring).

    Parameters
    ----------
    server : ConsoleServer
        The console, started.
    origin : GeodeticOrigin
        The world frame's origin (world positions to WGS-84).
    limits : LimitSet, optional
        The limit areas, drawn on the map.
    """

    def __init__(
        self,
        server: ConsoleServer,
        origin: GeodeticOrigin,
        limits: LimitSet | None = None,
    ) -> None:
        self.server = server
        self._origin = origin
        self._limits = limits_document(limits)
        self._alarm: Mapping[str, Any] | None = None
        self._vacuum_iip: tuple[float, float, float] | None = None
        self._timer: Any = None
        self._node: Any = None

    @classmethod
    def open(
        cls,
        values: Mapping[str, ParameterValue],
        origin: GeodeticOrigin,
        limits: LimitSet | None = None,
    ) -> tuple[ConsoleSink | None, str | None]:
        """The console of ``console.*``, listening: (sink, None); (None, None) when
        ``console.port`` is 0; (None, why) when it cannot listen."""
        server = ConsoleServer.from_parameters(values)
        if server is None:
            return None, None
        try:
            server.start()
        except ConsoleError as exc:
            return None, str(exc)
        return cls(server, origin, limits), None

    @property
    def url(self) -> str:
        """Where a client connects (``ws://host:port``)."""
        return f"ws://{self.server.host}:{self.server.port}"

    # -- the vehicle, from its state -------------------------------------------------------
    def follow(
        self,
        node: Any,
        lookup: Callable[[float], StateAtInstant],
        guard: Any,
        callback_group: Any,
        active: Callable[[], bool],
    ) -> None:
        """Publish the vehicle's position at `VEHICLE_RATE_HZ` of ``node``'s clock, while
        ``active()`` (the node is active), from ``lookup(now_s)`` (the state history)."""

        def tick() -> None:
            if not active():
                return
            now_s = node.get_clock().now().nanoseconds * 1e-9
            try:
                state = lookup(now_s).state
            except (StateUnavailableError, StateError):
                return  # no fresh state: the vehicle stays where the console last showed it
            self.vehicle(np.asarray(state.position_m), state.stamp_s)

        self._node = node
        self._timer = node.create_timer(
            1.0 / VEHICLE_RATE_HZ,
            guard.timer("console_vehicle", tick),
            callback_group=callback_group,
        )

    def vehicle(self, position_m: np.ndarray, stamp_s: float) -> None:
        """``/vehicle/location`` and the scene's vehicle: a world position (m) at ``stamp_s``."""
        latitude, longitude, height = world_to_geodetic(position_m, self._origin)
        self.server.publish_vehicle(latitude, longitude, height, stamp_s)
        self.server.publish_scene(stamp_s, vehicle_enu=position_m)

    # -- what the node published -----------------------------------------------------------
    def forecast(self, result: TerminationForecast) -> None:
        """A termination's outputs: the nominal impact with the ensemble's covariance, the fall
        path and the impact points."""
        geodetic, point = result.impact_geodetic, result.impact_point_m
        if geodetic is None or point is None:
            return
        stamp_s = result.impact_stamp_s if result.impact_stamp_s is not None else result.stamp_s
        self.server.publish_nominal_impact(
            geodetic.latitude_deg,
            geodetic.longitude_deg,
            geodetic.altitude_m,
            stamp_s,
            result.impact_covariance_m2,
        )
        path = result.path
        self.server.publish_scene(
            result.stamp_s,
            fall_path_enu=np.empty((0, 3)) if path is None else path.positions_m,
            impact_points_enu=result.impact_points_m,
        )

    def live(self, update: LiveUpdate) -> None:
        """A footprint refresh: the map's GeoJSON, the IIP and the footprint's outline."""
        self.server.publish_footprint(
            update.geojson, vacuum_iip=self._vacuum_iip, limits=self._limits, alarm=self._alarm
        )
        if update.iip_enu_m is not None:
            latitude, longitude, height = world_to_geodetic(update.iip_enu_m, self._origin)
            self.server.publish_iip(latitude, longitude, height, update.stamp_s)
        self.server.publish_scene(
            update.stamp_s,
            footprint_outline_en=update.outline_enu_m,
            ground_z_m=update.ground_altitude_m,
        )

    def vacuum_iip(self, iip_enu_m: np.ndarray, stamp_s: float) -> None:
        """``/debris/iip``: the vacuum IIP of the state at ``stamp_s`` (world ENU, m), as
        ``debris/iip`` published it; the next footprint's map carries it too."""
        latitude, longitude, height = world_to_geodetic(iip_enu_m, self._origin)
        self._vacuum_iip = (latitude, longitude, height)
        self.server.publish_iip(latitude, longitude, height, stamp_s)

    def alarm(self, message: Mapping[str, Any]) -> None:
        """``/debris/alarm``: the alarm's JSON, as ``debris/alarm`` published it (handed over);
        the next footprint's map colours the limits by its entries."""
        self._alarm = message
        self.server.publish_alarm(message)

    def risk(self, message: Mapping[str, Any]) -> None:
        """``/debris/risk``: the casualty expectation's JSON, as ``debris/risk`` published it
        (handed over)."""
        self.server.publish_risk(message)

    def record(self, record: Mapping[str, Any]) -> None:
        """``/debris/forecast``: a record, as ``debris/forecast`` published it (handed over)."""
        self.server.publish_forecast(record)

    # -- the node's status -----------------------------------------------------------------
    def status(self) -> dict[str, object]:
        """The console's part of the diagnostics."""
        stats = self.server.stats()
        return {
            "console_url": self.url,
            "console_subscriptions": stats.subscriptions,
            "console_messages": sum(stats.logged.values()),
            "console_dropped": sum(stats.dropped.values()),
            "console_failed": stats.failed,
            "console_last_error": stats.last_error or "",
        }

    def close(self) -> None:
        """Stop the vehicle's timer and the console (``cleanup``, ``shutdown``)."""
        timer, self._timer = self._timer, None
        if timer is not None and self._node is not None:
            self._node.destroy_timer(timer)
        self.server.close()
