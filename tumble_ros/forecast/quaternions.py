"""Attitude quaternions: norms, rotation matrices, the body axis, and building them from angles.

Quaternions are (x, y, z, w), Hamilton convention, rotating body-frame vectors into the world
frame, as in ``geometry_msgs/Quaternion``; the body +x axis is the longitudinal axis towards the
nose. A quaternion need not be unit: each function normalises it first, and refuses a zero or
non-finite one (:class:`~tumble_ros.forecast.vehicle_state.StateError`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.vehicle_state import MIN_QUATERNION_NORM, StateError

QUATERNION_NORM_TOLERANCE = 1e-3
"""A quaternion whose norm differs from 1 by more than this is worth a warning (it is still used,
normalised)."""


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


def normalised_quaternion(q_xyzw: ArrayLike) -> FloatArray:
    """The unit quaternion(s) of ``q_xyzw`` (..., 4); StateError if not finite or zero."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise StateError(f"orientation_xyzw must have shape (..., 4), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise StateError(f"orientation_xyzw is not finite: {q!r}")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm <= MIN_QUATERNION_NORM):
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
    x, y, z, w = np.moveaxis(normalised_quaternion(q_xyzw), -1, 0)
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


__all__ = [
    "QUATERNION_NORM_TOLERANCE",
    "body_axis",
    "body_to_world",
    "normalised_quaternion",
    "quaternion_from_axis",
    "quaternion_from_heading_pitch",
    "quaternion_norm_error",
    "quaternion_to_matrix",
]
