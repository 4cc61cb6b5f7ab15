"""tumble-forecast --ensemble: the debris ensemble and its footprint from the command line."""

from __future__ import annotations

import json

import pytest

from tumble_ros.cli.forecast import main
from tumble_ros.forecast.geojson import validate_rfc7946

ZERO_DISPERSIONS = [
    "--set=ensemble.position_sigma_m=0",
    "--set=ensemble.velocity_sigma_m_s=0",
    "--set=ensemble.alpha0_spread_deg=0",
    "--set=ensemble.rate_sigma_deg_s=0",
    "--set=ensemble.debris_catalogue=",
    "--set=ensemble.mass_sigma=0",
    "--set=ensemble.drag_sigma=0",
    "--set=ensemble.lift_sigma=0",
    "--set=ensemble.moment_sigma=0",
    "--set=ensemble.density_sigma=0",
]


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_gains_the_ensemble_object(capsys: pytest.CaptureFixture[str]) -> None:
    document = _json(capsys, "--ensemble", "200")
    ensemble = document["ensemble"]
    assert ensemble["size"] == 200
    assert ensemble["members_failed"] == 0
    assert set(ensemble["impact_spread"]) == {
        "members_landed",
        "sigma_east_m",
        "sigma_north_m",
        "max_radius_m",
    }
    assert ensemble["footprint_area_m2"] > 0.0
    assert sum(ensemble["fall_modes"].values()) == ensemble["impact_spread"]["members_landed"]
    assert ensemble["debris_catalogue"].endswith("debris_catalogue.csv")
    assert ensemble["pieces"] == 2382
    # 199 dispersed members, 99 calibrating, all kept: 1 - 0.997**99 (1e-12: round-off)
    assert ensemble["confidence"] == 0.95
    assert ensemble["confidence_achieved"] == pytest.approx(1.0 - 0.997**99, abs=1e-12)
    assert len(ensemble["warnings"]) == 1 and "199 members" in ensemble["warnings"][0]
    # the nominal forecast is the same with or without the ensemble
    assert document["impact_x_m"] == _json(capsys)["impact_x_m"]


def test_without_dispersions_the_ensemble_is_the_nominal(
    capsys: pytest.CaptureFixture[str],
) -> None:
    ensemble = _json(capsys, "--ensemble", "50", *ZERO_DISPERSIONS)["ensemble"]
    assert ensemble["impact_spread"]["max_radius_m"] == 0.0
    # 50 identical points: the footprint is the minimum disc of the degenerate case (1 m)
    assert ensemble["footprint_area_m2"] < 4.0


def test_larger_breakup_velocity_gives_a_larger_footprint(
    capsys: pytest.CaptureFixture[str], tmp_path
) -> None:  # type: ignore[no-untyped-def]
    areas = []
    for dv in (5, 15, 45):
        catalogue = tmp_path / f"pieces_{dv}.csv"
        catalogue.write_text(
            "name,count,mass_kg,reference_area_m2,cd_factor,cl_factor,cm_factor,"
            f"delta_v_sigma_m_s\nsegment,4,8000,20,1,1,1,{dv}\n"
        )
        document = _json(
            capsys, "--ensemble", "400", f"--set=ensemble.debris_catalogue={catalogue}"
        )
        areas.append(document["ensemble"]["footprint_area_m2"])
    assert areas[0] < areas[1] < areas[2]


def test_geojson_and_map_are_written(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    geojson = tmp_path / "footprint.geojson"
    png = tmp_path / "map.png"
    assert main(["--ensemble", "300", "--geojson", str(geojson), "--plot", str(png)]) == 0
    capsys.readouterr()
    document = json.loads(geojson.read_text())
    validate_rfc7946(document)
    kinds = {feature["properties"]["kind"] for feature in document["features"]}
    assert kinds == {"footprint", "iip", "impact_points"}
    properties = document["properties"]
    assert properties["confidence"] == 0.95 and properties["confidence_achieved"] < 0.95
    assert properties["warnings"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--geojson", "x.geojson"], "--geojson"),
        (["--ensemble", "0"], "--ensemble"),
        (["--ensemble", "many"], "--ensemble"),
        (["--ensemble", "10", "--set=ensemble.fragment_weights=[1.0, 2.0]"], "debris_catalogue"),
        (["--ensemble", "10", "--set=ensemble.delta_v_sigma_m_s=5"], "debris_catalogue"),
        (["--ensemble", "10", "--set=ensemble.debris_catalogue=/no/such.csv"], "debris_catalogue"),
        (["--population", "synthetic_population.geojson"], "--population"),
        (["--limits", "/no/such/limits.geojson"], "limits"),
    ],
)
def test_bad_ensemble_flags_exit_2_with_one_line(
    argv: list[str], flag: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0] and "Traceback" not in err[0]
