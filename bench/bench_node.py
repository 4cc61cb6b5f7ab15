"""Latency of the installed predictor: termination published -> its outputs received.

Starts the predictor as ``ros2 run tumble_ros predictor`` would (the executable under
``get_package_prefix('tumble_ros')``, the shipped ``config/predictor.yaml``: the paper's Ariane 5,
a 256-member ensemble), streams a vehicle state to it at 50 Hz with the footprint refresh running
(``footprint.rate_hz``, 2 Hz unless ``--footprint-rate`` says otherwise), then publishes
terminations one at a time and times each from just before ``publish()`` to the arrival, in this
process's callbacks, of

- ``debris/nominal_impact`` (target: p95 at most 15 ms), and
- ``debris/impact_points`` with the ensemble (target: p95 at most 100 ms for 256 members).

Prints median, p95 and max of both in ms, and how many footprint refreshes ran meanwhile. Nothing
is asserted.

    source scripts/setup_env.sh
    python bench/bench_node.py               # 200 terminations on flight_termination
    python bench/bench_node.py --source stamped --count 500
    python bench/bench_node.py --footprint-rate 0   # the terminations alone

Runs on its own DDS domain unless ROS_DOMAIN_ID is set, and on localhost only.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import sys
import threading
import time

from predictor_process import PredictorProcess, configure_environment, predictor_command
from probe_qos import reliable_qos

TARGET_P95_MS = 15.0
TARGET_ENSEMBLE_P95_MS = 100.0
WAIT_S = 10.0


def _percentile(sorted_values: list[float], fraction: float) -> float:
    """Nearest-rank percentile of an ascending list."""
    rank = max(1, math.ceil(fraction * len(sorted_values)))
    return sorted_values[rank - 1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=200, help="terminations (default 200)")
    parser.add_argument(
        "--source",
        choices=("topic", "stamped"),
        default="topic",
        help="flight_termination (Empty) or flight_termination/stamped (Header)",
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of the pauses between runs")
    parser.add_argument(
        "--footprint-rate",
        type=float,
        default=2.0,
        help="footprint.rate_hz of the predictor during the terminations (default 2; 0 = off)",
    )
    parser.add_argument(
        "--ensemble-size", type=int, default=256, help="ensemble.size (default 256)"
    )
    parser.add_argument(
        "--attach",
        action="store_true",
        help="measure a predictor that is already running (same ROS_DOMAIN_ID) instead",
    )
    args = parser.parse_args(argv)
    if args.count < 100:
        parser.error("--count must be at least 100 for a meaningful p95")

    # This process times arrivals in a callback of its executor thread while the main thread
    # publishes: the same GIL hand-over cost as in the node (see predictor_main) would be
    # charged to the node; configure_environment sets the node's switch interval here too. The
    # console's own latency is not what is measured.
    configure_environment()

    import rclpy
    from geometry_msgs.msg import PointStamped, PoseArray, PoseStamped, TwistStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Empty, Header, String

    command = predictor_command(
        "-p",
        f"footprint.rate_hz:={args.footprint_rate!r}",
        "-p",
        f"ensemble.size:={args.ensemble_size}",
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
    records: list[dict] = []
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

    def on_footprint(msg: String) -> None:
        with arrived:
            footprints.append(time.perf_counter())

    def on_record(msg: String) -> None:
        with arrived:
            records.append(json.loads(msg.data))
            arrived.notify_all()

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
    node.create_subscription(
        String, "debris/footprint_geojson", on_footprint, reliable_qos(1, transient_local=True)
    )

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
    try:
        spinner.start()
        publishers = (pose_pub, twist_pub, empty_pub, stamped_pub)
        if not predictor.wait_ready(
            lambda: (
                all(p.get_subscription_count() > 0 for p in publishers)
                and impact_sub.get_publisher_count() > 0
                and points_sub.get_publisher_count() > 0
            ),
            who="bench",
        ):
            return 1
        # The state flows from a thread of its own, so that the executor thread only times
        # arrivals.
        streaming = threading.Event()

        def stream() -> None:
            while not streaming.wait(0.02):
                publish_state()

        streamer = threading.Thread(target=stream, daemon=True)
        streamer.start()
        time.sleep(0.5)  # let the state history fill (the bench may sleep; tests may not)

        if args.footprint_rate > 0.0:
            # The refresh must be running during the terminations, not merely configured.
            with arrived:
                if not arrived.wait_for(lambda: len(footprints) >= 2, timeout=WAIT_S):
                    print("bench: no footprint refresh arrived", file=sys.stderr)
                    return 1
        with arrived:
            footprints_before = len(footprints)
        measuring_started = time.perf_counter()

        pauses = random.Random(args.seed)
        latencies_ms: list[float] = []
        ensemble_ms: list[float] = []
        ensemble_sizes: set[int] = set()
        for _ in range(args.count):
            with arrived:
                seen_impacts, seen_points = len(arrivals), len(ensemble_arrivals)
                seen_records = len(records)
            sent = time.perf_counter()
            if args.source == "topic":
                empty_pub.publish(Empty())
            else:
                stamped_pub.publish(Header(stamp=node.get_clock().now().to_msg()))

            def answered(impacts: int = seen_impacts, points: int = seen_points) -> bool:
                return len(arrivals) > impacts and len(ensemble_arrivals) > points

            with arrived:
                ok = arrived.wait_for(
                    lambda seen_records=seen_records: answered() and len(records) > seen_records,
                    timeout=WAIT_S,
                )
                if not ok:
                    print("bench: no answer within 10 s", file=sys.stderr)
                    return 1
                latencies_ms.append((arrivals[seen_impacts] - sent) * 1e3)
                points_at, size = ensemble_arrivals[seen_points]
                ensemble_ms.append((points_at - sent) * 1e3)
                ensemble_sizes.add(size)
            # The node is idle again, and not in phase with the refresh or the stream.
            time.sleep(pauses.uniform(0.01, 0.03))
        with arrived:
            refreshes = len(footprints) - footprints_before
        measured_s = time.perf_counter() - measuring_started

        latencies_ms.sort()
        ensemble_ms.sort()
        solve_ms = sorted(
            r["solve_time_s"] * 1e3 for r in records if r.get("solve_time_s") is not None
        )
        node_ms = sorted(r["latency_s"] * 1e3 for r in records if r.get("latency_s") is not None)
        statuses = {r["status"] for r in records}
        p95 = _percentile(latencies_ms, 0.95)
        ensemble_p95 = _percentile(ensemble_ms, 0.95)
        print(f"predictor latency, {args.source} termination -> output received")
        print(f"  terminations     {len(latencies_ms)} (record statuses: {sorted(statuses)})")
        print(
            f"  footprint        rate {args.footprint_rate:g} Hz: {refreshes} refreshes "
            f"during the {measured_s:.1f} s of terminations"
        )
        print("  debris/nominal_impact")
        print(f"    median         {statistics.median(latencies_ms):7.2f} ms")
        print(f"    p95            {p95:7.2f} ms   (target <= {TARGET_P95_MS:g} ms)")
        print(f"    p99            {_percentile(latencies_ms, 0.99):7.2f} ms")
        print(f"    max            {latencies_ms[-1]:7.2f} ms")
        print(f"    min            {latencies_ms[0]:7.2f} ms")
        print(f"  debris/impact_points ({', '.join(map(str, sorted(ensemble_sizes)))} poses)")
        print(f"    median         {statistics.median(ensemble_ms):7.2f} ms")
        print(
            f"    p95            {ensemble_p95:7.2f} ms   (target <= {TARGET_ENSEMBLE_P95_MS:g} ms)"
        )
        print(f"    max            {ensemble_ms[-1]:7.2f} ms")
        print(
            f"  solve (physics)  median {statistics.median(solve_ms):.3f} ms, max {solve_ms[-1]:.3f} ms"
        )
        print(
            f"  in the node      median {statistics.median(node_ms):.2f} ms, "
            f"p95 {_percentile(node_ms, 0.95):.2f} ms, max {node_ms[-1]:.2f} ms "
            "(reception to publication, from the records)"
        )
        ensemble_solve_ms = sorted(
            r["ensemble_solve_time_s"] * 1e3
            for r in records
            if r.get("ensemble_solve_time_s") is not None
        )
        if ensemble_solve_ms:
            print(
                f"  ensemble solve   median {statistics.median(ensemble_solve_ms):.2f} ms, "
                f"max {ensemble_solve_ms[-1]:.2f} ms (sampling and integration, from the records)"
            )
        within = p95 <= TARGET_P95_MS and ensemble_p95 <= TARGET_ENSEMBLE_P95_MS
        print(f"  within targets   {'yes' if within else 'NO'}")
        return 0
    finally:
        if streamer is not None:
            streaming.set()
            streamer.join(timeout=2.0)
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        predictor.stop()
        predictor.close(remove_log=True)


if __name__ == "__main__":
    sys.exit(main())
