"""A termination: vehicle state to planar initial conditions, forecast, world results, records.

Tolerances: the world mapping is position + X e on O(1e4) m numbers, exact to round-off, so
impact points use an absolute 1e-6 m (the bar the node's acceptance test sets); angles are a few
trigonometric operations, 1e-12 rad. The forecast itself is the physics core's and is compared
with a direct call of it, which is bit-for-bit deterministic.
"""

from __future__ import annotations

import json
import math
import threading
from concurrent.futures import Future

import numpy as np
import pytest

from tumble_ros.forecast.ensemble import Dispersions, forecast_ensemble
from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic
from tumble_ros.forecast.planar_state import (
    VehicleState,
    body_axis,
    planar_state,
    quaternion_from_heading_pitch,
    quaternion_norm_error,
)
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.forecast.termination import (
    MIN_SPEED_M_S,
    EnsembleSpec,
    PendingTerminations,
    RecordContext,
    TerminationForecaster,
    forecast_termination,
    initial_conditions,
    parameters_hash,
    record_json,
    record_status,
    termination_record,
    with_ensemble,
)
from tumble_ros.parameters import default_parameters
from tumble_ros.physics.fall import FallModel, InitialState

POSITION_TOL_M = 1e-6
ANGLE_TOL = 1e-12
ORIGIN = GeodeticOrigin(5.2394, -52.7685, 0.0)
PARAMETERS = default_parameters()
CONTEXT = RecordContext("exact", None, "abs", 0, parameters_hash(PARAMETERS), "map")


@pytest.fixture(scope="module")
def model() -> FallModel:
    return FallModel.from_parameters(PARAMETERS)


def unit(heading_deg: float, elevation_deg: float) -> np.ndarray:
    psi, theta = math.radians(heading_deg), math.radians(elevation_deg)
    return np.array(
        [math.cos(theta) * math.cos(psi), math.cos(theta) * math.sin(psi), math.sin(theta)]
    )


def vehicle(
    heading_deg: float = 30.0,
    gamma_deg: float = 40.0,
    alpha_deg: float = 10.0,
    speed: float = 300.0,
    pitch_rate_deg_s: float = 2.0,
    position: tuple[float, float, float] = (1500.0, -700.0, 6000.0),
    stamp_s: float = 1000.0,
) -> VehicleState:
    """A vehicle flying in the vertical plane at ``heading_deg``."""
    e = unit(heading_deg, 0.0)
    pitch_axis = np.cross(e, [0.0, 0.0, 1.0])  # theta' = omega . (e x up)
    yaw_rate = np.array([0.0, 0.0, 0.01])  # out of the plane: ignored by the planar model
    return VehicleState(
        stamp_s=stamp_s,
        position_m=np.array(position),
        velocity_m_s=speed * unit(heading_deg, gamma_deg),
        orientation_xyzw=quaternion_from_heading_pitch(
            math.radians(heading_deg), math.radians(gamma_deg + alpha_deg)
        ),
        angular_velocity_rad_s=math.radians(pitch_rate_deg_s) * pitch_axis + yaw_rate,
    )


# -- initial conditions ---------------------------------------------------------------------


@pytest.mark.parametrize("gamma_deg", [55.0, -35.0])
def test_initial_conditions_follow_the_contract(model: FallModel, gamma_deg: float) -> None:
    state = vehicle(gamma_deg=gamma_deg, alpha_deg=-15.0, pitch_rate_deg_s=3.0)
    initial, floored = initial_conditions(planar_state(state), model)
    assert not floored
    assert initial.alpha0_rad == pytest.approx(math.radians(-15.0), abs=ANGLE_TOL)
    assert initial.gamma0_rad == pytest.approx(math.radians(gamma_deg), abs=ANGLE_TOL)
    assert initial.speed_m_s == pytest.approx(300.0, rel=1e-14)
    assert initial.x0_m == 0.0
    assert initial.z0_m == 6000.0
    gamma_rate = model.flight_path_rate(initial.alpha0_rad, 300.0, initial.gamma0_rad, 6000.0)
    assert initial.alphadot0_rad_s == pytest.approx(math.radians(3.0) - gamma_rate, abs=1e-15)


def test_free_fall_model_uses_its_own_flight_path_rate(model: FallModel) -> None:
    free_fall = model.with_settings(kind="free_fall")
    planar = planar_state(vehicle())
    exact_ic, _ = initial_conditions(planar, model)
    free_ic, _ = initial_conditions(planar, free_fall)
    rate = free_fall.flight_path_rate(free_ic.alpha0_rad, 300.0, free_ic.gamma0_rad, 6000.0)
    assert free_ic.alphadot0_rad_s == pytest.approx(planar.pitch_rate_rad_s - rate, abs=1e-15)
    assert free_ic.alphadot0_rad_s != exact_ic.alphadot0_rad_s  # gravity is out of eq. 9b


def test_a_vehicle_at_rest_is_released_at_the_speed_floor(model: FallModel) -> None:
    state = vehicle(speed=0.0, gamma_deg=0.0, alpha_deg=30.0, position=(0.0, 0.0, 500.0))
    initial, floored = initial_conditions(planar_state(state), model)
    assert floored and initial.speed_m_s == MIN_SPEED_M_S
    result = forecast_termination(state, model, ORIGIN)
    assert result.speed_floor_applied and result.forecast.impact


# -- the forecast in the world --------------------------------------------------------------


@pytest.mark.parametrize("heading_deg", [0.0, 30.0, 150.0, -100.0])
@pytest.mark.parametrize("gamma_deg", [50.0, -30.0], ids=["up", "down"])
def test_impact_is_position_plus_downrange_along_the_plane(
    model: FallModel, heading_deg: float, gamma_deg: float
) -> None:
    state = vehicle(heading_deg=heading_deg, gamma_deg=gamma_deg)
    result = forecast_termination(state, model, ORIGIN)
    direct = model.forecast(result.initial_state, record=False)
    assert result.forecast.impact and direct.impact
    assert result.forecast.impact_x_m == direct.impact_x_m
    assert result.impact_point_m is not None and result.impact_stamp_s is not None
    e = unit(heading_deg, 0.0)
    expected = state.position_m + direct.impact_x_m * e
    expected[2] = 0.0
    np.testing.assert_allclose(result.impact_point_m, expected, rtol=0, atol=POSITION_TOL_M)
    assert result.impact_stamp_s == pytest.approx(1000.0 + direct.fall_time_s, abs=1e-9)
    latitude, longitude, altitude = enu_to_geodetic(*result.impact_point_m, ORIGIN)
    assert result.impact_geodetic is not None
    assert result.impact_geodetic.latitude_deg == float(latitude)
    assert result.impact_geodetic.longitude_deg == float(longitude)
    assert result.impact_geodetic.altitude_m == pytest.approx(float(altitude), abs=1e-9)
    # the nominal alone until with_ensemble; the covariance is unknown
    np.testing.assert_array_equal(result.impact_points_m, result.impact_point_m[np.newaxis])
    assert result.impact_covariance_m2 is None and result.ensemble_size == 1
    assert result.fall_modes == {result.forecast.mode: 1} and result.impact_spread is None


def test_the_forecast_does_not_depend_on_the_heading(model: FallModel) -> None:
    # The in-plane angles differ by round-off between headings (1e-16 rad), the downrange by
    # about 1e-9 m after a 13 km fall.
    downranges = [
        forecast_termination(vehicle(heading_deg=heading), model, ORIGIN).forecast.impact_x_m
        for heading in (10.0, 100.0, -170.0)
    ]
    assert max(downranges) - min(downranges) < POSITION_TOL_M


def test_impact_lands_on_the_configured_ground(model: FallModel) -> None:
    raised = FallModel.from_parameters({**PARAMETERS, "ground_altitude_m": 250.0})
    result = forecast_termination(vehicle(), raised, ORIGIN)
    assert result.impact_point_m is not None
    assert result.impact_point_m[2] == 250.0


def test_the_fall_path_runs_from_the_vehicle_to_the_impact(model: FallModel) -> None:
    state = vehicle(heading_deg=-100.0, gamma_deg=20.0, alpha_deg=25.0)
    result = forecast_termination(state, model, ORIGIN)
    path = result.path
    assert path is not None and result.impact_point_m is not None
    assert path.stamps_s[0] == 1000.0
    assert path.stamps_s[-1] == pytest.approx(result.impact_stamp_s, abs=1e-9)
    assert np.all(np.diff(path.stamps_s) > 0.0)
    assert np.max(np.diff(path.stamps_s)) <= 0.5 + 1e-9
    np.testing.assert_allclose(path.positions_m[0], state.position_m, atol=POSITION_TOL_M)
    np.testing.assert_allclose(path.positions_m[-1], result.impact_point_m, atol=1e-3)
    assert np.all(quaternion_norm_error(path.orientations_xyzw) < 1e-12)
    # at release the body axis is the vehicle's (it lies in the plane of fall)
    np.testing.assert_allclose(
        body_axis(path.orientations_xyzw[0]), body_axis(state.orientation_xyzw), atol=1e-12
    )
    # every point lies in the vertical plane through the vehicle along e
    normal = np.cross(unit(-100.0, 0.0), [0.0, 0.0, 1.0])
    offsets = (path.positions_m - state.position_m) @ normal
    assert np.max(np.abs(offsets)) < 1e-6


def test_no_impact_within_the_time_limit(model: FallModel) -> None:
    short = model.with_settings(max_fall_time_s=3.0)
    result = forecast_termination(vehicle(), short, ORIGIN)
    assert result.forecast.status == "no_impact"
    assert result.impact_point_m is None and result.impact_geodetic is None
    assert result.impact_points_m.shape == (0, 3)
    assert result.path is not None  # the fall so far
    assert record_status(result.forecast)[0] == "no_impact"


def test_below_ground_is_an_error(model: FallModel) -> None:
    result = forecast_termination(vehicle(position=(0.0, 0.0, -20.0)), model, ORIGIN)
    status, reason = record_status(result.forecast)
    assert status == "error" and reason is not None and "below the ground" in reason


def test_the_forecaster_remembers_the_plane_for_a_vertical_rise(model: FallModel) -> None:
    forecaster = TerminationForecaster()
    first = forecaster.forecast(vehicle(heading_deg=40.0), model, ORIGIN)
    assert first.planar.plane_source == "velocity"
    vertical = VehicleState(
        stamp_s=1001.0,
        position_m=np.array([0.0, 0.0, 3000.0]),
        velocity_m_s=np.array([0.0, 0.0, 200.0]),
        orientation_xyzw=quaternion_from_heading_pitch(0.0, math.pi / 2),
        angular_velocity_rad_s=np.zeros(3),
    )
    second = forecaster.forecast(vertical, model, ORIGIN)
    assert second.planar.plane_source == "previous"
    assert math.degrees(second.planar.heading_rad) == pytest.approx(40.0, abs=1e-9)
    # without memory, east
    assert forecast_termination(vertical, model, ORIGIN).planar.plane_source == "east"


# -- records --------------------------------------------------------------------------------


def test_parameters_hash_is_a_stable_fingerprint() -> None:
    digest = parameters_hash(PARAMETERS)
    assert len(digest) == 16 and int(digest, 16) >= 0
    assert parameters_hash(dict(reversed(list(PARAMETERS.items())))) == digest
    assert parameters_hash({**PARAMETERS, "vehicle.mass_kg": 1.0}) != digest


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
    "ensemble_size",
    "ensemble_seed",
    "parameters_hash",
    "nominal_impact",
    "fall_time_s",
    "fall_mode",
    "period_s",
    "members_failed",
    "impact_spread",
    "fall_modes",
    "solve_time_s",
    "ensemble_solve_time_s",
    "latency_s",
    "warnings",
}


def test_a_refused_termination_has_a_complete_record() -> None:
    record = termination_record(
        seq=4,
        status="stale_state",
        reason="too old",
        source="stamped",
        termination_stamp_s=12.5,
        termination_stamp_ns=12_500_000_000,
        context=CONTEXT,
    )
    assert set(record) == RECORD_KEYS
    assert record["initial_conditions"] is None and record["nominal_impact"] is None
    assert json.loads(record_json(record)) == record


def test_a_forecast_record_carries_initial_conditions_and_impact(model: FallModel) -> None:
    state = vehicle(heading_deg=150.0, gamma_deg=-20.0)
    result = forecast_termination(state, model, ORIGIN)
    lookup = StateAtInstant(
        state, 1000.0, "interpolated", (999.9, 1000.1), (999.9, 1000.1), False, 0.1
    )
    record = termination_record(
        seq=7,
        status="ok",
        reason=None,
        source="topic",
        termination_stamp_s=1000.0,
        termination_stamp_ns=1_000_000_000_000,
        context=CONTEXT,
        lookup=lookup,
        result=result,
    )
    assert set(record) == RECORD_KEYS
    text = record_json(record)
    decoded = json.loads(text)
    ic = decoded["initial_conditions"]
    # repr precision survives JSON: the record reproduces the forecast exactly
    again = model.forecast(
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
    assert [impact["x_m"], impact["y_m"], impact["z_m"]] == result.impact_point_m.tolist()
    assert decoded["state"]["method"] == "interpolated"
    assert decoded["ensemble_size"] == 1 and decoded["members_failed"] == 0
    assert decoded["fall_mode"] in ("RM", "OM")
    assert decoded["fall_modes"] == {decoded["fall_mode"]: 1}
    assert decoded["impact_spread"] is None and decoded["ensemble_solve_time_s"] is None


# -- the ensemble around the termination state -----------------------------------------------

SPEC = EnsembleSpec.from_parameters({**PARAMETERS, "ensemble.size": 64})


def test_the_ensemble_spec_comes_from_the_parameters() -> None:
    assert SPEC.size == 64 and SPEC.seed == PARAMETERS["ensemble.seed"]
    assert SPEC.dispersions == Dispersions.from_parameters(PARAMETERS)
    with pytest.raises(ValueError, match="one weight per fragment"):
        EnsembleSpec.from_parameters({**PARAMETERS, "ensemble.fragment_weights": [1.0]})


def test_the_ensemble_puts_the_nominal_first_then_every_member_that_landed(
    model: FallModel,
) -> None:
    nominal = forecast_termination(vehicle(heading_deg=70.0), model, ORIGIN)
    result = with_ensemble(nominal, model, SPEC)
    assert result.ensemble_size == 64 and result.members_failed == 0
    assert result.impact_point_m is not None
    # the nominal's own numbers are untouched; its point comes first
    assert result.forecast is nominal.forecast and result.initial_state == nominal.initial_state
    np.testing.assert_array_equal(result.impact_points_m[0], nominal.impact_point_m)
    # the same members as forecast_ensemble in the nominal's plane, member 0 bit for bit
    _, impacts = forecast_ensemble(
        model, nominal.vehicle_state, SPEC.dispersions, 64, SPEC.seed, nominal.planar.plane_axis
    )
    np.testing.assert_array_equal(impacts.impact_enu_m[0], nominal.impact_point_m)
    assert impacts.impacted.all()
    np.testing.assert_array_equal(result.impact_points_m[1:], impacts.impact_enu_m[1:])
    assert result.impact_points_m.shape == (64, 3)
    # covariance, spread and modes are those of the points reported
    assert result.impact_covariance_m2 is not None
    np.testing.assert_allclose(
        result.impact_covariance_m2, np.cov(result.impact_points_m.T), rtol=1e-12
    )
    spread = result.impact_spread
    assert spread is not None and spread["members_landed"] == 64
    assert spread["sigma_east_m"] == pytest.approx(np.std(result.impact_points_m[:, 0], ddof=1))
    assert spread["sigma_north_m"] == pytest.approx(np.std(result.impact_points_m[:, 1], ddof=1))
    assert spread["max_radius_m"] >= max(spread["sigma_east_m"], spread["sigma_north_m"])
    assert result.fall_modes == impacts.mode_counts()
    assert result.ensemble_solve_time_s is not None and result.ensemble_solve_time_s > 0.0
    # the same seed gives the same ensemble
    again = with_ensemble(nominal, model, SPEC)
    np.testing.assert_array_equal(again.impact_points_m, result.impact_points_m)


def test_the_ensemble_is_in_the_record(model: FallModel) -> None:
    result = with_ensemble(forecast_termination(vehicle(), model, ORIGIN), model, SPEC)
    record = termination_record(
        seq=3,
        status="ok",
        reason=None,
        source="service",
        termination_stamp_s=1000.0,
        termination_stamp_ns=1_000_000_000_000,
        context=CONTEXT,
        result=result,
    )
    assert set(record) == RECORD_KEYS
    decoded = json.loads(record_json(record))
    assert decoded["ensemble_size"] == 64 and decoded["members_failed"] == 0
    assert decoded["impact_spread"]["members_landed"] == 64
    assert sum(decoded["fall_modes"].values()) == 64
    assert decoded["ensemble_solve_time_s"] == result.ensemble_solve_time_s


def test_without_a_nominal_impact_or_with_one_member_there_is_no_ensemble(
    model: FallModel,
) -> None:
    short = model.with_settings(max_fall_time_s=3.0)
    no_impact = forecast_termination(vehicle(), short, ORIGIN)
    assert with_ensemble(no_impact, short, SPEC) is no_impact
    nominal = forecast_termination(vehicle(), model, ORIGIN)
    single = EnsembleSpec(1, 0, SPEC.dispersions)
    assert with_ensemble(nominal, model, single) is nominal


# -- the queue of terminations --------------------------------------------------------------


def test_pending_terminations_coalesce_into_the_newest() -> None:
    pending = PendingTerminations()
    first, _ = pending.submit("topic", 1.0, 1_000_000_000)
    second, _ = pending.submit("stamped", 2.0, 2_000_000_000)
    third, _ = pending.submit("service", 3.0, 3_000_000_000, Future())
    assert (first.seq, second.seq, third.seq) == (1, 2, 3)
    taken = pending.take(timeout_s=0.0)
    assert taken is not None
    newest, older = taken
    assert newest is third and older == [first, second]
    assert pending.take(timeout_s=0.0) is None
    assert pending.terminations == 3


def test_a_full_queue_hands_back_its_oldest() -> None:
    pending = PendingTerminations(max_pending=2)
    pending.submit("topic", 1.0, 1)
    pending.submit("topic", 2.0, 2)
    request, overflow = pending.submit("topic", 3.0, 3)
    assert [r.seq for r in overflow] == [1]
    taken = pending.take(timeout_s=0.0)
    assert taken is not None and taken[0] is request and [r.seq for r in taken[1]] == [2]


def test_idle_waits_until_what_was_taken_is_answered() -> None:
    pending = PendingTerminations()
    assert pending.idle and pending.wait_idle(timeout_s=0.0)
    pending.submit("topic", 1.0, 1)
    assert not pending.idle and not pending.wait_idle(timeout_s=0.01)
    assert pending.take(timeout_s=0.0) is not None
    assert not pending.idle  # taken, not yet answered
    answered: list[bool] = []
    waiter = threading.Thread(target=lambda: answered.append(pending.wait_idle(timeout_s=10.0)))
    waiter.start()
    pending.done()
    waiter.join(timeout=10.0)
    assert answered == [True] and pending.idle
    # close releases a waiter whatever is pending
    pending.submit("topic", 2.0, 2)
    waiter = threading.Thread(target=lambda: answered.append(pending.wait_idle(timeout_s=10.0)))
    waiter.start()
    pending.close()
    waiter.join(timeout=10.0)
    assert answered == [True, True]


def test_take_waits_for_a_submission_and_close_wakes_it() -> None:
    pending = PendingTerminations()
    results: list[object] = []
    worker = threading.Thread(target=lambda: results.append(pending.take(timeout_s=10.0)))
    worker.start()
    pending.submit("topic", 1.0, 1)
    worker.join(timeout=10.0)
    assert not worker.is_alive() and results[0] is not None
    waiting = threading.Thread(target=lambda: results.append(pending.take(timeout_s=10.0)))
    waiting.start()
    assert pending.close() == []
    waiting.join(timeout=10.0)
    assert not waiting.is_alive() and results[1] is None
