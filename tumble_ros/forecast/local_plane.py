"""A plane for ground distances: the azimuthal equidistant projection about a WGS-84 point.

Limit and population areas come as WGS-84 longitudes and latitudes, forecasts in the world frame
(ENU of the origin). Both are mapped into one plane centred near the forecast, where shapely and
numpy measure distances and areas in metres.

The projection is azimuthal equidistant on the ellipsoid, built from the exact local ENU frame of
the centre (``tumble_ros.physics.earth``): a ground point's ENU (e, n, u) gives its horizontal
distance h = hypot(e, n) and its drop u below the tangent plane, and the arc length from the centre
along the normal section in that azimuth is s = R atan2(h, R + u), with R the section's radius of
curvature at the centre (Euler's theorem: 1/R = cos^2(az)/M + sin^2(az)/N, M and N the meridian and
prime-vertical radii). The point is placed at distance s in its azimuth. Distances from the centre
are then the geodesic ones to about 1e-6 (the normal section and the geodesic differ by terms in
e^2 (s/R)^2), and distances between two points at up to rho from the centre are stretched across
the radius by at most about rho^2 / (6 R^2): 4e-5 at 100 km, 4e-3 at 1000 km, 1 % at 1500 km
(test/forecast/test_local_plane.py checks them against geographiclib).

A world point is taken to the ground through its geodetic foot: the point on the ellipsoid below
it along the normal, which is the longitude and latitude the GeoJSON output shows for it
(``tumble_ros.forecast.geodesy.enu_to_geodetic``). No ROS imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.physics.earth import (
    WGS84_A_M,
    WGS84_E2,
    enu_basis,
    enu_to_ecef,
    geodetic_of_ecef,
    geodetic_to_ecef,
    height_and_up,
    origin_ecef,
)


@njit(cache=True, nogil=True)
def _ecef_of_ground(latitude_rad: np.ndarray, longitude_rad: np.ndarray) -> np.ndarray:
    """ECEF positions (n, 3) of points on the ellipsoid (height 0), m."""
    out = np.empty((latitude_rad.size, 3))
    for i in range(latitude_rad.size):
        x, y, z = geodetic_to_ecef(latitude_rad[i], longitude_rad[i], 0.0)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z
    return out


def ground_ecef(longitude_deg: ArrayLike, latitude_deg: ArrayLike) -> FloatArray:
    """ECEF positions of ground points (on the WGS-84 ellipsoid), m, shape (n, 3).

    Parameters
    ----------
    longitude_deg, latitude_deg : array_like, shape (n,)
        WGS-84 longitude and geodetic latitude, deg.
    """
    longitude = np.radians(np.asarray(longitude_deg, dtype=np.float64).ravel())
    latitude = np.radians(np.asarray(latitude_deg, dtype=np.float64).ravel())
    if longitude.shape != latitude.shape:
        raise ValueError(
            f"longitudes and latitudes differ in length ({longitude.size} vs {latitude.size})"
        )
    return np.asarray(_ecef_of_ground(latitude, longitude))


@njit(cache=True, nogil=True)
def _feet(points_enu: np.ndarray, origin: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """The geodetic feet (ECEF) of world points: each ENU point to ECEF (origin + ENU @ basis),
    then down its ellipsoid normal by its height; a row with a coordinate not finite is NaN."""
    out = np.empty_like(points_enu)
    for i in range(points_enu.shape[0]):
        e = points_enu[i, 0]
        n = points_enu[i, 1]
        u = points_enu[i, 2]
        if not (math.isfinite(e) and math.isfinite(n) and math.isfinite(u)):
            out[i, 0] = np.nan
            out[i, 1] = np.nan
            out[i, 2] = np.nan
            continue
        x = origin[0] + e * basis[0, 0] + n * basis[1, 0] + u * basis[2, 0]
        y = origin[1] + e * basis[0, 1] + n * basis[1, 1] + u * basis[2, 1]
        z = origin[2] + e * basis[0, 2] + n * basis[1, 2] + u * basis[2, 2]
        height, up_x, up_y, up_z = height_and_up(x, y, z)
        out[i, 0] = x - height * up_x
        out[i, 1] = y - height * up_y
        out[i, 2] = z - height * up_z
    return out


@njit(cache=True, nogil=True)
def _project(
    points_ecef: np.ndarray,
    centre: np.ndarray,
    basis: np.ndarray,
    inverse_m: float,
    inverse_n: float,
) -> np.ndarray:
    """`LocalPlane.project_ecef`, point by point (NaN stays NaN)."""
    out = np.empty((points_ecef.shape[0], 2))
    for i in range(points_ecef.shape[0]):
        dx = points_ecef[i, 0] - centre[0]
        dy = points_ecef[i, 1] - centre[1]
        dz = points_ecef[i, 2] - centre[2]
        east = basis[0, 0] * dx + basis[0, 1] * dy + basis[0, 2] * dz
        north = basis[1, 0] * dx + basis[1, 1] * dy + basis[1, 2] * dz
        up = basis[2, 0] * dx + basis[2, 1] * dy + basis[2, 2] * dz
        # sqrt rather than hypot: no overflow at Earth-scale coordinates
        horizontal = math.sqrt(east * east + north * north)
        scale = 1.0
        if horizontal > 0.0:
            # Euler: the normal section's curvature in the point's azimuth
            cos2 = (north / horizontal) ** 2
            radius = 1.0 / (cos2 * inverse_m + (1.0 - cos2) * inverse_n)
            scale = radius * math.atan2(horizontal, radius + up) / horizontal
        out[i, 0] = east * scale
        out[i, 1] = north * scale
    return out


def world_ground_ecef(points_enu_m: ArrayLike, origin: GeodeticOrigin) -> FloatArray:
    """ECEF positions of the geodetic feet of world (ENU) points, m, shape (n, 3).

    Parameters
    ----------
    points_enu_m : array_like, shape (n, 3)
        World positions, m; a row with a coordinate that is not finite comes out NaN.
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.
    """
    points = np.asarray(points_enu_m, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"world points must have shape (n, 3), got {points.shape}")
    basis = enu_basis(origin.latitude_deg, origin.longitude_deg)
    centre = origin_ecef(origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
    return np.asarray(_feet(np.ascontiguousarray(points), centre, basis))


@dataclass(frozen=True)
class LocalPlane:
    """The azimuthal equidistant plane about a ground point (see the module docstring).

    Coordinates are (x east, y north) in metres at the centre, which is at (0, 0).

    Attributes
    ----------
    latitude_deg : float
        Geodetic latitude of the centre, deg, in [-90, 90].
    longitude_deg : float
        Longitude of the centre, deg.

    Raises
    ------
    ValueError
        If a coordinate is not finite or the latitude is out of range.
    """

    latitude_deg: float
    longitude_deg: float
    _basis: FloatArray = field(init=False, repr=False, compare=False)
    _centre_ecef: FloatArray = field(init=False, repr=False, compare=False)
    _inverse_m: float = field(init=False, repr=False, compare=False)
    _inverse_n: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("latitude_deg", "longitude_deg"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"local plane {name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        if not -90.0 <= self.latitude_deg <= 90.0:
            raise ValueError(
                f"local plane latitude_deg must be in [-90, 90], got {self.latitude_deg}"
            )
        w2 = 1.0 - WGS84_E2 * math.sin(math.radians(self.latitude_deg)) ** 2
        # meridian radius M = a (1 - e^2) / W^3 and prime-vertical radius N = a / W
        object.__setattr__(self, "_inverse_m", w2**1.5 / (WGS84_A_M * (1.0 - WGS84_E2)))
        object.__setattr__(self, "_inverse_n", math.sqrt(w2) / WGS84_A_M)
        object.__setattr__(self, "_basis", enu_basis(self.latitude_deg, self.longitude_deg))
        object.__setattr__(
            self, "_centre_ecef", origin_ecef(self.latitude_deg, self.longitude_deg, 0.0)
        )

    @classmethod
    def about_world_point(cls, point_enu_m: ArrayLike, origin: GeodeticOrigin) -> LocalPlane:
        """The plane centred at the geodetic foot of a world (ENU) point."""
        point = np.asarray(point_enu_m, dtype=np.float64).reshape(1, 3)
        return cls.about_ecef(
            enu_to_ecef(point, origin.latitude_deg, origin.longitude_deg, origin.altitude_m)[0]
        )

    @classmethod
    def about_ecef(cls, point_ecef_m: ArrayLike) -> LocalPlane:
        """The plane centred at the geodetic foot of an ECEF point."""
        latitude, longitude, _ = geodetic_of_ecef(np.asarray(point_ecef_m).reshape(1, 3))
        return cls(float(latitude[0]), float(longitude[0]))

    def project_ecef(self, ground_ecef_m: ArrayLike) -> FloatArray:
        """Plane coordinates (n, 2) of ground points given in ECEF (n, 3), m; NaN stays NaN."""
        points = np.ascontiguousarray(np.asarray(ground_ecef_m, dtype=np.float64).reshape(-1, 3))
        return np.asarray(
            _project(points, self._centre_ecef, self._basis, self._inverse_m, self._inverse_n)
        )

    def from_lonlat(self, longitude_deg: ArrayLike, latitude_deg: ArrayLike) -> FloatArray:
        """Plane coordinates (n, 2) of ground points given by longitude and latitude (deg)."""
        return self.project_ecef(ground_ecef(longitude_deg, latitude_deg))

    def from_world(self, points_enu_m: ArrayLike, origin: GeodeticOrigin) -> FloatArray:
        """Plane coordinates (n, 2) of world (ENU) points (n, 3), through their geodetic feet."""
        return self.project_ecef(world_ground_ecef(points_enu_m, origin))
