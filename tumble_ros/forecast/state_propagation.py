"""Bringing a vehicle state to another instant: ballistic propagation, and interpolation.

Across the short gap between the latest state and a termination instant the state moves along
a straight line (:func:`propagate_ballistic`); between two states it is interpolated, linearly
for the vectors and along the shorter arc for the attitude (:func:`interpolate_states`).
README's Inputs section states when each is used.
"""

from __future__ import annotations

import math

import numpy as np

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.quaternions import normalised_quaternion
from tumble_ros.forecast.vehicle_state import StateError, VehicleState, check_state, require_finite


def propagate_ballistic(state: VehicleState, to_stamp_s: float) -> VehicleState:
    """Bring a state to another instant along a straight line.

    Position += v dt; velocity, attitude and angular velocity unchanged. This is the rule (README's
    Inputs) for the short gap between the latest sample and the termination instant.

    Parameters
    ----------
    state : VehicleState
        The latest state.
    to_stamp_s : float
        Target time, s (earlier or later than ``state.stamp_s``).

    Returns
    -------
    VehicleState
        The state at ``to_stamp_s``.

    Raises
    ------
    StateError
        If the state or ``to_stamp_s`` is not finite, or the quaternion is zero.
    """
    check_state(state)
    require_finite(to_stamp_s, "to_stamp_s")
    dt = float(to_stamp_s) - state.stamp_s
    return VehicleState(
        stamp_s=float(to_stamp_s),
        position_m=state.position_m + state.velocity_m_s * dt,
        velocity_m_s=state.velocity_m_s,
        orientation_xyzw=state.orientation_xyzw,
        angular_velocity_rad_s=state.angular_velocity_rad_s,
    )


def _slerp(q0: FloatArray, q1: FloatArray, fraction: float) -> FloatArray:
    """Shortest-arc spherical interpolation of unit quaternions."""
    dot = float(q0 @ q1)
    if dot < 0.0:  # q and -q are the same attitude: take the short way round
        q1, dot = -q1, -dot
    if dot > 1.0 - 1e-12:
        blended = q0 + fraction * (q1 - q0)
        return np.asarray(blended / np.linalg.norm(blended))
    angle = math.acos(dot)
    blended = (math.sin((1.0 - fraction) * angle) * q0 + math.sin(fraction * angle) * q1) / (
        math.sin(angle)
    )
    return np.asarray(blended / np.linalg.norm(blended))


def interpolate_states(earlier: VehicleState, later: VehicleState, stamp_s: float) -> VehicleState:
    """The state at an instant between two samples.

    Position, velocity and angular velocity are interpolated linearly, the attitude by slerp along
    the shorter arc (both quaternions normalised first).

    Parameters
    ----------
    earlier, later : VehicleState
        Two samples with ``earlier.stamp_s <= later.stamp_s``.
    stamp_s : float
        Time of the wanted state, s, within [earlier.stamp_s, later.stamp_s]. To go beyond the
        latest sample use `propagate_ballistic`.

    Returns
    -------
    VehicleState
        The interpolated state, stamped ``stamp_s``; its quaternion is unit.

    Raises
    ------
    StateError
        If a state or ``stamp_s`` is not finite, a quaternion is zero, the samples are out of order,
        or ``stamp_s`` lies outside them.
    """
    check_state(earlier)
    check_state(later)
    require_finite(stamp_s, "stamp_s")
    stamp = float(stamp_s)
    if later.stamp_s < earlier.stamp_s:
        raise StateError(
            f"samples out of order: earlier.stamp_s {earlier.stamp_s} > later.stamp_s "
            f"{later.stamp_s}"
        )
    if not earlier.stamp_s <= stamp <= later.stamp_s:
        raise StateError(
            f"stamp_s {stamp} is outside the samples [{earlier.stamp_s}, {later.stamp_s}]"
        )
    span = later.stamp_s - earlier.stamp_s
    fraction = 0.0 if span == 0.0 else (stamp - earlier.stamp_s) / span

    def lerp(a: FloatArray, b: FloatArray) -> FloatArray:
        return np.asarray(a + fraction * (b - a))

    return VehicleState(
        stamp_s=stamp,
        position_m=lerp(earlier.position_m, later.position_m),
        velocity_m_s=lerp(earlier.velocity_m_s, later.velocity_m_s),
        orientation_xyzw=_slerp(
            normalised_quaternion(earlier.orientation_xyzw),
            normalised_quaternion(later.orientation_xyzw),
            fraction,
        ),
        angular_velocity_rad_s=lerp(earlier.angular_velocity_rad_s, later.angular_velocity_rad_s),
    )


__all__ = ["interpolate_states", "propagate_ballistic"]
