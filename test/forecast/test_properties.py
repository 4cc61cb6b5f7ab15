"""Properties of the state-to-initial-conditions conversion and of the core (hypothesis).

Any finite state within physical bounds (|position| < 1e6 m, speed < 8000 m/s, unit
quaternions, rates < 10 rad/s) and any vehicle in the schema's ranges (mass, radius, length over
several decades, the centre of pressure anywhere along the body) gives either a finite impact, or
a clear "no impact" / "failed" / "below the ground" result with a reason: never an exception,
never a NaN, and always a record that serialises as strict JSON.

The conversion:
- every in-plane quantity is finite and in its range; the plane axis is a horizontal unit
  vector; the initial speed is at least the floor;
- turning the whole state about the vertical turns the heading and nothing else;
- q, -q and any positive multiple of q are the same attitude;
- a body-frame twist rotated by the history gives the world-frame state.

Tolerances: angles to 1e-9 rad and rates to 1e-9 rad/s after a rotation of the inputs (a few
trigonometric operations on O(1) numbers, speeds up to 8e3 m/s); 1e-12 relative for a twist
rotated into the world frame and back.

Examples are kept modest (deadline off, 40-80 each) so the module runs in seconds; the
integrations run without recording a trajectory where the property does not need one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import (
    VehicleState,
    body_to_world,
    planar_state,
    wrap_angle_rad,
)
from tumble_ros.forecast.state_history import PoseSample, StateHistory, TwistSample
from tumble_ros.forecast.termination import (
    MIN_SPEED_M_S,
    forecast_termination,
    initial_conditions,
)
from tumble_ros.forecast.termination_record import (
    RecordContext,
    record_json,
    record_status,
    termination_record,
)
from tumble_ros.forecast.validity import forecast_warnings
from tumble_ros.forecast.world_fall import forecast_ensemble
from tumble_ros.parameters import default_parameters, validate_parameter
from tumble_ros.physics.fall import FallForecast, FallModel

PARAMETERS = default_parameters()
NOMINAL = FallModel.from_parameters(PARAMETERS)  # the round Earth
MODELS = {
    "round": NOMINAL,
    "flat": FallModel.from_parameters({**PARAMETERS, "model.earth": "flat"}),
}
ORIGIN = GeodeticOrigin(5.2394, -52.7685, 0.0)
CONTEXT = RecordContext("exact", None, "abs", 0, "0" * 16, "map")
STATUSES = {"impact", "no_impact", "failed", "below_ground"}
ANGLE_TOL = 1e-9

# -- strategies -----------------------------------------------------------------------------------

coordinate = st.floats(-1e6 + 1.0, 1e6 - 1.0)
height = st.floats(-2e3, 3e5)  # a little below the ground to well above the atmosphere
rate = st.floats(-9.99, 9.99)


@st.composite
def unit_quaternions(draw: Any) -> np.ndarray:
    """Uniform on the sphere (normalised Gaussian), away from the origin."""
    q = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4)))
    norm = np.linalg.norm(q)
    if norm < 1e-3:
        q, norm = np.array([0.0, 0.0, 0.0, 1.0]), 1.0
    return q / norm


@st.composite
def velocities(draw: Any) -> np.ndarray:
    """Speed below 8000 m/s in any direction, including exactly zero and exactly vertical."""
    kind = draw(st.sampled_from(["any", "any", "any", "vertical", "zero"]))
    if kind == "zero":
        return np.zeros(3)
    speed = draw(st.floats(0.0, 7999.0))
    if kind == "vertical":
        return np.array([0.0, 0.0, speed * draw(st.sampled_from([-1.0, 1.0]))])
    direction = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)))
    norm = np.linalg.norm(direction)
    if norm < 1e-3:
        direction, norm = np.array([1.0, 0.0, 0.0]), 1.0
    return speed * direction / norm


@st.composite
def vehicle_states(draw: Any) -> VehicleState:
    return VehicleState(
        stamp_s=draw(st.floats(1.0, 2e9)),
        position_m=np.array([draw(coordinate), draw(coordinate), draw(height)]),
        velocity_m_s=draw(velocities()),
        orientation_xyzw=draw(unit_quaternions()),
        angular_velocity_rad_s=np.array([draw(rate), draw(rate), draw(rate)]),
    )


def _decades(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(low), math.log10(high)).map(lambda e: 10.0**e)


@st.composite
def vehicles(draw: Any) -> FallModel:
    """A body in the schema's ranges: mass, size over decades; any cp offset within its range."""
    length = draw(_decades(0.05, 200.0))
    values = {
        **PARAMETERS,
        "vehicle.mass_kg": draw(_decades(0.01, 1e7)),
        "vehicle.radius_m": draw(_decades(0.01, 20.0)),
        "vehicle.length_m": length,
        "vehicle.cp_offset_m": draw(st.floats(-1000.0, 1000.0)),
        "vehicle.cl_alpha": draw(st.floats(-100.0, 100.0)),
        "vehicle.cd0": draw(st.floats(0.0, 100.0)),
        "vehicle.k_induced": draw(st.floats(0.0, 100.0)),
        "model.kind": draw(st.sampled_from(["exact", "free_fall"])),
        "model.wake": draw(st.sampled_from(["abs", "signed", "off"])),
        "model.earth": draw(st.sampled_from(["auto", "flat"])),
    }
    if values["model.wake"] == "signed":
        values["model.earth"] = "flat"  # the 3-D model refuses it (FallModel.check_3d)
    for name, value in values.items():
        validate_parameter(name, value)  # in the schema's ranges, by construction
    return FallModel.from_parameters(values)


# -- checks ---------------------------------------------------------------------------------------


def assert_finite_or_none(value: float | None, name: str) -> None:
    assert value is None or math.isfinite(value), f"{name} = {value}"


def assert_clear(forecast: FallForecast) -> None:
    """A finite impact, or a status with a reason; every number finite."""
    assert forecast.status in STATUSES, forecast.status
    if forecast.status == "impact":
        assert forecast.impact_x_m is not None and math.isfinite(forecast.impact_x_m)
        assert forecast.fall_time_s is not None and forecast.fall_time_s >= 0.0
        assert forecast.impact_speed_m_s is not None and math.isfinite(forecast.impact_speed_m_s)
    else:
        assert forecast.impact_x_m is None and forecast.fall_time_s is None
        if forecast.status != "no_impact":
            assert forecast.reason, forecast.status
        status, reason = record_status(forecast)
        assert status in ("no_impact", "error") and reason
    for name in (
        "end_time_s",
        "apex_z_m",
        "alpha_min_deg",
        "alpha_max_deg",
        "attitude_min_deg",
        "attitude_max_deg",
        "solve_time_s",
    ):
        assert math.isfinite(getattr(forecast, name)), name
    assert_finite_or_none(forecast.period_s, "period_s")
    assert forecast.mode in ("RM", "OM")


# -- the conversion -------------------------------------------------------------------------------


@settings(max_examples=80, deadline=None)
@given(vehicle=vehicle_states())
def test_the_initial_conditions_of_any_state_are_finite_and_in_range(vehicle: VehicleState) -> None:
    planar = planar_state(vehicle)
    e = planar.plane_axis
    assert e[2] == 0.0 and math.isclose(float(np.linalg.norm(e)), 1.0, rel_tol=1e-12)
    # atan2 of a signed zero gives -pi for gamma and theta (the same angle as pi); alpha is
    # wrapped to (-pi, pi] as docs/model.md (section 1) says.
    assert -math.pi <= planar.flight_path_angle_rad <= math.pi
    assert -math.pi <= planar.pitch_attitude_rad <= math.pi
    assert -math.pi < planar.angle_of_attack_rad <= math.pi
    assert 0.0 <= planar.out_of_plane_rad <= math.pi / 2 + 1e-12
    assert math.isfinite(planar.pitch_rate_rad_s) and abs(planar.pitch_rate_rad_s) < 10.0 * 1.8
    assert planar.speed_m_s == float(np.linalg.norm(vehicle.velocity_m_s))
    initial, floored = initial_conditions(planar, NOMINAL)
    assert floored == (planar.speed_m_s < MIN_SPEED_M_S)
    assert initial.speed_m_s >= MIN_SPEED_M_S
    assert np.all(np.isfinite(initial.as_array()))
    assert initial.x0_m == 0.0 and initial.z0_m == vehicle.position_m[2]


def _yawed(vehicle: VehicleState, angle: float) -> VehicleState:
    c, s = math.cos(angle), math.sin(angle)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    yaw = np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)])
    x, y, z, w = vehicle.orientation_xyzw
    yx, yy, yz, yw = yaw
    q = np.array(
        [
            yw * x + yx * w + yy * z - yz * y,
            yw * y - yx * z + yy * w + yz * x,
            yw * z + yx * y - yy * x + yz * w,
            yw * w - yx * x - yy * y - yz * z,
        ]
    )
    return VehicleState(
        vehicle.stamp_s,
        rotation @ vehicle.position_m,
        rotation @ vehicle.velocity_m_s,
        q,
        rotation @ vehicle.angular_velocity_rad_s,
    )


@settings(max_examples=60, deadline=None)
@given(vehicle=vehicle_states(), angle=st.floats(-math.pi, math.pi))
def test_turning_the_state_about_the_vertical_turns_only_the_heading(
    vehicle: VehicleState, angle: float
) -> None:
    horizontal = math.hypot(*vehicle.velocity_m_s[:2])
    if horizontal < 1.0:  # the plane then comes from the body axis: same property, other path
        return
    before, after = planar_state(vehicle), planar_state(_yawed(vehicle, angle))
    # A body axis (nearly) perpendicular to the plane of fall has no pitch attitude in it: theta
    # is 0 or pi as rounding falls (validity.py warns about it). Not an invariance to ask for.
    assume(math.cos(before.out_of_plane_rad) > 1e-6)
    assert after.plane_source == before.plane_source == "velocity"
    heading_change = float(wrap_angle_rad(after.heading_rad - before.heading_rad - angle))
    assert abs(heading_change) < ANGLE_TOL
    for name in ("flight_path_angle_rad", "angle_of_attack_rad", "pitch_attitude_rad"):
        difference = float(wrap_angle_rad(getattr(after, name) - getattr(before, name)))
        assert abs(difference) < ANGLE_TOL, name
    assert abs(after.pitch_rate_rad_s - before.pitch_rate_rad_s) < ANGLE_TOL
    assert abs(after.out_of_plane_rad - before.out_of_plane_rad) < ANGLE_TOL
    assert math.isclose(after.speed_m_s, before.speed_m_s, rel_tol=1e-12, abs_tol=1e-12)


@settings(max_examples=60, deadline=None)
@given(vehicle=vehicle_states(), factor=st.floats(1e-6, 1e6), sign=st.sampled_from([-1.0, 1.0]))
def test_any_multiple_of_the_quaternion_is_the_same_attitude(
    vehicle: VehicleState, factor: float, sign: float
) -> None:
    scaled = VehicleState(
        vehicle.stamp_s,
        vehicle.position_m,
        vehicle.velocity_m_s,
        sign * factor * vehicle.orientation_xyzw,
        vehicle.angular_velocity_rad_s,
    )
    before, after = planar_state(vehicle), planar_state(scaled)
    assume(math.cos(before.out_of_plane_rad) > 1e-6)  # as above
    assert after.plane_source == before.plane_source
    for name in ("angle_of_attack_rad", "pitch_attitude_rad", "out_of_plane_rad"):
        difference = float(wrap_angle_rad(getattr(after, name) - getattr(before, name)))
        assert abs(difference) < ANGLE_TOL, name


@settings(max_examples=60, deadline=None)
@given(vehicle=vehicle_states())
def test_a_body_frame_twist_gives_the_world_frame_state(vehicle: VehicleState) -> None:
    rotation = body_to_world(vehicle.orientation_xyzw, np.eye(3)).T  # columns: body axes
    body_velocity = rotation.T @ vehicle.velocity_m_s
    body_omega = rotation.T @ vehicle.angular_velocity_rad_s
    history = StateHistory(max_age_s=1.0)
    history.add_pose(PoseSample(vehicle.stamp_s, vehicle.position_m, vehicle.orientation_xyzw))
    history.add_twist(TwistSample(vehicle.stamp_s, body_velocity, body_omega, in_body_frame=True))
    found = history.lookup(vehicle.stamp_s).state
    scale = max(1.0, float(np.linalg.norm(vehicle.velocity_m_s)))
    np.testing.assert_allclose(found.velocity_m_s, vehicle.velocity_m_s, atol=1e-12 * scale)
    np.testing.assert_allclose(
        found.angular_velocity_rad_s, vehicle.angular_velocity_rad_s, atol=1e-12 * 10.0
    )


# -- the core -------------------------------------------------------------------------------------


#: At rest on the ground at the origin: the height falls as t^2, a grazing crossing whose polish
#: converges one bit per Newton step (found by hypothesis).
AT_REST_ON_THE_GROUND = VehicleState(
    stamp_s=1.0,
    position_m=np.zeros(3),
    velocity_m_s=np.zeros(3),
    orientation_xyzw=np.array([0.0, 0.0, 0.0, 1.0]),
    angular_velocity_rad_s=np.zeros(3),
)


@pytest.mark.parametrize("earth", ["round", "flat"])
@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(vehicle=vehicle_states())
@example(vehicle=AT_REST_ON_THE_GROUND)
def test_any_state_gives_a_finite_impact_or_a_clear_reason(
    earth: str, vehicle: VehicleState
) -> None:
    model = MODELS[earth]
    result = forecast_termination(vehicle, model, ORIGIN, record_path=False)
    assert_clear(result.forecast)
    ground = model.settings.ground_altitude_m
    if result.forecast.status == "impact":
        assert result.impact_point_m is not None and np.all(np.isfinite(result.impact_point_m))
        frame = model.frame
        _, _, height = frame.geodetic(frame.points(result.impact_point_m[None, :]))
        assert abs(float(height[0]) - ground) < 1e-6  # on the ground, to the event's polish
        geodetic = result.impact_geodetic
        assert geodetic is not None
        assert math.isfinite(geodetic.latitude_deg) and math.isfinite(geodetic.longitude_deg)
    else:
        assert result.impact_point_m is None and result.impact_points_m.shape == (0, 3)
    if result.release_height_m < ground:
        assert result.forecast.status == "below_ground"
    for warning in forecast_warnings(result):
        assert warning.message
    status, reason = record_status(result.forecast)
    record = termination_record(
        seq=1,
        status=status,
        reason=reason,
        source="stamped",
        termination_stamp_s=vehicle.stamp_s,
        termination_stamp_ns=round(vehicle.stamp_s * 1e9),
        context=CONTEXT,
        result=result,
    )
    record_json(record)  # strict JSON: no NaN, no infinity anywhere


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=vehicles(), vehicle=vehicle_states())
def test_any_vehicle_in_the_schema_gives_a_finite_impact_or_a_clear_reason(
    model: FallModel, vehicle: VehicleState
) -> None:
    result = forecast_termination(vehicle, model, ORIGIN, record_path=False)
    assert_clear(result.forecast)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=vehicles(), vehicle=vehicle_states(), seed=st.integers(0, 2**32 - 1))
def test_an_ensemble_never_raises_and_its_impacts_are_finite(
    model: FallModel, vehicle: VehicleState, seed: int
) -> None:
    dispersions = Dispersions.from_parameters(PARAMETERS)
    members, impacts = forecast_ensemble(model, vehicle, dispersions, 8, seed)
    assert impacts.size == members.size == 8
    landed = impacts.impact_enu_m[impacts.impacted]
    assert np.all(np.isfinite(landed))
    assert np.all(np.isfinite(impacts.fall_time_s[impacts.impacted]))
    assert not np.any(impacts.impacted & impacts.failed)
    assert np.all(np.isnan(impacts.impact_enu_m[~impacts.impacted]))
    assert np.all(np.isfinite(impacts.covariance_enu()))
