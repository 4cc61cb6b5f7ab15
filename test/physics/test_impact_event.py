"""The ground-impact event: where and when, no impact within the time limit, start below.

The reference for the impact point uses no interpolant at all: scipy's DOP853 at rtol 1e-12
integrates the same right-hand side from 0 to a trial end time T, and T is corrected by
Newton's method on Z(T) - ground (slope dZ/dt from the right-hand side) until the miss is
below 1e-9 m. Every trial is a fresh integration ending exactly at T, so the reference
carries only DOP853's global error at rtol 1e-12 (~1e-9 m over these falls).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tumble_ros.parameters import default_parameters
from tumble_ros.physics import layout
from tumble_ros.physics.fall import BASE_CONFIGURATION, FallModel, InitialState
from tumble_ros.physics.fronts import model_rhs
from tumble_ros.physics.reference import reference_impact

G = 9.80665
LOCATION_TOLERANCE_M = 1e-3  # the figure


@pytest.fixture(scope="module")
def nominal() -> FallModel:
    return FallModel.from_parameters(default_parameters())


def shooting_impact(model: FallModel, state: InitialState, t_guess: float) -> tuple[float, float]:
    """(impact X, impact time) by Newton shooting on the end time, no dense output."""
    p = model.parameter_row()
    y0 = model.initial_vectors(state.as_array()[None, :], p[None, :])[0]
    settings = model.settings.as_array()
    wake, breaks, coef = model._aero_args
    code, root = model.settings.model_code, model.settings.root_code
    dy = np.empty(layout.N_STATE)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        assert model_rhs(code, root, t, y, p, settings, wake, breaks, coef, dy) == 0
        return dy.copy()

    end = t_guess
    for _ in range(20):
        solution = solve_ivp(rhs, (0.0, end), y0, method="DOP853", rtol=1e-12, atol=1e-12)
        assert solution.success
        y_end = solution.y[:, -1]
        miss = y_end[1] - model.settings.ground_altitude_m
        if abs(miss) < 1e-9:
            return float(y_end[0]), end
        end -= miss / rhs(end, y_end)[1]
    raise AssertionError("shooting did not converge")


STATES = {
    "base_1": BASE_CONFIGURATION,
    "dive": InitialState(math.radians(5.0), 0.01, 300.0, math.radians(-20.0), 100.0, 3000.0),
    "lob": InitialState(math.radians(-40.0), -0.02, 80.0, math.radians(45.0), -30.0, 800.0),
}


@pytest.mark.parametrize("name", sorted(STATES))
@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_impact_point_located_to_a_millimetre(nominal: FallModel, kind: str, name: str) -> None:
    """Kernel at rtol 1e-10, where its integration error (~1e-5 m) is far below 1 mm, so
    the comparison measures the event location: tolerance 1 mm in X, 1e-5 s in time
    (1 mm over a vertical speed >= 100 m/s)."""
    model = nominal.with_settings(kind=kind, root="physical", rtol=1e-10)
    state = STATES[name]
    forecast = model.forecast(state, record=False)
    assert forecast.status == "impact"
    x_ref, t_ref = shooting_impact(model, state, forecast.fall_time_s)
    assert abs(forecast.impact_x_m - x_ref) < LOCATION_TOLERANCE_M
    assert abs(forecast.fall_time_s - t_ref) < 1e-5
    # the batch path locates the same point
    batch = model.integrate_members(state.as_array()[None, :])
    assert abs(batch.out[0, layout.O_X] - x_ref) < LOCATION_TOLERANCE_M
    assert batch.out[0, layout.O_Z] == pytest.approx(model.settings.ground_altitude_m, abs=1e-6)


@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_scipy_event_reference_agrees_with_shooting(nominal: FallModel, kind: str) -> None:
    """The event-based reference of the batch tests (solve_ivp's DOP853 event on its dense
    output) against the interpolant-free shooting: tolerance 1e-6 m at rtol 1e-12."""
    model = nominal.with_settings(kind=kind, root="physical")
    state = STATES["base_1"]
    ref = reference_impact(model, state.as_array(), method="DOP853", rtol=1e-12)
    x_ref, t_ref = shooting_impact(model, state, ref.fall_time_s)
    assert abs(ref.impact_x_m - x_ref) < 1e-6
    assert abs(ref.fall_time_s - t_ref) < 1e-8


@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_impact_on_raised_ground_in_vacuum_matches_the_parabola(
    nominal: FallModel, kind: str
) -> None:
    """Ground at world z = 250 m, start at 250 m going up (on the ground: not an impact, the
    event is a downward crossing), vacuum (origin at 200 km; heights are ellipsoidal, so the
    ground is at 200.25 km). Closed form; tolerance 1 mm (the vacuum integration is exact,
    see test_vacuum)."""
    model = nominal.with_settings(
        kind=kind, root="physical", ground_altitude_m=200e3 + 250.0, origin_altitude_m=200e3
    )
    speed, gamma0 = 120.0, math.radians(35.0)
    forecast = model.forecast(InitialState(0.2, 0.0, speed, gamma0, 10.0, 250.0), record=False)
    t_expected = 2.0 * speed * math.sin(gamma0) / G  # back down to the launch height
    assert forecast.status == "impact"
    assert forecast.fall_time_s == pytest.approx(t_expected, abs=1e-6)
    assert forecast.impact_x_m == pytest.approx(
        10.0 + speed * math.cos(gamma0) * t_expected, abs=LOCATION_TOLERANCE_M
    )


@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_fall_longer_than_the_time_limit_is_no_impact(nominal: FallModel, kind: str) -> None:
    model = nominal.with_settings(kind=kind, max_fall_time_s=10.0)  # the fall takes ~40 s
    forecast = model.forecast(BASE_CONFIGURATION)
    assert forecast.status == "no_impact"
    assert not forecast.impact
    assert forecast.impact_x_m is None
    assert forecast.fall_time_s is None
    assert forecast.impact_speed_m_s is None
    assert forecast.end_time_s == pytest.approx(10.0, abs=1e-12)
    assert forecast.trajectory.z_m[-1] > 0.0
    json = forecast.to_json_dict()
    assert json["impact"] is False and json["impact_x_m"] is None
    batch = model.integrate_members(BASE_CONFIGURATION.as_array()[None, :])
    assert batch.status[0] == layout.STATUS_NO_IMPACT
    assert batch.out[0, layout.O_TIME] == pytest.approx(10.0, abs=1e-12)


@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_start_below_the_ground_is_refused(nominal: FallModel, kind: str) -> None:
    model = nominal.with_settings(kind=kind, ground_altitude_m=100.0)
    state = InitialState(0.1, 0.0, 150.0, math.radians(80.0), 0.0, 50.0)
    forecast = model.forecast(state)
    assert forecast.status == "below_ground"
    assert forecast.impact_x_m is None and forecast.fall_time_s is None
    assert "below the ground" in forecast.reason
    batch = model.integrate_members(state.as_array()[None, :])
    assert batch.status[0] == layout.STATUS_FAILED
