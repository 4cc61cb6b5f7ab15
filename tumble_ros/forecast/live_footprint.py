"""The live safety picture: IIP, per-state footprint and the rolling footprint.

One refresh = sample the debris ensemble around the current state, integrate it, take the
(containment, confidence) footprint of its dispersed members' impact points (member 0, the
nominal, is the IIP and not one of the i.i.d. draws the footprint's claim rests on), and add it
to the rolling union of the window. The same function serves the node (at
``footprint.rate_hz``), the command line (``tumble-forecast --ensemble``) and the safety-area
study. No ROS here.

The rolling union (`FootprintTracker`):

- Each refresh draws fresh members: its seed is `refresh_seed` of ``ensemble.seed`` and the
  state's stamp, so that a replay gives the same footprints and the union of a window gathers
  independent draws rather than the same one moved along.
- Time is the caller's clock (the node's ROS clock, simulated or not): `FootprintTracker.advance`
  at each tick drops the states older than the window and empties the union after a backward
  jump larger than the window, and says so.
- Look-ahead: a termination commanded now takes effect some time later, with the vehicle still
  under thrust. `lead_state` carries the newest state ``footprint.lead_s`` ahead with its
  measured acceleration; a refresh given that state adds its footprint to the union under the
  current stamp, so that the union covers the states from ``window_s`` behind to ``lead_s``
  ahead.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, TypeAlias

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from ..physics import FallModel
from .covariance import StateCovariance
from .dispersions import Dispersions
from .ensemble import EnsembleMembers, sample_members
from .footprint import FootprintResult, RollingFootprint, containment_polygon
from .geodesy import GeodeticOrigin
from .geojson import footprint_geojson
from .planar_state import VehicleState
from .world_fall import EnsembleImpacts, integrate_ensemble

Footprint: TypeAlias = Polygon | MultiPolygon
#: Runs the batch kernel of an ensemble: ``integrate(model, members)``.
Integrate: TypeAlias = Callable[[FallModel, EnsembleMembers], EnsembleImpacts]
#: Called between the stages of a refresh; may block (to let more urgent work go first).
Pause: TypeAlias = Callable[[], object]


def _no_pause() -> None:
    return None


class TimedPause:
    """A `Pause` that adds up the time spent in it, so that a stage's time can leave it out.

    Parameters
    ----------
    pause : callable
        The pause to time.
    """

    def __init__(self, pause: Pause) -> None:
        self._pause = pause
        self.paused_s = 0.0

    def __call__(self) -> None:
        began = time.perf_counter()
        self._pause()
        self.paused_s += time.perf_counter() - began


@dataclass(frozen=True)
class FootprintSettings:
    """How the footprint is drawn around the ensemble's impacts (``footprint.*``).

    Attributes
    ----------
    containment, confidence : float
        The footprint holds at least ``containment`` of the impact distribution with at least
        ``confidence`` (`~tumble_ros.forecast.footprint.containment_polygon`).
    margin_m : float
        Buffer around the hull, m.
    hull : str
        "convex" or "concave".
    concave_ratio : float
        The concave hull's ratio.
    window_s : float
        The rolling union's reach back, s.
    ensemble_size : int
        Members of the live footprint's ensemble, the nominal included.
    lead_s : float
        How far ahead of the newest state the rolling union also reaches, s.
    rtol : float or None
        Relative tolerance of the ensemble's integration (`footprint_model`); None: the
        model's own.
    """

    containment: float = 0.997
    confidence: float = 0.95
    margin_m: float = 0.0
    hull: str = "convex"
    concave_ratio: float = 0.3
    window_s: float = 10.0
    ensemble_size: int = 2000
    lead_s: float = 2.0
    rtol: float | None = None

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> FootprintSettings:
        return cls(
            containment=float(params["footprint.containment"]),
            confidence=float(params["footprint.confidence"]),
            margin_m=float(params["footprint.margin_m"]),
            hull=str(params["footprint.hull"]),
            concave_ratio=float(params["footprint.concave_ratio"]),
            window_s=float(params["footprint.window_s"]),
            ensemble_size=int(params["footprint.ensemble_size"]),
            lead_s=float(params["footprint.lead_s"]),
            rtol=float(params["footprint.rtol"]),
        )


@functools.lru_cache(maxsize=8)
def _with_rtol(model: FallModel, rtol: float) -> FallModel:
    return model.with_settings(rtol=rtol)


def footprint_model(model: FallModel, settings: FootprintSettings) -> FallModel:
    """The model the footprint's ensemble is integrated with: ``model`` at the footprint's
    tolerance ``settings.rtol`` (``footprint.rtol``; None keeps the model's).

    The footprint's claim is about the computed impacts, whose integration error (the
    impacts move by metres or less) is far below the footprint's own sampling error (the
    polygon's edge moves by tens of metres between ensembles), so its thousands of members need
    not be integrated as tightly as a termination's one forecast (docs/footprint.md gives the
    measured differences).
    """
    if settings.rtol is None or settings.rtol == model.settings.rtol:
        return model
    return _with_rtol(model, settings.rtol)


def stamp_ns(stamp_s: float) -> int:
    """A stamp in integer nanoseconds (the rounding of ``stamp_s * 1e9``): the same float
    always gives the same integer, so a replayed stamp gives the same seed."""
    return round(float(stamp_s) * 1e9)


def refresh_seed(base_seed: int, stamp_ns: int, stream: int = 0) -> int:
    """The seed of one refresh's ensemble: numpy's SeedSequence of the base seed and the stamp.

    Neighbouring stamps give independent streams; the same stamp always gives the same seed.

    Parameters
    ----------
    base_seed : int
        ``ensemble.seed``, >= 0.
    stamp_ns : int
        The state's stamp, ns (any sign: it is taken modulo 2**64).
    stream : int, optional
        Tells apart the ensembles of one refresh: 0 the current state, 1 its look-ahead.

    Returns
    -------
    int
        In [0, 2**63).
    """
    entropy = [int(base_seed), int(stamp_ns) % 2**64, int(stream)]
    words = np.random.SeedSequence(entropy).generate_state(2, np.uint32)
    return (int(words[0]) << 31) ^ int(words[1])


def measured_acceleration(states: Sequence[VehicleState]) -> np.ndarray:
    """The vehicle's acceleration, m/s^2: the least-squares slope of velocity over time.

    For two states it is their finite difference of velocity; for more, the slope of the
    straight line through all of their velocities (exact for a constant acceleration, and it
    averages the noise of the samples).

    Parameters
    ----------
    states : sequence of VehicleState
        Recent states, in any order, with at least two distinct stamps.

    Raises
    ------
    ValueError
        With fewer than two distinct stamps, or a velocity or stamp that is not finite.
    """
    stamps = np.array([state.stamp_s for state in states], dtype=np.float64)
    velocities = np.array([state.velocity_m_s for state in states], dtype=np.float64)
    if stamps.size < 2 or not np.all(np.isfinite(stamps)) or np.ptp(stamps) <= 0.0:
        raise ValueError(
            f"the acceleration needs states at two or more instants, got stamps {stamps.tolist()}"
        )
    if not np.all(np.isfinite(velocities)):
        raise ValueError("the acceleration needs finite velocities")
    offsets = stamps - stamps.mean()
    return np.asarray(offsets @ (velocities - velocities.mean(axis=0)) / (offsets @ offsets))


def lead_state(states: Sequence[VehicleState], lead_s: float) -> VehicleState:
    """The newest state carried ``lead_s`` ahead, still under thrust: at constant acceleration.

    The acceleration is `measured_acceleration` of the states; position p + v dt + a dt^2 / 2,
    velocity v + a dt; attitude and angular velocity are held (over the seconds of a command
    delay the vehicle's attitude control holds its attitude). Not the unpowered fall model: a
    vehicle terminated after the delay has thrusted through it.

    Parameters
    ----------
    states : sequence of VehicleState
        Recent states (see `measured_acceleration`); the newest is carried ahead.
    lead_s : float
        How far ahead, s, >= 0.

    Returns
    -------
    VehicleState
        Stamped ``newest.stamp_s + lead_s``; the newest state itself at ``lead_s = 0``.

    Raises
    ------
    ValueError
        If ``lead_s`` is negative or not finite, or the acceleration cannot be measured.
    """
    lead = float(lead_s)
    if not (math.isfinite(lead) and lead >= 0.0):
        raise ValueError(f"footprint.lead_s must be finite and >= 0, got {lead_s!r}")
    newest = max(states, key=lambda state: state.stamp_s)
    if lead == 0.0:
        return newest
    acceleration = measured_acceleration(states)
    return VehicleState(
        stamp_s=newest.stamp_s + lead,
        position_m=newest.position_m + newest.velocity_m_s * lead + 0.5 * acceleration * lead**2,
        velocity_m_s=newest.velocity_m_s + acceleration * lead,
        orientation_xyzw=newest.orientation_xyzw,
        angular_velocity_rad_s=newest.angular_velocity_rad_s,
    )


@dataclass(frozen=True)
class EnsembleFootprint:
    """An ensemble forecast for one state, with its containment polygon."""

    stamp_s: float
    members: EnsembleMembers
    impacts: EnsembleImpacts
    footprint: FootprintResult
    ensemble_time_s: float
    hull_time_s: float

    @property
    def iip_enu_m(self) -> np.ndarray | None:
        """The nominal body's impact point (member 0), or None without an impact."""
        return self.impacts.impact_enu_m[0].copy() if self.impacts.impacted[0] else None

    @property
    def iip_fall_time_s(self) -> float | None:
        """The nominal body's fall time, s, or None without an impact."""
        return float(self.impacts.fall_time_s[0]) if self.impacts.impacted[0] else None


def ensemble_footprint(
    model: FallModel,
    state: VehicleState,
    dispersions: Dispersions,
    size: int,
    seed: int,
    settings: FootprintSettings,
    previous_axis: np.ndarray | None = None,
    *,
    covariance: StateCovariance | None = None,
    integrate: Integrate = integrate_ensemble,
    pause: Pause = _no_pause,
) -> EnsembleFootprint:
    """Sample and integrate the ensemble around ``state`` and draw its footprint.

    Parameters
    ----------
    model : FallModel
        The fall model.
    state : VehicleState
        The state the members are dispersed around.
    dispersions : Dispersions
        What varies between members.
    size, seed : int
        Members (member 0 the nominal) and the seed of their sampling. The footprint is drawn
        around members 1 .. size - 1, the dispersed ones.
    settings : FootprintSettings
        How the polygon is drawn (containment, confidence, margin, hull), and the tolerance
        the members are integrated at (`footprint_model`).
    previous_axis : numpy.ndarray, shape (3,), optional
        The last usable plane axis, for a vertical rise.
    covariance : StateCovariance, optional
        The state's covariance to draw the state errors from
        (`~tumble_ros.forecast.covariance.select_state_covariance`); None: the
        ``ensemble.*_sigma`` parameters.
    integrate : callable, optional
        ``integrate(model, members)``: runs the batch kernel (default
        `~tumble_ros.forecast.world_fall.integrate_ensemble`, on the calling thread); a caller
        may run it elsewhere, e.g. on a thread of lower priority.
    pause : callable, optional
        Called between the stages (sampling, integration, polygon); it may block, so that a
        caller can let more urgent work have the interpreter. Its wait is not timed.

    Returns
    -------
    EnsembleFootprint
    """
    started = time.perf_counter()
    model = footprint_model(model, settings)
    members = sample_members(model, state, dispersions, size, seed, previous_axis, covariance)
    sampled = time.perf_counter()
    pause()
    resumed = time.perf_counter()
    impacts = integrate(model, members)
    integrated = time.perf_counter()
    # As forecast_ensemble: the solve time covers the sampling and the integration.
    impacts = replace(impacts, solve_time_s=(sampled - started) + (integrated - resumed))
    pause()
    hull_started = time.perf_counter()
    # The dispersed members only: i.i.d. draws, which the footprint's claim rests on (NaN rows,
    # members without an impact, are counted there as not contained).
    footprint = containment_polygon(
        impacts.impact_enu_m[1:, :2],
        containment=settings.containment,
        confidence=settings.confidence,
        margin_m=settings.margin_m,
        hull=settings.hull,  # type: ignore[arg-type]
        concave_ratio=settings.concave_ratio,
    )
    return EnsembleFootprint(
        stamp_s=state.stamp_s,
        members=members,
        impacts=impacts,
        footprint=footprint,
        ensemble_time_s=impacts.solve_time_s,
        hull_time_s=time.perf_counter() - hull_started,
    )


@dataclass(frozen=True)
class FootprintRefresh:
    """One refresh of the live picture.

    Attributes
    ----------
    current : EnsembleFootprint
        The ensemble and footprint of the state refreshed.
    lead : EnsembleFootprint or None
        Those of its look-ahead state (`lead_state`), when one was given.
    rolling : shapely.Polygon or shapely.MultiPolygon or None
        The union of the window's footprints (each state's with its look-ahead's), ENU m.
    states_in_window : int
        States in the union.
    union_time_s, total_time_s : float
        Wall time of the union, and of the whole refresh without the pauses, s.
    reset : bool
        Whether the clock went back by more than the window at this refresh, emptying the
        union before this state was added.
    """

    current: EnsembleFootprint
    rolling: Footprint | None
    states_in_window: int
    union_time_s: float
    total_time_s: float
    lead: EnsembleFootprint | None = None
    reset: bool = False

    @property
    def confidence_achieved(self) -> float:
        """The lower of the current and the look-ahead footprints' achieved confidences."""
        achieved = self.current.footprint.confidence_achieved
        if self.lead is not None:
            achieved = min(achieved, self.lead.footprint.confidence_achieved)
        return achieved

    @property
    def warnings(self) -> tuple[str, ...]:
        """The footprints' warnings, the look-ahead's marked as such."""
        lead = () if self.lead is None else self.lead.footprint.warnings
        return self.current.footprint.warnings + tuple(f"look-ahead: {w}" for w in lead)


class FootprintTracker:
    """Keeps the rolling footprint over the states of the last ``window_s`` seconds.

    Parameters
    ----------
    window_s : float
        How far back the union reaches, s, > 0.
    """

    def __init__(self, window_s: float) -> None:
        self._rolling = RollingFootprint(window_s)

    @property
    def window_s(self) -> float:
        return self._rolling.window_s

    @window_s.setter
    def window_s(self, value: float) -> None:
        self._rolling.window_s = value

    def advance(self, now_s: float) -> bool:
        """Move the window to the clock's reading ``now_s``, s (`RollingFootprint.advance`).

        Returns
        -------
        bool
            True if the clock jumped back by more than the window and the union was emptied.
        """
        return self._rolling.advance(now_s)

    def refresh(
        self,
        model: FallModel,
        state: VehicleState,
        dispersions: Dispersions,
        size: int,
        seed: int,
        settings: FootprintSettings,
        previous_axis: np.ndarray | None = None,
        *,
        now_s: float | None = None,
        lead: VehicleState | None = None,
        covariance: StateCovariance | None = None,
        integrate: Integrate = integrate_ensemble,
        pause: Pause = _no_pause,
    ) -> FootprintRefresh:
        """Forecast the ensemble for ``state`` and fold its footprint into the window.

        Parameters
        ----------
        model, state, dispersions, size, settings, previous_axis
            As `ensemble_footprint`.
        seed : int
            The base seed (``ensemble.seed``): the state's ensemble is sampled with
            ``refresh_seed(seed, stamp_ns(state.stamp_s))``, its look-ahead's with stream 1.
        now_s : float, optional
            The clock at this tick, s: `advance` is called with it first.
        lead : VehicleState, optional
            The state ``footprint.lead_s`` ahead (`lead_state`); its footprint joins the
            union under ``state``'s stamp.
        covariance : StateCovariance, optional
            The state's covariance (`ensemble_footprint`), used for the look-ahead too.
        integrate, pause : callable, optional
            As `ensemble_footprint`; ``pause`` is also called before the union.
            ``total_time_s`` leaves out the time spent in ``pause``.
        """
        timed_pause = TimedPause(pause)
        started = time.perf_counter()
        self._rolling.window_s = settings.window_s
        reset = False if now_s is None else self._rolling.advance(now_s)
        stamp = stamp_ns(state.stamp_s)

        def forecast(at: VehicleState, stream: int) -> EnsembleFootprint:
            return ensemble_footprint(
                model,
                at,
                dispersions,
                size,
                refresh_seed(seed, stamp, stream),
                settings,
                previous_axis,
                covariance=covariance,
                integrate=integrate,
                pause=timed_pause,
            )

        current = forecast(state, 0)
        ahead = None
        if lead is not None:
            timed_pause()
            ahead = forecast(lead, 1)
        timed_pause()
        union_started = time.perf_counter()
        polygons = [current.footprint.polygon]
        if ahead is not None:
            polygons.append(ahead.footprint.polygon)
        held = [polygon for polygon in polygons if polygon is not None]
        if held:
            merged = held[0] if len(held) == 1 else shapely.union_all(held)
            if isinstance(merged, Polygon | MultiPolygon):
                self._rolling.add(state.stamp_s, merged)
        rolling = self._rolling.union()
        finished = time.perf_counter()
        return FootprintRefresh(
            current=current,
            rolling=rolling,
            states_in_window=len(self._rolling),
            union_time_s=finished - union_started,
            total_time_s=finished - started - timed_pause.paused_s,
            lead=ahead,
            reset=reset,
        )


def refresh_geojson(
    refresh: FootprintRefresh,
    origin: GeodeticOrigin,
    model_kind: str,
    settings: FootprintSettings,
    ground_up_m: float = 0.0,
    *,
    earth: str | None = None,
    ground_height_m: float | None = None,
) -> dict[str, Any]:
    """The GeoJSON FeatureCollection of a refresh (footprint, IIP, latest impact points).

    ``ground_up_m`` is the flat ground's world z (``ground_altitude_m - origin.altitude_m``);
    on the round Earth ``ground_height_m`` (``ground_altitude_m``) puts the footprint on the
    ellipsoid's ground (`footprint_geojson`). ``earth`` goes into the properties when given.
    """
    current = refresh.current
    impacts = current.impacts
    properties = {
        "stamp_s": current.stamp_s,
        "window_s": settings.window_s,
        "states_in_window": refresh.states_in_window,
        "ensemble_size": impacts.size,
        "members_failed": int(np.count_nonzero(impacts.failed)),
        "members_without_impact": int(np.count_nonzero(~impacts.impacted)),
        "containment": settings.containment,
        "confidence": settings.confidence,
        "confidence_achieved": refresh.confidence_achieved,
        "warnings": list(refresh.warnings),
        "margin_m": settings.margin_m,
        "model": model_kind,
        "fall_modes": impacts.mode_counts(),
    }
    if earth is not None:
        properties["earth"] = earth
    return footprint_geojson(
        origin,
        refresh.rolling,
        current.iip_enu_m,
        impacts.impact_enu_m[impacts.impacted],
        properties,
        ground_up_m=ground_up_m,
        ground_height_m=ground_height_m,
    )
