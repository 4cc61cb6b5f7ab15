"""Sign conventions (docs/model.md, section 1): cp_offset_m < 0 is statically stable, alpha positive
nose-up from the velocity, in both models.

A compact body (R = 0.5 m, l = 5 m, C_L_alpha = 2, |a| = 1 m: C_M_alpha = +-0.4) that is
heavy for its size (1 t) and fast (250 m/s down at 60 deg from 5 km): the pitch frequency
sqrt(q S l |C_M_alpha| / I) is ~6 rad/s, some twenty periods over the 20 s fall, so the
aerodynamic moment dominates the attitude.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tumble_ros.physics.body import Body, radius_of_gyration
from tumble_ros.physics.fall import FallForecast, FallModel, InitialState, ModelSettings

RADIUS = 0.5
LENGTH = 5.0


def compact_body(cp_offset_m: float, mass_kg: float = 1000.0) -> Body:
    return Body(
        mass_kg=mass_kg,
        reference_area_m2=math.pi * RADIUS**2,
        length_m=LENGTH,
        radius_of_gyration_m=radius_of_gyration(RADIUS, LENGTH),
        cl_alpha=2.0,
        cp_offset_m=cp_offset_m,
        cd0=0.1,
        k_induced=0.5,
    )


FAST_DIVE = InitialState(math.radians(20.0), 0.0, 250.0, math.radians(-60.0), 0.0, 5000.0)


def alpha_history(kind: str, cp_offset_m: float) -> tuple[FallForecast, np.ndarray]:
    """The fast dive's forecast and its continuous alpha, deg."""
    model = FallModel(compact_body(cp_offset_m), ModelSettings(kind=kind))
    forecast = model.forecast(FAST_DIVE)
    assert forecast.status == "impact"
    return forecast, np.degrees(forecast.trajectory.alpha_rad)


@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_stable_body_oscillates_about_zero(kind: str) -> None:
    forecast, alpha = alpha_history(kind, cp_offset_m=-1.0)
    assert compact_body(-1.0).cm_alpha < 0.0
    # alpha swings through zero, both ways, many times
    sign_changes = np.count_nonzero(np.diff(np.sign(alpha)) != 0)
    assert sign_changes >= 10
    assert np.min(alpha) < -5.0 and np.max(alpha) > 5.0
    # and stays in the stable well around 0: the unstable equilibria are at +-90 deg
    assert np.all(np.abs(alpha) < 90.0)
    assert forecast.mode == "OM"
    # first move: back towards 0 (a stable moment on a nose-up alpha is nose-down)
    assert alpha[1] < alpha[0]


@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_unstable_body_departs_from_zero(kind: str) -> None:
    forecast, alpha = alpha_history(kind, cp_offset_m=+1.0)
    assert compact_body(+1.0).cm_alpha > 0.0
    # pushed away from 0 (upwards from +20 deg) to beyond broadside
    assert alpha[1] > alpha[0]
    assert np.max(np.abs(alpha)) > 90.0
    # it does not come back through 0 before it has passed 90 deg
    passed_broadside = int(np.argmax(np.abs(alpha) > 90.0))
    assert np.all(alpha[:passed_broadside] > 0.0)


def test_stable_body_weathervanes_in_the_exact_model() -> None:
    """A light stable body (20 kg, the same shape) released at 50 m/s, 20 deg off the wind,
    from 5 km: in the exact model the flight path follows the body (lift, eq. 1b), which
    damps the pitch oscillation, and alpha decays to ~0 as the body reaches its terminal
    speed sqrt(2 m g / (rho S C_D0)) (C_D = C_D0 at alpha = 0).

    Tolerances: the last fifth of the fall stays within 1 deg of 0 (observed < 1e-3 deg);
    the amplitude decreases from each fifth of the fall to the next; the final speed is
    within 3 % of the sea-level terminal speed (the body is still slowing down from the
    thinner air above: observed 1 %)."""
    body = compact_body(-1.0, mass_kg=20.0)
    model = FallModel(body, ModelSettings(kind="exact"))
    state = InitialState(math.radians(20.0), 0.0, 50.0, math.radians(-60.0), 0.0, 5000.0)
    forecast = model.forecast(state)
    assert forecast.status == "impact"
    trajectory = forecast.trajectory
    t = trajectory.t_s
    alpha = np.abs(np.degrees(trajectory.alpha_rad))
    fifths = [np.max(alpha[(t >= k * t[-1] / 5) & (t <= (k + 1) * t[-1] / 5)]) for k in range(5)]
    assert fifths[-1] < 1.0, fifths
    assert all(later < earlier for earlier, later in zip(fifths, fifths[1:], strict=False)), fifths
    assert forecast.mode == "OM"
    terminal = math.sqrt(2.0 * body.mass_kg * 9.80665 / (1.225 * body.reference_area_m2 * 0.1))
    assert forecast.impact_speed_m_s == pytest.approx(terminal, rel=0.03)
