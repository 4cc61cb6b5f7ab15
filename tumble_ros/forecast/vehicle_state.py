"""The vehicle state in the ENU world frame, and what makes one usable.

:class:`VehicleState` is the state of the vehicle's centre of mass (position, velocity,
attitude, angular velocity) at a stamp; :func:`check_state` refuses one that is not finite or
has a zero quaternion (:class:`StateError`, naming the field). The world frame is ENU (x east,
y north, z up); quaternions are (x, y, z, w), Hamilton convention, rotating body-frame vectors
into the world frame, as in ``geometry_msgs/Quaternion``; body +x is the longitudinal axis
towards the nose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray

MIN_QUATERNION_NORM = 1e-12
"""At or below this norm a quaternion is zero: it gives no attitude."""


class StateError(ValueError):
    """A vehicle state that cannot be turned into initial conditions (non-finite, zero quaternion,
    wrong shape, inconsistent stamps)."""


def vector_field(value: ArrayLike, name: str, size: int) -> FloatArray:
    """Return ``value`` as a read-only float64 copy of shape (size,), or raise StateError."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise StateError(f"{name} is not numeric: {value!r}") from exc
    if array.shape != (size,):
        raise StateError(f"{name} must have shape ({size},), got {array.shape}")
    array.setflags(write=False)
    return array


def require_finite(value: FloatArray | float, name: str) -> None:
    """Raise StateError naming ``name`` unless every element of ``value`` is finite."""
    if not np.all(np.isfinite(value)):
        raise StateError(f"{name} is not finite: {value!r}")


@dataclass(frozen=True, eq=False)
class VehicleState:
    """State of the vehicle (its centre of mass) in the ENU world frame.

    The arrays are stored as read-only float64 copies. Equality is identity (``eq=False``): numpy
    arrays have no single truth value, so a field-wise ``==`` would be meaningless.

    Attributes
    ----------
    stamp_s : float
        Time of the state, s (ROS clock).
    position_m : numpy.ndarray, shape (3,)
        Position in the world frame, m.
    velocity_m_s : numpy.ndarray, shape (3,)
        Velocity in the world frame, m/s.
    orientation_xyzw : numpy.ndarray, shape (4,)
        Body attitude, quaternion (x, y, z, w) rotating body vectors into the world frame; body +x
        is the longitudinal axis towards the nose. Need not be exactly unit.
    angular_velocity_rad_s : numpy.ndarray, shape (3,)
        Angular velocity in the world frame, rad/s.

    Raises
    ------
    StateError
        If an array has the wrong shape or is not numeric. Finiteness is checked where the state is
        used (`check_state`), so that a bad sample can be constructed, logged and refused.
    """

    stamp_s: float
    position_m: FloatArray
    velocity_m_s: FloatArray
    orientation_xyzw: FloatArray
    angular_velocity_rad_s: FloatArray

    def __post_init__(self) -> None:
        try:
            stamp = float(self.stamp_s)
        except (TypeError, ValueError) as exc:
            raise StateError(f"stamp_s is not a number: {self.stamp_s!r}") from exc
        object.__setattr__(self, "stamp_s", stamp)
        for name, size in (
            ("position_m", 3),
            ("velocity_m_s", 3),
            ("orientation_xyzw", 4),
            ("angular_velocity_rad_s", 3),
        ):
            object.__setattr__(self, name, vector_field(getattr(self, name), name, size))


def check_state(state: VehicleState) -> None:
    """Check that a vehicle state is usable.

    Parameters
    ----------
    state : VehicleState
        The state to check.

    Raises
    ------
    StateError
        Naming the first field that is not finite, or a zero quaternion.
    """
    require_finite(state.stamp_s, "stamp_s")
    require_finite(state.position_m, "position_m")
    require_finite(state.velocity_m_s, "velocity_m_s")
    require_finite(state.orientation_xyzw, "orientation_xyzw")
    require_finite(state.angular_velocity_rad_s, "angular_velocity_rad_s")
    if np.linalg.norm(state.orientation_xyzw) <= MIN_QUATERNION_NORM:
        raise StateError(f"orientation_xyzw is a zero quaternion: {state.orientation_xyzw!r}")


__all__ = [
    "MIN_QUATERNION_NORM",
    "StateError",
    "VehicleState",
    "check_state",
    "require_finite",
    "vector_field",
]
