"""The vehicle state from the messages trackers publish: Odometry, and a GNSS receiver with an IMU.

Besides a pose and a twist on their own topics, the state arrives in two other shapes (the
``state.source`` parameter picks one); both end as the pose and twist samples of
:mod:`tumble_ros.forecast.state_history`, which pairs them as it pairs any pose and twist.
This module holds the topics and message types of each source, :class:`Converted` (what one
message gave), the input checks the sources share, and the Odometry conversion.

- **Odometry** (``nav_msgs/Odometry``, REP-105): the pose in ``header.frame_id`` (the world
  frame), the twist in ``child_frame_id`` (the body frame). One message gives one pose and one
  twist with the same stamp, each with the translational block of its covariance
  (:func:`odometry_samples`).
- **GNSS**: ``sensor_msgs/NavSatFix`` fixes, the receiver's ``fix_velocity`` and a
  ``sensor_msgs/Imu``, in any order: their readings are
  :mod:`tumble_ros.forecast.gnss_readings`'s, and
  :class:`~tumble_ros.forecast.gnss_converter.GnssStateConverter` pairs them into samples.

What a tracker would publish for a world-frame state (the other way) is
:mod:`tumble_ros.forecast.simulated_tracker`'s.

Covariances are checked by :mod:`tumble_ros.forecast.covariance`: a bad one is noted (for the
diagnostics) and the sample carries none, with the reason, so that the ensemble falls back to
its parameters. Message fields come in as plain numbers (the node's ``tracker_inputs`` reads
them from messages). No ROS here; stamps are float seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike

from tumble_ros.forecast.covariance import (
    CovarianceCheck,
    rotate_covariance,
    translation_block,
)
from tumble_ros.forecast.planar_state import (
    QUATERNION_NORM_TOLERANCE,
    FloatArray,
    StateError,
    quaternion_norm_error,
)
from tumble_ros.forecast.state_samples import PoseSample, TwistSample

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

#: ``sensor_msgs/NavSatStatus.status`` from which a fix is used (STATUS_FIX; SBAS and GBAS
#: fixes are better still). Below: STATUS_NO_FIX (-1), STATUS_UNKNOWN (-2).
STATUS_FIX = 0

POSE_TOPIC = "vehicle/pose"
TWIST_TOPIC = "vehicle/twist"
ODOMETRY_TOPIC = "vehicle/odom"
FIX_TOPIC = "vehicle/fix"
FIX_VELOCITY_TOPIC = "vehicle/fix_velocity"
IMU_TOPIC = "vehicle/imu"

StateSource = Literal["pose_twist", "odometry", "gnss"]

#: The values of ``state.source``, and the topics (relative names) and types each one takes.
STATE_SOURCES: dict[StateSource, tuple[tuple[str, str], ...]] = {
    "pose_twist": (
        (POSE_TOPIC, "geometry_msgs/msg/PoseStamped"),
        (TWIST_TOPIC, "geometry_msgs/msg/TwistStamped"),
    ),
    "odometry": ((ODOMETRY_TOPIC, "nav_msgs/msg/Odometry"),),
    "gnss": (
        (FIX_TOPIC, "sensor_msgs/msg/NavSatFix"),
        (FIX_VELOCITY_TOPIC, "geometry_msgs/msg/TwistWithCovarianceStamped"),
        (IMU_TOPIC, "sensor_msgs/msg/Imu"),
    ),
}


@dataclass(frozen=True)
class Converted:
    """What one message gave: samples for the state history, and notes for the diagnostics.

    Attributes
    ----------
    poses, twists : tuple
        :class:`PoseSample` and :class:`TwistSample` to add to the history, in stamp order.
    notes : tuple of str
        Each unusual thing about the input, one line each (a bad covariance, a fix not used, an
        IMU orientation refused, a sample given up), for a log line and the diagnostics.
    """

    poses: tuple[PoseSample, ...] = ()
    twists: tuple[TwistSample, ...] = ()
    notes: tuple[str, ...] = ()

    def __add__(self, other: Converted) -> Converted:
        return Converted(
            self.poses + other.poses, self.twists + other.twists, self.notes + other.notes
        )


def checked_vector(value: ArrayLike, name: str, size: int) -> FloatArray:
    """``value`` as a read-only float vector of ``size`` elements; StateError naming ``name``."""
    try:
        array = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise StateError(f"{name} is not numeric: {value!r}") from exc
    if array.size != size:
        raise StateError(f"{name} must have {size} elements, got {array.size}")
    array.setflags(write=False)
    return array


def rotation_of(quaternion_xyzw: ArrayLike) -> Rotation:
    """The rotation of a quaternion (x, y, z, w), normalised by scipy."""
    # Imported here: scipy.spatial takes half a second to import, and only the odometry and
    # GNSS sources need it (not the node's start with the default pose and twist).
    from scipy.spatial.transform import Rotation

    # scipy refuses read-only arrays (the samples' are): give it a copy
    return Rotation.from_quat(np.array(quaternion_xyzw, dtype=np.float64))


def checked_stamp(value: float) -> float:
    """A stamp as float seconds; StateError if it is not finite."""
    stamp = float(value)
    if not math.isfinite(stamp):
        raise StateError(f"stamp_s is not finite: {stamp}")
    return stamp


def covariance_or_note(
    check: CovarianceCheck, rotation: FloatArray | None = None
) -> tuple[FloatArray | None, str | None, tuple[str, ...]]:
    """(matrix, why none, diagnostic notes) of a check; a bad one is also a diagnostic note."""
    if check.matrix is None:
        notes = (check.reason,) if check.status == "bad" else ()
        return None, check.reason, notes
    matrix = check.matrix if rotation is None else rotate_covariance(check.matrix, rotation)
    return matrix, None, ()


# --------------------------------------------------------------------------------------------
# Odometry
# --------------------------------------------------------------------------------------------


def odometry_samples(
    stamp_s: float,
    position_m: ArrayLike,
    orientation_xyzw: ArrayLike,
    pose_covariance: ArrayLike,
    linear_m_s: ArrayLike,
    angular_rad_s: ArrayLike,
    twist_covariance: ArrayLike,
    twist_in_body_frame: bool = True,
    name: str = ODOMETRY_TOPIC,
) -> Converted:
    """The pose and the twist of one ``nav_msgs/Odometry``.

    Parameters
    ----------
    stamp_s : float
        ``header.stamp``, s: both samples have it.
    position_m, orientation_xyzw : array_like
        ``pose.pose``: position (m) and attitude (x, y, z, w) in the world frame.
    pose_covariance : array_like, 36 elements
        ``pose.covariance``, row-major; its position block (m^2, world frame) is used.
    linear_m_s, angular_rad_s : array_like
        ``twist.twist`` in ``child_frame_id``: m/s and rad/s.
    twist_covariance : array_like, 36 elements
        ``twist.covariance``, row-major; its linear block ((m/s)^2, same frame) is used.
    twist_in_body_frame : bool, optional
        True when ``child_frame_id`` is the body frame (REP-105's rule, the default); False when
        the publisher gives the twist in the world frame.
    name : str, optional
        The topic, for the notes.

    Returns
    -------
    Converted
        One pose and one twist; a note per bad covariance, and for a quaternion that is not
        unit (it is normalised where used).

    Raises
    ------
    StateError
        If a value is not finite or the quaternion is zero (as for any pose and twist).
    """
    position_check = translation_block(pose_covariance, f"{name} pose covariance")
    velocity_check = translation_block(twist_covariance, f"{name} twist covariance")
    position_cov, position_why, position_notes = covariance_or_note(position_check)
    velocity_cov, velocity_why, velocity_notes = covariance_or_note(velocity_check)
    pose = PoseSample(
        stamp_s,
        checked_vector(position_m, "position_m", 3),
        checked_vector(orientation_xyzw, "orientation_xyzw", 4),
        position_cov,
        position_why,
    )
    twist = TwistSample(
        stamp_s,
        checked_vector(linear_m_s, "linear_m_s", 3),
        checked_vector(angular_rad_s, "angular_rad_s", 3),
        twist_in_body_frame,
        velocity_cov,
        velocity_why,
    )
    notes = position_notes + velocity_notes
    if float(quaternion_norm_error(pose.orientation_xyzw)) > QUATERNION_NORM_TOLERANCE:
        notes += (f"{name} orientation is not a unit quaternion: normalised",)
    return Converted((pose,), (twist,), notes)
