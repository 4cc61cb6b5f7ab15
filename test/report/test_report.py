"""Text summaries and figures of forecasts (tumble_ros.report).

The summaries are checked on forecasts built by hand (every outcome, non-finite fields)
and on a real one; the figures on real, failed, empty and partly non-finite forecasts.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tumble_ros.parameters import default_parameters
from tumble_ros.physics.fall import BASE_CONFIGURATION, FallForecast, FallModel, Trajectory
from tumble_ros.report import format_summary, one_line_summary

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def synthetic(**changes: object) -> FallForecast:
    """A hand-made impact forecast (no integration), with ``changes`` applied."""
    forecast = FallForecast(
        status="impact",
        reason="",
        model="exact",
        root=None,
        wake="abs",
        impact_x_m=1027.09,
        fall_time_s=40.21,
        end_time_s=40.21,
        impact_speed_m_s=242.3,
        apex_z_m=3096.1,
        mode="RM",
        period_s=None,
        alpha_min_deg=85.0,
        alpha_max_deg=242.2,
        attitude_min_deg=158.1,
        attitude_max_deg=165.0,
        steps=11,
        solve_time_s=0.002,
    )
    return dataclasses.replace(forecast, **changes)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def base_forecasts() -> dict[str, FallForecast]:
    """The paper's two base configurations, free-fall model, trajectories recorded."""
    params = default_parameters()
    params["model.kind"] = "free_fall"
    model = FallModel.from_parameters(params)
    return {
        f"alpha0 {alpha0_deg} deg": model.forecast(
            dataclasses.replace(BASE_CONFIGURATION, alpha0_rad=math.radians(alpha0_deg))
        )
        for alpha0_deg in (85, 5)
    }


# -- one line ----------------------------------------------------------------------------


def test_one_line_impact() -> None:
    assert one_line_summary(synthetic()) == "impact at X = 1027.1 m after 40.2 s, RM, exact model"


def test_one_line_free_fall_root_and_wake() -> None:
    text = one_line_summary(synthetic(model="free_fall", root="plus", wake="signed", mode="OM"))
    assert (
        text == "impact at X = 1027.1 m after 40.2 s, OM, free_fall model, plus root, wake signed"
    )


def test_one_line_no_impact() -> None:
    forecast = synthetic(
        status="no_impact", impact_x_m=None, fall_time_s=None, impact_speed_m_s=None, end_time_s=900
    )
    assert one_line_summary(forecast) == "no impact within 900.0 s, RM, exact model"


def test_one_line_failed_says_why() -> None:
    reason = "literal route broke down: negative discriminant of eq. 27 (alpha''/C_M < 0)"
    forecast = synthetic(
        status="failed",
        reason=reason,
        model="free_fall",
        root="minus",
        impact_x_m=None,
        fall_time_s=None,
        impact_speed_m_s=None,
        end_time_s=12.345,
    )
    text = one_line_summary(forecast)
    assert text.startswith("forecast failed after 12.35 s: literal route broke down")
    assert reason in text
    assert "\n" not in text


def test_one_line_without_integration_has_no_mode() -> None:
    forecast = synthetic(
        status="below_ground",
        reason="initial height -5.0 m is below the ground (0.0 m)",
        impact_x_m=None,
        fall_time_s=None,
        impact_speed_m_s=None,
        end_time_s=0.0,
        steps=0,
        mode="OM",
    )
    text = one_line_summary(forecast)
    assert text == (
        "no forecast (below_ground): initial height -5.0 m is below the ground (0.0 m), exact model"
    )


def test_one_line_of_a_real_forecast(base_forecasts: dict[str, FallForecast]) -> None:
    forecast = base_forecasts["alpha0 85 deg"]
    pattern = r"impact at X = \d+\.\d m after \d+\.\d s, RM, free_fall model, physical root"
    assert re.fullmatch(pattern, one_line_summary(forecast))


# -- the multi-line summary --------------------------------------------------------------


def test_summary_of_an_impact() -> None:
    text = format_summary(synthetic(period_s=12.5, mode="OM"), BASE_CONFIGURATION)
    lines = text.splitlines()
    assert [line.split("  ")[0] for line in lines] == [
        "Model",
        "Initial state",
        "Outcome",
        "Impact speed",
        "Apex",
        "Fall mode",
        "Attitude",
        "Integration",
    ]
    assert "exact, wake abs" in lines[0]
    assert "alpha0 85.0 deg, alphadot0 0.50 deg/s, U0 150.0 m/s, gamma0 80.0 deg" in lines[1]
    assert "X0 0.0 m, Z0 2000.0 m" in lines[1]
    assert "impact at X = 1027.1 m after 40.2 s" in lines[2]
    assert "242.3 m/s" in lines[3]
    assert "Z = 3096.1 m" in lines[4]
    assert "OM (oscillation), period 12.50 s, alpha 85.0 deg to 242.2 deg" in lines[5]
    assert "158.1 deg to 165.0 deg" in lines[6]
    assert "11 steps" in lines[7] and "2.0 ms" in lines[7]
    assert not text.endswith("\n")


def test_summary_without_initial_state_or_impact() -> None:
    forecast = synthetic(
        status="no_impact", impact_x_m=None, fall_time_s=None, impact_speed_m_s=None, end_time_s=60
    )
    text = format_summary(forecast)
    assert "Initial state" not in text
    assert "Impact speed" not in text
    assert "no impact within 60.0 s" in text
    assert "period not observable" in text


def test_summary_shows_non_finite_values_as_na() -> None:
    forecast = synthetic(
        status="failed",
        reason="the state or its derivative became NaN/inf",
        impact_x_m=None,
        fall_time_s=None,
        impact_speed_m_s=None,
        apex_z_m=math.nan,
        alpha_max_deg=math.inf,
        attitude_min_deg=-math.nan,
    )
    text = format_summary(forecast)
    assert "nan" not in text.lower().replace("nan/inf", "")
    assert "inf" not in text.lower().replace("nan/inf", "")
    assert "Z = n/a" in text
    assert "85.0 deg to n/a" in text
    assert "forecast failed" in text


def test_summary_of_a_real_forecast(base_forecasts: dict[str, FallForecast]) -> None:
    forecast = base_forecasts["alpha0 5 deg"]
    text = format_summary(forecast)
    assert "free_fall, physical root, wake abs" in text
    assert "OM (oscillation)" in text
    assert f"{forecast.steps} steps" in text


# -- figures ------------------------------------------------------------------------------


def assert_png(path: Path, minimum_bytes: int = 20_000) -> None:
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert len(data) > minimum_bytes


def test_plot_two_falls(base_forecasts: dict[str, FallForecast], tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from tumble_ros.report.plots import plot_fall

    written = plot_fall(base_forecasts, tmp_path / "both.png")
    assert written == tmp_path / "both.png"
    assert_png(written)


def test_plot_pairs_svg(base_forecasts: dict[str, FallForecast], tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from tumble_ros.report.plots import plot_fall

    path = plot_fall(list(base_forecasts.items()), tmp_path / "both.svg")
    assert path.read_text(encoding="utf-8").lstrip().startswith("<?xml")


def test_plot_is_robust_to_failed_and_empty_forecasts(
    base_forecasts: dict[str, FallForecast], tmp_path: Path
) -> None:
    pytest.importorskip("matplotlib")
    from tumble_ros.report.plots import plot_fall

    real = base_forecasts["alpha0 85 deg"]
    assert real.trajectory is not None
    empty = Trajectory(*(np.empty(0) for _ in range(7)), state=np.empty((0, 6)))
    nan_tail = dataclasses.replace(
        real.trajectory,
        z_m=np.append(real.trajectory.z_m[:-1], math.nan),
        alpha_rad=np.append(real.trajectory.alpha_rad[:-1], math.inf),
    )
    failed = synthetic(status="failed", reason="too many integration steps", impact_x_m=None)
    cases = {
        "none": [("nothing", None)],
        "no_trajectory": [("failed", failed)],
        "empty_trajectory": [("empty", dataclasses.replace(real, trajectory=empty))],
        "nothing_at_all": [],
        "mixed": [
            ("real", real),
            ("nan tail", dataclasses.replace(real, trajectory=nan_tail, status="failed")),
            ("missing", None),
        ],
    }
    for name, pairs in cases.items():
        path = plot_fall(pairs, tmp_path / f"{name}.png")
        assert_png(path, minimum_bytes=5_000)


def test_plot_single_point_trajectory(base_forecasts: dict[str, FallForecast], tmp_path: Path):
    pytest.importorskip("matplotlib")
    from tumble_ros.report.plots import plot_fall

    real = base_forecasts["alpha0 5 deg"]
    assert real.trajectory is not None
    one_row = Trajectory(
        *(np.asarray(column)[:1] for column in dataclasses.astuple(real.trajectory)[:7]),
        state=real.trajectory.state[:1],
    )
    assert_png(
        plot_fall([("start", dataclasses.replace(real, trajectory=one_row))], tmp_path / "one.png"),
        5_000,
    )


def test_report_package_imports_no_matplotlib_or_ros() -> None:
    probe = (
        "import json, sys, tumble_ros.report, tumble_ros.report.plots; "
        "print(json.dumps(sorted(n for n in sys.modules if n.split('.')[0] == 'matplotlib' "
        "or n.startswith('rclpy') or n.endswith('_msgs'))))"
    )
    env = dict(os.environ)
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == []
