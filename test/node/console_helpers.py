"""Helpers of the node tests of the Foxglove console: a free port, and the WebSocket client.

The client is test/console/foxglove_client.py (the standard library's sockets, speaking
``foxglove.sdk.v1`` as the Foxglove app does); that folder is not a package, so it is put on the
path here.
"""

from __future__ import annotations

import socket
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "console"))

from foxglove_client import FoxgloveClient, decode_protobuf  # noqa: E402

from tumble_ros.console import schemas  # noqa: E402

HOST = "127.0.0.1"
#: How long a console message may take: generous, the machine is shared (no timing claim).
WAIT_S = 20.0


def free_port() -> int:
    """A TCP port free on the loopback now (the system's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((HOST, 0))
        return int(probe.getsockname()[1])


def connect(port: int, subscribe: bool = True, timeout_s: float = WAIT_S) -> FoxgloveClient:
    """A client with every channel advertised and, with ``subscribe``, subscribed to all."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            client = FoxgloveClient.connect(HOST, port)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
    client.wait_for_channels(set(schemas.TOPICS), timeout_s)
    if subscribe:
        client.subscribe(list(schemas.TOPICS))
    return client


def decoded(client: FoxgloveClient, topic: str, timeout_s: float = WAIT_S) -> dict[str, Any]:
    """The next message on a protobuf channel, decoded with the schema it advertised."""
    message = client.next_message(topic, timeout_s)
    return decode_protobuf(client.channels[topic], message.payload)


__all__ = ["FoxgloveClient", "connect", "decode_protobuf", "decoded", "free_port"]
