"""A pose paired with its twist, and the state at an instant made from the pairs used.

:class:`StateAtInstant` is the answer of
:meth:`~tumble_ros.forecast.state_history.StateHistory.lookup`: the state, which samples gave
it and how (a sample, interpolation, ballistic propagation), and the covariance of the samples
used: a sample's own (a body-frame velocity covariance rotated into the world frame with the
pose's attitude, as the velocity is), the linear interpolation of the two samples' covariances
between them, and for a propagated state the position covariance grown with the velocity's,
``P + dt^2 Pv`` (position and velocity errors taken as independent: the cross-covariance, which
no message in use carries, is left out). :class:`StateUnavailableError` says why there is none.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from tumble_ros.forecast.covariance import rotate_covariance
from tumble_ros.forecast.planar_state import (
    FloatArray,
    StateError,
    VehicleState,
    body_to_world,
    quaternion_to_matrix,
)
from tumble_ros.forecast.state_samples import PoseSample, TwistSample

LookupMethod = Literal["sample", "interpolated", "propagated"]
Unavailable = Literal["no_state", "stale_state"]


@dataclass(eq=False)
class PosePair:
    """A pose and the twist paired with it (None until one arrives within max_age_s)."""

    pose: PoseSample
    twist: TwistSample | None = None
    _state: VehicleState | None = field(default=None, repr=False)

    @property
    def stamp_s(self) -> float:
        return self.pose.stamp_s

    def pair(self, twist: TwistSample) -> None:
        self.twist = twist
        self._state = None

    def state(self) -> VehicleState:
        """The vehicle state of this pair, world frame, stamped with the pose's stamp."""
        if self._state is None:
            twist = self.twist
            assert twist is not None  # only paired entries are turned into states
            velocity, omega = twist.linear_m_s, twist.angular_rad_s
            if twist.in_body_frame:
                velocity = body_to_world(self.pose.orientation_xyzw, velocity)
                omega = body_to_world(self.pose.orientation_xyzw, omega)
            self._state = VehicleState(
                stamp_s=self.pose.stamp_s,
                position_m=self.pose.position_m,
                velocity_m_s=velocity,
                orientation_xyzw=self.pose.orientation_xyzw,
                angular_velocity_rad_s=omega,
            )
        return self._state

    def covariances(self) -> tuple[FloatArray | None, FloatArray | None]:
        """Position (m^2) and velocity ((m/s)^2) covariances of this pair, world frame."""
        twist = self.twist
        assert twist is not None
        velocity = twist.linear_covariance_m2_s2
        if velocity is not None and twist.in_body_frame:
            velocity = rotate_covariance(velocity, quaternion_to_matrix(self.pose.orientation_xyzw))
        return self.pose.position_covariance_m2, velocity

    def covariance_notes(self) -> tuple[str, ...]:
        """Why the pose or the twist carries no covariance, as the samples say."""
        assert self.twist is not None
        notes = (self.pose.covariance_note, self.twist.covariance_note)
        return tuple(note for note in notes if note)

    def age_s(self, stamp_s: float) -> float:
        """The larger distance in time of the pose's and the twist's stamps from ``stamp_s``."""
        assert self.twist is not None
        return max(abs(self.pose.stamp_s - stamp_s), abs(self.twist.stamp_s - stamp_s))


@dataclass(frozen=True, eq=False)
class StateAtInstant:
    """The vehicle state at a requested instant, and how it was obtained.

    Attributes
    ----------
    state : VehicleState
        The state at ``stamp_s`` (world frame).
    stamp_s : float
        The requested instant, s.
    method : {'sample', 'interpolated', 'propagated'}
        A sample at that very stamp, interpolation between the two bracketing states, or
        ballistic propagation from the nearest state.
    pose_stamps_s : tuple of float
        Stamps of the poses used (one or two), s.
    twist_stamps_s : tuple of float
        Stamps of the twists used (one or two), s.
    twist_in_body_frame : bool
        Whether any twist used was expressed in the body frame.
    age_s : float
        The largest distance in time between a sample used and ``stamp_s``, s.
    position_covariance_m2 : numpy.ndarray, shape (3, 3), or None
        Covariance of ``state.position_m``, world frame, m^2: the sample's; interpolated between
        two (None unless both have one); propagated as ``P + dt^2 Pv`` (``P`` alone when the
        velocity covariance is not known). None when not known.
    velocity_covariance_m2_s2 : numpy.ndarray, shape (3, 3), or None
        Covariance of ``state.velocity_m_s``, world frame, (m/s)^2; the sample's, or
        interpolated between two (None unless both have one). None when not known.
    covariance_notes : tuple of str
        Why a sample used carries no covariance (absent or bad in its message).
    """

    state: VehicleState
    stamp_s: float
    method: LookupMethod
    pose_stamps_s: tuple[float, ...]
    twist_stamps_s: tuple[float, ...]
    twist_in_body_frame: bool
    age_s: float
    position_covariance_m2: FloatArray | None = None
    velocity_covariance_m2_s2: FloatArray | None = None
    covariance_notes: tuple[str, ...] = ()


class StateUnavailableError(StateError):
    """No usable state at the requested instant.

    Attributes
    ----------
    status : {'no_state', 'stale_state'}
        ``no_state`` when there is no pose/twist pair at all, ``stale_state`` when the nearest is
        further than ``max_age_s`` from the instant.
    reason : str
        Why, for a log line and the audit record.
    """

    def __init__(self, status: Unavailable, reason: str) -> None:
        super().__init__(reason)
        self.status: Unavailable = status
        self.reason = reason


def nearest_paired(entries: deque[PosePair], indices: range) -> PosePair | None:
    """The first pair of ``entries``, in the order of ``indices``, that has its twist."""
    for i in indices:
        if entries[i].twist is not None:
            return entries[i]
    return None


def _lerp_covariance(
    earlier: FloatArray | None, later: FloatArray | None, fraction: float
) -> FloatArray | None:
    if earlier is None or later is None:
        return None
    return np.asarray(earlier + fraction * (later - earlier))


def _covariances(
    stamp_s: float, method: LookupMethod, used: tuple[PosePair, ...]
) -> tuple[FloatArray | None, FloatArray | None]:
    """The covariances of the state at ``stamp_s`` from the samples used (module docstring)."""
    position, velocity = used[0].covariances()
    if method == "interpolated":
        later_position, later_velocity = used[1].covariances()
        span = used[1].stamp_s - used[0].stamp_s
        fraction = 0.0 if span == 0.0 else (stamp_s - used[0].stamp_s) / span
        return (
            _lerp_covariance(position, later_position, fraction),
            _lerp_covariance(velocity, later_velocity, fraction),
        )
    if method == "propagated" and position is not None and velocity is not None:
        dt = stamp_s - used[0].stamp_s
        position = np.asarray(position + dt * dt * velocity)
    return position, velocity


def state_at(
    stamp_s: float, method: LookupMethod, state: VehicleState, used: tuple[PosePair, ...]
) -> StateAtInstant:
    """The state at ``stamp_s`` got by ``method`` from the pairs ``used``, with its covariances."""
    twists = [entry.twist for entry in used if entry.twist is not None]
    position_covariance, velocity_covariance = _covariances(stamp_s, method, used)
    notes = dict.fromkeys(note for entry in used for note in entry.covariance_notes())
    return StateAtInstant(
        state=state,
        stamp_s=stamp_s,
        method=method,
        pose_stamps_s=tuple(entry.stamp_s for entry in used),
        twist_stamps_s=tuple(twist.stamp_s for twist in twists),
        twist_in_body_frame=any(twist.in_body_frame for twist in twists),
        age_s=max(entry.age_s(stamp_s) for entry in used),
        position_covariance_m2=position_covariance,
        velocity_covariance_m2_s2=velocity_covariance,
        covariance_notes=tuple(notes),
    )


__all__ = [
    "LookupMethod",
    "PosePair",
    "StateAtInstant",
    "StateUnavailableError",
    "Unavailable",
    "nearest_paired",
    "state_at",
]
