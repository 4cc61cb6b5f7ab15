"""The node's console sink (tumble_ros.node.console_sink) without a node: what it hands the
console server for the vacuum IIP, the alarm and the risk, and how the next footprint's map
carries them. The server is a stand-in that records the calls (the server itself has its own
tests, test/console/)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic
from tumble_ros.node.console_sink import ConsoleSink

ORIGIN = GeodeticOrigin(5.2394, -52.7685, 0.0)


class RecordingServer:
    """The calls a `ConsoleServer` would get, in order."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []

    def __getattr__(self, name: str) -> Any:
        if not name.startswith("publish_"):
            raise AttributeError(name)

        def call(*args: Any, **kwargs: Any) -> None:
            self.calls.append((name, args, kwargs))

        return call


def test_the_vacuum_iip_the_alarm_and_the_risk_go_to_their_channels_and_the_map() -> None:
    server = RecordingServer()
    sink = ConsoleSink(server, ORIGIN)  # type: ignore[arg-type]
    iip = np.array([300e3, 2e3, -7e3])
    sink.vacuum_iip(iip, 135.0)
    alarm = {"state": "warning", "stamp_s": 135.0, "limits": []}
    sink.alarm(alarm)
    risk = {"ec": 1e-6, "casualty_area_m2_total": 10.0, "by_area": [], "limit": 1e-2}
    sink.risk(risk)

    (name, args, _), alarm_call, risk_call = server.calls
    assert name == "publish_iip"
    latitude, longitude, height = enu_to_geodetic(*iip, ORIGIN)
    # the same geodesy both ways (pymap3d): to its round-off
    assert args == pytest.approx((float(latitude), float(longitude), float(height), 135.0))
    assert alarm_call == ("publish_alarm", (alarm,), {})
    assert risk_call == ("publish_risk", (risk,), {})

    # the next footprint's map: the vacuum IIP and the limits coloured by that alarm
    update = type(
        "Update",
        (),
        {
            "geojson": '{"type": "FeatureCollection", "features": []}',
            "iip_enu_m": None,
            "stamp_s": 135.5,
            "outline_enu_m": np.empty((0, 2)),
            "ground_altitude_m": 0.0,
        },
    )()
    server.calls.clear()
    sink.live(update)  # type: ignore[arg-type]
    name, _, kwargs = server.calls[0]
    assert name == "publish_footprint"
    assert kwargs["vacuum_iip"] == pytest.approx(args[:3])
    assert kwargs["alarm"] is alarm
