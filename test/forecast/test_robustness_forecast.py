"""Robustness of the forecast core (docs/robustness.md), without ROS.

- The state history takes unusual input as well as it can and says so (the note its ``add_*``
  methods return, which the node logs and counts): samples out of order, duplicated, stamped
  ahead of the clock, or with no partner within ``state.max_age_s``. A sample far from the
  others (an unset stamp, a straggler, a wild clock) is held back instead of clearing the
  history; two that agree are a clock jump and restart it. After each, the next good sample
  gives the right state.
- A quaternion too large to normalise is refused like a zero one.
- Terminations: never queued without bound, every one answered exactly once (forecast, or
  coalesced into a later one), however fast they come.
- Validity warnings (tumble_ros/forecast/validity.py): flat Earth (downrange over 200 km, fall
  over 600 s), orbital speed, the speed floor, a vertical rise, a body axis far out of the
  plane of fall; none for an ordinary forecast, none for a release above the atmosphere.

Tolerances: the history's interpolation on a constant-velocity line is exact to rounding
(relative 1e-12, as in test_state_history.py).
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.planar_state import (
    StateError,
    VehicleState,
    quaternion_from_heading_pitch,
)
from tumble_ros.forecast.state_history import (
    RESTART_AFTER,
    PoseSample,
    StateHistory,
    StateUnavailableError,
    TwistSample,
)
from tumble_ros.forecast.termination import TerminationForecaster, forecast_termination
from tumble_ros.forecast.termination_queue import PendingTerminations
from tumble_ros.forecast.termination_record import record_status
from tumble_ros.forecast.validity import (
    FLAT_EARTH_MAX_DOWNRANGE_M,
    FLAT_EARTH_MAX_FALL_TIME_S,
    flat_earth_warnings,
    forecast_warnings,
    orbital_speed_m_s,
)
from tumble_ros.parameters import default_parameters
from tumble_ros.physics.fall import FallModel

MAX_AGE_S = 1.0
T0 = 1000.0
POSITION_0 = np.array([100.0, -50.0, 3000.0])
VELOCITY = np.array([120.0, 35.0, -80.0])
OMEGA = np.array([0.01, -0.03, 0.002])
ATTITUDE = quaternion_from_heading_pitch(math.radians(30.0), math.radians(20.0))
PARAMETERS = default_parameters()
MODEL = FallModel.from_parameters(PARAMETERS)
FLAT = FallModel.from_parameters({**PARAMETERS, "model.earth": "flat"})
ORIGIN = GeodeticOrigin(5.2394, -52.7685, 0.0)


def pose_at(stamp_s: float) -> PoseSample:
    return PoseSample(stamp_s, POSITION_0 + VELOCITY * (stamp_s - T0), ATTITUDE)


def twist_at(stamp_s: float) -> TwistSample:
    return TwistSample(stamp_s, VELOCITY, OMEGA)


def fed(stamps: list[float]) -> StateHistory:
    history = StateHistory(max_age_s=MAX_AGE_S)
    for stamp in stamps:
        assert history.add_pose(pose_at(stamp)) is None
        assert history.add_twist(twist_at(stamp)) is None
    return history


def assert_on_the_line(history: StateHistory, stamp_s: float) -> None:
    found = history.lookup(stamp_s)
    np.testing.assert_allclose(found.state.position_m, pose_at(stamp_s).position_m, rtol=1e-12)


GOOD = [T0 + 0.1 * k for k in range(5)]


# -- the state history: notes, and the next good sample ------------------------------------------


def test_an_ordinary_stream_has_no_notes() -> None:
    history = fed(GOOD)
    assert len(history) == 5 and history.samples_held_back == 0 and history.clock_resets == 0


def test_a_sample_out_of_order_is_sorted_in_and_said() -> None:
    history = fed(GOOD)
    late = T0 + 0.25
    note = history.add_pose(pose_at(late))
    assert note is not None and "out of order" in note and "sorted in" in note
    note = history.add_twist(twist_at(late))
    assert note is not None and "out of order" in note
    assert history.lookup(late).method == "sample"
    history.add_pose(pose_at(T0 + 0.5))
    history.add_twist(twist_at(T0 + 0.5))
    assert_on_the_line(history, T0 + 0.45)


def test_a_duplicated_stamp_replaces_and_is_said() -> None:
    history = fed(GOOD)
    note = history.add_pose(pose_at(GOOD[-1]))
    assert note is not None and "same stamp" in note
    note = history.add_twist(twist_at(GOOD[-1]))
    assert note is not None and "same stamp" in note
    assert len(history) == 5
    assert_on_the_line(history, GOOD[-1])


def test_a_stamp_ahead_of_the_clock_is_kept_and_said() -> None:
    history = fed(GOOD)
    ahead = GOOD[-1] + 0.1
    note = history.add_pose(pose_at(ahead), now_s=ahead - 5.0)
    assert note is not None and "5.000 s ahead of the clock" in note
    assert history.add_twist(twist_at(ahead), now_s=ahead - 0.5) is None  # within max_age_s
    assert history.add_pose(pose_at(ahead + 0.1), now_s=0.0) is None  # no clock yet
    assert_on_the_line(history, ahead)


def test_a_lone_stamp_far_from_the_others_is_held_back_not_a_reset() -> None:
    """An unset (zero) stamp, or one an hour ahead: the history is not cleared for it."""
    for stray in (0.0, T0 + 3600.0):
        history = fed(GOOD)
        note = history.add_pose(pose_at(stray))
        assert note is not None and "held back" in note
        assert history.samples_held_back == 1 and history.clock_resets == 0
        assert len(history) == 5
        # the next good sample: business as usual
        assert history.add_pose(pose_at(T0 + 0.5)) is None
        assert history.add_twist(twist_at(T0 + 0.5)) is None
        assert_on_the_line(history, T0 + 0.45)
        assert history.clock_resets == 0


def test_a_zero_stamped_twist_does_not_clear_the_poses() -> None:
    """Before this change, one zero-stamped sample cleared the whole history."""
    history = fed(GOOD)
    history.add_twist(twist_at(0.0))
    history.add_pose(pose_at(T0 + 0.5))
    assert len(history) == 6
    assert_on_the_line(history, T0 + 0.2)


def test_two_samples_that_agree_are_a_clock_jump_and_restart_the_history() -> None:
    assert RESTART_AFTER == 2
    for restart in (10.0, T0 + 500.0):  # the clock went back; a stream resumed after a gap
        history = fed(GOOD)
        first = history.add_pose(pose_at(restart))
        assert first is not None and "held back" in first
        second = history.add_twist(twist_at(restart))
        assert second is not None and "history restarted" in second
        assert history.clock_resets == 1
        assert history.latest_stamp_s == restart
        with pytest.raises(StateUnavailableError):
            history.lookup(GOOD[-1])
        history.add_pose(pose_at(restart + 0.1))
        history.add_twist(twist_at(restart + 0.1))
        assert_on_the_line(history, restart + 0.05)


def test_stray_samples_that_disagree_never_restart_the_history() -> None:
    history = fed(GOOD)
    for stray in (0.0, T0 + 3600.0, 5.0, T0 + 7200.0):
        note = history.add_twist(twist_at(stray))
        assert note is not None and "held back" in note
    assert history.clock_resets == 0 and len(history) == 5


def test_pose_and_twist_far_apart_in_time_are_not_paired_and_said() -> None:
    history = StateHistory(max_age_s=MAX_AGE_S)
    assert history.add_pose(pose_at(T0)) is None  # no twist yet: nothing to say
    note = history.add_twist(twist_at(T0 + 5.0))
    assert note is not None and "no pose within state.max_age_s = 1 s" in note
    assert "5.000 s away" in note
    note = history.add_pose(pose_at(T0 + 0.1))
    assert note is not None and "no twist within state.max_age_s" in note
    with pytest.raises(StateUnavailableError) as refused:
        history.lookup(T0)
    assert refused.value.status == "no_state"
    assert "no pose has a twist within state.max_age_s" in refused.value.reason
    # the next good pair
    assert history.add_pose(pose_at(T0 + 5.0)) is None
    assert_on_the_line(history, T0 + 5.0)


def test_the_history_says_when_it_reaches_an_instant() -> None:
    """A pose at the instant paired with the twist before it gives another state than with its
    own twist: until both are in, the history does not reach the instant."""
    history = fed(GOOD)
    instant = GOOD[-1] + 0.1
    assert history.reaches(GOOD[-1]) and not history.reaches(instant)
    history.add_pose(pose_at(instant))
    assert not history.reaches(instant)
    early = history.lookup(instant)
    assert early.method == "sample" and early.twist_stamps_s == (GOOD[-1],)
    history.add_twist(twist_at(instant))
    assert history.reaches(instant)
    assert history.lookup(instant).twist_stamps_s == (instant,)
    assert not StateHistory(max_age_s=MAX_AGE_S).reaches(0.0)


def test_a_state_older_than_max_age_at_the_termination_is_stale() -> None:
    history = fed(GOOD)
    with pytest.raises(StateUnavailableError) as refused:
        history.lookup(GOOD[-1] + 1.5)
    assert refused.value.status == "stale_state"
    assert "1.500 s from it (state.max_age_s = 1 s)" in refused.value.reason


def test_a_termination_at_a_zero_instant_says_the_stamp_may_be_unset() -> None:
    with pytest.raises(StateUnavailableError) as refused:
        fed(GOOD).lookup(0.0)
    assert refused.value.status == "stale_state" and "unset stamp" in refused.value.reason


def test_a_quaternion_too_large_to_normalise_is_refused() -> None:
    with pytest.raises(StateError, match="too large to normalise"):
        PoseSample(T0, POSITION_0, (1e200, 0.0, 0.0, 1e200))
    # large but normalisable: kept (the attitude is the same)
    PoseSample(T0, POSITION_0, np.asarray(ATTITUDE) * 1e100)


# -- terminations: bounded, every one answered ------------------------------------------------


def test_pending_terminations_are_bounded_and_each_overflow_is_handed_back() -> None:
    pending = PendingTerminations(max_pending=64)
    overflowed = []
    for k in range(1000):
        _, overflow = pending.submit("stamped", float(k), k)
        overflowed.extend(overflow)
    taken = pending.take(timeout_s=0.0)
    assert taken is not None
    newest, older = taken
    assert len(older) + 1 == 64
    seqs = sorted([newest.seq] + [r.seq for r in older] + [r.seq for r in overflowed])
    assert seqs == list(range(1, 1001))
    assert newest.seq == 1000
    assert pending.take(timeout_s=0.0) is None


def test_a_storm_of_terminations_is_answered_once_each_by_a_slow_worker() -> None:
    """1000 submissions from one thread while a worker takes 5 ms per forecast."""
    pending = PendingTerminations()
    answered: dict[int, str] = {}
    lock = threading.Lock()
    stop = threading.Event()

    def answer(seq: int, how: str) -> None:
        with lock:
            assert seq not in answered, f"seq {seq} answered twice"
            answered[seq] = how

    def worker() -> None:
        while not stop.is_set():
            taken = pending.take(timeout_s=0.05)
            if taken is None:
                continue
            newest, older = taken
            time.sleep(0.005)
            answer(newest.seq, "forecast")
            for request in older:
                assert request.seq < newest.seq
                answer(request.seq, "coalesced")

    thread = threading.Thread(target=worker, daemon=True)
    thread.start()
    try:
        for k in range(1000):
            _, overflow = pending.submit("topic", float(k), k)
            for request in overflow:
                answer(request.seq, "coalesced")
        deadline = time.monotonic() + 10.0
        while len(answered) < 1000 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        stop.set()
        thread.join(timeout=5.0)
    assert sorted(answered) == list(range(1, 1001))
    assert answered[1000] == "forecast"
    assert "coalesced" in answered.values()


# -- validity warnings ----------------------------------------------------------------------------


def state(
    position: tuple[float, float, float],
    velocity: tuple[float, float, float],
    heading_deg: float = 0.0,
    pitch_deg: float = 10.0,
) -> VehicleState:
    attitude = quaternion_from_heading_pitch(math.radians(heading_deg), math.radians(pitch_deg))
    return VehicleState(T0, np.array(position), np.array(velocity), attitude, np.zeros(3))


def codes(vehicle: VehicleState, forecaster: TerminationForecaster | None = None) -> list[str]:
    if forecaster is None:
        result = forecast_termination(vehicle, MODEL, ORIGIN, record_path=False)
    else:
        result = forecaster.forecast(vehicle, MODEL, ORIGIN, record_path=False)
    return [w.code for w in forecast_warnings(result)]


def test_an_ordinary_forecast_has_no_warnings() -> None:
    assert codes(state((0.0, 0.0, 5000.0), (250.0, 0.0, 100.0), pitch_deg=30.0)) == []


def test_the_orbital_speed_is_the_circular_speed() -> None:
    assert orbital_speed_m_s(0.0) == pytest.approx(7909.8, abs=0.5)
    assert orbital_speed_m_s(200e3) == pytest.approx(7788.3, abs=0.5)


@pytest.mark.parametrize(
    ("downrange_m", "fall_time_s", "expected"),
    [
        (FLAT_EARTH_MAX_DOWNRANGE_M, FLAT_EARTH_MAX_FALL_TIME_S, []),
        (-FLAT_EARTH_MAX_DOWNRANGE_M - 1.0, 10.0, ["flat_earth_downrange"]),
        (1000.0, FLAT_EARTH_MAX_FALL_TIME_S + 1.0, ["flat_earth_fall_time"]),
        (3e5, 700.0, ["flat_earth_downrange", "flat_earth_fall_time"]),
        (None, None, []),
    ],
)
def test_the_flat_earth_limits(
    downrange_m: float | None, fall_time_s: float | None, expected: list[str]
) -> None:
    assert [w.code for w in flat_earth_warnings(downrange_m, fall_time_s)] == expected


def test_an_orbital_state_is_forecast_with_the_warnings_that_say_why() -> None:
    vehicle = state((0.0, 0.0, 200e3), (0.0, 7800.0, 0.0), heading_deg=90.0, pitch_deg=0.0)
    result = forecast_termination(vehicle, FLAT, ORIGIN, record_path=False)
    assert record_status(result.forecast) == ("ok", None)
    assert result.impact_point_m is not None and result.impact_point_m[1] > 1e6
    warnings = forecast_warnings(result)
    assert [w.code for w in warnings] == ["orbital_speed", "flat_earth_downrange"]
    assert "7788 m/s" in warnings[0].message
    assert "1575 km is beyond the flat-Earth model's validity (200 km)" in warnings[1].message


def test_an_orbital_state_on_the_round_earth_stays_up_and_says_why() -> None:
    """The round Earth follows the orbit: no impact within model.max_fall_time_s, the orbital
    speed warning, and none of the flat Earth's."""
    vehicle = state((0.0, 0.0, 200e3), (0.0, 7800.0, 0.0), heading_deg=90.0, pitch_deg=0.0)
    result = forecast_termination(vehicle, MODEL, ORIGIN, record_path=False)
    assert result.forecast.status == "no_impact" and result.impact_point_m is None
    warnings = forecast_warnings(result)
    assert [w.code for w in warnings] == ["orbital_speed"]
    assert "may stay in orbit" in warnings[0].message


def test_a_long_fall_is_forecast_with_a_fall_time_warning() -> None:
    """Straight up at 3 km/s from 10 km: about 2 x 300 s up and down (a tall suborbital hop)."""
    vehicle = state((0.0, 0.0, 10e3), (1.0, 0.0, 3000.0), pitch_deg=89.0)
    result = forecast_termination(vehicle, FLAT, ORIGIN, record_path=False)
    assert result.forecast.impact
    assert result.forecast.fall_time_s is not None and result.forecast.fall_time_s > 600.0
    assert "flat_earth_fall_time" in [w.code for w in forecast_warnings(result)]
    # the round Earth is not limited by it
    round_earth = forecast_termination(vehicle, MODEL, ORIGIN, record_path=False)
    assert round_earth.forecast.impact and forecast_warnings(round_earth) == []


def test_above_the_atmosphere_is_not_a_warning() -> None:
    vehicle = state((0.0, 0.0, 150e3), (955.3, 0.0, 295.5), pitch_deg=20.0)
    result = forecast_termination(vehicle, MODEL, ORIGIN, record_path=False)
    assert record_status(result.forecast) == ("ok", None)
    assert forecast_warnings(result) == []


def test_zero_speed_is_floored_and_said() -> None:
    vehicle = state((0.0, 0.0, 5000.0), (0.0, 0.0, 0.0), heading_deg=45.0, pitch_deg=60.0)
    result = forecast_termination(vehicle, MODEL, ORIGIN, record_path=False)
    assert result.speed_floor_applied and result.forecast.impact
    warnings = forecast_warnings(result)
    assert [w.code for w in warnings] == ["speed_floor", "vertical_rise"]
    assert "below 0.01 m/s" in warnings[0].message
    assert "from the horizontal part of the body axis" in warnings[1].message


def test_a_vertical_rise_says_where_its_plane_of_fall_came_from() -> None:
    tilted = state((0.0, 0.0, 5000.0), (0.1, 0.0, 300.0), heading_deg=30.0, pitch_deg=85.0)
    assert codes(tilted) == ["vertical_rise"]
    upright = state((0.0, 0.0, 5000.0), (0.0, 0.0, 300.0), pitch_deg=90.0)
    fresh = TerminationForecaster()
    result = fresh.forecast(upright, MODEL, ORIGIN, record_path=False)
    assert result.planar.plane_source == "east"
    assert "east (body axis vertical too" in forecast_warnings(result)[0].message
    fresh.forecast(tilted, MODEL, ORIGIN, record_path=False)
    result = fresh.forecast(upright, MODEL, ORIGIN, record_path=False)
    assert result.planar.plane_source == "previous" and result.forecast.impact


def test_a_body_axis_far_out_of_the_plane_of_fall_is_said() -> None:
    """Flying north, nose pointing east: 90 deg out of the plane (theta undefined, taken as 0)."""
    sideways = state((0.0, 0.0, 5000.0), (0.0, 250.0, 50.0), heading_deg=0.0, pitch_deg=0.0)
    result = forecast_termination(sideways, FLAT, ORIGIN, record_path=False)
    assert math.degrees(result.planar.out_of_plane_rad) == pytest.approx(90.0)
    assert result.forecast.impact and np.all(np.isfinite(result.impact_point_m))
    warnings = forecast_warnings(result)
    assert [w.code for w in warnings] == ["out_of_plane"]
    # the 3-D model takes the whole attitude: nothing to say
    round_earth = forecast_termination(sideways, MODEL, ORIGIN, record_path=False)
    assert round_earth.forecast.impact and forecast_warnings(round_earth) == []
    assert "90 deg out of the plane of fall" in warnings[0].message
    slightly = state((0.0, 0.0, 5000.0), (0.0, 250.0, 50.0), heading_deg=60.0, pitch_deg=0.0)
    assert codes(slightly) == []  # 30 deg out of the plane: within the limit


# -- the fall path is bounded ---------------------------------


@pytest.mark.parametrize(
    ("label", "changes", "vehicle"),
    [
        (
            "a small fragment tumbling from 30 km",
            {"vehicle.mass_kg": 50.0, "vehicle.radius_m": 0.3, "vehicle.length_m": 2.0},
            VehicleState(
                T0,
                np.array([0.0, 0.0, 30e3]),
                np.array([1500.0, 0.0, 450.0]),
                quaternion_from_heading_pitch(0.0, 0.8),
                np.array([0.0, -9.0, 0.0]),
            ),
        ),
        (
            "model.max_step_s = 1 ms",
            {"model.max_step_s": 0.001},
            VehicleState(
                T0,
                np.array([0.0, 0.0, 6000.0]),
                300.0 * np.array([math.cos(0.6), 0.0, math.sin(0.6)]),
                quaternion_from_heading_pitch(0.0, 0.8),
                np.zeros(3),
            ),
        ),
    ],
    ids=["fragment", "max-step"],
)
def test_the_fall_path_is_bounded_however_many_steps_the_fall_takes(
    label: str, changes: dict[str, float], vehicle: VehicleState
) -> None:
    """The integrator takes thousands of steps here; the published path used to keep every one
    (57,000 poses at 1 ms steps), and building that message held the node's executor up long
    enough for its keep-last-10 termination reader to overwrite terminations."""
    from tumble_ros.forecast.termination import PATH_MAX_POSES

    model = FallModel.from_parameters({**PARAMETERS, **changes})
    result = forecast_termination(vehicle, model, ORIGIN)
    assert result.forecast.impact and result.forecast.steps > PATH_MAX_POSES, label
    path = result.path
    assert path is not None
    assert 2 <= path.elapsed_s.size <= PATH_MAX_POSES
    assert path.elapsed_s[0] == 0.0
    assert path.elapsed_s[-1] == pytest.approx(result.forecast.fall_time_s, abs=1e-9)
    assert np.all(np.diff(path.elapsed_s) > 0.0)
    assert result.impact_point_m is not None
    np.testing.assert_allclose(path.positions_m[-1], result.impact_point_m, atol=1e-3)
    np.testing.assert_allclose(path.positions_m[0], vehicle.position_m, atol=1e-9)
