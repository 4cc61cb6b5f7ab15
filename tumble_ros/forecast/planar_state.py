"""From a 3-D vehicle state to the planar fall's initial conditions, and back.

The fall models are planar: the body falls in the vertical plane through its velocity. This module
fixes that plane from a vehicle state in the ENU world frame (x east, y north, z up), measures the
in-plane angles (flight-path angle, pitch attitude, angle of attack) and the pitch rate, and maps
the planar result (downrange X, height Z, attitude theta) back to world positions and attitudes.

Conventions
-----------
- ``e`` is the unit horizontal part of the velocity ``v``. When that part is shorter than
  ``min_horizontal_speed_m_s`` (a vertical rise) ``e`` is the unit horizontal part of the body axis;
  when that vanishes too, the previous usable ``e``, else east. Heading psi = atan2(e_y, e_x).
- In-plane angles are measured from ``e`` towards up, positive nose-up: gamma = atan2(v.up, v.e),
  theta = atan2(b.up, b.e) with ``b`` the body axis projected onto the plane, and
  alpha = theta - gamma wrapped to (-pi, pi].
- Pitch rate theta' = omega . (e x up), with omega in the world frame.
- A planar point (X, Z) is the world point origin + X e horizontally, at z = Z.

The vehicle state is :mod:`tumble_ros.forecast.vehicle_state`'s, the quaternion helpers
:mod:`tumble_ros.forecast.quaternions`'s and bringing a state to an instant
:mod:`tumble_ros.forecast.state_propagation`'s; their names are importable from here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.quaternions import (
    QUATERNION_NORM_TOLERANCE,
    body_axis,
    body_to_world,
    quaternion_from_axis,
    quaternion_from_heading_pitch,
    quaternion_norm_error,
    quaternion_to_matrix,
)
from tumble_ros.forecast.state_propagation import interpolate_states, propagate_ballistic
from tumble_ros.forecast.vehicle_state import (
    StateError,
    VehicleState,
    check_state,
    require_finite,
    vector_field,
)

PlaneSource = Literal["velocity", "body_axis", "previous", "east"]

MIN_HORIZONTAL_SPEED_M_S = 0.5
"""Below this horizontal speed (m/s) the plane of fall is taken from the body axis."""

# Below this the horizontal part of the body axis (or of a previous plane axis) has no direction.
_MIN_HORIZONTAL_NORM = 1e-9
_EAST = np.array([1.0, 0.0, 0.0])
_UP = np.array([0.0, 0.0, 1.0])


def wrap_angle_rad(angle_rad: ArrayLike) -> FloatArray:
    """Wrap an angle to (-pi, pi].

    Parameters
    ----------
    angle_rad : array_like
        Angle(s), rad.

    Returns
    -------
    numpy.ndarray
        The same angle(s) in (-pi, pi], rad; pi stays pi and -pi becomes pi.
    """
    angle = np.asarray(angle_rad, dtype=np.float64)
    wrapped = math.pi - np.mod(math.pi - angle, 2 * math.pi)
    # np.mod may round a tiny negative up to 2 pi, giving -pi for an angle just above pi.
    return np.asarray(np.where(wrapped <= -math.pi, math.pi, wrapped))


@dataclass(frozen=True, eq=False)
class PlanarState:
    """Initial conditions of the planar fall, and the plane they live in.

    Attributes
    ----------
    heading_rad : float
        Heading psi of the plane of fall, rad: atan2(e_y, e_x), ENU yaw from east counter-clockwise.
    plane_axis : numpy.ndarray, shape (3,)
        Unit horizontal vector e along which the downrange X is measured.
    origin_m : numpy.ndarray, shape (3,)
        World position of the vehicle, m; planar X is measured from it (X0 = 0).
    flight_path_angle_rad : float
        gamma = atan2(v.up, v.e), rad, in (-pi, pi].
    pitch_attitude_rad : float
        theta = atan2(b.up, b.e), rad, in (-pi, pi], with b the body axis projected onto the plane.
    angle_of_attack_rad : float
        alpha = theta - gamma wrapped to (-pi, pi], rad: from the velocity to the body axis.
    pitch_rate_rad_s : float
        theta' = omega . (e x up), rad/s, positive nose-up.
    speed_m_s : float
        |v|, m/s.
    altitude_m : float
        World z of the vehicle, m: the planar Z0.
    out_of_plane_rad : float
        Angle between the body axis and the plane of fall, rad, in [0, pi/2]. Large values mean the
        planar model ignores much of the attitude (at pi/2 theta is undefined and set to 0).
    plane_source : {'velocity', 'body_axis', 'previous', 'east'}
        What fixed e.
    """

    heading_rad: float
    plane_axis: FloatArray
    origin_m: FloatArray
    flight_path_angle_rad: float
    pitch_attitude_rad: float
    angle_of_attack_rad: float
    pitch_rate_rad_s: float
    speed_m_s: float
    altitude_m: float
    out_of_plane_rad: float
    plane_source: PlaneSource


def _unit_horizontal(vector: FloatArray) -> tuple[FloatArray, float]:
    """Unit vector of the horizontal part of ``vector`` and that part's length."""
    horizontal = np.array([vector[0], vector[1], 0.0])
    length = float(np.hypot(vector[0], vector[1]))
    if length == 0.0:
        return horizontal, 0.0
    return horizontal / length, length


def _plane_axis(
    velocity: FloatArray,
    axis: FloatArray,
    previous_axis: ArrayLike | None,
    min_horizontal_speed_m_s: float,
) -> tuple[FloatArray, PlaneSource]:
    unit, length = _unit_horizontal(velocity)
    if length >= min_horizontal_speed_m_s and length > 0.0:
        return unit, "velocity"
    unit, length = _unit_horizontal(axis)
    if length >= _MIN_HORIZONTAL_NORM:
        return unit, "body_axis"
    if previous_axis is not None:
        previous = vector_field(previous_axis, "previous_axis", 3)
        require_finite(previous, "previous_axis")
        unit, length = _unit_horizontal(previous)
        if length >= _MIN_HORIZONTAL_NORM:
            return unit, "previous"
    return _EAST.copy(), "east"


def planar_state(
    state: VehicleState,
    previous_axis: ArrayLike | None = None,
    min_horizontal_speed_m_s: float = MIN_HORIZONTAL_SPEED_M_S,
) -> PlanarState:
    """Initial conditions of the planar fall from a 3-D vehicle state.

    Parameters
    ----------
    state : VehicleState
        The vehicle state at the termination instant (world frame).
    previous_axis : array_like, shape (3,), optional
        The plane axis e of the previous usable state (its horizontal part is used), for a body
        rising vertically with its axis vertical too. None or a vertical vector: fall back to east.
    min_horizontal_speed_m_s : float, optional
        Horizontal speed, m/s, below which the plane is taken from the body axis (default 0.5).

    Returns
    -------
    PlanarState
        The plane of fall and the initial angles, rate, speed and height in it.

    Raises
    ------
    StateError
        If a field of the state (or ``previous_axis``) is not finite, or the quaternion is zero.
    ValueError
        If ``min_horizontal_speed_m_s`` is negative or not finite.

    Notes
    -----
    The velocity lies in the plane by construction when e comes from it; when e comes from the body
    axis or a fallback, a small horizontal velocity across the plane is ignored.
    """
    if not (math.isfinite(min_horizontal_speed_m_s) and min_horizontal_speed_m_s >= 0.0):
        raise ValueError(
            f"min_horizontal_speed_m_s must be finite and >= 0, got {min_horizontal_speed_m_s!r}"
        )
    check_state(state)
    velocity = state.velocity_m_s
    axis = body_axis(state.orientation_xyzw)
    e, source = _plane_axis(velocity, axis, previous_axis, min_horizontal_speed_m_s)
    normal = np.cross(e, _UP)  # unit: e is horizontal and unit

    gamma = math.atan2(float(velocity @ _UP), float(velocity @ e))
    axis_e, axis_up = float(axis @ e), float(axis @ _UP)
    theta = math.atan2(axis_up, axis_e)
    alpha = float(wrap_angle_rad(theta - gamma))
    out_of_plane = math.atan2(abs(float(axis @ normal)), math.hypot(axis_e, axis_up))

    e.setflags(write=False)
    return PlanarState(
        heading_rad=math.atan2(float(e[1]), float(e[0])),
        plane_axis=e,
        origin_m=state.position_m,
        flight_path_angle_rad=gamma,
        pitch_attitude_rad=theta,
        angle_of_attack_rad=alpha,
        pitch_rate_rad_s=float(state.angular_velocity_rad_s @ normal),
        speed_m_s=float(np.linalg.norm(velocity)),
        altitude_m=float(state.position_m[2]),
        out_of_plane_rad=out_of_plane,
        plane_source=source,
    )


def planar_to_world(planar: PlanarState, downrange_m: ArrayLike, height_m: ArrayLike) -> FloatArray:
    """World positions of planar points.

    Parameters
    ----------
    planar : PlanarState
        The plane (origin and axis e).
    downrange_m : array_like
        Downrange X, m, from the origin along e.
    height_m : array_like
        Height Z, m: the world z.

    Returns
    -------
    numpy.ndarray, shape (broadcast of the inputs, 3)
        origin + X e horizontally, z = Z; m, world frame.
    """
    x, z = np.broadcast_arrays(
        np.asarray(downrange_m, dtype=np.float64), np.asarray(height_m, dtype=np.float64)
    )
    world = planar.origin_m + x[..., np.newaxis] * planar.plane_axis
    world[..., 2] = z
    return np.asarray(world)


def planar_attitude_to_quaternion(planar: PlanarState, attitude_rad: ArrayLike) -> FloatArray:
    """World attitudes of the body tumbling in the plane of fall.

    Parameters
    ----------
    planar : PlanarState
        The plane (its heading psi).
    attitude_rad : array_like
        Pitch attitude theta(t), rad, positive nose-up from e; continuous values are fine.

    Returns
    -------
    numpy.ndarray, shape (attitude_rad.shape + (4,))
        Unit quaternions (x, y, z, w): heading psi, pitch theta, zero roll.
    """
    return quaternion_from_heading_pitch(planar.heading_rad, attitude_rad)


# The state, the quaternion helpers and the propagation are defined in vehicle_state,
# quaternions and state_propagation; the package imports them from here as before.
__all__ = [
    "FloatArray",
    "MIN_HORIZONTAL_SPEED_M_S",
    "PlanarState",
    "PlaneSource",
    "QUATERNION_NORM_TOLERANCE",
    "StateError",
    "VehicleState",
    "body_axis",
    "body_to_world",
    "check_state",
    "interpolate_states",
    "planar_attitude_to_quaternion",
    "planar_state",
    "planar_to_world",
    "propagate_ballistic",
    "quaternion_from_axis",
    "quaternion_from_heading_pitch",
    "quaternion_norm_error",
    "quaternion_to_matrix",
    "wrap_angle_rad",
]
