"""A flight termination: from the vehicle state at that instant to the forecast fall in the world.

:func:`forecast_termination` forecasts the nominal fall, the intact vehicle released in the
state, in the model's earth (`tumble_ros.forecast.release_fall`):

- **planar** (a flat Earth in still air): the planar initial conditions of :func:`initial_conditions`
  (the planar state of `planar_state`, alphadot0 = theta' - the model's own gamma'(0), X0 = 0,
  Z0 = z), integrated by the planar kernel and mapped back along the plane axis;
- **3-D** (the round Earth, or wind): the state as a one-member release, the true 3-D body axis
  of its attitude, its Earth-relative angular velocity, the plane normal ``n = e x up`` from
  `planar_state`'s ``e`` (where the reported angle of attack takes its sign from), integrated by
  the 3-D kernel in exact world ENU.

Either way: the impact point (world ENU and WGS-84), the fall time and mode, the fall path with
its predicted times and attitudes, and the classic vacuum IIP of the state.
:class:`TerminationForecaster` does the same while remembering the last usable plane axis across
terminations (the planar conventions' fallback for a vertical rise). The ensemble is added by
`tumble_ros.forecast.termination_ensemble.with_ensemble`, the audit record made by
`tumble_ros.forecast.termination_record`.

No ROS here. Stamps are float seconds of the ROS clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import (
    FloatArray,
    PlanarState,
    VehicleState,
    body_axis,
    planar_state,
    quaternion_from_axis,
    quaternion_from_heading_pitch,
)
from tumble_ros.forecast.release_fall import (
    Track,
    WorldFall,
    check_world_model,
    fall_from_planar_forecast,
    fall_from_release,
    vacuum_iip_of,
)
from tumble_ros.physics.fall import FallForecast, FallModel, InitialState
from tumble_ros.physics.iip import VacuumImpact
from tumble_ros.physics.release import Release

MIN_SPEED_M_S = 0.01
"""Speed floor of the initial conditions, m/s. Both models divide by U (the flight-path angle is
undefined at rest) and their integration slows without bound as U -> 0; a vehicle terminated at
the apex of a vertical rise is released at this speed instead, along its measured (or zero)
flight-path angle. The record says so (``speed_floor_applied``)."""

PATH_INTERVAL_S = 0.5
"""Largest time between two poses of the published fall path, s (cubic Hermite resampling of the
integrator's steps)."""

PATH_MAX_POSES = 2000
"""Most poses in a fall path; a long fall gets a coarser interval."""

_PLANE_SOURCES_TO_REMEMBER = ("velocity", "body_axis")
_UP = np.array([0.0, 0.0, 1.0])


def initial_conditions(planar: PlanarState, model: FallModel) -> tuple[InitialState, bool]:
    """The planar models' initial conditions of a vehicle state (the planar conventions).

    alpha0 is the planar angle of attack, U the speed (at least `MIN_SPEED_M_S`), gamma0 the
    flight-path angle, X0 = 0 (downrange is measured from the vehicle), Z0 = the world z, and
    alphadot0 = theta' - gamma'(0) with gamma'(0) the model's own rate of its flight-path angle at
    t = 0 (eq. 1b for the exact model, eq. 9b for the free-fall one), so that alphadot0 is
    d(alpha)/dt at t = 0 in both.

    Parameters
    ----------
    planar : PlanarState
        The plane of fall and the in-plane angles (`planar_state`).
    model : FallModel
        The model that will forecast the fall.

    Returns
    -------
    InitialState
        alpha0 (rad), alphadot0 (rad/s), U (m/s), gamma0 (rad), X0 (m), Z0 (m).
    bool
        Whether the speed was raised to `MIN_SPEED_M_S`.
    """
    speed = planar.speed_m_s
    floored = speed < MIN_SPEED_M_S
    if floored:
        speed = MIN_SPEED_M_S
    alpha0 = planar.angle_of_attack_rad
    gamma0 = planar.flight_path_angle_rad
    z0 = planar.altitude_m
    flight_path_rate = model.flight_path_rate(alpha0, speed, gamma0, z0)
    return (
        InitialState(
            alpha0_rad=alpha0,
            alphadot0_rad_s=planar.pitch_rate_rad_s - flight_path_rate,
            speed_m_s=speed,
            gamma0_rad=gamma0,
            x0_m=0.0,
            z0_m=z0,
        ),
        floored,
    )


def termination_release(state: VehicleState, planar: PlanarState) -> tuple[Release, bool]:
    """The one-member 3-D release of a vehicle state (world ENU, Earth-relative).

    Its position and velocity are the state's (the speed at least `MIN_SPEED_M_S`, along the
    flight-path angle in the plane of fall), its body axis the attitude's body +x, its angular
    velocity the state's, and its plane normal ``e x up`` with ``e`` `planar_state`'s axis.

    Returns
    -------
    Release
        One member, the mean wind.
    bool
        Whether the speed was raised to `MIN_SPEED_M_S`.
    """
    velocity = np.asarray(state.velocity_m_s, dtype=np.float64)
    floored = planar.speed_m_s < MIN_SPEED_M_S
    if floored:
        gamma = planar.flight_path_angle_rad
        velocity = MIN_SPEED_M_S * (math.cos(gamma) * planar.plane_axis + math.sin(gamma) * _UP)
    release = Release.one(
        state.position_m,
        velocity,
        body_axis(state.orientation_xyzw),
        state.angular_velocity_rad_s,
        np.cross(planar.plane_axis, _UP),
    )
    return release, floored


@dataclass(frozen=True)
class GeodeticPoint:
    """A WGS-84 position: latitude and longitude (deg), height above the ellipsoid (m)."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float


@dataclass(frozen=True, eq=False)
class FallPath:
    """The nominal fall in the world frame.

    Attributes
    ----------
    start_s : float
        The termination instant, s.
    elapsed_s : numpy.ndarray, shape (n,)
        Time of each point since the termination, s (from 0 to the fall time).
    positions_m : numpy.ndarray, shape (n, 3)
        Centre of mass, world frame (exact ENU of the origin on the round Earth), m.
    orientations_xyzw : numpy.ndarray, shape (n, 4)
        Attitude of the tumbling body: its body axis, zero roll; unit quaternions (x, y, z, w).
    """

    start_s: float
    elapsed_s: FloatArray
    positions_m: FloatArray
    orientations_xyzw: FloatArray

    @property
    def stamps_s(self) -> FloatArray:
        """Predicted time of each point, s (ROS clock)."""
        return np.asarray(self.start_s + self.elapsed_s)


@dataclass(frozen=True, eq=False)
class TerminationForecast:
    """The forecast fall of a terminated vehicle, in the world.

    Attributes
    ----------
    stamp_s : float
        The termination instant, s.
    vehicle_state : VehicleState
        The state at that instant (world frame).
    planar : PlanarState
        Its plane of fall and in-plane angles.
    initial_state : InitialState
        The planar initial conditions of the state (the record's): on the 3-D route alphadot0 is
        theta' minus the 3-D model's own gamma'(0).
    speed_floor_applied : bool
        Whether the speed was raised to `MIN_SPEED_M_S`.
    fall : WorldFall
        The nominal fall in the world (`tumble_ros.forecast.release_fall`).
    impact_point_m : numpy.ndarray, shape (3,), or None
        Nominal impact point, world frame (exact ENU of the origin), m.
    impact_stamp_s : float or None
        Predicted time of the impact, s.
    impact_geodetic : GeodeticPoint or None
        The impact point in WGS-84 (the ground's height).
    impact_attitude_xyzw : numpy.ndarray, shape (4,), or None
        Attitude of the body at the impact, unit quaternion.
    impact_points_m : numpy.ndarray, shape (n, 3)
        Impact points, m: the nominal first, then the ensemble members that landed
        (`with_ensemble`); (0, 3) without a nominal impact.
    impact_covariance_m2 : numpy.ndarray, shape (3, 3), or None
        Covariance of the impact points (world ENU), m^2; None when unknown (fewer than two).
    iip : VacuumImpact
        The classic vacuum IIP of the state (status ``impact`` or why not).
    release_height_m : float
        The state's height above the WGS-84 ellipsoid, m (flat: ``origin.altitude_m + z``).
    ensemble_size : int
        Members forecast, the nominal included (1: the nominal only).
    members_failed : int
        Members whose integration failed.
    members_without_impact : int
        Members that did not land (failed, or no impact within ``model.max_fall_time_s``).
    impact_spread : dict or None
        The scatter of the impact points (`EnsembleImpacts.spread_m`): ``members_landed``,
        ``sigma_east_m``, ``sigma_north_m`` (1-sigma, m) and ``max_radius_m`` (largest distance
        from their median, m); None without an ensemble.
    fall_modes : dict or None
        Members per fall mode among those that landed, e.g. ``{"OM": 40, "RM": 216}``; None
        without an impact.
    ensemble_solve_time_s : float or None
        Wall time of sampling and integrating the ensemble, s; None without one.
    """

    stamp_s: float
    vehicle_state: VehicleState
    planar: PlanarState
    initial_state: InitialState
    speed_floor_applied: bool
    fall: WorldFall
    impact_point_m: FloatArray | None
    impact_stamp_s: float | None
    impact_geodetic: GeodeticPoint | None
    impact_attitude_xyzw: FloatArray | None
    impact_points_m: FloatArray
    impact_covariance_m2: FloatArray | None
    iip: VacuumImpact
    release_height_m: float
    ensemble_size: int = 1
    members_failed: int = 0
    members_without_impact: int = 0
    impact_spread: Mapping[str, float] | None = None
    fall_modes: Mapping[str, int] | None = None
    ensemble_solve_time_s: float | None = None

    @property
    def forecast(self) -> FallForecast:
        """The nominal fall's summary (status, downrange, fall time, mode, angles, steps)."""
        return self.fall.forecast

    @property
    def earth(self) -> str:
        """``round`` or ``flat``."""
        return self.fall.earth

    @cached_property
    def path(self) -> FallPath | None:
        """The recorded fall as world points, resampled (cubic Hermite) for display."""
        recorded = self.fall.track(0.0)
        if recorded is None:
            return None
        duration = float(recorded.t_s[-1])
        # A fast tumble or a small model.max_step_s takes thousands of steps: they are dense
        # already, and resampling would keep every one. Either way, thin evenly to the cap (the
        # release and the impact kept): the message, and building it, stay bounded.
        fine = recorded
        if recorded.t_s.size < PATH_MAX_POSES:
            track = self.fall.track(max(PATH_INTERVAL_S, duration / PATH_MAX_POSES))
            fine = recorded if track is None else track
        keep = np.unique(np.linspace(0, fine.t_s.size - 1, PATH_MAX_POSES).round().astype(np.intp))
        return FallPath(
            start_s=self.stamp_s,
            elapsed_s=np.asarray(fine.t_s[keep], dtype=np.float64),
            positions_m=np.asarray(fine.position_enu_m[keep], dtype=np.float64),
            orientations_xyzw=self._attitudes(fine, keep),
        )

    def _attitudes(self, track: Track, rows: np.ndarray) -> FloatArray:
        """Attitudes of the track's rows: in the plane of fall (heading, pitch theta) on the
        planar route, else the 3-D body axis with zero roll."""
        if self.fall.uses_3d:
            return quaternion_from_axis(track.body_axis_enu[rows])
        return np.asarray(
            quaternion_from_heading_pitch(self.planar.heading_rad, track.attitude_rad[rows])
        )


def _height_m(model: FallModel, position_enu_m: FloatArray) -> float:
    frame = model.frame
    _, _, height = frame.geodetic(frame.points(np.asarray(position_enu_m)[None, :]))
    return float(height[0])


def _check_origin(origin: GeodeticOrigin | None, model: FallModel) -> None:
    if origin is None:
        return
    settings = model.settings
    given = (origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
    own = (settings.latitude_deg, settings.longitude_deg, settings.origin_altitude_m)
    if given != own:
        raise ValueError(
            f"the origin {given} is not the fall model's {own}: build both from the same "
            "origin.* parameters"
        )


def forecast_termination(
    state: VehicleState,
    model: FallModel,
    origin: GeodeticOrigin | None = None,
    previous_axis: FloatArray | None = None,
    record_path: bool = True,
) -> TerminationForecast:
    """Forecast the fall of a vehicle terminated in a given state.

    Parameters
    ----------
    state : VehicleState
        The state at the termination instant (world frame); its stamp is the instant.
    model : FallModel
        The fall model (body, aerodynamics, settings, earth, wind); its settings hold the
        origin's latitude, longitude and height.
    origin : GeodeticOrigin, optional
        The world frame's origin, when the caller holds it: it must be the model's
        (``ModelSettings`` latitude, longitude and height, from the same ``origin.*``
        parameters), which places the impact in WGS-84.
    previous_axis : numpy.ndarray, shape (3,), optional
        The plane axis of an earlier termination, for a vertical rise with a vertical body axis.
    record_path : bool, optional
        Record the trajectory: the fall path (mapped to the world on first use of
        ``result.path``) and the observed period need it; without it only the impact is
        computed, a little faster.

    Returns
    -------
    TerminationForecast
        The forecast in the world.

    Raises
    ------
    StateError
        If the state is not usable (non-finite, zero quaternion).
    ValueError
        If the model cannot forecast in its earth (`check_world_model`), or ``origin`` is not
        the model's.
    """
    _check_origin(origin, model)
    planar = planar_state(state, previous_axis)
    initial, floored = initial_conditions(planar, model)
    if model.uses_3d:
        check_world_model(model)
        release, floored = termination_release(state, planar)
        rate = float(model.path_rates(release)[0])
        initial = InitialState(
            initial.alpha0_rad,
            planar.pitch_rate_rad_s - rate,
            initial.speed_m_s,
            initial.gamma0_rad,
            0.0,
            initial.z0_m,
        )
        fall = fall_from_release(model, release, planar.plane_axis, record=record_path)
    else:
        forecast = model.forecast(initial, record=record_path)
        fall = fall_from_planar_forecast(model, forecast, 0.0, state.position_m, planar.plane_axis)
    impact_point = fall.impact_enu_m
    impact_stamp: float | None = None
    geodetic: GeodeticPoint | None = None
    summary = fall.forecast
    if impact_point is not None and summary.fall_time_s is not None:
        impact_stamp = state.stamp_s + summary.fall_time_s
        assert fall.impact_lat_deg is not None and fall.impact_lon_deg is not None
        geodetic = GeodeticPoint(
            fall.impact_lat_deg, fall.impact_lon_deg, model.settings.ground_altitude_m
        )
    impact_points = impact_point[np.newaxis, :] if impact_point is not None else np.zeros((0, 3))
    failed = 1 if summary.status == "failed" else 0
    result = TerminationForecast(
        stamp_s=state.stamp_s,
        vehicle_state=state,
        planar=planar,
        initial_state=initial,
        speed_floor_applied=floored,
        fall=fall,
        impact_point_m=impact_point,
        impact_stamp_s=impact_stamp,
        impact_geodetic=geodetic,
        impact_attitude_xyzw=None,
        impact_points_m=impact_points,
        impact_covariance_m2=None,
        iip=vacuum_iip_of(model, state.position_m, state.velocity_m_s),
        release_height_m=_height_m(model, state.position_m),
        ensemble_size=1,
        members_failed=failed,
        members_without_impact=0 if impact_point is not None else 1,
        fall_modes={summary.mode: 1} if impact_point is not None else None,
    )
    recorded = fall.track(0.0)
    if impact_point is None or recorded is None:
        return result
    last = np.array([recorded.t_s.size - 1])
    return replace(result, impact_attitude_xyzw=result._attitudes(recorded, last)[0])


class TerminationForecaster:
    """Forecasts terminations one after another, remembering the last usable plane axis.

    The plane of fall comes from the horizontal velocity, else from the horizontal body axis,
    else from "the last usable e": the axis of the latest termination whose plane came from the
    velocity or the body axis. Not thread-safe: one worker calls it.
    """

    def __init__(self) -> None:
        self.previous_axis: FloatArray | None = None

    def forecast(
        self,
        state: VehicleState,
        model: FallModel,
        origin: GeodeticOrigin | None = None,
        record_path: bool = True,
    ) -> TerminationForecast:
        """`forecast_termination` with the remembered plane axis; updates it."""
        result = forecast_termination(state, model, origin, self.previous_axis, record_path)
        if result.planar.plane_source in _PLANE_SOURCES_TO_REMEMBER:
            self.previous_axis = np.array(result.planar.plane_axis)
        return result
