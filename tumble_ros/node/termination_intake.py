"""Terminations in: ``flight_termination``, ``flight_termination/stamped`` and ``~/terminate``.

Each termination is stamped with its instant and given its seq here, in every lifecycle state:

- ``flight_termination`` (``std_msgs/Empty``) terminates at the message's reception: on the
  system clock the middleware's receive timestamp (``MessageInfo.received_timestamp``), so that
  a termination that waited in the reader's queue behind other callbacks keeps its instant;
  under ``use_sim_time`` there is no simulated reception stamp, so it is the ROS clock when
  the callback starts;
- ``flight_termination/stamped`` (``std_msgs/Header``) terminates at ``header.stamp``;
- ``~/terminate`` (``std_srvs/Trigger``) terminates at the ROS clock when its callback starts
  and answers with the forecast's one-line summary, or why not.

While the node is active a termination is queued for the termination worker
(:mod:`tumble_ros.node.termination_worker`); otherwise it is recorded at once with the lifecycle
state as its status (``inactive``, ``unconfigured``) and ``~/terminate`` answers so. A further
way to terminate is one more handler here that calls :meth:`TerminationIntake.submit`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any

from std_msgs.msg import Empty, Header
from std_srvs.srv import Trigger

from tumble_ros.forecast.termination_queue import (
    PendingTerminations,
    TerminationRequest,
    TerminationSource,
)
from tumble_ros.forecast.termination_record import RecordContext, parameters_hash
from tumble_ros.node import conversions
from tumble_ros.node.guard import FaultInjector
from tumble_ros.node.ros_parameters import NODE_ONLY_PARAMETERS
from tumble_ros.node.termination_worker import (
    Outcome,
    Recorder,
    not_active_reason,
    not_active_status,
    record_context,
)
from tumble_ros.parameters import ParameterValue

#: How long a ``~/terminate`` call waits for its forecast before answering that it timed out, s.
SERVICE_TIMEOUT_S = 30.0
_SERVICE_POLL_S = 0.1


class TerminationIntake:
    """Stamps, numbers and hands on every termination.

    Parameters
    ----------
    clock : callable
        The node's clock (``node.get_clock``).
    pending : PendingTerminations
        The termination worker's queue.
    recorder : Recorder
        Records the terminations that are not queued.
    lifecycle : callable
        The lifecycle state's label.
    context : callable
        The record context of the configured node, or None when it is not configured.
    values : callable
        The current parameter values (for the record context of an unconfigured node).
    injector : FaultInjector
        The test-only faults (``termination_callback``).
    stopping : threading.Event
        Set when the node shuts down (a waiting ``~/terminate`` call answers at once).
    report : callable
        Publishes the diagnostics if they changed.
    """

    def __init__(
        self,
        clock: Callable[[], Any],
        pending: PendingTerminations,
        recorder: Recorder,
        lifecycle: Callable[[], str],
        context: Callable[[], RecordContext | None],
        values: Callable[[], Mapping[str, ParameterValue]],
        injector: FaultInjector,
        stopping: threading.Event,
        report: Callable[[], None],
    ) -> None:
        self._clock = clock
        self._pending = pending
        self._recorder = recorder
        self._lifecycle = lifecycle
        self._context = context
        self._values = values
        self._injector = injector
        self._stopping = stopping
        self._report = report
        self.lock = threading.Lock()

    def reception(self, info: Mapping[str, Any] | None) -> tuple[int, float]:
        """The reception instant (ROS clock ns) and its monotonic time (for the latency)."""
        clock = self._clock()
        now_ns = clock.now().nanoseconds
        now_monotonic = time.monotonic()
        if not getattr(clock, "ros_time_is_active", False) and info is not None:
            received_ns = int(info.get("received_timestamp", 0) or 0)
            if 0 < received_ns <= now_ns:
                return received_ns, now_monotonic - (now_ns - received_ns) * 1e-9
        return now_ns, now_monotonic

    # -- the inputs ----------------------------------------------------------------------
    def on_termination(self, msg: Empty, info: Mapping[str, Any]) -> None:
        stamp_ns, received_s = self.reception(info)
        self.submit("topic", stamp_ns, received_s)
        self._injector.check("termination_callback")

    def on_stamped_termination(self, msg: Header, info: Mapping[str, Any]) -> None:
        _, received_s = self.reception(info)
        self.submit("stamped", conversions.time_to_nanoseconds(msg.stamp), received_s)
        self._injector.check("termination_callback")

    def on_terminate_service(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        reply: Future[Outcome] = Future()
        stamp_ns, received_s = self.reception(None)
        termination = self.submit("service", stamp_ns, received_s, reply)
        deadline = time.monotonic() + SERVICE_TIMEOUT_S
        while True:
            try:
                outcome = reply.result(timeout=_SERVICE_POLL_S)
                break
            except FutureTimeout:
                if self._stopping.is_set():
                    response.success = False
                    response.message = (
                        f"seq {termination.seq}: the node is shutting down (the termination is "
                        "recorded)"
                    )
                    return response
                if time.monotonic() > deadline:
                    response.success = False
                    response.message = (
                        f"seq {termination.seq}: no forecast within {SERVICE_TIMEOUT_S:g} s "
                        "(it will still be published)"
                    )
                    return response
        response.success = outcome.success
        response.message = outcome.summary
        return response

    # -- queue or record -----------------------------------------------------------------
    def submit(
        self,
        source: TerminationSource,
        stamp_ns: int,
        received_s: float,
        reply: Future[Outcome] | None = None,
    ) -> TerminationRequest:
        """Queue a termination for the worker; while not active, record it at once."""
        stamp_s = conversions.nanoseconds_to_seconds(stamp_ns)
        with self.lock:
            context = self._context()
            lifecycle = self._lifecycle()
            if context is not None and lifecycle == "active":
                request, overflow = self._pending.submit(
                    source, stamp_s, stamp_ns, reply, received_s
                )
            else:
                request = TerminationRequest(
                    self._pending.next_seq(), source, stamp_s, stamp_ns, reply, received_s
                )
                overflow = []
        if context is not None and lifecycle == "active":
            for old in overflow:
                # Rare: more terminations waiting than the queue holds. The oldest is answered
                # by whatever answers the newest.
                self._recorder.finish_coalesced(old, request.seq, None, context)
            return request
        if context is None:
            values = self._values()
            forecast = {k: v for k, v in values.items() if k not in NODE_ONLY_PARAMETERS}
            context = record_context(values, parameters_hash(forecast))
        self._recorder.finish(
            request, not_active_status(lifecycle), not_active_reason(lifecycle), context
        )
        self._report()
        return request
