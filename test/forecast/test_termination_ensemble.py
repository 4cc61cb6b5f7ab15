"""The debris ensemble added to a termination: the nominal first, then the pieces that landed."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tumble_ros.forecast.covariance import select_state_covariance
from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.forecast.termination import forecast_termination
from tumble_ros.forecast.termination_ensemble import EnsembleSpec, with_ensemble
from tumble_ros.forecast.termination_record import (
    RecordContext,
    record_json,
    termination_record,
)
from tumble_ros.forecast.world_fall import forecast_ensemble
from tumble_ros.parameters import ParameterError, default_parameters
from tumble_ros.physics.fall import FallModel

PARAMETERS = default_parameters()
SPEC = EnsembleSpec.from_parameters({**PARAMETERS, "ensemble.size": 64})


@pytest.fixture(scope="module", params=["flat", "round"])
def model(request: pytest.FixtureRequest) -> FallModel:
    return FallModel.from_parameters({**PARAMETERS, "model.earth": request.param})


def vehicle(heading_deg: float = 70.0) -> VehicleState:
    psi, gamma = math.radians(heading_deg), math.radians(40.0)
    e = np.array([math.cos(psi), math.sin(psi), 0.0])
    return VehicleState(
        stamp_s=1000.0,
        position_m=np.array([1500.0, -700.0, 6000.0]),
        velocity_m_s=300.0 * (math.cos(gamma) * e + math.sin(gamma) * np.array([0.0, 0.0, 1.0])),
        orientation_xyzw=quaternion_from_heading_pitch(psi, gamma + math.radians(10.0)),
        angular_velocity_rad_s=math.radians(2.0) * np.cross(e, [0.0, 0.0, 1.0]),
    )


def test_the_ensemble_spec_comes_from_the_parameters() -> None:
    assert SPEC.size == 64 and SPEC.seed == PARAMETERS["ensemble.seed"]
    assert SPEC.dispersions == Dispersions.from_parameters(PARAMETERS)
    assert SPEC.state_covariance == "auto"
    with pytest.raises(ParameterError, match="ensemble.debris_catalogue"):
        EnsembleSpec.from_parameters({**PARAMETERS, "ensemble.fragment_weights": [1.0]})


def test_the_ensemble_puts_the_nominal_first_then_every_member_that_landed(
    model: FallModel,
) -> None:
    nominal = forecast_termination(vehicle(), model)
    result = with_ensemble(nominal, model, SPEC)
    assert result.ensemble_size == 64 and result.members_failed == 0
    assert result.impact_point_m is not None and nominal.impact_point_m is not None
    # the nominal's own numbers are untouched; its point comes first
    assert result.fall is nominal.fall and result.initial_state == nominal.initial_state
    np.testing.assert_array_equal(result.impact_points_m[0], nominal.impact_point_m)
    # the same members as forecast_ensemble around the nominal's state and plane
    _, impacts = forecast_ensemble(
        model, nominal.vehicle_state, SPEC.dispersions, 64, SPEC.seed, nominal.planar.plane_axis
    )
    landed = impacts.impacted.copy()
    landed[0] = False
    np.testing.assert_array_equal(result.impact_points_m[1:], impacts.impact_enu_m[landed])
    assert result.impact_points_m.shape[0] == 1 + int(landed.sum())
    assert result.members_without_impact == 64 - int(impacts.impacted.sum())
    # covariance, spread and modes are the ensemble's (its member 0 is the nominal's point to
    # 1e-6 m: test_termination)
    np.testing.assert_array_equal(result.impact_covariance_m2, impacts.covariance_enu())
    assert result.impact_spread == impacts.spread_m()
    assert result.fall_modes == impacts.mode_counts()
    assert result.ensemble_solve_time_s is not None and result.ensemble_solve_time_s > 0.0
    # the same seed gives the same ensemble
    again = with_ensemble(nominal, model, SPEC)
    np.testing.assert_array_equal(again.impact_points_m, result.impact_points_m)


def test_the_state_covariance_drives_the_state_errors() -> None:
    """A lookup with a position covariance: the spec picks it (``auto``) and the ensemble's
    position scatter follows it; ``parameters`` ignores it."""
    flat = FallModel.from_parameters({**PARAMETERS, "model.earth": "flat"})
    state = vehicle()
    wide = np.diag([1e6, 1e6, 1.0])  # 1 km per horizontal axis
    lookup = StateAtInstant(state, 1000.0, "sample", (1000.0,), (1000.0,), False, 0.0, wide)
    quiet = {
        **PARAMETERS,
        "ensemble.size": 200,
        "ensemble.debris_catalogue": "",
        "ensemble.alpha0_spread_deg": 0.0,
        "ensemble.rate_sigma_deg_s": 0.0,
    }
    spec = EnsembleSpec.from_parameters(quiet)
    covariance = spec.covariance_for(lookup)
    assert covariance.position_source == "message" and covariance.velocity_source == "parameters"
    nominal = forecast_termination(state, flat)
    from_message = with_ensemble(nominal, flat, spec, covariance)
    fixed = EnsembleSpec.from_parameters({**quiet, "ensemble.state_covariance": "parameters"})
    from_parameters = with_ensemble(nominal, flat, fixed, fixed.covariance_for(lookup))
    assert from_message.impact_spread is not None and from_parameters.impact_spread is not None
    # 1 km against ensemble.position_sigma_m (20 m): the spread follows the state errors
    assert from_message.impact_spread["sigma_east_m"] > 500.0
    assert from_parameters.impact_spread["sigma_east_m"] < 200.0
    assert select_state_covariance("auto", None, None).source == "parameters"


def test_the_ensemble_is_in_the_record(model: FallModel) -> None:
    result = with_ensemble(forecast_termination(vehicle(), model), model, SPEC)
    context = RecordContext.of(model, ensemble_seed=0, parameters_hash="x", world_frame="map")
    record = termination_record(
        seq=3,
        status="ok",
        reason=None,
        source="service",
        termination_stamp_s=1000.0,
        termination_stamp_ns=1_000_000_000_000,
        context=context,
        result=result,
    )
    decoded = json.loads(record_json(record))
    assert decoded["ensemble_size"] == 64 and decoded["members_failed"] == 0
    landed = decoded["impact_spread"]["members_landed"]
    assert landed == 64 - decoded["members_without_impact"]
    assert sum(decoded["fall_modes"].values()) == landed
    assert decoded["ensemble_solve_time_s"] == result.ensemble_solve_time_s
    assert decoded["earth"] == model.settings.earth


def test_without_a_nominal_impact_or_with_one_member_there_is_no_ensemble(
    model: FallModel,
) -> None:
    short = model.with_settings(max_fall_time_s=3.0)
    no_impact = forecast_termination(vehicle(), short)
    assert with_ensemble(no_impact, short, SPEC) is no_impact
    nominal = forecast_termination(vehicle(), model)
    single = EnsembleSpec(1, 0, SPEC.dispersions)
    assert with_ensemble(nominal, model, single) is nominal
