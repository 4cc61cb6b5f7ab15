"""The footprint worker's hang watch (`HangWatch`) on real processes: a blocked process is hung
after the stall time, a runaway after its processor-time budget, a busy one within its budget
is not.

The stall and budget times are a few tenths of a second so that the test is quick; the
processes are real children, read through /proc as the node reads its worker.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from tumble_ros.node.footprint_process import HangWatch, process_runnable

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

#: The busy child: a loop that never sleeps.
BUSY = [sys.executable, "-c", "while True: pass"]
#: The blocked child: asleep (state S) until killed.
BLOCKED = [sys.executable, "-c", "import time; time.sleep(60)"]


def poll_until(watch: HangWatch, seconds: float) -> tuple[bool, float]:
    """Poll ``watch.hung()`` every 20 ms for at most ``seconds``; (hung, when), s after start."""
    began = time.monotonic()
    while time.monotonic() - began < seconds:
        if watch.hung():
            return True, time.monotonic() - began
        time.sleep(0.02)
    return False, seconds


@pytest.fixture
def child(request: pytest.FixtureRequest):
    process = subprocess.Popen(request.param)
    time.sleep(0.3)  # past the interpreter's start-up
    yield process
    process.kill()
    process.wait()


@pytest.mark.parametrize("child", [BLOCKED], indirect=True)
def test_a_blocked_worker_is_hung_after_the_stall_time(child: subprocess.Popen) -> None:
    assert not process_runnable(child.pid)
    watch = HangWatch(child.pid, stalled_s=0.3, runaway_cpu_s=100.0)
    watch.start()
    hung, after = poll_until(watch, 5.0)
    assert hung and after >= 0.3


@pytest.mark.parametrize("child", [BUSY], indirect=True)
def test_a_busy_worker_within_its_budget_is_not_hung(child: subprocess.Popen) -> None:
    watch = HangWatch(child.pid, stalled_s=0.2, runaway_cpu_s=100.0)
    watch.start()
    hung, _ = poll_until(watch, 1.0)
    assert not hung


@pytest.mark.parametrize("child", [BUSY], indirect=True)
def test_a_runaway_is_hung_past_its_processor_time(child: subprocess.Popen) -> None:
    watch = HangWatch(child.pid, stalled_s=100.0, runaway_cpu_s=0.2)
    watch.start()
    hung, _ = poll_until(watch, 20.0)  # 0.2 s of processor time, however loaded the machine
    assert hung


@pytest.mark.parametrize("child", [BLOCKED], indirect=True)
def test_no_refresh_in_progress_is_never_hung(child: subprocess.Popen) -> None:
    watch = HangWatch(child.pid, stalled_s=0.0, runaway_cpu_s=0.0)
    assert not watch.hung()
    watch.start()
    watch.stop()
    assert not watch.hung()
