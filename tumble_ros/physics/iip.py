"""The classic vacuum instantaneous impact point (IIP): where a state would land with no air.

14 CFR 420 Appendix B (d)(3)(v) defines the IIP of a launch vehicle's state as the impact point
of the free-fall (no thrust, no air) trajectory through it. Round Earth: the Kepler conic of the
state in point-mass gravity, followed on the rotating WGS-84 Earth until the geodetic height of
its Earth-fixed point comes down to the ground height. Flat Earth: the parabola under constant
gravity down to world z = ground height - origin height. Both are closed forms (docs/iip.md):

1. Inertial state. The Earth-relative ECEF state (r, v) is taken into the inertial frame that
   coincides with ECEF at this instant: r_i = r, v_i = v + Omega x r.
2. The conic in universal variables (Vallado, *Fundamentals of Astrodynamics and
   Applications*, sec. 2.3-2.4): alpha = 2/r0 - v_i^2/mu (1/a), p = |r x v_i|^2/mu,
   sigma = r . v / sqrt(mu). On every conic sigma^2 = 2r - p - alpha r^2, so the descending
   crossing of a radius R has sigma_R = -sqrt(2R - p - alpha R^2) (none if the radicand is
   negative). The universal anomaly chi from the state to that crossing is the difference of
   eccentric (hyperbolic) anomalies scaled by sqrt(a): for an ellipse
   chi = atan2(sqrt(alpha) Y, X)/sqrt(alpha) (the next crossing: [0, 2 pi) when ascending), for a
   hyperbola chi = atanh(sqrt(-alpha) Y/X)/sqrt(-alpha), for a parabola chi = Y/X, with
   Y = sigma_R (1 - alpha r0) - sigma0 (1 - alpha R) and X = (1 - alpha R)(1 - alpha r0)
   + alpha sigma_R sigma0. No eccentricity or true anomaly enters, so the near-parabolic and the
   near-rectilinear (vertical, h -> 0) cases are as well conditioned as any other.
3. Kepler's equation in universal form gives the flight time,
   sqrt(mu) t = chi^3 S(z) + sigma0 chi^2 C(z) + r0 chi (1 - z S(z)), z = alpha chi^2, with the
   Stumpff functions C and S, and the Lagrange coefficients f = 1 - chi^2 C/r0,
   g = t - chi^3 S/sqrt(mu) give the inertial impact position f r0 + g v_i.
4. The Earth has turned by Omega t meanwhile: the Earth-fixed impact point is the inertial one
   rotated by -Omega t about z. Its geodetic height h(R) should equal the ground height; the
   target radius R is corrected by a safeguarded secant on h(R) - ground until the height is
   within a tenth of a millimetre (a few steps: dh/dR is close to 1).

Left out (docs/iip.md): the air, J2 and the higher harmonics, the Earth's motion other than its
rotation. No impact is reported for a conic that never comes down to the ground (``ORBIT``), an
unbound one that is climbing or misses the Earth (``ESCAPE``), or a state already below the
ground (``BELOW_GROUND``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray

from .earth import (
    EARTH_RATE_RAD_S,
    GM_M3_S2,
    WGS84_A_M,
    ecef_to_geodetic,
    geodetic_to_ecef,
)

#: The state's free-fall path reaches the ground: the fields of the result are set.
IMPACT = "impact"
#: A bound conic (ellipse) that never comes down to the ground.
ORBIT = "orbit"
#: An unbound conic (parabola, hyperbola) that is climbing or passes the Earth by.
ESCAPE = "escape"
#: The state is already below the ground height.
BELOW_GROUND = "below_ground"
#: The statuses, by the core's integer code.
STATUSES = (IMPACT, ORBIT, ESCAPE, BELOW_GROUND)

EARTH_MODELS = ("round", "flat")

_IMPACT, _ORBIT, _ESCAPE, _BELOW_GROUND = 0, 1, 2, 3

_SQRT_MU = math.sqrt(GM_M3_S2)
#: The target radius is refined until the impact point's height is this close to the ground, m.
_HEIGHT_TOLERANCE_M = 1e-4
#: Secant steps at most; far above the handful a real state needs.
_MAX_STEPS = 60
#: Below this |z| the Stumpff functions come from their series (six terms: error < 1e-17).
_STUMPFF_SERIES_Z = 0.1
#: Relative margin inside the conic's radius range [periapsis, apoapsis].
_RADIUS_MARGIN = 1e-12


@dataclass(frozen=True)
class VacuumImpact:
    """The vacuum IIP of one state.

    Attributes
    ----------
    status : str
        ``IMPACT``, ``ORBIT``, ``ESCAPE`` or ``BELOW_GROUND``. Every other field is NaN unless
        the status is ``IMPACT``.
    latitude_deg, longitude_deg : float
        Geodetic latitude and longitude of the impact point, deg (longitude in (-180, 180]).
    east_m, north_m, up_m : float
        The impact point in the world (ENU) frame of the origin, m; exact ENU, so a far impact
        lies below the origin's tangent plane (``up_m`` < ground - origin height). NaN as well
        when the state was given in ECEF without an origin.
    flight_time_s : float
        Time from the state to the impact, s.
    """

    status: str
    latitude_deg: float = math.nan
    longitude_deg: float = math.nan
    east_m: float = math.nan
    north_m: float = math.nan
    up_m: float = math.nan
    flight_time_s: float = math.nan

    @property
    def is_impact(self) -> bool:
        """Whether the free-fall path reaches the ground."""
        return self.status == IMPACT

    @property
    def impact_enu_m(self) -> FloatArray | None:
        """(east, north, up) of the impact point, m, shape (3,); None without an impact."""
        if self.status != IMPACT:
            return None
        return np.array([self.east_m, self.north_m, self.up_m])


# --------------------------------------------------------------------------------------------
# The compiled core
# --------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _stumpff(z: float) -> tuple:
    """Stumpff functions C(z) = (1 - cos sqrt z)/z and S(z) = (sqrt z - sin sqrt z)/z^(3/2).

    Continued to z < 0 by cosh and sinh; series near 0, where the closed forms cancel.
    """
    if abs(z) < _STUMPFF_SERIES_Z:
        c = 0.5 - z * (1.0 / 24.0 - z * (1.0 / 720.0 - z * (1.0 / 40320.0 - z / 3628800.0)))
        s = 1.0 / 6.0 - z * (
            1.0 / 120.0 - z * (1.0 / 5040.0 - z * (1.0 / 362880.0 - z / 39916800.0))
        )
        return c, s
    if z > 0.0:
        x = math.sqrt(z)
        half = math.sin(0.5 * x)
        return 2.0 * half * half / z, (x - math.sin(x)) / (z * x)
    x = math.sqrt(-z)
    half = math.sinh(0.5 * x)
    return 2.0 * half * half / -z, (math.sinh(x) - x) / (-z * x)


@njit(cache=True, nogil=True)
def _conic_crossing(
    rx: float, ry: float, rz: float, vx: float, vy: float, vz: float, radius: float
) -> tuple:
    """Descending crossing of ``radius`` on the conic of the inertial state (r, v) (module step 2-3).

    Returns (code, t, x, y, z): the flight time (s) and inertial position (m) of the crossing,
    or a code ``_ORBIT`` (never down to the radius, bound), ``_ESCAPE`` (unbound, climbing or
    never down to the radius) or ``_BELOW_GROUND`` (never up to the radius) with zeros.
    """
    r0 = math.sqrt(rx * rx + ry * ry + rz * rz)
    v_sq = vx * vx + vy * vy + vz * vz
    alpha = 2.0 / r0 - v_sq / GM_M3_S2
    hx = ry * vz - rz * vy
    hy = rz * vx - rx * vz
    hz = rx * vy - ry * vx
    p = (hx * hx + hy * hy + hz * hz) / GM_M3_S2
    sigma0 = (rx * vx + ry * vy + rz * vz) / _SQRT_MU
    if alpha <= 0.0 and sigma0 > 0.0:
        return _ESCAPE, 0.0, 0.0, 0.0, 0.0
    radicand = 2.0 * radius - p - alpha * radius * radius
    if radicand < 0.0:
        # The conic never meets the radius: all of it lies on the side of the current point.
        if r0 < radius:
            return _BELOW_GROUND, 0.0, 0.0, 0.0, 0.0
        return (_ORBIT if alpha > 0.0 else _ESCAPE), 0.0, 0.0, 0.0, 0.0
    sigma = -math.sqrt(radicand)
    y = sigma * (1.0 - alpha * r0) - sigma0 * (1.0 - alpha * radius)
    x = (1.0 - alpha * radius) * (1.0 - alpha * r0) + alpha * sigma * sigma0
    if alpha > 0.0:
        root = math.sqrt(alpha)
        angle = math.atan2(root * y, x)  # E_R - E_0, both in (-pi, pi]
        if sigma0 > 0.0 and angle < 0.0:
            angle += 2.0 * math.pi  # climbing: the crossing after the apoapsis
        chi = angle / root
    elif alpha < 0.0:
        root = math.sqrt(-alpha)
        chi = math.atanh(root * y / x) / root
    else:
        chi = y / x
    z = alpha * chi * chi
    c, s = _stumpff(z)
    chi_sq = chi * chi
    time_s = (chi_sq * chi * s + sigma0 * chi_sq * c + r0 * chi * (1.0 - z * s)) / _SQRT_MU
    f = 1.0 - chi_sq * c / r0
    g = time_s - chi_sq * chi * s / _SQRT_MU
    return _IMPACT, time_s, f * rx + g * vx, f * ry + g * vy, f * rz + g * vz


@njit(cache=True, nogil=True)
def _impact_on_ground(
    rx: float, ry: float, rz: float, vx: float, vy: float, vz: float, ground_m: float, radius: float
) -> tuple:
    """Crossing of ``radius`` (inertial state), taken to ECEF: (code, t, x, y, z, lat, lon, h)."""
    code, time_s, xi, yi, zi = _conic_crossing(rx, ry, rz, vx, vy, vz, radius)
    if code != _IMPACT:
        return code, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # The Earth-fixed axes have turned by Omega t: rotate the point by -Omega t about z.
    turn = EARTH_RATE_RAD_S * time_s
    cos_turn, sin_turn = math.cos(turn), math.sin(turn)
    x = cos_turn * xi + sin_turn * yi
    y = -sin_turn * xi + cos_turn * yi
    lat, lon, height = ecef_to_geodetic(x, y, zi)
    return _IMPACT, time_s, x, y, zi, lat, lon, height - ground_m


@njit(cache=True, nogil=True)
def vacuum_iip_ecef_core(
    x: float, y: float, z: float, vx: float, vy: float, vz: float, ground_m: float
) -> tuple:
    """Vacuum IIP of an Earth-relative ECEF state over the rotating WGS-84 Earth (module steps).

    Parameters
    ----------
    x, y, z : float
        ECEF position, m.
    vx, vy, vz : float
        Earth-relative velocity, ECEF components, m/s.
    ground_m : float
        Ground height above the ellipsoid, m.

    Returns
    -------
    tuple
        (code, flight time s, impact ECEF x, y, z m, latitude rad, longitude rad); code 0 is an
        impact, 1 orbit, 2 escape, 3 below the ground (then the rest is 0).
    """
    _, _, height = ecef_to_geodetic(x, y, z)
    # Within the height tolerance a state is on the ground (it lands at once if falling).
    if height < ground_m - _HEIGHT_TOLERANCE_M:
        return _BELOW_GROUND, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # inertial velocity: v + Omega x r, Omega = (0, 0, omega)
    vix = vx - EARTH_RATE_RAD_S * y
    viy = vy + EARTH_RATE_RAD_S * x
    r0 = math.sqrt(x * x + y * y + z * z)
    # The ground lies inside the sphere of radius a + ground: a conic that stays outside it
    # never lands, wherever its low point is.
    code, _, _, _, _ = _conic_crossing(x, y, z, vix, viy, vz, WGS84_A_M + ground_m)
    if code != _IMPACT and code != _BELOW_GROUND:
        return code, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # The conic's radius range [low, high] bounds the target radius.
    v_sq = vix * vix + viy * viy + vz * vz
    alpha = 2.0 / r0 - v_sq / GM_M3_S2
    hx = y * vz - z * viy
    hy = z * vix - x * vz
    hz = x * viy - y * vix
    p = (hx * hx + hy * hy + hz * hz) / GM_M3_S2
    eccentricity = math.sqrt(max(0.0, 1.0 - p * alpha))
    # Just inside the periapsis and apoapsis, so that round-off cannot put them off the conic.
    low = p / (1.0 + eccentricity) * (1.0 + _RADIUS_MARGIN)
    high = WGS84_A_M + ground_m  # no point of the ground is farther from the centre
    if alpha > 0.0:
        high = min(high, (1.0 + eccentricity) / alpha * (1.0 - _RADIUS_MARGIN))
    # First guess: the radius of the ground below the state.
    radius = min(max(r0 - (height - ground_m), low), high)
    have_low = have_high = False
    radius_low = radius_high = miss_low = miss_high = 0.0
    previous_radius = previous_miss = 0.0
    time_s = xe = ye = ze = lat = lon = 0.0
    for step in range(_MAX_STEPS):
        code, time_s, xe, ye, ze, lat, lon, miss = _impact_on_ground(
            x, y, z, vix, viy, vz, ground_m, radius
        )
        if code != _IMPACT:
            # Only at a bound of the radius range, by round-off: treat as that bound's miss.
            return code, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        if abs(miss) <= _HEIGHT_TOLERANCE_M:
            return _IMPACT, time_s, xe, ye, ze, lat, lon
        # miss < 0: the crossing of this radius is under the ground, the impact is higher up.
        if miss < 0.0:
            have_low, radius_low, miss_low = True, radius, miss
        else:
            have_high, radius_high, miss_high = True, radius, miss
        if step == 0 or radius == previous_radius:
            candidate = radius - miss  # dh/dR is close to 1
        else:
            candidate = radius - miss * (radius - previous_radius) / (miss - previous_miss)
            if not math.isfinite(candidate):
                candidate = radius - miss
        if have_low and have_high:
            inside = min(radius_low, radius_high) < candidate < max(radius_low, radius_high)
            if not inside:
                # regula falsi on the bracket
                candidate = radius_low - miss_low * (radius_high - radius_low) / (
                    miss_high - miss_low
                )
        elif candidate < low:
            if radius == low:
                # The conic's lowest point is above the ground there: it never lands.
                return (_ORBIT if alpha > 0.0 else _ESCAPE), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            candidate = low
        elif candidate > high:
            if radius == high:
                return _BELOW_GROUND, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            candidate = high
        previous_radius, previous_miss = radius, miss
        radius = candidate
    # Not converged within the budget (a grazing path): the last estimate, as an impact.
    return _IMPACT, time_s, xe, ye, ze, lat, lon


@njit(cache=True, nogil=True)
def _enu_basis(lat: float, lon: float) -> tuple:
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    sin_lon, cos_lon = math.sin(lon), math.cos(lon)
    return (
        -sin_lon,
        cos_lon,
        0.0,
        -sin_lat * cos_lon,
        -sin_lat * sin_lon,
        cos_lat,
        cos_lat * cos_lon,
        cos_lat * sin_lon,
        sin_lat,
    )


@njit(cache=True, nogil=True)
def vacuum_iip_enu_core(
    east: float,
    north: float,
    up: float,
    v_east: float,
    v_north: float,
    v_up: float,
    origin_lat: float,
    origin_lon: float,
    origin_height: float,
    ground_m: float,
    flat: bool,
    gravity: float,
) -> tuple:
    """Vacuum IIP of a world (ENU) state of a geodetic origin, round or flat Earth.

    Angles in rad, lengths in m, speeds in m/s, ``gravity`` (flat only) in m/s^2. Returns
    (code, flight time s, impact latitude rad, longitude rad, east, north, up m).
    """
    ex, ey, ez, nx, ny, nz, ux, uy, uz = _enu_basis(origin_lat, origin_lon)
    ox, oy, oz = geodetic_to_ecef(origin_lat, origin_lon, origin_height)
    if flat:
        ground_z = ground_m - origin_height
        drop = up - ground_z
        if drop < -_HEIGHT_TOLERANCE_M:
            return _BELOW_GROUND, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        drop = max(drop, 0.0)
        # z(t) = up + v_up t - g t^2/2 = ground_z: the later root, in the form that does not
        # cancel for either sign of v_up.
        root = math.sqrt(v_up * v_up + 2.0 * gravity * drop)
        time_s = (v_up + root) / gravity if v_up >= 0.0 else 2.0 * drop / (root - v_up)
        ie = east + v_east * time_s
        inn = north + v_north * time_s
        iu = ground_z
        x = ox + ex * ie + nx * inn + ux * iu
        y = oy + ey * ie + ny * inn + uy * iu
        z = oz + ez * ie + nz * inn + uz * iu
        lat, lon, _ = ecef_to_geodetic(x, y, z)
        return _IMPACT, time_s, lat, lon, ie, inn, iu
    x = ox + ex * east + nx * north + ux * up
    y = oy + ey * east + ny * north + uy * up
    z = oz + ez * east + nz * north + uz * up
    vx = ex * v_east + nx * v_north + ux * v_up
    vy = ey * v_east + ny * v_north + uy * v_up
    vz = ez * v_east + nz * v_north + uz * v_up
    code, time_s, xe, ye, ze, lat, lon = vacuum_iip_ecef_core(x, y, z, vx, vy, vz, ground_m)
    if code != _IMPACT:
        return code, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    dx, dy, dz = xe - ox, ye - oy, ze - oz
    return (
        _IMPACT,
        time_s,
        lat,
        lon,
        ex * dx + ey * dy + ez * dz,
        nx * dx + ny * dy + nz * dz,
        ux * dx + uy * dy + uz * dz,
    )


# --------------------------------------------------------------------------------------------
# The Python API
# --------------------------------------------------------------------------------------------


def _vector3(value: ArrayLike, name: str) -> tuple[float, float, float]:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {array.shape}")
    a, b, c = float(array[0]), float(array[1]), float(array[2])
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return a, b, c


def _finite(value: float, name: str) -> float:
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def vacuum_iip(
    position_enu_m: ArrayLike,
    velocity_enu_m_s: ArrayLike,
    *,
    origin_latitude_deg: float,
    origin_longitude_deg: float,
    origin_altitude_m: float,
    ground_altitude_m: float,
    earth: str = "round",
    gravity_m_s2: float = 9.80665,
) -> VacuumImpact:
    """The vacuum IIP of a state in the world (ENU) frame of a geodetic origin.

    Parameters
    ----------
    position_enu_m : array_like, shape (3,)
        Position, exact ENU of the origin (round) or world coordinates (flat), m.
    velocity_enu_m_s : array_like, shape (3,)
        Earth-relative velocity in the origin's ENU axes, m/s.
    origin_latitude_deg, origin_longitude_deg : float
        Geodetic latitude and longitude of the origin, deg.
    origin_altitude_m : float
        Height of the origin above the WGS-84 ellipsoid, m.
    ground_altitude_m : float
        Height of the ground above the ellipsoid, m (flat: world z = ground - origin height).
    earth : {"round", "flat"}
        ``round``: the Kepler conic over the rotating WGS-84 Earth (point-mass gravity);
        ``flat``: the parabola under ``gravity_m_s2``, whose impact's latitude and longitude
        are those of its world point (exact ENU).
    gravity_m_s2 : float
        Constant gravity of the flat Earth, m/s^2 (> 0); unused when round.

    Returns
    -------
    VacuumImpact

    Raises
    ------
    ValueError
        For a non-finite or misshapen input, an unknown ``earth`` or a flat gravity <= 0.
    """
    e, n, u = _vector3(position_enu_m, "position_enu_m")
    ve, vn, vu = _vector3(velocity_enu_m_s, "velocity_enu_m_s")
    if earth not in EARTH_MODELS:
        raise ValueError(f"earth must be one of {', '.join(EARTH_MODELS)}, got {earth!r}")
    flat = earth == "flat"
    gravity = _finite(gravity_m_s2, "gravity_m_s2")
    if flat and gravity <= 0.0:
        raise ValueError(f"gravity_m_s2 must be > 0, got {gravity_m_s2!r}")
    code, time_s, lat, lon, ie, inn, iu = vacuum_iip_enu_core(
        e,
        n,
        u,
        ve,
        vn,
        vu,
        math.radians(_finite(origin_latitude_deg, "origin_latitude_deg")),
        math.radians(_finite(origin_longitude_deg, "origin_longitude_deg")),
        _finite(origin_altitude_m, "origin_altitude_m"),
        _finite(ground_altitude_m, "ground_altitude_m"),
        flat,
        gravity,
    )
    if code != _IMPACT:
        return VacuumImpact(STATUSES[code])
    return VacuumImpact(IMPACT, math.degrees(lat), math.degrees(lon), ie, inn, iu, time_s)


def vacuum_iip_ecef(
    position_ecef_m: ArrayLike, velocity_ecef_m_s: ArrayLike, *, ground_altitude_m: float
) -> tuple[VacuumImpact, FloatArray | None]:
    """The vacuum IIP of an Earth-relative ECEF state over the rotating WGS-84 Earth.

    Parameters
    ----------
    position_ecef_m : array_like, shape (3,)
        ECEF position, m.
    velocity_ecef_m_s : array_like, shape (3,)
        Earth-relative velocity, ECEF components, m/s.
    ground_altitude_m : float
        Height of the ground above the ellipsoid, m.

    Returns
    -------
    (VacuumImpact, numpy.ndarray or None)
        The impact (its ENU fields NaN: there is no origin) and the impact's ECEF position, m,
        shape (3,), or None without an impact.
    """
    x, y, z = _vector3(position_ecef_m, "position_ecef_m")
    vx, vy, vz = _vector3(velocity_ecef_m_s, "velocity_ecef_m_s")
    ground = _finite(ground_altitude_m, "ground_altitude_m")
    code, time_s, xe, ye, ze, lat, lon = vacuum_iip_ecef_core(x, y, z, vx, vy, vz, ground)
    if code != _IMPACT:
        return VacuumImpact(STATUSES[code]), None
    impact = VacuumImpact(IMPACT, math.degrees(lat), math.degrees(lon), flight_time_s=time_s)
    return impact, np.array([xe, ye, ze])
