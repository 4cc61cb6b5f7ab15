"""The audit record of a termination: every key in every record, what a forecast fills in."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tumble_ros.forecast.covariance import select_state_covariance
from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.forecast.termination import forecast_termination
from tumble_ros.forecast.termination_record import (
    RecordContext,
    parameters_hash,
    record_json,
    termination_record,
)
from tumble_ros.parameters import default_parameters
from tumble_ros.physics.fall import FallModel, InitialState
from tumble_ros.physics.wind import WindProfile

PARAMETERS = default_parameters()
FLAT = FallModel.from_parameters({**PARAMETERS, "model.earth": "flat"})
ROUND = FallModel.from_parameters(PARAMETERS)
CONTEXT = RecordContext.of(
    FLAT, ensemble_seed=0, parameters_hash=parameters_hash(PARAMETERS), world_frame="map"
)

RECORD_KEYS = {
    "seq",
    "status",
    "reason",
    "source",
    "termination_stamp_s",
    "termination_stamp_ns",
    "coalesced_into",
    "frame_id",
    "state",
    "initial_conditions",
    "model",
    "root",
    "wake",
    "earth",
    "wind_profile_hash",
    "debris_catalogue",
    "ensemble_size",
    "ensemble_seed",
    "parameters_hash",
    "nominal_impact",
    "fall_time_s",
    "fall_mode",
    "period_s",
    "members_failed",
    "members_without_impact",
    "impact_spread",
    "fall_modes",
    "solve_time_s",
    "ensemble_solve_time_s",
    "iip",
    "state_covariance",
    "footprint",
    "limits",
    "risk",
    "alarm",
    "latency_s",
    "warnings",
}


def vehicle(heading_deg: float = 150.0, gamma_deg: float = -20.0) -> VehicleState:
    psi, gamma = math.radians(heading_deg), math.radians(gamma_deg)
    e = np.array([math.cos(psi), math.sin(psi), 0.0])
    return VehicleState(
        stamp_s=1000.0,
        position_m=np.array([1500.0, -700.0, 6000.0]),
        velocity_m_s=300.0 * (math.cos(gamma) * e + math.sin(gamma) * np.array([0.0, 0.0, 1.0])),
        orientation_xyzw=quaternion_from_heading_pitch(psi, gamma + math.radians(10.0)),
        angular_velocity_rad_s=math.radians(2.0) * np.cross(e, [0.0, 0.0, 1.0]),
    )


def _record(**extra: object) -> dict:
    arguments: dict = {
        "seq": 7,
        "status": "ok",
        "reason": None,
        "source": "topic",
        "termination_stamp_s": 1000.0,
        "termination_stamp_ns": 1_000_000_000_000,
        "context": CONTEXT,
    }
    arguments.update(extra)
    return termination_record(**arguments)


def test_parameters_hash_is_a_stable_fingerprint() -> None:
    digest = parameters_hash(PARAMETERS)
    assert len(digest) == 16 and int(digest, 16) >= 0
    assert parameters_hash(dict(reversed(list(PARAMETERS.items())))) == digest
    assert parameters_hash({**PARAMETERS, "vehicle.mass_kg": 1.0}) != digest


def test_a_refused_termination_has_a_complete_record() -> None:
    record = _record(status="stale_state", reason="too old", source="stamped")
    assert set(record) == RECORD_KEYS
    assert record["initial_conditions"] is None and record["nominal_impact"] is None
    assert record["earth"] == "flat" and record["wind_profile_hash"] is None
    assert record["iip"] is None and record["limits"] is None and record["risk"] is None
    assert record["alarm"] is None
    assert json.loads(record_json(record)) == record


def test_a_forecast_record_carries_initial_conditions_and_impact() -> None:
    state = vehicle()
    result = forecast_termination(state, FLAT)
    lookup = StateAtInstant(
        state, 1000.0, "interpolated", (999.9, 1000.1), (999.9, 1000.1), False, 0.1
    )
    decoded = json.loads(record_json(_record(lookup=lookup, result=result)))
    assert set(decoded) == RECORD_KEYS
    ic = decoded["initial_conditions"]
    # repr precision survives JSON: the record reproduces the forecast exactly
    again = FLAT.forecast(
        InitialState(
            math.radians(ic["alpha0_deg"]),
            math.radians(ic["alphadot0_deg_s"]),
            ic["speed_m_s"],
            math.radians(ic["gamma0_deg"]),
            ic["x0_m"],
            ic["z0_m"],
        ),
        record=False,
    )
    assert again.impact_x_m == pytest.approx(result.forecast.impact_x_m, abs=1e-9)
    assert ic["heading_deg"] == pytest.approx(150.0, abs=1e-9)
    assert ic["plane_source"] == "velocity"
    impact = decoded["nominal_impact"]
    assert result.impact_point_m is not None
    assert [impact["x_m"], impact["y_m"], impact["z_m"]] == result.impact_point_m.tolist()
    assert decoded["state"]["method"] == "interpolated"
    assert decoded["ensemble_size"] == 1 and decoded["members_failed"] == 0
    assert decoded["members_without_impact"] == 0
    assert decoded["fall_mode"] in ("RM", "OM")
    assert decoded["fall_modes"] == {decoded["fall_mode"]: 1}
    assert decoded["impact_spread"] is None and decoded["ensemble_solve_time_s"] is None
    assert decoded["earth"] == "flat"
    iip = decoded["iip"]
    assert iip["lat_deg"] == result.iip.latitude_deg
    assert iip["lon_deg"] == result.iip.longitude_deg
    assert iip["flight_time_s"] == result.iip.flight_time_s > 0.0


def test_a_round_earth_record_says_so_and_carries_the_hooks(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Earth, the wind profile's hash, the covariance choice and what the caller adds."""
    profile = tmp_path / "wind.csv"
    profile.write_text("altitude_m,east_m_s,north_m_s\n0,3,1\n10000,20,5\n")
    windy = ROUND.with_wind(WindProfile.from_csv(profile))
    context = RecordContext.of(
        windy,
        ensemble_seed=3,
        parameters_hash="abc",
        world_frame="map",
        debris_catalogue="debris_catalogue.csv",
    )
    result = forecast_termination(vehicle(), windy)
    covariance = select_state_covariance("auto", np.eye(3) * 4.0, None)
    limits = [{"name": "town", "kind": "keep_out", "violated": False, "margin_m": 1e4}]
    decoded = json.loads(
        record_json(
            _record(
                context=context,
                result=result,
                state_covariance=covariance.record(),
                footprint={"containment": 0.997, "confidence_achieved": 0.95},
                limits=limits,
                risk={"ec": 1e-7, "limit": 1e-2, "exceeds": False},
            )
        )
    )
    assert decoded["earth"] == "round"
    assert decoded["wind_profile_hash"] == WindProfile.from_csv(profile).content_hash
    assert len(decoded["wind_profile_hash"]) == 16
    assert decoded["debris_catalogue"] == "debris_catalogue.csv"
    assert decoded["state_covariance"]["position_source"] == "message"
    assert decoded["state_covariance"]["velocity_source"] == "parameters"
    assert decoded["state_covariance"]["position_variance_m2"] == [4.0, 4.0, 4.0]
    assert decoded["footprint"]["confidence_achieved"] == 0.95
    assert decoded["limits"] == limits
    assert decoded["risk"]["ec"] == 1e-7
    assert decoded["iip"] is not None
