"""The live footprint on the ROS clock: a bag replayed with ``--clock`` at two rates, over DDS.

The installed predictor runs with ``use_sim_time`` and a 1000-member live footprint (the intact
vehicle, ``ensemble.debris_catalogue`` empty, to keep the machine's load down) at 0.5 Hz, with a
rolling window of 2 s (two ticks). A 24 s synthetic ascent (``tumble-flightgen``) is replayed into it with
``tumble-replay --clock``, first at ``--rate 1``, then at ``--rate 2``. The ticks are whole
multiples of the period of the bag's clock, each with the state at its instant, its look-ahead
(``footprint.lead_s``) and seeds of its own (from ``ensemble.seed`` and the state's stamp): both
replays must publish the same footprints at the same instants.

Between the replays the node's clock goes back by the bag's length, more than the window: the
rolling union is emptied (the refresh says ``window_reset``) and the node logs it.

What is compared: the ticks from ``COMPARE_FROM_S`` after the bag's start (the first ticks of the
second replay may still see the states of the first: the state history keeps a sample from a
jump until the next one agrees) up to ``COMPARE_UNTIL_S`` before its end (the footprint of a
later tick, which comes after theirs, says that they have all arrived). From ``COMPARE_FROM_S`` on, every
state of the window is the bag's own in both replays; of those, the ticks whose whole window
both replays computed (a loaded machine skips some), at least half of them. Where the window had
the same input in both (the refresh's ``state_digest`` of its state and look-ahead), the
polygons are compared exactly: the same kernels on the same numbers give the same JSON text, to
the digits it prints. Where a state sample was lost on its way (see the test), within 1 m.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from node_helpers import ORIGIN, replay_command
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from shapely.geometry import MultiPolygon, Polygon
from std_msgs.msg import String

from tumble_ros.forecast.geodesy import geodetic_to_enu

pytestmark = pytest.mark.ros

START_S = 1_700_000_000.0
DURATION_S = 24.0
#: A tick every 2 s of the bag's clock, 1 s of wall time at --rate 2: a refresh of 1000 members
#: and their look-ahead fits in it on a loaded machine, where the worker runs in the background.
RATE_HZ = 0.5
WINDOW_S = 2.0
ENSEMBLE_SIZE = 1000
LEAD_S = 2.0
COMPARE_FROM_S = 8.0
COMPARE_UNTIL_S = 6.0
SAMPLE_LOSS_TOL_M = 1.0
WAIT_S = 60.0


class Documents:
    """``debris/footprint_geojson`` as the probe receives it."""

    def __init__(self, node: Any) -> None:
        self._node = node
        self._condition = threading.Condition()
        self.received: list[dict[str, Any]] = []
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.subscription = node.create_subscription(
            String, "debris/footprint_geojson", self._store, qos
        )

    def _store(self, msg: String) -> None:
        with self._condition:
            self.received.append(json.loads(msg.data))
            self._condition.notify_all()

    def count(self) -> int:
        with self._condition:
            return len(self.received)

    def wait_run(self, start: int, first_s: float, last_s: float) -> list[dict[str, Any]]:
        """The documents of one replay: from index ``start`` on, from the first stamped before
        ``first_s`` (its beginning; later ones are the previous replay's last), once one
        stamped at ``last_s`` or later has followed."""
        deadline = time.monotonic() + WAIT_S
        with self._condition:
            while True:
                stamps = [d["properties"]["stamp_s"] for d in self.received[start:]]
                begin = next((i for i, s in enumerate(stamps) if s < first_s), None)
                if begin is not None and any(s >= last_s for s in stamps[begin:]):
                    return list(self.received[start + begin :])
                remaining = deadline - time.monotonic()
                assert remaining > 0, f"no footprint stamped at {last_s:.3f} s or later: {stamps}"
                self._condition.wait(timeout=min(remaining, 0.1))

    def close(self) -> None:
        self._node.destroy_subscription(self.subscription)


def _replay(bag: Path, rate: float) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        replay_command(bag, rate, "--clock", "--quiet"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _finish(replay: subprocess.Popen[bytes]) -> None:
    _, errors = replay.communicate(timeout=120)
    assert replay.returncode == 0, errors.decode(errors="replace")


def _footprints(documents: list[dict[str, Any]]) -> dict[float, dict[str, Any]]:
    """The documents of the compared ticks by instant."""
    low, high = START_S + COMPARE_FROM_S, START_S + DURATION_S - COMPARE_UNTIL_S
    return {
        d["properties"]["stamp_s"]: d for d in documents if low <= d["properties"]["stamp_s"] < high
    }


def _footprint(document: dict[str, Any]) -> dict[str, Any]:
    (footprint,) = [f for f in document["features"] if f["properties"]["kind"] == "footprint"]
    return footprint


def _geometry(document: dict[str, Any]) -> Any:
    return _footprint(document)["geometry"]


def _polygon(document: dict[str, Any]) -> Any:
    """The footprint in ENU metres of the origin (east, north)."""
    geometry = _geometry(document)
    polygons = (
        [geometry["coordinates"]] if geometry["type"] == "Polygon" else geometry["coordinates"]
    )
    parts = []
    for rings in polygons:
        lon, lat, height = (np.array(c) for c in zip(*rings[0], strict=True))
        east, north, _ = geodetic_to_enu(lat, lon, height, ORIGIN)
        parts.append(Polygon(np.column_stack([east, north])))
    return MultiPolygon(parts) if len(parts) > 1 else parts[0]


def _area(document: dict[str, Any]) -> float:
    return float(_footprint(document)["properties"]["area_m2"])


@pytest.mark.slow
def test_replays_at_rate_1_and_2_with_the_clock_give_the_same_footprints(
    start_predictor: Callable[..., Any],
    make_probe: Callable[..., Any],
    tmp_path: Path,
) -> None:
    bag = tmp_path / "ascent"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "tumble_ros.cli.flightgen",
            str(bag),
            "--duration",
            f"{DURATION_S:g}",
            "--no-termination",
            "--start-time",
            f"{START_S:.1f}",
        ],
        check=True,
        timeout=120,
        capture_output=True,
    )
    predictor = start_predictor(
        "replay_rate",
        [
            "-p",
            "use_sim_time:=true",
            "-p",
            f"audit.path:={tmp_path / 'audit.jsonl'}",
            "-p",
            "ensemble.debris_catalogue:=''",
            "-p",
            f"footprint.ensemble_size:={ENSEMBLE_SIZE}",
            "-p",
            f"footprint.rate_hz:={RATE_HZ}",
            "-p",
            f"footprint.window_s:={WINDOW_S}",
            "-p",
            f"footprint.lead_s:={LEAD_S}",
        ],
    )
    probe = make_probe()
    documents = Documents(probe.node)
    try:
        deadline = time.monotonic() + WAIT_S
        while documents.subscription.get_publisher_count() == 0:
            assert time.monotonic() < deadline, "debris/footprint_geojson did not match"
            time.sleep(0.02)
        last = START_S + DURATION_S - COMPARE_UNTIL_S
        runs = []
        diagnostics = []
        for rate in (1.0, 2.0):
            start = documents.count()
            replay = _replay(bag, rate)
            try:
                # the footprint's claim while the bag plays (the diagnostics follow its clock)
                diagnostics.append(
                    probe.wait_diagnostic(
                        lambda level, message, values: (
                            values.get("footprint_confidence_achieved") not in (None, "")
                        ),
                        timeout_s=WAIT_S,
                    )
                )
            finally:
                _finish(replay)
            runs.append(documents.wait_run(start, START_S + COMPARE_FROM_S, last))
        log = predictor.log()
    finally:
        documents.close()

    first, second = (_footprints(run) for run in runs)
    # A tick that cannot be computed in time is skipped (the worker runs in the background,
    # and a loaded machine starves it): the union of the windows that held it differs. Compare
    # the ticks whose whole window both replays computed.
    span = math.ceil(WINDOW_S * RATE_HZ - 1e-9)
    digests = [
        {round(d["properties"]["stamp_s"], 6): d["properties"]["state_digest"] for d in run}
        for run in runs
    ]

    def window(stamp: float) -> list[float]:
        return [round(stamp - k / RATE_HZ, 6) for k in range(span + 1)]

    compared = [
        s for s in sorted(first) if all(t in digests[0] and t in digests[1] for t in window(s))
    ]
    expected = round((DURATION_S - COMPARE_UNTIL_S - COMPARE_FROM_S) * RATE_HZ)
    assert len(compared) >= expected // 2, digests
    for stamp in compared:
        document, other = first[stamp], second[stamp]
        # the ticks' instants are whole periods of the bag's clock
        assert round(stamp * RATE_HZ, 6) == round(stamp * RATE_HZ)
        # the state at the instant: the bag's sample there (50 Hz), never a propagated one
        assert document["properties"]["state_method"] in ("sample", "interpolated")
        assert _geometry(document) is not None
        for key in ("confidence_achieved", "lead_s", "ensemble_size"):
            assert document["properties"][key] == other["properties"][key], key
        assert document["properties"]["lead_s"] == LEAD_S
        assert document["properties"]["ensemble_size"] == ENSEMBLE_SIZE
        if all(digests[0][t] == digests[1][t] for t in window(stamp)):
            # the same input: the same polygon, to the last digit
            assert _geometry(document) == _geometry(other), stamp
            assert _area(document) == _area(other) and _area(document) > 0.0
        else:
            # A state sample lost on its way (best effort, 10 deep: an executor that falls
            # behind loses some) is interpolated over from its neighbours: the state moves by
            # at most |a| dt^2 / 8, about 6 mm at 30 m/s^2 over the 0.04 s between two
            # samples, and so do the members; 1 m bounds the polygons' distance with room.
            distance = _polygon(document).hausdorff_distance(_polygon(other))
            assert distance < SAMPLE_LOSS_TOL_M, (stamp, distance)

    # 1000 members cannot claim (0.997, 0.95): the achieved confidence is said, with a WARN.
    achieved = [d["properties"]["confidence_achieved"] for run in runs for d in run]
    for level, message, values in diagnostics:
        value = float(values["footprint_confidence_achieved"])  # printed to 4 decimals
        assert value < float(values["footprint_confidence"])
        assert any(abs(value - a) <= 5e-5 for a in achieved), (value, achieved)
        assert level in ("WARN", "ERROR") and "footprint claims containment" in message

    # The clock went back by the bag's length between the replays: the union was reset.
    resets = [d for d in runs[1] if d["properties"]["window_reset"]]
    assert resets and resets[0]["properties"]["stamp_s"] < START_S + COMPARE_FROM_S
    assert "rolling footprint reset at" in log and "the clock went back by" in log
