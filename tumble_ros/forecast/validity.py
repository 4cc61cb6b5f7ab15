"""Where a forecast leaves what its models can answer for: warnings to publish with it.

A forecast outside its models' validity is still a forecast, and still published, but with a
warning (the node's log at WARN, its diagnostics, the audit record):

- flat Earth only: a downrange beyond :data:`FLAT_EARTH_MAX_DOWNRANGE_M` (200 km: the ground has
  dropped about 3 km below the tangent plane there, and gravity's direction has turned 1.8 deg)
  or a fall longer than :data:`FLAT_EARTH_MAX_FALL_TIME_S` (600 s);
- orbital speed: at or above the circular orbital speed at the vehicle's height. On the flat
  Earth the real body may not come down at all, while constant gravity always brings it down; on
  the round Earth the model follows the orbit, and the body may not land within
  ``model.max_fall_time_s``;
- the initial conditions: the speed raised to the floor of the initial conditions, a plane of
  fall not given by the horizontal velocity (a vertical rise), and for the planar model only, a
  body axis far out of the plane of fall (the planar model ignores that part of the attitude;
  the 3-D model takes the whole of it).

Above the atmosphere model's top (86 km) there is vacuum, which both models integrate exactly:
no warning. A state below the ground, or no impact within ``model.max_fall_time_s``, is the
forecast's own status, not a warning.

No ROS here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from tumble_ros.forecast.planar_state import MIN_HORIZONTAL_SPEED_M_S
from tumble_ros.forecast.termination import MIN_SPEED_M_S, TerminationForecast

WarningCode = Literal[
    "flat_earth_downrange",
    "flat_earth_fall_time",
    "orbital_speed",
    "speed_floor",
    "vertical_rise",
    "out_of_plane",
]

FLAT_EARTH_MAX_DOWNRANGE_M = 200e3
"""Downrange beyond which the flat-Earth impact point is indicative only, m."""

FLAT_EARTH_MAX_FALL_TIME_S = 600.0
"""Fall time beyond which the flat-Earth, constant-gravity fall is indicative only, s."""

OUT_OF_PLANE_WARNING_DEG = 45.0
"""Angle between the body axis and the plane of fall beyond which the planar attitude is a poor
summary of the real one, deg (at 45 deg the in-plane part of the axis is down to 71 %)."""

EARTH_GM_M3_S2 = 3.986004418e14
"""Earth's gravitational parameter (WGS-84), m^3/s^2."""

EARTH_MEAN_RADIUS_M = 6371008.8
"""Earth's mean radius (IUGG), m."""


@dataclass(frozen=True)
class ForecastWarning:
    """One way a forecast leaves its models' validity.

    Attributes
    ----------
    code : str
        Stable identifier (``flat_earth_downrange``, ``flat_earth_fall_time``, ``orbital_speed``,
        ``speed_floor``, ``vertical_rise``, ``out_of_plane``).
    message : str
        One line for an operator: the value, the limit, what it means.
    """

    code: WarningCode
    message: str

    def __str__(self) -> str:
        return self.message


def orbital_speed_m_s(altitude_m: float) -> float:
    """Circular orbital speed sqrt(GM / (R + h)) at a geometric altitude, m/s.

    Parameters
    ----------
    altitude_m : float
        Altitude above the mean sphere, m.

    Returns
    -------
    float
        m/s: 7910 at 0 km, 7784 at 200 km.
    """
    return math.sqrt(EARTH_GM_M3_S2 / (EARTH_MEAN_RADIUS_M + max(0.0, altitude_m)))


def flat_earth_warnings(
    downrange_m: float | None, fall_time_s: float | None
) -> list[ForecastWarning]:
    """The flat-Earth model's limits on one impact.

    Parameters
    ----------
    downrange_m : float or None
        Downrange of the impact from the release point, m (either sign); None without one.
    fall_time_s : float or None
        Fall time, s; None without an impact.

    Returns
    -------
    list of ForecastWarning
        Empty within the limits (a value at the limit is within it).
    """
    warnings = []
    if downrange_m is not None and abs(downrange_m) > FLAT_EARTH_MAX_DOWNRANGE_M:
        warnings.append(
            ForecastWarning(
                "flat_earth_downrange",
                f"downrange {abs(downrange_m) / 1e3:.0f} km is beyond the flat-Earth model's "
                f"validity ({FLAT_EARTH_MAX_DOWNRANGE_M / 1e3:g} km): the impact point is "
                "indicative only",
            )
        )
    if fall_time_s is not None and fall_time_s > FLAT_EARTH_MAX_FALL_TIME_S:
        warnings.append(
            ForecastWarning(
                "flat_earth_fall_time",
                f"fall time {fall_time_s:.0f} s is beyond the flat-Earth model's validity "
                f"({FLAT_EARTH_MAX_FALL_TIME_S:g} s): the impact point is indicative only",
            )
        )
    return warnings


def forecast_warnings(
    result: TerminationForecast, origin_altitude_m: float = 0.0
) -> list[ForecastWarning]:
    """Every warning a termination forecast should be published with.

    Parameters
    ----------
    result : TerminationForecast
        The forecast.
    origin_altitude_m : float, optional
        Height of the world frame's origin, m (``origin.altitude_m``): on the flat Earth the
        vehicle's height is this plus its z (on the round Earth the forecast holds its height
        above the ellipsoid).

    Returns
    -------
    list of ForecastWarning
        In a fixed order: the initial conditions first, then the flat Earth. Empty for an
        ordinary forecast.
    """
    planar = result.planar
    warnings: list[ForecastWarning] = []
    if result.speed_floor_applied:
        warnings.append(
            ForecastWarning(
                "speed_floor",
                f"speed {planar.speed_m_s:.3g} m/s is below {MIN_SPEED_M_S:g} m/s: released at "
                f"{MIN_SPEED_M_S:g} m/s along its flight-path angle",
            )
        )
    if planar.plane_source != "velocity":
        velocity = result.vehicle_state.velocity_m_s
        horizontal = math.hypot(float(velocity[0]), float(velocity[1]))
        where = {
            "body_axis": "the horizontal part of the body axis",
            "previous": "the plane of the previous termination",
            "east": "east (body axis vertical too, no previous plane)",
        }[planar.plane_source]
        warnings.append(
            ForecastWarning(
                "vertical_rise",
                f"vertical rise (horizontal speed {horizontal:.2f} m/s < "
                f"{MIN_HORIZONTAL_SPEED_M_S:g} m/s): plane of fall from {where}",
            )
        )
    out_of_plane_deg = math.degrees(planar.out_of_plane_rad)
    flat = result.earth == "flat"
    if not result.fall.uses_3d and out_of_plane_deg > OUT_OF_PLANE_WARNING_DEG:
        warnings.append(
            ForecastWarning(
                "out_of_plane",
                f"body axis {out_of_plane_deg:.0f} deg out of the plane of fall (more than "
                f"{OUT_OF_PLANE_WARNING_DEG:g} deg): the planar model ignores that part of the "
                "attitude",
            )
        )
    altitude = origin_altitude_m + planar.altitude_m if flat else result.release_height_m
    circular = orbital_speed_m_s(altitude)
    if planar.speed_m_s >= circular:
        consequence = (
            "the real body may not come down; the flat-Earth model brings it down"
            if flat
            else "the body may stay in orbit and not land within model.max_fall_time_s"
        )
        warnings.append(
            ForecastWarning(
                "orbital_speed",
                f"speed {planar.speed_m_s:.0f} m/s is at or above the circular orbital speed "
                f"at {altitude / 1e3:.0f} km ({circular:.0f} m/s): {consequence}",
            )
        )
    forecast = result.forecast
    if flat and forecast.impact:
        warnings.extend(flat_earth_warnings(forecast.impact_x_m, forecast.fall_time_s))
    return warnings
