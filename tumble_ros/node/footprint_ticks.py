"""The footprint's ticks in the node: a timer on the node's ROS clock, the publication of what
the worker process answers, and whether the live picture is fresh.

At each tick (``footprint.rate_hz`` of the node's clock, ``use_sim_time`` honoured; only while
the node is active) the state is looked up at the tick's instant and handed to the footprint
worker's client (:class:`~tumble_ros.node.live_worker.LiveWorker`); a stale or unusable state
skips the tick and says why. Each refresh that comes back is published after the terminations
in flight (at most `HOLD_FOR_TERMINATIONS_S` of waiting), through the node's outputs.
"""

from __future__ import annotations

import time
from typing import Any

from tumble_ros.forecast.planar_state import StateError
from tumble_ros.forecast.state_history import StateUnavailableError
from tumble_ros.forecast.termination_queue import PendingTerminations
from tumble_ros.node.footprint_process import LiveUpdate
from tumble_ros.node.guard import FaultGuard, FaultInjector
from tumble_ros.node.live_worker import LiveWorker
from tumble_ros.node.outputs import ForecastOutputs
from tumble_ros.node.state_input import StateInput

#: Longest wait of a refresh's publication for the terminations in flight, s.
HOLD_FOR_TERMINATIONS_S = 5.0


class FootprintTicks:
    """The timer of the ticks and the publication of the refreshes.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its timers and clock).
    state : StateInput
        The vehicle state.
    pending : PendingTerminations
        The terminations in flight, which a refresh's publication waits for.
    guard : FaultGuard
        Keeps a fault in a tick or a publication local.
    injector : FaultInjector
        The test-only faults (``footprint_tick``, ``footprint_publish``, ``footprint_process``).
    callback_group : CallbackGroup
        The ticks' own group.
    """

    def __init__(
        self,
        node: Any,
        state: StateInput,
        pending: PendingTerminations,
        guard: FaultGuard,
        injector: FaultInjector,
        callback_group: Any,
    ) -> None:
        self._node = node
        self._state = state
        self._pending = pending
        self._guard = guard
        self._injector = injector
        self._group = callback_group
        self._timer: Any = None
        self._live: LiveWorker | None = None

    def _now_s(self) -> float:
        return float(self._node.get_clock().now().nanoseconds) * 1e-9

    def start(self, live: LiveWorker, rate_hz: float) -> None:
        """Tick at ``rate_hz`` (none at 0) for ``live``."""
        self.stop()
        self._live = live
        live.set_rate(rate_hz)
        if rate_hz > 0.0:
            self._timer = self._node.create_timer(
                1.0 / rate_hz,
                self._guard.timer("footprint_tick", self._tick),
                callback_group=self._group,
            )

    def stop(self) -> None:
        timer, self._timer = self._timer, None
        if timer is not None:
            self._node.destroy_timer(timer)

    def _tick(self) -> None:
        live = self._live
        if live is None:
            return
        self._injector.check("footprint_tick")
        now_s = self._now_s()
        try:
            lookup = self._state.lookup(now_s)
        except StateUnavailableError as exc:
            live.skip(exc.reason)
            return
        except StateError as exc:
            live.skip(f"unusable vehicle state: {exc}")
            return
        live.tick(lookup, now_s, inject_fault=self._injector.take("footprint_process"))

    def publish(self, update: LiveUpdate, outputs: ForecastOutputs, frame: str) -> None:
        """Publish a refresh (on the footprint client's thread), after the terminations in
        flight."""
        deadline = time.monotonic() + HOLD_FOR_TERMINATIONS_S

        def hold() -> None:
            self._pending.wait_idle(max(0.0, deadline - time.monotonic()))

        hold()
        self._injector.check("footprint_publish")
        outputs.live(update, frame, hold)
