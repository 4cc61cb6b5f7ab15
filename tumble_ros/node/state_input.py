"""The vehicle state the node follows: its inputs into one :class:`StateHistory`.

Every input of the vehicle's state arrives here, in the shape ``state.source`` selects
(README, "Inputs"):

- ``pose_twist``: ``vehicle/pose`` (``geometry_msgs/PoseStamped``) and ``vehicle/twist``
  (``geometry_msgs/TwistStamped``);
- ``odometry``: ``vehicle/odom`` (``nav_msgs/Odometry``, REP-105: the pose in the world frame,
  the twist in ``child_frame_id``), one pose and one twist per message, each with the
  translational block of its covariance;
- ``gnss``: ``vehicle/fix`` (``sensor_msgs/NavSatFix``), ``vehicle/fix_velocity``
  (``geometry_msgs/TwistWithCovarianceStamped``, ENU at the vehicle) and ``vehicle/imu``
  (``sensor_msgs/Imu``), paired into poses and twists by
  :class:`~tumble_ros.forecast.state_sources.GnssStateConverter`.

The message fields are read by :mod:`tumble_ros.bag.tracker_messages` (the same code reads
them from a bag) and converted by :mod:`tumble_ros.forecast.state_sources`; every source ends
as the pose and twist samples of :mod:`tumble_ros.forecast.state_history`.

:class:`StateSubscriptions` makes the subscriptions of one source only, so two sources never
mix; they exist in every lifecycle state, so that the history is full when the node becomes
active. A new ``state.source`` takes effect at the next ``configure``: the old source's
subscriptions go, the history is emptied, the new source's subscriptions come (a handler also
drops a message of a source other than the current one, should one be in flight meanwhile).

The history sits behind a lock (the termination worker, the footprint tick and the diagnostics
read it from other threads) with a condition that says when a sample arrived (a stamped
termination just beyond the newest state waits for the samples at its instant).

Refused samples (``ignoring vehicle state: ...``) and unusual ones (``vehicle state: ...``:
a bad covariance, a fix below STATUS_FIX, an IMU orientation refused, a GNSS sample given up)
are logged, throttled, and counted in the health; the diagnostics say so.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from geometry_msgs.msg import PoseStamped, TwistStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Imu, NavSatFix

from tumble_ros.bag import tracker_messages
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import (
    QUATERNION_NORM_TOLERANCE,
    StateError,
    VehicleState,
    quaternion_norm_error,
)
from tumble_ros.forecast.state_history import StateAtInstant, StateHistory
from tumble_ros.forecast.state_sources import (
    FIX_TOPIC,
    FIX_VELOCITY_TOPIC,
    IMU_TOPIC,
    ODOMETRY_TOPIC,
    POSE_TOPIC,
    STATE_SOURCES,
    TWIST_TOPIC,
    Converted,
    StateSource,
)
from tumble_ros.node import conversions
from tumble_ros.node.diagnostics import Health
from tumble_ros.node.guard import FaultGuard
from tumble_ros.parameters import ParameterValue, number

if TYPE_CHECKING:
    from tumble_ros.forecast.gnss_converter import GnssStateConverter

#: Throttle of the log lines about rejected and unusual input, s.
INPUT_LOG_PERIOD_S = 2.0


def state_source(values: Mapping[str, ParameterValue]) -> StateSource:
    """``state.source`` of a parameter set (the schema has checked it is one of them)."""
    source = str(values["state.source"])
    if source not in STATE_SOURCES:
        raise ValueError(f"state.source must be one of {', '.join(STATE_SOURCES)}, got {source!r}")
    return source  # type: ignore[return-value]


class StateInput:
    """The state history and the handlers that fill it.

    Parameters
    ----------
    values : callable
        The current parameter values (frames, origin, ``state.max_age_s``): read at every
        sample, in every lifecycle state.
    now_s : callable
        The node's ROS clock, s.
    health : Health
        Where rejections and notes are counted.
    logger : object
        The node's logger (``warning`` with ``throttle_duration_sec``).
    report : callable
        ``report()``: publish the diagnostics if their level or message changed.
    source : {'pose_twist', 'odometry', 'gnss'}
        The input in use (``state.source``); see :meth:`set_source`.
    """

    def __init__(
        self,
        values: Callable[[], Mapping[str, ParameterValue]],
        now_s: Callable[[], float],
        health: Health,
        logger: Any,
        report: Callable[[], None],
        source: StateSource = "pose_twist",
    ) -> None:
        self._values = values
        self._now_s = now_s
        self._health = health
        self._logger = logger
        self._report = report
        self._source: StateSource = source
        self._history = StateHistory(max_age_s=number(values(), "state.max_age_s"))
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        # GNSS pairing: its own lock (it runs outside the history's, which it feeds)
        self._gnss_lock = threading.Lock()
        self._gnss: GnssStateConverter | None = None

    # -- reading -------------------------------------------------------------------------
    @property
    def source(self) -> StateSource:
        """The input in use (``state.source`` at the last configure, or at construction)."""
        return self._source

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
        with self._gnss_lock:
            if self._gnss is not None:
                self._gnss.max_age_s = max_age_s

    def set_source(self, source: StateSource) -> bool:
        """Use another input; returns whether it changed.

        On a change the history and the GNSS pairing are emptied, so that no state pairs a
        sample of one source with one of another.
        """
        if source == self._source:
            return False
        with self._lock:
            self._source = source
            self._history.clear()
        with self._gnss_lock:
            self._gnss = None
        return True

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

    def _takes(self, source: StateSource) -> bool:
        """Whether a message of ``source`` is for the input in use (see the module docstring)."""
        return source == self._source

    def _stamp_s(self, msg: Any, name: str) -> float | None:
        """The message's stamp, s; None (refused) when it is unset or negative."""
        try:
            return conversions.sample_stamp_s(msg.header.stamp)
        except StateError as exc:
            self._reject(f"{name}: {exc}")
            return None

    def _add(self, converted: Converted, name: str) -> None:
        """Add what one message gave to the history, and say its notes."""
        notes = list(converted.notes)
        if converted.poses or converted.twists:
            now_s = self._now_s()
            with self._arrived:
                for pose in converted.poses:
                    notes.append(self._history.add_pose(pose, now_s) or "")
                for twist in converted.twists:
                    notes.append(self._history.add_twist(twist, now_s) or "")
                self._arrived.notify_all()
        for note in dict.fromkeys(n for n in notes if n):
            self._note(note if note.startswith("vehicle/") else f"{name}: {note}")

    def on_pose(self, msg: PoseStamped) -> None:
        """``vehicle/pose``: the centre of mass and attitude, in the world frame."""
        if not self._takes("pose_twist"):
            return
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
        if not self._takes("pose_twist"):
            return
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

    def on_odometry(self, msg: Odometry) -> None:
        """``vehicle/odom``: a pose in the world frame and a twist in ``child_frame_id``."""
        if not self._takes("odometry"):
            return
        stamp_s = self._stamp_s(msg, ODOMETRY_TOPIC)
        if stamp_s is None:
            return
        values = self._values()
        try:
            converted = tracker_messages.odometry(
                msg, stamp_s, str(values["world_frame"]), str(values["body_frame"])
            )
        except StateError as exc:
            self._reject(f"{ODOMETRY_TOPIC}: {exc}")
            return
        self._add(converted, ODOMETRY_TOPIC)

    # -- GNSS ----------------------------------------------------------------------------
    def _converter(self) -> GnssStateConverter:
        """The GNSS pairing, for the current origin and ``state.max_age_s`` (with the lock)."""
        # Imported on the first GNSS message: it needs scipy.spatial, half a second to import,
        # which the node's start with the other sources need not pay.
        from tumble_ros.forecast.gnss_converter import GnssStateConverter

        values = self._values()
        origin = GeodeticOrigin.from_parameters(values)
        converter = self._gnss
        if converter is None or converter.origin != origin:
            # A new origin moves every world position: the samples held are not reused.
            converter = GnssStateConverter(origin, number(values, "state.max_age_s"))
            self._gnss = converter
        return converter

    def _gnss_message(
        self, msg: Any, name: str, add: Callable[[GnssStateConverter, float], Converted]
    ) -> None:
        if not self._takes("gnss"):
            return
        stamp_s = self._stamp_s(msg, name)
        if stamp_s is None:
            return
        try:
            with self._gnss_lock:
                converted = add(self._converter(), stamp_s)
        except (StateError, ValueError) as exc:
            self._reject(f"{name}: {exc}")
            return
        self._add(converted, name)

    def on_fix(self, msg: NavSatFix) -> None:
        """``vehicle/fix``: a WGS-84 position; noted and not used below STATUS_FIX."""
        self._gnss_message(
            msg,
            FIX_TOPIC,
            lambda gnss, stamp_s: gnss.add_fix(tracker_messages.navsat_reading(msg, stamp_s)),
        )

    def on_fix_velocity(self, msg: TwistWithCovarianceStamped) -> None:
        """``vehicle/fix_velocity``: the velocity in the ENU axes at the vehicle."""
        self._gnss_message(
            msg,
            FIX_VELOCITY_TOPIC,
            lambda gnss, stamp_s: gnss.add_fix_velocity(
                tracker_messages.fix_velocity_reading(msg, stamp_s)
            ),
        )

    def on_imu(self, msg: Imu) -> None:
        """``vehicle/imu``: the attitude (refused when its covariance says it is not known) and
        the body rates."""
        self._gnss_message(
            msg,
            IMU_TOPIC,
            lambda gnss, stamp_s: gnss.add_imu(tracker_messages.imu_reading(msg, stamp_s)),
        )


class StateSubscriptions:
    """The subscriptions of the input in use, and the switch to another at configure.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    state : StateInput
        The handlers.
    guard : FaultGuard
        Every callback guarded.
    callback_group : CallbackGroup
        The state subscriptions' mutually exclusive group.
    qos : QoSProfile
        Their QoS (``node.qos.STATE_QOS``: the same for every input).
    on_pose : callable, optional
        The handler of ``vehicle/pose`` (the node's, which may inject a test fault first);
        ``state.on_pose`` by default.
    """

    def __init__(
        self,
        node: Any,
        state: StateInput,
        guard: FaultGuard,
        callback_group: Any,
        qos: QoSProfile,
        on_pose: Callable[[PoseStamped], None] | None = None,
    ) -> None:
        self._node = node
        self._state = state
        self._guard = guard
        self._group = callback_group
        self._qos = qos
        self._handlers: dict[StateSource, tuple[tuple[type, str, str, Callable[..., None]], ...]]
        self._handlers = {
            "pose_twist": (
                (PoseStamped, POSE_TOPIC, "pose_callback", on_pose or state.on_pose),
                (TwistStamped, TWIST_TOPIC, "twist_callback", state.on_twist),
            ),
            "odometry": ((Odometry, ODOMETRY_TOPIC, "odometry_callback", state.on_odometry),),
            "gnss": (
                (NavSatFix, FIX_TOPIC, "fix_callback", state.on_fix),
                (
                    TwistWithCovarianceStamped,
                    FIX_VELOCITY_TOPIC,
                    "fix_velocity_callback",
                    state.on_fix_velocity,
                ),
                (Imu, IMU_TOPIC, "imu_callback", state.on_imu),
            ),
        }
        self._subscriptions: list[Any] = []
        self._subscribed: StateSource | None = None

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics subscribed (relative names)."""
        if self._subscribed is None:
            return ()
        return tuple(topic for _, topic, _, _ in self._handlers[self._subscribed])

    def subscribe(self, source: StateSource) -> bool:
        """Subscribe to the topics of ``source`` only; returns whether anything changed.

        The subscriptions of another source are destroyed first, then the history is emptied
        (:meth:`StateInput.set_source`), then the new ones are made.
        """
        if source == self._subscribed:
            return False
        for subscription in self._subscriptions:
            self._node.destroy_subscription(subscription)
        self._subscriptions = []
        self._state.set_source(source)
        for msg_type, topic, place, handler in self._handlers[source]:
            self._subscriptions.append(
                self._node.create_subscription(
                    msg_type,
                    topic,
                    self._guard.callback(place, handler),
                    self._qos,
                    callback_group=self._group,
                )
            )
        self._subscribed = source
        return True
