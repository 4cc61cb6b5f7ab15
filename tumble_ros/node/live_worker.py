"""The node's side of the footprint worker process: the ticks, the answers, the restarts.

:class:`LiveWorker` starts the process (:mod:`tumble_ros.node.footprint_process`) and waits for
its warm-up. At each tick of the node's timer (``footprint.rate_hz`` of the node's ROS clock,
``use_sim_time`` honoured) the node looks the state up at the tick and hands it to
:meth:`LiveWorker.tick`, which sends it with the configuration's version (and the configuration
itself when it changed). A tick that comes while the worker still computes the previous one is
skipped and counted (``footprint_skipped_busy``): never queued, never shifted. A thread of the
client (``footprint-client``) waits for the answers and hands each refresh to the node to publish.
When the process dies (or hangs: `WATCHDOG_S` without progress on one refresh, or a runaway
beyond `RUNAWAY_CPU_S` of processor time, :class:`~tumble_ros.node.footprint_process.HangWatch`;
a worker merely starved of a processor is not hung), that thread starts a new
one, sends it the configuration and counts the restart (``footprint_worker_restarts``, a log
line); the tick in progress is skipped, and says why. A refresh that fails in the worker is a
fault of its own (``footprint_process``), counted and logged with the worker's traceback. The
same thread keeps the background worker from starving on a busy machine
(:class:`~tumble_ros.node.footprint_process.StarvationGuard`, ``footprint_worker_starved``).
"""

from __future__ import annotations

import math
import multiprocessing
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from tumble_ros.forecast.planar_state import VehicleState
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.node.footprint_process import (
    WORKER_NICENESS,
    HangWatch,
    LiveUpdate,
    RefreshRequest,
    StarvationGuard,
    serve,
)
from tumble_ros.node.footprint_worker import FootprintConfig

#: How long the worker may take to start and warm up, s (a fresh interpreter, numba's cached
#: kernels, the warm-up refresh).
START_TIMEOUT_S = 120.0
#: A refresh in which the worker neither used a processor nor waited for one for this long is
#: taken for a hung worker: it is restarted, s.
WATCHDOG_S = 60.0
#: A refresh that used more processor time than this is taken for a runaway: it is restarted, s.
RUNAWAY_CPU_S = 120.0
#: Wait before starting a worker again after a start failed, s (doubles up to 30 s).
RESTART_BACKOFF_S = 1.0
#: How long a restart of the worker keeps the diagnostics at WARN, s.
RESTART_WARN_S = 10.0
#: A refresh computing for longer than this (wall s), and than this many periods, is a WARN.
SLOW_REFRESH_S = 2.0
SLOW_REFRESH_PERIODS = 5.0
_POLL_S = 0.2


# --------------------------------------------------------------------------------------------
# The client, in the node's process
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LiveStatus:
    """The footprint worker's state, for ``/diagnostics``. Stamps are ROS clock seconds."""

    rate_hz: float
    ensemble_size: int
    pid: int | None
    restarts: int
    refreshes: int
    skipped: int
    skipped_busy: int
    errors: int
    refreshing: bool
    last_skip_reason: str
    last_error: str
    last_started_stamp_s: float | None
    last_refresh_stamp_s: float | None
    last_refresh_time_s: float | None
    states_in_window: int
    failing: bool
    restarted_at: float  # monotonic s of the last restart
    busy_s: float | None  # how long the refresh in progress has been computing, s
    starved: int  # refreshes the worker was starved during (and given its normal share)


class WorkerStartError(RuntimeError):
    """The worker process did not start or warm up; the message says why."""


class LiveWorker:
    """The node's side of the footprint worker process (see the module docstring).

    Parameters
    ----------
    publish : callable
        ``publish(update)``: publish a refresh; called on the client's thread.
    report_error : callable
        ``report_error(text, trace)``: a refresh failed in the worker (a fault: health, log).
    log : callable
        ``log(text)``: a line worth an INFO log (a restart).
    niceness : int, optional
        Added to the worker process's nice value.
    """

    def __init__(
        self,
        publish: Callable[[LiveUpdate], None],
        report_error: Callable[[str, str], None],
        log: Callable[[str], None],
        niceness: int = WORKER_NICENESS,
    ) -> None:
        self._publish = publish
        self._report_error = report_error
        self._log = log
        self._niceness = niceness
        self._context = multiprocessing.get_context("spawn")
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._process: Any = None
        self._connection: Connection | None = None
        self._thread: threading.Thread | None = None
        self._config: FootprintConfig | None = None
        self._version = 0
        self._sent_version = -1
        self._busy_since: float | None = None
        self._busy_seq: int | None = None
        self._restarting = False
        self._starvation: StarvationGuard | None = None
        self._hang: HangWatch | None = None
        # Behind the lock (read by diagnostics):
        self._starved = 0
        self._pid: int | None = None
        self._restarts = 0
        self._restarted_at = -math.inf
        self._rate_hz = 0.0
        self._seq = 0
        self._refreshes = 0
        self._skipped = 0
        self._skipped_busy = 0
        self._errors = 0
        self._last_skip_reason = ""
        self._last_error = ""
        self._last_started_stamp_s: float | None = None
        self._last_refresh_stamp_s: float | None = None
        self._last_refresh_time_s: float | None = None
        self._states_in_window = 0
        self._failing = False

    # -- life cycle ----------------------------------------------------------------------
    def start(self, config: FootprintConfig, timeout_s: float = START_TIMEOUT_S) -> LiveUpdate:
        """Start the worker with ``config`` and wait until it has warmed up.

        Returns
        -------
        LiveUpdate
            The warm-up refresh (for the node's first pass of its output path).

        Raises
        ------
        WorkerStartError
            If it does not come up within ``timeout_s``.
        """
        with self._lock:
            self._config = config
            self._version += 1
        warm = self._spawn(timeout_s)
        self._thread = threading.Thread(target=self._receive, name="footprint-client", daemon=True)
        self._thread.start()
        return warm

    def _spawn(self, timeout_s: float) -> LiveUpdate:
        """A new process, configured and warmed up; the old one (if any) is gone already."""
        ours, theirs = self._context.Pipe(duplex=True)
        process = self._context.Process(
            target=serve, args=(theirs, self._niceness), name="tumble-footprint", daemon=True
        )
        process.start()
        theirs.close()  # so that the worker's end closing is seen here as the pipe's end
        with self._lock:
            config, version = self._config, self._version
        assert config is not None
        try:
            ours.send(("config", version, config))
            deadline = time.monotonic() + timeout_s
            while not ours.poll(_POLL_S):
                if not process.is_alive():
                    raise WorkerStartError(
                        f"the footprint worker exited with {process.exitcode} while starting"
                    )
                if time.monotonic() > deadline or self._stopping.is_set():
                    raise WorkerStartError(f"the footprint worker did not start in {timeout_s:g} s")
            kind, pid, warm, _ = ours.recv()
        except (EOFError, OSError, WorkerStartError) as exc:
            process.kill()
            process.join(timeout=5.0)
            ours.close()
            if isinstance(exc, WorkerStartError):
                raise
            raise WorkerStartError(
                f"the footprint worker exited with {process.exitcode} while starting"
            ) from None
        assert kind == "ready"
        with self._lock:
            self._process, self._connection = process, ours
            self._pid, self._sent_version = int(pid), version
            self._busy_since = self._busy_seq = None
            self._starvation = StarvationGuard(int(pid))
            self._hang = HangWatch(int(pid), WATCHDOG_S, RUNAWAY_CPU_S)
        return warm  # type: ignore[no-any-return]

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop the worker: ask, then terminate, then kill; the refresh in progress is dropped."""
        self._stopping.set()
        with self._lock:
            process, connection = self._process, self._connection
            self._process = self._connection = None
        if connection is not None:
            try:
                connection.send(("stop",))
            except OSError:
                pass
        if process is not None:
            process.join(timeout=timeout_s / 2)
            if process.is_alive():
                process.terminate()
                process.join(timeout=timeout_s / 4)
            if process.is_alive():
                process.kill()
                process.join(timeout=timeout_s / 4)
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
        if connection is not None:
            connection.close()

    # -- ticks ---------------------------------------------------------------------------
    def set_rate(self, rate_hz: float) -> None:
        with self._lock:
            self._rate_hz = rate_hz

    def set_config(self, config: FootprintConfig) -> None:
        """The configuration of the next refreshes (sent with the next tick)."""
        with self._lock:
            if config is not self._config:
                self._config = config
                self._version += 1

    def skip(self, reason: str, busy: bool = False, count: int = 1) -> None:
        """``count`` ticks that were not computed, and why."""
        with self._lock:
            self._skipped += count
            if busy:
                self._skipped_busy += count
            self._last_skip_reason = reason

    def tick(
        self,
        lookup: StateAtInstant,
        tick_stamp_s: float,
        inject_fault: bool = False,
        lead: VehicleState | None = None,
        times_to_violation: tuple[tuple[str, float | None], ...] = (),
    ) -> bool:
        """Send the refresh of one tick (its state, the state's look-ahead, the alarm's times
        to violation); False when it is skipped (the worker is busy).

        Raises
        ------
        OSError
            If the pipe is broken (the client's thread restarts the worker).
        """
        with self._lock:
            if self._restarting or self._connection is None:
                reason = "the footprint worker is restarting"
            elif self._busy_since is not None:
                reason = f"the footprint worker is still computing refresh {self._busy_seq}"
            else:
                reason = ""
            if reason:
                self._skipped += 1
                self._skipped_busy += 1
                self._last_skip_reason = reason
                return False
            connection = self._connection
            assert connection is not None
            self._seq += 1
            seq = self._seq
            try:
                if self._sent_version != self._version:
                    assert self._config is not None
                    connection.send(("config", self._version, self._config))
                    self._sent_version = self._version
                request = RefreshRequest(
                    seq,
                    self._version,
                    lookup,
                    tick_stamp_s,
                    inject_fault,
                    lead=lead,
                    times_to_violation=times_to_violation,
                )
                connection.send(("refresh", request))
            except (OSError, EOFError):  # the worker died: the client's thread restarts it
                self._skipped += 1
                self._last_skip_reason = "the footprint worker's pipe is broken: restarting"
                return False
            self._busy_since, self._busy_seq = time.monotonic(), seq
            if self._hang is not None:
                self._hang.start()
            self._last_started_stamp_s = tick_stamp_s
        return True

    # -- answers -------------------------------------------------------------------------
    def _receive(self) -> None:
        backoff = RESTART_BACKOFF_S
        while not self._stopping.is_set():
            with self._lock:
                connection, process = self._connection, self._process
                busy_since, hang = self._busy_since, self._hang
            if connection is None or process is None:
                if self._stopping.wait(_POLL_S):
                    return
                continue
            try:
                if not connection.poll(_POLL_S):
                    self._guard_starvation(
                        None if busy_since is None else time.monotonic() - busy_since
                    )
                    hung = busy_since is not None and hang is not None and hang.hung()
                    if process.is_alive() and not hung:
                        continue
                    raise EOFError("hung" if hung else "exited")
                message = connection.recv()
            except (EOFError, OSError) as exc:
                if self._stopping.is_set():
                    return
                if not self._restart(process, str(exc)):
                    if self._stopping.wait(backoff):
                        return
                    backoff = min(30.0, 2 * backoff)
                else:
                    backoff = RESTART_BACKOFF_S
                continue
            try:
                self._handle(message)
            except Exception as exc:  # the thread outlives any one answer
                self._report_error(f"{type(exc).__name__}: {exc}", traceback.format_exc())

    def _guard_starvation(self, busy_s: float | None) -> None:
        """Give a starved worker its normal share once the refresh is late (the same patience
        as the WARN of a refresh long in the making)."""
        starvation = self._starvation
        with self._lock:
            rate = self._rate_hz
        patience = max(SLOW_REFRESH_S, SLOW_REFRESH_PERIODS / rate) if rate > 0 else SLOW_REFRESH_S
        if starvation is not None and starvation.check(busy_s, patience):
            with self._lock:
                self._starved += 1

    def _handle(self, message: tuple[Any, ...]) -> None:
        kind = message[0]
        with self._lock:
            self._busy_since = self._busy_seq = None
            if self._hang is not None:
                self._hang.stop()
        self._guard_starvation(None)
        if kind == "update":
            update: LiveUpdate = message[1]
            self._publish(update)
            with self._lock:
                self._refreshes += 1
                self._failing = False
                self._last_refresh_stamp_s = update.stamp_s
                self._last_refresh_time_s = update.refresh_time_s
                self._states_in_window = update.states_in_window
        elif kind == "skipped":
            self.skip(message[2])
        elif kind == "failed":
            with self._lock:
                self._errors += 1
                self._failing = True
                self._last_error = message[2]
            self._report_error(message[2], message[3])

    def _restart(self, process: Any, why: str) -> bool:
        """Replace a worker that died (or hung); False when the new one did not start."""
        with self._lock:
            self._restarting = True
            lost = self._busy_seq
            self._busy_since = self._busy_seq = None
            connection, self._connection, self._process = self._connection, None, None
        if process.is_alive():  # hung
            process.kill()
        process.join(timeout=5.0)
        if connection is not None:
            connection.close()
        exit_code = process.exitcode
        cause = "hung" if why == "hung" else f"exited with {exit_code}"
        if lost is not None:
            self.skip(f"the footprint worker {cause} during refresh {lost}")
        try:
            self._spawn(START_TIMEOUT_S)
        except WorkerStartError as exc:
            with self._lock:
                self._restarting = False
                self._last_error = str(exc)
                self._failing = True
            self._log(f"footprint worker {cause}; a new one did not start: {exc}")
            return False
        with self._lock:
            self._restarting = False
            self._restarts += 1
            self._restarted_at = time.monotonic()
            pid, restarts = self._pid, self._restarts
        self._log(f"footprint worker {cause}: restarted (pid {pid}, restart {restarts})")
        return True

    # -- diagnostics ---------------------------------------------------------------------
    def status(self) -> LiveStatus:
        with self._lock:
            config = self._config
            return LiveStatus(
                rate_hz=self._rate_hz,
                ensemble_size=0 if config is None else config.settings.ensemble_size,
                pid=self._pid,
                restarts=self._restarts,
                refreshes=self._refreshes,
                skipped=self._skipped,
                skipped_busy=self._skipped_busy,
                errors=self._errors,
                refreshing=self._busy_since is not None,
                last_skip_reason=self._last_skip_reason,
                last_error=self._last_error,
                last_started_stamp_s=self._last_started_stamp_s,
                last_refresh_stamp_s=self._last_refresh_stamp_s,
                last_refresh_time_s=self._last_refresh_time_s,
                states_in_window=self._states_in_window,
                failing=self._failing,
                restarted_at=self._restarted_at,
                busy_s=None if self._busy_since is None else time.monotonic() - self._busy_since,
                starved=self._starved,
            )


def _milliseconds(seconds: float | None) -> str | None:
    return None if seconds is None else f"{seconds * 1e3:.1f}"


def _stamp(seconds: float | None) -> str | None:
    return None if seconds is None else repr(seconds)


def status_values(status: LiveStatus) -> tuple[dict[str, object], str | None]:
    """The footprint worker's part of the diagnostics, and its problem (a WARN) if any."""
    values: dict[str, object] = {
        "footprint_rate_hz": f"{status.rate_hz:g}",
        "footprint_ensemble_size": status.ensemble_size,
        "footprint_worker_pid": status.pid,
        "footprint_worker_restarts": status.restarts,
        "footprint_worker_starved": status.starved,
        "footprint_refreshes": status.refreshes,
        "footprint_refreshes_skipped": status.skipped,
        "footprint_skipped_busy": status.skipped_busy,
        "footprint_last_skip_reason": status.last_skip_reason,
        "footprint_refreshing": status.refreshing,
        "footprint_last_refresh_started_s": _stamp(status.last_started_stamp_s),
        "footprint_last_refresh_stamp_s": _stamp(status.last_refresh_stamp_s),
        "footprint_last_refresh_ms": _milliseconds(status.last_refresh_time_s),
        "footprint_states_in_window": status.states_in_window,
        "footprint_errors": status.errors,
        "footprint_last_error": status.last_error,
    }
    problem = None
    slow = max(SLOW_REFRESH_S, SLOW_REFRESH_PERIODS / status.rate_hz) if status.rate_hz else None
    if status.failing:
        problem = f"footprint refresh failing: {status.last_error}"
    elif time.monotonic() - status.restarted_at < RESTART_WARN_S:
        problem = f"footprint worker restarted (restart {status.restarts})"
    elif slow is not None and status.busy_s is not None and status.busy_s > slow:
        # The worker runs in the background: on a machine too busy for it, say so.
        problem = f"footprint refresh {status.busy_s:.1f} s in the making (the worker is starved?)"
    return values, problem


def start_beside(
    live: LiveWorker,
    footprint: FootprintConfig,
    warm_up: Callable[[], str],
    stopping: threading.Event,
) -> tuple[LiveUpdate, str]:
    """Start ``live``'s worker process (a fresh interpreter: seconds) while ``warm_up`` runs on
    this thread, and wait for both.

    Parameters
    ----------
    live : LiveWorker
        The client whose process to start, with ``footprint``.
    warm_up : callable
        The caller's own warm-up; it returns a summary line.
    stopping : threading.Event
        Set when the node shuts down: the wait ends at once then.

    Returns
    -------
    (LiveUpdate, str)
        The worker's warm-up refresh, and the summary of ``warm_up``.

    Raises
    ------
    WorkerStartError
        If the worker did not start (or the node is shutting down).
    """
    warm: list[LiveUpdate] = []
    failure: list[BaseException] = []

    def start() -> None:
        try:
            warm.append(live.start(footprint))
        except BaseException as exc:
            failure.append(exc)

    starter = threading.Thread(target=start, name="footprint-start", daemon=True)
    starter.start()
    summary = warm_up()
    deadline = time.monotonic() + START_TIMEOUT_S + 5.0
    while starter.is_alive() and time.monotonic() < deadline:
        starter.join(0.1)
        if stopping.is_set():
            raise WorkerStartError("the node is shutting down")
    if failure or not warm:
        raise WorkerStartError(f"footprint worker: {failure[0] if failure else 'no answer'}")
    return warm[0], summary
