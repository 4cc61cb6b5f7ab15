"""The debris ensemble: sampling the pieces, state errors, attitude and wind; where they land."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tumble_ros.forecast.catalogue import intact_vehicle, parse_catalogue
from tumble_ros.forecast.covariance import select_state_covariance
from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.ensemble import NOMINAL_CLASS, sample_members
from tumble_ros.forecast.planar_state import (
    VehicleState,
    body_axis,
    planar_state,
    quaternion_from_heading_pitch,
    wrap_angle_rad,
)
from tumble_ros.forecast.world_fall import forecast_ensemble, integrate_ensemble
from tumble_ros.parameters import ParameterError, default_parameters
from tumble_ros.physics import FallModel, layout

PARAMETERS = default_parameters()
TWO_CLASSES = """name,count,mass_kg,reference_area_m2,cd_factor,cl_factor,cm_factor,delta_v_sigma_m_s
plate,3,20,1.5,1.1,0.9,1.2,40
chunk,1,500,2,1,1,1,5
"""


def _climbing_state(heading_deg: float = 30.0) -> VehicleState:
    """The first base configuration's state (U0 150 m/s at 80 deg, alpha0 85 deg)."""
    heading = math.radians(heading_deg)
    gamma = math.radians(80.0)
    e = np.array([math.cos(heading), math.sin(heading), 0.0])
    velocity = 150.0 * (math.cos(gamma) * e + math.sin(gamma) * np.array([0.0, 0.0, 1.0]))
    return VehicleState(
        stamp_s=10.0,
        position_m=np.array([100.0, -50.0, 2000.0]),
        velocity_m_s=velocity,
        orientation_xyzw=quaternion_from_heading_pitch(heading, math.radians(165.0)),
        angular_velocity_rad_s=np.array([0.001, -0.002, 0.0005]),
    )


def _model(**changes: object) -> FallModel:
    return FallModel.from_parameters({**PARAMETERS, **changes})


@pytest.fixture(scope="module")
def flat() -> FallModel:
    return _model(**{"model.earth": "flat"})


@pytest.fixture(scope="module")
def round_model() -> FallModel:
    return _model()


# -- flat Earth, still air: the planar sampler of before, exactly --------------------------


def _planar_reference(model: FallModel, state: VehicleState, size: int, seed: int) -> np.ndarray:
    """The impacts of the planar sampler the ensemble had before the debris catalogue, with one
    fragment class of mass fraction 1 (the intact vehicle) and no breakup velocity, written out
    independently here: its draws in its order, its angles in each member's plane, the planar
    kernel, the impact at the member's position plus X e on the ground."""
    params = PARAMETERS
    rng = np.random.default_rng(seed)
    n = size
    nominal = planar_state(state)
    position = np.repeat(state.position_m[None, :], n, axis=0)
    velocity = np.repeat(state.velocity_m_s[None, :], n, axis=0)
    position[1:] += rng.normal(0.0, params["ensemble.position_sigma_m"], (n - 1, 3))
    position[1:, 2] = np.maximum(position[1:, 2], 0.0)
    velocity[1:] += rng.normal(0.0, params["ensemble.velocity_sigma_m_s"], (n - 1, 3))
    velocity[1:] += rng.normal(0.0, 0.0, (n - 1, 3))
    horizontal = velocity.copy()
    horizontal[:, 2] = 0.0
    h_speed = np.linalg.norm(horizontal, axis=1)
    axis = horizontal / h_speed[:, None]
    axis[0] = nominal.plane_axis
    normal = np.cross(axis, [0.0, 0.0, 1.0])
    gamma = np.arctan2(velocity[:, 2], np.einsum("ij,ij->i", velocity, axis))
    body = body_axis(state.orientation_xyzw)
    theta = np.arctan2(body[2], axis @ body)
    alpha0 = wrap_angle_rad(theta - gamma)
    rate = normal @ state.angular_velocity_rad_s
    spread = math.radians(params["ensemble.alpha0_spread_deg"])
    alpha0[1:] = wrap_angle_rad(alpha0[1:] + rng.uniform(-spread, spread, n - 1))
    rate[1:] += np.radians(rng.normal(0.0, params["ensemble.rate_sigma_deg_s"], n - 1))
    rng.choice(1, size=n - 1, p=[1.0])
    member = np.repeat(model.parameter_row()[None, :], n, axis=0)
    mass = np.exp(rng.normal(0.0, params["ensemble.mass_sigma"], n))
    mass[0] = 1.0
    member[:, layout.P_MASS] *= mass
    member[:, layout.P_INERTIA] *= mass
    for column, name in (
        (layout.P_CD_FACTOR, "ensemble.drag_sigma"),
        (layout.P_CL_FACTOR, "ensemble.lift_sigma"),
        (layout.P_CM_FACTOR, "ensemble.moment_sigma"),
        (layout.P_DENSITY_FACTOR, "ensemble.density_sigma"),
    ):
        factor = np.exp(rng.normal(0.0, params[name], n))
        factor[0] = 1.0
        member[:, column] *= factor
    initial = np.column_stack(
        [alpha0, np.zeros(n), np.linalg.norm(velocity, axis=1), gamma, np.zeros(n), position[:, 2]]
    )
    initial[:, 1] = rate - model.flight_path_rates(initial, member)
    result = model.integrate_members(initial, member)
    impact = position.copy()
    impact[:, :2] += result.out[:, layout.O_X][:, None] * axis[:, :2]
    impact[:, 2] = 0.0
    impact[~result.impacted] = np.nan
    return impact


def test_flat_still_air_reproduces_the_planar_sampler() -> None:
    """A flat Earth in still air with the intact vehicle: the ensemble of before, to 1e-9 of
    the range (the 3-D members' angles in their planes agree with the old planar ones to
    round-off, about 1e-15 rad, which the fall carries to well below 1e-9 of it)."""
    model = _model(**{"model.earth": "flat", "ensemble.debris_catalogue": ""})
    state = _climbing_state()
    dispersions = Dispersions.from_parameters({**PARAMETERS, "ensemble.debris_catalogue": ""})
    _, impacts = forecast_ensemble(model, state, dispersions, 200, seed=11)
    reference = _planar_reference(model, state, 200, seed=11)
    assert impacts.impacted.all()
    ranges = np.linalg.norm(reference - state.position_m, axis=1)
    np.testing.assert_allclose(impacts.impact_enu_m, reference, rtol=0, atol=1e-9 * ranges.max())


def test_zero_dispersion_collapses_to_the_nominal_impact(flat: FallModel) -> None:
    """Every member identical: the scatter is exactly zero (same inputs, same kernel)."""
    _, impacts = forecast_ensemble(flat, _climbing_state(), Dispersions(), 64, seed=3)
    assert impacts.impacted.all()
    assert np.ptp(impacts.impact_enu_m, axis=0).max() == 0.0


def test_same_seed_same_members_other_seed_other_members(round_model: FallModel) -> None:
    d = Dispersions.from_parameters(PARAMETERS)
    a = sample_members(round_model, _climbing_state(), d, 100, seed=7)
    b = sample_members(round_model, _climbing_state(), d, 100, seed=7)
    c = sample_members(round_model, _climbing_state(), d, 100, seed=8)
    np.testing.assert_array_equal(a.velocity_enu_m_s, b.velocity_enu_m_s)
    np.testing.assert_array_equal(a.params, b.params)
    np.testing.assert_array_equal(a.wind_draws, b.wind_draws)
    assert not np.array_equal(a.velocity_enu_m_s[1:], c.velocity_enu_m_s[1:])


def test_member_zero_is_the_undispersed_intact_vehicle(round_model: FallModel) -> None:
    state = _climbing_state()
    members = sample_members(
        round_model, state, Dispersions.from_parameters(PARAMETERS), 32, seed=0
    )
    np.testing.assert_array_equal(members.position_enu_m[0], state.position_m)
    np.testing.assert_array_equal(members.velocity_enu_m_s[0], state.velocity_m_s)
    np.testing.assert_array_equal(members.body_axis_enu[0], body_axis(state.orientation_xyzw))
    np.testing.assert_array_equal(
        members.angular_velocity_enu_rad_s[0], state.angular_velocity_rad_s
    )
    np.testing.assert_array_equal(members.params[0], round_model.parameter_row())
    np.testing.assert_array_equal(members.plane_axis[0], planar_state(state).plane_axis)
    assert members.piece_class[0] == NOMINAL_CLASS
    assert np.all(members.wind_draws[0] == 0.0)
    assert np.all(members.piece_class[1:] >= 0)


def test_each_members_plane_of_fall_is_planar_state_of_its_own_velocity(
    round_model: FallModel,
) -> None:
    """The sampler finds the dispersed members' planes vectorised; planar_state is the rule.

    Each member moving horizontally (>= 0.5 m/s) must get the plane planar_state gives a state
    with its velocity. 1e-15: both normalise the same float64 vector, so they differ by a few
    ulp of a unit vector at most.
    """
    state = _climbing_state()
    members = sample_members(
        round_model, state, Dispersions.from_parameters(PARAMETERS), 64, seed=3
    )
    checked = 0
    for m in range(1, members.plane_axis.shape[0]):
        velocity = members.velocity_enu_m_s[m]
        if math.hypot(velocity[0], velocity[1]) < 0.5:
            continue
        member_state = replace(state, velocity_m_s=velocity)
        expected = planar_state(member_state).plane_axis
        np.testing.assert_allclose(members.plane_axis[m], expected, rtol=0.0, atol=1e-15)
        np.testing.assert_allclose(
            members.plane_normal[m], np.cross(expected, [0.0, 0.0, 1.0]), rtol=0.0, atol=1e-15
        )
        checked += 1
    assert checked == members.plane_axis.shape[0] - 1  # 150 m/s: every member moves


# -- the pieces -----------------------------------------------------------------------------


def test_classes_are_drawn_in_proportion_to_their_counts(round_model: FallModel) -> None:
    """Frequencies of 40,000 draws within 4 binomial sigma of count / total count."""
    catalogue = Dispersions.from_parameters(PARAMETERS).catalogue
    assert catalogue is not None and len(catalogue.classes) >= 4
    members = sample_members(
        round_model, _climbing_state(), Dispersions(catalogue=catalogue), 40_001, seed=2
    )
    drawn = np.bincount(members.piece_class[1:], minlength=len(catalogue.classes))
    n = members.size - 1
    p = catalogue.probabilities
    assert np.all(np.abs(drawn - n * p) <= 4.0 * np.sqrt(n * p * (1.0 - p)) + 1.0)


def test_pieces_take_their_class_and_scale_like_it(round_model: FallModel) -> None:
    """Mass, area and factors from the class; l and r ~ sqrt(A / A_vehicle), so
    I = m (k r)^2 (exact scalings)."""
    catalogue = parse_catalogue(TWO_CLASSES, "two")
    members = sample_members(
        round_model, _climbing_state(), Dispersions(catalogue=catalogue), 40, seed=1
    )
    vehicle = round_model.parameter_row()
    for index, piece in zip(members.piece_class[1:], members.params[1:], strict=True):
        cls = catalogue.classes[index]
        k2 = cls.reference_area_m2 / vehicle[layout.P_AREA]
        assert piece[layout.P_MASS] == pytest.approx(cls.mass_kg, rel=1e-14)
        assert piece[layout.P_AREA] == cls.reference_area_m2
        assert piece[layout.P_LENGTH] == pytest.approx(vehicle[layout.P_LENGTH] * math.sqrt(k2))
        inertia = cls.mass_kg * (round_model.body.radius_of_gyration_m**2) * k2
        assert piece[layout.P_INERTIA] == pytest.approx(inertia, rel=1e-12)
        assert piece[layout.P_CD_FACTOR] == cls.cd_factor
        assert piece[layout.P_CL_FACTOR] == cls.cl_factor
        assert piece[layout.P_CM_FACTOR] == cls.cm_factor
    assert {0, 1} <= set(members.piece_class[1:].tolist())


def test_breakup_velocity_is_the_class_s_and_the_intact_vehicle_gets_none(
    round_model: FallModel,
) -> None:
    """With every other dispersion at zero, a member's velocity minus the vehicle's is its
    breakup velocity: per axis a normal of the class's sigma (its sample sigma within 5 % for
    4000 draws of a class, 4 standard errors of a sample sigma being 4.5 %)."""
    catalogue = parse_catalogue(TWO_CLASSES, "two")
    state = _climbing_state()
    members = sample_members(round_model, state, Dispersions(catalogue=catalogue), 16_001, 4)
    kicks = members.velocity_enu_m_s[1:] - state.velocity_m_s
    for index, cls in enumerate(catalogue.classes):
        own = kicks[members.piece_class[1:] == index]
        assert own.shape[0] > 3000
        np.testing.assert_allclose(own.std(axis=0), cls.delta_v_sigma_m_s, rtol=0.05)
    intact = sample_members(
        round_model,
        state,
        Dispersions(catalogue=intact_vehicle(780e3, 22.9)),
        50,
        seed=4,
    )
    np.testing.assert_array_equal(
        intact.velocity_enu_m_s, np.repeat(state.velocity_m_s[None, :], 50, axis=0)
    )


def test_a_catalogue_with_one_class_draws_like_one_with_many(round_model: FallModel) -> None:
    """The class draw takes the same uniforms whatever the catalogue, so the state errors and
    the wind draws of a seed do not depend on it."""
    state = _climbing_state()
    one = Dispersions(position_sigma_m=20.0, catalogue=intact_vehicle(780e3, 22.9))
    two = replace(one, catalogue=parse_catalogue(TWO_CLASSES, "two"))
    a = sample_members(round_model, state, one, 30, seed=9)
    b = sample_members(round_model, state, two, 30, seed=9)
    np.testing.assert_array_equal(a.position_enu_m, b.position_enu_m)
    np.testing.assert_array_equal(a.wind_draws, b.wind_draws)


# -- the state errors -----------------------------------------------------------------------


def test_state_errors_follow_the_tracker_covariance(round_model: FallModel) -> None:
    """The members' position and velocity errors have the given covariance: each element of the
    sample covariance of 40,000 draws within 5 standard errors, sqrt((P_ij^2 + P_ii P_jj)/n)."""
    position = np.array([[400.0, 120.0, -30.0], [120.0, 100.0, 10.0], [-30.0, 10.0, 25.0]])
    velocity = np.array([[4.0, -1.0, 0.0], [-1.0, 1.0, 0.2], [0.0, 0.2, 0.09]])
    covariance = select_state_covariance("auto", position, velocity)
    assert covariance.position_source == covariance.velocity_source == "message"
    state = replace(_climbing_state(), position_m=np.array([0.0, 0.0, 20000.0]))
    members = sample_members(
        round_model,
        state,
        Dispersions(position_sigma_m=1e3, velocity_sigma_m_s=1e3, catalogue=intact_vehicle(1, 1)),
        40_001,
        seed=6,
        covariance=covariance,
    )
    n = members.size - 1
    for given, sample in (
        (position, np.cov((members.position_enu_m[1:] - state.position_m).T)),
        (velocity, np.cov((members.velocity_enu_m_s[1:] - state.velocity_m_s).T)),
    ):
        error = np.sqrt((given**2 + np.outer(np.diag(given), np.diag(given))) / n)
        assert np.all(np.abs(sample - given) <= 5.0 * error)


def test_without_a_covariance_the_sigmas_apply_per_axis(round_model: FallModel) -> None:
    state = replace(_climbing_state(), position_m=np.array([0.0, 0.0, 20000.0]))
    d = Dispersions(position_sigma_m=30.0, velocity_sigma_m_s=2.0)
    members = sample_members(round_model, state, d, 20_001, seed=3)
    # 4 standard errors of a sample sigma of 20,000 draws: 2 %
    np.testing.assert_allclose(
        (members.position_enu_m[1:] - state.position_m).std(axis=0), 30.0, rtol=0.02
    )
    np.testing.assert_allclose(
        (members.velocity_enu_m_s[1:] - state.velocity_m_s).std(axis=0), 2.0, rtol=0.02
    )


@pytest.mark.parametrize("earth", ["round", "flat"])
def test_a_state_error_does_not_put_debris_underground(earth: str) -> None:
    model = _model(**{"model.earth": earth})
    state = replace(_climbing_state(), position_m=np.array([30.0, 40.0, 5.0]))
    members = sample_members(model, state, Dispersions(position_sigma_m=50.0), 500, seed=1)
    frame = model.frame
    _, _, height = frame.geodetic(frame.points(members.position_enu_m))
    assert np.all(height >= -1e-6)  # the ground is at 0 m
    assert np.count_nonzero(height < 1e-6) > 100  # about half were raised onto it (to 1 um)


# -- attitude, rate, planes of fall, wind ---------------------------------------------------


def test_attitudes_turn_in_each_member_s_plane_of_fall(round_model: FallModel) -> None:
    """The body axis turns about the member's n: its part along n is kept, its in-plane angle
    moves by a uniform draw within the spread (min and max of 2000 within 1 % of it)."""
    state = _climbing_state()
    d = Dispersions(alpha0_spread_deg=30.0, rate_sigma_deg_s=5.0)
    members = sample_members(round_model, state, d, 2001, seed=5)
    vehicle = body_axis(state.orientation_xyzw)
    normal = members.plane_normal
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", members.body_axis_enu, normal), normal @ vehicle, atol=1e-12
    )
    axis = members.plane_axis
    before = np.arctan2(vehicle[2], axis @ vehicle)
    after = np.arctan2(
        members.body_axis_enu[:, 2], np.einsum("ij,ij->i", members.body_axis_enu, axis)
    )
    turn = np.degrees(wrap_angle_rad(after - before))[1:]
    assert np.all(np.abs(turn) <= 30.0 + 1e-9)
    assert turn.min() < -29.7 and turn.max() > 29.7
    # the rate: the vehicle's plus a normal about n (sample sigma within 7 % for 2000 draws)
    extra = members.angular_velocity_enu_rad_s[1:] - state.angular_velocity_rad_s
    about_n = np.einsum("ij,ij->i", extra, normal[1:])
    np.testing.assert_allclose(extra, about_n[:, None] * normal[1:], atol=1e-15)
    assert np.degrees(about_n.std()) == pytest.approx(5.0, rel=0.07)


def test_breakup_velocity_turns_the_planes_of_fall(round_model: FallModel) -> None:
    state = _climbing_state(heading_deg=0.0)
    still = sample_members(round_model, state, Dispersions(catalogue=intact_vehicle(1, 1)), 50, 1)
    assert np.allclose(still.plane_axis, still.plane_axis[0])
    pieces = sample_members(
        round_model, state, Dispersions(catalogue=parse_catalogue(TWO_CLASSES, "t")), 50, 1
    )
    headings = np.degrees(np.arctan2(pieces.plane_axis[:, 1], pieces.plane_axis[:, 0]))
    assert np.ptp(headings) > 30.0


def test_vertical_rise_members_keep_the_nominal_plane(round_model: FallModel) -> None:
    """Members with no horizontal velocity fall in the nominal plane (from the body axis)."""
    state = replace(
        _climbing_state(),
        velocity_m_s=np.array([0.0, 0.0, 100.0]),
        orientation_xyzw=quaternion_from_heading_pitch(math.radians(120.0), math.radians(89.0)),
    )
    members = sample_members(round_model, state, Dispersions(), 4, seed=0)
    np.testing.assert_allclose(
        members.plane_axis[:, :2],
        np.repeat([[math.cos(math.radians(120.0)), math.sin(math.radians(120.0))]], 4, axis=0),
        atol=1e-12,
    )


def test_wind_draws_are_standard_normals_drawn_last(round_model: FallModel) -> None:
    """Two standard normals per dispersed member (mean and sigma within 4 standard errors of
    20,000 draws), uncorrelated; member 0 takes the mean wind. (That they are drawn after every
    other draw is what lets the flat, still-air ensemble reproduce the sampler of before, which
    drew none: `test_flat_still_air_reproduces_the_planar_sampler`.)"""
    members = sample_members(
        round_model, _climbing_state(), Dispersions.from_parameters(PARAMETERS), 20_001, seed=8
    )
    draws = members.wind_draws[1:]
    n = draws.shape[0]
    assert np.all(np.abs(draws.mean(axis=0)) < 4.0 / math.sqrt(n))
    np.testing.assert_allclose(draws.std(axis=0), 1.0, atol=4.0 / math.sqrt(2 * n))
    assert abs(np.corrcoef(draws.T)[0, 1]) < 4.0 / math.sqrt(n)


def test_wind_dispersion_spreads_the_impacts(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A uniform wind of sigma 10 m/s per component carries a light plate, which soon falls
    at the air's speed, by about the wind times its fall time: the impacts' spread per axis
    lies between 0.5 and 1.5 times 10 m/s times the median fall time, where still air leaves
    all on one point."""
    profile = tmp_path / "wind.csv"
    profile.write_text(
        "altitude_m,east_m_s,north_m_s,sigma_east_m_s,sigma_north_m_s\n0,0,0,10,10\n"
    )
    still = _model(**{"model.earth": "flat"})
    windy = _model(**{"model.earth": "flat", "wind.profile_csv": str(profile)})
    assert not still.uses_3d and windy.uses_3d
    plate = parse_catalogue(
        "name,count,mass_kg,reference_area_m2,cd_factor,cl_factor,cm_factor,delta_v_sigma_m_s\n"
        "plate,1,5,0.5,1,1,1,0\n",
        "plate",
    )
    d = Dispersions(catalogue=plate)
    _, calm = forecast_ensemble(still, _climbing_state(), d, 200, seed=2)
    _, blown = forecast_ensemble(windy, _climbing_state(), d, 200, seed=2)
    assert np.ptp(calm.impact_enu_m[1:], axis=0).max() < 1e-6
    drift = 10.0 * float(np.median(blown.fall_time_s[1:]))
    for key in ("sigma_east_m", "sigma_north_m"):
        assert 0.5 * drift < blown.spread_m()[key] < 1.5 * drift


# -- where they land ------------------------------------------------------------------------


def test_round_earth_impacts_are_exact_enu_with_their_latitudes(round_model: FallModel) -> None:
    state = _climbing_state()
    members, impacts = forecast_ensemble(
        round_model, state, Dispersions.from_parameters(PARAMETERS), 64, seed=1
    )
    assert impacts.impacted.sum() > 60
    landed = impacts.impacted
    frame = round_model.frame
    lat, lon, height = frame.geodetic(frame.points(impacts.impact_enu_m[landed]))
    np.testing.assert_allclose(height, 0.0, atol=1e-6)
    np.testing.assert_allclose(impacts.impact_lat_deg[landed], lat, atol=1e-12)
    np.testing.assert_allclose(impacts.impact_lon_deg[landed], lon, atol=1e-12)
    np.testing.assert_array_equal(impacts.piece_class, members.piece_class)
    spread = impacts.spread_m()
    assert spread["members_landed"] == int(landed.sum())
    assert spread["sigma_east_m"] == pytest.approx(math.sqrt(impacts.covariance_enu()[0, 0]))


def test_the_flat_planar_route_places_impacts_on_the_flat_ground(flat: FallModel) -> None:
    raised = _model(
        **{"model.earth": "flat", "origin.altitude_m": 100.0, "ground_altitude_m": 250.0}
    )
    members = sample_members(raised, _climbing_state(), Dispersions(position_sigma_m=10.0), 20, 0)
    impacts = integrate_ensemble(raised, members)
    np.testing.assert_array_equal(impacts.impact_enu_m[:, 2], 150.0)


def test_retired_parameters_point_to_the_catalogue() -> None:
    for name in (
        "ensemble.fragment_mass_fractions",
        "ensemble.fragment_weights",
        "ensemble.delta_v_sigma_m_s",
    ):
        with pytest.raises(ParameterError, match="ensemble.debris_catalogue"):
            Dispersions.from_parameters({**PARAMETERS, name: [1.0]})
