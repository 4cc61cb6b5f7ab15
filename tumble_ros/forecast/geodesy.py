"""The world frame (local ENU at a geodetic origin) to WGS-84 and back.

The world frame's origin is a geodetic point (latitude, longitude, ellipsoidal height) on WGS-84;
x east, y north, z up along the ellipsoid normal there. The conversions are the exact ones of
``pymap3d`` (through ECEF), so they hold far from the origin, not just on a flat-earth patch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymap3d
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray

# Relative asymmetry of a covariance that is put down to round-off rather than an error upstream.
_SYMMETRY_RTOL = 1e-9


@dataclass(frozen=True)
class GeodeticOrigin:
    """Geodetic position of the world frame's origin (WGS-84).

    Attributes
    ----------
    latitude_deg : float
        Geodetic latitude, deg, in [-90, 90].
    longitude_deg : float
        Longitude, deg, in [-180, 180], positive east.
    altitude_m : float
        Height above the WGS-84 ellipsoid, m.

    Raises
    ------
    ValueError
        If a field is not finite or out of range.
    """

    latitude_deg: float
    longitude_deg: float
    altitude_m: float

    def __post_init__(self) -> None:
        for name in ("latitude_deg", "longitude_deg", "altitude_m"):
            value = getattr(self, name)
            try:
                number = float(value)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"origin {name} is not a number: {value!r}") from exc
            if not math.isfinite(number):
                raise ValueError(f"origin {name} must be finite, got {value!r}")
            object.__setattr__(self, name, number)
        if not -90.0 <= self.latitude_deg <= 90.0:
            raise ValueError(f"origin latitude_deg must be in [-90, 90], got {self.latitude_deg}")
        if not -180.0 <= self.longitude_deg <= 180.0:
            raise ValueError(
                f"origin longitude_deg must be in [-180, 180], got {self.longitude_deg}"
            )

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> GeodeticOrigin:
        """From the ``origin.*`` parameters."""
        return cls(
            params["origin.latitude_deg"],
            params["origin.longitude_deg"],
            params["origin.altitude_m"],
        )


def _finite_arrays(names: tuple[str, str, str], values: tuple[ArrayLike, ...]) -> list[FloatArray]:
    arrays = [np.asarray(value, dtype=np.float64) for value in values]
    for name, array in zip(names, arrays, strict=True):
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} must be finite, got {array!r}")
    return [np.asarray(array) for array in np.broadcast_arrays(*arrays)]


def enu_to_geodetic(
    east_m: ArrayLike, north_m: ArrayLike, up_m: ArrayLike, origin: GeodeticOrigin
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """World (ENU) positions to WGS-84 geodetic coordinates.

    Parameters
    ----------
    east_m, north_m, up_m : array_like
        World coordinates x, y, z, m (broadcast together).
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.

    Returns
    -------
    latitude_deg, longitude_deg, altitude_m : numpy.ndarray
        Geodetic latitude (deg), longitude (deg, in [-180, 180]) and height above the ellipsoid (m),
        shaped like the broadcast inputs (0-d for scalars: use ``float()``).

    Raises
    ------
    ValueError
        If an input is not finite.
    """
    east, north, up = _finite_arrays(("east_m", "north_m", "up_m"), (east_m, north_m, up_m))
    latitude, longitude, altitude = pymap3d.enu2geodetic(
        east,
        north,
        up,
        origin.latitude_deg,
        origin.longitude_deg,
        origin.altitude_m,
        deg=True,
    )
    return (
        np.asarray(latitude, dtype=np.float64),
        np.asarray(longitude, dtype=np.float64),
        np.asarray(altitude, dtype=np.float64),
    )


def geodetic_to_enu(
    latitude_deg: ArrayLike, longitude_deg: ArrayLike, altitude_m: ArrayLike, origin: GeodeticOrigin
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """WGS-84 geodetic coordinates to world (ENU) positions.

    Parameters
    ----------
    latitude_deg, longitude_deg : array_like
        Geodetic latitude and longitude, deg (broadcast together).
    altitude_m : array_like
        Height above the ellipsoid, m.
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.

    Returns
    -------
    east_m, north_m, up_m : numpy.ndarray
        World coordinates x, y, z, m, shaped like the broadcast inputs (0-d for scalars).

    Raises
    ------
    ValueError
        If an input is not finite.
    """
    latitude, longitude, altitude = _finite_arrays(
        ("latitude_deg", "longitude_deg", "altitude_m"), (latitude_deg, longitude_deg, altitude_m)
    )
    east, north, up = pymap3d.geodetic2enu(
        latitude,
        longitude,
        altitude,
        origin.latitude_deg,
        origin.longitude_deg,
        origin.altitude_m,
        deg=True,
    )
    return (
        np.asarray(east, dtype=np.float64),
        np.asarray(north, dtype=np.float64),
        np.asarray(up, dtype=np.float64),
    )


def ground_up_m(
    east_m: ArrayLike, north_m: ArrayLike, origin: GeodeticOrigin, ground_height_m: float
) -> FloatArray:
    """World z of the ground below (or above) world points on the round Earth.

    For each world (east, north), the up at which the exact ENU point has the ellipsoidal
    height ``ground_height_m``: on the ellipsoid's ground, a far point lies below the origin's
    tangent plane (about 0.8 km at 100 km). The height grows along the local normal, which is
    within the angle d/R of the world's up at a distance d, so each correction by the height
    error leaves about (d/R)^2 / 2 of it: six of them leave nanometres at 300 km and a few
    micrometres at 1000 km.

    Parameters
    ----------
    east_m, north_m : array_like
        World x and y, m (broadcast together).
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.
    ground_height_m : float
        Height of the ground above the ellipsoid, m.

    Returns
    -------
    numpy.ndarray
        World z, m, shaped like the broadcast inputs.
    """
    east, north = np.broadcast_arrays(
        np.asarray(east_m, dtype=np.float64), np.asarray(north_m, dtype=np.float64)
    )
    up = np.full(east.shape, float(ground_height_m) - origin.altitude_m)
    for _ in range(6):
        _, _, height = enu_to_geodetic(east, north, up, origin)
        up = up - (height - float(ground_height_m))
    return np.asarray(up)


def _ecef_to_enu_matrix(latitude_deg: float, longitude_deg: float) -> FloatArray:
    """Rows: the local east, north and up unit vectors in ECEF at a geodetic point."""
    lat, lon = math.radians(latitude_deg), math.radians(longitude_deg)
    return np.array(
        [
            [-math.sin(lon), math.cos(lon), 0.0],
            [-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
            [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)],
        ]
    )


def enu_covariance_to_navsat(
    cov_enu_m2: ArrayLike,
    origin: GeodeticOrigin | None = None,
    at_enu_m: ArrayLike | None = None,
) -> list[float]:
    """An ENU position covariance as ``sensor_msgs/NavSatFix.position_covariance``.

    NavSatFix expresses the position covariance in the local ENU frame at the fix, m^2, row-major.
    By default the world-frame covariance is passed as is: near the origin the world axes and the
    local ENU axes at the fix agree (they drift apart by about 1 deg per 111 km). Given ``origin``
    and the fix's world position ``at_enu_m`` it is rotated into the local ENU axes at the fix.

    Parameters
    ----------
    cov_enu_m2 : array_like, shape (3, 3)
        Covariance of (east, north, up) in the world frame, m^2. Symmetrised (round-off asymmetry
        is tolerated).
    origin : GeodeticOrigin, optional
        Geodetic position of the world frame's origin; needed with ``at_enu_m``.
    at_enu_m : array_like, shape (3,), optional
        World position of the fix, m; needed with ``origin``.

    Returns
    -------
    list of float
        Nine elements, row-major, m^2.

    Raises
    ------
    ValueError
        If the matrix is not 3x3, not finite, not symmetric, or has a negative variance, or only
        one of ``origin`` and ``at_enu_m`` is given.
    """
    cov = np.asarray(cov_enu_m2, dtype=np.float64)
    if cov.shape != (3, 3):
        raise ValueError(f"ENU covariance must have shape (3, 3), got {cov.shape}")
    if not np.all(np.isfinite(cov)):
        raise ValueError(f"ENU covariance must be finite, got {cov!r}")
    scale = float(np.max(np.abs(cov)))
    if np.max(np.abs(cov - cov.T)) > _SYMMETRY_RTOL * scale:
        raise ValueError(f"ENU covariance must be symmetric, got {cov!r}")
    if np.any(np.diag(cov) < 0.0):
        raise ValueError(f"ENU covariance has a negative variance on its diagonal: {cov!r}")
    symmetric = 0.5 * (cov + cov.T)
    if (origin is None) != (at_enu_m is None):
        raise ValueError("give both origin and at_enu_m to rotate the covariance, or neither")
    if origin is not None and at_enu_m is not None:
        at = np.asarray(at_enu_m, dtype=np.float64)
        if at.shape != (3,):
            raise ValueError(f"at_enu_m must have shape (3,), got {at.shape}")
        latitude, longitude, _ = enu_to_geodetic(at[0], at[1], at[2], origin)
        world_to_local = _ecef_to_enu_matrix(float(latitude), float(longitude)) @ (
            _ecef_to_enu_matrix(origin.latitude_deg, origin.longitude_deg).T
        )
        symmetric = world_to_local @ symmetric @ world_to_local.T
        symmetric = 0.5 * (symmetric + symmetric.T)
    return [float(value) for value in symmetric.reshape(9)]
