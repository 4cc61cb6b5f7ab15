"""The node's health and its ``/diagnostics`` status.

:class:`Health` holds the counters and latest events that every part of the node reports into
(thread-safe). :class:`Diagnostics` assembles them, with the state history, the footprint worker
and the audit trail, into one ``DiagnosticStatus`` (``predictor: debris forecast``), published at
1 Hz by the node's timer and at once when its level or message changes.

The level: ERROR for a failed last forecast, a fault in the last `FAULT_ERROR_S` (an exception
that a callback, timer, service or worker raised: :mod:`tumble_ros.node.guard`), a record that
could not be written to the audit file in that time, or a failed configure; WARN for anything
else worth a look (no or stale state, rejected or corrected input, validity warnings, a skipped
or failing footprint refresh, a restarted footprint worker, a console that cannot listen, the
node not active); OK otherwise.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from diagnostic_msgs.msg import DiagnosticArray

from tumble_ros.forecast.termination_record import RecordStatus
from tumble_ros.node import conversions
from tumble_ros.parameters import NODE_NAME

DIAGNOSTIC_NAME = f"{NODE_NAME}: debris forecast"
#: How long a fault, or a record the audit file refused, keeps the status at ERROR, s: long
#: enough that a console sampling the 1 Hz status sees it.
FAULT_ERROR_S = 10.0
#: How long a restart of the footprint worker keeps the status at WARN, s.
RESTART_WARN_S = 10.0


class Health:
    """Counters and latest events behind ``/diagnostics``; thread-safe."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.forecasts = 0
        self.coalesced = 0
        self.refused = 0
        self.errors = 0
        self.not_active = 0
        self.inputs_rejected = 0
        self.rejected_since_report = 0
        self.last_rejection = ""
        self.inputs_noted = 0
        self.noted_since_report = 0
        self.last_note = ""
        self.last_error = ""
        self.last_seq: int | None = None
        self.last_status: RecordStatus | None = None
        self.last_reason: str | None = None
        self.last_warnings: tuple[str, ...] = ()
        self.last_solve_time_s: float | None = None
        self.faults = 0
        self.last_fault = ""
        self.last_fault_at = -float("inf")  # monotonic s
        self.audit_errors = 0
        self.last_audit_error = ""
        self.last_audit_error_at = -float("inf")
        self.configure_error = ""

    def input_rejected(self, reason: str) -> None:
        with self.lock:
            self.inputs_rejected += 1
            self.rejected_since_report += 1
            self.last_rejection = reason

    def input_noted(self, note: str) -> bool:
        """A sample taken, corrected or held back, but worth saying (StateHistory's note).

        Returns whether it is the first since the last diagnostics report (worth one now).
        """
        with self.lock:
            self.inputs_noted += 1
            self.noted_since_report += 1
            self.last_note = note
            return self.noted_since_report == 1

    def termination_done(
        self,
        seq: int,
        status: RecordStatus,
        reason: str | None,
        warnings: Sequence[str] = (),
        solve_time_s: float | None = None,
    ) -> None:
        with self.lock:
            if status == "coalesced":
                # Answered by a newer termination's forecast, which is the "last" one.
                self.coalesced += 1
                return
            self.last_seq, self.last_status = seq, status
            self.last_reason, self.last_warnings = reason, tuple(warnings)
            if solve_time_s is not None:
                self.last_solve_time_s = solve_time_s
            if status in ("ok", "no_impact"):
                self.forecasts += 1
            elif status in ("stale_state", "no_state"):
                self.refused += 1
            elif status in ("inactive", "unconfigured"):
                self.not_active += 1
            if status == "error":
                self.errors += 1
                self.last_error = reason or "unknown error"

    def error(self, message: str) -> None:
        """An error beside a forecast (the ensemble failed, say): said, not counted as a fault."""
        with self.lock:
            self.last_error = message

    def fault(self, place: str, text: str) -> None:
        """An exception caught at ``place`` (FaultGuard's record)."""
        with self.lock:
            self.faults += 1
            self.last_fault = f"{place}: {text}"
            self.last_fault_at = time.monotonic()

    def audit_failed(self, seq: int | None, reason: str) -> None:
        with self.lock:
            self.audit_errors += 1
            self.last_audit_error = f"seq {seq}: {reason}" if seq is not None else reason
            self.last_audit_error_at = time.monotonic()


class StateSnapshot(Protocol):
    """What the diagnostics read of the state input (:class:`StateInput`)."""

    @property
    def source(self) -> str: ...

    def snapshot(self) -> tuple[float | None, float | None, int, int, int]: ...


@dataclass(frozen=True)
class Sources:
    """Where the status comes from, beside the health: callables read at each report.

    Attributes
    ----------
    now_s : callable
        The node's ROS clock, s.
    lifecycle : callable
        The lifecycle state's label (``unconfigured``, ``inactive``, ``active``, ...).
    values : callable
        The current parameter values.
    parameters_hash : callable
        The configured parameter set's fingerprint, or None when unconfigured.
    terminations : callable
        How many terminations were received.
    live : callable
        The footprint worker's part of the values and its problem (a WARN), or None.
    audit : callable
        The audit trail's part of the values.
    console : callable
        The Foxglove console's part of the values and its problem (a WARN), or None when there
        is none.
    """

    now_s: Callable[[], float]
    lifecycle: Callable[[], str]
    values: Callable[[], Mapping[str, Any]]
    parameters_hash: Callable[[], str | None]
    terminations: Callable[[], int]
    live: Callable[[], tuple[dict[str, object], str | None] | None]
    audit: Callable[[], dict[str, object]]
    console: Callable[[], tuple[dict[str, object], str | None] | None] = lambda: None


class Diagnostics:
    """Assembles and publishes the node's status.

    Parameters
    ----------
    health : Health
        The counters.
    state : StateSnapshot
        The state input.
    sources : Sources
        The rest.
    publish : callable
        Publishes a ``DiagnosticArray``.
    stamp : callable
        The message stamp (``builtin_interfaces/Time``) of the node's clock now.
    """

    def __init__(
        self,
        health: Health,
        state: StateSnapshot,
        sources: Sources,
        publish: Callable[[DiagnosticArray], None],
        stamp: Callable[[], Any],
    ) -> None:
        self._health = health
        self._state = state
        self._sources = sources
        self._publish = publish
        self._stamp = stamp
        self._lock = threading.Lock()
        self._last: tuple[str, str] | None = None

    def status(self) -> tuple[str, str, dict[str, object]]:
        """(level, message, values) as they stand."""
        sources = self._sources
        parameters = sources.values()
        now_s = sources.now_s()
        lifecycle = sources.lifecycle()
        latest, rate, held, poses, twists = self._state.snapshot()
        health = self._health
        now = time.monotonic()
        with health.lock:
            rejected_recently = health.rejected_since_report
            noted_recently = health.noted_since_report
            fault_recent = now - health.last_fault_at < FAULT_ERROR_S
            audit_recent = now - health.last_audit_error_at < FAULT_ERROR_S
            values: dict[str, object] = {
                "lifecycle_state": lifecycle,
                "state_source": self._state.source,
                "state_age_s": None if latest is None else f"{now_s - latest:.3f}",
                "state_rate_hz": None if rate is None else f"{rate:.2f}",
                "latest_state_stamp_s": None if latest is None else repr(latest),
                "states_held": held,
                "poses_received": poses,
                "twists_received": twists,
                "inputs_rejected": health.inputs_rejected,
                "last_rejection": health.last_rejection,
                "inputs_noted": health.inputs_noted,
                "last_note": health.last_note,
                "terminations": sources.terminations(),
                "forecasts": health.forecasts,
                "coalesced": health.coalesced,
                "refused": health.refused,
                "not_active": health.not_active,
                "errors": health.errors,
                "last_seq": health.last_seq,
                "last_status": health.last_status,
                "last_solve_time_ms": None
                if health.last_solve_time_s is None
                else f"{health.last_solve_time_s * 1e3:.3f}",
                "last_error": health.last_error,
                "last_warnings": "; ".join(health.last_warnings),
                "faults": health.faults,
                "last_fault": health.last_fault,
                "configure_error": health.configure_error,
                "ensemble_size": parameters.get("ensemble.size"),
                "model": parameters.get("model.kind"),
                "parameters_hash": sources.parameters_hash(),
            }
            last_status, last_error = health.last_status, health.last_error
            last_reason, last_warnings = health.last_reason, health.last_warnings
            last_fault, configure_error = health.last_fault, health.configure_error
            last_audit_error = health.last_audit_error
        values.update(sources.audit())
        live = sources.live()
        live_problem = None
        if live is not None:
            live_values, live_problem = live
            values.update(live_values)
        console = sources.console()
        console_problem = None
        if console is not None:
            console_values, console_problem = console
            values.update(console_values)

        errors: list[str] = []
        problems: list[str] = []
        if configure_error and lifecycle == "unconfigured":
            errors.append(f"unconfigured: configure failed: {configure_error}")
        elif lifecycle != "active":
            problems.append(f"{lifecycle} (lifecycle): terminations are recorded, not forecast")
        if fault_recent:
            errors.append(f"fault in {last_fault}")
        if audit_recent:
            errors.append(f"audit file: {last_audit_error}")
        if last_status == "error":
            errors.append(f"last forecast failed: {last_error}")
        if last_status == "no_impact":
            problems.append(f"last forecast: {last_reason}")
        problems.extend(f"last forecast: {warning}" for warning in last_warnings)
        max_age = float(parameters.get("state.max_age_s", 1.0))
        if latest is None:
            problems.append("no vehicle state")
        elif now_s - latest > max_age:
            problems.append(f"vehicle state is stale ({now_s - latest:.1f} s old)")
        if rejected_recently:
            problems.append("vehicle state messages rejected (see inputs_rejected)")
        if noted_recently:
            problems.append("vehicle state messages corrected or held back (see last_note)")
        if live_problem:
            problems.append(live_problem)
        if console_problem:
            problems.append(console_problem)
        level = "ERROR" if errors else "WARN" if problems else "OK"
        message = "; ".join([*errors, *problems]) or "ready: vehicle state fresh"
        return level, message, values

    def publish(self, only_on_change: bool = False) -> None:
        """Publish the status; with ``only_on_change``, only if its level or message changed.

        Rejected and corrected input counts towards WARN until the next publication.
        """
        with self._lock:
            level, message, values = self.status()
            if only_on_change and self._last == (level, message):
                return
            self._last = (level, message)
            with self._health.lock:
                self._health.rejected_since_report = 0
                self._health.noted_since_report = 0
            self._publish(
                conversions.diagnostics_msg(self._stamp(), DIAGNOSTIC_NAME, level, message, values)
            )
