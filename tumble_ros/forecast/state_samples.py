"""The pose and twist samples a tracker gives, checked when they are made.

A :class:`PoseSample` (position and attitude, world frame) and a :class:`TwistSample` (velocity
and angular velocity, world or body frame) each carry their own stamp and, optionally, the
tracker's covariance; :class:`~tumble_ros.forecast.state_history.StateHistory` pairs them into
vehicle states. A field that is not finite, of the wrong shape, a zero quaternion or a covariance
that is not usable is refused (:class:`~tumble_ros.forecast.planar_state.StateError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from tumble_ros.forecast.covariance import check_covariance
from tumble_ros.forecast.planar_state import (
    FloatArray,
    StateError,
)
from tumble_ros.forecast.vehicle_state import MIN_QUATERNION_NORM, vector_field


def _finite_vector(value: ArrayLike, name: str, size: int) -> FloatArray:
    """:func:`~tumble_ros.forecast.vehicle_state.vector_field`, refused unless finite too."""
    array = vector_field(value, name, size)
    if not np.all(np.isfinite(array)):
        raise StateError(f"{name} is not finite: {array.tolist()}")
    return array


def _usable_covariance(value: ArrayLike | None, name: str) -> FloatArray | None:
    """A covariance a sample can carry: None, or a usable 3x3 (read-only, symmetrised)."""
    if value is None:
        return None
    check = check_covariance(value, name)
    if check.matrix is None:
        raise StateError(check.reason)
    return check.matrix


def finite_stamp(stamp_s: float) -> float:
    """A stamp as float seconds; StateError if it is not a number or not finite."""
    try:
        stamp = float(stamp_s)
    except (TypeError, ValueError) as exc:
        raise StateError(f"stamp_s is not a number: {stamp_s!r}") from exc
    if not math.isfinite(stamp):
        raise StateError(f"stamp_s is not finite: {stamp}")
    return stamp


@dataclass(frozen=True, eq=False)
class PoseSample:
    """One pose of the vehicle's centre of mass in the world frame.

    Attributes
    ----------
    stamp_s : float
        Time of the sample, s (ROS clock).
    position_m : numpy.ndarray, shape (3,)
        Position, world frame, m.
    orientation_xyzw : numpy.ndarray, shape (4,)
        Body attitude, quaternion (x, y, z, w) rotating body vectors into the world frame.
    position_covariance_m2 : numpy.ndarray, shape (3, 3), or None
        Covariance of the position, world frame, m^2 (usable: checked by
        :func:`~tumble_ros.forecast.covariance.check_covariance`); None when not known.
    covariance_note : str or None
        Why there is no covariance (absent or bad in the message), for the audit record.

    Raises
    ------
    StateError
        If a field is not finite, has the wrong shape, the quaternion is zero (or so large
        that its norm overflows), or the covariance is not usable.
    """

    stamp_s: float
    position_m: FloatArray
    orientation_xyzw: FloatArray
    position_covariance_m2: FloatArray | None = None
    covariance_note: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "stamp_s", finite_stamp(self.stamp_s))
        object.__setattr__(self, "position_m", _finite_vector(self.position_m, "position_m", 3))
        orientation = _finite_vector(self.orientation_xyzw, "orientation_xyzw", 4)
        norm = float(np.linalg.norm(orientation))
        if norm <= MIN_QUATERNION_NORM:
            raise StateError(f"orientation_xyzw is a zero quaternion: {orientation.tolist()}")
        if not math.isfinite(norm):  # its square overflows: normalising it would give zero
            raise StateError(f"orientation_xyzw is too large to normalise: {orientation.tolist()}")
        object.__setattr__(self, "orientation_xyzw", orientation)
        object.__setattr__(
            self,
            "position_covariance_m2",
            _usable_covariance(self.position_covariance_m2, "position_covariance_m2"),
        )


@dataclass(frozen=True, eq=False)
class TwistSample:
    """One twist of the vehicle.

    Attributes
    ----------
    stamp_s : float
        Time of the sample, s (ROS clock).
    linear_m_s : numpy.ndarray, shape (3,)
        Velocity of the centre of mass, m/s, in the world frame or the body frame.
    angular_rad_s : numpy.ndarray, shape (3,)
        Angular velocity, rad/s, in the same frame.
    in_body_frame : bool
        True when both vectors are expressed in the body frame (rotated into the world frame with
        the attitude of the paired pose).
    linear_covariance_m2_s2 : numpy.ndarray, shape (3, 3), or None
        Covariance of the linear velocity, (m/s)^2, in the frame of ``linear_m_s`` (usable);
        None when not known.
    covariance_note : str or None
        Why there is no covariance (absent or bad in the message), for the audit record.

    Raises
    ------
    StateError
        If a field is not finite or has the wrong shape, or the covariance is not usable.
    """

    stamp_s: float
    linear_m_s: FloatArray
    angular_rad_s: FloatArray
    in_body_frame: bool = False
    linear_covariance_m2_s2: FloatArray | None = None
    covariance_note: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "stamp_s", finite_stamp(self.stamp_s))
        object.__setattr__(self, "linear_m_s", _finite_vector(self.linear_m_s, "linear_m_s", 3))
        object.__setattr__(
            self, "angular_rad_s", _finite_vector(self.angular_rad_s, "angular_rad_s", 3)
        )
        object.__setattr__(self, "in_body_frame", bool(self.in_body_frame))
        object.__setattr__(
            self,
            "linear_covariance_m2_s2",
            _usable_covariance(self.linear_covariance_m2_s2, "linear_covariance_m2_s2"),
        )


__all__ = ["PoseSample", "TwistSample", "finite_stamp"]
