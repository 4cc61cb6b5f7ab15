"""Forecasting the fall of one body or a batch: the physics core's public API.

:class:`FallModel` gathers the body, its aerodynamics, the model settings and the wind from
the parameter set. The planar kernels (a flat Earth in still air) integrate planar initial
conditions: :meth:`FallModel.forecast` one fall with its trajectory,
:meth:`FallModel.integrate_members` many members, each with its own parameters. The 3-D
tumbling body (a round Earth, or a flat one with wind: :attr:`FallModel.uses_3d`) integrates
releases in world ENU: :meth:`FallModel.forecast_release` and
:meth:`FallModel.integrate_releases` (``fall_3d.py``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import layout
from .aerodynamics import WAKE_MODES, AeroTable
from .body import Body
from .fall_3d import (
    ReleaseForecast,
    ReleaseResults,
    forecast_release,
    integrate_releases,
    release_path_rates,
    settings_array_3d,
    symmetry_problem,
)
from .fall_mode import classify, equilibrium_bracket, period, unstable_equilibria
from .fronts import integrate_batch, integrate_batch_serial, integrate_one
from .initial_conditions import flight_path_rates, model_state_vectors
from .release import Frame, Release
from .trajectory import Trajectory
from .wind import WindProfile

ROOTS = {"physical": layout.ROOT_PHYSICAL, "plus": layout.ROOT_PLUS, "minus": layout.ROOT_MINUS}
MODELS = {"exact": layout.MODEL_EXACT, "free_fall": layout.MODEL_FREE_FALL}
#: ``model.earth`` values; ``auto`` resolves to round for the exact model, flat for free fall.
EARTHS = ("auto", "round", "flat")

#: Absolute tolerance of each state component per unit of rtol (state units). Chosen with
#: bench/bench_core.py's mixed set: at rtol 1e-7 every member lands within 0.2 m of a
#: DOP853 rtol 1e-10 reference with the fewest steps (velocities dominate the step count).
_ABSOLUTE_SCALE = {
    (layout.MODEL_EXACT, layout.ROOT_PHYSICAL): (1e4, 1e4, 1e3, 1e3, 10.0, 1.0),
    (layout.MODEL_FREE_FALL, layout.ROOT_PHYSICAL): (1e4, 1e4, 10.0, 1.0, 1e3, 10.0),
    (layout.MODEL_FREE_FALL, layout.ROOT_PLUS): (1e4, 1e4, 10.0, 1.0, 0.1, 10.0),
    (layout.MODEL_FREE_FALL, layout.ROOT_MINUS): (1e4, 1e4, 10.0, 1.0, 0.1, 10.0),
}
#: Step budget per member (accepted + rejected); far above any real fall's needs.
MAX_STEPS = 200_000


@dataclass(frozen=True)
class InitialState:
    """Planar initial conditions at release (docs/model.md, section 1).

    Attributes
    ----------
    alpha0_rad : angle of attack, from the velocity to the body axis, rad.
    alphadot0_rad_s : d(alpha)/dt at t = 0 in both models, rad/s.
    speed_m_s : U0, m/s.
    gamma0_rad : flight-path angle, rad (positive up).
    x0_m : downrange, m.
    z0_m : height in world z, m (above the origin's ellipsoidal height).
    """

    alpha0_rad: float
    alphadot0_rad_s: float
    speed_m_s: float
    gamma0_rad: float
    x0_m: float = 0.0
    z0_m: float = 2000.0

    def as_array(self) -> np.ndarray:
        return np.array(
            [
                self.alpha0_rad,
                self.alphadot0_rad_s,
                self.speed_m_s,
                self.gamma0_rad,
                self.x0_m,
                self.z0_m,
            ],
            dtype=float,
        )


#: The paper's first base configuration (Table 2).
BASE_CONFIGURATION = InitialState(
    alpha0_rad=math.radians(85.0),
    alphadot0_rad_s=math.radians(0.5),
    speed_m_s=150.0,
    gamma0_rad=math.radians(80.0),
    x0_m=0.0,
    z0_m=2000.0,
)


@dataclass(frozen=True)
class ModelSettings:
    """How to integrate: model, root, wake, earth, gravity, ground, limits.

    ``earth`` is given as ``model.earth`` (``auto``, ``round`` or ``flat``) and holds the
    resolved earth model (``round`` or ``flat``) once built; ``earth_auto`` remembers ``auto``,
    so that a copy with another ``kind`` resolves it again. Heights are ellipsoidal:
    ``origin_altitude_m`` of world z = 0 and ``ground_altitude_m`` of the ground, in both
    models; on the flat Earth the ground is at world z = ``ground_z_m``. The round Earth also
    needs the origin's latitude and longitude (deg).
    """

    kind: str = "exact"
    root: str = "physical"
    wake: str = "abs"
    gravity_m_s2: float = 9.80665
    ground_altitude_m: float = 0.0
    origin_altitude_m: float = 0.0
    max_fall_time_s: float = 900.0
    rtol: float = 1e-7
    max_step_s: float = 0.0
    constant_density_kg_m3: float | None = None
    earth: str = "auto"
    latitude_deg: float = 0.0
    longitude_deg: float = 0.0
    earth_auto: bool = False

    def __post_init__(self) -> None:
        if self.kind not in MODELS:
            raise ValueError(f"model.kind: unknown model {self.kind!r}")
        if self.root not in ROOTS:
            raise ValueError(f"model.root: unknown root {self.root!r}")
        if self.wake not in WAKE_MODES:
            raise ValueError(f"model.wake: unknown wake {self.wake!r}")
        if self.earth not in EARTHS:
            raise ValueError(
                f"model.earth: must be one of {', '.join(EARTHS)} (got {self.earth!r})"
            )
        if self.earth == "auto" or self.earth_auto:
            object.__setattr__(self, "earth", "round" if self.kind == "exact" else "flat")
            object.__setattr__(self, "earth_auto", True)
        if self.earth == "round" and self.kind == "free_fall":
            raise ValueError(
                "model.earth: round is refused with model.kind free_fall: the free-fall model "
                "is the paper's flat-Earth approximation (use flat or auto)"
            )

    @property
    def ground_z_m(self) -> float:
        """The flat Earth's ground in world z, m: ground_altitude_m - origin_altitude_m."""
        return self.ground_altitude_m - self.origin_altitude_m

    @property
    def model_code(self) -> int:
        return MODELS[self.kind]

    @property
    def root_code(self) -> int:
        """The root actually used: the exact model has none (physical)."""
        return ROOTS[self.root] if self.kind == "free_fall" else layout.ROOT_PHYSICAL

    def as_array(self) -> np.ndarray:
        s = np.zeros(layout.N_SETTINGS)
        s[layout.S_GRAVITY] = self.gravity_m_s2
        s[layout.S_GROUND_Z] = self.ground_z_m
        s[layout.S_ORIGIN_ALTITUDE] = self.origin_altitude_m
        s[layout.S_MAX_TIME] = self.max_fall_time_s
        s[layout.S_RTOL] = self.rtol
        s[layout.S_MAX_STEP] = self.max_step_s
        s[layout.S_MAX_STEPS] = MAX_STEPS
        rho = self.constant_density_kg_m3
        s[layout.S_CONSTANT_DENSITY] = -1.0 if rho is None else rho
        scale = _ABSOLUTE_SCALE[(self.model_code, self.root_code)]
        s[layout.S_ATOL_0 : layout.S_ATOL_0 + 6] = np.asarray(scale) * self.rtol
        return s

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> ModelSettings:
        """From ``model.*``, the heights and the origin; ``model.earth: auto`` resolved."""
        return cls(
            kind=str(params["model.kind"]),
            root=str(params["model.root"]),
            wake=str(params["model.wake"]),
            gravity_m_s2=float(params["model.gravity_m_s2"]),
            ground_altitude_m=float(params["ground_altitude_m"]),
            origin_altitude_m=float(params["origin.altitude_m"]),
            max_fall_time_s=float(params["model.max_fall_time_s"]),
            rtol=float(params["model.rtol"]),
            max_step_s=float(params["model.max_step_s"]),
            earth=str(params.get("model.earth", "auto")),
            latitude_deg=float(params.get("origin.latitude_deg", 0.0)),
            longitude_deg=float(params.get("origin.longitude_deg", 0.0)),
        )


@dataclass(frozen=True)
class FallForecast:
    """The forecast of one fall."""

    status: str  # impact | no_impact | failed | below_ground
    reason: str
    model: str
    root: str | None
    wake: str
    impact_x_m: float | None
    fall_time_s: float | None
    end_time_s: float
    impact_speed_m_s: float | None
    apex_z_m: float
    mode: str
    period_s: float | None
    alpha_min_deg: float
    alpha_max_deg: float
    attitude_min_deg: float
    attitude_max_deg: float
    steps: int
    solve_time_s: float
    trajectory: Trajectory | None = field(default=None, repr=False)

    @property
    def impact(self) -> bool:
        return self.status == "impact"

    def to_json_dict(self) -> dict[str, Any]:
        """The JSON object of ``tumble-forecast --json`` (README, "Command line")."""
        return {
            "impact": self.impact,
            "impact_x_m": self.impact_x_m,
            "fall_time_s": self.fall_time_s,
            "apex_z_m": self.apex_z_m,
            "impact_speed_m_s": self.impact_speed_m_s,
            "mode": self.mode,
            "period_s": self.period_s,
            "alpha_min_deg": self.alpha_min_deg,
            "alpha_max_deg": self.alpha_max_deg,
            "attitude_min_deg": self.attitude_min_deg,
            "attitude_max_deg": self.attitude_max_deg,
            "model": self.model,
            "root": self.root,
            "wake": self.wake,
            "status": self.status,
            "reason": self.reason or None,
            "end_time_s": self.end_time_s,
            "steps": self.steps,
        }


@dataclass(frozen=True)
class BatchResult:
    """Raw results of a batch: one row of ``layout.O_*`` columns per member."""

    out: np.ndarray
    status: np.ndarray
    reason: np.ndarray
    mode: np.ndarray  # "RM" / "OM" per member

    @property
    def impacted(self) -> np.ndarray:
        return self.status == layout.STATUS_IMPACT

    @property
    def failed(self) -> np.ndarray:
        return self.status == layout.STATUS_FAILED


class FallModel:
    """A body, its aerodynamics, the model settings and the wind: what a forecast needs."""

    def __init__(
        self,
        body: Body,
        settings: ModelSettings,
        aero_table: AeroTable | None = None,
        wind: WindProfile | None = None,
    ) -> None:
        self.body = body
        self.settings = settings
        self.aero_table = aero_table
        self.wind = WindProfile.still() if wind is None else wind
        self._settings_array = settings.as_array()
        self._settings_array_3d = settings_array_3d(settings)
        self._equilibria = unstable_equilibria(body.cm_alpha, aero_table)
        heights, table = self.wind.kernel_arrays()
        self._wind_args = (heights, table, not self.wind.is_calm)
        self.frame = Frame.of(
            settings.earth == "round",
            settings.latitude_deg,
            settings.longitude_deg,
            settings.origin_altitude_m,
        )

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> FallModel:
        """Build from a validated parameter set (``tumble_ros.parameters``).

        ``wind.profile_csv`` ("" = still air) is read here; without sigma columns its
        dispersion is ``ensemble.wind_sigma_m_s`` at every height.
        """
        table_path = str(params.get("vehicle.aero_table", "") or "")
        table = AeroTable.from_csv(table_path) if table_path else None
        wind_path = str(params.get("wind.profile_csv", "") or "")
        wind = WindProfile.from_csv(wind_path) if wind_path else WindProfile.still()
        wind = wind.with_default_sigma(float(params.get("ensemble.wind_sigma_m_s", 0.0)))
        settings = ModelSettings.from_parameters(params)
        return cls(Body.from_parameters(dict(params)), settings, table, wind)

    def with_settings(self, **changes: Any) -> FallModel:
        return FallModel(self.body, replace(self.settings, **changes), self.aero_table, self.wind)

    def with_wind(self, wind: WindProfile) -> FallModel:
        return FallModel(self.body, self.settings, self.aero_table, wind)

    @property
    def uses_3d(self) -> bool:
        """The 3-D tumbling body is the model: a round Earth, or a flat one with wind.

        Otherwise (flat, still air, no wind dispersion) the planar kernels are the model,
        and :meth:`forecast` and :meth:`integrate_members` give it exactly.
        """
        return self.settings.earth == "round" or not self.wind.is_calm

    def check_3d(self) -> None:
        """Raise ValueError (one line) if the 3-D model cannot take this body's aerodynamics:
        wake ``signed`` or an aero table that is not mirror-symmetric (``fall_3d``)."""
        problem = symmetry_problem(self)
        if problem is not None:
            raise ValueError(problem)

    # -- arrays for the kernel -------------------------------------------------------
    @property
    def _aero_args(self) -> tuple[int, np.ndarray | None, np.ndarray | None]:
        """(wake mode, table breaks, table coefficients); None for analytic coefficients."""
        wake = WAKE_MODES[self.settings.wake]
        if self.aero_table is None:
            return wake, None, None
        return wake, self.aero_table.breaks, self.aero_table.coef

    def parameter_row(self) -> np.ndarray:
        """The nominal body as one row of per-member parameters (layout.P_*)."""
        b = self.body
        p = np.zeros(layout.N_PARAMS)
        p[layout.P_MASS] = b.mass_kg
        p[layout.P_AREA] = b.reference_area_m2
        p[layout.P_LENGTH] = b.length_m
        p[layout.P_INERTIA] = b.inertia_kg_m2
        p[layout.P_CL_ALPHA] = b.cl_alpha
        p[layout.P_CM_ALPHA] = b.cm_alpha
        p[layout.P_CD0] = b.cd0
        p[layout.P_K_INDUCED] = b.k_induced
        p[layout.P_CL_FACTOR] = 1.0
        p[layout.P_CD_FACTOR] = 1.0
        p[layout.P_CM_FACTOR] = 1.0
        p[layout.P_DENSITY_FACTOR] = 1.0
        return p

    def flight_path_rate(
        self, alpha0_rad: float, speed_m_s: float, gamma0_rad: float, z0_m: float
    ) -> float:
        """The model's own rate of its flight-path angle at t = 0, rad/s.

        Exact model: gamma'(0) = (L/m - g cos gamma)/U (eq. 1b). Free-fall model:
        delta'(0) = L/(m V) (eq. 9b), gravity being out of its equations of motion.
        ``alphadot0 = theta' - flight_path_rate`` turns a measured pitch rate into the
        d(alpha)/dt at t = 0 that both models take.
        """
        state = InitialState(alpha0_rad, 0.0, speed_m_s, gamma0_rad, 0.0, z0_m)
        return float(
            self.flight_path_rates(state.as_array()[None, :], self.parameter_row()[None, :])[0]
        )

    def flight_path_rates(self, states: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`flight_path_rate`: initial conditions (N, 6), parameters (N, P)."""
        wake, breaks, coef = self._aero_args
        rates = np.empty(states.shape[0])
        flight_path_rates(
            self.settings.model_code,
            np.ascontiguousarray(states, dtype=float),
            np.ascontiguousarray(params, dtype=float),
            self._settings_array,
            wake,
            breaks,
            coef,
            rates,
        )
        return rates

    def initial_vectors(self, states: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Model state vectors (N, 6) from initial conditions (N, 6) as InitialState.as_array."""
        wake, breaks, coef = self._aero_args
        y0 = np.empty((states.shape[0], layout.N_STATE))
        model_state_vectors(
            self.settings.model_code,
            self.settings.root_code,
            np.ascontiguousarray(states, dtype=float),
            np.ascontiguousarray(params, dtype=float),
            self._settings_array,
            wake,
            breaks,
            coef,
            y0,
        )
        return y0

    def path_rates(self, release: Release, params: np.ndarray | None = None) -> np.ndarray:
        """The 3-D model's Earth-relative flight-path-angle rate gamma'(0) per member, rad/s:
        ((v x dv/dt) . n) / U^2 at the release state (``alphadot0 = theta_e' - gamma'(0)``)."""
        return release_path_rates(self, release, params)

    # -- integration -----------------------------------------------------------------
    def integrate_releases(
        self, release: Release, params: np.ndarray | None = None, parallel: bool = True
    ) -> ReleaseResults:
        """Integrate N members of a 3-D release; parameters (N, N_PARAMS), nominal if None."""
        return integrate_releases(self, release, params, parallel)

    def forecast_release(
        self, release: Release, params: np.ndarray | None = None, record: bool = True
    ) -> ReleaseForecast:
        """Forecast one member of a 3-D release, with its trajectory when ``record``."""
        return forecast_release(self, release, params, record)

    def integrate_members(
        self, states: np.ndarray, params: np.ndarray | None = None, parallel: bool = True
    ) -> BatchResult:
        """Integrate N members with the planar kernel (a flat Earth in still air): initial
        conditions (N, 6) and parameters (N, N_PARAMS)."""
        states = np.ascontiguousarray(np.atleast_2d(states), dtype=float)
        n = states.shape[0]
        if params is None:
            params = np.repeat(self.parameter_row()[None, :], n, axis=0)
        params = np.ascontiguousarray(params, dtype=float)
        y0 = np.ascontiguousarray(self.initial_vectors(states, params))
        out = np.zeros((n, layout.N_OUT))
        status = np.zeros(n, dtype=np.int64)
        reason = np.zeros(n, dtype=np.int64)
        wake, breaks, coef = self._aero_args
        kernel = integrate_batch if (parallel and n > 1) else integrate_batch_serial
        kernel(
            y0,
            params,
            self._settings_array,
            self.settings.model_code,
            self.settings.root_code,
            wake,
            breaks,
            coef,
            out,
            status,
            reason,
        )
        mode = classify(
            states[:, 0], out[:, layout.O_ALPHA_MIN], out[:, layout.O_ALPHA_MAX], self._equilibria
        )
        return BatchResult(out=out, status=status, reason=reason, mode=mode)

    def forecast(self, state: InitialState, record: bool = True) -> FallForecast:
        """Forecast one fall from planar initial conditions with the planar kernel."""
        started = time.perf_counter()
        settings = self.settings
        root = settings.root if settings.kind == "free_fall" else None
        if state.z0_m < settings.ground_z_m:
            return self._below_ground(state, root, time.perf_counter() - started)
        p = self.parameter_row()
        y0 = self.initial_vectors(state.as_array()[None, :], p[None, :])[0]
        out = np.zeros(layout.N_OUT)
        rec = np.empty((MAX_STEPS + 2 if record else 0, layout.N_RECORD))
        wake, breaks, coef = self._aero_args
        status, reason, n_rec = integrate_one(
            y0,
            p,
            self._settings_array,
            settings.model_code,
            settings.root_code,
            wake,
            breaks,
            coef,
            out,
            record,
            rec,
        )
        trajectory = None
        if record:
            r = rec[:n_rec].copy()
            trajectory = Trajectory(
                t_s=r[:, layout.R_TIME],
                x_m=r[:, layout.R_STATE + 0],
                z_m=r[:, layout.R_STATE + 1],
                vx_m_s=r[:, layout.R_VX],
                vz_m_s=r[:, layout.R_VZ],
                alpha_rad=r[:, layout.R_ALPHA],
                attitude_rad=r[:, layout.R_ATTITUDE],
                state=r[:, layout.R_STATE : layout.R_STATE + 6],
                derivative=r[:, layout.R_DERIVATIVE : layout.R_DERIVATIVE + 6],
                model=settings.kind,
            )
        mode = str(
            classify(
                state.alpha0_rad, out[layout.O_ALPHA_MIN], out[layout.O_ALPHA_MAX], self._equilibria
            )[0]
        )
        impacted = status == layout.STATUS_IMPACT
        return FallForecast(
            status=layout.STATUS_NAMES[status],
            reason=layout.REASON_TEXT[reason],
            model=settings.kind,
            root=root,
            wake=settings.wake,
            impact_x_m=float(out[layout.O_X]) if impacted else None,
            fall_time_s=float(out[layout.O_TIME]) if impacted else None,
            end_time_s=float(out[layout.O_TIME]),
            impact_speed_m_s=float(math.hypot(out[layout.O_VX], out[layout.O_VZ]))
            if impacted
            else None,
            apex_z_m=float(out[layout.O_APEX_Z]),
            mode=mode,
            period_s=(period(trajectory.t_s, trajectory.alpha_rad, mode) if trajectory else None),
            alpha_min_deg=math.degrees(out[layout.O_ALPHA_MIN]),
            alpha_max_deg=math.degrees(out[layout.O_ALPHA_MAX]),
            attitude_min_deg=math.degrees(out[layout.O_ATTITUDE_MIN]),
            attitude_max_deg=math.degrees(out[layout.O_ATTITUDE_MAX]),
            steps=int(out[layout.O_STEPS]),
            solve_time_s=time.perf_counter() - started,
            trajectory=trajectory,
        )

    def _below_ground(self, state: InitialState, root: str | None, elapsed: float) -> FallForecast:
        alpha = math.degrees(state.alpha0_rad)
        attitude = math.degrees(state.alpha0_rad + state.gamma0_rad)
        return FallForecast(
            status="below_ground",
            reason=(
                f"initial height {state.z0_m:.1f} m is below the ground "
                f"({self.settings.ground_z_m:.1f} m)"
            ),
            model=self.settings.kind,
            root=root,
            wake=self.settings.wake,
            impact_x_m=None,
            fall_time_s=None,
            end_time_s=0.0,
            impact_speed_m_s=None,
            apex_z_m=state.z0_m,
            mode="OM",
            period_s=None,
            alpha_min_deg=alpha,
            alpha_max_deg=alpha,
            attitude_min_deg=attitude,
            attitude_max_deg=attitude,
            steps=0,
            solve_time_s=elapsed,
        )

    def equilibrium_bracket(self, alpha0_rad: float) -> tuple[float, float]:
        """Unstable equilibria around alpha0 that decide the fall mode, rad."""
        return equilibrium_bracket(alpha0_rad, self._equilibria)


def forecast_fall(model: FallModel, state: InitialState, record: bool = True) -> FallForecast:
    """Forecast one fall (see :meth:`FallModel.forecast`)."""
    return model.forecast(state, record=record)
