"""A console port already taken: the predictor says so (log, WARN) and forecasts as ever.

Port 8765 is also foxglove_bridge's default, so this happens. The port is held by a listening
socket of the test; the predictor is one of the test's own (``start_predictor``), so that no
other predictor of the session runs meanwhile.
"""

from __future__ import annotations

import socket
from typing import Any

import pytest
from console_helpers import HOST
from node_helpers import NS, forecast_good_state

pytestmark = pytest.mark.ros


def test_a_taken_port_is_a_warning_and_the_node_forecasts(
    start_predictor: Any, make_probe: Any
) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind((HOST, 0))
        holder.listen()
        port = holder.getsockname()[1]
        predictor = start_predictor("taken", ["-p", f"console.port:={port}"])
        assert f"cannot listen on {HOST}:{port}" in predictor.log()
        probe = make_probe()
        level, message, values = probe.wait_diagnostic(
            lambda level, message, values: "cannot listen" in message
        )
        assert level == "WARN"
        assert values["console_url"] == "" and str(port) in values["console_problem"]
        record = forecast_good_state(probe, 1_700_000_000 * NS)
        assert record["status"] == "ok"
        predictor.assert_running()
