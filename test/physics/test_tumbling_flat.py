"""The 3-D tumbling body over a flat Earth: the planar exact model, a point mass, Galilean wind.

- In a vertical plane, in still air, the 3-D model is the planar exact model (eqs. 1a-1c). The
  equations: scipy's DOP853 at rtol 1e-13 on both right-hand sides lands within 1e-6 m and
  1e-8 s (observed ~1e-9 m). The 3-D kernel at rtol 1e-12 lands within 1e-6 m of the same
  planar reference. The planar kernel is no reference at that level: it integrates across
  the kink of C_D where alpha passes 180 deg (|sin alpha|, eq. 23), which costs it up to
  ~4e-6 m at rtol 1e-12, while the 3-D kernel ends its steps there. The alpha and attitude
  ranges of both kernels, with steps of at most 5 ms, agree to 1e-7 rad (the ranges are
  sampled at accepted steps: a sampled extremum of a smooth angle is within
  alpha'' dt^2 / 8 ~ 1e-8 rad of the true one).
- With C_L = C_M = 0 (cl_alpha 0, k_induced 0, wake off) the body is a point mass: the velocity's
  derivative does not depend on the body axis or its rate at all (exactly), and trajectories
  released with different attitudes agree to 1e-6 m at rtol 1e-12 (the attitude components
  still take part in the step-size control, so the steps differ).
- A uniform wind W is a Galilean change of frame: the fall in wind W from velocity v is the
  still-air fall from v - W with the same body attitude and rate, shifted by W t. Same
  integrator on different states (velocity and position differ by W and W t, so the relative
  error control takes other steps): at rtol 1e-12, steps of at most 5 ms, they agree to
  1e-6 m, 1e-8 s and 1e-7 rad.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tumble_ros.parameters import default_parameters
from tumble_ros.physics import layout
from tumble_ros.physics.fall import FallModel, InitialState
from tumble_ros.physics.fall_3d import kernel_inputs
from tumble_ros.physics.fronts_3d import tumbling_rhs_array
from tumble_ros.physics.reference import reference_impact, reference_release
from tumble_ros.physics.release import Release, release_from_planar
from tumble_ros.physics.wind import WindProfile

TIGHT = {"rtol": 1e-12, "max_step_s": 0.005}
CASES = {
    "base 1 (RM)": InitialState(math.radians(85.0), math.radians(0.5), 150.0, math.radians(80.0)),
    "base 2": InitialState(math.radians(5.0), math.radians(0.5), 150.0, math.radians(80.0)),
    "dive (OM)": InitialState(math.radians(8.0), 0.0, 300.0, math.radians(-30.0), 0.0, 2500.0),
    "fast tumble": InitialState(math.radians(30.0), math.radians(40.0), 250.0, math.radians(30.0)),
    "backwards": InitialState(
        math.radians(-120.0), math.radians(-15.0), 100.0, math.radians(60.0), 0.0, 1500.0
    ),
    "tail first dive": InitialState(
        math.radians(170.0), math.radians(25.0), 300.0, math.radians(-20.0), 0.0, 2500.0
    ),
}


@pytest.fixture(scope="module")
def flat() -> FallModel:
    return FallModel.from_parameters(dict(default_parameters(), **{"model.earth": "flat"}))


@pytest.mark.parametrize("name", list(CASES))
def test_vertical_plane_in_still_air_is_the_planar_exact_model(flat: FallModel, name: str) -> None:
    state = CASES[name]
    release = release_from_planar(state, 90.0, flat)
    # the equations: both right-hand sides through DOP853 at rtol 1e-13
    planar_ref = reference_impact(flat, state.as_array(), rtol=1e-13, atol=1e-14)
    spatial_ref = reference_release(flat, release, rtol=1e-13, atol=1e-14)
    assert planar_ref.impacted and spatial_ref.impacted
    # azimuth 90 deg: east is the planar X, north stays 0
    assert spatial_ref.impact_enu_m[0] == pytest.approx(planar_ref.impact_x_m, abs=1e-6)
    assert abs(spatial_ref.impact_enu_m[1]) < 1e-6
    assert spatial_ref.fall_time_s == pytest.approx(planar_ref.fall_time_s, abs=1e-8)
    # the 3-D kernel
    model = flat.with_settings(**TIGHT)
    assert not model.uses_3d
    planar = model.forecast(state, record=False)
    spatial = model.forecast_release(release, record=False)
    assert planar.status == spatial.status == "impact"
    assert spatial.impact_enu_m is not None and planar.impact_x_m is not None
    assert spatial.impact_enu_m[0] == pytest.approx(planar_ref.impact_x_m, abs=1e-6)
    assert abs(spatial.impact_enu_m[1]) < 1e-6
    assert spatial.impact_enu_m[2] == pytest.approx(0.0, abs=1e-6)
    assert spatial.fall_time_s == pytest.approx(planar_ref.fall_time_s, abs=1e-8)
    assert spatial.apex_height_m == pytest.approx(planar.apex_z_m, abs=1e-5)
    assert spatial.impact_speed_m_s == pytest.approx(planar.impact_speed_m_s, abs=1e-5)
    tolerance_deg = math.degrees(1e-7)
    assert spatial.alpha_start_deg == pytest.approx(math.degrees(state.alpha0_rad), abs=1e-9)
    assert spatial.alpha_min_deg == pytest.approx(planar.alpha_min_deg, abs=tolerance_deg)
    assert spatial.alpha_max_deg == pytest.approx(planar.alpha_max_deg, abs=tolerance_deg)
    assert spatial.attitude_min_deg == pytest.approx(planar.attitude_min_deg, abs=tolerance_deg)
    assert spatial.attitude_max_deg == pytest.approx(planar.attitude_max_deg, abs=tolerance_deg)
    assert spatial.mode == planar.mode


def test_the_planar_cases_cover_both_modes(flat: FallModel) -> None:
    modes = {flat.forecast(state, record=False).mode for state in CASES.values()}
    assert modes == {"RM", "OM"}


def test_any_azimuth_is_the_same_fall(flat: FallModel) -> None:
    """The flat Earth is isotropic: the fall along azimuth 30 deg is the one along 90 deg,
    turned (tolerance 1e-6 m at rtol 1e-12: the components differ, so the steps do)."""
    model = flat.with_settings(rtol=1e-12)
    state = CASES["fast tumble"]
    east = model.forecast_release(release_from_planar(state, 90.0, model), record=False)
    turned = model.forecast_release(release_from_planar(state, 30.0, model), record=False)
    assert east.impact_enu_m is not None and turned.impact_enu_m is not None
    a = math.radians(30.0)
    distance = east.impact_enu_m[0]
    np.testing.assert_allclose(
        turned.impact_enu_m[:2], [distance * math.sin(a), distance * math.cos(a)], atol=1e-6
    )
    assert turned.alpha_max_deg == pytest.approx(east.alpha_max_deg, abs=1e-6)


def point_mass(model: FallModel) -> FallModel:
    values = dict(
        default_parameters(),
        **{
            "model.earth": model.settings.earth,
            "vehicle.cl_alpha": 0.0,
            "vehicle.k_induced": 0.0,
            "vehicle.cd0": 0.8,
            "model.wake": "off",
        },
    )
    return FallModel.from_parameters(values).with_settings(rtol=1e-12)


def random_releases(rng: np.random.Generator, n: int) -> Release:
    velocity = rng.normal(0.0, 200.0, (n, 3))
    velocity[:, 2] = np.abs(velocity[:, 2])
    return Release(
        position_enu_m=np.column_stack([rng.normal(0.0, 500.0, (n, 2)), rng.uniform(1e3, 5e3, n)]),
        velocity_enu_m_s=velocity,
        body_axis_enu=rng.normal(size=(n, 3)),
        angular_velocity_enu_rad_s=rng.normal(0.0, 0.5, (n, 3)),
        plane_normal_enu=np.tile([0.0, -1.0, 0.0], (n, 1)),
        wind_draws=np.zeros((n, 2)),
    )


@pytest.mark.parametrize("earth", ["flat", "round"])
def test_point_mass_acceleration_ignores_the_body(earth: str) -> None:
    model = point_mass(
        FallModel.from_parameters(dict(default_parameters(), **{"model.earth": earth}))
    )
    rng = np.random.default_rng(5)
    release = random_releases(rng, 20)
    turned = Release(
        release.position_enu_m,
        release.velocity_enu_m_s,
        rng.normal(size=(20, 3)),
        rng.normal(0.0, 2.0, (20, 3)),
        release.plane_normal_enu,
        release.wind_draws,
    )
    wake, breaks, coef = model._aero_args
    heights, table, has_wind = model._wind_args
    for one in (release, turned):
        inputs = kernel_inputs(model, one, None)
        derivatives = []
        for i in range(one.size):
            dy = np.empty(layout.N_STATE_3D)
            code = tumbling_rhs_array(
                inputs.y0[i], inputs.constants[i], inputs.params[i], model._settings_array_3d,
                wake, breaks, coef, heights, table, has_wind, dy,
            )  # fmt: skip
            assert code == layout.REASON_NONE
            derivatives.append(dy[:6].copy())
        if one is release:
            first = np.array(derivatives)
        else:
            np.testing.assert_array_equal(np.array(derivatives), first)  # exactly
    a = model.integrate_releases(release)
    b = model.integrate_releases(turned)
    assert np.all(a.impacted) and np.all(b.impacted)
    np.testing.assert_allclose(a.impact_enu_m, b.impact_enu_m, rtol=0, atol=1e-6)
    np.testing.assert_allclose(a.fall_time_s, b.fall_time_s, rtol=0, atol=1e-8)


def uniform_wind(tmp_path: Path, east: float, north: float) -> WindProfile:
    path = tmp_path / "uniform.csv"
    path.write_text(f"altitude_m,east_m_s,north_m_s\n0,{east},{north}\n20000,{east},{north}\n")
    return WindProfile.from_csv(path)


@pytest.mark.parametrize("name", ["base 1 (RM)", "fast tumble", "tail first dive"])
def test_uniform_wind_is_a_galilean_change_of_frame(
    flat: FallModel, tmp_path: Path, name: str
) -> None:
    wind = np.array([25.0, -40.0, 0.0])
    still = flat.with_settings(**TIGHT)  # steps of 5 ms: alpha ranges sampled alike
    windy = still.with_wind(uniform_wind(tmp_path, wind[0], wind[1]))
    assert windy.uses_3d
    release = release_from_planar(CASES[name], 90.0, still)
    in_wind = windy.forecast_release(release, record=False)
    relative = Release(
        release.position_enu_m,
        release.velocity_enu_m_s - wind,
        release.body_axis_enu,
        release.angular_velocity_enu_rad_s,
        release.plane_normal_enu,
        release.wind_draws,
    )
    in_air = still.forecast_release(relative, record=False)
    assert in_wind.impact_enu_m is not None and in_air.impact_enu_m is not None
    assert in_wind.fall_time_s == pytest.approx(in_air.fall_time_s, abs=1e-8)
    np.testing.assert_allclose(
        in_wind.impact_enu_m, in_air.impact_enu_m + wind * in_air.fall_time_s, rtol=0, atol=1e-6
    )
    assert in_wind.impact_velocity_enu_m_s is not None
    assert in_air.impact_velocity_enu_m_s is not None
    np.testing.assert_allclose(
        in_wind.impact_velocity_enu_m_s, in_air.impact_velocity_enu_m_s + wind, atol=1e-6
    )
    tolerance_deg = math.degrees(1e-7)
    assert in_wind.alpha_start_deg == pytest.approx(in_air.alpha_start_deg, abs=tolerance_deg)
    assert in_wind.alpha_min_deg == pytest.approx(in_air.alpha_min_deg, abs=tolerance_deg)
    assert in_wind.alpha_max_deg == pytest.approx(in_air.alpha_max_deg, abs=tolerance_deg)
    assert in_wind.mode == in_air.mode
    # and the wind matters: the Earth-relative fall is not the still-air one
    plain = still.forecast_release(release, record=False)
    assert plain.impact_enu_m is not None
    assert np.linalg.norm(plain.impact_enu_m - in_wind.impact_enu_m) > 10.0


def test_member_draws_disperse_the_wind(flat: FallModel, tmp_path: Path) -> None:
    """A member drawing d sees mean + d sigma: with a uniform profile that is again a uniform
    wind, so the fall is the Galilean shift of the still-air one (tolerance as above)."""
    path = tmp_path / "sigma.csv"
    path.write_text(
        "altitude_m,east_m_s,north_m_s,sigma_east_m_s,sigma_north_m_s\n0,10,0,4,2\n9000,10,0,4,2\n"
    )
    model = flat.with_settings(rtol=1e-12).with_wind(WindProfile.from_csv(path))
    base = release_from_planar(CASES["dive (OM)"], 90.0, model)
    draws = np.array([[0.0, 0.0], [1.5, -2.0]])
    releases = Release(
        np.repeat(base.position_enu_m, 2, axis=0),
        np.repeat(base.velocity_enu_m_s, 2, axis=0),
        np.repeat(base.body_axis_enu, 2, axis=0),
        np.repeat(base.angular_velocity_enu_rad_s, 2, axis=0),
        np.repeat(base.plane_normal_enu, 2, axis=0),
        draws,
    )
    result = model.integrate_releases(releases)
    for member, (d_east, d_north) in enumerate(draws):
        wind = np.array([10.0 + 4.0 * d_east, 2.0 * d_north, 0.0])
        relative = Release(
            base.position_enu_m,
            base.velocity_enu_m_s - wind,
            base.body_axis_enu,
            base.angular_velocity_enu_rad_s,
            base.plane_normal_enu,
            np.zeros((1, 2)),
        )
        in_air = flat.with_settings(rtol=1e-12).integrate_releases(relative)
        np.testing.assert_allclose(
            result.impact_enu_m[member],
            in_air.impact_enu_m[0] + wind * in_air.fall_time_s[0],
            rtol=0,
            atol=1e-6,
        )
