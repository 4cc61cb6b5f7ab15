"""The audit record of a termination (``debris/forecast``, the audit file), and its parts.

:func:`termination_record` builds the record of one termination as a JSON-ready dict, every field
present in every record (null where it does not apply), from the termination's outcome, its
:class:`RecordContext` (the configuration), the state at the instant, the forecast and what the
caller adds (the state's covariance choice, the live footprint's claim, the limits and the risk
it holds). :func:`record_json` writes it as one line of strict JSON; :func:`parameters_hash` is
the parameter set's fingerprint. No ROS here.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tumble_ros.forecast.release_fall import iip_json
from tumble_ros.forecast.state_at_instant import StateAtInstant
from tumble_ros.forecast.termination import TerminationForecast
from tumble_ros.forecast.termination_queue import TerminationSource
from tumble_ros.physics.fall import FallForecast, FallModel

RecordStatus = Literal[
    "ok", "stale_state", "no_state", "coalesced", "no_impact", "error", "inactive", "unconfigured"
]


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
    record with a forecast says how many it did use. ``earth`` is the resolved earth model
    (``round`` or ``flat``); ``wind_profile_hash`` the hash of the wind profile's file
    (``WindProfile.content_hash``), None for still air (no file); ``debris_catalogue`` where the
    ensemble's pieces come from (the catalogue's source).
    """

    model: str
    root: str | None
    wake: str
    ensemble_seed: int
    parameters_hash: str
    world_frame: str
    ensemble_size: int = 1
    earth: str | None = None
    wind_profile_hash: str | None = None
    debris_catalogue: str | None = None

    @classmethod
    def of(
        cls,
        model: FallModel,
        *,
        ensemble_seed: int,
        parameters_hash: str,
        world_frame: str,
        ensemble_size: int = 1,
        debris_catalogue: str | None = None,
    ) -> RecordContext:
        """The context of a fall model: its kind, root, wake, earth and wind profile's hash."""
        settings = model.settings
        return cls(
            model=settings.kind,
            root=settings.root if settings.kind == "free_fall" else None,
            wake=settings.wake,
            ensemble_seed=int(ensemble_seed),
            parameters_hash=parameters_hash,
            world_frame=world_frame,
            ensemble_size=int(ensemble_size),
            earth=settings.earth,
            wind_profile_hash=model.wind.content_hash or None,
            debris_catalogue=debris_catalogue,
        )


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
    state_covariance: Mapping[str, Any] | None = None,
    footprint: Mapping[str, Any] | None = None,
    limits: Sequence[Mapping[str, Any]] | None = None,
    risk: Mapping[str, Any] | None = None,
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
    state_covariance : mapping, optional
        Which covariance the ensemble's state errors came from, and its diagonal
        (`StateCovariance.record`).
    footprint : mapping, optional
        The live footprint's claim at the instant, as the caller holds it (``containment``,
        ``confidence``, ``confidence_achieved``, ``area_m2``, ...).
    limits : sequence of mapping, optional
        Each limit area's status (`LimitStatus.as_dict`, with ``state`` and
        ``time_to_violation_s`` when the alarm gives them).
    risk : mapping, optional
        The conditional casualty expectation (`RiskResult.as_dict`).

    The ``iip`` field is the vacuum IIP of the state (``lat_deg``, ``lon_deg``,
    ``flight_time_s``; null without an impact); ``earth`` and ``wind_profile_hash`` say which
    earth model and wind the forecast used.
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
        "earth": context.earth,
        "wind_profile_hash": context.wind_profile_hash,
        "debris_catalogue": context.debris_catalogue,
        "ensemble_size": int(context.ensemble_size),
        "ensemble_seed": int(context.ensemble_seed),
        "parameters_hash": context.parameters_hash,
        "nominal_impact": None,
        "fall_time_s": None,
        "fall_mode": None,
        "period_s": None,
        "members_failed": None,
        "members_without_impact": None,
        "impact_spread": None,
        "fall_modes": None,
        "solve_time_s": None,
        "ensemble_solve_time_s": None,
        "iip": None,
        "state_covariance": None if state_covariance is None else dict(state_covariance),
        "footprint": None if footprint is None else dict(footprint),
        "limits": None if limits is None else [dict(entry) for entry in limits],
        "risk": None if risk is None else dict(risk),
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
        record["earth"] = result.earth
        record["iip"] = iip_json(result.iip)
        record["ensemble_size"] = result.ensemble_size
        record["members_failed"] = result.members_failed
        record["members_without_impact"] = result.members_without_impact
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
