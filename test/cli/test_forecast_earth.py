"""``tumble-forecast`` over the configured earth: the JSON's world keys, the flat Earth as before,
the round default end to end, the azimuth, wind, limits and risk."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
import pytest
from geographiclib.geodesic import Geodesic

from tumble_ros.cli.forecast import main
from tumble_ros.forecast.release_fall import fall_from_planar
from tumble_ros.parameters import default_parameters
from tumble_ros.physics import BASE_CONFIGURATION, FallModel

ORIGIN = (5.2394, -52.7685, 0.0)
WORLD_KEYS = {
    "earth",
    "impact_lat_deg",
    "impact_lon_deg",
    "impact_east_m",
    "impact_north_m",
    "impact_up_m",
    "downrange_m",
    "iip",
    "limits",
    "risk",
}


def run_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, Any]:
    assert main(["--json", *args]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1, out
    return json.loads(out)


def test_the_flat_earth_output_is_the_planar_forecast_of_before(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Every key the JSON had is the planar kernel's forecast of the same state (the planar
    route calls it unchanged: equal to 1e-9 relative, here exactly, the solve time aside)."""
    document = run_json(capsys, "--set", "model.earth=flat")
    model = FallModel.from_parameters({**default_parameters(), "model.earth": "flat"})
    planar = model.forecast(BASE_CONFIGURATION, record=True).to_json_dict()
    for key, value in planar.items():
        if isinstance(value, float):
            assert document[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert document[key] == value, key
    assert WORLD_KEYS <= set(document) and document["earth"] == "flat"
    # east along the default azimuth (90 deg), on the flat ground
    assert document["impact_east_m"] == pytest.approx(document["impact_x_m"], abs=1e-9)
    assert document["impact_north_m"] == pytest.approx(0.0, abs=1e-9)
    assert document["impact_up_m"] == 0.0
    assert document["downrange_m"] == pytest.approx(document["impact_x_m"], abs=1e-9)
    assert document["limits"] == [] and document["risk"] is None


def test_the_round_default_end_to_end(capsys: pytest.CaptureFixture[str]) -> None:
    """The round Earth by default: the release X0 along the azimuth (geodesic), the impact in
    exact ENU and WGS-84 (pymap3d agrees to 1e-9 deg), the downrange the geodesic from below
    the release point (geographiclib to 1 mm), impact_x_m = X0 + downrange_m, the IIP."""
    document = run_json(capsys, "--x0-m", "20000", "--azimuth-deg", "40", "--z0-m", "5000")
    assert WORLD_KEYS <= set(document) and document["earth"] == "round"
    assert document["impact"] and document["model"] == "exact"
    east, north, up = (document[f"impact_{k}_m"] for k in ("east", "north", "up"))
    lat, lon, height = pymap3d.enu2geodetic(east, north, up, *ORIGIN)
    assert float(lat) == pytest.approx(document["impact_lat_deg"], abs=1e-9)
    assert float(lon) == pytest.approx(document["impact_lon_deg"], abs=1e-9)
    assert float(height) == pytest.approx(0.0, abs=1e-5)
    assert up < -10.0  # 20 km out: below the origin's tangent plane
    release = Geodesic.WGS84.Direct(ORIGIN[0], ORIGIN[1], 40.0, 20000.0)
    line = Geodesic.WGS84.Inverse(
        release["lat2"], release["lon2"], document["impact_lat_deg"], document["impact_lon_deg"]
    )
    assert document["downrange_m"] == pytest.approx(line["s12"], abs=1e-3)
    assert document["impact_x_m"] == pytest.approx(20000.0 + document["downrange_m"], abs=1e-9)
    iip = document["iip"]
    assert set(iip) == {"lat_deg", "lon_deg", "flight_time_s"} and iip["flight_time_s"] > 0.0
    # and it is release_fall's fall of the same initial conditions
    model = FallModel.from_parameters(default_parameters())
    state = BASE_CONFIGURATION.__class__(
        BASE_CONFIGURATION.alpha0_rad,
        BASE_CONFIGURATION.alphadot0_rad_s,
        BASE_CONFIGURATION.speed_m_s,
        BASE_CONFIGURATION.gamma0_rad,
        20000.0,
        5000.0,
    )
    world = fall_from_planar(model, state, 40.0)
    assert world.impact_enu_m is not None
    np.testing.assert_allclose([east, north, up], world.impact_enu_m, atol=1e-9)


def test_the_azimuth_turns_the_plane_of_release(capsys: pytest.CaptureFixture[str]) -> None:
    east = run_json(capsys, "--set", "model.earth=flat")
    north = run_json(capsys, "--set", "model.earth=flat", "--azimuth-deg", "0")
    assert north["impact_north_m"] == pytest.approx(east["impact_east_m"], abs=1e-6)
    assert abs(north["impact_east_m"]) < 1e-6
    assert north["impact_x_m"] == pytest.approx(east["impact_x_m"], abs=1e-6)


def test_round_and_flat_agree_below_3_km(capsys: pytest.CaptureFixture[str]) -> None:
    flat = run_json(capsys, "--set", "model.earth=flat")
    round_earth = run_json(capsys)
    gap = math.hypot(
        round_earth["impact_east_m"] - flat["impact_east_m"],
        round_earth["impact_north_m"] - flat["impact_north_m"],
    )
    assert gap < 0.005 * flat["impact_x_m"]


def test_a_wind_profile_carries_the_fall_downwind(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A uniform 20 m/s wind towards north: a light point mass (5 t, 200 m^2, C_D 1) drifts
    north by a large part of 20 m/s times its fall time; still air leaves it in the plane of
    release. Flat and round agree within 1 % (a tumbling body with lift would not: its
    rotation in the wind amplifies the small differences of gravity between the two)."""
    wind = tmp_path / "wind.csv"
    wind.write_text("altitude_m,east_m_s,north_m_s\n0,0,20\n")
    light = [
        *("--set", "vehicle.mass_kg=5000", "--set", "vehicle.reference_area_m2=200"),
        *("--set", "vehicle.cl_alpha=0", "--set", "vehicle.k_induced=0"),
        *("--set", "vehicle.cd0=1", "--wake", "off"),
    ]
    still = run_json(capsys, *light)
    blown = run_json(capsys, *light, "--wind", str(wind))
    assert abs(still["impact_north_m"]) < 50.0
    drift = blown["impact_north_m"] - still["impact_north_m"]
    assert 0.5 * 20.0 * blown["fall_time_s"] < drift < 20.0 * blown["fall_time_s"]
    flat_blown = run_json(capsys, *light, "--wind", str(wind), "--set", "model.earth=flat")
    assert flat_blown["earth"] == "flat"
    assert flat_blown["impact_north_m"] == pytest.approx(blown["impact_north_m"], rel=0.01)


def test_limits_without_an_ensemble_count_the_nominal_and_the_iip(
    capsys: pytest.CaptureFixture[str],
) -> None:
    document = run_json(capsys, "--limits", "synthetic_limits.geojson")
    entries = {entry["name"]: entry for entry in document["limits"]}
    corridor = entries["synthetic_flight_corridor"]
    assert corridor["kind"] == "corridor" and corridor["footprint_intersects"] is None
    assert corridor["nominal_inside"] is True and corridor["iip_inside"] is True
    assert not corridor["violated"] and corridor["margin_m"] > 0.0
    town = entries["synthetic_town"]
    assert town["kind"] == "keep_out" and not town["violated"]
    # 10-16 km away from a 1 km fall: the margin is the distance to the town, roughly
    assert 8e3 < town["margin_m"] < 20e3


def test_limits_and_risk_with_an_ensemble(capsys: pytest.CaptureFixture[str]) -> None:
    document = run_json(
        capsys,
        "--ensemble",
        "64",
        "--limits",
        "synthetic_limits.geojson",
        "--population",
        "synthetic_population.geojson",
    )
    for entry in document["limits"]:
        assert isinstance(entry["footprint_intersects"], bool)
        assert entry["violated"] == (entry["margin_m"] <= 0.0)
    risk = document["risk"]
    assert set(risk) == {"ec", "casualty_area_m2_total", "by_area", "limit", "exceeds"}
    assert risk["ec"] >= 0.0 and risk["limit"] == 1e-2
    assert risk["casualty_area_m2_total"] == pytest.approx(2035.0, rel=0.01)  # docs/risk.md
    assert [area["name"] for area in risk["by_area"]][0] == "synthetic_town"


def test_the_summary_names_the_earth_and_the_iip(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--limits", "synthetic_limits.geojson"]) == 0
    out = capsys.readouterr().out
    assert "Earth          round" in out and "Vacuum IIP" in out and "Impact WGS-84" in out
    assert "Limit synthetic_town (keep_out): clear" in out


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--azimuth-deg", "nan"], ["--azimuth-deg"]),
        (["--wind", "/no/such/wind.csv"], ["wind profile", "/no/such/wind.csv"]),
        (["--wake", "signed"], ["model.wake", "signed"]),
        (["--set", "model.earth=round", "--model", "free_fall"], ["model.earth", "free_fall"]),
    ],
)
def test_bad_earth_inputs_exit_2(
    capsys: pytest.CaptureFixture[str], args: list[str], names: list[str]
) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    for name in names:
        assert name in err[0], err[0]
