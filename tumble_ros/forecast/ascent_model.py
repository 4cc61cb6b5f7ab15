"""What an ascent is: the vehicle and its guidance, the pitch programme, the sampled trajectory.

:class:`AscentProfile` (engine, guidance, Earth model), :func:`pitch_programme` (vertical rise,
then the pitch kick), :class:`AscentTrajectory` (the sampled flight in the ENU world frame) and
the fixed-step RK4 both Earths are flown with (``ascent_flat``, ``ascent_round``);
:func:`tumble_ros.forecast.ascent.simulate_ascent` flies one. No ROS imports.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.quaternions import quaternion_from_heading_pitch

#: Standard gravity, m/s^2: the g0 of the specific impulse (a definition, not the model's gravity).
STANDARD_GRAVITY_M_S2 = 9.80665

#: Below this speed, m/s, the flight-path angle is taken as vertical (it is undefined at rest).
MIN_SPEED_M_S = 1.0

#: The Earth models of :class:`AscentProfile`.
EARTH_MODELS = ("round", "flat")


class AscentError(ValueError):
    """An ascent profile or sampling request that cannot be flown; the message names the value."""


@dataclass(frozen=True)
class AscentProfile:
    """The vehicle and its guidance for :func:`simulate_ascent`.

    Attributes
    ----------
    liftoff_mass_kg : float
        Mass at lift-off, kg.
    reference_area_m2 : float
        Drag reference area, m^2.
    pad_height_m : float
        Height of the centre of mass in world z at lift-off, m (above the world origin).
    site_altitude_m : float
        Height of the world origin above the WGS-84 ellipsoid, m.
    thrust_to_weight : float
        Thrust over lift-off weight (model gravity), dimensionless; > 1 to lift off.
    specific_impulse_s : float
        Effective specific impulse, s; sets the mass flow F / (Isp g0).
    burn_time_s : float
        Time of burnout, s; after it the vehicle coasts (attitude still along the velocity).
    drag_coefficient : float
        Axial drag coefficient at zero incidence, dimensionless.
    drag : bool
        Whether drag acts at all.
    pitch_kick_start_s, pitch_kick_duration_s : float
        When the pitch kick starts and how long it takes, s.
    pitch_kick_deg : float
        Tilt of the body from the vertical at the end of the kick, deg.
    azimuth_deg : float
        Launch azimuth, deg from north, clockwise (90 = east).
    gravity_m_s2 : float
        Constant gravity of the flat Earth, m/s^2; on both Earths the weight that
        ``thrust_to_weight`` refers to is the lift-off mass times it.
    earth : str
        ``round`` (the rotating WGS-84 Earth) or ``flat`` (module docstring).
    origin_latitude_deg, origin_longitude_deg : float
        Geodetic latitude and longitude of the world origin, deg; the pad is below it (round).
    """

    liftoff_mass_kg: float
    reference_area_m2: float
    pad_height_m: float = 0.0
    site_altitude_m: float = 0.0
    thrust_to_weight: float = 1.55
    specific_impulse_s: float = 240.0
    burn_time_s: float = 130.0
    drag_coefficient: float = 0.3
    drag: bool = True
    pitch_kick_start_s: float = 5.0
    pitch_kick_duration_s: float = 5.0
    pitch_kick_deg: float = 3.0
    azimuth_deg: float = 90.0
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2
    earth: str = "round"
    origin_latitude_deg: float = 0.0
    origin_longitude_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "liftoff_mass_kg",
            "specific_impulse_s",
            "gravity_m_s2",
            "pitch_kick_duration_s",
            "thrust_to_weight",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise AscentError(f"{name} must be finite and > 0 (got {value})")
        for name in (
            "reference_area_m2",
            "drag_coefficient",
            "burn_time_s",
            "pitch_kick_start_s",
            "pad_height_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise AscentError(f"{name} must be finite and >= 0 (got {value})")
        for name in ("site_altitude_m", "azimuth_deg", "origin_longitude_deg"):
            if not math.isfinite(getattr(self, name)):
                raise AscentError(f"{name} must be finite (got {getattr(self, name)})")
        if not -90.0 <= self.origin_latitude_deg <= 90.0:
            raise AscentError(
                f"origin_latitude_deg must be in [-90, 90] (got {self.origin_latitude_deg})"
            )
        if self.earth not in EARTH_MODELS:
            raise AscentError(
                f"earth must be one of {', '.join(EARTH_MODELS)} (got {self.earth!r})"
            )
        if self.thrust_to_weight <= 1.0:
            raise AscentError(
                f"thrust_to_weight must be > 1 to lift off (got {self.thrust_to_weight})"
            )
        if not 0.0 <= self.pitch_kick_deg < 90.0:
            raise AscentError(f"pitch_kick_deg must be in [0, 90) (got {self.pitch_kick_deg})")
        if self.mass_flow_kg_s * self.burn_time_s >= self.liftoff_mass_kg:
            raise AscentError(
                f"burn_time_s {self.burn_time_s:g} s burns more than the lift-off mass "
                f"at {self.mass_flow_kg_s:.0f} kg/s"
            )

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any], **overrides: Any) -> AscentProfile:
        """The profile of the vehicle described by the package's parameters.

        Lift-off mass is ``vehicle.mass_kg``; the reference area ``vehicle.reference_area_m2``, or
        pi R^2 when that is 0; the pad is below the origin (``origin.*``), and the centre of mass
        starts half the vehicle length above the ground (``ground_altitude_m``, a height above
        the ellipsoid like ``origin.altitude_m``); gravity is ``model.gravity_m_s2``.
        ``overrides`` set any other field (guidance, engine, drag, ``earth``).
        """
        area = float(parameters["vehicle.reference_area_m2"])
        if area <= 0.0:
            area = math.pi * float(parameters["vehicle.radius_m"]) ** 2
        fields: dict[str, Any] = {
            "liftoff_mass_kg": float(parameters["vehicle.mass_kg"]),
            "reference_area_m2": area,
            "pad_height_m": float(parameters["ground_altitude_m"])
            - float(parameters["origin.altitude_m"])
            + 0.5 * float(parameters["vehicle.length_m"]),
            "site_altitude_m": float(parameters["origin.altitude_m"]),
            "gravity_m_s2": float(parameters["model.gravity_m_s2"]),
            "origin_latitude_deg": float(parameters["origin.latitude_deg"]),
            "origin_longitude_deg": float(parameters["origin.longitude_deg"]),
        }
        fields.update(overrides)
        return cls(**fields)

    @property
    def thrust_n(self) -> float:
        """Thrust while burning, N."""
        return self.thrust_to_weight * self.liftoff_mass_kg * self.gravity_m_s2

    @property
    def mass_flow_kg_s(self) -> float:
        """Propellant mass flow while burning, kg/s."""
        return self.thrust_n / (self.specific_impulse_s * STANDARD_GRAVITY_M_S2)

    @property
    def downrange_unit(self) -> tuple[float, float]:
        """(east, north) components of the horizontal unit vector ``e`` of the azimuth."""
        azimuth = math.radians(self.azimuth_deg)
        # Exact zeros for the cardinal azimuths (in floating point cos(pi/2) is 6e-17, which
        # would put a 1e-13 m cross-range wobble into an eastward flight).
        east, north = math.sin(azimuth), math.cos(azimuth)
        return (0.0 if abs(east) < 1e-15 else east), (0.0 if abs(north) < 1e-15 else north)


@dataclass(frozen=True, eq=False)
class AscentTrajectory:
    """Sampled ascent in the ENU world frame (one row per sample).

    Attributes
    ----------
    time_s : numpy.ndarray, shape (N,)
        Time since lift-off, s.
    position_m, velocity_m_s : numpy.ndarray, shape (N, 3)
        Centre of mass and its velocity, world frame, m and m/s.
    orientation_xyzw : numpy.ndarray, shape (N, 4)
        Body attitude (x, y, z, w), body +x along the nose, zero roll.
    angular_velocity_rad_s : numpy.ndarray, shape (N, 3)
        Earth-relative angular velocity in the world frame, rad/s.
    mass_kg : numpy.ndarray, shape (N,)
        Mass, kg.
    pitch_rad, flight_path_angle_rad : numpy.ndarray, shape (N,)
        Body elevation theta and velocity elevation gamma above the local horizontal, in the
        guidance plane, rad.
    thrusting : numpy.ndarray of bool, shape (N,)
        Whether the engine burns at the sample.
    height_m : numpy.ndarray, shape (N,)
        Height of the centre of mass above the WGS-84 ellipsoid, m (flat: origin height + z).
    """

    time_s: FloatArray
    position_m: FloatArray
    velocity_m_s: FloatArray
    orientation_xyzw: FloatArray
    angular_velocity_rad_s: FloatArray
    mass_kg: FloatArray
    pitch_rad: FloatArray
    flight_path_angle_rad: FloatArray
    thrusting: npt.NDArray[np.bool_]
    height_m: FloatArray

    @property
    def speed_m_s(self) -> FloatArray:
        """Speed at each sample, m/s."""
        return np.asarray(np.linalg.norm(self.velocity_m_s, axis=1), dtype=np.float64)


def pitch_programme(t_s: float, profile: AscentProfile) -> tuple[float, float]:
    """Commanded body elevation and its rate: vertical, then the pitch kick.

    Returns
    -------
    (float, float)
        Elevation above the horizontal, rad, and its time derivative, rad/s.
    """
    kick = math.radians(profile.pitch_kick_deg)
    u = (t_s - profile.pitch_kick_start_s) / profile.pitch_kick_duration_s
    if u <= 0.0:
        return 0.5 * math.pi, 0.0
    if u >= 1.0:
        return 0.5 * math.pi - kick, 0.0
    # Smoothstep 3u^2 - 2u^3: the pitch rate starts and ends at zero.
    tilt = kick * u * u * (3.0 - 2.0 * u)
    tilt_rate = kick * 6.0 * u * (1.0 - u) / profile.pitch_kick_duration_s
    return 0.5 * math.pi - tilt, -tilt_rate


def azimuth_plane_attitude(
    downrange_unit: tuple[float, float], pitch_rad: FloatArray, pitch_rate_rad_s: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Attitude and angular velocity of a body whose axis turns in the plane of the azimuth.

    Parameters
    ----------
    downrange_unit : (float, float)
        ``e`` = (east, north) components of the unit downrange vector.
    pitch_rad, pitch_rate_rad_s : numpy.ndarray, shape (N,)
        The body axis's elevation above the origin's horizon along ``e`` (rad) and its rate
        (rad/s).

    Returns
    -------
    (numpy.ndarray (N, 4), numpy.ndarray (N, 3))
        Quaternions (x, y, z, w) of heading ``e``, that pitch and zero roll; angular velocity
        ``pitch' (e x up)``, world frame, rad/s, with ``e x up = (e_north, -e_east, 0)``.
    """
    e_east, e_north = downrange_unit
    count = pitch_rad.shape[0]
    heading = math.atan2(e_north, e_east)
    orientation = quaternion_from_heading_pitch(np.full(count, heading), pitch_rad)
    angular_velocity = np.column_stack(
        [pitch_rate_rad_s * e_north, -pitch_rate_rad_s * e_east, np.zeros(count)]
    )
    return orientation, angular_velocity


def rk4_step(rate: Any, t_s: float, state: tuple[float, ...], step_s: float, *context: Any) -> Any:
    """One classical RK4 step of ``rate(t, state, *context)[0]`` from ``state`` at ``t_s``."""

    def advance(base: tuple[float, ...], slope: tuple[float, ...], h: float) -> Any:
        return tuple(b + h * r for b, r in zip(base, slope, strict=True))

    k1 = rate(t_s, state, *context)[0]
    k2 = rate(t_s + 0.5 * step_s, advance(state, k1, 0.5 * step_s), *context)[0]
    k3 = rate(t_s + 0.5 * step_s, advance(state, k2, 0.5 * step_s), *context)[0]
    k4 = rate(t_s + step_s, advance(state, k3, step_s), *context)[0]
    return tuple(
        y + step_s / 6.0 * (a + 2.0 * b + 2.0 * c + d)
        for y, a, b, c, d in zip(state, k1, k2, k3, k4, strict=True)
    )


__all__ = [
    "EARTH_MODELS",
    "MIN_SPEED_M_S",
    "STANDARD_GRAVITY_M_S2",
    "AscentError",
    "AscentProfile",
    "AscentTrajectory",
    "azimuth_plane_attitude",
    "pitch_programme",
    "rk4_step",
]
