"""Sampling the debris ensemble around a vehicle state: if the flight were terminated now.

Member 0 is the undispersed nominal: the intact vehicle in the vehicle state, its plane of fall
from `planar_state` itself. Members 1 .. N-1 are i.i.d. pieces of the breakup (what varies is
`tumble_ros.forecast.dispersions`). Each member is a 3-D release in the world ENU frame of the
origin, Earth-relative:

- position and velocity: the vehicle's plus the state error, drawn from the tracker's covariance
  (multivariate normal in world axes) when one is given, else Gaussian per axis; a member is
  kept above the ground while the vehicle is;
- the piece: its class drawn with probability count / total count (`sample_piece_classes`), its
  mass, reference area and aerodynamic factors the class's (times the log-normal factors), its
  length and pitch radius of gyration the vehicle's scaled by sqrt(area / vehicle area): a
  geometrically similar piece of that reference area, so I = m (k r)^2 with k that scale;
- the breakup velocity: isotropic, Gaussian per axis with the class's sigma (the nominal, the
  intact vehicle, gets none);
- the plane of fall: axis ``e`` the unit horizontal part of the member's velocity (the nominal's
  axis below 0.5 m/s of horizontal speed), normal ``n = e x up`` (the planar conventions, up
  the world's z);
- attitude: the vehicle's body axis turned about ``n`` by an angle uniform in +-spread, positive
  nose-up; rate: the vehicle's Earth-relative angular velocity plus a Gaussian rate about ``n``;
- wind: two standard normals (east, north) per member, drawn last so that the draws before them
  do not depend on whether the air is still; the nominal takes the mean wind (0, 0).

The draws come from one numpy Generator seeded by ``seed``, in a fixed order, so an ensemble is
reproducible. No ROS here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..physics import FallModel, Release, layout
from .catalogue import (
    DebrisCatalogue,
    PieceProperties,
    intact_vehicle,
    piece_properties,
    sample_piece_classes,
)
from .covariance import StateCovariance
from .dispersions import Dispersions
from .planar_state import (
    MIN_HORIZONTAL_SPEED_M_S,
    FloatArray,
    PlanarState,
    VehicleState,
    body_axis,
    planar_state,
)

_UP = np.array([0.0, 0.0, 1.0])

#: ``piece_class`` of the nominal member: the intact vehicle, not a piece of the catalogue.
NOMINAL_CLASS = -1


@dataclass(frozen=True, eq=False)
class EnsembleMembers:
    """The sampled members: 3-D releases, parameters and pieces (world ENU, Earth-relative).

    Attributes
    ----------
    position_enu_m, velocity_enu_m_s : (N, 3)
        Release position, m, and velocity, m/s.
    body_axis_enu : (N, 3)
        Unit body axis (nose).
    angular_velocity_enu_rad_s : (N, 3)
        Earth-relative angular velocity, rad/s.
    plane_axis, plane_normal : (N, 3)
        The unit horizontal axis ``e`` of each member's plane of fall and ``n = e x up``.
    params : (N, N_PARAMS)
        Member parameters (``layout.P_*``).
    piece_class : (N,) int
        Index of each member's class in ``catalogue``; `NOMINAL_CLASS` for member 0.
    wind_draws : (N, 2)
        Standard normals (east, north) of each member's wind; (0, 0) for member 0.
    catalogue : DebrisCatalogue
        The pieces the dispersed members were drawn from.
    nominal : PlanarState
        The nominal member's plane of fall and in-plane angles.
    """

    position_enu_m: FloatArray
    velocity_enu_m_s: FloatArray
    body_axis_enu: FloatArray
    angular_velocity_enu_rad_s: FloatArray
    plane_axis: FloatArray
    plane_normal: FloatArray
    params: FloatArray
    piece_class: np.ndarray
    wind_draws: FloatArray
    catalogue: DebrisCatalogue
    nominal: PlanarState

    @property
    def size(self) -> int:
        return int(self.position_enu_m.shape[0])

    @property
    def release(self) -> Release:
        """The members as a 3-D release (`tumble_ros.physics.release.Release`)."""
        return Release(
            self.position_enu_m,
            self.velocity_enu_m_s,
            self.body_axis_enu,
            self.angular_velocity_enu_rad_s,
            self.plane_normal,
            self.wind_draws,
        )


def _lognormal(rng: np.random.Generator, sigma: float, n: int) -> FloatArray:
    """Median-1 log-normal factors (exactly 1 for sigma = 0, drawing nothing)."""
    return np.exp(rng.normal(0.0, sigma, n)) if sigma > 0.0 else np.ones(n)


def _square_root(covariance: FloatArray) -> FloatArray:
    """``L`` with ``L L^T = covariance`` for a symmetric positive semi-definite matrix (a
    singular one too: eigenvalues below zero by round-off count as zero)."""
    values, vectors = np.linalg.eigh(covariance)
    return np.asarray(vectors * np.sqrt(np.clip(values, 0.0, None)))


def _state_errors(
    rng: np.random.Generator, shape: tuple[int, int], sigma: float, matrix: FloatArray | None
) -> FloatArray:
    """(n, 3) errors: multivariate normal with ``matrix`` (world axes), else N(0, sigma) per
    axis; the same count of normal draws either way."""
    if matrix is None:
        return np.asarray(rng.normal(0.0, sigma, shape))
    return np.asarray(rng.standard_normal(shape) @ _square_root(matrix).T)


def _turned(axis: FloatArray, normal: FloatArray, angle: FloatArray) -> FloatArray:
    """Unit vectors ``axis`` (3,) turned about the unit ``normal`` rows (n, 3) by ``angle`` (n,)
    (Rodrigues); with n = e x up a positive angle turns e towards up (nose-up)."""
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    along = normal @ axis
    return np.asarray(
        axis * cos + np.cross(normal, axis) * sin + normal * (along[:, None] * (1.0 - cos))
    )


def _keep_above_ground(model: FallModel, state: VehicleState, position: FloatArray) -> None:
    """Raise the dispersed members (rows 1..) that a state error put below the ground, when the
    vehicle itself is at or above it, onto the ground (in place).

    Flat Earth: world z at least the ground's. Round Earth: moved up along the vehicle's up by
    their depth below the ellipsoid height of the ground, twice (the second pass takes the
    curvature over the move's few metres: what is left is far below a micrometre).
    """
    settings = model.settings
    if not model.frame.round:
        ground_z = settings.ground_z_m
        if state.position_m[2] >= ground_z:
            position[1:, 2] = np.maximum(position[1:, 2], ground_z)
        return
    frame = model.frame
    vehicle = frame.points(state.position_m[None, :])
    _, _, height = frame.geodetic(vehicle)
    clearance = float(height[0]) - settings.ground_altitude_m
    if clearance < 0.0:
        return
    # The ellipsoidal height is the distance to the ellipsoid, which changes by at most the
    # distance moved: no member nearer the vehicle than its clearance can be below the ground,
    # and the (exact, iterative) heights of thousands of members are then not needed.
    if np.max(np.linalg.norm(position[1:] - state.position_m, axis=1), initial=0.0) < clearance:
        return
    up = frame.enu_vectors(frame.up(vehicle))[0]
    for _ in range(2):
        _, _, heights = frame.geodetic(frame.points(position[1:]))
        below = np.maximum(settings.ground_altitude_m - np.asarray(heights), 0.0)
        if not np.any(below > 0.0):
            return
        position[1:] += below[:, None] * up


def _piece_parameters(
    model: FallModel, pieces: PieceProperties, mass_factor: FloatArray
) -> FloatArray:
    """Parameters (n, N_PARAMS) of pieces (the factors on C_D, C_L and C_M the class's, the
    density's 1: the caller multiplies its log-normal factors in)."""
    row = model.parameter_row()
    params = np.repeat(row[None, :], pieces.class_index.size, axis=0)
    area_ratio = pieces.reference_area_m2 / row[layout.P_AREA]
    mass = pieces.mass_kg * mass_factor
    params[:, layout.P_MASS] = mass
    params[:, layout.P_AREA] = pieces.reference_area_m2
    # geometric similarity: lengths ~ sqrt(area), so l and the radius of gyration scale by k
    params[:, layout.P_LENGTH] *= np.sqrt(area_ratio)
    params[:, layout.P_INERTIA] *= (mass / row[layout.P_MASS]) * area_ratio
    params[:, layout.P_CD_FACTOR] = pieces.cd_factor
    params[:, layout.P_CL_FACTOR] = pieces.cl_factor
    params[:, layout.P_CM_FACTOR] = pieces.cm_factor
    return params


def sample_members(
    model: FallModel,
    state: VehicleState,
    dispersions: Dispersions,
    size: int,
    seed: int,
    previous_axis: np.ndarray | None = None,
    covariance: StateCovariance | None = None,
) -> EnsembleMembers:
    """Draw ``size`` members around ``state`` (member 0 the nominal; module docstring).

    Parameters
    ----------
    model : FallModel
        The fall model (its body is the intact vehicle; its settings place the ground).
    state : VehicleState
        The vehicle state at breakup (world ENU, Earth-relative).
    dispersions : Dispersions
        What varies; its catalogue None is the model's intact vehicle.
    size : int
        Members, the nominal included (>= 1).
    seed : int
        Seed of the draws.
    previous_axis : numpy.ndarray, shape (3,), optional
        The last usable plane axis (`planar_state`'s fallback for a vertical rise).
    covariance : StateCovariance, optional
        The tracker's covariance chosen for this state (`select_state_covariance`): a block
        that is not None is sampled from; None (or a None block) uses the dispersions' sigma.

    Raises
    ------
    ValueError
        If ``size`` < 1.
    StateError
        If the state is not usable.
    """
    if size < 1:
        raise ValueError("ensemble.size must be at least 1")
    nominal = planar_state(state, previous_axis)
    rng = np.random.default_rng(seed)
    n = int(size)
    d = dispersions
    catalogue = d.catalogue
    if catalogue is None:
        catalogue = intact_vehicle(model.body.mass_kg, model.body.reference_area_m2)
    position_matrix = None if covariance is None else covariance.position_m2
    velocity_matrix = None if covariance is None else covariance.velocity_m2_s2

    position = np.repeat(state.position_m[None, :], n, axis=0)
    velocity = np.repeat(state.velocity_m_s[None, :], n, axis=0)
    breakup = np.zeros((n, 3))
    turn = np.zeros(n)
    rate = np.zeros(n)
    piece_class = np.full(n, NOMINAL_CLASS, dtype=np.int64)
    if n > 1:
        dispersed = (n - 1, 3)
        position[1:] += _state_errors(rng, dispersed, d.position_sigma_m, position_matrix)
        _keep_above_ground(model, state, position)
        velocity[1:] += _state_errors(rng, dispersed, d.velocity_sigma_m_s, velocity_matrix)
        breakup[1:] = rng.standard_normal(dispersed)  # scaled by the class's sigma below
        spread = math.radians(d.alpha0_spread_deg)
        turn[1:] = rng.uniform(-spread, spread, n - 1)
        rate[1:] = np.radians(rng.normal(0.0, d.rate_sigma_deg_s, n - 1))
        piece_class[1:] = sample_piece_classes(catalogue, n - 1, rng)

    mass_factor = _lognormal(rng, d.mass_sigma, n)
    params = np.repeat(model.parameter_row()[None, :], n, axis=0)
    if n > 1:
        pieces = piece_properties(catalogue, piece_class[1:])
        params[1:] = _piece_parameters(model, pieces, mass_factor[1:])
        velocity[1:] += pieces.delta_v_sigma_m_s[:, None] * breakup[1:]
    for column, factor_sigma in (
        (layout.P_CD_FACTOR, d.drag_sigma),
        (layout.P_CL_FACTOR, d.lift_sigma),
        (layout.P_CM_FACTOR, d.moment_sigma),
        (layout.P_DENSITY_FACTOR, d.density_sigma),
    ):
        factor = _lognormal(rng, factor_sigma, n)
        params[1:, column] *= factor[1:]
    wind = np.zeros((n, 2))
    if n > 1:
        wind[1:] = rng.standard_normal((n - 1, 2))

    # each member's plane of fall; the nominal's is planar_state's, whatever its source
    horizontal = velocity.copy()
    horizontal[:, 2] = 0.0
    h_speed = np.sqrt(horizontal[:, 0] ** 2 + horizontal[:, 1] ** 2)
    axis = np.repeat(nominal.plane_axis[None, :], n, axis=0)
    moving = h_speed >= MIN_HORIZONTAL_SPEED_M_S
    moving[0] = False
    axis[moving] = horizontal[moving] / h_speed[moving, None]
    normal = np.cross(axis, _UP)

    vehicle_axis = body_axis(state.orientation_xyzw)
    body = np.repeat(vehicle_axis[None, :], n, axis=0)
    if n > 1:
        body[1:] = _turned(vehicle_axis, normal[1:], turn[1:])
    angular = state.angular_velocity_rad_s[None, :] + rate[:, None] * normal
    angular[0] = state.angular_velocity_rad_s
    return EnsembleMembers(
        position_enu_m=position,
        velocity_enu_m_s=velocity,
        body_axis_enu=body,
        angular_velocity_enu_rad_s=angular,
        plane_axis=axis,
        plane_normal=normal,
        params=params,
        piece_class=piece_class,
        wind_draws=wind,
        catalogue=catalogue,
        nominal=nominal,
    )
