"""A termination: vehicle state to the nominal fall in the world, on the flat and the round Earth.

Tolerances: the flat world mapping is position + X e on O(1e4) m numbers, exact to round-off, so
impact points use an absolute 1e-6 m (the bar the node's acceptance test sets); angles are a few
trigonometric operations, 1e-12 rad. The forecast itself is the physics core's and is compared
with a direct call of it, which is bit-for-bit deterministic.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic
from tumble_ros.forecast.planar_state import (
    VehicleState,
    body_axis,
    planar_state,
    quaternion_from_heading_pitch,
    quaternion_norm_error,
)
from tumble_ros.forecast.release_fall import vacuum_iip_of
from tumble_ros.forecast.termination import (
    MIN_SPEED_M_S,
    TerminationForecaster,
    forecast_termination,
    initial_conditions,
)
from tumble_ros.forecast.termination_record import record_status
from tumble_ros.forecast.world_fall import forecast_ensemble
from tumble_ros.parameters import default_parameters
from tumble_ros.physics.fall import FallModel

POSITION_TOL_M = 1e-6
ANGLE_TOL = 1e-12
ORIGIN = GeodeticOrigin(5.2394, -52.7685, 0.0)
PARAMETERS = default_parameters()


@pytest.fixture(scope="module")
def model() -> FallModel:
    """The flat Earth in still air: the planar model of before."""
    return FallModel.from_parameters({**PARAMETERS, "model.earth": "flat"})


@pytest.fixture(scope="module")
def round_model() -> FallModel:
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
def test_initial_conditions_follow_the_conventions(model: FallModel, gamma_deg: float) -> None:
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


@pytest.mark.parametrize("earth", ["flat", "round"])
def test_a_vehicle_at_rest_is_released_at_the_speed_floor(earth: str) -> None:
    model = FallModel.from_parameters({**PARAMETERS, "model.earth": earth})
    state = vehicle(speed=0.0, gamma_deg=0.0, alpha_deg=30.0, position=(0.0, 0.0, 500.0))
    initial, floored = initial_conditions(planar_state(state), model)
    assert floored and initial.speed_m_s == MIN_SPEED_M_S
    result = forecast_termination(state, model, ORIGIN)
    assert result.speed_floor_applied and result.forecast.impact


# -- the flat Earth: the planar forecast in the world ---------------------------------------


@pytest.mark.parametrize("heading_deg", [0.0, 30.0, 150.0, -100.0])
@pytest.mark.parametrize("gamma_deg", [50.0, -30.0], ids=["up", "down"])
def test_impact_is_position_plus_downrange_along_the_plane(
    model: FallModel, heading_deg: float, gamma_deg: float
) -> None:
    state = vehicle(heading_deg=heading_deg, gamma_deg=gamma_deg)
    result = forecast_termination(state, model, ORIGIN)
    direct = model.forecast(result.initial_state, record=False)
    assert result.earth == "flat" and not result.fall.uses_3d
    assert result.forecast.impact and direct.impact
    assert result.forecast.impact_x_m == direct.impact_x_m
    assert result.impact_point_m is not None and result.impact_stamp_s is not None
    e = unit(heading_deg, 0.0)
    expected = state.position_m + direct.impact_x_m * e
    expected[2] = 0.0
    np.testing.assert_allclose(result.impact_point_m, expected, rtol=0, atol=POSITION_TOL_M)
    assert result.impact_stamp_s == pytest.approx(1000.0 + direct.fall_time_s, abs=1e-9)
    latitude, longitude, _ = enu_to_geodetic(*result.impact_point_m, ORIGIN)
    assert result.impact_geodetic is not None
    # pymap3d against the core's compiled conversion: 1e-10 deg is 0.01 mm
    assert result.impact_geodetic.latitude_deg == pytest.approx(float(latitude), abs=1e-10)
    assert result.impact_geodetic.longitude_deg == pytest.approx(float(longitude), abs=1e-10)
    assert result.impact_geodetic.altitude_m == 0.0  # the ground's height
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


def test_impact_lands_on_the_configured_ground() -> None:
    raised = FallModel.from_parameters(
        {**PARAMETERS, "model.earth": "flat", "ground_altitude_m": 250.0, "origin.altitude_m": 50.0}
    )
    result = forecast_termination(vehicle(), raised, GeodeticOrigin(5.2394, -52.7685, 50.0))
    assert result.impact_point_m is not None and result.impact_geodetic is not None
    assert result.impact_point_m[2] == 200.0  # world z = ground height - origin height
    assert result.impact_geodetic.altitude_m == 250.0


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


@pytest.mark.parametrize("earth", ["flat", "round"])
def test_below_ground_is_an_error(earth: str) -> None:
    model = FallModel.from_parameters({**PARAMETERS, "model.earth": earth})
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


def test_an_origin_other_than_the_model_s_is_refused(model: FallModel) -> None:
    with pytest.raises(ValueError, match="origin"):
        forecast_termination(vehicle(), model, GeodeticOrigin(10.0, -52.7685, 0.0))


# -- the round Earth: the 3-D fall ----------------------------------------------------------


def test_the_round_earth_forecast_is_the_3d_release_of_the_state(round_model: FallModel) -> None:
    """The nominal is the 3-D kernel's fall of the state: its impact on the ellipsoid's ground
    in exact ENU (below the tangent plane far away), in WGS-84, the path from the vehicle to it
    with the 3-D body axis, and the state's vacuum IIP."""
    state = vehicle(heading_deg=60.0, gamma_deg=30.0, speed=900.0, position=(2e4, 1e4, 3e4))
    result = forecast_termination(state, round_model, ORIGIN)
    assert result.earth == "round" and result.fall.uses_3d and result.forecast.impact
    point = result.impact_point_m
    assert point is not None and result.impact_geodetic is not None
    frame = round_model.frame
    lat, lon, height = frame.geodetic(frame.points(point[None, :]))
    assert abs(float(height[0])) < 1e-6  # the ground at 0 m, to the event's polish
    assert result.impact_geodetic.latitude_deg == pytest.approx(float(lat[0]), abs=1e-12)
    assert result.impact_geodetic.longitude_deg == pytest.approx(float(lon[0]), abs=1e-12)
    assert point[2] < -1e3  # tens of km downrange: well below the origin's tangent plane
    path = result.path
    assert path is not None
    np.testing.assert_allclose(path.positions_m[0], state.position_m, atol=1e-6)
    np.testing.assert_allclose(path.positions_m[-1], point, atol=1e-3)
    np.testing.assert_allclose(
        body_axis(path.orientations_xyzw[0]), body_axis(state.orientation_xyzw), atol=1e-9
    )
    assert np.all(quaternion_norm_error(path.orientations_xyzw) < 1e-12)
    assert path.stamps_s[-1] == pytest.approx(result.impact_stamp_s, abs=1e-9)
    assert result.iip.is_impact
    expected = vacuum_iip_of(round_model, state.position_m, state.velocity_m_s)
    assert result.iip == expected
    # the planar view of the state is still recorded: alphadot0 is d(alpha)/dt at t = 0 of the
    # 3-D model's own flight-path angle
    assert result.initial_state.alpha0_rad == pytest.approx(math.radians(10.0), abs=1e-12)


def test_round_and_flat_agree_near_the_pad(model: FallModel, round_model: FallModel) -> None:
    """A low, slow release: the round Earth's impact within 0.5 % of the range of the flat one
    (what separates them there is the effective gravity and the Earth's rotation)."""
    state = vehicle(speed=150.0, gamma_deg=80.0, alpha_deg=5.0, position=(0.0, 0.0, 2000.0))
    flat = forecast_termination(state, model, ORIGIN)
    round_ = forecast_termination(state, round_model, ORIGIN)
    assert flat.impact_point_m is not None and round_.impact_point_m is not None
    downrange = np.linalg.norm(flat.impact_point_m[:2] - state.position_m[:2])
    gap = np.linalg.norm(round_.impact_point_m[:2] - flat.impact_point_m[:2])
    assert gap < 0.005 * downrange


@pytest.mark.parametrize("earth", ["flat", "round"])
def test_the_ensemble_s_member_zero_is_the_termination_s_nominal(earth: str) -> None:
    """Member 0 is sampled and integrated with the ensemble, not copied from the nominal: its
    impact agrees with the termination's to 1e-6 m (the same release and kernel; the batch and
    the one-member forecast run the same arithmetic)."""
    model = FallModel.from_parameters({**PARAMETERS, "model.earth": earth})
    state = vehicle(heading_deg=70.0)
    nominal = forecast_termination(state, model, ORIGIN)
    _, impacts = forecast_ensemble(
        model, state, Dispersions.from_parameters(PARAMETERS), 16, 3, nominal.planar.plane_axis
    )
    assert nominal.impact_point_m is not None and impacts.impacted[0]
    np.testing.assert_allclose(impacts.impact_enu_m[0], nominal.impact_point_m, atol=1e-6)
    assert impacts.fall_time_s[0] == pytest.approx(nominal.forecast.fall_time_s, abs=1e-9)
    assert impacts.mode[0] == nominal.forecast.mode


def test_the_free_fall_model_refuses_wind(tmp_path) -> None:  # type: ignore[no-untyped-def]
    profile = tmp_path / "wind.csv"
    profile.write_text("altitude_m,east_m_s,north_m_s\n0,5,0\n")
    model = FallModel.from_parameters(
        {**PARAMETERS, "model.kind": "free_fall", "wind.profile_csv": str(profile)}
    )
    with pytest.raises(ValueError, match="free_fall"):
        forecast_termination(vehicle(), model, ORIGIN)


def test_the_3d_model_refuses_the_signed_wake(round_model: FallModel) -> None:
    signed = round_model.with_settings(wake="signed")
    with pytest.raises(ValueError, match="signed"):
        forecast_termination(replace(vehicle()), signed, ORIGIN)
