"""The footprint's ticks in the node: instants on the node's ROS clock, the state at each, the
publication of what the worker process answers.

The ticks are the instants k / ``footprint.rate_hz`` of the node's clock (``use_sim_time``
honoured), whole multiples of the period, so that a replay of the same bag at any ``--rate`` with
``--clock`` ticks at the same instants. A timer of the ROS clock polls `POLLS_PER_PERIOD` times a
period and starts the tick of the newest instant the clock has passed (only while the node is
active). For that tick:

- the state is the one *at the tick's instant*, interpolated between the samples around it: the
  tick first waits (up to `STATE_GRACE_S`) for a pose and a twist stamped at or after it, which
  may still be on their way (a replay publishes ``/clock`` just before the samples of that
  time), so that its state does not depend on when they arrive;
- its look-ahead is that state ``footprint.lead_s`` ahead at the vehicle's measured acceleration
  (`~tumble_ros.forecast.live_footprint.lead_state` of the states at the tick and over the
  `ACCELERATION_SPAN_S` before it);
- the alarm's latest times to violation go with it, for the areas' colours in the GeoJSON.

A tick that cannot be computed in time is skipped and recorded, never shifted: the worker still
computes the previous one (``footprint_skipped_busy``), the state is stale or unusable, or the
clock passed the tick's instant and the next one before the poll saw it (``tick at ... missed``).
A jump of the clock back (a simulation reset, ``tumble-replay --loop --clock``) starts the ticks
again from the new time; when it is larger than the window, the worker empties the rolling union
and the node logs it. Each refresh that comes back is published after the terminations in flight
(at most `HOLD_FOR_TERMINATIONS_S` of waiting), through the node's outputs.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from tumble_ros.forecast.live_footprint import lead_state
from tumble_ros.forecast.planar_state import StateError, VehicleState
from tumble_ros.forecast.state_history import StateAtInstant, StateUnavailableError
from tumble_ros.forecast.termination_queue import PendingTerminations
from tumble_ros.node.footprint_process import LiveUpdate
from tumble_ros.node.guard import FaultGuard, FaultInjector
from tumble_ros.node.live_worker import LiveWorker
from tumble_ros.node.outputs import ForecastOutputs
from tumble_ros.node.state_input import StateInput

#: Longest wait of a refresh's publication for the terminations in flight, s.
HOLD_FOR_TERMINATIONS_S = 5.0
#: How often a period the timer looks at the clock: a tick starts within this fraction of a
#: period (and of the clock's own steps) after its instant.
POLLS_PER_PERIOD = 4
#: Longest wait of a tick for the samples at its instant, s (wall time).
STATE_GRACE_S = 0.25
#: The acceleration of the look-ahead is measured over the states of this span before the tick,
#: s, every `ACCELERATION_STEP_S`.
ACCELERATION_SPAN_S = 1.0
ACCELERATION_STEP_S = 0.25
#: More missed ticks than this in one step of the clock is a jump ahead, not missed work.
MAX_MISSED_TICKS = 100
_NS = 1_000_000_000


class FootprintTicks:
    """The footprint's ticks and the publication of the refreshes (module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its timers, clock and logger).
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
    times : callable, optional
        The alarm's latest times to violation, by area (`LiveIip.times_to_violation`).
    on_refresh : callable, optional
        Called with each refresh before it is published (`LiveIip.note_refresh`).
    """

    def __init__(
        self,
        node: Any,
        state: StateInput,
        pending: PendingTerminations,
        guard: FaultGuard,
        injector: FaultInjector,
        callback_group: Any,
        times: Callable[[], tuple[tuple[str, float | None], ...]] = tuple,
        on_refresh: Callable[[LiveUpdate], None] = lambda update: None,
    ) -> None:
        self._node = node
        self._state = state
        self._pending = pending
        self._guard = guard
        self._injector = injector
        self._group = callback_group
        self._times = times
        self._on_refresh = on_refresh
        self._timer: Any = None
        self._live: LiveWorker | None = None
        self._period_ns = 0
        self._last_index: int | None = None
        self._lead_s = 0.0
        self._max_age_s = 1.0
        self._stopping = threading.Event()

    def _now_ns(self) -> int:
        return int(self._node.get_clock().now().nanoseconds)

    def start(self, live: LiveWorker, rate_hz: float) -> None:
        """Tick at ``rate_hz`` (none at 0) for ``live``."""
        self.stop()
        self._stopping.clear()
        self._live = live
        live.set_rate(rate_hz)
        self._last_index = None
        if rate_hz > 0.0:
            self._period_ns = max(1, round(_NS / rate_hz))
            self._timer = self._node.create_timer(
                self._period_ns / _NS / POLLS_PER_PERIOD,
                self._guard.timer("footprint_tick", self._poll),
                callback_group=self._group,
            )

    def stop(self) -> None:
        self._stopping.set()
        timer, self._timer = self._timer, None
        if timer is not None:
            self._node.destroy_timer(timer)

    def set_settings(self, lead_s: float, max_age_s: float) -> None:
        """``footprint.lead_s`` and ``state.max_age_s`` of the configuration."""
        self._lead_s, self._max_age_s = float(lead_s), float(max_age_s)

    # -- the ticks -----------------------------------------------------------------------
    def _poll(self) -> None:
        live, period = self._live, self._period_ns
        if live is None or period <= 0:
            return
        now_ns = self._now_ns()
        index = now_ns // period
        last = self._last_index
        if last is not None and index == last:
            return
        if last is not None and index < last:
            self._node.get_logger().info(
                f"footprint ticks: the clock went back by {(last - index) * period / _NS:.3f} s "
                "(a simulation reset or a looping replay): ticking again from "
                f"{index * period / _NS:.3f} s"
            )
        elif last is not None and 1 < index - last <= MAX_MISSED_TICKS + 1:
            missed = index - last - 1
            live.skip(
                f"{missed} tick(s) up to {(index - 1) * period / _NS:.3f} s missed: the node's "
                "clock passed them before a poll saw them",
                count=missed,
            )
        self._last_index = index
        self._tick(live, index * period)

    def _tick(self, live: LiveWorker, tick_ns: int) -> None:
        self._injector.check("footprint_tick")
        tick_s = tick_ns / _NS
        self._state.await_state_after(tick_s, self._max_age_s, STATE_GRACE_S, self._stopping)
        try:
            lookup = self._state.lookup(tick_s)
        except StateUnavailableError as exc:
            live.skip(exc.reason)
            return
        except StateError as exc:
            live.skip(f"unusable vehicle state: {exc}")
            return
        live.tick(
            lookup,
            tick_s,
            inject_fault=self._injector.take("footprint_process"),
            lead=self._lead(lookup),
            times_to_violation=self._times(),
        )

    def _lead(self, lookup: StateAtInstant) -> VehicleState | None:
        """The tick's state ``footprint.lead_s`` ahead, or None (no look-ahead, or too few
        states to measure the acceleration: the tick's own footprint alone)."""
        if self._lead_s <= 0.0:
            return None
        states = [lookup.state]
        steps = round(ACCELERATION_SPAN_S / ACCELERATION_STEP_S)
        for k in range(1, steps + 1):
            try:
                states.append(self._state.lookup(lookup.stamp_s - k * ACCELERATION_STEP_S).state)
            except StateError:  # before the history: measure over what there is
                break
        if len(states) < 2:
            return None
        try:
            return lead_state(states, self._lead_s)
        except ValueError:
            return None

    # -- the refreshes -------------------------------------------------------------------
    def publish(self, update: LiveUpdate, outputs: ForecastOutputs, frame: str) -> None:
        """Publish a refresh (on the footprint client's thread), after the terminations in
        flight."""
        deadline = time.monotonic() + HOLD_FOR_TERMINATIONS_S

        def hold() -> None:
            self._pending.wait_idle(max(0.0, deadline - time.monotonic()))

        if update.reset:
            self._node.get_logger().warning(
                f"rolling footprint reset at {update.tick_stamp_s:.3f} s: the node's clock went "
                "back by more than footprint.window_s (a simulation reset or a looping replay)"
            )
        self._on_refresh(update)
        hold()
        self._injector.check("footprint_publish")
        outputs.live(update, frame, hold)
