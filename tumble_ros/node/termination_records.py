"""What each termination leaves: its audit record, its summary line and its answer.

:class:`Recorder` makes, publishes, files and answers the records, for the termination worker
(:mod:`tumble_ros.node.termination_worker`) and for the terminations the node records without a
forecast (received while not active, pushed out of a full queue, left at shutdown): every
termination has exactly one record. :func:`record_context` is the configuration's part of a
record; :func:`ensemble_claim`, what a footprint of the termination ensemble's own impact points
can claim; :func:`state_covariance_of`, the covariance ``ensemble.state_covariance`` chooses;
:func:`describe` the one-line summary; :func:`answer` completes a ``~/terminate`` call.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

import numpy as np

from tumble_ros.forecast.covariance import StateCovariance, select_state_covariance
from tumble_ros.forecast.footprint import containment_polygon
from tumble_ros.forecast.live_footprint import FootprintSettings
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.forecast.termination import TerminationForecast
from tumble_ros.forecast.termination_queue import TerminationRequest
from tumble_ros.forecast.termination_record import (
    RecordContext,
    RecordStatus,
    termination_record,
)
from tumble_ros.node.diagnostics import Health
from tumble_ros.node.outputs import RecordOutputs
from tumble_ros.parameters import ParameterValue, number
from tumble_ros.report.summary import one_line_summary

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


def ensemble_claim(
    result: TerminationForecast, settings: FootprintSettings
) -> dict[str, Any] | None:
    """What a footprint of a termination's own dispersed impact points can claim, for its record.

    The claim of (``footprint.containment``, ``footprint.confidence``) from the ``ensemble.size``
    members (`~tumble_ros.forecast.footprint.containment_polygon` of members 1..N-1; those that
    failed or did not land count as not contained, as NaN rows after the landed ones): its
    ``confidence_achieved``, ``area_m2`` and ``warnings``. None without an ensemble.
    """
    dispersed = result.ensemble_size - 1
    if dispersed < 1 or result.impact_points_m.shape[0] < 1:
        return None
    landed = result.impact_points_m[1:, :2]
    points = np.full((dispersed, 2), np.nan)
    points[: landed.shape[0]] = landed
    footprint = containment_polygon(
        points,
        containment=settings.containment,
        confidence=settings.confidence,
        margin_m=settings.margin_m,
        hull=settings.hull,  # type: ignore[arg-type]
        concave_ratio=settings.concave_ratio,
    )
    return {
        "containment": footprint.containment,
        "confidence": footprint.confidence_requested,
        "confidence_achieved": footprint.confidence_achieved,
        "area_m2": round(footprint.area_m2, 3),
        "members": footprint.members_total,
        "members_not_landed": footprint.members_not_landed,
        "warnings": list(footprint.warnings),
    }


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
    live : callable, optional
        The node's alarm and latest risk as they stand (``alarm``, ``limits``, ``risk``:
        `LiveIip.record_fields`), for every record.
    """

    def __init__(
        self,
        records: RecordOutputs,
        health: Health,
        logger: Any,
        live: Callable[[], Mapping[str, Any]] = dict,
    ) -> None:
        self._records = records
        self._health = health
        self._logger = logger
        self._live = live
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
        footprint: Mapping[str, Any] | None = None,
    ) -> Outcome:
        """Record a termination (forecast or not) and answer its call (once per seq: a second
        record of the same termination is not made, and the first outcome is returned).

        ``state_covariance`` is the covariance the ensemble's state errors were drawn from: the
        record's ``state_covariance`` (`StateCovariance.record`; null without a forecast).
        ``footprint`` is the claim of its own impact points (`ensemble_claim`); the alarm and
        the risk are the node's as they stand."""
        if not self._claim(request.seq):
            return Outcome({}, f"seq {request.seq}: recorded already", False)
        live = self._live()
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
            footprint=footprint,
            limits=live.get("limits"),
            risk=live.get("risk"),
            alarm=live.get("alarm"),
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
        live = self._live()
        record = termination_record(
            seq=request.seq,
            status="coalesced",
            reason=f"coalesced into the forecast of termination seq {answered_by}",
            source=request.source,
            termination_stamp_s=request.stamp_s,
            termination_stamp_ns=request.stamp_ns,
            context=context,
            coalesced_into=answered_by,
            limits=live.get("limits"),
            risk=live.get("risk"),
            alarm=live.get("alarm"),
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


def not_active_status(lifecycle: str) -> RecordStatus:
    """The record status of a termination received in a lifecycle state other than active."""
    return "inactive" if lifecycle in ("inactive", "activating", "deactivating") else "unconfigured"


def not_active_reason(lifecycle: str) -> str:
    return (
        f"received while the node is {lifecycle} (lifecycle): not forecast; "
        "activate it (predictor/change_state) to forecast"
    )
