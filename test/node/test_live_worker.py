"""The footprint worker process and its client (tumble_ros/node/live_worker.py,
footprint_process.py), without ROS: the process starts and warms up, answers ticks, skips a
tick that comes while it computes, reports a refresh that fails, and is restarted when it dies.

Each test starts one real worker process (``spawn``: a fresh interpreter, a few seconds).
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tumble_ros.forecast.geojson import validate_rfc7946
from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.node.footprint_process import WARM_UP_MEMBERS, WORKER_NICENESS, LiveUpdate
from tumble_ros.node.footprint_worker import FootprintConfig
from tumble_ros.node.live_worker import LiveWorker
from tumble_ros.node.ros_parameters import PredictorConfig
from tumble_ros.parameters import default_parameters

pytestmark = pytest.mark.slow

WAIT_S = 60.0


def config(**values: object) -> FootprintConfig:
    return FootprintConfig.of(PredictorConfig.build({**default_parameters(), **values}))


def lookup(stamp_s: float) -> StateAtInstant:
    gamma = math.radians(50.0)
    state = VehicleState(
        stamp_s=stamp_s,
        position_m=np.array([0.0, 0.0, 4000.0]),
        velocity_m_s=300.0 * np.array([math.cos(gamma), 0.0, math.sin(gamma)]),
        orientation_xyzw=quaternion_from_heading_pitch(0.0, gamma),
        angular_velocity_rad_s=np.zeros(3),
    )
    return StateAtInstant(state, stamp_s, "sample", (stamp_s,), (stamp_s,), False, 0.0)


class Client:
    """A LiveWorker with what it publishes, reports and logs collected."""

    def __init__(self) -> None:
        self.updates: list[LiveUpdate] = []
        self.errors: list[tuple[str, str]] = []
        self.lines: list[str] = []
        self.changed = threading.Condition()
        self.worker = LiveWorker(self._publish, self._error, self._log)

    def _publish(self, update: LiveUpdate) -> None:
        with self.changed:
            self.updates.append(update)
            self.changed.notify_all()

    def _error(self, text: str, trace: str) -> None:
        with self.changed:
            self.errors.append((text, trace))
            self.changed.notify_all()

    def _log(self, line: str) -> None:
        with self.changed:
            self.lines.append(line)
            self.changed.notify_all()

    def wait(self, predicate: object, what: str) -> None:
        with self.changed:
            assert self.changed.wait_for(predicate, timeout=WAIT_S), what  # type: ignore[arg-type]


def niceness(pid: int) -> int:
    """The nice value of a process (field 19 of /proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[16])


def test_the_worker_warms_up_answers_ticks_and_skips_a_tick_while_busy() -> None:
    client = Client()
    warm = client.worker.start(config(**{"footprint.ensemble_size": 64}))
    try:
        # The warm-up: the base configuration, a small ensemble, a valid FeatureCollection.
        assert warm.seq == 0 and warm.ensemble_size == WARM_UP_MEMBERS
        validate_rfc7946(json.loads(warm.geojson))
        pid = client.worker.status().pid
        assert pid is not None and pid != os.getpid()
        # in the background: the idle scheduling policy, and niced
        assert os.sched_getscheduler(pid) == os.SCHED_IDLE
        assert niceness(pid) >= niceness(os.getpid()) + WORKER_NICENESS or niceness(pid) == 19

        assert client.worker.tick(lookup(100.0), 100.0)
        client.wait(lambda: len(client.updates) == 1, "the first refresh")
        first = client.updates[0]
        assert first.seq == 1 and first.ensemble_size == 64 and first.stamp_s == 100.0
        assert first.outline_enu_m.shape[0] >= 3 and first.iip_drag_enu_m is not None
        assert json.loads(first.geojson)["properties"]["refresh_seq"] == 1

        # A large ensemble keeps the worker busy (a second or more): the next tick, sent at
        # once, is skipped, not queued.
        client.worker.set_config(config(**{"footprint.ensemble_size": 4000}))
        assert client.worker.tick(lookup(100.5), 100.5)
        assert not client.worker.tick(lookup(101.0), 101.0)
        status = client.worker.status()
        assert status.skipped_busy == 1 and "still computing refresh 2" in status.last_skip_reason
        client.wait(lambda: len(client.updates) == 2, "the large refresh")
        assert client.updates[1].seq == 2 and client.updates[1].ensemble_size == 4000
        assert client.worker.status().refreshes == 2
    finally:
        client.worker.stop(timeout_s=5.0)


def test_a_failed_refresh_is_reported_and_a_killed_worker_is_restarted() -> None:
    client = Client()
    client.worker.start(config(**{"footprint.ensemble_size": 32}))
    try:
        assert client.worker.tick(lookup(10.0), 10.0, inject_fault=True)
        client.wait(lambda: client.errors, "the failed refresh's report")
        text, trace = client.errors[0]
        assert "injected fault at footprint_process" in text and "Traceback" in trace
        assert client.worker.status().failing

        assert client.worker.tick(lookup(10.5), 10.5)
        client.wait(lambda: client.updates, "a refresh after the failure")
        assert not client.worker.status().failing

        old_pid = client.worker.status().pid
        assert old_pid is not None
        os.kill(old_pid, signal.SIGKILL)
        client.wait(lambda: client.worker.status().restarts == 1, "the restart")
        status = client.worker.status()
        assert status.pid not in (None, old_pid)
        assert any("restarted" in line and str(status.pid) in line for line in client.lines)
        # the restarted worker has the configuration: it answers the next tick
        deadline = time.monotonic() + WAIT_S
        while not client.worker.tick(lookup(20.0), 20.0):
            assert time.monotonic() < deadline, client.worker.status().last_skip_reason
            time.sleep(0.05)
        client.wait(lambda: client.updates[-1].stamp_s == 20.0, "a refresh after the restart")
        assert client.updates[-1].ensemble_size == 32
    finally:
        client.worker.stop(timeout_s=5.0)


def test_a_worker_killed_during_a_refresh_skips_that_tick_and_says_why() -> None:
    client = Client()
    client.worker.start(config(**{"footprint.ensemble_size": 20000}))
    try:
        assert client.worker.tick(lookup(1.0), 1.0)
        pid = client.worker.status().pid
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        client.wait(lambda: client.worker.status().restarts == 1, "the restart")
        status = client.worker.status()
        assert f"exited with {-signal.SIGKILL} during refresh 1" in status.last_skip_reason
        assert status.skipped >= 1 and not client.updates
    finally:
        client.worker.stop(timeout_s=5.0)


def test_the_configuration_crosses_the_pipe_unchanged() -> None:
    """What the worker is sent is plain picklable data (plan: results and configurations)."""
    import pickle

    original = config()
    copy = pickle.loads(pickle.dumps(original))
    assert copy.union_key == original.union_key
    assert copy.settings == original.settings and copy.origin == original.origin
    assert copy.settings.ensemble_size == original.settings.ensemble_size


def test_a_starved_refresh_gets_the_normal_policy_until_it_is_answered(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from tumble_ros.node import footprint_process

    cpu = [0.0]
    calls: list[bool] = []
    monkeypatch.setattr(footprint_process, "process_cpu_s", lambda pid: cpu[0])
    monkeypatch.setattr(
        footprint_process,
        "set_background",
        lambda pid, background: calls.append(background) or True,
    )
    monkeypatch.setattr(footprint_process, "STARVATION_WINDOW_S", 0.01)
    guard = footprint_process.StarvationGuard(12345)
    assert not guard.check(0.0)  # the window starts
    time.sleep(0.02)
    assert not guard.check(0.5, patience_s=1.0) and calls == []  # starved, but not late yet
    time.sleep(0.02)
    assert guard.check(1.5, patience_s=1.0) and guard.promoted and calls == [False]
    time.sleep(0.02)
    assert not guard.check(1.6, patience_s=1.0) and calls == [False]  # promoted already
    guard.check(None)  # answered: back in the background
    assert not guard.promoted and calls == [False, True]
    # a late refresh that gets its processor is left alone
    assert not guard.check(0.0)
    time.sleep(0.02)
    cpu[0] += 0.02
    assert not guard.check(5.0, patience_s=1.0) and calls == [False, True]


def test_a_process_goes_into_the_background_and_back() -> None:
    import subprocess
    import sys

    from tumble_ros.node.footprint_process import set_background

    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert set_background(child.pid, True)
        assert os.sched_getscheduler(child.pid) == os.SCHED_IDLE
        assert set_background(child.pid, False)
        assert os.sched_getscheduler(child.pid) == os.SCHED_OTHER
    finally:
        child.kill()
        child.wait()
