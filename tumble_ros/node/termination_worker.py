"""The termination worker: from a queued termination to its published forecast and its record.

A thread of the node's process (``termination-worker``), from ``configure`` to ``cleanup``. It
takes the newest queued termination (:class:`~tumble_ros.forecast.termination_queue.PendingTerminations`;
the older ones that queued meanwhile are coalesced into its forecast), looks the vehicle state up
at its instant (a stamped termination just beyond the newest state first waits up to
`STAMPED_GRACE_S` for the samples at its instant), forecasts the nominal fall and publishes
``debris/nominal_impact`` at once, then integrates the dispersed ensemble around the same state
(``ensemble.*``, on this thread; its state errors from the tracker's covariance as
``ensemble.state_covariance`` chooses, :func:`~tumble_ros.node.termination_records.state_covariance_of`) and publishes the impact
points, the fix, the path and the markers, then the record: which covariance was used and its
diagonal, what a footprint of its own impact points can claim (:func:`~tumble_ros.node.termination_records.ensemble_claim`, computed
once the outputs are out) and the node's alarm and latest risk as they stand. Nothing on this
path waits for the footprint, which is computed in its own process
(:mod:`tumble_ros.node.live_worker`).

:class:`~tumble_ros.node.termination_records.Recorder` makes, publishes, files and answers the
records (:mod:`tumble_ros.node.termination_records`, whose names this module re-exports).

:meth:`TerminationWorker.warm_up` is the worker's first pass, run by ``configure``: the real
pipeline on the paper's first base configuration, through the real conversions to the lifecycle
publishers, which are not active yet and drop what they are given, so that the kernels are
loaded and every stage has run once before the first termination.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from tumble_ros.forecast.covariance import StateCovariance
from tumble_ros.forecast.live_footprint import FootprintSettings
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
from tumble_ros.node.outputs import ForecastOutputs
from tumble_ros.node.ros_parameters import PredictorConfig
from tumble_ros.node.state_input import StateInput
from tumble_ros.node.termination_records import (
    Outcome,
    Recorder,
    answer,
    describe,
    ensemble_claim,
    not_active_reason,
    not_active_status,
    record_context,
    state_covariance_of,
)

#: How long the worker waits for a termination before looking at its other duties, s.
WORKER_POLL_S = 0.2
#: How long a stamped termination just beyond the newest state waits for the pose and twist at
#: or after its instant, s: they come on other topics, in either order, and the answer must not
#: depend on which came first (deterministic in bag replay).
STAMPED_GRACE_S = 0.2
#: Members of the warm-up's ensemble: enough to load the batch kernel and run every stage.
WARM_UP_MEMBERS = 16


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
    ) -> tuple[
        TerminationForecast,
        RecordStatus,
        str | None,
        list[str],
        str,
        float | None,
        dict[str, Any] | None,
    ]:
        """The pipeline: nominal, its impact published, the ensemble, the rest published, then
        what a footprint of its impact points can claim.

        Returns the result, status, reason, warnings (the covariance's fallback among them:
        `StateCovariance.warning`), summary, the latency from ``received_s`` (monotonic) to the
        nominal impact's publication and the claim (`ensemble_claim`).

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
        claim = None
        if status == "ok":
            # A forecast without an impact (or a failed one) leaves the last good one latched:
            # its record says what happened.
            self._outputs.forecast(result, stamps, frame, summary, config.origin)
            # after the outputs: for the record only
            claim = ensemble_claim(result, FootprintSettings.from_parameters(config.values))
        return result, status, reason, warnings, summary, latency, claim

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
            result, status, reason, warnings, summary, latency, claim = self._forecast(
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
            footprint=claim,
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
        result, status, reason, warnings, summary, _, claim = self._forecast(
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
            footprint=claim,
        )
        record["state_covariance"] = covariance.record()
        record_json(record)
        self._outputs.forget_pictures()
        return summary


__all__ = [
    "STAMPED_GRACE_S",
    "WARM_UP_MEMBERS",
    "WORKER_POLL_S",
    "Outcome",
    "Recorder",
    "TerminationWorker",
    "answer",
    "describe",
    "ensemble_claim",
    "not_active_reason",
    "not_active_status",
    "record_context",
    "state_covariance_of",
]
