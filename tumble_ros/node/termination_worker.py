"""The termination worker: from a queued termination to its published forecast and its record.

A thread of the node's process (``termination-worker``), from ``configure`` to ``cleanup``. It
takes the newest queued termination (:class:`~tumble_ros.forecast.termination_queue.PendingTerminations`;
the older ones that queued meanwhile are coalesced into its forecast), looks the vehicle state up
at its instant (a stamped termination just beyond the newest state first waits up to
`STAMPED_GRACE_S` for the samples at its instant), forecasts the nominal fall and publishes
``debris/nominal_impact`` at once, then integrates the dispersed ensemble around the same state
(``ensemble.*``, on this thread; its state errors from the tracker's covariance as
``ensemble.state_covariance`` chooses, :func:`state_covariance_of`) and publishes the impact
points, the fix, the path and the markers, then the record, which says which covariance was
used and its diagonal. Nothing on this path waits for the footprint, which is computed in its
own process (:mod:`tumble_ros.node.live_worker`).

:class:`Recorder` makes, publishes, files and answers the records, for the worker and for the
terminations the node records without a forecast (received while not active, pushed out of a
full queue, left at shutdown): every termination has exactly one record.

:meth:`TerminationWorker.warm_up` is the worker's first pass, run by ``configure``: the real
pipeline on the paper's first base configuration, through the real conversions to the lifecycle
publishers, which are not active yet and drop what they are given, so that the kernels are
loaded and every stage has run once before the first termination.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, replace
from typing import Any

from tumble_ros.forecast.covariance import StateCovariance, select_state_covariance
from tumble_ros.forecast.planar_state import StateError
from tumble_ros.forecast.state_history import StateAtInstant, StateUnavailableError
from tumble_ros.forecast.termination import TerminationForecast, TerminationForecaster
from tumble_ros.forecast.termination_ensemble import EnsembleSpec, with_ensemble
from tumble_ros.forecast.termination_queue import PendingTerminations, TerminationRequest
from tumble_ros.forecast.termination_record import (
    RecordContext,
    RecordStatus,
    record_json,
    record_status,
    termination_record,
)
from tumble_ros.forecast.validity import forecast_warnings
from tumble_ros.node import conversions
from tumble_ros.node.diagnostics import Health
from tumble_ros.node.footprint_process import warm_up_state
from tumble_ros.node.guard import FaultGuard, FaultInjector
from tumble_ros.node.outputs import ForecastOutputs, RecordOutputs
from tumble_ros.node.ros_parameters import PredictorConfig
from tumble_ros.node.state_input import StateInput
from tumble_ros.parameters import ParameterValue, number
from tumble_ros.report.summary import one_line_summary

#: How long the worker waits for a termination before looking at its other duties, s.
WORKER_POLL_S = 0.2
#: How long a stamped termination just beyond the newest state waits for the pose and twist at
#: or after its instant, s: they come on other topics, in either order, and the answer must not
#: depend on which came first (deterministic in bag replay).
STAMPED_GRACE_S = 0.2
#: Members of the warm-up's ensemble: enough to load the batch kernel and run every stage.
WARM_UP_MEMBERS = 16
#: How many recent seqs the recorder remembers (to record each termination once).
RECORDED_SEQS = 4096


@dataclass(frozen=True)
class Outcome:
    """What a termination came to: its record, a one-line summary, and whether it forecast."""

    record: dict[str, Any]
    summary: str
    success: bool


def describe(result: TerminationForecast, seq: int) -> str:
    """One line for the service answer, the log and the marker text."""
    text = f"seq {seq}: {one_line_summary(result.forecast)}"
    point, geodetic = result.impact_point_m, result.impact_geodetic
    if point is not None and geodetic is not None:
        text += (
            f"; impact E {point[0]:.1f} m N {point[1]:.1f} m"
            f" ({geodetic.latitude_deg:.6f}, {geodetic.longitude_deg:.6f})"
        )
    spread = result.impact_spread
    if spread is not None:
        text += (
            f"; ensemble {result.ensemble_size}: {int(spread['members_landed'])} landed, "
            f"1-sigma E {spread['sigma_east_m']:.0f} m N {spread['sigma_north_m']:.0f} m"
        )
    return text


def state_covariance_of(
    values: Mapping[str, ParameterValue], lookup: StateAtInstant
) -> StateCovariance:
    """The covariance the ensemble draws the state at an instant from: the tracker's, or the
    ``ensemble.*_sigma`` parameters, as ``ensemble.state_covariance`` chooses
    (`select_state_covariance`)."""
    return select_state_covariance(
        str(values["ensemble.state_covariance"]),
        lookup.position_covariance_m2,
        lookup.velocity_covariance_m2_s2,
        lookup.covariance_notes,
    )


def record_context(values: Mapping[str, ParameterValue], parameters_hash: str) -> RecordContext:
    """What every record says of the configuration, from the parameter values."""
    kind = str(values["model.kind"])
    return RecordContext(
        model=kind,
        root=str(values["model.root"]) if kind == "free_fall" else None,
        wake=str(values["model.wake"]),
        ensemble_seed=int(number(values, "ensemble.seed")),
        parameters_hash=parameters_hash,
        world_frame=str(values["world_frame"]),
        ensemble_size=int(number(values, "ensemble.size")),
    )


class Recorder:
    """Makes each termination's record, publishes and files it, counts it, logs it, and answers
    a ``~/terminate`` call waiting on it.

    Parameters
    ----------
    records : RecordOutputs
        ``debris/forecast`` and the audit file.
    health : Health
        The counters.
    logger : object
        The node's logger.
    """

    def __init__(self, records: RecordOutputs, health: Health, logger: Any) -> None:
        self._records = records
        self._health = health
        self._logger = logger
        self._lock = threading.Lock()
        # The seqs recorded lately: a termination the shutdown records as cut short is not
        # recorded again by a worker that finishes it after all.
        self._recorded: deque[int] = deque(maxlen=RECORDED_SEQS)
        self._recorded_set: set[int] = set()

    def _claim(self, seq: int) -> bool:
        """Whether ``seq`` is still to be recorded; from now on it is taken."""
        with self._lock:
            if seq in self._recorded_set:
                return False
            if len(self._recorded) == self._recorded.maxlen:
                self._recorded_set.discard(self._recorded[0])
            self._recorded.append(seq)
            self._recorded_set.add(seq)
            return True

    def finish(
        self,
        request: TerminationRequest,
        status: RecordStatus,
        reason: str | None,
        context: RecordContext,
        lookup: StateAtInstant | None = None,
        result: TerminationForecast | None = None,
        summary: str | None = None,
        latency_s: float | None = None,
        warnings: Sequence[str] = (),
        state_covariance: StateCovariance | None = None,
    ) -> Outcome:
        """Record a termination (forecast or not) and answer its call (once per seq: a second
        record of the same termination is not made, and the first outcome is returned).

        ``state_covariance`` is the covariance the ensemble's state errors were drawn from: the
        record's ``state_covariance`` (`StateCovariance.record`; null without a forecast).
        """
        if not self._claim(request.seq):
            return Outcome({}, f"seq {request.seq}: recorded already", False)
        record = termination_record(
            seq=request.seq,
            status=status,
            reason=reason,
            source=request.source,
            termination_stamp_s=request.stamp_s,
            termination_stamp_ns=request.stamp_ns,
            context=context,
            lookup=lookup,
            result=result,
            latency_s=latency_s,
            warnings=warnings,
        )
        record["state_covariance"] = None if state_covariance is None else state_covariance.record()
        self._records.record(record)
        solve = None if result is None else result.forecast.solve_time_s
        self._health.termination_done(request.seq, status, reason, warnings, solve)
        if summary is None:
            summary = f"seq {request.seq}: no forecast ({status}): {reason}"
        line = f"termination ({request.source}) {summary}"
        if status == "ok" and not warnings:
            self._logger.info(line)
        elif status == "error":
            self._logger.error(line)
        else:
            self._logger.warning(line)
        outcome = Outcome(record=record, summary=summary, success=status == "ok")
        answer(request, outcome)
        return outcome

    def finish_coalesced(
        self,
        request: TerminationRequest,
        answered_by: int,
        answer_outcome: Outcome | None,
        context: RecordContext,
    ) -> None:
        """Record a termination answered by the forecast of a newer one."""
        if not self._claim(request.seq):
            return
        record = termination_record(
            seq=request.seq,
            status="coalesced",
            reason=f"coalesced into the forecast of termination seq {answered_by}",
            source=request.source,
            termination_stamp_s=request.stamp_s,
            termination_stamp_ns=request.stamp_ns,
            context=context,
            coalesced_into=answered_by,
        )
        self._records.record(record)
        self._health.termination_done(request.seq, "coalesced", None)
        if answer_outcome is None:
            summary = f"seq {request.seq}: coalesced into seq {answered_by} (still pending)"
            success = False
        else:
            summary = f"seq {request.seq}: coalesced into {answer_outcome.summary}"
            success = answer_outcome.success
        answer(request, Outcome(record=record, summary=summary, success=success))


def answer(request: TerminationRequest, outcome: Outcome) -> None:
    """Resolve a ``~/terminate`` call waiting on ``request`` (once)."""
    reply: Future[Any] | None = request.reply
    if reply is not None and not reply.done():
        try:
            reply.set_result(outcome)
        except Exception:  # resolved meanwhile by another thread: the first answer stands
            pass


class TerminationWorker:
    """The thread that forecasts the queued terminations (see the module docstring).

    Parameters
    ----------
    pending : PendingTerminations
        The queue.
    state : StateInput
        The vehicle state.
    outputs : ForecastOutputs
        The ``debris/*`` publishers.
    recorder : Recorder
        The records.
    health : Health
        The counters.
    config : callable
        The current configuration (read once per termination).
    lifecycle : callable
        The lifecycle state's label: a termination taken when it is no longer ``active`` is
        recorded with that status.
    guard : FaultGuard
        Keeps an exception of one termination from ending the thread.
    injector : FaultInjector
        The test-only faults (``termination_worker``).
    logger : object
        The node's logger.
    report : callable
        Publishes the diagnostics (after each termination).
    """

    def __init__(
        self,
        pending: PendingTerminations,
        state: StateInput,
        outputs: ForecastOutputs,
        recorder: Recorder,
        health: Health,
        config: Callable[[], PredictorConfig],
        lifecycle: Callable[[], str],
        guard: FaultGuard,
        injector: FaultInjector,
        logger: Any,
        report: Callable[[], None],
    ) -> None:
        self._pending = pending
        self._state = state
        self._outputs = outputs
        self._recorder = recorder
        self._health = health
        self._config = config
        self._lifecycle = lifecycle
        self._guard = guard
        self._injector = injector
        self._logger = logger
        self._report = report
        self._forecaster = TerminationForecaster()
        self._stopping = threading.Event()
        self._in_flight: list[TerminationRequest] = []
        self._ensemble_specs: tuple[PredictorConfig, EnsembleSpec | None, str] | None = None
        self._thread = threading.Thread(target=self._run, name="termination-worker", daemon=True)

    # -- life cycle ----------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float) -> list[TerminationRequest]:
        """Finish the termination in progress (up to ``timeout_s``), then end the thread.

        Returns the terminations still in progress when the time ran out (the newest and those
        coalesced into it), for the caller to record; the caller also records what is still
        queued.
        """
        self._stopping.set()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout_s)
        return list(self._in_flight) if self._thread.is_alive() else []

    def _run(self) -> None:
        while not self._stopping.is_set():
            taken = self._pending.take(timeout_s=WORKER_POLL_S)
            if taken is None:
                continue
            request, coalesced = taken
            self._in_flight = [request, *coalesced]
            try:
                outcome = self._guard.run("termination_worker", self._process, request)
                if outcome is None:
                    # A fault (recorded and logged by the guard): the termination still gets
                    # its record, and its call an answer.
                    outcome = self._guard.run(
                        "termination_worker",
                        self._fail,
                        request,
                        "internal error (a fault, see the log and last_fault)",
                    )
                for older in coalesced:
                    self._guard.run(
                        "termination_worker",
                        self._finish_coalesced,
                        older,
                        request.seq,
                        outcome,
                    )
            finally:
                self._in_flight = []
                # Answered: a footprint refresh held back for these may go out.
                self._pending.done()
            # A termination changes the counters and the last solve time: report it now.
            self._guard.run("diagnostics", self._report)

    # -- one termination -----------------------------------------------------------------
    def _context(self, config: PredictorConfig) -> RecordContext:
        return record_context(config.values, config.parameters_hash)

    def _finish_coalesced(
        self, request: TerminationRequest, answered_by: int, outcome: Outcome | None
    ) -> None:
        context = self._context(self._config())
        self._recorder.finish_coalesced(request, answered_by, outcome, context)

    def _fail(self, request: TerminationRequest, reason: str) -> Outcome:
        return self._recorder.finish(request, "error", reason, self._context(self._config()))

    def _ensemble_spec(self, config: PredictorConfig) -> tuple[EnsembleSpec | None, str]:
        """The ensemble of a configuration (cached), or None and why it cannot be made."""
        cached = self._ensemble_specs
        if cached is not None and cached[0] is config:
            return cached[1], cached[2]
        spec: EnsembleSpec | None = None
        problem = ""
        try:
            spec = EnsembleSpec.from_parameters(config.values)
        except (ValueError, KeyError) as exc:
            problem = f"invalid ensemble parameters: {exc}"
        self._ensemble_specs = (config, spec, problem)
        return spec, problem

    def _add_ensemble(
        self,
        result: TerminationForecast,
        config: PredictorConfig,
        spec: EnsembleSpec | None,
        state_covariance: StateCovariance,
    ) -> TerminationForecast:
        """The nominal with the ensemble around its state, its state errors drawn from
        ``state_covariance``; the nominal alone if that fails."""
        problem = self._ensemble_spec(config)[1]
        try:
            if spec is None:
                raise ValueError(problem)
            return with_ensemble(result, config.model, spec, state_covariance)
        except (StateError, ValueError, ArithmeticError) as exc:
            message = f"ensemble failed, nominal only: {exc}"
            self._logger.error(message)
            self._health.error(message)
            return result

    def _forecast(
        self,
        lookup: StateAtInstant,
        stamp_ns: int,
        seq: int,
        config: PredictorConfig,
        forecaster: TerminationForecaster,
        received_s: float | None,
        spec: EnsembleSpec | None,
        state_covariance: StateCovariance,
    ) -> tuple[TerminationForecast, RecordStatus, str | None, list[str], str, float | None]:
        """The pipeline: nominal, its impact published, the ensemble, the rest published.

        Returns the result, status, reason, warnings (the covariance's fallback among them:
        `StateCovariance.warning`), summary and the latency from ``received_s`` (monotonic) to
        the nominal impact's publication.

        Raises
        ------
        StateError, ValueError, ArithmeticError
            If the nominal cannot be forecast.
        """
        result = forecaster.forecast(lookup.state, config.model, config.origin)
        stamps = conversions.OutputStamps.of(result, stamp_ns)
        frame = config.world_frame
        latency = None
        if result.impact_point_m is not None:
            # First, before the ensemble: the consoles' latency budget is on this one.
            self._outputs.nominal_impact(result, stamps, frame)
            if received_s is not None:
                latency = time.monotonic() - received_s
            result = self._add_ensemble(result, config, spec, state_covariance)
        status, reason = record_status(result.forecast)
        warnings = [
            w.message for w in forecast_warnings(result, config.model.settings.origin_altitude_m)
        ]
        if state_covariance.warning is not None and result.ensemble_size > 1:
            warnings.append(state_covariance.warning)
        summary = describe(result, seq)
        if warnings:
            summary += "; WARNING: " + "; ".join(warnings)
        if status == "ok":
            # A forecast without an impact (or a failed one) leaves the last good one latched:
            # its record says what happened.
            self._outputs.forecast(result, stamps, frame, summary, config.origin)
        return result, status, reason, warnings, summary, latency

    def _process(self, request: TerminationRequest) -> Outcome:
        config = self._config()
        context = self._context(config)
        lifecycle = self._lifecycle()
        if lifecycle != "active":
            return self._recorder.finish(
                request, not_active_status(lifecycle), not_active_reason(lifecycle), context
            )
        self._injector.check("termination_worker")
        if request.source == "stamped":
            self._state.await_state_after(
                request.stamp_s, config.max_age_s, STAMPED_GRACE_S, self._stopping
            )
        try:
            lookup = self._state.lookup(request.stamp_s)
        except StateUnavailableError as exc:
            return self._recorder.finish(request, exc.status, exc.reason, context)
        covariance = state_covariance_of(config.values, lookup)
        try:
            result, status, reason, warnings, summary, latency = self._forecast(
                lookup,
                request.stamp_ns,
                request.seq,
                config,
                self._forecaster,
                request.received_s,
                self._ensemble_spec(config)[0],
                covariance,
            )
        except (StateError, ValueError, ArithmeticError) as exc:
            return self._recorder.finish(
                request, "error", f"forecast failed: {exc}", context, lookup
            )
        return self._recorder.finish(
            request,
            status,
            reason,
            context,
            lookup,
            result,
            summary,
            latency,
            warnings,
            state_covariance=covariance,
        )

    # -- the first pass ------------------------------------------------------------------
    def warm_up(self, config: PredictorConfig) -> str:
        """The pipeline once, on the base configuration, into the inactive publishers.

        Returns the forecast's summary (for the log). The record is made and encoded, not
        published; the picture of the markers is started afresh afterwards.

        Raises
        ------
        StateError, ValueError, ArithmeticError
            If the base configuration cannot be forecast with this configuration.
        """
        spec, problem = self._ensemble_spec(config)
        if spec is None:
            self._logger.warning(f"warm-up: no ensemble: {problem}")
        else:
            spec = replace(spec, size=min(spec.size, WARM_UP_MEMBERS))
        lookup = warm_up_state()
        covariance = state_covariance_of(config.values, lookup)
        result, status, reason, warnings, summary, _ = self._forecast(
            lookup, 0, 0, config, TerminationForecaster(), None, spec, covariance
        )
        record = termination_record(
            seq=0,
            status=status,
            reason=reason,
            source="topic",
            termination_stamp_s=0.0,
            termination_stamp_ns=0,
            context=self._context(config),
            lookup=lookup,
            result=result,
            warnings=warnings,
        )
        record["state_covariance"] = covariance.record()
        record_json(record)
        self._outputs.forget_pictures()
        return summary


def not_active_status(lifecycle: str) -> RecordStatus:
    """The record status of a termination received in a lifecycle state other than active."""
    return "inactive" if lifecycle in ("inactive", "activating", "deactivating") else "unconfigured"


def not_active_reason(lifecycle: str) -> str:
    return (
        f"received while the node is {lifecycle} (lifecycle): not forecast; "
        "activate it (predictor/change_state) to forecast"
    )
