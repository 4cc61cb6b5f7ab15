"""Terminations the running ``predictor`` cannot forecast as usual, over DDS (docs/robustness.md,
"Terminations" and "States"): each has its ``debris/forecast`` record with the status and the
reason, the diagnostics say so, nothing crashes, the next good input is forecast correctly, and
``seq`` never has a gap.

Each test feeds its own 0.1 s segment, 2 s after the previous one. The first test sees the node
before any state has arrived; the last checks the whole audit trail.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from node_helpers import (
    NS,
    Flight,
    assert_latched,
    forecast_good_state,
    records_since,
    seconds,
    stamp_msg,
    terminate_at,
    terminate_in_segment,
    terminate_once_received,
    uses_poses,
)
from rclpy.parameter import Parameter
from std_msgs.msg import Empty, Header

from tumble_ros.forecast.validity import FLAT_EARTH_MAX_DOWNRANGE_M

pytestmark = pytest.mark.ros

BASE_NS = 40_000 * NS
_segments = iter(range(1, 10_000))

#: A burst of terminations at 100/s: faster than forecasts (tens of ms each, more with the
#: ensemble), so some are coalesced.
STORM_COUNT = 150
STORM_PERIOD_S = 0.01
#: With 1 ms steps the nominal forecast integrates about 57,000 steps (well under a second); a
#: one-member ensemble, so that 256 members of as many steps do not make it a minute, and a
#: one-member live footprint, so that its 2000 members do not take the processors meanwhile.
SLOW_FORECASTS = {"model.max_step_s": 0.001, "ensemble.size": 1, "footprint.ensemble_size": 1}

ORBITAL_STEEP = {"speed_m_s": 7900.0, "gamma_deg": 45.0, "start_m": (0.0, 0.0, 200e3)}
ORBITAL_LEVEL = {"speed_m_s": 7800.0, "gamma_deg": 0.0, "start_m": (0.0, 0.0, 200e3)}
BELOW_GROUND = {"start_m": (500.0, 500.0, -100.0)}


def next_segment() -> int:
    return BASE_NS + next(_segments) * 2 * NS


def set_parameters(probe: Any, values: dict[str, Any]) -> dict[str, Any]:
    """Set parameters, return their old values."""
    old = {name: probe.get_parameter(name) for name in values}
    results = probe.set_parameters([Parameter(n, value=v) for n, v in values.items()])
    assert all(r.successful for r in results), [r.reason for r in results]
    return old


def test_a_termination_before_any_state_is_recorded_as_no_state(probe: Any, predictor: Any) -> None:
    level, message, values = probe.wait_diagnostic(lambda level, message, values: True)
    assert level == "WARN" and "no vehicle state" in message
    record = terminate_at(probe, next_segment())
    assert record["status"] == "no_state"
    assert record["reason"] == "no vehicle state received yet (no pose and no twist)"
    assert record["state"] is None and record["nominal_impact"] is None
    # the configuration is said whatever the outcome: the members a forecast would use
    assert record["ensemble_size"] == probe.get_parameter("ensemble.size") > 1
    before = {r["seq"] for r in probe.records()}
    probe.termination_pub.publish(Empty())
    topic = probe.wait_record(lambda r: r["seq"] not in before and r["source"] == "topic")
    assert topic["status"] == "no_state"
    answer = probe.call_terminate()
    assert not answer.success and "no_state" in answer.message
    predictor.wait_for_log("no forecast (no_state): no vehicle state received yet")
    forecast_good_state(probe, next_segment())


def test_a_state_older_than_max_age_at_the_termination_is_stale(probe: Any, predictor: Any) -> None:
    good = forecast_good_state(probe, next_segment())
    late = good["termination_stamp_ns"] + 1_500_000_000
    record = terminate_at(probe, late)
    assert record["status"] == "stale_state"
    assert "(state.max_age_s = 1 s)" in record["reason"]
    assert record["initial_conditions"] is None
    predictor.wait_for_log("no forecast (stale_state)")
    forecast_good_state(probe, next_segment())


def storm(probe: Any, flight: Flight) -> tuple[list[dict[str, Any]], list[int]]:
    """STORM_COUNT stamped terminations at 1/STORM_PERIOD_S within the flight's first segment;
    the records that came of them once they stop coming (3 s without a new one), and the stamps
    published."""
    first = max(r["seq"] for r in probe.records()) + 1
    stamps = [flight.t0_ns + 40_000_000 + k * 100_000 for k in range(STORM_COUNT)]
    for stamp_ns in stamps:
        probe.stamped_pub.publish(Header(stamp=stamp_msg(stamp_ns)))
        time.sleep(STORM_PERIOD_S)
    deadline = time.monotonic() + 60.0
    count, quiet_since = -1, time.monotonic()
    while time.monotonic() < deadline:
        now = len(records_since(probe, first))
        if now >= STORM_COUNT:
            break
        if now != count:
            count, quiet_since = now, time.monotonic()
        elif time.monotonic() - quiet_since > 3.0:
            break
        time.sleep(0.05)
    return records_since(probe, first), stamps


def check_storm(records: list[dict[str, Any]], stamps: list[int]) -> int:
    """Every termination has its record, seq without gaps; each coalesced one is answered by a
    later forecast (following coalesced_into); the newest is forecast. Returns the forecasts."""
    assert len(records) == len(stamps), (
        f"{len(stamps) - len(records)} of {len(stamps)} terminations have no record"
    )
    first = records[0]["seq"]
    assert [r["seq"] for r in records] == list(range(first, first + len(stamps)))
    assert [r["termination_stamp_ns"] for r in records] == stamps
    by_seq = {r["seq"]: r for r in records}
    statuses = [r["status"] for r in records]
    assert set(statuses) <= {"ok", "coalesced"}, statuses
    assert statuses[-1] == "ok"
    for record in records:
        seq = record["seq"]
        while by_seq[seq]["status"] == "coalesced":
            into = by_seq[seq]["coalesced_into"]
            assert into > seq and str(into) in by_seq[seq]["reason"]
            seq = into
        assert by_seq[seq]["status"] == "ok"
    return statuses.count("ok")


def test_a_storm_of_terminations_is_answered_each_by_a_forecast_or_coalesced(
    probe: Any, predictor: Any
) -> None:
    """150 terminations at 100/s: every one has its record, forecast or coalesced into a later
    forecast; none waits for more than the forecast in progress."""
    flight = Flight(next_segment())
    assert terminate_in_segment(probe, flight)["status"] == "ok"
    records, stamps = storm(probe, flight)
    forecasts = check_storm(records, stamps)
    assert forecasts < STORM_COUNT, "100/s is faster than forecasts: some must be coalesced"
    predictor.assert_running()
    forecast_good_state(probe, next_segment())


def test_a_storm_while_forecasts_are_slow_loses_no_termination(probe: Any, predictor: Any) -> None:
    """With 1 ms integration steps the fall path had 57,000 poses: building it held the
    executor up long enough for the keep-last-10 termination reader to overwrite terminations
    that no callback had seen (4 to 12 of 150 lost). Change D bounds the path; change C gives
    the reader room for 10 s of terminations at 100/s."""
    flight = Flight(next_segment())
    assert terminate_in_segment(probe, flight)["status"] == "ok"
    old = set_parameters(probe, SLOW_FORECASTS)
    try:
        records, stamps = storm(probe, flight)
    finally:
        set_parameters(probe, old)
    forecasts = check_storm(records, stamps)
    assert forecasts < STORM_COUNT // 2
    predictor.assert_running()
    forecast_good_state(probe, next_segment())


def test_a_state_below_the_ground_is_an_error_with_the_reason(probe: Any) -> None:
    flight = Flight(next_segment(), **BELOW_GROUND)
    record = terminate_in_segment(probe, flight)
    height = flight.position(flight.t0_ns + 40_000_000)[2]
    assert record["status"] == "error"
    assert record["reason"] == (
        f"below_ground: initial height {height:.1f} m is below the ground (0.0 m)"
    )
    assert record["nominal_impact"] is None and record["fall_time_s"] is None
    assert record["initial_conditions"]["z0_m"] == pytest.approx(height, abs=1e-9)
    probe.wait_diagnostic(
        lambda level, message, values: level == "ERROR" and "below the ground" in message
    )
    forecast_good_state(probe, next_segment())
    probe.wait_diagnostic(lambda level, message, values: level != "ERROR")


def test_an_orbital_state_has_no_impact_within_the_maximum_fall_time(probe: Any) -> None:
    record = terminate_in_segment(probe, Flight(next_segment(), **ORBITAL_STEEP))
    assert record["status"] == "no_impact"
    assert record["reason"] == "no ground impact within model.max_fall_time_s (900 s)"
    assert record["nominal_impact"] is None and record["fall_time_s"] is None
    assert record["initial_conditions"]["speed_m_s"] == pytest.approx(7900.0)
    forecast_good_state(probe, next_segment())


def test_a_level_orbital_state_stays_in_orbit_on_the_round_earth(probe: Any) -> None:
    """The round Earth (the shipped default) follows the orbit: no impact within
    model.max_fall_time_s, said with the orbital speed warning (a flat Earth would bring it down
    far beyond its validity: test/forecast/test_robustness_forecast.py)."""
    record = terminate_in_segment(probe, Flight(next_segment(), **ORBITAL_LEVEL))
    assert record["status"] == "no_impact" and record["earth"] == "round"
    assert any("circular orbital speed" in w for w in record["warnings"])
    assert not any("flat-Earth" in w for w in record["warnings"])
    forecast_good_state(probe, next_segment())


def test_a_state_above_the_atmosphere_is_not_an_error(probe: Any) -> None:
    flight = Flight(next_segment(), speed_m_s=800.0, gamma_deg=17.0, start_m=(0.0, 0.0, 150e3))
    record = terminate_in_segment(probe, flight)
    assert record["status"] == "ok" and record["reason"] is None
    assert record["initial_conditions"]["z0_m"] == pytest.approx(150e3, rel=1e-3)
    assert 0.0 < record["nominal_impact"]["downrange_m"] < FLAT_EARTH_MAX_DOWNRANGE_M


def test_a_termination_during_a_vertical_rise_takes_its_plane_from_the_body_axis(
    probe: Any,
) -> None:
    """Straight up with the nose 5 deg off vertical towards 130 deg: the plane of fall is that
    heading; with the nose vertical too, the previous termination's plane."""
    tilted = Flight(next_segment(), heading_deg=130.0, gamma_deg=90.0, alpha_deg=-5.0)
    record = terminate_in_segment(probe, tilted)
    assert record["status"] == "ok"
    initial = record["initial_conditions"]
    assert initial["plane_source"] == "body_axis"
    assert initial["heading_deg"] == pytest.approx(130.0, abs=1e-9)
    assert initial["gamma0_deg"] == pytest.approx(90.0, abs=1e-9)
    upright = Flight(next_segment(), heading_deg=10.0, gamma_deg=90.0, alpha_deg=0.0)
    record = terminate_in_segment(probe, upright)
    assert record["status"] == "ok"
    assert record["initial_conditions"]["plane_source"] == "previous"
    assert record["initial_conditions"]["heading_deg"] == pytest.approx(130.0, abs=1e-9)
    forecast_good_state(probe, next_segment())


def test_a_body_axis_far_out_of_the_plane_of_fall_is_forecast(probe: Any) -> None:
    sideways = Flight(
        next_segment(), heading_deg=0.0, gamma_deg=10.0, alpha_deg=-10.0, body_heading_deg=90.0
    )
    record = terminate_in_segment(probe, sideways)
    assert record["status"] == "ok"
    assert record["initial_conditions"]["out_of_plane_deg"] == pytest.approx(90.0, abs=1e-6)
    assert math.isfinite(record["nominal_impact"]["x_m"])
    forecast_good_state(probe, next_segment())


def test_a_physics_failure_inside_the_integrator_is_an_error_with_the_reason(
    probe: Any, predictor: Any
) -> None:
    """A radius of gyration of 1e-200 m passes the schema (>= 0) and makes I = m r^2 = 0: the
    integration fails as non-finite (before the fix in integrator.py, ZeroDivisionError)."""
    old = set_parameters(probe, {"vehicle.radius_of_gyration_m": 1e-200})
    try:
        record = terminate_in_segment(probe, Flight(next_segment()))
    finally:
        set_parameters(probe, old)
    assert record["status"] == "error"
    assert record["reason"] == "failed: non-finite state or derivative"
    assert record["members_failed"] >= 1
    probe.wait_diagnostic(
        lambda level, message, values: level == "ERROR" and "non-finite" in message
    )
    predictor.assert_running()
    forecast_good_state(probe, next_segment())


def test_a_stamped_termination_ahead_of_the_samples_is_still_interpolated(probe: Any) -> None:
    """In a replay the termination and the sample after its instant come on different topics,
    in either order. Answered at once, the termination was propagated from the sample before
    when it came first, interpolated otherwise: two replays of one bag gave impacts 59 m apart
    (test_replay_through_node.py failed 2 runs in 3 at HEAD). The contract says deterministic in
    bag replay: the node waits a moment for the sample after the instant."""
    flight = Flight(next_segment())
    probe.pose_pub.publish(flight.pose(flight.t0_ns))
    probe.twist_pub.publish(flight.twist(flight.t0_ns))
    terminate_once_received(probe, flight.t0_ns, uses_poses(flight.t0_ns))
    instant = flight.t0_ns + 40_000_000
    before = {r["seq"] for r in probe.records()}
    probe.stamped_pub.publish(Header(stamp=stamp_msg(instant)))
    time.sleep(0.05)  # the sample after the instant comes 50 ms after the termination
    second = flight.t0_ns + NS // 10
    probe.pose_pub.publish(flight.pose(second))
    probe.twist_pub.publish(flight.twist(second))
    record = probe.wait_record(
        lambda r: r["seq"] not in before and r["termination_stamp_ns"] == instant
    )
    assert record["state"]["method"] == "interpolated", record["state"]
    assert record["state"]["pose_stamps_s"] == [seconds(flight.t0_ns), seconds(second)]
    # at a sample's own instant, its pose in and its twist not yet: not the earlier twist's
    third = second + NS // 10
    probe.pose_pub.publish(flight.pose(third))
    time.sleep(0.05)
    before = {r["seq"] for r in probe.records()}
    probe.stamped_pub.publish(Header(stamp=stamp_msg(third)))
    time.sleep(0.05)
    probe.twist_pub.publish(flight.twist(third))
    record = probe.wait_record(
        lambda r: r["seq"] not in before and r["termination_stamp_ns"] == third
    )
    assert record["state"]["method"] == "sample"
    assert record["state"]["twist_stamps_s"] == [seconds(third)], record["state"]


# -- validity warnings, no impact ---------------------------------------------------------------


def test_validity_warnings_are_published_with_the_forecast(probe: Any, predictor: Any) -> None:
    # straight up with the nose 5 deg off vertical: the plane of fall from the body axis
    rising = Flight(next_segment(), heading_deg=130.0, gamma_deg=90.0, alpha_deg=-5.0)
    record = terminate_in_segment(probe, rising)
    assert "warnings" in record, "node change B: no warnings in the record"
    assert record["status"] == "ok"
    assert any("vertical rise" in w for w in record["warnings"])
    probe.wait_diagnostic(
        lambda level, message, values: (
            level == "WARN" and "last forecast: " in message and "vertical rise" in message
        )
    )
    predictor.wait_for_log(f"seq {record['seq']}: ")
    line = next(line for line in predictor.log().splitlines() if f"seq {record['seq']}: " in line)
    assert line.startswith("[WARN]") and "WARNING: " in line
    good = forecast_good_state(probe, next_segment())
    assert good["warnings"] == []


def test_no_impact_is_warned_in_the_diagnostics(probe: Any) -> None:
    record = terminate_in_segment(probe, Flight(next_segment(), **ORBITAL_STEEP))
    assert record["status"] == "no_impact"
    assert "warnings" in record, "node change B: no warnings in the record"
    probe.wait_diagnostic(
        lambda level, message, values: (
            level == "WARN" and "last forecast: no ground impact within" in message
        ),
        timeout_s=3.0,
    )
    forecast_good_state(probe, next_segment())


def test_the_last_good_forecast_stays_latched_through_failed_forecasts(probe: Any) -> None:
    good = forecast_good_state(probe, next_segment(), heading_deg=-120.0)
    for bad in (BELOW_GROUND, ORBITAL_STEEP):
        record = terminate_in_segment(probe, Flight(next_segment(), **bad))
        assert record["status"] in ("error", "no_impact")
    stale = terminate_at(probe, good["termination_stamp_ns"] + 30 * NS)
    assert stale["status"] == "stale_state"
    assert_latched(probe, good)


# -- last -----------------------------------------------------------------------------------------


def test_every_termination_has_its_record_and_seq_has_no_gap(probe: Any, predictor: Any) -> None:
    records = probe.records()
    seqs = sorted(r["seq"] for r in records)
    assert seqs == list(range(1, len(seqs) + 1))
    assert len(seqs) == len(set(seqs))
    statuses = {r["status"] for r in records}
    assert {"ok", "no_state", "stale_state", "coalesced", "no_impact", "error"} <= statuses
    assert seconds(max(r["termination_stamp_ns"] for r in records)) > seconds(BASE_NS)
    predictor.assert_running()
