"""``--map FILE.html`` and ``--tiles URL`` of tumble-forecast and tumble-safety-area."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tumble_ros.cli import forecast, safety_area
from tumble_ros.forecast.ascent import AscentProfile, simulate_ascent
from tumble_ros.parameters import default_parameters
from tumble_ros.report.map_page import network_resources
from tumble_ros.study.trajectory_io import write_csv_trajectory

TILES = "https://tiles.example.org/{z}/{x}/{y}.png"


def legend(page: str) -> set[str]:
    """The labels of the page's legend."""
    block = page[page.index("id='tumble-legend'") :]
    return set(re.findall(r"</svg> ([^<]+)</div>", block[: block.index("</div></div>") + 12]))


def test_forecast_map_of_the_nominal_fall(tmp_path: Path) -> None:
    page = tmp_path / "nominal.html"
    assert forecast.main(["--map", str(page)]) == 0
    markup = page.read_text("utf-8")
    assert network_resources(markup) == []
    assert legend(markup) == {"ground track", "nominal impact", "IIP (vacuum)"}
    assert "tumble-forecast: nominal fall" in markup


def test_forecast_map_draws_the_limits_and_the_population(tmp_path: Path) -> None:
    page = tmp_path / "decisions.html"
    argv = [
        "--ensemble",
        "16",
        "--limits",
        "synthetic_limits.geojson",
        "--population",
        "synthetic_population.geojson",
        "--map",
        str(page),
        "--json",
    ]
    assert forecast.main(argv) == 0
    markup = page.read_text("utf-8")
    labels = legend(markup)
    assert "population" in labels and "limit: clear" in labels
    assert "synthetic_flight_corridor (corridor, clear)" in markup
    assert "synthetic_town" in markup


def test_forecast_map_of_an_ensemble(tmp_path: Path) -> None:
    page = tmp_path / "ensemble.html"
    assert forecast.main(["--ensemble", "32", "--map", str(page), "--json"]) == 0
    markup = page.read_text("utf-8")
    assert network_resources(markup) == []
    labels = legend(markup)
    assert {"footprint", "ground track", "nominal impact"} <= labels
    assert any(label.startswith("impact points (") for label in labels)
    assert "32 members, footprint containment 0.997" in markup
    assert "Natural Earth" in markup


def test_forecast_map_with_tiles_names_the_server(tmp_path: Path) -> None:
    page = tmp_path / "tiles.html"
    assert forecast.main(["--map", str(page), "--tiles", TILES]) == 0
    markup = page.read_text("utf-8")
    assert "tiles.example.org" in markup and "Natural Earth" not in markup


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--tiles", TILES], "--tiles: needs --map FILE.html"),
        (["--map", "x.html", "--tiles", "https://t/{z}/{x}.png"], "--tiles: a tile URL needs {y}"),
        (["--map", "/no/such/dir/x.html"], "--map: directory '/no/such/dir' does not exist"),
    ],
)
def test_forecast_refuses_bad_map_flags(
    argv: list[str], message: str, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    # refused before any forecast runs
    monkeypatch.setattr(forecast.FallModel, "forecast", None)
    assert forecast.main(argv) == 2
    assert message in capsys.readouterr().err


@pytest.fixture(scope="module")
def trajectory_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Eight seconds of the default vehicle's ascent at 10 Hz."""
    profile = AscentProfile.from_parameters(
        default_parameters(), pitch_kick_start_s=1.0, pitch_kick_deg=8.0, azimuth_deg=60.0
    )
    ascent = simulate_ascent(profile, duration_s=8.0, rate_hz=10.0)
    return write_csv_trajectory(
        tmp_path_factory.mktemp("trajectory") / "ascent.csv",
        ascent.time_s,
        ascent.position_m,
        ascent.velocity_m_s,
        ascent.orientation_xyzw,
        ascent.angular_velocity_rad_s,
    )


def test_safety_area_map(
    tmp_path: Path, trajectory_csv: Path, capsys: pytest.CaptureFixture
) -> None:
    page = tmp_path / "area.html"
    argv = [str(trajectory_csv), "--every", "4", "--ensemble", "16", "--no-dask", "--quiet"]
    argv += ["--no-plot", "--out", str(tmp_path / "out"), "--map", str(page)]
    assert safety_area.main(argv) == 0
    assert str(page) in capsys.readouterr().out  # listed with the files written
    markup = page.read_text("utf-8")
    assert network_resources(markup) == []
    labels = legend(markup)
    assert {"safety area", "footprint per termination time", "ground track"} <= labels
    assert "IIP (drag-aware)" in labels
    assert "Safety area of ascent.csv" in markup


def test_safety_area_refuses_tiles_without_a_map_before_reading_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    missing = tmp_path / "no_such_trajectory.csv"
    assert safety_area.main([str(missing), "--tiles", TILES]) == 2
    assert "--tiles: needs --map FILE.html" in capsys.readouterr().err
