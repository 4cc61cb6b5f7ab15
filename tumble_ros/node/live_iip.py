"""The vacuum IIP at its own rate, the alarm that follows its track, and what the latest
footprint refresh decided: in the node's process, off the termination path.

:class:`LiveIip` runs while the node is active, in a callback group of its own:

- a timer at ``iip.rate_hz`` of the node's ROS clock (``use_sim_time`` honoured): each tick takes
  the newest vehicle state, when one has arrived since the last tick, computes its classic vacuum
  IIP (`~tumble_ros.node.live_decisions.state_iip`: microseconds) and publishes it on
  ``debris/iip``, stamped with the state's instant. Without an impact (orbit, escape) nothing is
  published, so the latched message stays the last impact point, and the diagnostics WARN;
- at the same tick the IIP joins its track (`~tumble_ros.forecast.alarm.IipTrack`) and the alarm
  is evaluated (`~tumble_ros.forecast.alarm.evaluate_alarm` on the track, combined with the
  statuses the latest refresh held against the footprint and the nominal impact:
  `~tumble_ros.forecast.alarm.combine_alarm`), so that a crossing is reported within one IIP
  period. ``debris/alarm`` is published when the state of the alarm or of an area changes, and
  once a second (a timer of the steady clock, so that it goes on while a simulated clock
  stands); the limit areas' markers when an area's state changes.

Why here and not in the footprint worker process: the alarm must follow the IIP at the IIP's rate,
and the worker is busy with one refresh for most of each period (and runs in the background,
where a busy machine may starve it). Its cost here is small: the track against the areas without
the footprint (whose polygon operations, the costly part, run in the worker at each refresh);
docs/node.md gives the figure.

The footprint client hands each refresh to :meth:`LiveIip.note_refresh` (the held statuses, the
risk, the footprint's claim); :meth:`LiveIip.record_fields` gives every termination's record the
alarm and the risk as they stand, and :meth:`LiveIip.status` the diagnostics' part.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Header

from tumble_ros.forecast.alarm import (
    AlarmResult,
    AlarmSettings,
    IipTrack,
    combine_alarm,
    evaluate_alarm,
)
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.limits import CLEAR, LimitSet, LimitStatus, area_state
from tumble_ros.forecast.planar_state import StateError
from tumble_ros.node import conversions
from tumble_ros.node.footprint_process import LiveUpdate
from tumble_ros.node.guard import FaultGuard
from tumble_ros.node.live_decisions import StateIip, state_iip
from tumble_ros.node.markers import limit_markers, limit_rings_enu
from tumble_ros.node.outputs import ForecastOutputs
from tumble_ros.node.ros_parameters import PredictorConfig
from tumble_ros.node.state_input import StateInput
from tumble_ros.parameters import number
from tumble_ros.physics.fall import FallModel

#: ``debris/alarm`` goes out at least this often, s (steady clock).
ALARM_PERIOD_S = 1.0


@dataclass(frozen=True)
class _Setup:
    """What one configuration gives the IIP and the alarm."""

    model: FallModel
    origin: GeodeticOrigin
    frame: str
    rate_hz: float
    limits: LimitSet | None
    settings: AlarmSettings
    ground_altitude_m: float
    rings: list[Any]

    @property
    def limit_names(self) -> list[str]:
        return [] if self.limits is None else [area.name for area in self.limits.areas]

    @classmethod
    def of(cls, config: PredictorConfig, previous: _Setup | None) -> _Setup:
        limits = config.resources.limits
        ground = float(config.model.settings.ground_altitude_m)
        rings: list[Any] = []
        if (
            previous is not None
            and previous.limits is limits
            and previous.origin == config.origin
            and previous.ground_altitude_m == ground
        ):
            rings = previous.rings
        elif limits is not None:
            rings = limit_rings_enu(limits, config.origin, ground)
        return cls(
            model=config.model,
            origin=config.origin,
            frame=config.world_frame,
            rate_hz=number(config.values, "iip.rate_hz"),
            limits=limits,
            settings=AlarmSettings.from_parameters(config.values),
            ground_altitude_m=ground,
            rings=rings,
        )


class LiveIip:
    """The vacuum IIP's ticks, the alarm, and the latest refresh's decisions (module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its timers and ROS clock).
    state : StateInput
        The vehicle state.
    guard : FaultGuard
        Keeps a fault in a tick local (``iip_tick``, ``alarm_timer``).
    report : callable
        Publishes the diagnostics if their level or message changed.
    """

    def __init__(
        self, node: Any, state: StateInput, guard: FaultGuard, report: Callable[[], None]
    ) -> None:
        self._node = node
        self._state = state
        self._guard = guard
        self._report = report
        self._group = MutuallyExclusiveCallbackGroup()
        self._lock = threading.Lock()
        self._timers: list[Any] = []
        self._setup: _Setup | None = None
        self._outputs: ForecastOutputs | None = None
        self._track = IipTrack()
        # Behind the lock:
        self._iip: StateIip | None = None
        self._iips_published = 0
        self._last_state_stamp: float | None = None
        self._held: tuple[LimitStatus, ...] = ()
        self._held_stamp_s: float | None = None
        self._risk: dict[str, Any] | None = None
        self._claim: dict[str, Any] | None = None
        self._alarm: AlarmResult | None = None
        self._published: tuple[Any, ...] | None = None
        self._shown: tuple[Any, ...] | None = None
        self._changed = False

    # -- life cycle ----------------------------------------------------------------------
    def configure(self, config: PredictorConfig, outputs: ForecastOutputs) -> None:
        """Take a configuration (at configure, and at every accepted parameter change)."""
        with self._lock:
            previous = self._setup
            setup = _Setup.of(config, previous)
            self._setup, self._outputs = setup, outputs
            if previous is None or previous.limits is not setup.limits:
                # statuses of other areas: wait for the next refresh's
                self._held, self._held_stamp_s = (), None
                self._shown = None
            self._changed = True
        if previous is not None and previous.rate_hz != setup.rate_hz and self._timers:
            self.start()

    def start(self) -> None:
        """Tick (while the node is active)."""
        self.stop()
        setup = self._setup
        if setup is None:
            return
        if setup.rate_hz > 0.0:
            self._timers.append(
                self._node.create_timer(
                    1.0 / setup.rate_hz,
                    self._guard.timer("iip_tick", self._tick),
                    callback_group=self._group,
                )
            )
        self._timers.append(
            self._node.create_timer(
                ALARM_PERIOD_S,
                self._guard.timer("alarm_timer", self._heartbeat),
                callback_group=self._group,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
        )

    def stop(self) -> None:
        timers, self._timers = self._timers, []
        for timer in timers:
            self._node.destroy_timer(timer)

    def release(self) -> None:
        """Forget the configuration and its outputs (cleanup)."""
        self.stop()
        with self._lock:
            self._setup = self._outputs = None

    # -- the IIP's ticks -----------------------------------------------------------------
    def _tick(self) -> None:
        setup, outputs = self._setup, self._outputs
        state = self._state.latest()
        if setup is None or outputs is None or state is None:
            return
        with self._lock:
            if state.stamp_s == self._last_state_stamp:
                return
            self._last_state_stamp = state.stamp_s
        try:
            iip = state_iip(setup.model, state)
        except (StateError, ValueError):
            return
        point = iip.enu_m
        if point is None:
            # no IIP: none to follow either (a stale one must not drive the alarm)
            self._track.clear()
        else:
            outputs.iip(iip, setup.frame)
            if not self._track.add(iip.stamp_s, point):
                # the clock went back (a simulation reset, a looping replay): a new track
                self._track.clear()
                self._track.add(iip.stamp_s, point)
        with self._lock:
            before = None if self._iip is None else self._iip.impact.status
            self._iip = iip
            if point is not None:
                self._iips_published += 1
        self._evaluate(setup, outputs, force=False)
        if before != iip.impact.status:
            self._report()

    def _heartbeat(self) -> None:
        setup, outputs = self._setup, self._outputs
        if setup is None or outputs is None:
            return
        self._evaluate(setup, outputs, force=True)

    # -- the alarm -----------------------------------------------------------------------
    def _evaluate(self, setup: _Setup, outputs: ForecastOutputs, force: bool) -> None:
        """The alarm now: published on a change (``force``: in any case)."""
        with self._lock:
            held, held_stamp = self._held, self._held_stamp_s
            self._changed = False
        limits = setup.limits
        if limits is None or len(limits) == 0:
            stamp = self._newest_stamp(held_stamp)
            alarm = AlarmResult(stamp, CLEAR, (), ())
        else:
            alarm = evaluate_alarm(limits, setup.origin, self._track, setup.settings)
            if held:
                alarm = combine_alarm(alarm, held, setup.settings.warning_s)
            if alarm.stamp_s is None:
                alarm = AlarmResult(
                    self._newest_stamp(held_stamp),
                    alarm.state,
                    alarm.statuses,
                    alarm.times_to_violation_s,
                )
        states = tuple(
            area_state(status.violated, time, setup.settings.warning_s)
            for status, time in zip(alarm.statuses, alarm.times_to_violation_s, strict=True)
        )
        names = tuple(status.name for status in alarm.statuses)
        key = (alarm.state, names, states)
        with self._lock:
            changed = key != self._published
            self._alarm = alarm
            show = (names, states) != self._shown
            if changed or force:
                self._published = key
            if show:
                self._shown = (names, states)
        if changed or force:
            outputs.alarm(alarm.message())
        if show:
            stamp = 0.0 if alarm.stamp_s is None else alarm.stamp_s
            header = Header(
                stamp=conversions.nanoseconds_to_time(round(stamp * 1e9)), frame_id=setup.frame
            )
            outputs.limits(limit_markers(setup.rings, states, header))
        if changed:
            self._report()

    def _newest_stamp(self, held_stamp: float | None) -> float | None:
        stamps = self._track.stamps_s
        return float(stamps[-1]) if stamps.size else held_stamp

    # -- the refreshes -------------------------------------------------------------------
    def note_refresh(self, update: LiveUpdate) -> None:
        """A footprint refresh (on the footprint client's thread): its held statuses for the
        alarm's next evaluation, its risk and its footprint's claim."""
        decisions = update.decisions
        setup = self._setup
        with self._lock:
            names = [] if setup is None or setup.limits is None else setup.limit_names
            if [status.name for status in decisions.held] == names:
                self._held, self._held_stamp_s = decisions.held, update.stamp_s
            self._risk = decisions.risk
            self._claim = decisions.claim
            self._changed = True

    def times_to_violation(self) -> tuple[tuple[str, float | None], ...]:
        """Each area's time to violation as the alarm last had it, s, by name."""
        with self._lock:
            alarm = self._alarm
        if alarm is None:
            return ()
        return tuple(
            (status.name, time)
            for status, time in zip(alarm.statuses, alarm.times_to_violation_s, strict=True)
        )

    # -- what others read ----------------------------------------------------------------
    def record_fields(self) -> dict[str, Any]:
        """The alarm and the risk as they stand, for a termination's record: ``alarm``
        (``state``, ``stamp_s``), ``limits`` (each area's entry) and ``risk`` (None when not
        known)."""
        with self._lock:
            alarm, risk = self._alarm, self._risk
        if alarm is None:
            return {"alarm": None, "limits": None, "risk": risk}
        message = alarm.message()
        return {
            "alarm": {"state": message["state"], "stamp_s": message["stamp_s"]},
            "limits": message["limits"],
            "risk": risk,
        }

    def status(self) -> tuple[dict[str, object], list[str], list[str]]:
        """The diagnostics' values, problems (WARN) and errors (ERROR)."""
        with self._lock:
            setup, iip, alarm = self._setup, self._iip, self._alarm
            risk, claim, published = self._risk, self._claim, self._iips_published
        values: dict[str, object] = {
            "iip_rate_hz": None if setup is None else f"{setup.rate_hz:g}",
            "iip_status": "" if iip is None else iip.impact.status,
            "iip_stamp_s": None if iip is None else repr(iip.stamp_s),
            "iip_fall_time_s": None
            if iip is None or iip.fall_time_s is None
            else f"{iip.fall_time_s:.3f}",
            "iips_published": published,
            "alarm_state": None if alarm is None else alarm.state,
            "alarm_areas": 0 if alarm is None else len(alarm.statuses),
            "alarm_violated": ""
            if alarm is None
            else ", ".join(s.name for s in alarm.statuses if s.violated),
            "alarm_time_to_violation_s": _soonest(alarm),
            "risk_ec": None if risk is None else f"{risk['ec']:.6g}",
            "risk_limit": None if risk is None else f"{risk['limit']:g}",
            "risk_exceeds": None if risk is None else bool(risk["exceeds"]),
            "footprint_confidence": None if claim is None else f"{claim['confidence']:g}",
            "footprint_confidence_achieved": None
            if claim is None
            else f"{claim['confidence_achieved']:.4f}",
        }
        problems: list[str] = []
        errors: list[str] = []
        if iip is not None and not iip.is_impact:
            problems.append(
                f"vacuum IIP: no impact ({iip.impact.status}): debris/iip keeps the last impact "
                "point"
            )
        if alarm is not None and alarm.state == "violation":
            names = ", ".join(s.name for s in alarm.statuses if s.violated)
            errors.append(f"alarm violation: {names}")
        elif alarm is not None and alarm.state == "warning":
            problems.append(f"alarm warning: a limit area in {_soonest(alarm)} s")
        if risk is not None and risk["exceeds"]:
            problems.append(
                f"risk: conditional expected casualties {risk['ec']:.3g} above risk.limit "
                f"{risk['limit']:g}"
            )
        if claim is not None and claim["confidence_achieved"] < claim["confidence"]:
            problems.append(
                f"footprint claims containment {claim['containment']:g} with confidence "
                f"{claim['confidence_achieved']:.3f} only (footprint.confidence "
                f"{claim['confidence']:g})"
            )
        return values, problems, errors


def _soonest(alarm: AlarmResult | None) -> str | None:
    """The smallest positive time to violation of an area not violated, s, as text."""
    if alarm is None:
        return None
    times = [
        time
        for status, time in zip(alarm.statuses, alarm.times_to_violation_s, strict=True)
        if time is not None and not status.violated and math.isfinite(time)
    ]
    return None if not times else f"{min(times):.3f}"


__all__ = ["ALARM_PERIOD_S", "LiveIip"]
