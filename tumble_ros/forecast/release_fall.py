"""One body's fall in the world, in the configured earth model: the nominal of a forecast.

Two routes, as for an ensemble (`tumble_ros.forecast.world_fall`):

- **planar** (a flat Earth in still air): planar initial conditions integrated by the planar
  kernel (`FallModel.forecast`), mapped to the world along the plane axis ``e``: the release
  point plus (X - X0) e horizontally, z = Z;
- **3-D** (the round Earth, or wind): a one-member release (`tumble_ros.physics.Release`)
  integrated by the 3-D kernel (`FallModel.forecast_release`), in exact world ENU of the origin.

Either way the result (`WorldFall`) holds the fall's summary as a
`~tumble_ros.physics.fall.FallForecast` (the command line's JSON, the node's one-line summary
and the audit record read it), where ``impact_x_m`` is X0 plus the downrange from below the
release point (round: along the WGS-84 geodesic) and ``apex_z_m`` the apex's height above the
origin's; the impact in world ENU and WGS-84; and the track of the fall in the world.

`fall_from_planar` is the command line's fall (``--x0-m`` along ``--azimuth-deg``, issue 11's
release); `fall_from_release` a termination's. `vacuum_iip_of` is the classic vacuum IIP of a
state in the model's earth. No ROS here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..physics import FallForecast, FallModel, InitialState, Release, ReleaseForecast, layout
from ..physics.iip import VacuumImpact, vacuum_iip
from ..physics.release import release_from_planar
from .planar_state import (
    FloatArray,
    VehicleState,
    quaternion_from_axis,
    quaternion_from_heading_pitch,
)

_UP = np.array([0.0, 0.0, 1.0])


def check_world_model(model: FallModel) -> None:
    """Refuse a model the world forecast cannot run, with a one-line ValueError.

    The 3-D model (``model.uses_3d``) needs a mirror-symmetric body (`FallModel.check_3d`:
    no wake ``signed``, a symmetric aero table), and is the exact model: the free-fall model is
    the paper's flat-Earth, still-air approximation, so it takes no wind.
    """
    if not model.uses_3d:
        return
    if model.settings.kind == "free_fall":
        raise ValueError(
            "model.kind: free_fall is the paper's flat-Earth, still-air model and takes no wind "
            "(wind.profile_csv, ensemble.wind_sigma_m_s): use the exact model"
        )
    model.check_3d()


@dataclass(frozen=True, eq=False)
class Track:
    """A fall's path in the world: one row per sample (world ENU of the origin).

    Attributes
    ----------
    t_s : (n,)
        Time since release, s.
    position_enu_m : (n, 3)
        Centre of mass, m.
    body_axis_enu : (n, 3)
        Unit body axis (nose).
    downrange_m : (n,)
        X0 plus the distance along the release's plane axis ``e`` from the release point, m.
    height_m : (n,)
        Height above the origin's height, m (the planar Z; round: ellipsoidal height minus
        ``origin.altitude_m``).
    velocity_enu_m_s : (n, 3)
        Earth-relative velocity, m/s.
    alpha_rad, attitude_rad : (n,)
        Continuous angle of attack (air-relative) and pitch attitude, rad.
    """

    t_s: FloatArray
    position_enu_m: FloatArray
    body_axis_enu: FloatArray
    downrange_m: FloatArray
    height_m: FloatArray
    velocity_enu_m_s: FloatArray
    alpha_rad: FloatArray
    attitude_rad: FloatArray


@dataclass(frozen=True, eq=False)
class WorldFall:
    """One fall in the world (module docstring).

    Attributes
    ----------
    earth : {'round', 'flat'}
        The earth model.
    uses_3d : bool
        Integrated by the 3-D kernel (else the planar one).
    forecast : FallForecast
        The summary: status, impact downrange ``impact_x_m`` (X0 plus the downrange), fall
        time, mode, angles, steps; its planar ``trajectory`` on the planar route.
    x0_m : float
        X0 of the release, m (0 for a termination).
    release_enu_m : (3,)
        The release point, world ENU, m.
    plane_axis : (3,)
        The release's horizontal plane axis ``e`` (world ENU axes).
    impact_enu_m : (3,) or None
        The impact point, world ENU, m.
    impact_lat_deg, impact_lon_deg : float or None
        Its geodetic latitude and longitude, deg.
    downrange_m : float or None
        From below the release point to the impact, m: along the plane axis on the planar route
        (signed), else the ground distance (round: WGS-84 geodesic), negative when the impact
        lies behind the release point along ``e``.
    release_forecast : ReleaseForecast or None
        The 3-D kernel's result, with its trajectory (3-D route only).
    """

    earth: str
    uses_3d: bool
    forecast: FallForecast
    x0_m: float
    release_enu_m: FloatArray
    plane_axis: FloatArray
    impact_enu_m: FloatArray | None
    impact_lat_deg: float | None
    impact_lon_deg: float | None
    downrange_m: float | None
    origin_altitude_m: float
    release_forecast: ReleaseForecast | None = field(default=None, repr=False)

    def track(self, max_interval_s: float) -> Track | None:
        """The recorded fall resampled (cubic Hermite) so that no two samples are more than
        ``max_interval_s`` apart; None when it was not recorded."""
        if self.release_forecast is not None:
            trajectory_3d = self.release_forecast.trajectory
            if trajectory_3d is None or trajectory_3d.t_s.size == 0:
                return None
            fine_3d = trajectory_3d.resampled(max_interval_s)
            along = (fine_3d.position_enu_m - self.release_enu_m) @ self.plane_axis
            return Track(
                t_s=fine_3d.t_s,
                position_enu_m=fine_3d.position_enu_m,
                body_axis_enu=fine_3d.body_axis_enu,
                downrange_m=self.x0_m + along,
                height_m=fine_3d.height_m - self.origin_altitude_m,
                velocity_enu_m_s=fine_3d.velocity_enu_m_s,
                alpha_rad=fine_3d.alpha_rad,
                attitude_rad=fine_3d.attitude_rad,
            )
        trajectory = self.forecast.trajectory
        if trajectory is None or trajectory.t_s.size == 0:
            return None
        fine = trajectory.resampled(max_interval_s)
        e = self.plane_axis
        position = self.release_enu_m + (fine.x_m - self.x0_m)[:, None] * e
        position[:, 2] = fine.z_m
        theta = fine.attitude_rad[:, None]
        return Track(
            t_s=fine.t_s,
            position_enu_m=position,
            body_axis_enu=np.cos(theta) * e + np.sin(theta) * _UP,
            downrange_m=fine.x_m,
            height_m=fine.z_m,
            velocity_enu_m_s=fine.vx_m_s[:, None] * e + fine.vz_m_s[:, None] * _UP,
            alpha_rad=fine.alpha_rad,
            attitude_rad=fine.attitude_rad,
        )


def _summary(
    model: FallModel, fall: ReleaseForecast, x0_m: float, downrange_m: float | None
) -> FallForecast:
    """A 3-D fall's result in the terms of a planar forecast (module docstring); a release
    below the ground is status ``below_ground``, as the planar model says it."""
    status, reason = fall.status, fall.reason
    if status == "failed" and reason == layout.REASON_TEXT[layout.REASON_BELOW_GROUND]:
        status = "below_ground"
        reason = (  # heights above the ellipsoid
            f"initial height {fall.apex_height_m:.1f} m is below the ground "
            f"({model.settings.ground_altitude_m:.1f} m)"
        )
    return FallForecast(
        status=status,
        reason=reason,
        model=fall.model,
        root=None,
        wake=fall.wake,
        impact_x_m=None if downrange_m is None else x0_m + downrange_m,
        fall_time_s=fall.fall_time_s,
        end_time_s=fall.end_time_s,
        impact_speed_m_s=fall.impact_speed_m_s,
        apex_z_m=fall.apex_height_m - model.settings.origin_altitude_m,
        mode=fall.mode,
        period_s=fall.period_s,
        alpha_min_deg=fall.alpha_min_deg,
        alpha_max_deg=fall.alpha_max_deg,
        attitude_min_deg=fall.attitude_min_deg,
        attitude_max_deg=fall.attitude_max_deg,
        steps=fall.steps,
        solve_time_s=fall.solve_time_s,
        trajectory=None,
    )


def _geodetic(model: FallModel, point_enu_m: FloatArray) -> tuple[float, float]:
    frame = model.frame
    latitude, longitude, _ = frame.geodetic(frame.points(point_enu_m[None, :]))
    return float(latitude[0]), float(longitude[0])


def fall_from_release(
    model: FallModel,
    release: Release,
    plane_axis: FloatArray,
    x0_m: float = 0.0,
    params: np.ndarray | None = None,
    record: bool = True,
) -> WorldFall:
    """The 3-D fall of a one-member release (the model must use the 3-D kernel's physics).

    Parameters
    ----------
    model : FallModel
        The fall model (`check_world_model` passes for it).
    release : Release
        One member, world ENU of the origin, Earth-relative.
    plane_axis : numpy.ndarray, shape (3,)
        The release's horizontal plane axis ``e`` (world ENU axes): the direction downrange is
        signed along and the track's ``downrange_m`` measured along.
    x0_m : float
        X0 of the release, m (reported as ``impact_x_m = x0_m + downrange_m``).
    params : numpy.ndarray, shape (1, N_PARAMS), optional
        The member's parameters; the nominal body's when None.
    record : bool
        Record the trajectory (the track and the observed period need it).
    """
    fall = model.forecast_release(release, params, record=record)
    release_point = release.position_enu_m[0]
    downrange = None
    if fall.impact_enu_m is not None and fall.downrange_m is not None:
        along = float((fall.impact_enu_m - release_point) @ plane_axis)
        downrange = -fall.downrange_m if along < 0.0 else fall.downrange_m
    return WorldFall(
        earth=model.settings.earth,
        uses_3d=True,
        forecast=_summary(model, fall, x0_m, downrange),
        x0_m=float(x0_m),
        release_enu_m=release_point.copy(),
        plane_axis=np.asarray(plane_axis, dtype=np.float64),
        impact_enu_m=None if fall.impact_enu_m is None else np.array(fall.impact_enu_m),
        impact_lat_deg=fall.impact_lat_deg,
        impact_lon_deg=fall.impact_lon_deg,
        downrange_m=downrange,
        origin_altitude_m=model.settings.origin_altitude_m,
        release_forecast=fall,
    )


def fall_from_planar_forecast(
    model: FallModel,
    forecast: FallForecast,
    x0_m: float,
    release_enu_m: FloatArray,
    plane_axis: FloatArray,
) -> WorldFall:
    """A planar forecast placed in the world: release point plus (X - X0) e, at the flat
    ground's world z (``ground_altitude_m - origin.altitude_m``)."""
    impact = None
    latitude = longitude = downrange = None
    if forecast.impact and forecast.impact_x_m is not None:
        downrange = forecast.impact_x_m - x0_m
        impact = np.asarray(release_enu_m, dtype=np.float64) + downrange * plane_axis
        impact[2] = model.settings.ground_z_m
        latitude, longitude = _geodetic(model, impact)
    return WorldFall(
        earth=model.settings.earth,
        uses_3d=False,
        forecast=forecast,
        x0_m=float(x0_m),
        release_enu_m=np.asarray(release_enu_m, dtype=np.float64),
        plane_axis=np.asarray(plane_axis, dtype=np.float64),
        impact_enu_m=impact,
        impact_lat_deg=latitude,
        impact_lon_deg=longitude,
        downrange_m=downrange,
        origin_altitude_m=model.settings.origin_altitude_m,
    )


def fall_from_planar(
    model: FallModel, state: InitialState, azimuth_deg: float = 90.0, record: bool = True
) -> WorldFall:
    """The command line's fall: planar initial conditions released along an azimuth.

    The release point is X0 along the azimuth (deg clockwise from true north) from the origin
    (round: the WGS-84 geodesic), Z0 above the origin's height; the velocity Earth-relative in
    the local ENU frame there (`tumble_ros.physics.release.release_from_planar`). On the planar
    route the forecast is `FallModel.forecast` of ``state`` itself, exactly.

    Raises
    ------
    ValueError
        From `check_world_model`, or a non-finite azimuth.
    """
    if not math.isfinite(azimuth_deg):
        raise ValueError(f"--azimuth-deg: must be finite (got {azimuth_deg})")
    check_world_model(model)
    azimuth = math.radians(azimuth_deg)
    if not model.uses_3d:
        axis = np.array([math.sin(azimuth), math.cos(azimuth), 0.0])
        release_point = np.array([state.x0_m * axis[0], state.x0_m * axis[1], state.z0_m])
        forecast = model.forecast(state, record=record)
        return fall_from_planar_forecast(model, forecast, state.x0_m, release_point, axis)
    release = release_from_planar(state, azimuth_deg, model)
    # the plane axis at the release point: the horizontal part of its velocity direction
    normal = release.plane_normal_enu[0]
    axis = np.cross(_local_up(model, release.position_enu_m[0]), normal)
    return fall_from_release(model, release, axis / np.linalg.norm(axis), state.x0_m, None, record)


def planar_release_state(
    model: FallModel, state: InitialState, azimuth_deg: float = 90.0, stamp_s: float = 0.0
) -> VehicleState:
    """The vehicle state of planar initial conditions released along an azimuth: the state a
    termination there would see, around which the command line draws its ensemble.

    3-D route: the release of `tumble_ros.physics.release.release_from_planar` (its body axis
    with zero roll). Planar route: at X0 along the azimuth, Z0 up, ``e = (sin A, cos A, 0)``,
    velocity ``U (cos gamma0 e + sin gamma0 up)``, body axis at theta0 = gamma0 + alpha0 in the
    plane, angular velocity ``theta' (e x up)`` with ``theta' = alphadot0 +`` the model's own
    flight-path-angle rate (`FallModel.flight_path_rate`: the free-fall model's is its own).
    """
    if model.uses_3d:
        release = release_from_planar(state, azimuth_deg, model)
        return VehicleState(
            stamp_s=stamp_s,
            position_m=release.position_enu_m[0],
            velocity_m_s=release.velocity_enu_m_s[0],
            orientation_xyzw=quaternion_from_axis(release.body_axis_enu)[0],
            angular_velocity_rad_s=release.angular_velocity_enu_rad_s[0],
        )
    azimuth = math.radians(azimuth_deg)
    e = np.array([math.sin(azimuth), math.cos(azimuth), 0.0])
    gamma = state.gamma0_rad
    theta_rate = state.alphadot0_rad_s + model.flight_path_rate(
        state.alpha0_rad, state.speed_m_s, gamma, state.z0_m
    )
    return VehicleState(
        stamp_s=stamp_s,
        position_m=np.array([state.x0_m * e[0], state.x0_m * e[1], state.z0_m]),
        velocity_m_s=state.speed_m_s * (math.cos(gamma) * e + math.sin(gamma) * _UP),
        orientation_xyzw=quaternion_from_heading_pitch(
            math.atan2(e[1], e[0]), gamma + state.alpha0_rad
        ),
        angular_velocity_rad_s=theta_rate * np.cross(e, _UP),
    )


def _local_up(model: FallModel, point_enu_m: FloatArray) -> FloatArray:
    """The ellipsoid normal at a world point, world ENU axes (flat: +z)."""
    frame = model.frame
    return np.asarray(frame.enu_vectors(frame.up(frame.points(point_enu_m[None, :])))[0])


def vacuum_iip_of(
    model: FallModel, position_enu_m: FloatArray, velocity_enu_m_s: FloatArray
) -> VacuumImpact:
    """The classic vacuum IIP of a state (world ENU of the origin, Earth-relative velocity) in
    the model's earth: the Kepler conic over the rotating WGS-84 Earth, or the parabola under
    ``model.gravity_m_s2`` on the flat one (`tumble_ros.physics.iip.vacuum_iip`)."""
    settings = model.settings
    return vacuum_iip(
        position_enu_m,
        velocity_enu_m_s,
        origin_latitude_deg=settings.latitude_deg,
        origin_longitude_deg=settings.longitude_deg,
        origin_altitude_m=settings.origin_altitude_m,
        ground_altitude_m=settings.ground_altitude_m,
        earth=settings.earth,
        gravity_m_s2=settings.gravity_m_s2 if settings.gravity_m_s2 > 0.0 else 9.80665,
    )


def iip_json(iip: VacuumImpact) -> dict[str, float] | None:
    """The ``iip`` object of the command line's JSON and the audit record: ``lat_deg``,
    ``lon_deg``, ``flight_time_s`` of the vacuum IIP, or None without an impact."""
    if not iip.is_impact:
        return None
    return {
        "lat_deg": iip.latitude_deg,
        "lon_deg": iip.longitude_deg,
        "flight_time_s": iip.flight_time_s,
    }
