"""The ``predictor`` node: a managed (lifecycle) node that follows the vehicle's state, keeps the
live safety picture up to date and forecasts the fall at a termination.

This module is the wiring; each job has its own module of ``tumble_ros.node`` (docs/node.md
lists them and draws the whole: the state input, the termination intake and worker, the
footprint worker process and its ticks, the vacuum IIP and the alarm, the outputs, the console
sink, the diagnostics, the fault guard).

The life cycle (``predictor/get_state``, ``predictor/change_state``, ...):

- construction declares the parameters, opens the audit file, and makes everything that lives
  in every state: the state subscriptions (of ``state.source``; a new one takes effect at the
  next ``configure``) and the termination subscriptions, ``~/terminate``, ``debris/forecast``,
  ``/diagnostics`` and its 1 Hz timer;
- ``configure`` checks the parameters, loads their files, opens the audit file of ``audit.*``,
  starts the Foxglove console (``console.*``; one that cannot listen is a WARN, not a
  failure), makes the ``debris/*`` lifecycle publishers, starts the footprint worker process
  and the termination worker, and runs each stage's first pass (the warm-up); a failure says
  why (log, diagnostics ERROR) and leaves the node unconfigured;
- ``activate`` enables the ``debris/*`` publishers and starts the footprint ticks
  (``footprint.rate_hz`` of the node's ROS clock), the vacuum IIP's (``iip.rate_hz``) and the
  alarm's; ``deactivate`` undoes that;
- ``cleanup`` and ``shutdown`` stop the workers, the console and release the publishers;
  terminations still queued get their records;
- with ``autostart`` (default) the node configures and activates itself once it spins.

A termination received while the node is not active is not forecast: it is recorded (status
``inactive`` or ``unconfigured``), logged and counted, and ``~/terminate`` answers with that.

The callback groups and the threads: docs/node.md.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.timer import Timer
from std_msgs.msg import Empty, Header
from std_srvs.srv import Trigger

from tumble_ros.forecast.audit_log import AuditLogError
from tumble_ros.forecast.termination_queue import PendingTerminations
from tumble_ros.forecast.termination_record import RecordContext, RecordStatus
from tumble_ros.node import conversions
from tumble_ros.node.console_sink import ConsoleSink
from tumble_ros.node.diagnostics import Diagnostics, Health, Sources
from tumble_ros.node.footprint_ticks import FootprintTicks
from tumble_ros.node.footprint_worker import FootprintConfig
from tumble_ros.node.guard import FaultGuard, FaultInjector
from tumble_ros.node.live_iip import LiveIip
from tumble_ros.node.live_worker import (
    LiveWorker,
    WorkerStartError,
    start_beside,
    status_values,
)
from tumble_ros.node.outputs import ForecastOutputs, RecordOutputs
from tumble_ros.node.qos import DIAGNOSTICS_QOS, STATE_QOS, TERMINATION_QOS
from tumble_ros.node.ros_parameters import PredictorConfig, SchemaParameters
from tumble_ros.node.state_input import StateInput, StateSubscriptions, state_source
from tumble_ros.node.termination_intake import TerminationIntake
from tumble_ros.node.termination_worker import (
    Outcome,
    Recorder,
    TerminationWorker,
    answer,
    record_context,
)
from tumble_ros.parameters import NODE_NAME, ParameterError, number

#: How long the termination worker (WORKER_STOP_S) and the footprint worker process
#: (LIVE_STOP_S) may take to stop at cleanup or shutdown, s.
WORKER_STOP_S = LIVE_STOP_S = 0.5


@dataclass
class Configured:
    """What ``configure`` made, released by ``cleanup`` and ``shutdown``."""

    config: PredictorConfig
    outputs: ForecastOutputs
    live: LiveWorker
    worker: TerminationWorker
    console: ConsoleSink | None = None


class PredictorNode(LifecycleNode):
    """Forecasts where a terminated launch vehicle's debris lands (README, "ROS interface").

    Raises
    ------
    ParameterError
        If rclpy refuses to declare a parameter (for another reason than its value, which
        ``configure`` reports instead); the node is destroyed first.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._stopping = threading.Event()
        self._shut_down = False
        # Held by every transition callback: shutdown waits for one in progress.
        self._transition_lock = threading.Lock()
        self._lifecycle = "unconfigured"
        self._configured: Configured | None = None
        self._console_problem: str | None = None
        self._autostart_timer: Timer | None = None
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()
            raise

    # -- construction: what lives in every state ----------------------------------------
    def _set_up(self) -> None:
        logger = self.get_logger()
        self._health = Health()
        self._injector = FaultInjector()
        self._guard = FaultGuard(logger, self._health.fault, self._report_changes)
        self._schema = SchemaParameters(
            self, lambda config: self._guard.run("parameters", self._on_config_change, config)
        )
        self.add_post_set_parameters_callback(
            lambda parameters: self._guard.run("parameters", self._on_parameters_set, parameters)
        )
        self._injector.arm(str(self._schema.values["debug.inject_fault"]))
        self._state = StateInput(
            lambda: self._schema.values,
            self._now_s,
            self._health,
            logger,
            self._report_changes,
            state_source(self._schema.values),
        )
        self._records = RecordOutputs(self, self._audit_failed)
        self._open_audit()
        self._pending = PendingTerminations(first_seq=self._records.last_seq + 1)
        self._live_iip = LiveIip(self, self._state, self._guard, self._report_changes)
        self._recorder = Recorder(
            self._records, self._health, logger, live=self._live_iip.record_fields
        )
        self._intake = TerminationIntake(
            self.get_clock,
            self._pending,
            self._recorder,
            lambda: self._lifecycle,
            self._record_context,
            lambda: self._schema.values,
            self._injector,
            self._stopping,
            self._report_changes,
        )
        diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self._diagnostics = Diagnostics(
            self._health,
            self._state,
            Sources(
                now_s=self._now_s,
                lifecycle=lambda: self._lifecycle,
                values=lambda: self._schema.values,
                parameters_hash=self._parameters_hash,
                terminations=lambda: self._pending.terminations,
                live=self._live_values,
                audit=self._records.status,
                console=self._console_values,
                decisions=self._decision_values,
            ),
            diagnostics_pub.publish,
            lambda: self.get_clock().now().to_msg(),
        )

        guard = self._guard
        state_group = MutuallyExclusiveCallbackGroup()
        termination_group = MutuallyExclusiveCallbackGroup()
        service_group = MutuallyExclusiveCallbackGroup()
        self._timer_group = MutuallyExclusiveCallbackGroup()
        self._console_group = MutuallyExclusiveCallbackGroup()
        self._ticks = FootprintTicks(
            self,
            self._state,
            self._pending,
            guard,
            self._injector,
            MutuallyExclusiveCallbackGroup(),
            times=self._live_iip.times_to_violation,
            on_refresh=self._live_iip.note_refresh,
        )
        self._state_subscriptions = StateSubscriptions(
            self, self._state, guard, state_group, STATE_QOS, on_pose=self._on_pose
        )
        self._state_subscriptions.subscribe(self._state.source)
        self.create_subscription(
            Empty,
            "flight_termination",
            # With the message's MessageInfo (rclpy reads the callback's signature; its type
            # hint names only the one-argument kind).
            guard.callback_with_info(  # type: ignore[arg-type]
                "termination_callback", self._intake.on_termination
            ),
            TERMINATION_QOS,
            callback_group=termination_group,
        )
        self.create_subscription(
            Header,
            "flight_termination/stamped",
            guard.callback_with_info(  # type: ignore[arg-type]
                "termination_callback", self._intake.on_stamped_termination
            ),
            TERMINATION_QOS,
            callback_group=termination_group,
        )
        self.create_service(
            Trigger,
            "~/terminate",
            guard.service("terminate_service", self._intake.on_terminate_service),
            callback_group=service_group,
        )
        # Wall time (steady): the status and the autostart go on while a simulated clock stands.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(
            1.0,
            guard.timer("diagnostics_timer", self._on_diagnostics_timer),
            callback_group=self._timer_group,
            clock=steady,
        )
        if self._schema.values["autostart"]:
            # In the default group, with the lifecycle services: transitions never overlap.
            self._autostart_timer = self.create_timer(
                0.01, guard.timer("autostart", self._autostart), clock=steady
            )
        self._diagnostics.publish()

    def _open_audit(self) -> None:
        """Open the audit file of ``audit.*``; a failure is held (diagnostics, configure)."""
        try:
            note = self._records.open(self._schema.values)
        except AuditLogError as exc:
            self._records.fail_open(str(exc))
            self.get_logger().error(f"audit trail: {exc}")
            return
        if note:
            self.get_logger().info(note)

    # -- helpers -------------------------------------------------------------------------
    def _now_s(self) -> float:
        return conversions.nanoseconds_to_seconds(self.get_clock().now().nanoseconds)

    def _report_changes(self) -> None:
        self._guard.run("diagnostics", self._diagnostics.publish, True)

    def _record_context(self) -> RecordContext | None:
        configured = self._configured
        if configured is None:
            return None
        return record_context(configured.config.values, configured.config.parameters_hash)

    def _parameters_hash(self) -> str | None:
        configured = self._configured
        return None if configured is None else configured.config.parameters_hash

    def _live_values(self) -> tuple[dict[str, object], str | None] | None:
        configured = self._configured
        if configured is None:
            return None
        return status_values(configured.live.status())

    def _console_values(self) -> tuple[dict[str, object], str | None] | None:
        problem = self._console_problem
        if problem is not None:
            return {"console_url": "", "console_problem": problem}, problem
        configured = self._configured
        if configured is None or configured.console is None:
            return None
        return configured.console.status(), None

    def _decision_values(self) -> tuple[dict[str, object], list[str], list[str]] | None:
        if self._configured is None:
            return None
        return self._live_iip.status()

    def _audit_failed(self, seq: int | None, reason: str) -> None:
        self._health.audit_failed(seq, reason)
        self.get_logger().error(
            f"audit trail: record seq {seq} not written: {reason}", throttle_duration_sec=2.0
        )
        self._report_changes()

    # -- the life cycle ------------------------------------------------------------------
    def _autostart(self) -> None:
        timer, self._autostart_timer = self._autostart_timer, None
        if timer is not None:
            self.destroy_timer(timer)
        if self._lifecycle != "unconfigured" or self._stopping.is_set():
            return
        if self.trigger_configure() == TransitionCallbackReturn.SUCCESS:
            self.trigger_activate()

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("configure", self._on_configure, state)

    def _on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._configure()
        except Exception as exc:  # any failure: say why and stay unconfigured
            reason = f"{type(exc).__name__}: {exc}" if not str(exc) else str(exc)
            with self._health.lock:
                self._health.configure_error = reason
            trace = ""
            if not isinstance(exc, ParameterError | AuditLogError | WorkerStartError):
                trace = "\n" + traceback.format_exc()  # not a reason we gave: say where
            self.get_logger().error(f"configure failed: {reason}{trace}")
            self._release("unconfigured", "configure failed before its forecast")
            self._report_changes()
            return TransitionCallbackReturn.FAILURE
        with self._health.lock:
            self._health.configure_error = ""
        self._lifecycle = "inactive"
        self._report_changes()
        return TransitionCallbackReturn.SUCCESS

    def _configure(self) -> None:
        started = time.perf_counter()
        logger = self.get_logger()
        config = self._schema.configure()
        note = self._records.open(config.values)
        if note:
            logger.info(note)
        self._pending.skip_to(self._records.last_seq + 1)
        self._state.set_max_age(config.max_age_s)
        if self._state_subscriptions.subscribe(state_source(config.values)):
            logger.info(
                f"state.source {self._state.source}: subscribed to "
                f"{', '.join(self._state_subscriptions.topics)} (the history starts afresh)"
            )
        footprint = FootprintConfig.of(config)
        console = self._open_console(config)
        try:
            outputs = ForecastOutputs(self, console)
        except BaseException:
            if console is not None:
                console.close()
            raise
        self._live_iip.configure(config, outputs)
        self._ticks.set_settings(number(config.values, "footprint.lead_s"), config.max_age_s)
        holder: list[Configured] = []
        live = LiveWorker(
            publish=lambda update: self._guard.run(
                "footprint_publish",
                self._ticks.publish,
                update,
                outputs,
                holder[0].config.world_frame,
            ),
            report_error=lambda text, trace: self._guard.report("footprint_process", text, trace),
            log=logger.info,
        )
        worker = TerminationWorker(
            self._pending,
            self._state,
            outputs,
            self._recorder,
            self._health,
            lambda: holder[0].config,  # this configuration's, changes included
            lambda: self._lifecycle,
            self._guard,
            self._injector,
            logger,
            self._report_changes,
        )
        configured = Configured(config, outputs, live, worker, console)
        holder.append(configured)
        self._configured = configured
        self._records.console = console
        warm, summary = start_beside(
            live, footprint, lambda: worker.warm_up(config), self._stopping
        )
        outputs.live(warm, config.world_frame, pause=lambda: None)
        outputs.forget_pictures()
        live.set_rate(number(config.values, "footprint.rate_hz"))
        worker.start()
        logger.info(
            f"configured: {config.model.settings.kind} model, parameters hash "
            f"{config.parameters_hash}, warmed up in {time.perf_counter() - started:.2f} s "
            f"({summary}); footprint worker pid {live.status().pid}"
        )

    def _open_console(self, config: PredictorConfig) -> ConsoleSink | None:
        """The Foxglove console of ``console.*``, serving; None when off or when it cannot
        listen (said in the log and the diagnostics, WARN: the node forecasts without it)."""
        logger = self.get_logger()
        console, problem = ConsoleSink.open(config.values, config.origin, config.resources.limits)
        self._console_problem = problem
        if problem is not None:
            logger.warning(f"{problem}; the node forecasts without the console")
            return None
        if console is None:
            return None
        console.follow(
            self,
            self._state.lookup,
            self._guard,
            self._console_group,
            lambda: self._lifecycle == "active",
        )
        logger.info(f"console: Foxglove WebSocket on {console.url} (foxglove.sdk.v1)")
        return console

    def _transition(
        self, name: str, work: Callable[[LifecycleState], TransitionCallbackReturn], state: Any
    ) -> TransitionCallbackReturn:
        """A transition callback, one at a time, guarded: a fault is recorded and logged (rclpy
        would turn it into ERROR without a word) and the transition fails with ERROR."""
        with self._transition_lock:
            result = self._guard.run(f"lifecycle {name}", work, state)
        return TransitionCallbackReturn.ERROR if result is None else result

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("activate", self._on_activate, state)

    def _on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._configured is None:
            return TransitionCallbackReturn.FAILURE
        result = super().on_activate(state)  # enables the lifecycle publishers
        if result != TransitionCallbackReturn.SUCCESS:
            return result
        self._lifecycle = "active"
        self._ticks.start(
            self._configured.live, number(self._configured.config.values, "footprint.rate_hz")
        )
        self._live_iip.start()
        config = self._configured.config
        self.get_logger().info(
            f"ready: active, {config.model.settings.kind} model, ensemble "
            f"{config.values['ensemble.size']}, footprint {config.values['footprint.ensemble_size']}"
            f" members at {config.values['footprint.rate_hz']} Hz"
        )
        self._report_changes()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("deactivate", self._on_deactivate, state)

    def _on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._lifecycle = "inactive"
        self._ticks.stop()
        self._live_iip.stop()
        result = super().on_deactivate(state)
        self.get_logger().info("inactive: terminations are recorded, not forecast")
        self._report_changes()
        return result

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("cleanup", self._on_cleanup, state)

    def _on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release("unconfigured", "the node was cleaned up before its forecast")
        self._schema.unconfigure()
        self._lifecycle = "unconfigured"
        self._report_changes()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("shutdown", self._on_shutdown, state)

    def _on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stopping.set()
        self._release("error", "the node shut down before its forecast", final=True)
        self._lifecycle = "finalized"
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release("error", "a lifecycle transition failed before its forecast")
        self._lifecycle = "unconfigured"
        self._report_changes()
        return TransitionCallbackReturn.SUCCESS

    def _release(self, status: RecordStatus, reason: str, final: bool = False) -> None:
        """Stop the workers, record what is still queued, release the publishers.

        ``final`` (shutdown): the queue is closed for good, which also wakes the worker.
        """
        with self._intake.lock:
            configured, self._configured = self._configured, None
        self._ticks.stop()
        self._live_iip.release()
        left = self._pending.close() if final else None
        self._console_problem = None
        if configured is None:
            return
        cut_short = configured.worker.stop(WORKER_STOP_S)
        if left is None:
            taken = self._pending.take(timeout_s=0.0)
            left = [] if taken is None else [*taken[1], taken[0]]
            if taken is not None:
                self._pending.done()
        context = record_context(configured.config.values, configured.config.parameters_hash)
        for request in cut_short:
            self._recorder.finish(request, "error", f"{reason} (it was being forecast)", context)
        for request in left:
            self._recorder.finish(request, status, reason, context)
        configured.live.stop(LIVE_STOP_S)
        configured.outputs.destroy()
        self._records.console = None
        if configured.console is not None:
            configured.console.close()

    # -- parameters ----------------------------------------------------------------------
    def _on_config_change(self, config: PredictorConfig) -> None:
        configured = self._configured
        self._state.set_max_age(config.max_age_s)
        if state_source(config.values) != self._state.source:
            self.get_logger().info(
                f"state.source {config.values['state.source']} takes effect at the next "
                f"configure (in use: {self._state.source})"
            )
        if configured is None:
            return
        old = configured.config.values
        rate_changed = old["footprint.rate_hz"] != config.values["footprint.rate_hz"]
        for name in [n for n in ("console.port", "console.host") if old[n] != config.values[n]]:
            self.get_logger().info(
                f"{name} {config.values[name]} takes effect at the next configure"
            )
        configured.config = config
        self._live_iip.configure(config, configured.outputs)
        self._ticks.set_settings(number(config.values, "footprint.lead_s"), config.max_age_s)
        try:
            configured.live.set_config(FootprintConfig.of(config))
        except (ValueError, KeyError) as exc:
            self.get_logger().error(f"footprint keeps its previous parameters: {exc}")
        if rate_changed and self._lifecycle == "active":
            self._ticks.start(configured.live, number(config.values, "footprint.rate_hz"))
        elif rate_changed:
            configured.live.set_rate(number(config.values, "footprint.rate_hz"))
        self.get_logger().info(
            f"parameters changed (hash {config.parameters_hash}): "
            f"{config.model.settings.kind} model rebuilt for the next forecast"
        )

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == "debug.inject_fault":
                self._injector.arm(str(parameter.value))

    # -- state and terminations ----------------------------------------------------------
    def _on_pose(self, msg: PoseStamped) -> None:
        self._injector.check("pose_callback")
        self._state.on_pose(msg)

    def _on_diagnostics_timer(self) -> None:
        self._injector.check("diagnostics_timer")
        self._diagnostics.publish()

    # -- shutdown ------------------------------------------------------------------------
    def shutdown(self, timeout_s: float = 1.0) -> None:
        """Shut the node down (after the executor has stopped): the ``shutdown`` transition
        (workers stopped, queued terminations recorded), then the audit file written out."""
        if self._shut_down:
            return
        began = time.monotonic()
        self._shut_down = True
        self._stopping.set()
        # A transition in progress (a configure) sees the flag and ends first.
        if self._transition_lock.acquire(timeout=timeout_s):
            self._transition_lock.release()
        if self._lifecycle != "finalized":
            try:
                self.trigger_shutdown()
            except Exception as exc:  # the state machine refused (mid-transition): do it here
                self.get_logger().warning(f"shutdown transition: {exc}")
                self.on_shutdown(LifecycleState("shuttingdown", 0))
        left = self._pending.close()
        if left:
            values = self._schema.values
            context = record_context(values, self._parameters_hash() or "")
            for request in left:
                self._recorder.finish(request, "error", "the node shut down", context)
        for request in left:
            answer(request, Outcome({}, f"seq {request.seq}: the node shut down", False))
        if not self._records.close(timeout_s):
            self.get_logger().error("audit trail: records still queued at shutdown")
        self.get_logger().info(f"shut down in {time.monotonic() - began:.2f} s")

    def destroy_node(self) -> None:
        """Shut down if not done yet, then destroy the node."""
        try:
            if hasattr(self, "_records"):
                self.shutdown()
        finally:
            super().destroy_node()
