"""The queue that hands terminations to the forecasting worker.

Receivers (the node's callbacks and service) submit terminations as they arrive; the worker takes
the newest pending one and answers the older ones with it (coalesced), so that terminations that
pile up while a forecast runs never queue up a backlog of stale forecasts. Thread-safe; no ROS
here. Stamps are float seconds of the ROS clock.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, Literal

TerminationSource = Literal["topic", "stamped", "service"]


@dataclass(eq=False)
class TerminationRequest:
    """One termination waiting for its forecast.

    Attributes
    ----------
    seq : int
        Sequence number, counting every termination from 1.
    source : {'topic', 'stamped', 'service'}
        How it arrived.
    stamp_s : float
        The termination instant, s (ROS clock).
    stamp_ns : int
        The same, integer nanoseconds.
    reply : concurrent.futures.Future or None
        Resolved by the worker when the forecast that answers this termination is done (for a
        service call waiting on it).
    received_s : float
        When it was submitted, s on the monotonic clock (for the latency in the record).
    """

    seq: int
    source: TerminationSource
    stamp_s: float
    stamp_ns: int
    reply: Future[Any] | None = field(default=None, repr=False)
    received_s: float = field(default_factory=time.monotonic)


class PendingTerminations:
    """The terminations received and not yet forecast; thread-safe.

    Receivers call :meth:`submit`; the worker calls :meth:`take`, which hands over the newest
    pending termination to forecast and the older ones, which that forecast answers (coalesced),
    and :meth:`done` once it has answered them. At most ``max_pending`` wait: beyond that the
    oldest is handed back by :meth:`submit` at once, coalesced into the termination just
    submitted. Other work that must not get ahead of a termination (the footprint refresh) waits
    for :meth:`wait_idle`.

    Parameters
    ----------
    max_pending : int, optional
        Most terminations waiting at once.
    first_seq : int, optional
        The seq of the first termination (a restarted node continues its audit trail's).
    """

    def __init__(self, max_pending: int = 64, first_seq: int = 1) -> None:
        if max_pending < 1:
            raise ValueError(f"max_pending must be at least 1, got {max_pending!r}")
        self._max_pending = max_pending
        self._pending: list[TerminationRequest] = []
        lock = threading.Lock()
        # Two conditions on one lock: a submission wakes the worker only, an answered batch
        # the waiters of wait_idle only.
        self._condition = threading.Condition(lock)
        self._idle = threading.Condition(lock)
        self._taken = False
        self._next_seq = int(first_seq)
        self._count = 0
        self._closed = False

    @property
    def terminations(self) -> int:
        """How many terminations were submitted (or given a seq by `next_seq`)."""
        with self._condition:
            return self._count

    def skip_to(self, first_seq: int) -> None:
        """Let the next seq be at least ``first_seq`` (an audit trail opened late says so)."""
        with self._condition:
            self._next_seq = max(self._next_seq, int(first_seq))

    def next_seq(self) -> int:
        """Take a seq for a termination that is recorded without being queued."""
        with self._condition:
            seq = self._next_seq
            self._next_seq += 1
            self._count += 1
            return seq

    def submit(
        self,
        source: TerminationSource,
        stamp_s: float,
        stamp_ns: int,
        reply: Future[Any] | None = None,
        received_s: float | None = None,
    ) -> tuple[TerminationRequest, list[TerminationRequest]]:
        """Queue a termination; ``received_s`` (monotonic s) defaults to now.

        Returns
        -------
        TerminationRequest
            The queued termination, with its seq.
        list of TerminationRequest
            Older terminations pushed out of a full queue: coalesced into the new one.
        """
        with self._condition:
            request = TerminationRequest(self._next_seq, source, stamp_s, stamp_ns, reply)
            if received_s is not None:
                request.received_s = received_s
            self._next_seq += 1
            self._count += 1
            self._pending.append(request)
            overflow: list[TerminationRequest] = []
            while len(self._pending) > self._max_pending:
                overflow.append(self._pending.pop(0))
            self._condition.notify()
            return request, overflow

    def take(
        self, timeout_s: float | None = None
    ) -> tuple[TerminationRequest, list[TerminationRequest]] | None:
        """Wait for terminations; return the newest and the older ones it answers.

        Returns None on timeout or once closed.
        """
        with self._condition:
            if not self._condition.wait_for(lambda: self._pending or self._closed, timeout_s):
                return None
            if self._closed:
                return None
            pending, self._pending = self._pending, []
            self._taken = True
        return pending[-1], pending[:-1]

    def done(self) -> None:
        """The worker has answered what it took last."""
        with self._condition:
            self._taken = False
            self._idle.notify_all()

    @property
    def idle(self) -> bool:
        """Nothing waiting and nothing being forecast."""
        with self._condition:
            return not self._pending and not self._taken

    def wait_idle(self, timeout_s: float | None = None) -> bool:
        """Wait until nothing is waiting or being forecast (or closed); False on timeout."""
        with self._condition:
            return self._idle.wait_for(
                lambda: self._closed or (not self._pending and not self._taken), timeout_s
            )

    def close(self) -> list[TerminationRequest]:
        """Stop: wake the worker and the waiters; return the terminations still waiting."""
        with self._condition:
            self._closed = True
            pending, self._pending = self._pending, []
            self._condition.notify_all()
            self._idle.notify_all()
            return pending
