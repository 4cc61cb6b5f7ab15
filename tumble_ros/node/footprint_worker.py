"""One refresh of the live safety picture: what the footprint worker process computes.

A refresh samples and integrates the debris ensemble (``footprint.ensemble_size`` members) around
the vehicle state at a tick, and around that state ``footprint.lead_s`` ahead, takes the
containment polygons of their impacts and folds them into the rolling union of the last
``footprint.window_s`` of the node's clock (:mod:`tumble_ros.forecast.live_footprint`), makes its
decisions (the vacuum IIP, the limits, the casualty expectation:
:mod:`tumble_ros.node.live_decisions`) and writes the result's GeoJSON (:func:`compute_update`,
giving a :class:`FootprintUpdate`).
:class:`FootprintConfig` is what a refresh is made with, built from the node's configuration and
sent to the worker process as it is (plain picklable data).

Parameters take effect at the next refresh. A change of ``footprint.window_s`` only re-trims the
union; a change of anything else a held footprint depends on (model, vehicle, ground, origin,
``ensemble.*``, the footprint's ensemble size, containment, confidence, margin, hull, look-ahead)
starts the union afresh (:attr:`FootprintConfig.union_key`), so that it never mixes footprints of two definitions.

The process, its client in the node and the ticks are :mod:`tumble_ros.node.live_worker`'s. No
ROS here.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from tumble_ros.forecast.catalogue import vehicle_reference_area_m2
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.geojson import to_json
from tumble_ros.forecast.live_footprint import (
    Footprint,
    FootprintRefresh,
    FootprintSettings,
    FootprintTracker,
    Integrate,
    Pause,
    TimedPause,
    refresh_geojson,
)
from tumble_ros.forecast.planar_state import FloatArray, VehicleState
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.forecast.termination_ensemble import EnsembleSpec
from tumble_ros.forecast.termination_record import parameters_hash
from tumble_ros.forecast.world_fall import integrate_ensemble
from tumble_ros.node.live_decisions import (
    DecisionSettings,
    RefreshDecisions,
    Times,
    decide,
    live_geojson,
)
from tumble_ros.node.resources import Resources
from tumble_ros.physics.fall import FallModel

#: The shortest rolling window, s: ``footprint.window_s = 0`` means the current state's own
#: footprint, which a window this short holds alone.
MIN_WINDOW_S = 1e-6
#: Parameters whose change keeps the union: they do not change a held state's footprint.
_KEEPING_THE_UNION = frozenset(
    {
        "footprint.rate_hz",
        "footprint.window_s",
        "state.max_age_s",
        "world_frame",
        "body_frame",
        "ensemble.size",  # the termination's ensemble
        "autostart",
        "audit.path",
        "audit.max_bytes",
        "audit.keep",
        "debug.inject_fault",
        # what the refreshes decide beside the footprint, not the footprint itself
        "iip.rate_hz",
        "limits.geojson",
        "limits.horizon_s",
        "limits.warning_s",
        "risk.population_geojson",
        "risk.limit",
    }
)


class ParameterSet(Protocol):
    """What the thread reads of the node's configuration (``PredictorConfig``)."""

    @property
    def values(self) -> Mapping[str, Any]: ...

    @property
    def model(self) -> FallModel: ...

    @property
    def origin(self) -> GeodeticOrigin: ...

    @property
    def resources(self) -> Resources: ...


@dataclass(frozen=True)
class FootprintConfig:
    """What one refresh is made with.

    Attributes
    ----------
    rate_hz : float
        Refreshes per second; 0 = off.
    ensemble : EnsembleSpec
        Seed and dispersions of the ensemble (its size is the termination's).
    settings : FootprintSettings
        Containment, confidence, margin, hull, window and the live ensemble's size
        (``footprint.*``).
    model : FallModel
        The fall model.
    origin : GeodeticOrigin
        The world frame's origin, for the GeoJSON.
    union_key : str
        Fingerprint of the parameters a held footprint depends on.
    decisions : DecisionSettings
        What the refreshes decide beside the footprint with (limits, population, risk limit):
        :mod:`tumble_ros.node.live_decisions`.
    """

    rate_hz: float
    ensemble: EnsembleSpec
    settings: FootprintSettings
    model: FallModel
    origin: GeodeticOrigin
    union_key: str
    decisions: DecisionSettings

    @classmethod
    def of(cls, parameters: ParameterSet) -> FootprintConfig:
        """From the node's configuration.

        Raises
        ------
        ValueError
            If the ``ensemble.*`` dispersions are inconsistent.
        """
        values = parameters.values
        return cls(
            rate_hz=float(values["footprint.rate_hz"]),
            ensemble=EnsembleSpec.from_parameters(values),
            settings=FootprintSettings.from_parameters(values),
            model=parameters.model,
            origin=parameters.origin,
            union_key=parameters_hash(
                {k: v for k, v in values.items() if k not in _KEEPING_THE_UNION}
            ),
            decisions=DecisionSettings.from_parameters(
                values,
                parameters.resources.limits,
                parameters.resources.population,
                vehicle_reference_area_m2(values),
            ),
        )

    @property
    def ground_altitude_m(self) -> float:
        """World z of the flat ground, m (``ground_altitude_m - origin.altitude_m``)."""
        return float(self.model.settings.ground_z_m)


def footprint_outline(footprint: Footprint | None) -> FloatArray:
    """One ring that holds the whole footprint, for a ``geometry_msgs/Polygon``.

    The exterior of a polygon (holes filled); for a union of parts that do not touch, the convex
    hull of the parts, which holds them all (a safety outline may cover more, never less). The
    exact union is the GeoJSON's.

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        East/north vertices, m, counter-clockwise, the first not repeated at the end; (0, 2)
        without a footprint.
    """
    if footprint is None or footprint.is_empty:
        return np.zeros((0, 2))
    outline = footprint.convex_hull if isinstance(footprint, MultiPolygon) else footprint
    if not isinstance(outline, Polygon) or outline.is_empty:
        return np.zeros((0, 2))
    ring = orient(Polygon(outline.exterior), sign=1.0).exterior
    return np.asarray(ring.coords, dtype=np.float64)[:-1, :2]


@dataclass(frozen=True, eq=False)
class FootprintUpdate:
    """One refresh, ready to publish.

    Attributes
    ----------
    seq : int
        Counts the refreshes made, from 1.
    refresh : FootprintRefresh
        The ensemble of the current state and the rolling union.
    lookup : StateAtInstant
        The state it was made for (at the instant the refresh started).
    started_stamp_s, computed_stamp_s : float
        When the refresh started and when its computation ended, s (ROS clock).
    refresh_time_s : float
        Wall time of the computation (ensemble, polygon, union, GeoJSON), s, without the pauses
        for terminations.
    outline_enu_m : numpy.ndarray, shape (n, 2)
        `footprint_outline` of the rolling union, m.
    ground_altitude_m : float
        World z of the ground, m.
    geojson : str
        The FeatureCollection (RFC 7946), compact JSON.
    decisions : RefreshDecisions
        The vacuum IIP, the limits and the risk of the refresh.
    reset : bool
        Whether the tick's clock had gone back by more than the window: the union was emptied
        (and the plane axis of the states before forgotten) before this state joined it.
    """

    seq: int
    refresh: FootprintRefresh
    lookup: StateAtInstant
    started_stamp_s: float
    computed_stamp_s: float
    refresh_time_s: float
    outline_enu_m: FloatArray
    ground_altitude_m: float
    geojson: str
    decisions: RefreshDecisions
    reset: bool = False

    @property
    def stamp_s(self) -> float:
        """The state's instant, s: the stamp of every message of this refresh."""
        return self.lookup.stamp_s

    @property
    def iip_drag_enu_m(self) -> FloatArray | None:
        """The drag-aware IIP: the nominal body's impact point (member 0), world frame, m;
        None without one."""
        return self.refresh.current.iip_enu_m

    @property
    def iip_drag_fall_time_s(self) -> float | None:
        """The nominal body's fall time, s; None without an impact."""
        return self.refresh.current.iip_fall_time_s


def compute_update(
    config: FootprintConfig,
    tracker: FootprintTracker,
    lookup: StateAtInstant,
    seq: int,
    started_stamp_s: float,
    now_s: Callable[[], float],
    previous_axis: FloatArray | None = None,
    *,
    lead: VehicleState | None = None,
    times: Times | None = None,
    integrate: Integrate = integrate_ensemble,
    pause: Pause = lambda: None,
) -> FootprintUpdate:
    """One refresh: the ensemble around ``lookup.state`` (and around ``lead``), folded into
    ``tracker`` on the tick's clock; its decisions (`~tumble_ros.node.live_decisions.decide`)
    and its GeoJSON.

    Parameters
    ----------
    config : FootprintConfig
        What to make it with.
    tracker : FootprintTracker
        The rolling union to fold it into.
    lookup : StateAtInstant
        The state.
    seq : int
        The refresh's number.
    started_stamp_s : float
        When the refresh started, s (ROS clock): the tick. The rolling window follows it
        (`FootprintTracker.advance`), and a jump back by more than the window empties it.
    now_s : callable
        The ROS clock, s, for the end of the computation.
    previous_axis : numpy.ndarray, shape (3,), optional
        The last usable plane axis, for a vertical rise.
    lead : VehicleState, optional
        The state ``footprint.lead_s`` ahead (`~tumble_ros.forecast.live_footprint.lead_state`):
        its footprint joins the union under ``lookup``'s stamp.
    times : mapping, optional
        Each limit area's time to violation as the node's alarm last had it, s, for the
        areas' colours in the GeoJSON.
    integrate : callable, optional
        Runs the ensemble's batch kernel (`FootprintTracker.refresh`); default on this thread.
    pause : callable, optional
        Called between the stages (sampling, integration, polygon, union, GeoJSON); it may
        block. ``refresh_time_s`` leaves its waits out.

    Raises
    ------
    StateError
        If the state is unusable.
    """
    timed_pause = TimedPause(pause)
    started = time.perf_counter()
    ensemble, settings = config.ensemble, config.settings
    tracker.window_s = max(settings.window_s, MIN_WINDOW_S)
    reset = tracker.advance(started_stamp_s)
    if reset:
        previous_axis = None  # the axis of the states before the clock went back
    refresh = tracker.refresh(
        config.model,
        lookup.state,
        ensemble.dispersions,
        settings.ensemble_size,  # the live footprint's own size (footprint.ensemble_size)
        ensemble.seed,  # the base seed: each state's ensemble has its own (refresh_seed)
        replace(settings, window_s=max(settings.window_s, MIN_WINDOW_S)),
        previous_axis,
        now_s=started_stamp_s,
        lead=lead,
        integrate=integrate,
        pause=timed_pause,
    )
    timed_pause()
    decisions = decide(
        config.decisions, settings, config.model, config.origin, refresh, lookup.state
    )
    timed_pause()
    model_settings = config.model.settings
    document = refresh_geojson(
        refresh,
        config.origin,
        model_settings.kind,
        settings,
        config.ground_altitude_m,
        earth=model_settings.earth,
        ground_height_m=(
            model_settings.ground_altitude_m if model_settings.earth == "round" else None
        ),
    )
    timed_pause()
    computed_stamp = now_s()
    refresh_time = time.perf_counter() - started - timed_pause.paused_s
    _add_properties(
        document,
        {
            "refresh_seq": seq,
            "refresh_started_s": started_stamp_s,
            "refresh_computed_s": computed_stamp,
            "refresh_time_s": refresh_time,
            "state_method": lookup.method,
            "lead_s": settings.lead_s if lead is not None else 0.0,
            "state_digest": state_digest(lookup.state, lead),
            "window_reset": reset,
            "footprint_parts": _parts(refresh.rolling),
        },
    )
    live_geojson(
        document,
        decisions,
        config.decisions,
        config.model.settings.ground_altitude_m,
        refresh.current.iip_fall_time_s,
        lookup.stamp_s,
        {} if times is None else times,
    )
    return FootprintUpdate(
        seq=seq,
        refresh=refresh,
        lookup=lookup,
        started_stamp_s=started_stamp_s,
        computed_stamp_s=computed_stamp,
        refresh_time_s=refresh_time,
        outline_enu_m=footprint_outline(refresh.rolling),
        ground_altitude_m=config.ground_altitude_m,
        geojson=to_json(document),
        decisions=decisions,
        reset=reset,
    )


def state_digest(state: VehicleState, lead: VehicleState | None = None) -> str:
    """Fingerprint of a refresh's input: sha256 of the float64 stamp, position, velocity,
    attitude and rate of its state (and of its look-ahead), first 16 hex digits.

    Two refreshes with the same digest, settings and seed draw the same ensembles: a replay can
    tell a footprint that differs because a state sample was lost on its way from one that
    differs for another reason.
    """
    digest = hashlib.sha256()
    for item in (state, lead):
        if item is None:
            continue
        digest.update(np.float64(item.stamp_s).tobytes())
        for values in (
            item.position_m,
            item.velocity_m_s,
            item.orientation_xyzw,
            item.angular_velocity_rad_s,
        ):
            digest.update(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return digest.hexdigest()[:16]


def _parts(footprint: Footprint | None) -> int:
    """How many separate polygons a footprint has."""
    if footprint is None or footprint.is_empty:
        return 0
    return len(footprint.geoms) if isinstance(footprint, MultiPolygon) else 1


def _add_properties(document: dict[str, Any], extra: Mapping[str, Any]) -> None:
    """Add properties to a FeatureCollection and to each of its features."""
    document.setdefault("properties", {}).update(extra)
    for feature in document.get("features", []):
        feature.setdefault("properties", {}).update(extra)
