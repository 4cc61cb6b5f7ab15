"""The other way: what a tracker would publish for a world-frame state.

The GNSS fix, fix velocity and IMU sample of a state (the inverse of
:class:`~tumble_ros.forecast.gnss_converter.GnssStateConverter` at one stamp), the ROS 6x6
covariance of two blocks and a world vector in the body frame: what ``tumble-flightgen`` writes
into its bags and what the tests feed the converters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from tumble_ros.forecast.covariance import (
    NAVSAT_COVARIANCE_KNOWN,
    NAVSAT_COVARIANCE_UNKNOWN,
    local_enu_to_world,
    rotate_covariance,
)
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.gnss_readings import (
    EnuVelocityReading,
    ImuReading,
    NavSatReading,
    world_to_geodetic,
)
from tumble_ros.forecast.planar_state import (
    FloatArray,
    quaternion_to_matrix,
)
from tumble_ros.forecast.state_sources import (
    STATUS_FIX,
    rotation_of,
)


def covariance_6x6(
    translational: ArrayLike | None, rotational: ArrayLike | None = None
) -> list[float]:
    """A ROS 6x6 covariance (row-major, 36 values) from its two diagonal blocks.

    Parameters
    ----------
    translational : array_like, shape (3, 3), or None
        The position (or linear-velocity) block; None: zeros.
    rotational : array_like, shape (3, 3), or None
        The orientation (or angular-velocity) block; None: zeros.
    """
    full = np.zeros((6, 6))
    if translational is not None:
        full[:3, :3] = np.asarray(translational, dtype=np.float64)
    if rotational is not None:
        full[3:, 3:] = np.asarray(rotational, dtype=np.float64)
    return [float(value) for value in full.reshape(36)]


def world_to_body(orientation_xyzw: ArrayLike, vector_world: ArrayLike) -> FloatArray:
    """A world-frame vector in the body frame (the inverse of ``body_to_world``)."""
    return np.asarray(quaternion_to_matrix(orientation_xyzw).T @ np.asarray(vector_world))


@dataclass(frozen=True, eq=False)
class GnssReadings:
    """What a GNSS receiver and an IMU on the vehicle publish for one world-frame state."""

    fix: NavSatReading
    velocity: EnuVelocityReading
    imu: ImuReading


def gnss_readings(
    stamp_s: float,
    position_m: ArrayLike,
    velocity_m_s: ArrayLike,
    orientation_xyzw: ArrayLike,
    angular_velocity_rad_s: ArrayLike,
    origin: GeodeticOrigin,
    *,
    position_covariance_m2: ArrayLike | None = None,
    velocity_covariance_m2_s2: ArrayLike | None = None,
    orientation_covariance_rad2: ArrayLike | None = None,
    rate_covariance_rad2_s2: ArrayLike | None = None,
) -> GnssReadings:
    """The fix, fix velocity and IMU sample of a world-frame state, as the converter reads them.

    The inverse of :class:`GnssStateConverter` at one stamp: the position as WGS-84, the
    velocity and the covariances in the ENU axes at the vehicle, the attitude relative to them,
    the body rates in the body frame. Covariances given in world axes; None: unknown (zeros,
    ``COVARIANCE_TYPE_UNKNOWN`` for the fix).

    Parameters
    ----------
    stamp_s : float
        Stamp of all three, s.
    position_m, velocity_m_s : array_like, shape (3,)
        World position (m) and velocity (m/s).
    orientation_xyzw : array_like, shape (4,)
        Body attitude in the world frame.
    angular_velocity_rad_s : array_like, shape (3,)
        Angular velocity in the world frame, rad/s.
    origin : GeodeticOrigin
        The world frame's origin.
    position_covariance_m2, velocity_covariance_m2_s2 : array_like, shape (3, 3), optional
        World-frame covariances of the position and velocity.
    orientation_covariance_rad2, rate_covariance_rad2_s2 : array_like, shape (3, 3), optional
        The IMU's covariances (body axes), passed through.
    """
    latitude, longitude, height = world_to_geodetic(position_m, origin)
    world_from_local = local_enu_to_world(latitude, longitude, origin)
    local_from_world = world_from_local.T
    attitude_local = Rotation.from_matrix(local_from_world) * rotation_of(orientation_xyzw)
    rates_body = world_to_body(orientation_xyzw, angular_velocity_rad_s)

    def local(covariance: ArrayLike | None) -> FloatArray | None:
        return None if covariance is None else rotate_covariance(covariance, local_from_world)

    def flat(covariance: ArrayLike | None) -> list[float]:
        if covariance is None:
            return [0.0] * 9
        return [float(v) for v in np.asarray(covariance, dtype=np.float64).reshape(9)]

    position_local = local(position_covariance_m2)
    fix = NavSatReading(
        stamp_s=stamp_s,
        latitude_deg=latitude,
        longitude_deg=longitude,
        altitude_m=height,
        status=STATUS_FIX,
        position_covariance=np.asarray(flat(position_local)),
        covariance_type=NAVSAT_COVARIANCE_UNKNOWN
        if position_local is None
        else NAVSAT_COVARIANCE_KNOWN,
    )
    velocity = EnuVelocityReading(
        stamp_s=stamp_s,
        velocity_enu_m_s=local_from_world @ np.asarray(velocity_m_s, dtype=np.float64),
        covariance=np.asarray(covariance_6x6(local(velocity_covariance_m2_s2))),
    )
    imu = ImuReading(
        stamp_s=stamp_s,
        orientation_xyzw=attitude_local.as_quat(),
        orientation_covariance=np.asarray(flat(orientation_covariance_rad2)),
        angular_velocity_rad_s=rates_body,
        angular_velocity_covariance=np.asarray(flat(rate_covariance_rad2_s2)),
    )
    return GnssReadings(fix, velocity, imu)
