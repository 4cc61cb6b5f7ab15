"""Latency of the installed predictor, with the live footprint running and without it.

Starts the predictor as ``ros2 run tumble_ros predictor`` would (the executable under
``get_package_prefix('tumble_ros')``, the shipped ``config/predictor.yaml``: the paper's Ariane 5,
a 256-member termination ensemble), streams a vehicle state to it at 50 Hz, then publishes
terminations one at a time and times each from just before ``publish()`` to the arrival, in this
process's callbacks, of

- ``debris/nominal_impact``, and
- ``debris/impact_points`` with the termination's ensemble.

It does so twice in one run, with a fresh predictor each time: first with the footprint off
(``footprint.rate_hz`` 0: the baseline), then with the footprint refreshing at
``--footprint-rate`` (2 Hz) with ``--footprint-size`` members (``footprint.ensemble_size``, in
the node's worker process). Targets: with the footprint, the nominal impact's p95 at most
`TARGET_P95_MS` and at most the baseline's p95 plus `TARGET_OVER_BASELINE_MS`; the impact
points' p95 at most `TARGET_ENSEMBLE_P95_MS`. Prints median, p95, p99 and max of both for both
runs, the footprint refreshes and skipped ticks meanwhile, and whether the targets are met.
Nothing is asserted.

With ``--console`` a third run follows: the same footprint with the Foxglove console on (a free
port of the loopback) and a client connected and subscribed to every channel, reading all it is
sent (test/console/foxglove_client.py, on a thread of this process). Its target: the nominal
impact's p95 at most `TARGET_CONSOLE_OVER_MS` over the run before it (the same footprint, the
console off), in the same invocation. The console's work (serialising, sending) is on the
console's thread of the node's process; the termination path only enqueues.

    source scripts/setup_env.sh
    python bench/bench_node.py --footprint-size 10000      # 200 terminations per run
    python bench/bench_node.py --console                   # and with a console client
    python bench/bench_node.py --source stamped --count 500
    python bench/bench_node.py --no-baseline --footprint-rate 0   # the terminations alone

This process runs the probe with a short interpreter switch interval (`configure_environment`),
so that its own thread hand-overs are not charged to the node; the node runs with Python's
default. Runs on its own DDS domain unless ROS_DOMAIN_ID is set, and on localhost only.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import socket
import statistics
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from predictor_process import (
    PredictorProcess,
    configure_environment,
    predictor_command,
    worker_pids,
)
from probe_qos import reliable_qos

TARGET_P95_MS = 10.0
TARGET_OVER_BASELINE_MS = 3.0
TARGET_ENSEMBLE_P95_MS = 100.0
TARGET_CONSOLE_OVER_MS = 1.0
WAIT_S = 10.0
#: The Foxglove client of the tests (standard library only), reused here.
_CONSOLE_CLIENT_DIR = Path(__file__).resolve().parents[1] / "test" / "console"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", 0))
        return int(holder.getsockname()[1])


class ConsoleReader:
    """A Foxglove client subscribed to every channel of the console at ``port``, reading (and
    counting) everything on a thread of its own, as the app would."""

    def __init__(self, port: int) -> None:
        sys.path.insert(0, str(_CONSOLE_CLIENT_DIR))
        from foxglove_client import FoxgloveClient

        from tumble_ros.console import schemas

        self._client = FoxgloveClient.connect("127.0.0.1", port)
        self._client.wait_for_channels(set(schemas.TOPICS), WAIT_S)
        self._client.subscribe(list(schemas.TOPICS))
        self.received: dict[str, int] = {}
        self.received_bytes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                self._client.pump(0.1)
            except (ConnectionError, OSError):
                return
            while self._client.messages:
                message = self._client.messages.popleft()
                self.received[message.topic] = self.received.get(message.topic, 0) + 1
                self.received_bytes += len(message.payload)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._client.close()


def _percentile(sorted_values: list[float], fraction: float) -> float:
    """Nearest-rank percentile of an ascending list."""
    rank = max(1, math.ceil(fraction * len(sorted_values)))
    return sorted_values[rank - 1]


@dataclass
class Run:
    """What one predictor's terminations measured."""

    label: str
    footprint_rate_hz: float
    footprint_size: int
    console: bool = False
    console_received: dict[str, int] = field(default_factory=dict)
    console_bytes: int = 0
    nominal_ms: list[float] = field(default_factory=list)
    ensemble_ms: list[float] = field(default_factory=list)
    ensemble_sizes: set[int] = field(default_factory=set)
    records: list[dict[str, Any]] = field(default_factory=list)
    refreshes: int = 0
    measured_s: float = 0.0
    diagnostics: dict[str, str] = field(default_factory=dict)
    worker_processes: int = 0

    @property
    def nominal_p95(self) -> float:
        return _percentile(sorted(self.nominal_ms), 0.95)

    @property
    def ensemble_p95(self) -> float:
        return _percentile(sorted(self.ensemble_ms), 0.95)

    def report(self) -> None:
        nominal, ensemble = sorted(self.nominal_ms), sorted(self.ensemble_ms)
        statuses = sorted({r["status"] for r in self.records})
        print(f"{self.label}")
        print(f"  terminations     {len(nominal)} (record statuses: {statuses})")
        if self.footprint_rate_hz > 0:
            skipped = self.diagnostics.get("footprint_skipped_busy", "?")
            print(
                f"  footprint        {self.footprint_size} members at {self.footprint_rate_hz:g}"
                f" Hz: {self.refreshes} refreshes during the {self.measured_s:.1f} s of "
                f"terminations; ticks skipped (worker busy) {skipped} in all; last refresh "
                f"{self.diagnostics.get('footprint_last_refresh_ms', '?')} ms; "
                f"{self.worker_processes} worker process, starved "
                f"{self.diagnostics.get('footprint_worker_starved', '?')} times"
            )
        else:
            print("  footprint        off")
        if self.console:
            print(
                f"  console          a client read {sum(self.console_received.values())} "
                f"messages ({self.console_bytes / 1e6:.1f} MB) during the run: "
                + ", ".join(f"{t} {n}" for t, n in sorted(self.console_received.items()))
                + f"; dropped {self.diagnostics.get('console_dropped', '?')}, failed "
                f"{self.diagnostics.get('console_failed', '?')}"
            )
        for name, values in (
            ("debris/nominal_impact", nominal),
            (
                f"debris/impact_points ({', '.join(map(str, sorted(self.ensemble_sizes)))})",
                ensemble,
            ),
        ):
            print(
                f"  {name:30s} median {statistics.median(values):7.2f}  p95 "
                f"{_percentile(values, 0.95):7.2f}  p99 {_percentile(values, 0.99):7.2f}  max "
                f"{values[-1]:7.2f} ms"
            )
        node_ms = sorted(r["latency_s"] * 1e3 for r in self.records if r.get("latency_s"))
        solve_ms = sorted(r["solve_time_s"] * 1e3 for r in self.records if r.get("solve_time_s"))
        if node_ms and solve_ms:
            print(
                f"  in the node      reception to publication median "
                f"{statistics.median(node_ms):.2f} ms, p95 {_percentile(node_ms, 0.95):.2f} ms "
                f"(records); nominal solve median {statistics.median(solve_ms):.2f} ms"
            )


def measure(
    args: argparse.Namespace, label: str, rate_hz: float, size: int, console: bool = False
) -> Run | None:
    """Start a predictor with the footprint at ``rate_hz`` and ``size`` (and with ``console``
    the Foxglove console, a client reading it); time the terminations."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import (
        PointStamped,
        PolygonStamped,
        PoseArray,
        PoseStamped,
        TwistStamped,
    )
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Empty, Header, String

    run = Run(label, rate_hz, size, console)
    port = _free_port() if console else 0
    command = predictor_command(
        "-p",
        f"console.port:={port}",
        "-p",
        f"footprint.rate_hz:={rate_hz!r}",
        "-p",
        f"footprint.ensemble_size:={size}",
        "-p",
        f"ensemble.size:={args.ensemble_size}",
        "-p",
        "audit.path:=''",  # the bench's terminations are not worth an audit file
    )
    if args.attach:
        command = [sys.executable, "-c", "import time; time.sleep(3600)"]
    predictor = PredictorProcess(command, log_prefix="bench_predictor_")

    context = Context()
    rclpy.init(context=context)
    node = Node("bench_node_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)

    arrivals: list[float] = []
    ensemble_arrivals: list[tuple[float, int]] = []
    footprints: list[float] = []
    arrived = threading.Condition()

    def on_impact(msg: PointStamped) -> None:
        now = time.perf_counter()
        with arrived:
            arrivals.append(now)
            arrived.notify_all()

    def on_impact_points(msg: PoseArray) -> None:
        now = time.perf_counter()
        with arrived:
            ensemble_arrivals.append((now, len(msg.poses)))
            arrived.notify_all()

    def on_footprint(msg: PolygonStamped) -> None:
        with arrived:
            footprints.append(time.perf_counter())

    def on_record(msg: String) -> None:
        with arrived:
            run.records.append(json.loads(msg.data))
            arrived.notify_all()

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("predictor:"):
                run.diagnostics = {kv.key: kv.value for kv in status.values}

    pose_pub = node.create_publisher(PoseStamped, "vehicle/pose", reliable_qos(100))
    twist_pub = node.create_publisher(TwistStamped, "vehicle/twist", reliable_qos(100))
    empty_pub = node.create_publisher(Empty, "flight_termination", reliable_qos(10))
    stamped_pub = node.create_publisher(Header, "flight_termination/stamped", reliable_qos(10))
    impact_sub = node.create_subscription(
        PointStamped, "debris/nominal_impact", on_impact, reliable_qos(1, transient_local=True)
    )
    points_sub = node.create_subscription(
        PoseArray, "debris/impact_points", on_impact_points, reliable_qos(1, transient_local=True)
    )
    node.create_subscription(String, "debris/forecast", on_record, reliable_qos(100, True))
    # The footprint's outline: each refresh's, and small. (The GeoJSON of a 10,000-member
    # refresh is about a megabyte: this process taking it in would hold up its own timing.)
    node.create_subscription(
        PolygonStamped, "debris/footprint", on_footprint, reliable_qos(1, transient_local=True)
    )
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, reliable_qos(10))

    # A vehicle climbing at 1500 m/s through 45 km, heading north-east, pitching slowly.
    heading, gamma, theta = math.radians(45.0), math.radians(30.0), math.radians(38.0)
    velocity = (
        1500.0 * math.cos(gamma) * math.cos(heading),
        1500.0 * math.cos(gamma) * math.sin(heading),
        1500.0 * math.sin(gamma),
    )
    start = time.time()
    cz, sz = math.cos(heading / 2), math.sin(heading / 2)
    cy, sy = math.cos(-theta / 2), math.sin(-theta / 2)

    def publish_state() -> None:
        stamp = node.get_clock().now()
        t = stamp.nanoseconds * 1e-9 - start
        pose = PoseStamped()
        pose.header = Header(stamp=stamp.to_msg(), frame_id="map")
        pose.pose.position.x = velocity[0] * t
        pose.pose.position.y = velocity[1] * t
        pose.pose.position.z = 45000.0 + velocity[2] * t
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = -sz * sy, cz * sy, sz * cy, cz * cy
        twist = TwistStamped()
        twist.header = Header(stamp=stamp.to_msg(), frame_id="map")
        twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z = velocity
        twist.twist.angular.x = 0.01
        pose_pub.publish(pose)
        twist_pub.publish(twist)

    streamer: threading.Thread | None = None
    streaming = threading.Event()
    reader: ConsoleReader | None = None
    try:
        spinner.start()
        publishers = (pose_pub, twist_pub, empty_pub, stamped_pub)
        if not predictor.wait_ready(
            lambda: (
                all(p.get_subscription_count() > 0 for p in publishers)
                and impact_sub.get_publisher_count() > 0
                and points_sub.get_publisher_count() > 0
                and "ready:" in predictor.log()  # active (the publishers exist from configure)
            ),
            who="bench",
        ):
            return None

        # The state flows from a thread of its own, so that the executor thread only times
        # arrivals.
        def stream() -> None:
            while not streaming.wait(0.02):
                publish_state()

        streamer = threading.Thread(target=stream, daemon=True)
        streamer.start()
        time.sleep(0.5)  # let the state history fill (the bench may sleep; tests may not)
        if console:
            reader = ConsoleReader(port)

        if rate_hz > 0.0:
            # The refresh must be running during the terminations, not merely configured.
            with arrived:
                if not arrived.wait_for(lambda: len(footprints) >= 2, timeout=120.0):
                    print("bench: no footprint refresh arrived", file=sys.stderr)
                    return None
        run.worker_processes = len(worker_pids(predictor.process.pid))
        with arrived:
            footprints_before = len(footprints)
        measuring_started = time.perf_counter()

        pauses = random.Random(args.seed)
        for _ in range(args.count):
            with arrived:
                seen_impacts, seen_points = len(arrivals), len(ensemble_arrivals)
                seen_records = len(run.records)
            sent = time.perf_counter()
            if args.source == "topic":
                empty_pub.publish(Empty())
            else:
                stamped_pub.publish(Header(stamp=node.get_clock().now().to_msg()))

            def answered(
                impacts: int = seen_impacts, points: int = seen_points, records: int = seen_records
            ) -> bool:
                return (
                    len(arrivals) > impacts
                    and len(ensemble_arrivals) > points
                    and len(run.records) > records
                )

            with arrived:
                if not arrived.wait_for(answered, timeout=WAIT_S):
                    print("bench: no answer within 10 s", file=sys.stderr)
                    return None
                run.nominal_ms.append((arrivals[seen_impacts] - sent) * 1e3)
                points_at, size_seen = ensemble_arrivals[seen_points]
                run.ensemble_ms.append((points_at - sent) * 1e3)
                run.ensemble_sizes.add(size_seen)
            # The node is idle again, and not in phase with the refresh or the stream.
            time.sleep(pauses.uniform(0.01, 0.03))
        with arrived:
            run.refreshes = len(footprints) - footprints_before
        run.measured_s = time.perf_counter() - measuring_started
        if reader is not None:
            run.console_received, run.console_bytes = dict(reader.received), reader.received_bytes
        time.sleep(1.1)  # one more status, with the counts of the whole run
        return run
    finally:
        streaming.set()
        if reader is not None:
            reader.close()
        if streamer is not None:
            streamer.join(timeout=2.0)
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        predictor.stop()
        if run.nominal_ms and len(run.nominal_ms) == args.count:
            predictor.close(remove_log=True)
        else:
            predictor.close()
            print(f"bench: the predictor's log is {predictor.log_path}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=200, help="terminations per run (200)")
    parser.add_argument(
        "--source",
        choices=("topic", "stamped"),
        default="topic",
        help="flight_termination (Empty) or flight_termination/stamped (Header)",
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of the pauses between runs")
    parser.add_argument(
        "--footprint-rate", type=float, default=2.0, help="footprint.rate_hz (default 2; 0 = off)"
    )
    parser.add_argument(
        "--footprint-size",
        type=int,
        default=2000,
        help="footprint.ensemble_size of the run with the footprint (default 2000, as shipped)",
    )
    parser.add_argument(
        "--ensemble-size", type=int, default=256, help="ensemble.size (default 256)"
    )
    parser.add_argument(
        "--no-baseline", action="store_true", help="skip the run with the footprint off"
    )
    parser.add_argument(
        "--console",
        action="store_true",
        help="add a run with the Foxglove console on and a client reading it",
    )
    parser.add_argument(
        "--attach",
        action="store_true",
        help="measure a predictor that is already running (same ROS_DOMAIN_ID) instead",
    )
    args = parser.parse_args(argv)
    if args.count < 100:
        parser.error("--count must be at least 100 for a meaningful p95")

    configure_environment()  # before rclpy is imported

    runs: list[Run] = []
    if not args.no_baseline:
        baseline = measure(args, "footprint off (baseline)", 0.0, args.footprint_size)
        if baseline is None:
            return 1
        runs.append(baseline)
    loaded = measure(
        args,
        f"footprint on ({args.footprint_size} members)",
        args.footprint_rate,
        args.footprint_size,
    )
    if loaded is None:
        return 1
    runs.append(loaded)

    print(f"predictor latency, {args.source} termination -> output received")
    for run in runs:
        run.report()
    within = loaded.nominal_p95 <= TARGET_P95_MS and loaded.ensemble_p95 <= TARGET_ENSEMBLE_P95_MS
    print(
        f"  targets: nominal p95 <= {TARGET_P95_MS:g} ms: {loaded.nominal_p95:.2f} ms; "
        f"impact points p95 <= {TARGET_ENSEMBLE_P95_MS:g} ms: {loaded.ensemble_p95:.2f} ms"
    )
    if not args.no_baseline:
        over = loaded.nominal_p95 - runs[0].nominal_p95
        within = within and over <= TARGET_OVER_BASELINE_MS
        print(
            f"  nominal p95 over the footprint-off run: {over:+.2f} ms "
            f"(target <= {TARGET_OVER_BASELINE_MS:g} ms; ratio "
            f"{loaded.nominal_p95 / runs[0].nominal_p95:.2f})"
        )
    if args.console:
        with_console = measure(
            args,
            f"footprint on ({args.footprint_size} members), console on with a client",
            args.footprint_rate,
            args.footprint_size,
            console=True,
        )
        if with_console is None:
            return 1
        with_console.report()
        over = with_console.nominal_p95 - loaded.nominal_p95
        within = within and over <= TARGET_CONSOLE_OVER_MS
        print(
            f"  nominal p95 with the console over without it: {over:+.2f} ms "
            f"(target <= {TARGET_CONSOLE_OVER_MS:g} ms; {with_console.nominal_p95:.2f} against "
            f"{loaded.nominal_p95:.2f} ms)"
        )
    print(f"  within targets   {'yes' if within else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
