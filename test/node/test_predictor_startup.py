"""Start-up of the installed predictor with an invalid parameter file: ``configure`` fails with
the reason, the node stays unconfigured (it never says ``ready:``) and keeps running, so that
the parameter can be set and the node configured; SIGINT then ends it cleanly (exit 0)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from node_helpers import run_until_configure_fails

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(
    ("line", "replacement", "words"),
    [
        ("mass_kg: 780000.0", "mass_kg: -1.0", "vehicle.mass_kg: must be > 0 kg (got -1)"),
        ("mass_kg: 780000.0", "mass_kg: 0.0", "vehicle.mass_kg: must be > 0 kg"),
        ("kind: exact", "kind: warp", "model.kind: must be one of exact, free_fall"),
        ("mass_kg: 780000.0", "mass_kg: heavy", "vehicle.mass_kg: expected a double"),
        (
            "mass_sigma: 0.1",
            "mass_sigma: 0.1\n      fragment_weights: [1.0]",
            "fragment_weights is retired",
        ),
    ],
    ids=["out-of-range", "exclusive-minimum", "unknown-choice", "wrong-type", "retired"],
)
def test_invalid_parameters_at_start_up_leave_the_node_unconfigured(
    predictor_install: Any, tmp_path: Path, line: str, replacement: str, words: str
) -> None:
    shipped = predictor_install.config.read_text()
    assert line in shipped
    bad = tmp_path / "predictor.yaml"
    bad.write_text(shipped.replace(line, replacement))
    output, code = run_until_configure_fails(
        predictor_install.executable, bad, tmp_path / "predictor.log"
    )
    assert "configure failed: invalid parameters" in output and words in output, output
    assert "ready:" not in output
    assert "Traceback" not in output, output
    assert code == 0, output


def test_without_autostart_it_waits_unconfigured_for_change_state(
    start_predictor: Any, make_probe: Any, tmp_path: Path
) -> None:
    """``autostart: false``: the node stays unconfigured (terminations recorded so) until
    ``predictor/change_state`` configures and activates it; then it forecasts."""
    from lifecycle_msgs.msg import Transition
    from node_helpers import NS, forecast_good_state, terminate_at, until

    process = start_predictor(
        "manual",
        ["-p", "autostart:=false", "-p", f"audit.path:={tmp_path / 'audit.jsonl'}"],
        wait_for="audit file",
    )
    probe = make_probe(connected=False)
    assert probe.lifecycle_state() == "unconfigured"
    # the inputs exist in every state: the termination topic is matched while unconfigured
    until(lambda: probe.stamped_pub.get_subscription_count() > 0, 30.0, "the subscription")
    record = terminate_at(probe, 70_000 * NS)
    assert record["status"] == "unconfigured" and record["seq"] == 1
    assert "configure failed" not in process.log() and "ready:" not in process.log()
    assert probe.change_state(Transition.TRANSITION_CONFIGURE)
    assert probe.lifecycle_state() == "inactive"
    assert probe.change_state(Transition.TRANSITION_ACTIVATE)
    process.wait_for_log("ready: active")
    probe.wait_connected()
    assert forecast_good_state(probe, 70_010 * NS)["seq"] >= 2
