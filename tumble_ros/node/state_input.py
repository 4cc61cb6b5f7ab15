"""The vehicle state the node follows: its inputs into one :class:`StateHistory`.

Every input of the vehicle's state arrives here: today ``vehicle/pose``
(``geometry_msgs/PoseStamped``) and ``vehicle/twist`` (``geometry_msgs/TwistStamped``). A new
kind of input (an Odometry, a GNSS fix with its velocity and an IMU) is one more handler here that
converts its message to the samples of :mod:`tumble_ros.forecast.state_history` and adds them,
plus its subscription in the node. The subscriptions exist in every lifecycle state, so that the
history is full when the node becomes active.

The history sits behind a lock (the termination worker, the footprint tick and the diagnostics
read it from other threads) with a condition that says when a sample arrived (a stamped
termination just beyond the newest state waits for the samples at its instant).

Refused samples (``ignoring vehicle state: ...``) and unusual ones (``vehicle state: ...``) are
logged, throttled, and counted in the health; the diagnostics say so.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from geometry_msgs.msg import PoseStamped, TwistStamped

from tumble_ros.forecast.planar_state import (
    QUATERNION_NORM_TOLERANCE,
    StateError,
    VehicleState,
    quaternion_norm_error,
)
from tumble_ros.forecast.state_history import StateAtInstant, StateHistory
from tumble_ros.node import conversions
from tumble_ros.node.diagnostics import Health
from tumble_ros.parameters import ParameterValue, number

#: Throttle of the log lines about rejected and unusual input, s.
INPUT_LOG_PERIOD_S = 2.0


class StateInput:
    """The state history and the handlers that fill it.

    Parameters
    ----------
    values : callable
        The current parameter values (frames, ``state.max_age_s``): read at every sample, in
        every lifecycle state.
    now_s : callable
        The node's ROS clock, s.
    health : Health
        Where rejections and notes are counted.
    logger : object
        The node's logger (``warning`` with ``throttle_duration_sec``).
    report : callable
        ``report()``: publish the diagnostics if their level or message changed.
    """

    def __init__(
        self,
        values: Callable[[], Mapping[str, ParameterValue]],
        now_s: Callable[[], float],
        health: Health,
        logger: Any,
        report: Callable[[], None],
    ) -> None:
        self._values = values
        self._now_s = now_s
        self._health = health
        self._logger = logger
        self._report = report
        self._history = StateHistory(max_age_s=number(values(), "state.max_age_s"))
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)

    # -- reading -------------------------------------------------------------------------
    def lookup(self, stamp_s: float) -> StateAtInstant:
        """The state at an instant (`StateHistory.lookup`).

        Raises
        ------
        StateUnavailableError
            When there is none, or none recent enough.
        """
        with self._lock:
            return self._history.lookup(stamp_s)

    def latest(self) -> VehicleState | None:
        """The newest paired state (world frame), or None (`StateHistory.latest`)."""
        with self._lock:
            return self._history.latest()

    def snapshot(self) -> tuple[float | None, float | None, int, int, int]:
        """Newest stamp (s), rate (Hz), states held, poses and twists received."""
        with self._lock:
            history = self._history
            return (
                history.latest_stamp_s,
                history.rate_hz(),
                len(history),
                history.poses_received,
                history.twists_received,
            )

    def set_max_age(self, max_age_s: float) -> None:
        with self._lock:
            self._history.max_age_s = max_age_s

    def await_state_after(
        self, stamp_s: float, max_age_s: float, grace_s: float, stopping: threading.Event
    ) -> None:
        """Wait (up to ``grace_s``) for a pose and a twist at or after ``stamp_s`` when the
        newest state is within ``max_age_s`` before it: the state at the instant is then the
        same whatever order pose, twist and termination arrived in."""
        deadline = time.monotonic() + grace_s
        with self._arrived:
            while not stopping.is_set():
                latest = self._history.latest_stamp_s
                if latest is None or self._history.reaches(stamp_s) or stamp_s - latest > max_age_s:
                    return
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    return
                self._arrived.wait(remaining)

    # -- the inputs ----------------------------------------------------------------------
    def _reject(self, reason: str) -> None:
        self._health.input_rejected(reason)
        self._logger.warning(
            f"ignoring vehicle state: {reason}", throttle_duration_sec=INPUT_LOG_PERIOD_S
        )
        self._report()

    def _note(self, note: str) -> None:
        first = self._health.input_noted(note)
        self._logger.warning(f"vehicle state: {note}", throttle_duration_sec=INPUT_LOG_PERIOD_S)
        if first:  # a replay ahead of the clock notes every sample: report once, then at 1 Hz
            self._report()

    def on_pose(self, msg: PoseStamped) -> None:
        """``vehicle/pose``: the centre of mass and attitude, in the world frame."""
        world = str(self._values()["world_frame"])
        if msg.header.frame_id != world:
            self._reject(
                f"vehicle/pose in frame {msg.header.frame_id!r}, expected the world frame {world!r}"
            )
            return
        try:
            sample = conversions.pose_sample(msg)
        except StateError as exc:
            self._reject(f"vehicle/pose: {exc}")
            return
        with self._arrived:
            note = self._history.add_pose(sample, self._now_s())
            self._arrived.notify_all()
        if float(quaternion_norm_error(sample.orientation_xyzw)) > QUATERNION_NORM_TOLERANCE:
            self._note("vehicle/pose orientation is not a unit quaternion: normalised")
        if note is not None:
            self._note(f"vehicle/pose: {note}")

    def on_twist(self, msg: TwistStamped) -> None:
        """``vehicle/twist``: the velocity, in the world frame or the body frame."""
        values = self._values()
        world, body = str(values["world_frame"]), str(values["body_frame"])
        frame = msg.header.frame_id
        if frame == world:
            in_body = False
        elif frame == body:
            in_body = True
        else:
            self._reject(
                f"vehicle/twist in frame {frame!r}, expected {world!r} (world) or {body!r} (body)"
            )
            return
        try:
            sample = conversions.twist_sample(msg, in_body)
        except StateError as exc:
            self._reject(f"vehicle/twist: {exc}")
            return
        with self._arrived:
            note = self._history.add_twist(sample, self._now_s())
            self._arrived.notify_all()
        if note is not None:
            self._note(f"vehicle/twist: {note}")
