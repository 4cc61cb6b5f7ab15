"""The readings of a GNSS receiver and an IMU, and a fix's place in the world frame.

The fields of ``sensor_msgs/NavSatFix``, of the receiver's ``fix_velocity``
(``geometry_msgs/TwistWithCovarianceStamped``, ENU axes at the fix) and of ``sensor_msgs/Imu``
as plain numbers, checked when made; WGS-84 to the world frame (exact ENU of the origin) and
back; and a fix in the world frame with its covariance rotated from the ENU axes at the fix
into the world axes. :class:`~tumble_ros.forecast.gnss_converter.GnssStateConverter` turns
the readings into state samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from tumble_ros.forecast.covariance import (
    local_enu_to_world,
    navsat_covariance,
)
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import (
    FloatArray,
    StateError,
)
from tumble_ros.forecast.state_sources import (
    FIX_TOPIC,
    checked_stamp,
    checked_vector,
    covariance_or_note,
)
from tumble_ros.physics.earth import enu_basis, enu_to_ecef, geodetic_of_ecef, origin_ecef


@dataclass(frozen=True, eq=False)
class NavSatReading:
    """The fields of one ``sensor_msgs/NavSatFix``.

    Attributes
    ----------
    stamp_s : float
        ``header.stamp``, s.
    latitude_deg, longitude_deg : float
        WGS-84 geodetic latitude and longitude, deg.
    altitude_m : float
        Height above the WGS-84 ellipsoid, m (NaN when the receiver has none).
    status : int
        ``status.status``: -2 unknown, -1 no fix, 0 fix, 1 SBAS, 2 GBAS.
    position_covariance : numpy.ndarray, shape (9,)
        East, north, up at the fix, row-major, m^2.
    covariance_type : int
        ``position_covariance_type`` (0 unknown, 1 approximated, 2 diagonal known, 3 known).
    """

    stamp_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    status: int
    position_covariance: FloatArray
    covariance_type: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "stamp_s", checked_stamp(self.stamp_s))
        object.__setattr__(
            self,
            "position_covariance",
            checked_vector(self.position_covariance, "position_covariance", 9),
        )


@dataclass(frozen=True, eq=False)
class EnuVelocityReading:
    """The fields of one ``geometry_msgs/TwistWithCovarianceStamped`` of a GNSS receiver.

    Attributes
    ----------
    stamp_s : float
        ``header.stamp``, s.
    velocity_enu_m_s : numpy.ndarray, shape (3,)
        ``twist.twist.linear``: east, north, up at the vehicle, m/s.
    covariance : numpy.ndarray, shape (36,)
        ``twist.covariance``, row-major; its linear block ((m/s)^2, ENU at the vehicle) is used.
        The angular part of the message (a receiver has none) is not used: the IMU gives it.
    """

    stamp_s: float
    velocity_enu_m_s: FloatArray
    covariance: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "stamp_s", checked_stamp(self.stamp_s))
        velocity = checked_vector(self.velocity_enu_m_s, "velocity_enu_m_s", 3)
        if not np.all(np.isfinite(velocity)):
            raise StateError(f"velocity_enu_m_s is not finite: {velocity.tolist()}")
        object.__setattr__(self, "velocity_enu_m_s", velocity)
        object.__setattr__(self, "covariance", checked_vector(self.covariance, "covariance", 36))


@dataclass(frozen=True, eq=False)
class ImuReading:
    """The fields of one ``sensor_msgs/Imu`` that the state uses.

    Attributes
    ----------
    stamp_s : float
        ``header.stamp``, s.
    orientation_xyzw : numpy.ndarray, shape (4,)
        Attitude of the IMU (body) frame relative to the local ENU axes at the vehicle.
    orientation_covariance : numpy.ndarray, shape (9,)
        Its covariance, rad^2: -1 in element 0 means no orientation (see
        :func:`~tumble_ros.forecast.covariance.imu_orientation_known`).
    angular_velocity_rad_s : numpy.ndarray, shape (3,)
        Body rates in the IMU (body) frame, rad/s.
    angular_velocity_covariance : numpy.ndarray, shape (9,)
        Its covariance, (rad/s)^2: -1 in element 0 means no rates.
    """

    stamp_s: float
    orientation_xyzw: FloatArray
    orientation_covariance: FloatArray
    angular_velocity_rad_s: FloatArray
    angular_velocity_covariance: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "stamp_s", checked_stamp(self.stamp_s))
        for name, size in (
            ("orientation_xyzw", 4),
            ("orientation_covariance", 9),
            ("angular_velocity_rad_s", 3),
            ("angular_velocity_covariance", 9),
        ):
            object.__setattr__(self, name, checked_vector(getattr(self, name), name, size))


@dataclass(frozen=True, eq=False)
class FixPosition:
    """A fix in the world frame.

    Attributes
    ----------
    position_m : numpy.ndarray, shape (3,)
        World (exact ENU of the origin) position, m.
    local_to_world : numpy.ndarray, shape (3, 3)
        Rotation from the ENU axes at the fix to the world axes.
    covariance_m2 : numpy.ndarray, shape (3, 3), or None
        Position covariance in world axes, m^2; None when absent or bad.
    covariance_note : str or None
        Why there is none.
    notes : tuple of str
        A bad covariance, for the diagnostics.
    """

    position_m: FloatArray
    local_to_world: FloatArray
    covariance_m2: FloatArray | None
    covariance_note: str | None
    notes: tuple[str, ...]


def geodetic_to_world(
    latitude_deg: float, longitude_deg: float, altitude_m: float, origin: GeodeticOrigin
) -> FloatArray:
    """World (exact ENU of the origin) position of a WGS-84 point, m.

    ECEF of the point minus ECEF of the origin, in the origin's ENU axes
    (:mod:`tumble_ros.physics.earth`).
    """
    offset = origin_ecef(latitude_deg, longitude_deg, altitude_m) - origin_ecef(
        origin.latitude_deg, origin.longitude_deg, origin.altitude_m
    )
    return np.asarray(enu_basis(origin.latitude_deg, origin.longitude_deg) @ offset)


def world_to_geodetic(position_m: ArrayLike, origin: GeodeticOrigin) -> tuple[float, float, float]:
    """WGS-84 latitude (deg), longitude (deg) and ellipsoidal height (m) of a world position."""
    ecef = enu_to_ecef(position_m, origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
    latitude, longitude, height = geodetic_of_ecef(ecef)
    return float(latitude), float(longitude), float(height)


def fix_position(
    reading: NavSatReading, origin: GeodeticOrigin, name: str = FIX_TOPIC
) -> FixPosition:
    """A NavSatFix in the world frame, with its covariance rotated into world axes.

    Raises
    ------
    StateError
        If the latitude, longitude or altitude is not finite (NaN altitude: the receiver has
        none, and a 3-D state needs one) or out of range.
    """
    latitude, longitude, altitude = (
        float(reading.latitude_deg),
        float(reading.longitude_deg),
        float(reading.altitude_m),
    )
    if not (math.isfinite(latitude) and math.isfinite(longitude)):
        raise StateError(f"latitude/longitude not finite ({latitude}, {longitude})")
    if not math.isfinite(altitude):
        raise StateError(f"altitude is {altitude} (the receiver gives no height)")
    if not (-90.0 <= latitude <= 90.0 and -180.0 <= longitude <= 180.0):
        raise StateError(f"latitude/longitude out of range ({latitude}, {longitude}) deg")
    rotation = local_enu_to_world(latitude, longitude, origin)
    check = navsat_covariance(
        reading.position_covariance, reading.covariance_type, f"{name} position covariance"
    )
    covariance, why, notes = covariance_or_note(check, rotation)
    return FixPosition(
        geodetic_to_world(latitude, longitude, altitude, origin), rotation, covariance, why, notes
    )
