"""What a footprint refresh decides beside the footprint: no ROS, run in the worker process.

At each refresh of the rolling footprint (:func:`~tumble_ros.node.footprint_worker.compute_update`)
the worker process also computes, from the same state and ensemble (:func:`decide`):

- the vacuum IIP of the refresh's state (:func:`state_iip`, `tumble_ros.physics.iip`, the
  configured earth), for the GeoJSON's ``iip`` feature;
- the drag-aware IIP: member 0 of the ensemble, the nominal body (``debris/iip_drag``);
- each limit area's status against the rolling footprint, the nominal impact and that vacuum
  IIP (`~tumble_ros.forecast.limits.evaluate_limits`), and against the footprint and the
  nominal impact alone (``held``: the node combines those with the IIP's own track at the IIP's
  rate, :mod:`tumble_ros.node.live_iip`);
- the conditional casualty expectation of the dispersed members 1..N-1 with their piece
  classes (`~tumble_ros.forecast.risk.casualty_expectation`).

:func:`live_geojson` adds them to the refresh's FeatureCollection. Everything here is plain data,
so that it crosses the worker's pipe as it is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Polygon

from tumble_ros.forecast.alarm import overall_state
from tumble_ros.forecast.catalogue import DebrisCatalogue, intact_vehicle
from tumble_ros.forecast.ensemble import EnsembleMembers
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.geojson import DEGREE_DECIMALS, HEIGHT_DECIMALS, polygon_area_m2
from tumble_ros.forecast.limits import LimitSet, LimitStatus, evaluate_limits, limit_features
from tumble_ros.forecast.live_footprint import FootprintRefresh, FootprintSettings
from tumble_ros.forecast.planar_state import FloatArray, VehicleState
from tumble_ros.forecast.risk import PopulationSet, casualty_expectation
from tumble_ros.forecast.termination_record import finite_or_none
from tumble_ros.physics.fall import FallModel
from tumble_ros.physics.iip import VacuumImpact, vacuum_iip

#: Each area's time to violation as the node's alarm last had it, s (None: none within the
#: horizon), by name.
Times = Mapping[str, float | None]


@dataclass(frozen=True)
class StateIip:
    """The vacuum IIP of one vehicle state.

    Attributes
    ----------
    stamp_s : float
        The state's instant, s (ROS clock).
    impact : VacuumImpact
        Where it lands without air, or why it does not (``orbit``, ``escape``,
        ``below_ground``).
    """

    stamp_s: float
    impact: VacuumImpact

    @property
    def is_impact(self) -> bool:
        return self.impact.is_impact

    @property
    def enu_m(self) -> FloatArray | None:
        """The impact point, world ENU m, shape (3,); None without an impact."""
        return self.impact.impact_enu_m

    @property
    def fall_time_s(self) -> float | None:
        """From the state to the impact, s; None without an impact."""
        return self.impact.flight_time_s if self.is_impact else None

    @property
    def impact_stamp_s(self) -> float | None:
        """The instant of the impact, s (ROS clock); None without an impact."""
        fall = self.fall_time_s
        return None if fall is None else self.stamp_s + fall


def state_iip(model: FallModel, state: VehicleState) -> StateIip:
    """The classic vacuum IIP of a vehicle state over the configured earth.

    The state's position is in exact ENU of the origin and its velocity Earth-relative in the
    origin's ENU axes, as `~tumble_ros.physics.iip.vacuum_iip` takes them: the round Earth's
    Kepler conic, or the flat Earth's parabola under ``model.gravity_m_s2``.

    Raises
    ------
    ValueError
        If the state is not finite.
    """
    settings = model.settings
    impact = vacuum_iip(
        state.position_m,
        state.velocity_m_s,
        origin_latitude_deg=settings.latitude_deg,
        origin_longitude_deg=settings.longitude_deg,
        origin_altitude_m=settings.origin_altitude_m,
        ground_altitude_m=settings.ground_altitude_m,
        earth=settings.earth,
        gravity_m_s2=settings.gravity_m_s2,
    )
    return StateIip(float(state.stamp_s), impact)


@dataclass(frozen=True)
class DecisionSettings:
    """What the decisions are made with (plain data, sent to the worker process).

    Attributes
    ----------
    limits : LimitSet or None
        The areas of ``limits.geojson``; None without.
    population : PopulationSet or None
        The people of ``risk.population_geojson``; None without.
    risk_limit : float
        ``risk.limit``.
    warning_s : float
        ``limits.warning_s``: an area whose time to violation is below it is in warning, s.
    intact : DebrisCatalogue
        The vehicle falling whole: the piece each member stands for when the ensemble does not
        say which piece it drew.
    """

    limits: LimitSet | None
    population: PopulationSet | None
    risk_limit: float
    warning_s: float
    intact: DebrisCatalogue

    @classmethod
    def from_parameters(
        cls,
        values: Mapping[str, Any],
        limits: LimitSet | None,
        population: PopulationSet | None,
        vehicle_reference_area_m2: float,
    ) -> DecisionSettings:
        return cls(
            limits=limits,
            population=population,
            risk_limit=float(values["risk.limit"]),
            warning_s=float(values["limits.warning_s"]),
            intact=intact_vehicle(float(values["vehicle.mass_kg"]), vehicle_reference_area_m2),
        )


def member_pieces(
    members: EnsembleMembers, intact: DebrisCatalogue
) -> tuple[NDArray[np.int64], DebrisCatalogue]:
    """The piece class of each dispersed member (1..N-1) and the catalogue they index.

    An ensemble that draws its members from a debris catalogue says which piece each one is
    (``piece_class`` and ``catalogue``); one that does not stands each member for the vehicle
    falling whole, one piece of ``intact``.
    """
    classes = getattr(members, "piece_class", None)
    catalogue = getattr(members, "catalogue", None)
    if isinstance(catalogue, DebrisCatalogue) and classes is not None:
        return np.asarray(classes, dtype=np.int64)[1:], catalogue
    dispersed = max(int(members.params.shape[0]) - 1, 0)
    return np.zeros(dispersed, dtype=np.int64), intact


@dataclass(frozen=True)
class RefreshDecisions:
    """What one refresh decides beside the footprint (see the module docstring).

    Attributes
    ----------
    iip : StateIip
        The vacuum IIP of the refresh's state.
    limits : tuple of LimitStatus
        Each area against the rolling footprint, the nominal impact and the vacuum IIP; empty
        without limits.
    held : tuple of LimitStatus
        Each area against the rolling footprint and the nominal impact only.
    risk : dict or None
        `RiskResult.as_dict` of the current state's ensemble, with ``stamp_s``; None without a
        population.
    claim : dict
        The footprint's claim: ``containment``, ``confidence``, ``confidence_achieved``,
        ``area_m2`` (of the rolling footprint) and ``warnings``.
    """

    iip: StateIip
    limits: tuple[LimitStatus, ...]
    held: tuple[LimitStatus, ...]
    risk: dict[str, Any] | None
    claim: dict[str, Any]


def footprint_claim(refresh: FootprintRefresh, settings: FootprintSettings) -> dict[str, Any]:
    """What the rolling footprint claims (for the diagnostics and the audit record)."""
    return {
        "containment": settings.containment,
        "confidence": settings.confidence,
        "confidence_achieved": refresh.confidence_achieved,
        "area_m2": round(polygon_area_m2(refresh.rolling), HEIGHT_DECIMALS),
        "warnings": list(refresh.warnings),
    }


def decide(
    settings: DecisionSettings,
    footprint: FootprintSettings,
    model: FallModel,
    origin: GeodeticOrigin,
    refresh: FootprintRefresh,
    state: VehicleState,
) -> RefreshDecisions:
    """The vacuum IIP, the limits and the casualty expectation of one refresh.

    Parameters
    ----------
    settings : DecisionSettings
        Limits, population, risk limit.
    footprint : FootprintSettings
        The footprint's claim (containment, confidence).
    model : FallModel
        The configured model (its earth for the IIP; the ground).
    origin : GeodeticOrigin
        The world frame's origin.
    refresh : FootprintRefresh
        The refresh: its current ensemble and the rolling footprint.
    state : VehicleState
        The state it was made for.
    """
    iip = state_iip(model, state)
    ground_up = float(model.settings.ground_z_m)
    current = refresh.current
    nominal = current.iip_enu_m
    rolling: Polygon | MultiPolygon | None = refresh.rolling
    limits: tuple[LimitStatus, ...] = ()
    held: tuple[LimitStatus, ...] = ()
    if settings.limits is not None and len(settings.limits) > 0:
        limits = tuple(
            evaluate_limits(
                settings.limits,
                origin,
                nominal_enu_m=nominal,
                iip_enu_m=iip.enu_m,
                footprint_enu=rolling,
                ground_up_m=ground_up,
            )
        )
        held = tuple(
            evaluate_limits(
                settings.limits,
                origin,
                nominal_enu_m=nominal,
                footprint_enu=rolling,
                ground_up_m=ground_up,
            )
        )
    risk = None
    if settings.population is not None:
        classes, catalogue = member_pieces(current.members, settings.intact)
        result = casualty_expectation(
            settings.population,
            origin,
            current.impacts.impact_enu_m[1:],
            classes,
            catalogue,
            settings.risk_limit,
        )
        risk = {"stamp_s": float(state.stamp_s), **result.as_dict()}
    return RefreshDecisions(iip, limits, held, risk, footprint_claim(refresh, footprint))


def _point_feature(kind: str, iip: StateIip, ground_altitude_m: float) -> dict[str, Any]:
    impact = iip.impact
    return {
        "type": "Feature",
        "geometry": {
            "type": "Point",
            "coordinates": [
                round(impact.longitude_deg, DEGREE_DECIMALS),
                round(impact.latitude_deg, DEGREE_DECIMALS),
                round(ground_altitude_m, HEIGHT_DECIMALS),
            ],
        },
        "properties": {"kind": kind},
    }


def limits_state(
    statuses: Sequence[LimitStatus], times: Times, warning_s: float
) -> tuple[list[float | None], str]:
    """Each area's time to violation (the node's) and the overall state with these statuses."""
    by_area = [0.0 if status.violated else times.get(status.name) for status in statuses]
    return by_area, overall_state(statuses, by_area, warning_s)


def live_geojson(
    document: dict[str, Any],
    decisions: RefreshDecisions,
    settings: DecisionSettings,
    ground_altitude_m: float,
    drag_fall_time_s: float | None,
    state_stamp_s: float,
    times: Times,
) -> None:
    """Add a refresh's decisions to its FeatureCollection (in place).

    The ensemble's ``iip`` feature (member 0, the nominal body) becomes ``iip_drag``, with
    ``iip_drag_fall_time_s`` and ``iip_drag_impact_stamp_s``; the vacuum IIP becomes the ``iip``
    feature, with ``iip_fall_time_s`` and ``iip_impact_stamp_s``, or, without an impact, there
    is no ``iip`` feature and ``iip_status`` is ``no_impact`` (``iip_reason`` says why). Each
    limit area follows as a ``limit`` feature coloured by its state (the refresh's violation, the
    node's time to violation); ``limits_state`` and ``risk`` go into the properties.

    Parameters
    ----------
    document : dict
        The refresh's FeatureCollection (`~tumble_ros.forecast.live_footprint.refresh_geojson`).
    decisions : RefreshDecisions
        Its decisions.
    settings : DecisionSettings
        The limits and the warning time.
    ground_altitude_m : float
        The ground's height above the ellipsoid, m (the vacuum IIP's point).
    drag_fall_time_s : float or None
        Member 0's fall time, s.
    state_stamp_s : float
        The refresh's state's instant, s.
    times : mapping
        Each area's time to violation as the node's alarm last had it, s.
    """
    iip = decisions.iip
    drag_stamp = None if drag_fall_time_s is None else state_stamp_s + drag_fall_time_s
    extra: dict[str, Any] = {
        "iip_status": "impact" if iip.is_impact else "no_impact",
        "iip_reason": None if iip.is_impact else iip.impact.status,
        "iip_fall_time_s": finite_or_none(iip.fall_time_s),
        "iip_impact_stamp_s": finite_or_none(iip.impact_stamp_s),
        "iip_drag_fall_time_s": finite_or_none(drag_fall_time_s),
        "iip_drag_impact_stamp_s": finite_or_none(drag_stamp),
        "risk": decisions.risk,
    }
    statuses = decisions.limits
    by_area: list[float | None] = []
    if statuses:
        by_area, state = limits_state(statuses, times, settings.warning_s)
        extra["limits_state"] = state
    else:
        extra["limits_state"] = None
    features: list[dict[str, Any]] = []
    for feature in document.get("features", []):
        properties = feature.setdefault("properties", {})
        if properties.get("kind") == "iip":
            properties["kind"] = "iip_drag"
            if iip.is_impact:
                vacuum = _point_feature("iip", iip, ground_altitude_m)
                vacuum["properties"] = {**properties, "kind": "iip"}
                features.append(vacuum)
        features.append(feature)
    document["features"] = features
    document.setdefault("properties", {}).update(extra)
    for feature in document["features"]:
        feature["properties"].update(extra)
    if settings.limits is not None and statuses:
        stamp = {"stamp_s": state_stamp_s}
        for feature in limit_features(settings.limits, statuses, by_area, settings.warning_s):
            feature["properties"].update(stamp)
            document["features"].append(feature)
