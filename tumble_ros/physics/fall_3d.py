"""Forecasting 3-D falls (round Earth, or a flat Earth with wind): the public side.

:func:`integrate_releases` integrates N members from a :class:`~.release.Release` with the batch
kernel of ``integrator_3d`` (through its array fronts, ``fronts_3d``); :func:`forecast_release`
integrates one and reports it the way :class:`~.fall.FallForecast` does for the planar model,
with its recorded trajectory. ``FallModel.integrate_releases`` and
``FallModel.forecast_release`` delegate here.

Every position and vector a result holds is in the world ENU coordinates (and axes) of the
origin, Earth-relative, whatever the integration frame.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from . import layout
from .fall_mode import classify, period
from .fronts_3d import (
    integrate_batch_3d,
    integrate_batch_3d_serial,
    integrate_one_3d,
    observe_path,
    path_rates,
)
from .release import Frame, Release
from .trajectory import hermite_resample

if TYPE_CHECKING:
    from .fall import FallModel, ModelSettings

#: Absolute tolerance of each state component per unit of rtol: offset from the release
#: point (m), Earth-relative velocity (m/s), body axis (unit vector, i.e. rad), inertial angular
#: velocity (rad/s). Chosen with bench/bench_core.py's sets as the planar ones were: at rtol 1e-7
#: the fewest steps that keep the mixed set within 0.25 m and the high-altitude set within half
#: of max(0.5 m, 1e-5 of range) of tight DOP853 references (docs/model.md).
ABSOLUTE_SCALE_3D = (1e4,) * 3 + (3e3,) * 3 + (10.0,) * 3 + (1.0,) * 3
#: Step budget per member (accepted + rejected); far above any real fall's needs.
MAX_STEPS_3D = 200_000


def settings_array_3d(settings: ModelSettings) -> np.ndarray:
    """The 3-D kernel's settings (``layout.T_*``) of model settings."""
    s = np.zeros(layout.N_SETTINGS_3D)
    s[layout.T_GEOMETRY] = (
        layout.GEOMETRY_ROUND if settings.earth == "round" else layout.GEOMETRY_FLAT
    )
    s[layout.T_GRAVITY] = settings.gravity_m_s2
    s[layout.T_GROUND_HEIGHT] = settings.ground_altitude_m
    s[layout.T_ORIGIN_ALTITUDE] = settings.origin_altitude_m
    s[layout.T_MAX_TIME] = settings.max_fall_time_s
    s[layout.T_RTOL] = settings.rtol
    s[layout.T_MAX_STEP] = settings.max_step_s
    s[layout.T_MAX_STEPS] = MAX_STEPS_3D
    rho = settings.constant_density_kg_m3
    s[layout.T_CONSTANT_DENSITY] = -1.0 if rho is None else rho
    s[layout.T_ATOL_0 : layout.T_ATOL_0 + 12] = np.asarray(ABSOLUTE_SCALE_3D) * settings.rtol
    return s


@dataclass(frozen=True)
class KernelInputs:
    """A release in the kernel's terms: initial states, release constants, parameters."""

    y0: np.ndarray  # (N, 12), layout.Y3_*
    constants: np.ndarray  # (N, N_RELEASE), layout.C_*
    params: np.ndarray  # (N, N_PARAMS)


def kernel_inputs(model: FallModel, release: Release, params: np.ndarray | None) -> KernelInputs:
    """Frame states of a release: ``dr = 0``, ``v``, unit ``b`` and the inertial rate
    ``w = omega_e + Omega`` without its component along ``b``."""
    frame = model.frame
    n = release.size
    if params is None:
        params = np.repeat(model.parameter_row()[None, :], n, axis=0)
    params = np.ascontiguousarray(np.atleast_2d(params), dtype=float)
    if params.shape != (n, layout.N_PARAMS):
        raise ValueError(f"params must have shape ({n}, {layout.N_PARAMS}), got {params.shape}")
    y0, constants = frame.kernel_states(release)
    return KernelInputs(y0, constants, params)


def release_path_rates(
    model: FallModel, release: Release, params: np.ndarray | None = None
) -> np.ndarray:
    """gamma'(0) of each member, rad/s: see :func:`fronts_3d.path_rates`."""
    inputs = kernel_inputs(model, release, params)
    wake, breaks, coef = model._aero_args
    heights, table, has_wind = model._wind_args
    rates = np.empty(release.size)
    path_rates(
        inputs.y0,
        inputs.constants,
        inputs.params,
        model._settings_array_3d,
        wake,
        breaks,
        coef,
        heights,
        table,
        has_wind,
        rates,
    )
    return rates


@dataclass(frozen=True)
class ReleaseResults:
    """Where N members land (world ENU of the origin; NaN where a member did not land).

    Attributes
    ----------
    out : (N, N_OUT_3D) raw kernel results (``layout.Q_*``, frame components).
    status, reason : (N,) ``layout.STATUS_*``, ``layout.REASON_*``.
    mode : (N,) "RM" / "OM" from the air-relative alpha (start, min, max).
    impact_enu_m : (N, 3) impact point, m.
    impact_lat_deg, impact_lon_deg, impact_height_m : (N,) geodetic impact point.
    impact_velocity_enu_m_s : (N, 3) Earth-relative velocity at impact, m/s.
    fall_time_s : (N,) s. end_time_s : (N,) impact or end time, s (always set).
    apex_height_m : (N,) highest ellipsoidal height, m.
    alpha_start_rad, alpha_min_rad, alpha_max_rad : (N,) air-relative angle of attack at
        t = 0 and its continuous range, rad.
    attitude_min_rad, attitude_max_rad : (N,) continuous pitch attitude range, rad.
    steps : (N,) accepted steps.
    """

    out: np.ndarray
    status: np.ndarray
    reason: np.ndarray
    mode: np.ndarray
    impact_enu_m: np.ndarray
    impact_lat_deg: np.ndarray
    impact_lon_deg: np.ndarray
    impact_height_m: np.ndarray
    impact_velocity_enu_m_s: np.ndarray
    fall_time_s: np.ndarray
    end_time_s: np.ndarray
    apex_height_m: np.ndarray
    alpha_start_rad: np.ndarray
    alpha_min_rad: np.ndarray
    alpha_max_rad: np.ndarray
    attitude_min_rad: np.ndarray
    attitude_max_rad: np.ndarray
    steps: np.ndarray

    @property
    def size(self) -> int:
        return int(self.status.size)

    @property
    def impacted(self) -> np.ndarray:
        return self.status == layout.STATUS_IMPACT

    @property
    def failed(self) -> np.ndarray:
        return self.status == layout.STATUS_FAILED

    def reasons(self) -> list[str]:
        """Each member's failure reason in words ("" when none)."""
        return [layout.REASON_TEXT[int(r)] for r in self.reason]


def _results(model: FallModel, out: np.ndarray, status: np.ndarray, reason: np.ndarray):  # type: ignore[no-untyped-def]
    impacted = status == layout.STATUS_IMPACT
    ends = model.frame.end_points(
        out[:, layout.Q_POSITION : layout.Q_POSITION + 3],
        out[:, layout.Q_VELOCITY : layout.Q_VELOCITY + 3],
    )

    def landed(values: np.ndarray) -> np.ndarray:
        values = np.array(values, dtype=float)
        values[~impacted] = np.nan
        return values

    mode = classify(
        out[:, layout.Q_ALPHA_START],
        out[:, layout.Q_ALPHA_MIN],
        out[:, layout.Q_ALPHA_MAX],
        model._equilibria,
    )
    return ReleaseResults(
        out=out,
        status=status,
        reason=reason,
        mode=mode,
        impact_enu_m=landed(ends[:, 0:3]),
        impact_lat_deg=landed(ends[:, 6]),
        impact_lon_deg=landed(ends[:, 7]),
        impact_height_m=landed(ends[:, 8]),
        impact_velocity_enu_m_s=landed(ends[:, 3:6]),
        fall_time_s=landed(out[:, layout.Q_TIME]),
        end_time_s=out[:, layout.Q_TIME].copy(),
        apex_height_m=out[:, layout.Q_APEX_HEIGHT].copy(),
        alpha_start_rad=out[:, layout.Q_ALPHA_START].copy(),
        alpha_min_rad=out[:, layout.Q_ALPHA_MIN].copy(),
        alpha_max_rad=out[:, layout.Q_ALPHA_MAX].copy(),
        attitude_min_rad=out[:, layout.Q_ATTITUDE_MIN].copy(),
        attitude_max_rad=out[:, layout.Q_ATTITUDE_MAX].copy(),
        steps=out[:, layout.Q_STEPS].astype(np.int64),
    )


def integrate_releases(
    model: FallModel,
    release: Release,
    params: np.ndarray | None = None,
    parallel: bool = True,
) -> ReleaseResults:
    """Integrate N members of a release with the 3-D kernel (parameters (N, N_PARAMS))."""
    model.check_3d()
    inputs = kernel_inputs(model, release, params)
    n = release.size
    out = np.zeros((n, layout.N_OUT_3D))
    status = np.zeros(n, dtype=np.int64)
    reason = np.zeros(n, dtype=np.int64)
    wake, breaks, coef = model._aero_args
    heights, table, has_wind = model._wind_args
    kernel = integrate_batch_3d if (parallel and n > 1) else integrate_batch_3d_serial
    kernel(
        inputs.y0,
        inputs.constants,
        inputs.params,
        model._settings_array_3d,
        wake,
        breaks,
        coef,
        heights,
        table,
        has_wind,
        out,
        status,
        reason,
    )
    return _results(model, out, status, reason)


@dataclass(frozen=True)
class Trajectory3D:
    """A recorded 3-D fall, one row per accepted step (world ENU of the origin).

    ``state`` and ``derivative`` are the kernel's frame state and its rate at each row, so
    :meth:`resampled` evaluates the integrator's cubic Hermite continuous extension.
    """

    t_s: np.ndarray  # (n,)
    position_enu_m: np.ndarray  # (n, 3)
    velocity_enu_m_s: np.ndarray  # (n, 3), Earth-relative
    body_axis_enu: np.ndarray  # (n, 3), unit
    alpha_rad: np.ndarray  # (n,) continuous air-relative angle of attack
    attitude_rad: np.ndarray  # (n,) continuous pitch attitude
    height_m: np.ndarray  # (n,) ellipsoidal height
    state: np.ndarray  # (n, 12), frame components
    derivative: np.ndarray  # (n, 12)
    frame: Frame
    constants: np.ndarray  # (N_RELEASE,) the member's release constants
    settings_3d: np.ndarray  # the kernel settings (to observe resampled states)
    wind_heights: np.ndarray
    wind_table: np.ndarray
    has_wind: bool

    @classmethod
    def from_states(  # type: ignore[no-untyped-def]
        cls, t, state, derivative, frame, constants, settings_3d, wind_heights, wind_table, has_wind
    ) -> Trajectory3D:
        """Positions, vectors, heights and the observed angles of frame states (n, 12)."""
        position = state[:, 0:3] + constants[layout.C_ORIGIN : layout.C_ORIGIN + 3]
        angles = np.empty((state.shape[0], 2))
        observe_path(
            np.ascontiguousarray(state),
            constants,
            settings_3d,
            wind_heights,
            wind_table,
            has_wind,
            angles,
        )
        axis = state[:, 6:9] / np.linalg.norm(state[:, 6:9], axis=1)[:, None]
        _, _, height = frame.geodetic(position)
        return cls(
            t_s=t,
            position_enu_m=frame.enu_points(position),
            velocity_enu_m_s=frame.enu_vectors(state[:, 3:6]),
            body_axis_enu=frame.enu_vectors(axis),
            alpha_rad=angles[:, 0],
            attitude_rad=angles[:, 1],
            height_m=np.asarray(height),
            state=state,
            derivative=derivative,
            frame=frame,
            constants=constants,
            settings_3d=settings_3d,
            wind_heights=wind_heights,
            wind_table=wind_table,
            has_wind=has_wind,
        )

    def resampled_alpha(self, max_interval_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The times and the continuous angle of attack of `resampled`, without the positions,
        vectors and heights it also converts: what the period of the fall needs (s, rad)."""
        if self.t_s.size < 2 or not max_interval_s > 0.0:
            return self.t_s, self.alpha_rad
        fine_t, state, _ = hermite_resample(
            self.t_s, self.state, self.derivative, max_interval_s, with_derivative=False
        )
        angles = np.empty((state.shape[0], 2))
        observe_path(
            np.ascontiguousarray(state),
            self.constants,
            self.settings_3d,
            self.wind_heights,
            self.wind_table,
            self.has_wind,
            angles,
        )
        return fine_t, angles[:, 0]

    def resampled(self, max_interval_s: float) -> Trajectory3D:
        """The same fall at the step times plus enough points between them that no two
        consecutive samples are more than ``max_interval_s`` apart (cubic Hermite)."""
        if self.t_s.size < 2 or not max_interval_s > 0.0:
            return self
        fine_t, state, rate = hermite_resample(
            self.t_s, self.state, self.derivative, max_interval_s
        )
        assert rate is not None
        return Trajectory3D.from_states(
            fine_t,
            state,
            rate,
            self.frame,
            self.constants,
            self.settings_3d,
            self.wind_heights,
            self.wind_table,
            self.has_wind,
        )


@dataclass(frozen=True)
class ReleaseForecast:
    """The forecast of one 3-D fall (world ENU of the origin; angles in degrees)."""

    status: str  # impact | no_impact | failed
    reason: str
    earth: str
    model: str
    wake: str
    impact_enu_m: np.ndarray | None  # (3,)
    impact_lat_deg: float | None
    impact_lon_deg: float | None
    downrange_m: float | None  # from below the release point (round: geodesic)
    fall_time_s: float | None
    end_time_s: float
    impact_speed_m_s: float | None
    impact_velocity_enu_m_s: np.ndarray | None  # (3,)
    apex_height_m: float
    mode: str
    period_s: float | None
    alpha_start_deg: float
    alpha_min_deg: float
    alpha_max_deg: float
    attitude_min_deg: float
    attitude_max_deg: float
    steps: int
    solve_time_s: float
    trajectory: Trajectory3D | None = field(default=None, repr=False)

    @property
    def impact(self) -> bool:
        return self.status == "impact"


def _downrange(model: FallModel, release_enu: np.ndarray, impact_enu: np.ndarray) -> float:
    """Ground distance from below the release point to the impact, m."""
    frame = model.frame
    if not frame.round:
        return float(math.hypot(*(impact_enu[:2] - release_enu[:2])))
    from geographiclib.geodesic import Geodesic

    lat, lon, _ = frame.geodetic(frame.points(np.vstack([release_enu, impact_enu])))
    line = Geodesic.WGS84.Inverse(float(lat[0]), float(lon[0]), float(lat[1]), float(lon[1]))
    return float(line["s12"])


def forecast_release(
    model: FallModel, release: Release, params: np.ndarray | None = None, record: bool = True
) -> ReleaseForecast:
    """Forecast one member's fall (``release.size`` must be 1) with its trajectory."""
    started = time.perf_counter()
    model.check_3d()
    if release.size != 1:
        raise ValueError(f"forecast_release takes one member, got {release.size}")
    inputs = kernel_inputs(model, release, params)
    out = np.zeros(layout.N_OUT_3D)
    rec = np.empty((MAX_STEPS_3D + 2 if record else 0, layout.N_RECORD_3D))
    wake, breaks, coef = model._aero_args
    heights, table, has_wind = model._wind_args
    status, reason, n_rec = integrate_one_3d(
        inputs.y0[0],
        inputs.constants[0],
        inputs.params[0],
        model._settings_array_3d,
        wake,
        breaks,
        coef,
        heights,
        table,
        has_wind,
        out,
        record,
        rec,
    )
    results = _results(
        model, out[None, :], np.array([status], dtype=np.int64), np.array([reason], dtype=np.int64)
    )
    trajectory = None
    if record:
        r = rec[:n_rec]
        trajectory = Trajectory3D.from_states(
            r[:, layout.W_TIME].copy(),
            r[:, layout.W_STATE : layout.W_STATE + 12].copy(),
            r[:, layout.W_DERIVATIVE : layout.W_DERIVATIVE + 12].copy(),
            model.frame,
            inputs.constants[0].copy(),
            model._settings_array_3d,
            heights,
            table,
            has_wind,
        )
    impacted = status == layout.STATUS_IMPACT
    mode = str(results.mode[0])
    impact_enu = results.impact_enu_m[0] if impacted else None
    velocity = results.impact_velocity_enu_m_s[0] if impacted else None
    period_s = None
    if trajectory is not None and trajectory.t_s.size >= 2:
        fine_t, fine_alpha = trajectory.resampled_alpha(max(trajectory.t_s[-1] / 4000.0, 1e-3))
        period_s = period(fine_t, fine_alpha, mode)
    return ReleaseForecast(
        status=layout.STATUS_NAMES[status],
        reason=layout.REASON_TEXT[reason],
        earth=model.settings.earth,
        model=model.settings.kind,
        wake=model.settings.wake,
        impact_enu_m=impact_enu,
        impact_lat_deg=float(results.impact_lat_deg[0]) if impacted else None,
        impact_lon_deg=float(results.impact_lon_deg[0]) if impacted else None,
        downrange_m=(
            _downrange(model, release.position_enu_m[0], impact_enu)
            if impact_enu is not None
            else None
        ),
        fall_time_s=float(out[layout.Q_TIME]) if impacted else None,
        end_time_s=float(out[layout.Q_TIME]),
        impact_speed_m_s=float(np.linalg.norm(velocity)) if velocity is not None else None,
        impact_velocity_enu_m_s=velocity,
        apex_height_m=float(out[layout.Q_APEX_HEIGHT]),
        mode=mode,
        period_s=period_s,
        alpha_start_deg=math.degrees(out[layout.Q_ALPHA_START]),
        alpha_min_deg=math.degrees(out[layout.Q_ALPHA_MIN]),
        alpha_max_deg=math.degrees(out[layout.Q_ALPHA_MAX]),
        attitude_min_deg=math.degrees(out[layout.Q_ATTITUDE_MIN]),
        attitude_max_deg=math.degrees(out[layout.Q_ATTITUDE_MAX]),
        steps=int(out[layout.Q_STEPS]),
        solve_time_s=time.perf_counter() - started,
        trajectory=trajectory,
    )


def symmetry_problem(model: FallModel, tolerance: float = 1e-6) -> str | None:
    """Why the 3-D model cannot take this body's aerodynamics (one line), or None.

    Alpha is unsigned in 3-D, so the body must be mirror-symmetric: wake ``signed`` is refused,
    and a table must have C_L and C_M odd and C_D even in alpha (each within ``tolerance`` of
    the column's largest magnitude, on a 0.5 deg grid of its splines).
    """
    if model.settings.wake == "signed":
        return (
            "model.wake: signed (negative drag for sin(alpha) < 0) needs a signed angle of "
            "attack; the 3-D model's is unsigned: use abs or off"
        )
    table = model.aero_table
    if table is None:
        return None
    from .aerodynamics import coefficients

    alpha = np.radians(np.arange(0.0, 180.0 + 1e-9, 0.5))
    ahead = coefficients(alpha, 0.0, 0.0, 0.0, 0.0, model.settings.wake, table)
    mirror = coefficients(2.0 * math.pi - alpha, 0.0, 0.0, 0.0, 0.0, model.settings.wake, table)
    for row, name, sign in ((0, "cl", -1.0), (1, "cd", 1.0), (2, "cm", -1.0)):
        scale = max(float(np.max(np.abs(ahead[row]))), 1e-12)
        worst = float(np.max(np.abs(ahead[row] - sign * mirror[row])))
        if worst > tolerance * scale:
            kind = "even" if sign > 0 else "odd"
            return (
                f"vehicle.aero_table: {name} is not {kind} in alpha (off by {worst:.3g} between "
                f"alpha and 360 - alpha); the 3-D model needs a mirror-symmetric body"
            )
    return None
