"""The round, rotating Earth of WGS-84: constants, geodetic coordinates, gravity, the local frame.

The Earth-fixed frame is ECEF (WGS-84): origin at the Earth's centre, z along the rotation axis,
x through the prime meridian, rotating at ``EARTH_RATE_RAD_S`` about z. Heights are heights above
the WGS-84 ellipsoid. A world (ENU) frame is the east-north-up frame of a geodetic origin: its
coordinates are ``R (r_ecef - r_origin)`` with ``R``'s rows the local east, north and up unit
vectors at the origin (:func:`enu_basis`), so ENU is exact everywhere, not a flat-Earth patch.

The scalar functions are compiled (numba) so that the integrator's kernel calls them per member;
the array functions below them serve the rest of the code. Each equation has one home here.

Sources: NIMA TR8350.2, *Department of Defense World Geodetic System 1984*, 3rd ed. (2000):
the defining constants (Table 3.1) and the J2 (C20) of the Earth Gravitational Model; B. R.
Bowring, "Transformation from spatial to geographical coordinates", Survey Review 23 (181),
1976, for the geodetic latitude.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray

#: Semi-major axis a, m.
WGS84_A_M = 6378137.0
#: Flattening f.
WGS84_F = 1.0 / 298.257223563
#: Semi-minor axis b = a (1 - f), m.
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
#: First eccentricity squared e^2 = f (2 - f).
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
#: Second eccentricity squared e'^2 = e^2 / (1 - e^2).
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)
#: Rotation rate of the Earth (the Earth-fixed frame), rad/s.
EARTH_RATE_RAD_S = 7.292115e-5
#: Gravitational parameter GM (atmosphere included), m^3/s^2.
GM_M3_S2 = 3.986004418e14
#: Second zonal harmonic J2 (= -C20 unnormalised).
J2 = 1.08262668e-3

# Bowring steps of the geodetic latitude: one is far below a micrometre of height for any point
# within a few thousand kilometres of the surface (test/physics/test_earth.py); the accurate
# conversion repeats until the latitude stops changing.
_LATITUDE_STEPS_ACCURATE = 6
# The one-step form of height_and_up: e'^2 b a^3 and e^2 a b^3.
_NUMERATOR_FACTOR = WGS84_EP2 * WGS84_B_M * WGS84_A_M**3
_DENOMINATOR_FACTOR = WGS84_E2 * WGS84_A_M * WGS84_B_M**3


@njit(cache=True, nogil=True)
def geodetic_to_ecef(latitude_rad: float, longitude_rad: float, height_m: float) -> tuple:
    """ECEF position of a geodetic point, m.

    x = (N + h) cos(phi) cos(lambda), y = (N + h) cos(phi) sin(lambda),
    z = (N (1 - e^2) + h) sin(phi), with the prime-vertical radius N = a / sqrt(1 - e^2 sin^2 phi).
    """
    sin_lat = math.sin(latitude_rad)
    cos_lat = math.cos(latitude_rad)
    prime_vertical = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    horizontal = (prime_vertical + height_m) * cos_lat
    return (
        horizontal * math.cos(longitude_rad),
        horizontal * math.sin(longitude_rad),
        (prime_vertical * (1.0 - WGS84_E2) + height_m) * sin_lat,
    )


@njit(cache=True, nogil=True)
def _latitude_and_height(p: float, z: float, steps: int) -> tuple:
    """(sin phi, cos phi, h) of the point at distance p from the axis and height z (ECEF), m.

    Bowring's iteration on the parametric latitude beta: tan(beta) = (1 - f) tan(phi), and
    tan(phi) = (z + e'^2 b sin^3 beta) / (p - e^2 a cos^3 beta), started from
    tan(beta) = z a / (p b). The height is h = p cos(phi) + z sin(phi) - a sqrt(1 - e^2 sin^2 phi),
    which is stationary in phi at the true latitude, so a latitude error enters it squared.
    Written without inverse trigonometry (the kernel evaluates it at every stage).
    """
    if p == 0.0:  # on the axis: a pole
        sign = 1.0 if z >= 0.0 else -1.0
        return sign, 0.0, abs(z) - WGS84_B_M
    # (cos beta, sin beta) up to a common positive factor
    cos_b = p * WGS84_B_M
    sin_b = z * WGS84_A_M
    sin_lat = 0.0
    cos_lat = 1.0
    for _ in range(steps):
        inv_norm = 1.0 / math.sqrt(cos_b * cos_b + sin_b * sin_b)
        c = cos_b * inv_norm
        s = sin_b * inv_norm
        numerator = z + WGS84_EP2 * WGS84_B_M * s * s * s
        denominator = p - WGS84_E2 * WGS84_A_M * c * c * c
        inv_norm = 1.0 / math.sqrt(numerator * numerator + denominator * denominator)
        sin_lat = numerator * inv_norm
        cos_lat = denominator * inv_norm
        # next parametric latitude: tan(beta) = (1 - f) tan(phi)
        cos_b = cos_lat
        sin_b = (1.0 - WGS84_F) * sin_lat
    height = p * cos_lat + z * sin_lat - WGS84_A_M * math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    return sin_lat, cos_lat, height


@njit(cache=True, nogil=True)
def ecef_to_geodetic(x: float, y: float, z: float) -> tuple:
    """Geodetic latitude (rad), longitude (rad, in (-pi, pi]) and ellipsoidal height (m)."""
    p = math.hypot(x, y)
    sin_lat, cos_lat, height = _latitude_and_height(p, z, _LATITUDE_STEPS_ACCURATE)
    return math.atan2(sin_lat, cos_lat), math.atan2(y, x), height


@njit(cache=True, nogil=True)
def height_and_up(x: float, y: float, z: float) -> tuple:
    """Ellipsoidal height (m) and the unit ellipsoid normal ("up") at an ECEF point.

    The integrator's fast path, called at every stage: one Bowring step from the start
    tan(beta) = z a / (p b), as ``_latitude_and_height(p, z, 1)``, written so that neither
    p = sqrt(x^2 + y^2) nor a division by it is needed. With k = 1 / sqrt(p^2 b^2 + z^2 a^2),
    cos(beta) = p b k and sin(beta) = z a k, so the step's numerator and denominator are
    z N and p D with N = 1 + e'^2 b a^3 z^2 k^3 and D = 1 - e^2 a b^3 p^2 k^3; then, with
    m = 1 / sqrt(z^2 N^2 + p^2 D^2): sin(phi) = z N m, cos(phi) = p D m, and
    up = (cos(phi) x / p, cos(phi) y / p, sin(phi)) = (D m x, D m y, N m z),
    h = p cos(phi) + z sin(phi) - a sqrt(1 - e^2 sin^2(phi)) = (p^2 D + z^2 N) m - a sqrt(...).
    At a pole (p = 0) they give up = (0, 0, +-1) and h = |z| - b to rounding; it is taken exactly.
    Returns (h, up_x, up_y, up_z).
    """
    p_sq = x * x + y * y
    if p_sq == 0.0:  # on the axis: a pole (exactly, where the lines below round)
        return abs(z) - WGS84_B_M, 0.0, 0.0, 1.0 if z >= 0.0 else -1.0
    z_sq = z * z
    k = 1.0 / math.sqrt(p_sq * (WGS84_B_M * WGS84_B_M) + z_sq * (WGS84_A_M * WGS84_A_M))
    k_cubed = k * k * k
    n = 1.0 + _NUMERATOR_FACTOR * z_sq * k_cubed
    d = 1.0 - _DENOMINATOR_FACTOR * p_sq * k_cubed
    m = 1.0 / math.sqrt(z_sq * n * n + p_sq * d * d)
    dm = d * m
    sin_lat = n * m * z
    height = (p_sq * d + z_sq * n) * m - WGS84_A_M * math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    return height, dm * x, dm * y, sin_lat


@njit(cache=True, nogil=True)
def local_east_north(x: float, y: float, up_z: float) -> tuple:
    """Unit east and north vectors (ECEF) at a point, from its (x, y) and the normal's z.

    east = (-sin lambda, cos lambda, 0), north = up x east
    = (-sin phi cos lambda, -sin phi sin lambda, cos phi), with sin phi = up_z.
    At a pole (x = y = 0) east is taken along +y.
    """
    p = math.hypot(x, y)
    if p == 0.0:
        cos_lon, sin_lon = 1.0, 0.0
    else:
        cos_lon, sin_lon = x / p, y / p
    cos_lat = math.sqrt(max(0.0, 1.0 - up_z * up_z))
    return (
        -sin_lon,
        cos_lon,
        0.0,
        -up_z * cos_lon,
        -up_z * sin_lon,
        cos_lat,
    )


@njit(cache=True, nogil=True)
def gravitation(x: float, y: float, z: float) -> tuple:
    """Gravitational acceleration of the point mass and J2, ECEF components, m/s^2.

    g = -(mu / r^3) (x (1 + c (1 - 5 s)), y (1 + c (1 - 5 s)), z (1 + c (3 - 5 s))),
    c = (3/2) J2 (a/r)^2, s = z^2 / r^2: the gradient of
    U = -(mu / r) (1 - J2 (a/r)^2 (3 sin^2(psi) - 1) / 2), psi the geocentric latitude.
    Rotation is not in it (see :func:`rotating_frame_acceleration`).
    """
    r_sq = x * x + y * y + z * z
    inv_r_sq = 1.0 / r_sq  # one division for the three ratios (the kernel calls this per stage)
    k = GM_M3_S2 * inv_r_sq / math.sqrt(r_sq)
    c = 1.5 * J2 * WGS84_A_M * WGS84_A_M * inv_r_sq
    s = z * z * inv_r_sq
    equatorial = -k * (1.0 + c * (1.0 - 5.0 * s))
    return equatorial * x, equatorial * y, -k * (1.0 + c * (3.0 - 5.0 * s)) * z


@njit(cache=True, nogil=True)
def point_mass_gravitation(x: float, y: float, z: float) -> tuple:
    """Gravitational acceleration of a point mass mu at the centre, -mu r / |r|^3, m/s^2."""
    r_sq = x * x + y * y + z * z
    k = -GM_M3_S2 / (r_sq * math.sqrt(r_sq))
    return k * x, k * y, k * z


@njit(cache=True, nogil=True)
def rotating_frame_acceleration(x: float, y: float, vx: float, vy: float) -> tuple:
    """Centrifugal plus Coriolis acceleration in the Earth-fixed frame, m/s^2.

    -Omega x (Omega x r) - 2 Omega x v with Omega = (0, 0, omega):
    (omega^2 x + 2 omega vy, omega^2 y - 2 omega vx, 0). Only x, y, vx, vy enter.
    """
    w = EARTH_RATE_RAD_S
    return w * w * x + 2.0 * w * vy, w * w * y - 2.0 * w * vx, 0.0


# --------------------------------------------------------------------------------------------
# Arrays: the world (ENU) frame of a geodetic origin
# --------------------------------------------------------------------------------------------


def enu_basis(latitude_deg: float, longitude_deg: float) -> FloatArray:
    """Rows: the local east, north and up unit vectors (ECEF) at a geodetic point.

    Parameters
    ----------
    latitude_deg, longitude_deg : float
        Geodetic latitude and longitude, deg.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``R`` with ``v_enu = R @ v_ecef``; its transpose maps ENU vectors to ECEF.
    """
    lat, lon = math.radians(latitude_deg), math.radians(longitude_deg)
    return np.array(
        [
            [-math.sin(lon), math.cos(lon), 0.0],
            [-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
            [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)],
        ]
    )


def origin_ecef(latitude_deg: float, longitude_deg: float, height_m: float) -> FloatArray:
    """ECEF position of a geodetic point, m, shape (3,)."""
    return np.array(
        geodetic_to_ecef(math.radians(latitude_deg), math.radians(longitude_deg), height_m)
    )


def enu_to_ecef(
    points_enu_m: ArrayLike, latitude_deg: float, longitude_deg: float, height_m: float
) -> FloatArray:
    """ECEF positions of world (ENU) points of a geodetic origin, m, shape like the input (..., 3)."""
    points = np.asarray(points_enu_m, dtype=np.float64)
    basis = enu_basis(latitude_deg, longitude_deg)
    return np.asarray(origin_ecef(latitude_deg, longitude_deg, height_m) + points @ basis)


def ecef_to_enu(
    points_ecef_m: ArrayLike, latitude_deg: float, longitude_deg: float, height_m: float
) -> FloatArray:
    """World (ENU) coordinates of ECEF points for a geodetic origin, m, shape (..., 3)."""
    points = np.asarray(points_ecef_m, dtype=np.float64)
    basis = enu_basis(latitude_deg, longitude_deg)
    return np.asarray((points - origin_ecef(latitude_deg, longitude_deg, height_m)) @ basis.T)


def geodetic_of_ecef(points_ecef_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Latitude (deg), longitude (deg) and ellipsoidal height (m) of ECEF points (..., 3)."""
    points = np.asarray(points_ecef_m, dtype=np.float64)
    flat = points.reshape(-1, 3)
    out = np.empty((flat.shape[0], 3))
    _geodetic_many(np.ascontiguousarray(flat), out)
    shape = points.shape[:-1]
    return (
        np.degrees(out[:, 0]).reshape(shape),
        np.degrees(out[:, 1]).reshape(shape),
        out[:, 2].reshape(shape),
    )


@njit(cache=True, nogil=True)
def _geodetic_many(points: np.ndarray, out: np.ndarray) -> None:
    for i in range(points.shape[0]):
        lat, lon, h = ecef_to_geodetic(points[i, 0], points[i, 1], points[i, 2])
        out[i, 0] = lat
        out[i, 1] = lon
        out[i, 2] = h
