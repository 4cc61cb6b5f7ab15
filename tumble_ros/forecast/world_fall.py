"""Integrating an ensemble's members in the configured earth model, impacts in the world.

Two routes, one result (`EnsembleImpacts`):

- **planar** (a flat Earth in still air, ``not FallModel.uses_3d``): each member's planar initial
  conditions in its own plane of fall (`planar_initial_conditions`: the planar conventions of
  the README, the same mapping as a termination's), integrated by the planar batch kernel; the
  impact is the member's release point plus X along its plane axis ``e``, at the flat ground's
  world z (``ground_altitude_m - origin.altitude_m``);
- **3-D** (the round Earth, or wind): the members as a release
  (`EnsembleMembers.release`), integrated by the 3-D batch kernel
  (`FallModel.integrate_releases`); impacts in exact world ENU of the origin (a far impact lies
  below the tangent plane).

Either way every impact carries its geodetic latitude and longitude. No ROS here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..physics import FallModel, layout
from ..physics.initial_conditions import (
    IC_ALPHA0,
    IC_ALPHADOT0,
    IC_GAMMA0,
    IC_SPEED,
    IC_X0,
    IC_Z0,
)
from .covariance import StateCovariance
from .dispersions import Dispersions
from .ensemble import EnsembleMembers, sample_members
from .planar_state import FloatArray, VehicleState, wrap_angle_rad


def mode_counts(mode: np.ndarray, impacted: np.ndarray) -> dict[str, int]:
    """Members per fall mode among those that landed, e.g. ``{"OM": 40, "RM": 216}``.

    Parameters
    ----------
    mode : numpy.ndarray of str, shape (N,)
        "RM" / "OM" per member.
    impacted : numpy.ndarray of bool, shape (N,)
        Which members landed.
    """
    modes, counts = np.unique(
        np.asarray(mode)[np.asarray(impacted, dtype=bool)], return_counts=True
    )
    return {str(m): int(c) for m, c in zip(modes, counts, strict=True)}


@dataclass(frozen=True, eq=False)
class EnsembleImpacts:
    """Where the members land (member 0 the nominal, then the dispersed pieces).

    Attributes
    ----------
    impact_enu_m : (N, 3)
        Impact points, world ENU of the origin, m (NaN rows for members without an impact).
    impact_lat_deg, impact_lon_deg : (N,)
        Their geodetic latitude and longitude, deg (NaN without an impact).
    fall_time_s : (N,)
        s (NaN without an impact).
    impacted, failed : (N,) bool
        Landed; the integration failed for it.
    mode : (N,) str
        "RM" / "OM".
    piece_class : (N,) int
        Each member's class in the ensemble's catalogue (`ensemble.NOMINAL_CLASS` for member 0).
    solve_time_s : float
        Wall time of sampling and integration, s.
    """

    impact_enu_m: FloatArray
    impact_lat_deg: FloatArray
    impact_lon_deg: FloatArray
    fall_time_s: FloatArray
    impacted: np.ndarray
    failed: np.ndarray
    mode: np.ndarray
    piece_class: np.ndarray
    solve_time_s: float

    @property
    def size(self) -> int:
        return int(self.impacted.size)

    def mode_counts(self) -> dict[str, int]:
        """Members per fall mode, among those that landed (`mode_counts`)."""
        return mode_counts(self.mode, self.impacted)

    def covariance_enu(self) -> FloatArray:
        """Covariance of the impact points (3x3, m^2); zeros with fewer than 2 impacts."""
        points = self.impact_enu_m[self.impacted]
        if points.shape[0] < 2:
            return np.zeros((3, 3))
        return np.asarray(np.cov(points.T))

    def spread_m(self) -> dict[str, float]:
        """The scatter of the landed members' impacts: how many landed (``members_landed``),
        the 1-sigma along east and north and the largest distance from their median, m."""
        points = self.impact_enu_m[self.impacted]
        spread: dict[str, float] = {
            "members_landed": int(points.shape[0]),
            "sigma_east_m": 0.0,
            "sigma_north_m": 0.0,
            "max_radius_m": 0.0,
        }
        if points.shape[0] < 2:
            return spread
        centre = np.median(points[:, :2], axis=0)
        spread.update(
            sigma_east_m=float(np.std(points[:, 0], ddof=1)),
            sigma_north_m=float(np.std(points[:, 1], ddof=1)),
            max_radius_m=float(np.max(np.hypot(*(points[:, :2] - centre).T))),
        )
        return spread


def planar_initial_conditions(model: FallModel, members: EnsembleMembers) -> FloatArray:
    """Each member's planar initial conditions (N, 6) as ``InitialState.as_array``.

    In the member's own plane (axis ``e``, normal ``n = e x up``): gamma0 = atan2(v.up, v.e),
    theta = atan2(b.up, b.e), alpha0 = theta - gamma0 wrapped to (-pi, pi], U = |v|,
    X0 = 0 (downrange from the member), Z0 = its world z, and alphadot0 = omega . n minus the
    model's own flight-path-angle rate at t = 0, so that alphadot0 is d(alpha)/dt at t = 0.
    """
    axis = members.plane_axis
    velocity = members.velocity_enu_m_s
    body = members.body_axis_enu
    gamma = np.arctan2(velocity[:, 2], np.einsum("ij,ij->i", velocity, axis))
    theta = np.arctan2(body[:, 2], np.einsum("ij,ij->i", body, axis))
    initial = np.zeros((members.size, 6))
    initial[:, IC_ALPHA0] = wrap_angle_rad(theta - gamma)
    initial[:, IC_SPEED] = np.linalg.norm(velocity, axis=1)
    initial[:, IC_GAMMA0] = gamma
    initial[:, IC_X0] = 0.0
    initial[:, IC_Z0] = members.position_enu_m[:, 2]
    pitch_rate = np.einsum("ij,ij->i", members.angular_velocity_enu_rad_s, members.plane_normal)
    initial[:, IC_ALPHADOT0] = pitch_rate - model.flight_path_rates(initial, members.params)
    return initial


def _planar_impacts(
    model: FallModel, members: EnsembleMembers, parallel: bool
) -> tuple[FloatArray, FloatArray, np.ndarray, np.ndarray, np.ndarray]:
    result = model.integrate_members(
        planar_initial_conditions(model, members), members.params, parallel=parallel
    )
    impacted = result.impacted
    impact = members.position_enu_m.copy()
    impact[:, :2] += result.out[:, layout.O_X][:, None] * members.plane_axis[:, :2]
    impact[:, 2] = model.settings.ground_z_m
    impact[~impacted] = np.nan
    fall_time = np.where(impacted, result.out[:, layout.O_TIME], np.nan)
    return impact, fall_time, impacted, result.failed, result.mode


def integrate_ensemble(
    model: FallModel, members: EnsembleMembers, parallel: bool = True
) -> EnsembleImpacts:
    """Integrate every member in the model's earth and place its impact in the world.

    Parameters
    ----------
    model : FallModel
        The fall model; ``model.uses_3d`` chooses the route (module docstring).
    members : EnsembleMembers
        From `sample_members`.
    parallel : bool
        Run the batch kernel over the cores (numba's threads).
    """
    started = time.perf_counter()
    if model.uses_3d:
        results = model.integrate_releases(members.release, members.params, parallel=parallel)
        impact, fall_time = results.impact_enu_m, results.fall_time_s
        impacted, failed, mode = results.impacted, results.failed, results.mode
        latitude, longitude = results.impact_lat_deg, results.impact_lon_deg
    else:
        impact, fall_time, impacted, failed, mode = _planar_impacts(model, members, parallel)
        latitude = np.full(members.size, np.nan)
        longitude = np.full(members.size, np.nan)
        if np.any(impacted):
            lat, lon, _ = model.frame.geodetic(model.frame.points(impact[impacted]))
            latitude[impacted], longitude[impacted] = lat, lon
    return EnsembleImpacts(
        impact_enu_m=impact,
        impact_lat_deg=np.asarray(latitude, dtype=np.float64),
        impact_lon_deg=np.asarray(longitude, dtype=np.float64),
        fall_time_s=np.asarray(fall_time, dtype=np.float64),
        impacted=np.asarray(impacted, dtype=bool),
        failed=np.asarray(failed, dtype=bool),
        mode=np.asarray(mode),
        piece_class=members.piece_class,
        solve_time_s=time.perf_counter() - started,
    )


def forecast_ensemble(
    model: FallModel,
    state: VehicleState,
    dispersions: Dispersions,
    size: int,
    seed: int,
    previous_axis: np.ndarray | None = None,
    covariance: StateCovariance | None = None,
) -> tuple[EnsembleMembers, EnsembleImpacts]:
    """Sample (`sample_members`) and integrate (`integrate_ensemble`) an ensemble around
    ``state``; the impacts' ``solve_time_s`` covers both."""
    started = time.perf_counter()
    members = sample_members(model, state, dispersions, size, seed, previous_axis, covariance)
    impacts = integrate_ensemble(model, members)
    return members, replace(impacts, solve_time_s=time.perf_counter() - started)
