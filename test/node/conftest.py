"""Fixtures of the node tests: the installed ``predictor`` as a process, and a probe node.

- ``predictor_install``: where ``ros2 run tumble_ros predictor`` finds the executable
  (``get_package_prefix('tumble_ros')`` + ``lib/tumble_ros/predictor``) and the shipped config.
- ``predictor``: that executable started as a separate process with the shipped config and the
  console off (module scope; a test module may add ``PREDICTOR_ARGS``, which may turn the
  console on), stopped with SIGINT and killed if it lingers.
- ``probe``: a node of the test process (its own rclpy context, spun in a thread) with publishers
  for the predictor's inputs and subscriptions to all its outputs, every wait bounded.

test/conftest.py has already set the DDS environment (domain, localhost, Fast DDS profile) that
the subprocess inherits.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

if os.environ.get("CI", "").lower() in {"1", "true", "yes"}:
    import rclpy  # in CI a missing ROS is a failure (test/conftest.py), not a skip
else:
    rclpy = pytest.importorskip("rclpy")  # skips every module of test/node

from ament_index_python.packages import (  # noqa: E402
    PackageNotFoundError,
    get_package_prefix,
)
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, PoseArray, PoseStamped, TwistStamped  # noqa: E402
from lifecycle_msgs.msg import Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from sensor_msgs.msg import NavSatFix  # noqa: E402
from std_msgs.msg import Empty, Header, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

PACKAGE = "tumble_ros"
NODE = "predictor"
#: Start-up of the predictor: Python, rclpy, numba's cached kernels, the warm-up forecast.
#: A first run after a rebuild also compiles the kernels into the numba cache (a few seconds).
START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 10.0
WAIT_S = 10.0


def _qos(depth: int, reliable: bool = True, transient_local: bool = False) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if transient_local
        else DurabilityPolicy.VOLATILE,
    )


#: What the probe publishes with: reliable (the predictor's best-effort subscriptions match it),
#: deep enough that a burst is not dropped on the writer's side.
STATE_PUB_QOS = _qos(100)
TERMINATION_PUB_QOS = _qos(10)
LATCHED_SUB_QOS = _qos(1, transient_local=True)
AUDIT_SUB_QOS = _qos(100, transient_local=True)
DIAGNOSTICS_SUB_QOS = _qos(10)

#: The predictor's outputs the probe follows: topic -> (type, QoS of the subscription).
OUTPUTS: dict[str, tuple[type, QoSProfile]] = {
    "debris/nominal_impact": (PointStamped, LATCHED_SUB_QOS),
    "debris/impact_points": (PoseArray, LATCHED_SUB_QOS),
    "debris/path": (PathMsg, LATCHED_SUB_QOS),
    "debris/impact_fix": (NavSatFix, LATCHED_SUB_QOS),
    "debris/markers": (MarkerArray, LATCHED_SUB_QOS),
    "debris/forecast": (String, AUDIT_SUB_QOS),
    "/diagnostics": (DiagnosticArray, DIAGNOSTICS_SUB_QOS),
}


def _deadline_loop(timeout_s: float, what: str) -> Iterator[None]:
    """Yield until the caller breaks out; fail the test after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        yield
    raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")


# --------------------------------------------------------------------------------------------
# The installed executable and its process
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PredictorInstall:
    """Where ``ros2 run tumble_ros predictor`` finds things."""

    prefix: Path
    executable: Path
    config: Path
    cli: Path


@pytest.fixture(scope="session")
def predictor_install() -> PredictorInstall:
    try:
        prefix = Path(get_package_prefix(PACKAGE))
    except PackageNotFoundError:
        pytest.fail(
            "tumble_ros is not in the ament index: build and source it first "
            "(source scripts/setup_env.sh)"
        )
    install = PredictorInstall(
        prefix=prefix,
        executable=prefix / "lib" / PACKAGE / NODE,
        config=prefix / "share" / PACKAGE / "config" / "predictor.yaml",
        cli=prefix / "lib" / PACKAGE / "tumble-forecast",
    )
    for path in (install.executable, install.config):
        assert path.is_file(), f"missing from the install: {path}"
    assert os.access(install.executable, os.X_OK), f"not executable: {install.executable}"
    return install


class PredictorProcess:
    """The predictor executable as a child process, its output in a log file."""

    def __init__(self, install: PredictorInstall, log_path: Path, extra: list[str]) -> None:
        self.command = [
            str(install.executable),
            "--ros-args",
            "--params-file",
            str(install.config),
            # The console off unless a test turns it on (the last -p of a name wins): the
            # shipped port 8765 is one per machine, and tests of other sessions may hold it.
            "-p",
            "console.port:=0",
            *extra,
        ]
        self.log_path = log_path
        self.audit_path: Path | None = None
        self._log = log_path.open("wb")
        self.process = subprocess.Popen(
            self.command, stdout=self._log, stderr=subprocess.STDOUT, env=dict(os.environ)
        )

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def assert_running(self) -> None:
        code = self.process.poll()
        assert code is None, f"predictor exited with {code}:\n{self.log()}"

    def wait_for_log(self, text: str, timeout_s: float = WAIT_S) -> None:
        for _ in _deadline_loop(timeout_s, f"{text!r} in the predictor's log"):
            if text in self.log():
                return
            self.assert_running()
            time.sleep(0.05)

    def stop(self) -> int:
        """SIGINT (as Ctrl-C), then SIGKILL if it does not exit; returns the exit code."""
        try:
            if self.process.poll() is None:
                self.process.send_signal(signal.SIGINT)
                try:
                    self.process.wait(timeout=STOP_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    self.process.kill()
                    self.process.wait(timeout=STOP_TIMEOUT_S)
            return self.process.returncode
        finally:
            self._log.close()


@pytest.fixture(scope="module")
def predictor(
    predictor_install: PredictorInstall,
    tmp_path_factory: pytest.TempPathFactory,
    request: pytest.FixtureRequest,
) -> Iterator[PredictorProcess]:
    """The installed predictor, running; ``PREDICTOR_ARGS`` of the module are appended.

    Each module's predictor has an audit file of its own (``audit_path`` of the process), so
    that its ``seq`` starts at 1.
    """
    folder = tmp_path_factory.mktemp("predictor")
    audit = folder / "audit.jsonl"
    extra = ["-p", f"audit.path:={audit}", *getattr(request.module, "PREDICTOR_ARGS", [])]
    log_path = folder / "predictor.log"
    process = PredictorProcess(predictor_install, log_path, extra)
    process.audit_path = audit
    try:
        process.wait_for_log("ready:", timeout_s=START_TIMEOUT_S)
        yield process
    finally:
        code = process.stop()
        if process.process.returncode not in (0, -signal.SIGKILL):
            print(process.log())
    # A clean shutdown on SIGINT is part of the contract of main().
    assert code == 0, f"predictor exited with {code} on SIGINT:\n{process.log()}"


# --------------------------------------------------------------------------------------------
# The probe: the test side of DDS
# --------------------------------------------------------------------------------------------


class Probe:
    """A node in the test process that feeds the predictor and records what it publishes."""

    def __init__(self, target: str = NODE) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node("predictor_test_probe", context=self.context)
        self.target = target
        self._condition = threading.Condition()
        self._messages: dict[str, list[Any]] = {topic: [] for topic in OUTPUTS}
        self.pose_pub = self.node.create_publisher(PoseStamped, "vehicle/pose", STATE_PUB_QOS)
        self.twist_pub = self.node.create_publisher(TwistStamped, "vehicle/twist", STATE_PUB_QOS)
        self.termination_pub = self.node.create_publisher(
            Empty, "flight_termination", TERMINATION_PUB_QOS
        )
        self.stamped_pub = self.node.create_publisher(
            Header, "flight_termination/stamped", TERMINATION_PUB_QOS
        )
        self._subscriptions = [
            self.node.create_subscription(msg_type, topic, self._store(topic), qos)
            for topic, (msg_type, qos) in OUTPUTS.items()
        ]
        self.terminate_client = self.node.create_client(Trigger, f"/{target}/terminate")
        self.get_state_client = self.node.create_client(GetState, f"/{target}/get_state")
        self.change_state_client = self.node.create_client(ChangeState, f"/{target}/change_state")
        self.transitions_client = self.node.create_client(
            GetAvailableTransitions, f"/{target}/get_available_transitions"
        )
        self.parameters = AsyncParameterClient(self.node, target)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spinner = threading.Thread(target=self._spin, daemon=True)
        self._spinner.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # the context shutting down at the end of the module
            pass

    def _store(self, topic: str) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            with self._condition:
                self._messages[topic].append(msg)
                self._condition.notify_all()

        return callback

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._spinner.join(timeout=5.0)

    # -- connection --------------------------------------------------------------------
    def wait_connected(self, timeout_s: float = START_TIMEOUT_S) -> None:
        """Every probe publisher matched by the predictor and every output by a publisher."""
        publishers = [self.pose_pub, self.twist_pub, self.termination_pub, self.stamped_pub]
        for _ in _deadline_loop(timeout_s, "the predictor's endpoints to match the probe's"):
            if all(p.get_subscription_count() > 0 for p in publishers) and all(
                s.get_publisher_count() > 0 for s in self._subscriptions
            ):
                break
            time.sleep(0.02)
        if not self.terminate_client.wait_for_service(timeout_sec=timeout_s):
            raise AssertionError(f"/{self.target}/terminate did not appear")

    # -- what arrived ------------------------------------------------------------------
    def messages(self, topic: str) -> list[Any]:
        with self._condition:
            return list(self._messages[topic])

    def wait_for(
        self,
        topic: str,
        predicate: Callable[[Any], bool],
        timeout_s: float = WAIT_S,
        fresh: bool = False,
    ) -> Any:
        """The first message on ``topic`` that satisfies ``predicate``: among those received so
        far and later, or only later ones with ``fresh``."""
        deadline = time.monotonic() + timeout_s
        with self._condition:
            start = len(self._messages[topic]) if fresh else 0
            while True:
                for msg in self._messages[topic][start:]:
                    if predicate(msg):
                        return msg
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f"timed out after {timeout_s:g} s waiting on {topic}")
                self._condition.wait(timeout=min(remaining, 0.1))

    def records(self) -> list[dict[str, Any]]:
        return [json.loads(msg.data) for msg in self.messages("debris/forecast")]

    def wait_record(
        self, predicate: Callable[[dict[str, Any]], bool], timeout_s: float = WAIT_S
    ) -> dict[str, Any]:
        msg = self.wait_for("debris/forecast", lambda m: predicate(json.loads(m.data)), timeout_s)
        return json.loads(msg.data)

    def wait_diagnostic(
        self, predicate: Callable[[str, str, dict[str, str]], bool], timeout_s: float = WAIT_S
    ) -> tuple[str, str, dict[str, str]]:
        """The first ``/diagnostics`` status of the predictor published from now on for which
        ``predicate(level, message, values)`` holds; level as OK/WARN/ERROR."""
        names = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR", b"\x03": "STALE"}

        def decoded(msg: DiagnosticArray) -> tuple[str, str, dict[str, str]] | None:
            for status in msg.status:
                if status.name.startswith(f"{self.target}:"):
                    values = {kv.key: kv.value for kv in status.values}
                    return names.get(bytes(status.level), "?"), status.message, values
            return None

        def matches(msg: DiagnosticArray) -> bool:
            found = decoded(msg)
            return found is not None and predicate(*found)

        found = decoded(self.wait_for("/diagnostics", matches, timeout_s, fresh=True))
        assert found is not None
        return found

    def wait_state_received(self, stamp_s: float, timeout_s: float = WAIT_S) -> None:
        """Until the predictor's diagnostics report a paired state at ``stamp_s`` or later."""

        def has_it(level: str, message: str, values: dict[str, str]) -> bool:
            latest = values.get("latest_state_stamp_s", "")
            return latest != "" and float(latest) >= stamp_s - 1e-6

        self.wait_diagnostic(has_it, timeout_s)

    def wait_late(self, topic: str, timeout_s: float = WAIT_S) -> Any:
        """Subscribe afresh to a latched output and return the first message (the latched one)."""
        msg_type, qos = OUTPUTS[topic]
        got: list[Any] = []
        event = threading.Event()

        def callback(msg: Any) -> None:
            got.append(msg)
            event.set()

        subscription = self.node.create_subscription(msg_type, topic, callback, qos)
        try:
            if not event.wait(timeout_s):
                raise AssertionError(f"nothing latched on {topic} within {timeout_s:g} s")
            return got[0]
        finally:
            self.node.destroy_subscription(subscription)

    # -- calls -------------------------------------------------------------------------
    def _result(self, future: Any, timeout_s: float, what: str) -> Any:
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout_s):
            future.cancel()
            raise AssertionError(f"no answer to {what} within {timeout_s:g} s")
        return future.result()

    def call_terminate(self, timeout_s: float = WAIT_S) -> Trigger.Response:
        return self._result(
            self.terminate_client.call_async(Trigger.Request()), timeout_s, "~/terminate"
        )

    def lifecycle_state(self, timeout_s: float = WAIT_S) -> str:
        """The predictor's lifecycle state label (``predictor/get_state``)."""
        assert self.get_state_client.wait_for_service(timeout_sec=timeout_s)
        response = self._result(
            self.get_state_client.call_async(GetState.Request()), timeout_s, "get_state"
        )
        return str(response.current_state.label)

    def change_state(self, transition: int, timeout_s: float = 60.0) -> bool:
        """Ask for a lifecycle transition (``predictor/change_state``); whether it succeeded.

        ``transition`` is a ``lifecycle_msgs/Transition`` id (``TRANSITION_DEACTIVATE``, ...);
        configure may take a while (it warms up and starts the footprint worker).
        """
        assert self.change_state_client.wait_for_service(timeout_sec=WAIT_S)
        request = ChangeState.Request(transition=Transition(id=transition))
        response = self._result(
            self.change_state_client.call_async(request), timeout_s, "change_state"
        )
        return bool(response.success)

    def available_transitions(self, timeout_s: float = WAIT_S) -> list[str]:
        assert self.transitions_client.wait_for_service(timeout_sec=timeout_s)
        response = self._result(
            self.transitions_client.call_async(GetAvailableTransitions.Request()),
            timeout_s,
            "get_available_transitions",
        )
        return [t.transition.label for t in response.available_transitions]

    def set_parameters(self, parameters: list[Parameter], timeout_s: float = WAIT_S) -> list[Any]:
        assert self.parameters.wait_for_services(timeout_sec=timeout_s)
        response = self._result(
            self.parameters.set_parameters(parameters), timeout_s, "set_parameters"
        )
        return list(response.results)

    def get_parameter(self, name: str, timeout_s: float = WAIT_S) -> Any:
        assert self.parameters.wait_for_services(timeout_sec=timeout_s)
        response = self._result(self.parameters.get_parameters([name]), timeout_s, "get")
        return parameter_value_to_python(response.values[0])

    def describe(self, names: list[str], timeout_s: float = WAIT_S) -> list[Any]:
        assert self.parameters.wait_for_services(timeout_sec=timeout_s)
        response = self._result(self.parameters.describe_parameters(names), timeout_s, "describe")
        return list(response.descriptors)


@pytest.fixture(scope="module")
def probe(predictor: PredictorProcess) -> Iterator[Probe]:
    """A probe connected to the module's predictor."""
    node = Probe()
    try:
        node.wait_connected()
        yield node
    finally:
        node.close()


@pytest.fixture
def start_predictor(
    predictor_install: PredictorInstall, tmp_path: Path
) -> Iterator[Callable[[str, list[str]], PredictorProcess]]:
    """Start installed predictors of the test's own: ``start(name, extra_args)``, once each has
    said ``wait_for`` (default ``ready:``); whichever still runs at the end is stopped."""
    started: list[PredictorProcess] = []

    def start(name: str, extra: list[str], wait_for: str = "ready:") -> PredictorProcess:
        process = PredictorProcess(predictor_install, tmp_path / f"{name}.log", extra)
        started.append(process)
        process.wait_for_log(wait_for, timeout_s=START_TIMEOUT_S)
        return process

    try:
        yield start
    finally:
        for process in started:
            process.stop()


@pytest.fixture
def make_probe() -> Iterator[Callable[[], Probe]]:
    """Probes of the test's own, connected to the predictor that runs; closed at the end."""
    made: list[Probe] = []

    def make(connected: bool = True) -> Probe:
        probe = Probe()
        made.append(probe)
        if connected:
            probe.wait_connected()
        return probe

    try:
        yield make
    finally:
        for probe in made:
            probe.close()
