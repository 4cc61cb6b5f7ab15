"""A short history of the vehicle's state, and the state at a termination instant.

Pose (position and attitude) and twist (velocity and angular velocity) arrive as separate
samples, each with its own stamp. :class:`StateHistory` pairs them into consistent vehicle states
and answers "what was the state at instant t?" as README's Inputs section states:

- a pose is paired with the twist nearest to it in stamp, within ``max_age_s`` (a twist that
  arrives later and is nearer replaces an earlier pairing); the state's stamp is the pose's;
- a twist in the body frame is rotated into the world frame with the attitude of the pose it is
  paired with;
- between two states the state at t is interpolated (`interpolate_states`); beyond the newest
  (or before the oldest) it is propagated ballistically (`propagate_ballistic`) from the nearest
  state, provided the pose and twist stamps used lie within ``max_age_s`` of t;
- anything else is refused with a reason: no state at all, or none recent enough.

Samples may carry the tracker's covariance (a position covariance with the pose, a velocity
covariance with the twist); the state at an instant carries the covariance of the samples used
(:mod:`tumble_ros.forecast.state_at_instant`). The samples are
:mod:`tumble_ros.forecast.state_samples`'s.

Input that is usable but unusual is taken as well as it can be and said (the note returned by
:meth:`StateHistory.add_pose` and :meth:`StateHistory.add_twist`, for the caller's log line and
diagnostics): a sample out of order is sorted in, one with the stamp of a sample held replaces
it, one stamped ahead of the caller's clock is kept, one with no partner within ``max_age_s``
is kept unpaired. A sample more than ``window_s`` away from the newest one (an unset or garbage
stamp, a straggler, a wild clock) is held back rather than let it clear the history; when the
next sample agrees with it, the clock really jumped (a bag restarted, a simulation reset, a
stream resumed after a long gap) and the history restarts from the two.

The history is bounded in time (``window_s`` behind the newest pose) and in count. It is not
thread-safe: the caller serialises access. No ROS here; stamps are float seconds of the ROS clock.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Callable
from typing import TypeVar

from tumble_ros.forecast.planar_state import (
    VehicleState,
    interpolate_states,
    propagate_ballistic,
)
from tumble_ros.forecast.state_at_instant import (
    PosePair,
    StateAtInstant,
    StateUnavailableError,
    nearest_paired,
    state_at,
)
from tumble_ros.forecast.state_samples import PoseSample, TwistSample, finite_stamp

DEFAULT_WINDOW_S = 10.0
"""How far behind the newest pose the history reaches, s."""

DEFAULT_MAX_SAMPLES = 2000
"""Most poses (and, separately, twists) kept, whatever their stamps."""

RESTART_AFTER = 2
"""Consecutive samples, more than ``window_s`` from the newest and within ``window_s`` of each
other, that make the history restart from them (a clock jump, not one stray stamp)."""


class StreamLimits:
    """How long and how many stamped samples are held: ``state.max_age_s``, a window, a count.

    Parameters
    ----------
    max_age_s : float
        The ``state.max_age_s`` limit, s (settable; finite and > 0).
    window_s : float
        How far behind the newest sample samples are kept, s.
    max_samples : int
        Most samples kept per stream (at least 2).

    Raises
    ------
    ValueError
        If a limit is not positive.
    """

    def __init__(self, max_age_s: float, window_s: float, max_samples: int) -> None:
        if not (math.isfinite(window_s) and window_s > 0.0):
            raise ValueError(f"window_s must be finite and > 0, got {window_s!r}")
        if max_samples < 2:
            raise ValueError(f"max_samples must be at least 2, got {max_samples!r}")
        self.max_age_s = max_age_s
        self.window_s = float(window_s)

    @property
    def max_age_s(self) -> float:
        """The ``state.max_age_s`` limit, s."""
        return self._max_age_s

    @max_age_s.setter
    def max_age_s(self, value: float) -> None:
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"max_age_s must be finite and > 0, got {value!r}")
        self._max_age_s = float(value)


class StateHistory(StreamLimits):
    """Poses and twists of the last ``window_s`` seconds, paired into vehicle states.

    Parameters
    ----------
    max_age_s : float
        Largest distance in time between a pose and its twist, and between the samples used and
        the requested instant, s (the ``state.max_age_s`` parameter).
    window_s : float, optional
        How far behind the newest pose samples are kept, s.
    max_samples : int, optional
        Most poses (and twists) kept.

    Raises
    ------
    ValueError
        If a limit is not positive.
    """

    def __init__(
        self,
        max_age_s: float,
        window_s: float = DEFAULT_WINDOW_S,
        max_samples: int = DEFAULT_MAX_SAMPLES,
    ) -> None:
        super().__init__(max_age_s, window_s, max_samples)
        self._entries: deque[PosePair] = deque(maxlen=int(max_samples))
        self._twists: deque[TwistSample] = deque(maxlen=int(max_samples))
        self.poses_received = 0
        self.twists_received = 0
        self.clock_resets = 0
        self.samples_held_back = 0
        self._held: list[PoseSample | TwistSample] = []

    # -- input -------------------------------------------------------------------------
    def add_pose(self, pose: PoseSample, now_s: float | None = None) -> str | None:
        """Add a pose; pair it with the nearest twist within ``max_age_s``.

        A pose with the stamp of one already held replaces it; one out of order is sorted in.
        A pose more than ``window_s`` from the newest sample is held back until the next sample
        agrees with it (see the module docstring).

        Parameters
        ----------
        pose : PoseSample
            The pose.
        now_s : float, optional
            The caller's clock, s: a pose stamped more than ``max_age_s`` ahead of it is kept
            and said (0 or None: no clock to compare with).

        Returns
        -------
        str or None
            What was unusual about the pose and what was done about it, for a log line; None
            for an ordinary pose.
        """
        self.poses_received += 1
        return self._add(pose, now_s)

    def add_twist(self, twist: TwistSample, now_s: float | None = None) -> str | None:
        """Add a twist; it replaces the pairing of every pose it is nearer to.

        The rest as for :meth:`add_pose`.
        """
        self.twists_received += 1
        return self._add(twist, now_s)

    def _add(self, sample: PoseSample | TwistSample, now_s: float | None) -> str | None:
        notes: list[str] = []
        if now_s is not None and now_s > 0.0 and sample.stamp_s > now_s + self._max_age_s:
            notes.append(
                f"stamped {sample.stamp_s - now_s:.3f} s ahead of the clock (kept; a replay "
                "faster than real time without use_sim_time?)"
            )
        newest = self._newest_stamp_s()
        if newest is not None and abs(sample.stamp_s - newest) > self.window_s:
            notes.append(self._hold_back(sample, newest))
            return "; ".join(notes)
        self._held.clear()
        notes.extend(self._insert(sample))
        return "; ".join(notes) if notes else None

    def _hold_back(self, sample: PoseSample | TwistSample, newest_s: float) -> str:
        """A sample far from the newest: keep it aside; restart from it once another agrees."""
        offset = sample.stamp_s - newest_s
        where = f"{-offset:.3f} s older" if offset < 0.0 else f"{offset:.3f} s newer"
        if self._held and abs(sample.stamp_s - self._held[-1].stamp_s) > self.window_s:
            self._held.clear()
        self._held.append(sample)
        if len(self._held) < RESTART_AFTER:
            self.samples_held_back += 1
            return (
                f"stamp {sample.stamp_s:.9g} s is {where} than the newest sample "
                f"(beyond the {self.window_s:g} s history): held back, unless the next sample "
                "agrees (a clock jump)"
            )
        held, self._held = self._held, []
        self.clear()
        self.clock_resets += 1
        for earlier in held:
            self._insert(earlier)
        jump = "went back" if offset < 0.0 else "jumped ahead"
        return (
            f"the clock {jump} {abs(offset):.3f} s: history restarted from stamp "
            f"{held[0].stamp_s:.9g} s"
        )

    def _insert(self, sample: PoseSample | TwistSample) -> list[str]:
        if isinstance(sample, PoseSample):
            return self._insert_pose(sample)
        return self._insert_twist(sample)

    def _insert_pose(self, pose: PoseSample) -> list[str]:
        notes = []
        entry = PosePair(pose)
        twist = self._nearest_twist(pose.stamp_s)
        if twist is not None:
            entry.pair(twist)
        elif self._twists:
            nearest = self._nearest_twist(pose.stamp_s, within_max_age=False)
            assert nearest is not None
            notes.append(
                f"no twist within state.max_age_s = {self._max_age_s:g} s of it (nearest "
                f"{abs(nearest.stamp_s - pose.stamp_s):.3f} s away): not paired"
            )
        note = _insert_sorted(self._entries, entry, pose.stamp_s, _entry_stamp, "pose")
        if note is not None:
            notes.append(note)
        self._trim()
        return notes

    def _insert_twist(self, twist: TwistSample) -> list[str]:
        notes = []
        note = _insert_sorted(self._twists, twist, twist.stamp_s, _twist_stamp, "twist")
        if note is not None:
            notes.append(note)
        # Re-pair the poses this twist is nearer to. Only those within max_age_s of it can be
        # affected; walk back from the newest until past that range.
        limit = self._max_age_s
        paired = False
        nearest_pose: float | None = None
        for entry in reversed(self._entries):
            distance = abs(entry.stamp_s - twist.stamp_s)
            if nearest_pose is None or distance < nearest_pose:
                nearest_pose = distance
            if entry.stamp_s < twist.stamp_s - limit:
                break
            if distance > limit:
                continue
            current = entry.twist
            if (
                current is None
                or current.stamp_s == twist.stamp_s
                or distance < abs(entry.stamp_s - current.stamp_s)
            ):
                entry.pair(twist)
            paired = paired or entry.twist is twist
        if not paired and nearest_pose is not None and nearest_pose > limit:
            notes.append(
                f"no pose within state.max_age_s = {limit:g} s of it (nearest {nearest_pose:.3f} s "
                "away): not paired"
            )
        self._trim()
        return notes

    def clear(self) -> None:
        """Forget every sample, held back or not (the counters stay)."""
        self._entries.clear()
        self._twists.clear()
        self._held.clear()

    # -- queries -----------------------------------------------------------------------
    def __len__(self) -> int:
        """Number of paired states held."""
        return sum(1 for entry in self._entries if entry.twist is not None)

    @property
    def latest_stamp_s(self) -> float | None:
        """Stamp of the newest paired state, s; None when there is none."""
        for entry in reversed(self._entries):
            if entry.twist is not None:
                return entry.stamp_s
        return None

    def latest(self) -> VehicleState | None:
        """The newest paired state (world frame), or None."""
        for entry in reversed(self._entries):
            if entry.twist is not None:
                return entry.state()
        return None

    def reaches(self, stamp_s: float) -> bool:
        """Whether a pose and a twist stamped at or after ``stamp_s`` are held.

        Until both are, a state at ``stamp_s`` is propagated from an earlier one, or pairs a pose
        at that stamp with an earlier twist; a caller that can wait a moment for the rest (a
        stamped termination, the pose and twist on their own topics) gets the same state
        whatever order they arrive in.
        """
        return bool(
            self._entries
            and self._twists
            and self._entries[-1].stamp_s >= stamp_s
            and self._twists[-1].stamp_s >= stamp_s
        )

    def rate_hz(self) -> float | None:
        """Mean rate of the paired states held, Hz; None with fewer than two."""
        stamps = [entry.stamp_s for entry in self._entries if entry.twist is not None]
        if len(stamps) < 2 or stamps[-1] <= stamps[0]:
            return None
        return (len(stamps) - 1) / (stamps[-1] - stamps[0])

    def lookup(self, stamp_s: float) -> StateAtInstant:
        """The vehicle state at an instant.

        Parameters
        ----------
        stamp_s : float
            The instant, s (ROS clock).

        Returns
        -------
        StateAtInstant
            The state, and which samples gave it.

        Raises
        ------
        StateUnavailableError
            ``no_state`` when no pose has been paired with a twist, ``stale_state`` when no state
            lies within ``max_age_s`` of the instant.
        StateError
            If ``stamp_s`` is not finite.
        """
        stamp = finite_stamp(stamp_s)
        entries = self._entries
        index = bisect.bisect_right(entries, stamp, key=_entry_stamp)
        before = nearest_paired(entries, range(index - 1, -1, -1))
        after = nearest_paired(entries, range(index, len(entries)))
        if before is None and after is None:
            raise StateUnavailableError("no_state", self._no_state_reason())
        limit = self._max_age_s
        if before is not None and before.stamp_s == stamp and before.age_s(stamp) <= limit:
            return state_at(stamp, "sample", before.state(), (before,))
        before_ok = before is not None and before.age_s(stamp) <= limit
        after_ok = after is not None and after.age_s(stamp) <= limit
        if before is not None and after is not None and before_ok and after_ok:
            state = interpolate_states(before.state(), after.state(), stamp)
            return state_at(stamp, "interpolated", state, (before, after))
        usable = [e for e, ok in ((before, before_ok), (after, after_ok)) if ok and e is not None]
        if usable:
            nearest = min(usable, key=lambda e: e.age_s(stamp))
            state = propagate_ballistic(nearest.state(), stamp)
            return state_at(stamp, "propagated", state, (nearest,))
        raise StateUnavailableError("stale_state", self._stale_reason(stamp, before, after))

    # -- internals ---------------------------------------------------------------------
    def _nearest_twist(self, stamp_s: float, within_max_age: bool = True) -> TwistSample | None:
        twists = self._twists
        index = bisect.bisect_left(twists, stamp_s, key=_twist_stamp)
        candidates = [twists[i] for i in (index - 1, index) if 0 <= i < len(twists)]
        if not candidates:
            return None
        nearest = min(candidates, key=lambda t: abs(t.stamp_s - stamp_s))
        if within_max_age and abs(nearest.stamp_s - stamp_s) > self._max_age_s:
            return None
        return nearest

    def _newest_stamp_s(self) -> float | None:
        stamps = []
        if self._entries:
            stamps.append(self._entries[-1].stamp_s)
        if self._twists:
            stamps.append(self._twists[-1].stamp_s)
        return max(stamps) if stamps else None

    def _trim(self) -> None:
        newest = self._newest_stamp_s()
        if newest is None:
            return
        oldest_kept = newest - self.window_s
        while self._entries and self._entries[0].stamp_s < oldest_kept:
            self._entries.popleft()
        # Keep twists a little further back, so the oldest pose can still find its pair.
        while self._twists and self._twists[0].stamp_s < oldest_kept - self._max_age_s:
            self._twists.popleft()

    def _no_state_reason(self) -> str:
        if not self._entries and not self._twists:
            return "no vehicle state received yet (no pose and no twist)"
        if not self._entries:
            return "no pose received yet (twists only)"
        if not self._twists:
            return "no twist received yet (poses only)"
        return f"no pose has a twist within state.max_age_s = {self._max_age_s:g} s of its stamp"

    def _stale_reason(self, stamp_s: float, before: PosePair | None, after: PosePair | None) -> str:
        limit = self._max_age_s
        if stamp_s <= 0.0 and before is None and after is not None:
            return (
                f"the termination instant is {stamp_s:g} s (an unset stamp?), "
                f"{after.age_s(stamp_s):.3f} s before the oldest vehicle state held "
                f"(state.max_age_s = {limit:g} s)"
            )
        if before is not None:
            return (
                f"the latest vehicle state before the termination is {before.age_s(stamp_s):.3f} s "
                f"from it (state.max_age_s = {limit:g} s)"
            )
        assert after is not None
        return (
            f"the termination instant is {after.age_s(stamp_s):.3f} s before the oldest vehicle "
            f"state held (state.max_age_s = {limit:g} s)"
        )


def _entry_stamp(entry: PosePair) -> float:
    return entry.stamp_s


def _twist_stamp(twist: TwistSample) -> float:
    return twist.stamp_s


_Held = TypeVar("_Held", PosePair, TwistSample)


def _insert_sorted(
    held: deque[_Held], item: _Held, stamp_s: float, key: Callable[[_Held], float], kind: str
) -> str | None:
    """Put ``item`` in time order into ``held`` (a bounded deque sorted by ``key``).

    Returns what was unusual (a stamp held already: replaced; older than the newest: sorted in,
    a full deque dropping its oldest) for a note, or None for the usual append at the end.
    """
    index = bisect.bisect_left(held, stamp_s, key=key)
    if index < len(held) and key(held[index]) == stamp_s:
        held[index] = item
        return f"same stamp as a {kind} held: replaces it"
    if index == len(held):
        held.append(item)  # the usual case; a full deque drops its oldest
        return None
    note = f"out of order ({key(held[-1]) - stamp_s:.3f} s older than the newest {kind}): sorted in"
    if len(held) == held.maxlen:
        held.popleft()
        index -= 1
    if index >= 0:
        held.insert(index, item)
    return note


# PoseSample, TwistSample, StateAtInstant and StateUnavailableError are defined in
# state_samples and state_at_instant; they are part of what the history takes and what it
# answers, so they are importable from here too.
__all__ = [
    "DEFAULT_MAX_SAMPLES",
    "DEFAULT_WINDOW_S",
    "RESTART_AFTER",
    "PoseSample",
    "StateAtInstant",
    "StateHistory",
    "StreamLimits",
    "StateUnavailableError",
    "TwistSample",
]
