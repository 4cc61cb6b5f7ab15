"""The live footprint's refreshes: seeds, clock, look-ahead (tumble_ros.forecast.live_footprint)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.live_footprint import (
    FootprintSettings,
    FootprintTracker,
    ensemble_footprint,
    footprint_model,
    lead_state,
    measured_acceleration,
    refresh_geojson,
    refresh_seed,
    stamp_ns,
)
from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
from tumble_ros.parameters import default_parameters
from tumble_ros.physics import FallModel

PARAMETERS = default_parameters()
MODEL = FallModel.from_parameters(PARAMETERS)
DISPERSIONS = Dispersions.from_parameters(PARAMETERS)
#: Small ensembles: these tests are about the bookkeeping, not the claim.
SIZE = 65
SETTINGS = replace(FootprintSettings.from_parameters(PARAMETERS), ensemble_size=SIZE)
ATTITUDE = quaternion_from_heading_pitch(0.3, math.radians(70.0))
RATES = np.array([0.01, -0.02, 0.005])


def climbing(stamp_s: float, acceleration: np.ndarray | None = None) -> VehicleState:
    """A vehicle through 3 km at 200 m/s, 60 deg up, at constant ``acceleration`` (m/s^2)
    from stamp 0 (so every state of it lies on one parabola)."""
    a = np.zeros(3) if acceleration is None else np.asarray(acceleration, dtype=float)
    gamma = math.radians(60.0)
    v0 = 200.0 * np.array([math.cos(gamma), 0.0, math.sin(gamma)])
    p0 = np.array([0.0, 0.0, 3000.0])
    return VehicleState(
        stamp_s=stamp_s,
        position_m=p0 + v0 * stamp_s + 0.5 * a * stamp_s**2,
        velocity_m_s=v0 + a * stamp_s,
        orientation_xyzw=ATTITUDE,
        angular_velocity_rad_s=RATES,
    )


def test_settings_read_the_new_parameters() -> None:
    settings = FootprintSettings.from_parameters(PARAMETERS)
    assert (settings.containment, settings.confidence) == (0.997, 0.95)
    assert settings.ensemble_size == 2000 and settings.lead_s == 2.0


def test_the_footprint_integrates_at_its_own_tolerance() -> None:
    assert FootprintSettings.from_parameters(PARAMETERS).rtol == 1e-5
    assert footprint_model(MODEL, replace(SETTINGS, rtol=None)) is MODEL
    assert footprint_model(MODEL, replace(SETTINGS, rtol=MODEL.settings.rtol)) is MODEL
    loose = footprint_model(MODEL, replace(SETTINGS, rtol=1e-4))
    assert loose.settings == replace(MODEL.settings, rtol=1e-4)
    assert footprint_model(MODEL, replace(SETTINGS, rtol=1e-4)) is loose  # built once

    def impacts(rtol: float) -> np.ndarray:
        debris = ensemble_footprint(
            MODEL, climbing(0.0), DISPERSIONS, 17, 3, replace(SETTINGS, rtol=rtol)
        )
        return debris.impacts.impact_enu_m

    tight, rough = impacts(1e-9), impacts(1e-4)
    # Another tolerance integrates differently (not bit for bit), and stays within the error
    # 1e-4 allows: 50 m is above the largest move of any of 10000 breakup pieces measured at
    # 1e-4 against 1e-7 (30 m), and far below the footprint's scale (kilometres).
    assert not np.array_equal(tight, rough)
    assert np.max(np.linalg.norm(tight - rough, axis=1)) < 50.0


def test_refresh_seeds_are_reproducible_and_independent() -> None:
    seed = refresh_seed(7, 1_700_000_000_250_000_000)
    assert seed == refresh_seed(7, 1_700_000_000_250_000_000)  # a replay gets the same one
    others = {
        refresh_seed(7, 1_700_000_000_250_000_001),  # the next nanosecond
        refresh_seed(8, 1_700_000_000_250_000_000),  # another base seed
        refresh_seed(7, 1_700_000_000_250_000_000, stream=1),  # the look-ahead's
        refresh_seed(7, -5),  # a stamp before the epoch of a simulated clock
    }
    assert seed not in others and len(others) == 4
    assert all(0 <= s < 2**63 for s in others | {seed})
    assert stamp_ns(12.25) == 12_250_000_000 and stamp_ns(-0.5) == -500_000_000


def test_constant_acceleration_is_measured_and_carried_ahead_exactly() -> None:
    # Closed form: the states lie on p0 + v0 t + a t^2 / 2, so the fitted slope of velocity is a
    # and the extrapolation lands on the parabola. 1e-9 m/s^2 and 1e-7 m: round-off of sums of
    # km-sized numbers (double precision, a few ulp of 1e4 m).
    acceleration = np.array([3.0, -1.5, 22.0])
    for stamps in ([10.0, 10.2], [9.0, 9.5, 9.7, 10.0, 10.2]):
        states = [climbing(t, acceleration) for t in reversed(stamps)]  # order does not matter
        np.testing.assert_allclose(measured_acceleration(states), acceleration, atol=1e-9)
        ahead = lead_state(states, 2.0)
        truth = climbing(12.2, acceleration)
        assert ahead.stamp_s == pytest.approx(12.2, abs=1e-12)
        np.testing.assert_allclose(ahead.position_m, truth.position_m, atol=1e-7)
        np.testing.assert_allclose(ahead.velocity_m_s, truth.velocity_m_s, atol=1e-9)
        # Attitude and rates held.
        np.testing.assert_array_equal(ahead.orientation_xyzw, ATTITUDE)
        np.testing.assert_array_equal(ahead.angular_velocity_rad_s, RATES)
    newest = climbing(10.2, acceleration)
    assert lead_state([climbing(10.0, acceleration), newest], 0.0) is newest


def test_noisy_velocities_give_their_least_squares_slope() -> None:
    # The slope of a straight-line fit: for stamps 0, 1, 2 and velocities 0, 1 + e, 2 it is 1
    # whatever e (the middle sample has no leverage). Exact to round-off.
    states = [climbing(float(t)) for t in range(3)]
    base = [state.velocity_m_s for state in states]
    bumped = [
        replace(state, velocity_m_s=v + np.array([t, 5.0 * (t == 1), 0.0]))
        for t, (state, v) in enumerate(zip(states, base, strict=True))
    ]
    np.testing.assert_allclose(measured_acceleration(bumped), [1.0, 0.0, 0.0], atol=1e-12)


def test_the_acceleration_needs_two_instants() -> None:
    with pytest.raises(ValueError, match="two or more instants"):
        measured_acceleration([climbing(1.0)])
    with pytest.raises(ValueError, match="two or more instants"):
        lead_state([climbing(1.0), climbing(1.0)], 2.0)
    with pytest.raises(ValueError, match="lead_s"):
        lead_state([climbing(1.0), climbing(2.0)], -1.0)


def test_each_refresh_draws_fresh_members_and_a_replay_the_same() -> None:
    # The same state at two stamps: different members (the seed follows the stamp); the same
    # stamp again, in a new tracker (a replay): the same impacts, bit for bit.
    first = FootprintTracker(10.0).refresh(MODEL, climbing(1.0), DISPERSIONS, SIZE, 3, SETTINGS)
    moved = FootprintTracker(10.0).refresh(
        MODEL, replace(climbing(1.0), stamp_s=1.5), DISPERSIONS, SIZE, 3, SETTINGS
    )
    again = FootprintTracker(10.0).refresh(MODEL, climbing(1.0), DISPERSIONS, SIZE, 3, SETTINGS)
    a, b, c = (r.current.impacts.impact_enu_m for r in (first, moved, again))
    assert not np.allclose(a[1:], b[1:])
    np.testing.assert_array_equal(a, c)
    # member 0 is the nominal, the same in both, and not one of the footprint's members
    np.testing.assert_array_equal(a[0], b[0])
    assert first.current.footprint.members_total == SIZE - 1


def test_the_tracker_follows_the_callers_clock() -> None:
    tracker = FootprintTracker(window_s=2.0)
    for stamp in (100.0, 100.5, 101.0):
        result = tracker.refresh(
            MODEL, climbing(stamp), DISPERSIONS, SIZE, 3, SETTINGS, now_s=stamp
        )
        assert result.reset is False
    assert result.states_in_window == 3
    # No state for a while: the window empties by the clock alone.
    assert tracker.advance(103.5) is False
    # A replay loops back to its start: the union restarts, and the refresh says so.
    looped = tracker.refresh(MODEL, climbing(100.0), DISPERSIONS, SIZE, 3, SETTINGS, now_s=20.0)
    assert looped.reset is True and looped.states_in_window == 1
    assert looped.rolling is not None
    assert looped.rolling.equals(looped.current.footprint.polygon)


def test_the_look_ahead_joins_the_union_under_the_current_stamp() -> None:
    acceleration = np.array([0.0, 0.0, 30.0])
    states = [climbing(t, acceleration) for t in (9.8, 10.0)]
    ahead = lead_state(states, SETTINGS.lead_s)
    tracker = FootprintTracker(window_s=10.0)
    result = tracker.refresh(MODEL, states[-1], DISPERSIONS, SIZE, 3, SETTINGS, lead=ahead)
    assert result.lead is not None and result.states_in_window == 1
    current, lead = result.current.footprint.polygon, result.lead.footprint.polygon
    assert current is not None and lead is not None and result.rolling is not None
    # 1e-6 m: the union's overlay round-off.
    grown = result.rolling.buffer(1e-6)
    assert grown.covers(current) and grown.covers(lead)
    # Two seconds more of thrust upwards: the nominal falls from higher, farther downrange.
    assert result.lead.iip_enu_m is not None and result.current.iip_enu_m is not None
    assert result.lead.iip_enu_m[0] > result.current.iip_enu_m[0]
    assert result.confidence_achieved == min(
        result.current.footprint.confidence_achieved, result.lead.footprint.confidence_achieved
    )
    assert any(w.startswith("look-ahead: ") for w in result.warnings)


def test_the_geojson_says_what_the_footprint_claims() -> None:
    tracker = FootprintTracker(window_s=10.0)
    result = tracker.refresh(MODEL, climbing(1.0), DISPERSIONS, SIZE, 3, SETTINGS)
    origin = GeodeticOrigin.from_parameters(PARAMETERS)
    properties = refresh_geojson(result, origin, "exact", SETTINGS)["properties"]
    assert properties["confidence"] == 0.95
    # 64 dispersed members, 32 calibrating, all kept: 1 - 0.997**32 (1e-12: round-off).
    assert properties["confidence_achieved"] == pytest.approx(1.0 - 0.997**32, abs=1e-12)
    assert properties["warnings"] == list(result.current.footprint.warnings)
    assert properties["warnings"] and "64 members" in properties["warnings"][0]
