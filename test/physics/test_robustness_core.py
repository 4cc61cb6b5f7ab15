"""Robustness of the physics core (docs/robustness.md): what a bad member or state comes to.

- A physics failure inside the integrator (a zero mass or inertia, drag so large that the step
  size underflows, a first derivative that overflows) marks that member failed with a reason;
  the rest of the batch is integrated exactly as without it, in the serial and the parallel
  kernel alike. Before the fix in this change a zero mass or inertia raised ZeroDivisionError
  inside the compiled kernel (SystemError from the parallel one) and lost the whole batch.
- Orbital speed: the flat-Earth model brings down a horizontal orbital state (an impact beyond
  its validity, tumble_ros/forecast/validity.py says so), and reports no impact within
  ``model.max_fall_time_s`` for a steep one, with the reason.
- Above the atmosphere model's top (86 km) there is vacuum, not an error: the exact model and
  the free-fall model's physical route fall on the vacuum parabola there. The paper's literal
  roots divide by the density (eq. 10) and fail with that reason.
- Below the ground: ``below_ground`` with the heights in the reason.

Tolerances: the vacuum parabola is integrated exactly by a fifth-order method up to rounding
(its third derivative is zero), so positions above 86 km agree to 1e-6 m relative to the
kilometre-scale numbers; bit-identical results for the good members of a batch with and without
a failing one, since members are integrated independently.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tumble_ros.forecast.termination_record import record_status
from tumble_ros.parameters import default_parameters
from tumble_ros.physics import layout
from tumble_ros.physics.atmosphere import TOP_ALTITUDE_M
from tumble_ros.physics.fall import FallModel, InitialState

PARAMETERS = default_parameters()
EXACT = FallModel.from_parameters(PARAMETERS)
GOOD = InitialState(
    alpha0_rad=0.5, alphadot0_rad_s=0.0, speed_m_s=200.0, gamma0_rad=0.3, z0_m=3000.0
)

# (label, parameter column, value, expected reason)
BAD_MEMBERS = [
    ("zero inertia", layout.P_INERTIA, 0.0, layout.REASON_NON_FINITE),
    ("zero mass", layout.P_MASS, 0.0, layout.REASON_NON_FINITE),
    ("tiny mass: the first derivative overflows", layout.P_MASS, 1e-300, None),
    ("huge pitching moment", layout.P_CM_FACTOR, 1e200, None),
    ("huge drag: step size underflow", layout.P_CD_FACTOR, 1e30, layout.REASON_STEP_UNDERFLOW),
    ("non-finite parameter", layout.P_CL_FACTOR, math.nan, layout.REASON_NON_FINITE),
]


def _batch(column: int, value: float, size: int = 5) -> tuple[np.ndarray, np.ndarray]:
    states = np.tile(GOOD.as_array(), (size, 1))
    states[:, 1] += np.linspace(0.0, 0.02, size)  # members differ a little
    params = np.repeat(EXACT.parameter_row()[None, :], size, axis=0)
    params[2, column] = value
    return states, params


@pytest.mark.parametrize("parallel", [False, True], ids=["serial", "parallel"])
@pytest.mark.parametrize(
    ("label", "column", "value", "reason"), BAD_MEMBERS, ids=[m[0] for m in BAD_MEMBERS]
)
def test_a_failing_member_is_marked_failed_and_the_rest_still_count(
    label: str, column: int, value: float, reason: int | None, parallel: bool
) -> None:
    states, params = _batch(column, value)
    result = EXACT.integrate_members(states, params, parallel=parallel)
    assert result.status[2] == layout.STATUS_FAILED, label
    assert result.reason[2] != layout.REASON_NONE
    assert layout.REASON_TEXT[int(result.reason[2])]
    if reason is not None:
        assert result.reason[2] == reason, layout.REASON_TEXT[int(result.reason[2])]
    assert result.failed.tolist() == [False, False, True, False, False]
    good = [0, 1, 3, 4]
    alone = EXACT.integrate_members(states[good], params[good], parallel=parallel)
    assert np.all(result.status[good] == layout.STATUS_IMPACT)
    np.testing.assert_array_equal(result.out[good], alone.out)
    assert np.all(np.isfinite(result.out[good]))


def test_a_single_forecast_with_a_zero_inertia_fails_with_a_reason() -> None:
    """vehicle.radius_of_gyration_m = 1e-200 passes the schema (>= 0); I = m r^2 is then 0."""
    model = FallModel.from_parameters({**PARAMETERS, "vehicle.radius_of_gyration_m": 1e-200})
    assert model.body.inertia_kg_m2 == 0.0
    forecast = model.forecast(GOOD, record=True)
    assert forecast.status == "failed"
    assert forecast.reason == layout.REASON_TEXT[layout.REASON_NON_FINITE]
    status, reason = record_status(forecast)
    assert status == "error" and reason is not None and "non-finite" in reason
    assert forecast.impact_x_m is None and forecast.fall_time_s is None


def test_the_initial_flight_path_rate_of_a_massless_member_is_not_an_exception() -> None:
    params = EXACT.parameter_row()[None, :].copy()
    params[0, layout.P_MASS] = 0.0
    for model in (EXACT, EXACT.with_settings(kind="free_fall")):
        rates = model.flight_path_rates(GOOD.as_array()[None, :], params)
        assert not np.isfinite(rates[0])  # L/m with m = 0: the member then fails as non-finite


# -- orbital speed ------------------------------------------------------------------------------


def test_a_horizontal_orbital_state_lands_on_the_flat_earth_far_downrange() -> None:
    """7.8 km/s level at 200 km: constant gravity brings it down in about 200 s (sqrt(2h/g)),
    1,600 km downrange, an answer beyond the flat-Earth model's validity."""
    state = InitialState(0.1, 0.0, 7800.0, 0.0, 0.0, 200e3)
    forecast = EXACT.forecast(state, record=False)
    assert forecast.status == "impact"
    assert forecast.fall_time_s == pytest.approx(math.sqrt(2 * 200e3 / 9.80665), rel=0.05)
    assert forecast.impact_x_m is not None and forecast.impact_x_m > 1.0e6


def test_a_steep_orbital_state_has_no_impact_within_the_maximum_fall_time() -> None:
    state = InitialState(0.1, 0.0, 7900.0, math.radians(45.0), 0.0, 200e3)
    forecast = EXACT.forecast(state, record=True)
    assert forecast.status == "no_impact"
    assert forecast.impact_x_m is None and forecast.fall_time_s is None
    assert forecast.end_time_s == EXACT.settings.max_fall_time_s
    status, reason = record_status(forecast)
    assert status == "no_impact"
    assert reason == "no ground impact within model.max_fall_time_s (900 s)"
    assert forecast.to_json_dict()["impact"] is False


# -- above the atmosphere -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "model",
    [EXACT, EXACT.with_settings(kind="free_fall", root="physical")],
    ids=["exact", "free_fall-physical"],
)
def test_above_the_atmosphere_the_fall_is_the_vacuum_parabola(model: FallModel) -> None:
    z0, speed, gamma = 150e3, 1000.0, 0.3
    forecast = model.forecast(InitialState(0.1, 0.01, speed, gamma, 0.0, z0), record=True)
    assert forecast.status == "impact"
    trajectory = forecast.trajectory
    assert trajectory is not None
    above = trajectory.z_m > TOP_ALTITUDE_M + 1.0
    assert np.count_nonzero(above) >= 3 and not above.all()
    t = trajectory.t_s[above]
    g = model.settings.gravity_m_s2
    x_vacuum = speed * math.cos(gamma) * t
    z_vacuum = z0 + speed * math.sin(gamma) * t - 0.5 * g * t**2
    np.testing.assert_allclose(trajectory.x_m[above], x_vacuum, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(trajectory.z_m[above], z_vacuum, rtol=1e-6)
    # then the air slows it: it lands short of the vacuum range
    t_vacuum = (
        speed * math.sin(gamma) + math.sqrt((speed * math.sin(gamma)) ** 2 + 2 * g * z0)
    ) / g
    assert forecast.impact_x_m is not None
    assert 0.0 < forecast.impact_x_m < speed * math.cos(gamma) * t_vacuum


@pytest.mark.parametrize("root", ["plus", "minus"])
def test_the_literal_roots_above_the_atmosphere_fail_with_the_reason(root: str) -> None:
    model = EXACT.with_settings(kind="free_fall", root=root)
    forecast = model.forecast(InitialState(0.1, 0.01, 1000.0, 0.3, 0.0, 150e3), record=False)
    assert forecast.status == "failed"
    assert "vacuum" in forecast.reason


# -- below the ground ---------------------------------------------------------------------------


def test_a_state_below_the_ground_is_refused_with_the_heights() -> None:
    forecast = EXACT.forecast(InitialState(0.1, 0.0, 100.0, 0.0, 0.0, -5.0))
    assert forecast.status == "below_ground"
    assert forecast.reason == "initial height -5.0 m is below the ground (0.0 m)"
    status, reason = record_status(forecast)
    assert status == "error" and reason is not None and "below the ground" in reason


def test_members_released_below_the_ground_fail_in_a_batch() -> None:
    states = np.tile(GOOD.as_array(), (3, 1))
    states[1, 5] = -10.0
    result = EXACT.integrate_members(states)
    assert result.status.tolist() == [1, 3, 1]
    assert result.reason[1] == layout.REASON_BELOW_GROUND
