"""PredictorExecutor (tumble_ros/node/executor.py) on real rclpy and DDS: it runs the callbacks
on its pool without spinning over tasks the pool has not started, and raises a callback's
exception from spin as rclpy does."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from tumble_ros.node.executor import PredictorExecutor

pytestmark = pytest.mark.ros

WAIT_S = 10.0
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def context() -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def _connected(publisher: Any) -> None:
    deadline = time.monotonic() + WAIT_S
    while publisher.get_subscription_count() < 1:
        assert time.monotonic() < deadline, "the subscription never matched"
        time.sleep(0.01)


def test_a_stream_into_one_mutually_exclusive_group_does_not_make_it_spin(
    context: Context,
) -> None:
    """The predictor's situation: pose and twist, two subscriptions of one mutually exclusive
    group, at 100 Hz each, and a third in another group at 10 Hz, on a pool of 5 threads.

    Each message needs about one look at the wait set (the arrival) and one more when its
    callback finishes. rclpy 7.1.6's MultiThreadedExecutor, which resubmits tasks its pool has
    not started, measured 10 to 14 looks per message here (2,200 to 3,000 a second), and a p95
    from arrival to callback of 7 to 8.5 ms against 1.3 to 1.5 ms for this one."""
    node = Node("executor_test", context=context)
    sender = Node("executor_test_sender", context=context)
    executor = PredictorExecutor(num_threads=5, context=context)
    executor.add_node(node)
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    state, other = MutuallyExclusiveCallbackGroup(), MutuallyExclusiveCallbackGroup()
    received: list[str] = []
    threads: set[str] = set()

    def on_message(msg: String) -> None:
        received.append(msg.data)
        threads.add(threading.current_thread().name)
        sum(range(2000))  # a little Python work, as a conversion does

    for topic, qos, group in (("pose", best_effort, state), ("twist", best_effort, state)):
        node.create_subscription(String, f"executor_{topic}", on_message, qos, callback_group=group)
    node.create_subscription(String, "executor_other", on_message, QOS, callback_group=other)
    pose = sender.create_publisher(String, "executor_pose", best_effort)
    twist = sender.create_publisher(String, "executor_twist", best_effort)
    slow = sender.create_publisher(String, "executor_other", QOS)
    looks = 0
    wait = executor.wait_for_ready_callbacks

    def counted(*args: Any, **kwargs: Any) -> Any:
        nonlocal looks
        looks += 1
        return wait(*args, **kwargs)

    executor.wait_for_ready_callbacks = counted  # type: ignore[method-assign]
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        for publisher in (pose, twist, slow):
            _connected(publisher)
        time.sleep(0.1)
        looks, before = 0, len(received)
        for k in range(150):
            pose.publish(String(data=f"pose {k}"))
            twist.publish(String(data=f"twist {k}"))
            if k % 10 == 0:
                slow.publish(String(data=f"other {k}"))
            time.sleep(0.01)
        time.sleep(0.1)
        taken = len(received) - before
    finally:
        executor.shutdown()
        spinner.join(timeout=WAIT_S)
        sender.destroy_node()
        node.destroy_node()
    assert taken >= 150  # best effort on localhost: most of the 315 arrive
    assert threading.current_thread().name not in threads and spinner.name not in threads
    assert looks <= 4 * taken, (looks, taken)


def test_a_callback_exception_is_raised_from_spin(context: Context) -> None:
    node = Node("executor_test_raise", context=context)
    executor = PredictorExecutor(num_threads=2, context=context)
    executor.add_node(node)

    def on_message(msg: String) -> None:
        raise RuntimeError(f"boom: {msg.data}")

    node.create_subscription(String, "executor_test_raise", on_message, QOS)
    publisher = node.create_publisher(String, "executor_test_raise", QOS)
    _connected(publisher)
    try:
        publisher.publish(String(data="x"))
        deadline = time.monotonic() + WAIT_S
        with pytest.raises(RuntimeError, match="boom: x"):
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
