"""Time to violation and the alarm state (tumble_ros.forecast.alarm)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from shapely.geometry import Point

from tumble_ros.forecast.alarm import (
    AlarmSettings,
    IipTrack,
    combine_alarm,
    evaluate_alarm,
    fit_track,
)
from tumble_ros.forecast.limits import CORRIDOR, KEEP_OUT, evaluate_limits, limits_from_geojson
from tumble_ros.parameters import default_parameters


def _limits(enu_areas, *specs):
    features = [enu_areas.feature(ring, {"name": n, "kind": k}) for n, k, ring in specs]
    return limits_from_geojson(enu_areas.collection(*features), "test limits")


def _track(stamps, positions_xy) -> IipTrack:
    track = IipTrack()
    for stamp, (x, y) in zip(stamps, positions_xy, strict=True):
        assert track.add(stamp, [x, y, 0.0])
    return track


def test_velocity_is_the_least_squares_line_of_the_last_second() -> None:
    stamps = np.arange(0.0, 3.01, 0.5)
    points = np.column_stack([100.0 + 750.0 * stamps, -20.0 * stamps])
    fit = fit_track(stamps, points)
    assert fit is not None
    np.testing.assert_allclose(fit.velocity_xy, [750.0, -20.0], rtol=1e-9)
    np.testing.assert_array_equal(fit.position_xy, points[-1])
    # a straight track has no acceleration above the noise floor
    assert fit.quadratic is None
    # one sample in the last second: no velocity
    assert fit_track([0.0, 5.0], [[0.0, 0.0], [1.0, 0.0]]) is None
    assert fit_track([], np.zeros((0, 2))) is None


def test_a_significant_acceleration_is_kept_and_noise_is_not() -> None:
    stamps = np.arange(0.0, 3.01, 0.1)
    accelerating = np.column_stack([1000.0 * stamps + 0.5 * 80.0 * stamps**2, 0.0 * stamps])
    fit = fit_track(stamps, accelerating)
    assert fit is not None and fit.quadratic is not None
    velocity, acceleration = fit.quadratic
    np.testing.assert_allclose(acceleration, [80.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(velocity, [1000.0 + 80.0 * 3.0, 0.0], atol=1e-6)
    rng = np.random.default_rng(11)
    noisy = np.column_stack([1000.0 * stamps, np.zeros_like(stamps)]) + rng.normal(
        0, 30.0, (stamps.size, 2)
    )
    fit = fit_track(stamps, noisy)
    assert fit is not None and fit.quadratic is None


def test_time_to_a_keep_out_area_at_constant_velocity(enu_areas, kourou) -> None:
    limits = _limits(enu_areas, ("box", KEEP_OUT, enu_areas.square(45e3, 0.0, 5e3)))
    stamps = np.arange(0.0, 2.01, 0.5)
    track = _track(stamps, np.column_stack([2000.0 * stamps, 0.0 * stamps]))
    result = evaluate_alarm(limits, kourou, track, AlarmSettings())
    # the IIP is at 4 km, the area begins at 40 km: 18 s at 2 km/s (1 %: ground distances)
    assert result.times_to_violation_s[0] == pytest.approx(18.0, rel=0.01)
    assert result.state == "clear" and result.stamp_s == 2.0


def test_an_accelerating_track_reaches_the_area_sooner(enu_areas, kourou) -> None:
    # x = 1000 t + 50 t^2 from t = -3 s: at t = 0 the IIP is at 0, at 1000 m/s, speeding up at
    # 100 m/s^2; the area 40 km east is reached when 50 t^2 + 1000 t = 40000: t = 20 s (a
    # straight line at the last second's speed would say about 42 s).
    limits = _limits(
        enu_areas, ("box", KEEP_OUT, [(40e3, -5e3), (60e3, -5e3), (60e3, 5e3), (40e3, 5e3)])
    )
    stamps = np.arange(-3.0, 0.001, 0.1)
    track = _track(stamps, np.column_stack([1000.0 * stamps + 50.0 * stamps**2, 0.0 * stamps]))
    result = evaluate_alarm(limits, kourou, track, AlarmSettings())
    assert result.times_to_violation_s[0] == pytest.approx(20.0, rel=0.01)


def test_corridor_exit_and_horizon(enu_areas, kourou) -> None:
    limits = _limits(
        enu_areas,
        ("lane", CORRIDOR, [(-10e3, -10e3), (100e3, -10e3), (100e3, 10e3), (-10e3, 10e3)]),
        ("far", KEEP_OUT, enu_areas.square(400e3, 0.0, 5e3)),
    )
    stamps = np.arange(0.0, 1.01, 0.25)
    track = _track(stamps, np.column_stack([0.0 * stamps, 500.0 * stamps]))
    result = evaluate_alarm(limits, kourou, track, AlarmSettings(horizon_s=60.0))
    # north at 500 m/s from 500 m: the corridor's northern edge is 9.5 km away, 19 s
    lane, far = result.times_to_violation_s
    assert lane == pytest.approx(19.0, rel=0.01)
    assert far is None


def test_a_violated_area_has_time_zero(enu_areas, kourou) -> None:
    limits = _limits(enu_areas, ("box", KEEP_OUT, enu_areas.square(20e3, 0.0, 3e3)))
    stamps = np.arange(0.0, 1.01, 0.5)
    track = _track(stamps, np.column_stack([0.0 * stamps, -100.0 * stamps]))
    result = evaluate_alarm(
        limits, kourou, track, AlarmSettings(), footprint_enu=Point(15e3, 0.0).buffer(3e3)
    )
    assert result.state == "violation"
    assert result.times_to_violation_s == (0.0,)
    assert result.statuses[0].iip_inside is False and result.statuses[0].footprint_intersects


def test_states_go_clear_warning_violation_as_the_track_approaches(enu_areas, kourou) -> None:
    limits = _limits(enu_areas, ("town", KEEP_OUT, enu_areas.square(150e3, 0.0, 10e3)))
    settings = AlarmSettings(horizon_s=60.0, warning_s=10.0)
    track = IipTrack()
    states, times = [], []
    for stamp in np.arange(0.0, 75.01, 0.5):
        track.add(stamp, [2000.0 * stamp, 300.0, 0.0])
        result = evaluate_alarm(limits, kourou, track, settings)
        states.append(result.state)
        times.append(result.times_to_violation_s[0])
    # The first sample has no velocity; from 70 km on the area is 60 s away, inside the horizon.
    known = [t for t in times if t is not None]
    assert times[0] is None and len(known) > 100
    assert all(b <= a + 1e-9 for a, b in zip(known, known[1:], strict=False))
    order = {"clear": 0, "warning": 1, "violation": 2}
    ranks = [order[s] for s in states]
    assert ranks == sorted(ranks) and set(states) == {"clear", "warning", "violation"}
    # warning begins when the area is under 10 s away: the IIP at 120 km, t = 60 s
    first_warning = states.index("warning") * 0.5
    assert first_warning == pytest.approx(60.0, abs=0.6)


def test_alarm_message_is_json(enu_areas, kourou) -> None:
    limits = _limits(enu_areas, ("box", KEEP_OUT, enu_areas.square(45e3, 0.0, 5e3)))
    stamps = np.arange(0.0, 1.01, 0.5)
    track = _track(stamps, np.column_stack([1000.0 * stamps, 0.0 * stamps]))
    message = evaluate_alarm(limits, kourou, track, AlarmSettings(), stamp_s=123.5).message()
    assert message["state"] == "clear" and message["stamp_s"] == 123.5
    (entry,) = message["limits"]
    assert entry["name"] == "box" and entry["kind"] == KEEP_OUT
    assert entry["time_to_violation_s"] == pytest.approx(39.0, rel=0.01)
    assert json.loads(json.dumps(message, allow_nan=False)) == message


def test_the_track_keeps_order_and_recent_samples() -> None:
    track = IipTrack(keep_s=2.0)
    assert track.add(1.0, [0.0, 0.0, 0.0])
    assert not track.add(0.5, [1.0, 0.0, 0.0])  # older than the newest
    assert not track.add(2.0, [math.nan, 0.0, 0.0])
    assert track.add(1.0, [5.0, 0.0, 0.0])  # same stamp: replaces
    assert len(track) == 1 and track.points_enu_m[0, 0] == 5.0
    for stamp in (2.0, 3.0, 4.0):
        track.add(stamp, [stamp, 0.0, 0.0])
    np.testing.assert_array_equal(track.stamps_s, [2.0, 3.0, 4.0])
    track.clear()
    assert len(track) == 0


def test_settings_from_the_parameters() -> None:
    settings = AlarmSettings.from_parameters(default_parameters())
    assert (settings.horizon_s, settings.warning_s) == (60.0, 10.0)
    with pytest.raises(ValueError, match="horizon_s"):
        AlarmSettings(horizon_s=0.0)
    with pytest.raises(ValueError, match="warning_s"):
        AlarmSettings(warning_s=-1.0)


def test_the_track_combined_with_a_refresh_is_the_alarm_of_both(enu_areas, kourou) -> None:
    """The node's split: the IIP's track at its own rate, the footprint and nominal from the
    latest refresh. A footprint that cuts an area the IIP is still far from makes the area
    violated with time 0; an area only the track approaches keeps its crossing time."""
    limits = _limits(
        enu_areas,
        ("near", KEEP_OUT, enu_areas.square(20e3, 0.0, 3e3)),
        ("far", KEEP_OUT, enu_areas.square(0.0, 40e3, 3e3)),
    )
    stamps = np.arange(0.0, 1.01, 0.25)
    track = _track(stamps, np.column_stack([0.0 * stamps, 1000.0 * stamps]))
    footprint = Point(15e3, 0.0).buffer(3e3)
    settings = AlarmSettings(warning_s=40.0)
    held = evaluate_limits(limits, kourou, nominal_enu_m=[1e3, 0.0, 0.0], footprint_enu=footprint)
    combined = combine_alarm(evaluate_alarm(limits, kourou, track, settings), held, 40.0)
    whole = evaluate_alarm(
        limits,
        kourou,
        track,
        settings,
        nominal_enu_m=[1e3, 0.0, 0.0],
        footprint_enu=footprint,
    )
    assert combined.state == whole.state == "violation"
    assert [s.violated for s in combined.statuses] == [True, False]
    assert combined.times_to_violation_s[0] == 0.0
    # the far square: 36 km to go at 1 km/s
    assert combined.times_to_violation_s[1] == pytest.approx(whole.times_to_violation_s[1])
    assert combined.times_to_violation_s[1] == pytest.approx(36.0, rel=0.01)
    # without the footprint's violation the track's warning stands
    clear = evaluate_limits(limits, kourou, nominal_enu_m=[1e3, 0.0, 0.0])
    assert combine_alarm(evaluate_alarm(limits, kourou, track, settings), clear, 40.0).state == (
        "warning"
    )


def test_the_track_crosses_into_a_multipolygon_area(enu_areas, kourou) -> None:
    # the second polygon of a MultiPolygon keep-out area is the one ahead of the track
    squares = [enu_areas.square(0.0, 40e3, 5e3), enu_areas.square(45e3, 0.0, 5e3)]
    feature = {
        "type": "Feature",
        "properties": {"name": "two", "kind": KEEP_OUT},
        "geometry": {
            "type": "MultiPolygon",
            "coordinates": [[enu_areas.ring(square)] for square in squares],
        },
    }
    limits = limits_from_geojson(enu_areas.collection(feature), "test limits")
    stamps = np.arange(0.0, 2.01, 0.5)
    track = _track(stamps, np.column_stack([2000.0 * stamps, 0.0 * stamps]))
    result = evaluate_alarm(limits, kourou, track, AlarmSettings())
    assert result.times_to_violation_s[0] == pytest.approx(18.0, rel=0.01)
