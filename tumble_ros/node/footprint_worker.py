"""One refresh of the live safety picture: what the footprint worker process computes.

A refresh samples and integrates the debris ensemble (``footprint.ensemble_size`` members) around
the vehicle state at a tick, takes the containment polygon of the impacts and folds it into the
rolling union of the last ``footprint.window_s`` (:mod:`tumble_ros.forecast.live_footprint`), and
writes the result's GeoJSON (:func:`compute_update`, giving a :class:`FootprintUpdate`).
:class:`FootprintConfig` is what a refresh is made with, built from the node's configuration and
sent to the worker process as it is (plain picklable data).

Parameters take effect at the next refresh. A change of ``footprint.window_s`` only re-trims the
union; a change of anything else a held footprint depends on (model, vehicle, ground, origin,
``ensemble.*``, the footprint's ensemble size, containment, margin, hull) starts the union
afresh (:attr:`FootprintConfig.union_key`), so that it never mixes footprints of two definitions.

The process, its client in the node and the ticks are :mod:`tumble_ros.node.live_worker`'s. No
ROS here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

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
from tumble_ros.forecast.planar_state import FloatArray
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.forecast.termination_ensemble import EnsembleSpec
from tumble_ros.forecast.termination_record import finite_or_none, parameters_hash
from tumble_ros.forecast.world_fall import integrate_ensemble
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
    """

    rate_hz: float
    ensemble: EnsembleSpec
    settings: FootprintSettings
    model: FallModel
    origin: GeodeticOrigin
    union_key: str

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

    @property
    def stamp_s(self) -> float:
        """The state's instant, s: the stamp of every message of this refresh."""
        return self.lookup.stamp_s

    @property
    def iip_enu_m(self) -> FloatArray | None:
        """The nominal body's impact point (member 0), world frame, m; None without one."""
        return self.refresh.current.iip_enu_m

    @property
    def iip_fall_time_s(self) -> float | None:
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
    integrate: Integrate = integrate_ensemble,
    pause: Pause = lambda: None,
) -> FootprintUpdate:
    """One refresh: the ensemble around ``lookup.state``, folded into ``tracker``; its GeoJSON.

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
        When the refresh started, s (ROS clock).
    now_s : callable
        The ROS clock, s, for the end of the computation.
    previous_axis : numpy.ndarray, shape (3,), optional
        The last usable plane axis, for a vertical rise.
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
    refresh = tracker.refresh(
        config.model,
        lookup.state,
        ensemble.dispersions,
        settings.ensemble_size,  # the live footprint's own size (footprint.ensemble_size)
        ensemble.seed,  # the base seed: each state's ensemble has its own (refresh_seed)
        replace(settings, window_s=max(settings.window_s, MIN_WINDOW_S)),
        previous_axis,
        integrate=integrate,
        pause=timed_pause,
    )
    iip_fall_time = refresh.current.iip_fall_time_s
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
            "iip_fall_time_s": finite_or_none(iip_fall_time),
            "iip_impact_stamp_s": None
            if iip_fall_time is None
            else finite_or_none(lookup.stamp_s + iip_fall_time),
            "footprint_parts": _parts(refresh.rolling),
        },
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
    )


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
