"""A flight termination: from the vehicle state at that instant to the forecast fall in the world.

:func:`initial_conditions` applies the interface contract's conventions (the planar state of
`planar_state`, alphadot0 = theta' - the model's own gamma'(0), X0 = 0, Z0 = z);
:func:`forecast_termination` runs the physics core on them and maps the result back to the world
frame and WGS-84: the impact point, the fall path with its times and tumbling attitudes.
:class:`TerminationForecaster` does the same while remembering the last usable plane axis across
terminations (the contract's fallback for a vertical rise).

The rest of the module is what the node needs around a forecast and can be tested without ROS:
the audit record of a termination (:func:`termination_record`, :func:`parameters_hash`) and the
queue that hands terminations to the forecasting worker, coalescing the ones that pile up while a
forecast runs (:class:`PendingTerminations`).

:func:`with_ensemble` adds the dispersed debris ensemble (:mod:`tumble_ros.forecast.ensemble`)
around the same state to a nominal forecast: every member's impact point (nominal first), their
covariance, spread and fall modes. It runs after the nominal, so that the nominal impact point can
go out before the ensemble is integrated.

No ROS here. Stamps are float seconds of the ROS clock.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, Literal

import numpy as np

from tumble_ros.forecast.ensemble import Dispersions, forecast_ensemble
from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic
from tumble_ros.forecast.planar_state import (
    FloatArray,
    PlanarState,
    VehicleState,
    planar_attitude_to_quaternion,
    planar_state,
    planar_to_world,
)
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.physics.fall import FallForecast, FallModel, InitialState

TerminationSource = Literal["topic", "stamped", "service"]
RecordStatus = Literal[
    "ok", "stale_state", "no_state", "coalesced", "no_impact", "error", "inactive", "unconfigured"
]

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


# --------------------------------------------------------------------------------------------
# From the state to the forecast
# --------------------------------------------------------------------------------------------


def initial_conditions(planar: PlanarState, model: FallModel) -> tuple[InitialState, bool]:
    """The planar models' initial conditions of a vehicle state (INTERFACE conventions).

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
        Centre of mass, world frame, m.
    orientations_xyzw : numpy.ndarray, shape (n, 4)
        Attitude of the body tumbling in the plane of fall, unit quaternions (x, y, z, w).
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
    """The forecast fall of a terminated vehicle, in the planar model and in the world.

    Attributes
    ----------
    stamp_s : float
        The termination instant, s.
    vehicle_state : VehicleState
        The state at that instant (world frame).
    planar : PlanarState
        Its plane of fall and in-plane angles.
    initial_state : InitialState
        The model's initial conditions.
    speed_floor_applied : bool
        Whether the speed was raised to `MIN_SPEED_M_S`.
    forecast : FallForecast
        The physics core's result (impact downrange, fall time, mode, trajectory).
    impact_point_m : numpy.ndarray, shape (3,), or None
        Nominal impact point, world frame, m: the vehicle position + X e, z = ground level.
    impact_stamp_s : float or None
        Predicted time of the impact, s.
    impact_geodetic : GeodeticPoint or None
        The impact point in WGS-84.
    impact_attitude_xyzw : numpy.ndarray, shape (4,), or None
        Attitude of the body at the impact, unit quaternion.
    impact_points_m : numpy.ndarray, shape (n, 3)
        Impact points, m: the nominal first, then the ensemble members that landed
        (`with_ensemble`); (0, 3) without a nominal impact.
    impact_covariance_m2 : numpy.ndarray, shape (3, 3), or None
        Covariance of the impact points (world ENU), m^2; None when unknown (fewer than two).
    path : FallPath or None
        The nominal fall, or None when it was not recorded; computed on first use (after the
        impact point has gone out).
    ensemble_size : int
        Members forecast, the nominal included (1: the nominal only).
    members_failed : int
        Members whose integration failed.
    impact_spread : dict or None
        The scatter of the impact points: ``members_landed``, ``sigma_east_m``,
        ``sigma_north_m`` (1-sigma, m) and ``max_radius_m`` (largest distance from their
        median, m); None without an ensemble.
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
    forecast: FallForecast
    impact_point_m: FloatArray | None
    impact_stamp_s: float | None
    impact_geodetic: GeodeticPoint | None
    impact_attitude_xyzw: FloatArray | None
    impact_points_m: FloatArray
    impact_covariance_m2: FloatArray | None
    ensemble_size: int = 1
    members_failed: int = 0
    impact_spread: Mapping[str, float] | None = None
    fall_modes: Mapping[str, int] | None = None
    ensemble_solve_time_s: float | None = None

    @cached_property
    def path(self) -> FallPath | None:
        """The recorded trajectory as world points, resampled (cubic Hermite) for display."""
        trajectory = self.forecast.trajectory
        if trajectory is None or trajectory.t_s.size == 0:
            return None
        duration = float(trajectory.t_s[-1])
        # A fast tumble or a small model.max_step_s takes thousands of steps: they are dense
        # already, and resampled() would keep every one. Either way, thin evenly to the cap (the
        # release and the impact kept): the message, and building it, stay bounded.
        fine = trajectory
        if trajectory.t_s.size < PATH_MAX_POSES:
            fine = trajectory.resampled(max(PATH_INTERVAL_S, duration / PATH_MAX_POSES))
        keep = np.unique(np.linspace(0, fine.t_s.size - 1, PATH_MAX_POSES).round().astype(np.intp))
        return FallPath(
            start_s=self.stamp_s,
            elapsed_s=np.asarray(fine.t_s[keep], dtype=np.float64),
            positions_m=np.asarray(planar_to_world(self.planar, fine.x_m[keep], fine.z_m[keep])),
            orientations_xyzw=np.asarray(
                planar_attitude_to_quaternion(self.planar, fine.attitude_rad[keep])
            ),
        )


def forecast_termination(
    state: VehicleState,
    model: FallModel,
    origin: GeodeticOrigin,
    previous_axis: FloatArray | None = None,
    record_path: bool = True,
) -> TerminationForecast:
    """Forecast the fall of a vehicle terminated in a given state.

    Parameters
    ----------
    state : VehicleState
        The state at the termination instant (world frame); its stamp is the instant.
    model : FallModel
        The fall model (body, aerodynamics, settings, ground level).
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.
    previous_axis : numpy.ndarray, shape (3,), optional
        The plane axis of an earlier termination, for a vertical rise with a vertical body axis.
    record_path : bool, optional
        Record the trajectory: the fall path (mapped to the world on first use of
        ``result.path``) and the observed period need it; without it only the impact is
        computed, a little faster.

    Returns
    -------
    TerminationForecast
        The forecast, in the plane and in the world.

    Raises
    ------
    StateError
        If the state is not usable (non-finite, zero quaternion).
    """
    planar = planar_state(state, previous_axis)
    initial, floored = initial_conditions(planar, model)
    forecast = model.forecast(initial, record=record_path)
    impact_point: FloatArray | None = None
    impact_stamp: float | None = None
    geodetic: GeodeticPoint | None = None
    if forecast.impact and forecast.impact_x_m is not None and forecast.fall_time_s is not None:
        ground = model.settings.ground_altitude_m
        impact_point = np.asarray(planar_to_world(planar, forecast.impact_x_m, ground))
        impact_stamp = state.stamp_s + forecast.fall_time_s
        latitude, longitude, altitude = enu_to_geodetic(
            impact_point[0], impact_point[1], impact_point[2], origin
        )
        geodetic = GeodeticPoint(float(latitude), float(longitude), float(altitude))
    impact_attitude: FloatArray | None = None
    trajectory = forecast.trajectory
    if impact_point is not None and trajectory is not None and trajectory.t_s.size > 0:
        impact_attitude = np.asarray(
            planar_attitude_to_quaternion(planar, float(trajectory.attitude_rad[-1]))
        )
    impact_points = impact_point[np.newaxis, :] if impact_point is not None else np.zeros((0, 3))
    fall_modes = {forecast.mode: 1} if impact_point is not None else None
    return TerminationForecast(
        stamp_s=state.stamp_s,
        vehicle_state=state,
        planar=planar,
        initial_state=initial,
        speed_floor_applied=floored,
        forecast=forecast,
        impact_point_m=impact_point,
        impact_stamp_s=impact_stamp,
        impact_geodetic=geodetic,
        impact_attitude_xyzw=impact_attitude,
        impact_points_m=impact_points,
        impact_covariance_m2=None,
        ensemble_size=1,
        members_failed=0 if forecast.status != "failed" else 1,
        fall_modes=fall_modes,
    )


@dataclass(frozen=True)
class EnsembleSpec:
    """The debris ensemble of the ``ensemble.*`` parameters: how many members, seed, dispersions."""

    size: int
    seed: int
    dispersions: Dispersions

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> EnsembleSpec:
        """From the ``ensemble.*`` parameters.

        Raises
        ------
        ValueError
            If the dispersions are inconsistent (one weight per fragment class).
        """
        return cls(
            size=int(params["ensemble.size"]),
            seed=int(params["ensemble.seed"]),
            dispersions=Dispersions.from_parameters(params),
        )


def with_ensemble(
    result: TerminationForecast, model: FallModel, spec: EnsembleSpec
) -> TerminationForecast:
    """The nominal forecast with the dispersed ensemble around the same state added.

    The members are sampled and integrated by `forecast_ensemble` in the nominal's plane of fall
    (member 0 is the undispersed nominal body: the batch kernel gives it the nominal's impact to
    the last bit). ``impact_points_m`` becomes the nominal's impact point followed by those of the
    members that landed; the covariance, spread and fall modes are those of these points.

    Parameters
    ----------
    result : TerminationForecast
        The nominal forecast (`forecast_termination`).
    model : FallModel
        The model it was made with.
    spec : EnsembleSpec
        Size, seed and dispersions of the ensemble.

    Returns
    -------
    TerminationForecast
        ``result`` with the ensemble's fields; ``result`` itself when the size is 1 or the
        nominal did not land (there is no "nominal first" to report then).
    """
    if spec.size <= 1 or result.impact_point_m is None:
        return result
    # The nominal's own axis as the remembered one: members too slow to have a plane of their
    # own fall in the nominal's, whatever that came from.
    members, impacts = forecast_ensemble(
        model,
        result.vehicle_state,
        spec.dispersions,
        spec.size,
        spec.seed,
        np.asarray(result.planar.plane_axis),
    )
    landed = impacts.impacted.copy()
    landed[0] = False  # the nominal is reported from its own forecast, first
    points = np.vstack([result.impact_point_m[np.newaxis, :], impacts.impact_enu_m[landed]])
    modes = np.concatenate([[result.forecast.mode], impacts.mode[landed]])
    names, counts = np.unique(modes, return_counts=True)
    covariance: FloatArray | None = None
    spread: dict[str, float] = {
        "members_landed": int(points.shape[0]),
        "sigma_east_m": 0.0,
        "sigma_north_m": 0.0,
        "max_radius_m": 0.0,
    }
    if points.shape[0] >= 2:
        covariance = np.cov(points.T)
        centre = np.median(points[:, :2], axis=0)
        spread.update(
            sigma_east_m=float(np.sqrt(covariance[0, 0])),
            sigma_north_m=float(np.sqrt(covariance[1, 1])),
            max_radius_m=float(np.max(np.hypot(*(points[:, :2] - centre).T))),
        )
    failed = int(np.count_nonzero(impacts.failed[1:])) + result.members_failed
    return replace(
        result,
        impact_points_m=points,
        impact_covariance_m2=covariance,
        ensemble_size=members.size,
        members_failed=failed,
        impact_spread=spread,
        fall_modes={str(n): int(c) for n, c in zip(names, counts, strict=True)},
        ensemble_solve_time_s=impacts.solve_time_s,
    )


class TerminationForecaster:
    """Forecasts terminations one after another, remembering the last usable plane axis.

    The contract's plane of fall comes from the horizontal velocity, else from the horizontal body
    axis, else from "the last usable e": the axis of the latest termination whose plane came from
    the velocity or the body axis. Not thread-safe: one worker calls it.
    """

    def __init__(self) -> None:
        self.previous_axis: FloatArray | None = None

    def forecast(
        self,
        state: VehicleState,
        model: FallModel,
        origin: GeodeticOrigin,
        record_path: bool = True,
    ) -> TerminationForecast:
        """`forecast_termination` with the remembered plane axis; updates it."""
        result = forecast_termination(state, model, origin, self.previous_axis, record_path)
        if result.planar.plane_source in _PLANE_SOURCES_TO_REMEMBER:
            self.previous_axis = np.array(result.planar.plane_axis)
        return result


# --------------------------------------------------------------------------------------------
# The audit record
# --------------------------------------------------------------------------------------------


def parameters_hash(values: Mapping[str, Any]) -> str:
    """Fingerprint of a parameter set: sha256 of its sorted JSON, first 16 hex digits."""
    text = json.dumps(dict(values), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def record_status(forecast: FallForecast) -> tuple[RecordStatus, str | None]:
    """The record status and reason of a completed forecast."""
    if forecast.status == "impact":
        return "ok", None
    if forecast.status == "no_impact":
        return "no_impact", forecast.reason or (
            f"no ground impact within model.max_fall_time_s ({forecast.end_time_s:g} s)"
        )
    return "error", f"{forecast.status}: {forecast.reason or 'no reason given'}"


def finite_or_none(value: float | None) -> float | None:
    """A number for a JSON record: a float, or None (null) for None, NaN or infinity."""
    if value is None:
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _vector(values: Any) -> list[float | None]:
    return [finite_or_none(v) for v in np.asarray(values, dtype=np.float64).tolist()]


@dataclass(frozen=True)
class RecordContext:
    """What a record says about the forecaster's configuration, whatever the outcome.

    ``ensemble_size`` is the number of members a forecast would use (``ensemble.size``); a
    record with a forecast says how many it did use.
    """

    model: str
    root: str | None
    wake: str
    ensemble_seed: int
    parameters_hash: str
    world_frame: str
    ensemble_size: int = 1


def termination_record(
    *,
    seq: int,
    status: RecordStatus,
    reason: str | None,
    source: TerminationSource,
    termination_stamp_s: float,
    termination_stamp_ns: int,
    context: RecordContext,
    lookup: StateAtInstant | None = None,
    result: TerminationForecast | None = None,
    coalesced_into: int | None = None,
    latency_s: float | None = None,
    warnings: Sequence[str] = (),
    footprint: Mapping[str, Any] | None = None,
    limits: Sequence[Mapping[str, Any]] | None = None,
    risk: Mapping[str, Any] | None = None,
    alarm: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``debris/forecast`` audit record of one termination, as a JSON-ready dict.

    Every field is present in every record, null when it does not apply (no state, no impact).
    Angles in deg, lengths in m, speeds in m/s, times in s; stamps are ROS clock seconds (the
    termination's also in integer nanoseconds).

    Parameters
    ----------
    seq : int
        The termination's own sequence number (every termination counts).
    status : {'ok', 'stale_state', 'no_state', 'coalesced', 'no_impact', 'error', 'inactive', \
'unconfigured'}
        The outcome; ``inactive`` and ``unconfigured``: received while the node was not active
        (lifecycle), not forecast.
    reason : str or None
        Why, when the status is not ``ok``.
    source : {'topic', 'stamped', 'service'}
        How the termination arrived.
    termination_stamp_s, termination_stamp_ns : float, int
        The termination instant.
    context : RecordContext
        Model, root, wake, seed, parameter hash, world frame.
    lookup : StateAtInstant, optional
        The state at the termination instant, when there was one.
    result : TerminationForecast, optional
        The forecast, when one ran.
    coalesced_into : int, optional
        For ``coalesced``: the seq of the termination whose forecast answers this one.
    latency_s : float, optional
        From the termination's reception to the nominal impact point's publication, s.

    Notes
    -----
    ``ensemble_size`` and ``members_failed`` are the forecast's (members used, the nominal
    included); ``impact_spread`` (``members_landed``, ``sigma_east_m``, ``sigma_north_m``,
    ``max_radius_m``) and ``fall_modes`` (members per mode among those that landed) describe the
    impact points published on ``debris/impact_points``.
    warnings : sequence of str, optional
        Where the forecast leaves its models' validity (`tumble_ros.forecast.validity`).
    footprint : mapping, optional
        What a footprint of the termination's own impact points claims (``containment``,
        ``confidence``, ``confidence_achieved``, ``area_m2``, ``warnings``, ...).
    limits : sequence of mapping, optional
        Each limit area's status as the node's alarm holds it (`LimitStatus.as_dict`, with
        ``time_to_violation_s``).
    risk : mapping, optional
        The latest conditional casualty expectation (`RiskResult.as_dict`).
    alarm : mapping, optional
        The node's alarm at the termination (``state``, ``stamp_s``).
    """
    record: dict[str, Any] = {
        "seq": int(seq),
        "status": status,
        "reason": reason,
        "source": source,
        "termination_stamp_s": finite_or_none(termination_stamp_s),
        "termination_stamp_ns": int(termination_stamp_ns),
        "coalesced_into": coalesced_into,
        "frame_id": context.world_frame,
        "state": None,
        "initial_conditions": None,
        "model": context.model,
        "root": context.root,
        "wake": context.wake,
        "ensemble_size": int(context.ensemble_size),
        "ensemble_seed": int(context.ensemble_seed),
        "parameters_hash": context.parameters_hash,
        "nominal_impact": None,
        "fall_time_s": None,
        "fall_mode": None,
        "period_s": None,
        "members_failed": None,
        "impact_spread": None,
        "fall_modes": None,
        "solve_time_s": None,
        "ensemble_solve_time_s": None,
        "footprint": None if footprint is None else dict(footprint),
        "limits": None if limits is None else [dict(entry) for entry in limits],
        "risk": None if risk is None else dict(risk),
        "alarm": None if alarm is None else dict(alarm),
        "latency_s": finite_or_none(latency_s),
        "warnings": [str(w) for w in warnings],
    }
    if lookup is not None:
        state = lookup.state
        record["state"] = {
            "method": lookup.method,
            "pose_stamps_s": list(lookup.pose_stamps_s),
            "twist_stamps_s": list(lookup.twist_stamps_s),
            "twist_frame": "body" if lookup.twist_in_body_frame else "world",
            "age_s": finite_or_none(lookup.age_s),
            "position_m": _vector(state.position_m),
            "velocity_m_s": _vector(state.velocity_m_s),
            "orientation_xyzw": _vector(state.orientation_xyzw),
            "angular_velocity_rad_s": _vector(state.angular_velocity_rad_s),
        }
    if result is not None:
        initial, planar, forecast = result.initial_state, result.planar, result.forecast
        record["initial_conditions"] = {
            "alpha0_deg": finite_or_none(math.degrees(initial.alpha0_rad)),
            "alphadot0_deg_s": finite_or_none(math.degrees(initial.alphadot0_rad_s)),
            "speed_m_s": finite_or_none(initial.speed_m_s),
            "gamma0_deg": finite_or_none(math.degrees(initial.gamma0_rad)),
            "x0_m": finite_or_none(initial.x0_m),
            "z0_m": finite_or_none(initial.z0_m),
            "heading_deg": finite_or_none(math.degrees(planar.heading_rad)),
            "plane_source": planar.plane_source,
            "pitch_rate_deg_s": finite_or_none(math.degrees(planar.pitch_rate_rad_s)),
            "out_of_plane_deg": finite_or_none(math.degrees(planar.out_of_plane_rad)),
            "speed_floor_applied": result.speed_floor_applied,
        }
        record["model"] = forecast.model
        record["root"] = forecast.root
        record["wake"] = forecast.wake
        record["ensemble_size"] = result.ensemble_size
        record["members_failed"] = result.members_failed
        if result.impact_spread is not None:
            record["impact_spread"] = {
                key: value if key == "members_landed" else finite_or_none(value)
                for key, value in result.impact_spread.items()
            }
        if result.fall_modes is not None:
            record["fall_modes"] = dict(result.fall_modes)
        record["solve_time_s"] = finite_or_none(forecast.solve_time_s)
        record["ensemble_solve_time_s"] = finite_or_none(result.ensemble_solve_time_s)
        record["fall_mode"] = forecast.mode if forecast.steps > 0 else None
        record["period_s"] = finite_or_none(forecast.period_s)
        record["fall_time_s"] = finite_or_none(forecast.fall_time_s)
        if result.impact_point_m is not None and result.impact_geodetic is not None:
            point, geodetic = result.impact_point_m, result.impact_geodetic
            record["nominal_impact"] = {
                "x_m": float(point[0]),
                "y_m": float(point[1]),
                "z_m": float(point[2]),
                "downrange_m": finite_or_none(forecast.impact_x_m),
                "latitude_deg": geodetic.latitude_deg,
                "longitude_deg": geodetic.longitude_deg,
                "altitude_m": geodetic.altitude_m,
                "stamp_s": finite_or_none(result.impact_stamp_s),
                "speed_m_s": finite_or_none(forecast.impact_speed_m_s),
            }
    return record


def record_json(record: Mapping[str, Any]) -> str:
    """A record as one line of strict JSON (no NaN or infinity)."""
    return json.dumps(record, allow_nan=False, separators=(",", ":"))


# --------------------------------------------------------------------------------------------
# Handing terminations to the worker
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class TerminationRequest:
    """One termination waiting for its forecast.

    Attributes
    ----------
    seq : int
        Sequence number, counting every termination from 1.
    source : {'topic', 'stamped', 'service'}
        How it arrived.
    stamp_s : float
        The termination instant, s (ROS clock).
    stamp_ns : int
        The same, integer nanoseconds.
    reply : concurrent.futures.Future or None
        Resolved by the worker when the forecast that answers this termination is done (for a
        service call waiting on it).
    received_s : float
        When it was submitted, s on the monotonic clock (for the latency in the record).
    """

    seq: int
    source: TerminationSource
    stamp_s: float
    stamp_ns: int
    reply: Future[Any] | None = field(default=None, repr=False)
    received_s: float = field(default_factory=time.monotonic)


class PendingTerminations:
    """The terminations received and not yet forecast; thread-safe.

    Receivers call :meth:`submit`; the worker calls :meth:`take`, which hands over the newest
    pending termination to forecast and the older ones, which that forecast answers (coalesced),
    and :meth:`done` once it has answered them. At most ``max_pending`` wait: beyond that the
    oldest is handed back by :meth:`submit` at once, coalesced into the termination just
    submitted. Other work that must not get ahead of a termination (the footprint refresh) waits
    for :meth:`wait_idle`.

    Parameters
    ----------
    max_pending : int, optional
        Most terminations waiting at once.
    first_seq : int, optional
        The seq of the first termination (a restarted node continues its audit trail's).
    """

    def __init__(self, max_pending: int = 64, first_seq: int = 1) -> None:
        if max_pending < 1:
            raise ValueError(f"max_pending must be at least 1, got {max_pending!r}")
        self._max_pending = max_pending
        self._pending: list[TerminationRequest] = []
        lock = threading.Lock()
        # Two conditions on one lock: a submission wakes the worker only, an answered batch
        # the waiters of wait_idle only.
        self._condition = threading.Condition(lock)
        self._idle = threading.Condition(lock)
        self._taken = False
        self._next_seq = int(first_seq)
        self._count = 0
        self._closed = False

    @property
    def terminations(self) -> int:
        """How many terminations were submitted (or given a seq by `next_seq`)."""
        with self._condition:
            return self._count

    def skip_to(self, first_seq: int) -> None:
        """Let the next seq be at least ``first_seq`` (an audit trail opened late says so)."""
        with self._condition:
            self._next_seq = max(self._next_seq, int(first_seq))

    def next_seq(self) -> int:
        """Take a seq for a termination that is recorded without being queued."""
        with self._condition:
            seq = self._next_seq
            self._next_seq += 1
            self._count += 1
            return seq

    def submit(
        self,
        source: TerminationSource,
        stamp_s: float,
        stamp_ns: int,
        reply: Future[Any] | None = None,
        received_s: float | None = None,
    ) -> tuple[TerminationRequest, list[TerminationRequest]]:
        """Queue a termination; ``received_s`` (monotonic s) defaults to now.

        Returns
        -------
        TerminationRequest
            The queued termination, with its seq.
        list of TerminationRequest
            Older terminations pushed out of a full queue: coalesced into the new one.
        """
        with self._condition:
            request = TerminationRequest(self._next_seq, source, stamp_s, stamp_ns, reply)
            if received_s is not None:
                request.received_s = received_s
            self._next_seq += 1
            self._count += 1
            self._pending.append(request)
            overflow: list[TerminationRequest] = []
            while len(self._pending) > self._max_pending:
                overflow.append(self._pending.pop(0))
            self._condition.notify()
            return request, overflow

    def take(
        self, timeout_s: float | None = None
    ) -> tuple[TerminationRequest, list[TerminationRequest]] | None:
        """Wait for terminations; return the newest and the older ones it answers.

        Returns None on timeout or once closed.
        """
        with self._condition:
            if not self._condition.wait_for(lambda: self._pending or self._closed, timeout_s):
                return None
            if self._closed:
                return None
            pending, self._pending = self._pending, []
            self._taken = True
        return pending[-1], pending[:-1]

    def done(self) -> None:
        """The worker has answered what it took last."""
        with self._condition:
            self._taken = False
            self._idle.notify_all()

    @property
    def idle(self) -> bool:
        """Nothing waiting and nothing being forecast."""
        with self._condition:
            return not self._pending and not self._taken

    def wait_idle(self, timeout_s: float | None = None) -> bool:
        """Wait until nothing is waiting or being forecast (or closed); False on timeout."""
        with self._condition:
            return self._idle.wait_for(
                lambda: self._closed or (not self._pending and not self._taken), timeout_s
            )

    def close(self) -> list[TerminationRequest]:
        """Stop: wake the worker and the waiters; return the terminations still waiting."""
        with self._condition:
            self._closed = True
            pending, self._pending = self._pending, []
            self._condition.notify_all()
            self._idle.notify_all()
            return pending
