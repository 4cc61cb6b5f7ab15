"""A tracker's bag through the running node: ``tumble-flightgen --state odometry`` replayed into
the predictor forecasts as the Pose+Twist bag of the same flight (README, "Inputs").

Both bags are one flight (`tumble-flightgen` with the same arguments but ``--state``), with a
stamped termination. Each is replayed with `tumble-replay` into the installed predictor, which
takes the bag's source (``state.source`` set, then configured again). The stamped termination
fixes the instant whatever the DDS delivery order, so the forecasts must be the same.

The ensemble's state errors come from the parameters (``ensemble.state_covariance:
parameters``): the Odometry bag carries the tracker's covariance, which the default ``auto``
would sample from instead, and the test is of the inputs, not of the dispersion (that has its
own tests in test_tracker_inputs.py).

Tolerances: the nominal impact within 1e-6 m and the ensemble's impact spread within 1e-6 m:
the Odometry's twist is in the body frame and goes back to the world frame (a rotation and its
transpose, ~1e-16 relative), and each replay shifts the stamps by a whole number of
nanoseconds, the same for the pose and the twist (test_replay_through_node.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from node_helpers import replay_bag
from tracker_helpers import use_source

from tumble_ros.cli import flightgen

pytestmark = pytest.mark.ros

RATE = 5.0
TOLERANCE_M = 1e-6
#: The flight: 12 s at 10 Hz, terminated at 10 s (the replay takes 2.4 s at 5x).
FLIGHT_ARGS = ["--rate-hz", "10", "--duration", "12", "--terminate-at", "10"]
PREDICTOR_ARGS = [
    arg
    for name, value in (
        ("footprint.rate_hz", "0.0"),
        ("ensemble.size", "64"),
        ("ensemble.state_covariance", "parameters"),
    )
    for arg in ("-p", f"{name}:={value}")
]


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same flight as Pose+Twist and as Odometry."""
    root = tmp_path_factory.mktemp("tracker_bags")
    bags = {}
    for source in ("pose_twist", "odometry"):
        bags[source] = root / source
        assert flightgen.main([str(bags[source]), "--state", source, *FLIGHT_ARGS]) == 0
    return bags


def _replayed_record(probe: Any, bag: Path) -> dict[str, Any]:
    """The 'ok' record of the stamped termination of one replay of ``bag``."""
    seen = max((r["seq"] for r in probe.records()), default=0)
    replay_bag(bag, RATE)

    def fresh_stamped(record: dict[str, Any]) -> bool:
        return record["seq"] > seen and record["source"] == "stamped" and record["status"] == "ok"

    return probe.wait_record(fresh_stamped, timeout_s=30.0)


def _impact(record: dict[str, Any]) -> np.ndarray:
    impact = record["nominal_impact"]
    return np.array([impact["x_m"], impact["y_m"], impact["z_m"]])


@pytest.mark.slow
def test_an_odometry_bag_forecasts_as_the_pose_twist_bag_of_the_same_flight(
    probe: Any, flights: dict[str, Path]
) -> None:
    probe.wait_connected()
    records = {}
    for source in ("pose_twist", "odometry"):
        use_source(probe, source)
        records[source] = _replayed_record(probe, flights[source])
    reference, odometry = records["pose_twist"], records["odometry"]

    assert odometry["state"]["twist_frame"] == "body"
    assert reference["state"]["twist_frame"] == "world"
    for record in (reference, odometry):
        assert record["state_covariance"]["source"] == "parameters"
    np.testing.assert_allclose(_impact(odometry), _impact(reference), rtol=0, atol=TOLERANCE_M)
    assert odometry["fall_mode"] == reference["fall_mode"]
    assert odometry["fall_time_s"] == pytest.approx(reference["fall_time_s"], abs=1e-9)
    # the ensemble: the same members around the same state
    assert odometry["ensemble_size"] == reference["ensemble_size"] == 64
    assert odometry["members_failed"] == reference["members_failed"]
    assert odometry["members_without_impact"] == reference["members_without_impact"]
    assert odometry["fall_modes"] == reference["fall_modes"]
    spread, reference_spread = odometry["impact_spread"], reference["impact_spread"]
    assert spread.keys() == reference_spread.keys()
    for key, value in reference_spread.items():
        if isinstance(value, float):
            assert spread[key] == pytest.approx(value, abs=TOLERANCE_M), key
