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

Quaternions are (x, y, z, w), Hamilton convention, rotating body-frame vectors into the world frame,
as in ``geometry_msgs/Quaternion``. The body +x axis is the longitudinal axis towards the nose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
PlaneSource = Literal["velocity", "body_axis", "previous", "east"]

QUATERNION_NORM_TOLERANCE = 1e-3
"""A quaternion whose norm differs from 1 by more than this is worth a warning (it is still used,
normalised)."""

MIN_HORIZONTAL_SPEED_M_S = 0.5
"""Below this horizontal speed (m/s) the plane of fall is taken from the body axis."""

_MIN_QUATERNION_NORM = 1e-12
# Below this the horizontal part of the body axis (or of a previous plane axis) has no direction.
_MIN_HORIZONTAL_NORM = 1e-9
_EAST = np.array([1.0, 0.0, 0.0])
_UP = np.array([0.0, 0.0, 1.0])


class StateError(ValueError):
    """A vehicle state that cannot be turned into initial conditions (non-finite, zero quaternion,
    wrong shape, inconsistent stamps)."""


def _vector_field(value: ArrayLike, name: str, size: int) -> FloatArray:
    """Return ``value`` as a read-only float64 copy of shape (size,), or raise StateError."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise StateError(f"{name} is not numeric: {value!r}") from exc
    if array.shape != (size,):
        raise StateError(f"{name} must have shape ({size},), got {array.shape}")
    array.setflags(write=False)
    return array


def _require_finite(value: FloatArray | float, name: str) -> None:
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
            object.__setattr__(self, name, _vector_field(getattr(self, name), name, size))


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
    _require_finite(state.stamp_s, "stamp_s")
    _require_finite(state.position_m, "position_m")
    _require_finite(state.velocity_m_s, "velocity_m_s")
    _require_finite(state.orientation_xyzw, "orientation_xyzw")
    _require_finite(state.angular_velocity_rad_s, "angular_velocity_rad_s")
    if np.linalg.norm(state.orientation_xyzw) <= _MIN_QUATERNION_NORM:
        raise StateError(f"orientation_xyzw is a zero quaternion: {state.orientation_xyzw!r}")


# --------------------------------------------------------------------------------------------
# Quaternion helpers
# --------------------------------------------------------------------------------------------


def quaternion_norm_error(q_xyzw: ArrayLike) -> FloatArray:
    """How far a quaternion's norm is from 1.

    Parameters
    ----------
    q_xyzw : array_like, shape (..., 4)
        Quaternion(s) (x, y, z, w).

    Returns
    -------
    numpy.ndarray, shape (...)
        | ||q|| - 1 |, dimensionless. Compare with `QUATERNION_NORM_TOLERANCE` to decide whether
        to warn that the attitude was normalised.
    """
    q = np.asarray(q_xyzw, dtype=np.float64)
    return np.asarray(np.abs(np.linalg.norm(q, axis=-1) - 1.0))


def _normalised_quaternion(q_xyzw: ArrayLike) -> FloatArray:
    q = np.asarray(q_xyzw, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise StateError(f"orientation_xyzw must have shape (..., 4), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise StateError(f"orientation_xyzw is not finite: {q!r}")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm <= _MIN_QUATERNION_NORM):
        raise StateError(f"orientation_xyzw is a zero quaternion: {q!r}")
    return np.asarray(q / norm)


def quaternion_to_matrix(q_xyzw: ArrayLike) -> FloatArray:
    """Rotation matrix of a quaternion, normalising it first.

    Parameters
    ----------
    q_xyzw : array_like, shape (..., 4)
        Quaternion(s) (x, y, z, w), rotating body vectors into the world frame. Any non-zero norm
        is accepted; use `quaternion_norm_error` to detect a badly normalised one.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        R such that v_world = R @ v_body. Its columns are the body axes in the world frame.

    Raises
    ------
    StateError
        If the quaternion is not finite or is zero.
    """
    x, y, z, w = np.moveaxis(_normalised_quaternion(q_xyzw), -1, 0)
    matrix = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )
    return np.asarray(matrix)


def body_axis(q_xyzw: ArrayLike) -> FloatArray:
    """The body's longitudinal axis (body +x, towards the nose) in the world frame.

    Parameters
    ----------
    q_xyzw : array_like, shape (..., 4)
        Body attitude, quaternion (x, y, z, w).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Unit vector, world frame.
    """
    return np.asarray(quaternion_to_matrix(q_xyzw)[..., :, 0])


def body_to_world(q_xyzw: ArrayLike, vector_body: ArrayLike) -> FloatArray:
    """Rotate a body-frame vector into the world frame.

    Used for a twist expressed in the body frame: both its linear and angular parts rotate this way.

    Parameters
    ----------
    q_xyzw : array_like, shape (..., 4)
        Body attitude, quaternion (x, y, z, w).
    vector_body : array_like, shape (..., 3)
        Vector in the body frame (any unit, e.g. m/s or rad/s).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        The same vector in the world frame, same unit.
    """
    vector = np.asarray(vector_body, dtype=np.float64)
    return np.asarray(np.einsum("...ij,...j->...i", quaternion_to_matrix(q_xyzw), vector))


def _quaternion_multiply(p: FloatArray, q: FloatArray) -> FloatArray:
    """Hamilton product p q of (x, y, z, w) quaternions (broadcasting)."""
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ],
        axis=-1,
    )


def quaternion_from_heading_pitch(heading_rad: ArrayLike, pitch_rad: ArrayLike) -> FloatArray:
    """Attitude of a body pointing at a heading and pitch, with zero roll.

    The body +x axis ends up along (cos theta cos psi, cos theta sin psi, sin theta). In ROS
    roll-pitch-yaw terms this is yaw = psi, pitch = -theta (REP-103 pitch is positive nose-down
    about the body +y axis), roll = 0.

    Parameters
    ----------
    heading_rad : array_like
        Heading psi, rad: ENU yaw of the body axis, from east counter-clockwise.
    pitch_rad : array_like
        Pitch attitude theta, rad, positive nose-up. Any value (a tumbling body goes round).

    Returns
    -------
    numpy.ndarray, shape (broadcast of the inputs, 4)
        Unit quaternions (x, y, z, w).
    """
    psi, theta = np.broadcast_arrays(
        np.asarray(heading_rad, dtype=np.float64), np.asarray(pitch_rad, dtype=np.float64)
    )
    zeros = np.zeros_like(psi)
    yaw = np.stack([zeros, zeros, np.sin(psi / 2), np.cos(psi / 2)], axis=-1)
    pitch = np.stack([zeros, np.sin(-theta / 2), zeros, np.cos(-theta / 2)], axis=-1)
    # Intrinsic yaw then pitch: R = Rz(psi) Ry(-theta).
    return _quaternion_multiply(yaw, pitch)


def quaternion_from_axis(axes: ArrayLike) -> FloatArray:
    """Attitudes of body axes with zero roll: body +x along each axis.

    Parameters
    ----------
    axes : array_like, shape (n, 3)
        Body axes in the world frame (need not be unit; not zero).

    Returns
    -------
    numpy.ndarray, shape (n, 4)
        Unit quaternions (x, y, z, w): heading atan2(a_y, a_x), pitch atan2(a_z, horizontal
        length), zero roll (`quaternion_from_heading_pitch`).
    """
    a = np.atleast_2d(np.asarray(axes, dtype=np.float64))
    heading = np.arctan2(a[:, 1], a[:, 0])
    pitch = np.arctan2(a[:, 2], np.hypot(a[:, 0], a[:, 1]))
    return quaternion_from_heading_pitch(heading, pitch)


# --------------------------------------------------------------------------------------------
# The plane of fall
# --------------------------------------------------------------------------------------------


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
        previous = _vector_field(previous_axis, "previous_axis", 3)
        _require_finite(previous, "previous_axis")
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


# --------------------------------------------------------------------------------------------
# Bringing a state to the termination instant
# --------------------------------------------------------------------------------------------


def propagate_ballistic(state: VehicleState, to_stamp_s: float) -> VehicleState:
    """Bring a state to another instant along a straight line.

    Position += v dt; velocity, attitude and angular velocity unchanged. This is the contract's rule
    for the short gap between the latest sample and the termination instant.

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
    _require_finite(to_stamp_s, "to_stamp_s")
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
    _require_finite(stamp_s, "stamp_s")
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
            _normalised_quaternion(earlier.orientation_xyzw),
            _normalised_quaternion(later.orientation_xyzw),
            fraction,
        ),
        angular_velocity_rad_s=lerp(earlier.angular_velocity_rad_s, later.angular_velocity_rad_s),
    )
