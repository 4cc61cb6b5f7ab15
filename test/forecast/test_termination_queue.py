"""The queue that hands terminations to the worker: coalescing, overflow, idle, close."""

from __future__ import annotations

import threading
from concurrent.futures import Future

from tumble_ros.forecast.termination_queue import PendingTerminations


def test_pending_terminations_coalesce_into_the_newest() -> None:
    pending = PendingTerminations()
    first, _ = pending.submit("topic", 1.0, 1_000_000_000)
    second, _ = pending.submit("stamped", 2.0, 2_000_000_000)
    third, _ = pending.submit("service", 3.0, 3_000_000_000, Future())
    assert (first.seq, second.seq, third.seq) == (1, 2, 3)
    taken = pending.take(timeout_s=0.0)
    assert taken is not None
    newest, older = taken
    assert newest is third and older == [first, second]
    assert pending.take(timeout_s=0.0) is None
    assert pending.terminations == 3


def test_a_full_queue_hands_back_its_oldest() -> None:
    pending = PendingTerminations(max_pending=2)
    pending.submit("topic", 1.0, 1)
    pending.submit("topic", 2.0, 2)
    request, overflow = pending.submit("topic", 3.0, 3)
    assert [r.seq for r in overflow] == [1]
    taken = pending.take(timeout_s=0.0)
    assert taken is not None and taken[0] is request and [r.seq for r in taken[1]] == [2]


def test_idle_waits_until_what_was_taken_is_answered() -> None:
    pending = PendingTerminations()
    assert pending.idle and pending.wait_idle(timeout_s=0.0)
    pending.submit("topic", 1.0, 1)
    assert not pending.idle and not pending.wait_idle(timeout_s=0.01)
    assert pending.take(timeout_s=0.0) is not None
    assert not pending.idle  # taken, not yet answered
    answered: list[bool] = []
    waiter = threading.Thread(target=lambda: answered.append(pending.wait_idle(timeout_s=10.0)))
    waiter.start()
    pending.done()
    waiter.join(timeout=10.0)
    assert answered == [True] and pending.idle
    # close releases a waiter whatever is pending
    pending.submit("topic", 2.0, 2)
    waiter = threading.Thread(target=lambda: answered.append(pending.wait_idle(timeout_s=10.0)))
    waiter.start()
    pending.close()
    waiter.join(timeout=10.0)
    assert answered == [True, True]


def test_take_waits_for_a_submission_and_close_wakes_it() -> None:
    pending = PendingTerminations()
    results: list[object] = []
    worker = threading.Thread(target=lambda: results.append(pending.take(timeout_s=10.0)))
    worker.start()
    pending.submit("topic", 1.0, 1)
    worker.join(timeout=10.0)
    assert not worker.is_alive() and results[0] is not None
    waiting = threading.Thread(target=lambda: results.append(pending.take(timeout_s=10.0)))
    waiting.start()
    assert pending.close() == []
    waiting.join(timeout=10.0)
    assert not waiting.is_alive() and results[1] is None
