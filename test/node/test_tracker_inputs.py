"""The trackers' inputs over DDS: ``state.source`` odometry and gnss, and the tracker's
covariance driving the ensemble (README, "Inputs").

One installed predictor; each test makes it take the source it needs (``state.source`` set,
then configured again: a new source takes effect at the next configure). The ensemble has every
dispersion but the state's at zero (the intact vehicle, so no breakup delta-v; no attitude, rate,
body or air dispersions), so the impact points spread with the state errors alone.

Tolerances:
- Odometry against Pose+Twist, 1e-6 m: the same numbers but for the twist, which goes into the
  body frame and back (a rotation and its transpose: ~1e-16 relative).
- GNSS against Pose+Twist, 0.01 m: the position goes through WGS-84 latitude, longitude and
  height and back (pymap3d's iteration, ~1e-9 m at these heights), the attitude and velocity
  through the ENU axes at the vehicle; the issue's bound for the geodetic round trip.
- Area ratio at least 3 for a covariance 10x larger: the members are the same standard normal
  draws scaled by the covariance's square root, so their spread scales by sqrt(10) in each
  direction and the hull's area by about 10; 3 leaves room for the fall's nonlinearity.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from node_helpers import (
    NS,
    Flight,
    assert_impact,
    diagnostics_since,
    seconds,
    stamp_ns_of,
    terminate_once_received,
    until,
    uses_poses,
    wait_diagnostic_since,
)
from shapely.geometry import MultiPoint
from tracker_helpers import TrackerPublishers, gnss_msgs, odometry_msg, use_source

from tumble_ros.forecast.planar_state import interpolate_states

pytestmark = pytest.mark.ros

ENSEMBLE_SIZE = 200
PREDICTOR_ARGS = [
    arg
    for name, value in (
        ("footprint.rate_hz", "0.0"),
        ("ensemble.size", str(ENSEMBLE_SIZE)),
        ("ensemble.debris_catalogue", "''"),
        ("ensemble.alpha0_spread_deg", "0.0"),
        ("ensemble.rate_sigma_deg_s", "0.0"),
        ("ensemble.mass_sigma", "0.0"),
        ("ensemble.drag_sigma", "0.0"),
        ("ensemble.lift_sigma", "0.0"),
        ("ensemble.moment_sigma", "0.0"),
        ("ensemble.density_sigma", "0.0"),
    )
    for arg in ("-p", f"{name}:={value}")
]
ODOMETRY_TOL_M = 1e-6
GNSS_TOL_M = 0.01
#: The tracker's covariance of the area test: 50 m and 2 m/s (1-sigma) per axis.
POSITION_COVARIANCE = np.diag([2500.0, 2500.0, 2500.0])
VELOCITY_COVARIANCE = np.diag([4.0, 4.0, 4.0])

_T0_NS = 1_600_000_000 * NS  # in the past: no sample is ahead of the clock
_segments = iter(range(1000))


def _segment_start_ns() -> int:
    """A fresh stamp for each segment, 20 s apart: older samples are beyond state.max_age_s."""
    return _T0_NS + 20 * NS * next(_segments)


@pytest.fixture(scope="module")
def trackers(probe: Any) -> TrackerPublishers:
    return TrackerPublishers(probe)


def _terminate_between(probe: Any, flight: Flight, publish: Any) -> dict[str, Any]:
    """Publish the flight at ``t0`` and ``t0 + 0.1 s`` (``publish(stamp_ns)``) and return the
    record of a stamped termination between them, at ``t0 + 40 ms``, that used both."""
    second = flight.t0_ns + NS // 10
    for stamp_ns in (flight.t0_ns, second):
        publish(stamp_ns)
    return terminate_once_received(
        probe, flight.t0_ns + 40_000_000, uses_poses(flight.t0_ns, second)
    )


def _until_subscribed(subscribed: Any, *not_subscribed: Any) -> None:
    """Until the predictor subscribes to ``subscribed``'s topic and to none of the others."""
    until(
        lambda: (
            subscribed.get_subscription_count() == 1
            and all(p.get_subscription_count() == 0 for p in not_subscribed)
        ),
        10.0,
        "the predictor's subscriptions of the source",
    )


def _impact(record: dict[str, Any]) -> np.ndarray:
    impact = record["nominal_impact"]
    return np.array([impact["x_m"], impact["y_m"], impact["z_m"]])


def _expected_state(flight: Flight) -> Any:
    second = flight.t0_ns + NS // 10
    return interpolate_states(
        flight.state(flight.t0_ns), flight.state(second), seconds(flight.t0_ns + 40_000_000)
    )


def _odometry_record(
    probe: Any,
    trackers: TrackerPublishers,
    position_covariance: np.ndarray | None = None,
    velocity_covariance: np.ndarray | None = None,
) -> dict[str, Any]:
    flight = Flight(t0_ns=_segment_start_ns())
    return _terminate_between(
        probe,
        flight,
        lambda stamp_ns: trackers.odom.publish(
            odometry_msg(flight, stamp_ns, position_covariance, velocity_covariance)
        ),
    )


def _impact_points_area(probe: Any, record: dict[str, Any]) -> float:
    """Area of the convex hull of the termination's impact points (``debris/impact_points``
    stamped with the record's termination instant; every segment's flight lands at the same
    nominal point, so the stamp is what tells them apart), m^2."""
    termination_ns = int(record["termination_stamp_ns"])

    def of_record(msg: Any) -> bool:
        return bool(stamp_ns_of(msg.header.stamp) == termination_ns)

    msg = probe.wait_for("debris/impact_points", of_record)
    points = [(p.position.x, p.position.y) for p in msg.poses]
    assert len(points) > ENSEMBLE_SIZE // 2, len(points)
    return float(MultiPoint(points).convex_hull.area)


def test_the_same_state_from_each_source_gives_the_same_nominal_impact(
    probe: Any, trackers: TrackerPublishers
) -> None:
    use_source(probe, "pose_twist")
    flight = Flight(t0_ns=_segment_start_ns())

    def pose_twist(stamp_ns: int) -> None:
        probe.pose_pub.publish(flight.pose(stamp_ns))
        probe.twist_pub.publish(flight.twist(stamp_ns))

    reference = _terminate_between(probe, flight, pose_twist)
    assert_impact(reference, _expected_state(flight))

    use_source(probe, "odometry")
    # the other sources' topics are not subscribed
    _until_subscribed(trackers.odom, probe.pose_pub, probe.twist_pub, trackers.fix)
    flight = Flight(t0_ns=_segment_start_ns())
    odometry = _terminate_between(
        probe, flight, lambda stamp_ns: trackers.odom.publish(odometry_msg(flight, stamp_ns))
    )
    assert odometry["state"]["twist_frame"] == "body"
    # the flight is the same, started 20 s later at the same place: the same state at the
    # instant, so the same impact
    np.testing.assert_allclose(_impact(odometry), _impact(reference), rtol=0, atol=ODOMETRY_TOL_M)

    use_source(probe, "gnss")
    _until_subscribed(trackers.imu, trackers.odom, probe.pose_pub)
    flight = Flight(t0_ns=_segment_start_ns())

    def gnss(stamp_ns: int) -> None:
        fix, velocity, imu = gnss_msgs(flight, stamp_ns)
        # the IMU last: the fix and the velocity wait for the attitude at their stamp
        trackers.fix.publish(fix)
        trackers.fix_velocity.publish(velocity)
        trackers.imu.publish(imu)

    from_gnss = _terminate_between(probe, flight, gnss)
    np.testing.assert_allclose(_impact(from_gnss), _impact(reference), rtol=0, atol=GNSS_TOL_M)


def test_a_fix_without_a_fix_and_an_imu_without_orientation_are_noted(
    probe: Any, trackers: TrackerPublishers
) -> None:
    use_source(probe, "gnss")
    flight = Flight(t0_ns=_segment_start_ns())
    start = len(probe.messages("/diagnostics"))
    fix, _, _ = gnss_msgs(flight, flight.t0_ns, status=-1)  # STATUS_NO_FIX
    trackers.fix.publish(fix)
    wait_diagnostic_since(
        probe, start, lambda level, message, values: "below STATUS_FIX" in values["last_note"]
    )
    _, _, imu = gnss_msgs(flight, flight.t0_ns, orientation_covariance=[-1.0] + [0.0] * 8)
    trackers.imu.publish(imu)
    level, _, values = wait_diagnostic_since(
        probe, start, lambda level, message, values: "orientation refused" in values["last_note"]
    )
    assert level == "WARN"


def test_a_covariance_ten_times_larger_gives_a_footprint_at_least_three_times_larger(
    probe: Any, trackers: TrackerPublishers
) -> None:
    use_source(probe, "odometry")
    small = _odometry_record(probe, trackers, POSITION_COVARIANCE, VELOCITY_COVARIANCE)
    large = _odometry_record(probe, trackers, 10 * POSITION_COVARIANCE, 10 * VELOCITY_COVARIANCE)
    for record, scale in ((small, 1.0), (large, 10.0)):
        covariance = record["state_covariance"]
        assert covariance["source"] == "message", covariance
        assert covariance["position_variance_m2"] == pytest.approx([2500.0 * scale] * 3)
        assert covariance["velocity_variance_m2_s2"] == pytest.approx([4.0 * scale] * 3)
    ratio = _impact_points_area(probe, large) / _impact_points_area(probe, small)
    assert ratio >= 3.0, ratio


def test_a_zero_covariance_falls_back_to_the_parameters_and_the_record_says_so(
    probe: Any, trackers: TrackerPublishers
) -> None:
    use_source(probe, "odometry")
    record = _odometry_record(probe, trackers)  # all zeros: unknown
    assert record["status"] == "ok"
    covariance = record["state_covariance"]
    assert covariance["source"] == "parameters"
    assert covariance["position_variance_m2"] is None
    assert covariance["velocity_variance_m2_s2"] is None
    assert "all zeros" in covariance["reason"]
    assert "ensemble.position_sigma_m" in covariance["reason"]
    with_covariance = _odometry_record(probe, trackers, POSITION_COVARIANCE, VELOCITY_COVARIANCE)
    assert with_covariance["state_covariance"]["source"] == "message"


@pytest.mark.parametrize(
    ("covariance", "said"),
    [
        (np.diag([np.nan, 1.0, 1.0]), "not finite"),
        (np.diag([-4.0, 1.0, 1.0]), "negative variance"),
        (np.array([[4.0, 1.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 4.0]]), "not symmetric"),
        (np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "positive semi-definite"),
    ],
    ids=["nan", "negative", "asymmetric", "not_psd"],
)
def test_each_bad_covariance_gives_a_diagnostic_and_a_forecast(
    probe: Any, trackers: TrackerPublishers, covariance: np.ndarray, said: str
) -> None:
    use_source(probe, "odometry")
    start = len(probe.messages("/diagnostics"))
    record = _odometry_record(probe, trackers, covariance, VELOCITY_COVARIANCE)
    assert record["status"] == "ok", record
    chosen = record["state_covariance"]
    assert chosen["position_source"] == "parameters", chosen
    assert chosen["velocity_source"] == "message", chosen
    assert said in chosen["reason"], chosen
    noted = [values["last_note"] for _, _, values in diagnostics_since(probe, start)]
    if not any(said in note for note in noted):
        wait_diagnostic_since(
            probe, start, lambda level, message, values: said in values["last_note"]
        )
