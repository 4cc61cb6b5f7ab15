"""The live safety picture: IIP, per-state footprint and the rolling footprint.

One refresh = sample the debris ensemble around the current state, integrate it,
take the containment polygon of its impact points, and add it to the rolling union of
the window. The same function serves the node (at ``footprint.rate_hz``), the command
line (``tumble-forecast --ensemble``) and the safety-area study. No ROS here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any, TypeAlias

import numpy as np
from shapely.geometry import MultiPolygon, Polygon

from ..physics import FallModel
from .ensemble import (
    Dispersions,
    EnsembleImpacts,
    EnsembleMembers,
    integrate_ensemble,
    sample_members,
)
from .footprint import FootprintResult, RollingFootprint, containment_polygon
from .geodesy import GeodeticOrigin
from .geojson import footprint_geojson
from .planar_state import VehicleState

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
    """How the footprint is drawn around the ensemble's impacts (``footprint.*``)."""

    containment: float = 0.997
    margin_m: float = 0.0
    hull: str = "convex"
    concave_ratio: float = 0.3
    window_s: float = 10.0

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> FootprintSettings:
        return cls(
            containment=float(params["footprint.containment"]),
            margin_m=float(params["footprint.margin_m"]),
            hull=str(params["footprint.hull"]),
            concave_ratio=float(params["footprint.concave_ratio"]),
            window_s=float(params["footprint.window_s"]),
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
        Members (member 0 the nominal) and the seed of their sampling.
    settings : FootprintSettings
        How the polygon is drawn.
    previous_axis : numpy.ndarray, shape (3,), optional
        The last usable plane axis, for a vertical rise.
    integrate : callable, optional
        ``integrate(model, members)``: runs the batch kernel (default
        `~tumble_ros.forecast.ensemble.integrate_ensemble`, on the calling thread); a caller
        may run it elsewhere, e.g. on a thread of lower priority.
    pause : callable, optional
        Called between the stages (sampling, integration, polygon); it may block, so that a
        caller can let more urgent work have the interpreter. Its wait is not timed.

    Returns
    -------
    EnsembleFootprint
    """
    started = time.perf_counter()
    members = sample_members(model, state, dispersions, size, seed, previous_axis)
    sampled = time.perf_counter()
    pause()
    resumed = time.perf_counter()
    impacts = integrate(model, members)
    integrated = time.perf_counter()
    # As forecast_ensemble: the solve time covers the sampling and the integration.
    impacts = replace(impacts, solve_time_s=(sampled - started) + (integrated - resumed))
    pause()
    hull_started = time.perf_counter()
    footprint = containment_polygon(
        impacts.impact_enu_m[:, :2],
        containment=settings.containment,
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
    """One refresh of the live picture."""

    current: EnsembleFootprint
    rolling: Footprint | None
    states_in_window: int
    union_time_s: float
    total_time_s: float


class FootprintTracker:
    """Keeps the rolling footprint over the states of the last ``window_s`` seconds."""

    def __init__(self, window_s: float) -> None:
        self._rolling = RollingFootprint(window_s)

    @property
    def window_s(self) -> float:
        return self._rolling.window_s

    @window_s.setter
    def window_s(self, value: float) -> None:
        self._rolling.window_s = value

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
        integrate: Integrate = integrate_ensemble,
        pause: Pause = _no_pause,
    ) -> FootprintRefresh:
        """Forecast the ensemble for ``state`` and fold its footprint into the window.

        ``integrate`` and ``pause`` are `ensemble_footprint`'s; ``pause`` is also called
        before the union. ``total_time_s`` leaves out the time spent in ``pause``.
        """
        timed_pause = TimedPause(pause)
        started = time.perf_counter()
        self._rolling.window_s = settings.window_s
        current = ensemble_footprint(
            model,
            state,
            dispersions,
            size,
            seed,
            settings,
            previous_axis,
            integrate=integrate,
            pause=timed_pause,
        )
        timed_pause()
        union_started = time.perf_counter()
        self._rolling.add(state.stamp_s, current.footprint.polygon)
        rolling = self._rolling.union()
        finished = time.perf_counter()
        return FootprintRefresh(
            current=current,
            rolling=rolling,
            states_in_window=len(self._rolling),
            union_time_s=finished - union_started,
            total_time_s=finished - started - timed_pause.paused_s,
        )


def refresh_geojson(
    refresh: FootprintRefresh,
    origin: GeodeticOrigin,
    model_kind: str,
    settings: FootprintSettings,
    ground_altitude_m: float = 0.0,
) -> dict[str, Any]:
    """The GeoJSON FeatureCollection of a refresh (footprint, IIP, latest impact points)."""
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
        "margin_m": settings.margin_m,
        "model": model_kind,
        "fall_modes": impacts.mode_counts(),
    }
    return footprint_geojson(
        origin,
        refresh.rolling,
        current.iip_enu_m,
        impacts.impact_enu_m[impacts.impacted],
        properties,
        ground_up_m=ground_altitude_m,
    )
