"""Soak, reduced for CI: bench/soak.py's replay against the running predictor (docs/robustness.md).

100 Hz state of a circling vehicle at 20x real time, a stamped termination every 10 s of state
time, the node on ``use_sim_time`` with ``/clock`` following the state (so that the rolling
footprint refreshes as it would live, in the node's worker process): the node keeps running,
every termination has its record (``seq`` without gaps), and the resident memory (VmRSS) of the
node's process and of its footprint worker process grows by less than 20 MB after a 20 s
warm-up. By default 60 s of state
after the warm-up (about 4 s of wall time); ``TUMBLE_SOAK_STATE_S`` sets another length,
``TUMBLE_SOAK_SPEEDUP`` another rate.
``python bench/soak.py`` runs the full 30 minutes and prints memory and latency per minute.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]
# appended by conftest's predictor fixture. The intact vehicle: the refresh cost the soak's
# pace was set for (a refresh of the breakup's pieces takes about 13 times the integration,
# docs/model.md, longer than a 2 Hz tick lasts at 20x).
PREDICTOR_ARGS = ["-p", "use_sim_time:=true", "-p", "ensemble.debris_catalogue:=''"]

STATE_S = float(os.environ.get("TUMBLE_SOAK_STATE_S", "60"))
SPEEDUP = float(os.environ.get("TUMBLE_SOAK_SPEEDUP", "20"))
WARMUP_S = 20.0
MAX_GROWTH_MB = 20.0


def _bench_soak() -> ModuleType:
    bench = Path(__file__).resolve().parents[2] / "bench"
    if str(bench) not in sys.path:
        sys.path.append(str(bench))  # soak.py imports predictor_process from beside it
    path = bench / "soak.py"
    spec = importlib.util.spec_from_file_location("bench_soak", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_the_node_survives_a_long_accelerated_replay(predictor: Any, probe: Any) -> None:
    soak = _bench_soak()
    settings = soak.SoakSettings(
        state_s=STATE_S, speedup=SPEEDUP, warmup_s=WARMUP_S, max_growth_mb=MAX_GROWTH_MB
    )
    pid = predictor.process.pid
    io = soak.SoakIO(
        publish_pose=probe.pose_pub.publish,
        publish_twist=probe.twist_pub.publish,
        publish_stamped=probe.stamped_pub.publish,
        records=probe.records,
        rss_kb=lambda: soak.rss_kb(pid),
        running=lambda: predictor.process.poll() is None,
        worker_rss_kb=lambda: soak.worker_rss(pid),
    )
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    clock = probe.node.create_publisher(
        Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    )
    io.publish_clock = clock.publish
    refreshes: list[str] = []
    footprint = probe.node.create_subscription(
        String,
        "debris/footprint_geojson",
        lambda msg: refreshes.append(msg.data),
        QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        ),
    )
    lines: list[Any] = []
    summary = soak.run_soak(settings, io, report=lines.append)
    report = "\n".join([*map(str, lines), str(summary)])
    print(report)
    predictor.assert_running()
    total = round((WARMUP_S + STATE_S) * settings.rate_hz)
    expected = (total - 1) // round(settings.termination_every_s * settings.rate_hz)
    assert summary.samples == total, report
    assert summary.terminations == expected, report
    assert summary.answered == summary.terminations and not summary.seq_gaps, report
    # At 20x the node takes 4000 state messages a second; its best-effort readers drop some,
    # and on a loaded machine pose and twist can drift more than state.max_age_s apart: a
    # termination then is stale_state, answered all the same.
    assert set(summary.statuses) <= {"ok", "coalesced", "stale_state"}, report
    assert summary.statuses["ok"] >= summary.terminations // 2, report
    assert summary.growth_mb < MAX_GROWTH_MB, report
    # the footprint worker process's too
    assert summary.worker_growth_mb is not None, report
    assert summary.worker_growth_mb < MAX_GROWTH_MB, report
    # the rolling footprint refreshed meanwhile (2 Hz of wall time): at the node's sim clock
    # the state was fresh
    assert len(refreshes) >= 3 and '"FeatureCollection"' in refreshes[-1], len(refreshes)
    probe.node.destroy_subscription(footprint)
    probe.node.destroy_publisher(clock)
