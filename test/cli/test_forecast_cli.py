"""``tumble-forecast``: flags, the --json contract of the README, files written, errors.

Most cases call ``main()`` in-process (fast); the ones about the command as a process
(the console script, exit status, what reaches stdout/stderr, what gets imported) run it
for real in a subprocess.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from tumble_ros.cli.forecast import CSV_3D_COLUMNS, CSV_COLUMNS, json_safe, main

#: The keys of the --json object that the README promises for the fall's summary.
README_JSON_KEYS = {
    "impact",
    "impact_x_m",
    "fall_time_s",
    "apex_z_m",
    "impact_speed_m_s",
    "mode",
    "period_s",
    "alpha_min_deg",
    "alpha_max_deg",
    "attitude_min_deg",
    "attitude_max_deg",
    "model",
    "root",
    "wake",
}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Agreement of an impact height with the ground: the kernel's event location solves the
#: crossing to round-off of a few-km height, far below a millimetre.
GROUND_TOLERANCE_M = 1e-6


def command() -> list[str]:
    """The installed console script, else the module run by this interpreter."""
    script = shutil.which("tumble-forecast")
    return [script] if script else [sys.executable, "-m", "tumble_ros.cli.forecast"]


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    # The session's one copy of the package (test/package_copy.py: never a stale install).
    env = dict(os.environ)
    return subprocess.run(
        [*command(), *args], capture_output=True, text=True, env=env, timeout=300, check=False
    )


def run_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, Any]:
    """main(--json ...) in-process: exit 0 and exactly one JSON object on stdout."""
    assert main(["--json", *args]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1, out
    result = json.loads(out)
    assert isinstance(result, dict)
    return result


def assert_usage_error(code: int, stderr: str, stdout: str, *names: str) -> None:
    assert code == 2
    assert "Traceback" not in stderr
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("tumble-forecast: error: ")
    for name in names:
        assert name in lines[0]
    assert stdout == ""


# -- the command as a process -------------------------------------------------------------


def test_console_script_json_has_every_interface_key() -> None:
    result = run_cli("--json")
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == 1, result.stdout
    forecast = json.loads(lines[0])
    assert README_JSON_KEYS <= set(forecast)
    assert forecast["impact"] is True
    assert forecast["model"] == "exact"
    assert forecast["root"] is None
    assert forecast["mode"] in {"RM", "OM"}
    assert forecast["impact_x_m"] > 0.0
    assert forecast["fall_time_s"] > 0.0


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--set", "vehicle.mass_kg=-1"], ["vehicle.mass_kg", "> 0"]),
        (["--set", "unknown.key=1"], ["--set", "unknown.key"]),
        (["--speed-m-s", "nan"], ["--speed-m-s", "finite"]),
        (["--alpha0-deg", "abc"], ["--alpha0-deg", "abc"]),
        (["--model", "warp"], ["--model", "warp"]),
    ],
)
def test_console_script_bad_values_exit_2_with_one_line(args: list[str], names: list[str]) -> None:
    result = run_cli(*args)
    assert_usage_error(result.returncode, result.stderr, result.stdout, *names)


def test_console_script_plot_writes_png(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    plot = tmp_path / "fall.png"
    result = run_cli("--plot", str(plot))
    assert result.returncode == 0, result.stderr
    assert "Outcome" in result.stdout
    data = plot.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert len(data) > 20_000  # two panels with curves, text and a legend, not an empty canvas


IMPORT_PROBE = textwrap.dedent(
    """
    import json, sys
    import tumble_ros.cli.forecast as cli

    def loaded():
        names = sorted(sys.modules)
        return {
            "ros": [n for n in names if n.startswith("rclpy") or n.endswith("_msgs")],
            "matplotlib": any(n.split(".")[0] == "matplotlib" for n in names),
        }

    report = {"import": loaded()}
    assert cli.main(["--json"]) == 0
    report["forecast"] = loaded()
    assert cli.main(["--plot", sys.argv[1]]) == 0
    report["plot"] = loaded()
    print(json.dumps(report))
    """
)


def test_import_loads_no_ros_and_matplotlib_only_for_plot(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    env = dict(os.environ)
    result = subprocess.run(
        [sys.executable, "-c", IMPORT_PROBE, str(tmp_path / "probe.png")],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    for stage in ("import", "forecast", "plot"):
        assert report[stage]["ros"] == [], stage
    assert not report["import"]["matplotlib"]
    assert not report["forecast"]["matplotlib"]
    assert report["plot"]["matplotlib"]  # the probe itself can see matplotlib load


# -- forecasts, in-process ----------------------------------------------------------------


@pytest.mark.parametrize(("alpha0_deg", "mode"), [("85", "RM"), ("5", "OM")])
def test_base_configurations_free_fall_modes(
    capsys: pytest.CaptureFixture[str], alpha0_deg: str, mode: str
) -> None:
    forecast = run_json(capsys, "--model", "free_fall", "--alpha0-deg", alpha0_deg)
    assert forecast["mode"] == mode
    assert forecast["model"] == "free_fall"
    assert forecast["root"] == "physical"
    assert forecast["impact"] is True
    assert forecast["alpha_min_deg"] == pytest.approx(float(alpha0_deg), abs=1e-9)


def test_plus_and_minus_roots_are_accepted_and_differ(capsys: pytest.CaptureFixture[str]) -> None:
    plus = run_json(capsys, "--model", "free_fall", "--root", "plus")
    minus = run_json(capsys, "--model", "free_fall", "--root", "minus")
    assert (plus["root"], minus["root"]) == ("plus", "minus")
    assert plus["impact"] and minus["impact"]
    # the two roots of eq. 27 are different motions: metres apart, not round-off
    assert abs(plus["impact_x_m"] - minus["impact_x_m"]) > 1.0


def test_root_on_exact_model_warns_on_stderr_only(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--json", "--root", "plus"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["root"] is None
    assert "warning" in captured.err and "--root" in captured.err


def test_params_file_changes_the_result_as_set_does(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    params = tmp_path / "light.yaml"
    params.write_text(
        "predictor:\n  ros__parameters:\n    vehicle:\n      mass_kg: 390000.0\n",
        encoding="utf-8",
    )
    default = run_json(capsys)
    from_file = run_json(capsys, "--params", str(params))
    from_set = run_json(capsys, "--set", "vehicle.mass_kg=390000")
    assert from_file == from_set
    assert from_file["impact_x_m"] != pytest.approx(default["impact_x_m"], abs=0.1)


def test_set_overrides_params_and_model_flag_overrides_set(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    params = tmp_path / "free_fall.yaml"
    params.write_text("predictor:\n  ros__parameters:\n    model:\n      kind: free_fall\n")
    assert run_json(capsys, "--params", str(params))["model"] == "free_fall"
    assert run_json(capsys, "--params", str(params), "--set", "model.kind=exact")["model"] == (
        "exact"
    )
    forecast = run_json(capsys, "--set", "model.kind=exact", "--model", "free_fall")
    assert forecast["model"] == "free_fall"


def test_initial_state_flags_are_used(capsys: pytest.CaptureFixture[str]) -> None:
    default = run_json(capsys)
    shifted = run_json(capsys, "--x0-m", "500")
    # The fall is translation invariant downrange (the atmosphere depends on Z only), but
    # the step sequence is not (X is in the error norm): each run carries its own
    # integration error, at most 0.14 m at the default rtol (its commit), hence 0.3 m.
    assert shifted["impact_x_m"] == pytest.approx(default["impact_x_m"] + 500.0, abs=0.3)
    lower = run_json(capsys, "--z0-m", "1000")
    assert lower["fall_time_s"] < default["fall_time_s"]
    assert lower["apex_z_m"] < default["apex_z_m"]


def test_no_impact_within_max_fall_time(capsys: pytest.CaptureFixture[str]) -> None:
    forecast = run_json(capsys, "--set", "model.max_fall_time_s=5")
    assert forecast["impact"] is False
    assert forecast["impact_x_m"] is None
    assert forecast["fall_time_s"] is None
    assert main(["--set", "model.max_fall_time_s=5"]) == 0
    assert "no impact within 5.0 s" in capsys.readouterr().out


def test_summary_lists_the_forecast(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--model", "free_fall", "--root", "plus", "--alpha0-deg", "5"]) == 0
    out = capsys.readouterr().out
    for label in (
        "Model",
        "Initial state",
        "Outcome",
        "Impact speed",
        "Apex",
        "Fall mode",
        "Attitude",
        "Integration",
    ):
        assert label in out
    assert "free_fall, plus root" in out
    assert "alpha0 5.0 deg" in out
    assert "impact at X = " in out
    assert "OM (oscillation)" in out


def test_help_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: tumble-forecast")
    for flag in ("--params", "--set", "--model", "--root", "--wake", "--json", "--csv", "--plot"):
        assert flag in out


def test_csv_trajectory_ends_on_the_ground(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "fall.csv"
    forecast = run_json(capsys, "--csv", str(path), "--set", "model.earth=flat")
    with path.open(newline="", encoding="utf-8") as stream:
        reader = csv.DictReader(stream)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        rows = [{key: float(value) for key, value in row.items()} for row in reader]
    assert len(rows) >= 3
    first, last = rows[0], rows[-1]
    assert (first["t_s"], first["x_m"], first["z_m"]) == (0.0, 0.0, 2000.0)
    assert first["alpha_deg"] == pytest.approx(85.0, abs=1e-9)
    assert last["z_m"] == pytest.approx(0.0, abs=GROUND_TOLERANCE_M)
    # the CSV keeps 12 significant digits: relative 1e-11
    assert last["x_m"] == pytest.approx(forecast["impact_x_m"], rel=1e-11)
    assert last["t_s"] == pytest.approx(forecast["fall_time_s"], rel=1e-11)
    assert last["vz_m_s"] < 0.0
    assert all(b["t_s"] > a["t_s"] for a, b in zip(rows, rows[1:], strict=False))


def test_a_3d_fall_s_csv_adds_its_world_columns(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """The round Earth: the planar columns (downrange along the azimuth, height above the
    origin's) and the fall in world ENU, ending at the JSON's impact (12 digits: 1e-11)."""
    path = tmp_path / "fall.csv"
    forecast = run_json(capsys, "--csv", str(path), "--x0-m", "3000", "--azimuth-deg", "30")
    with path.open(newline="", encoding="utf-8") as stream:
        reader = csv.DictReader(stream)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS + CSV_3D_COLUMNS
        rows = [{key: float(value) for key, value in row.items()} for row in reader]
    first, last = rows[0], rows[-1]
    assert (first["t_s"], first["x_m"], first["z_m"]) == pytest.approx((0.0, 3000.0, 2000.0))
    assert first["alpha_deg"] == pytest.approx(85.0, abs=1e-9)
    assert last["z_m"] == pytest.approx(0.0, abs=GROUND_TOLERANCE_M)
    for column in ("east", "north", "up"):
        assert last[f"{column}_m"] == pytest.approx(forecast[f"impact_{column}_m"], rel=1e-11)
    axis = [first["axis_east"], first["axis_north"], first["axis_up"]]
    assert math.hypot(*axis) == pytest.approx(1.0, abs=1e-11)


def test_csv_ground_follows_ground_altitude(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "fall.csv"
    run_json(capsys, "--csv", str(path), "--set", "ground_altitude_m=300")
    with path.open(newline="", encoding="utf-8") as stream:
        last = list(csv.DictReader(stream))[-1]
    assert float(last["z_m"]) == pytest.approx(300.0, abs=GROUND_TOLERANCE_M)


# -- errors, in-process -------------------------------------------------------------------


def _usage_error(capsys: pytest.CaptureFixture[str], args: list[str], *names: str) -> str:
    code = main(args)
    captured = capsys.readouterr()
    assert_usage_error(code, captured.err, captured.out, *names)
    return captured.err


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--speed-m-s", "inf"], ["--speed-m-s", "finite"]),
        (["--speed-m-s", "-1"], ["--speed-m-s", ">= 0"]),
        (["--speed-m-s", "20000"], ["--speed-m-s", "< 20000"]),
        (["--z0-m", "-inf"], ["--z0-m"]),
        (["--z0-m", "-10"], ["--z0-m", "below the ground"]),
        (["--gamma0-deg", "91"], ["--gamma0-deg"]),
        (["--alphadot0-deg-s", "1e999"], ["--alphadot0-deg-s"]),
        (["--x0-m", ""], ["--x0-m"]),
        (["--alpha0-deg"], ["--alpha0-deg"]),
        (["--root", "sideways"], ["--root"]),
        (["--wake", "on"], ["--wake"]),
        (["--bogus"], ["--bogus"]),
        (["--set", "vehicle.length_m=0"], ["vehicle.length_m"]),
        (["--set", "vehicle.radius_m=-2.7"], ["vehicle.radius_m"]),
        (["--set", "vehicle.mass_kg=.nan"], ["vehicle.mass_kg"]),
        (["--set", "vehicle.mass_kg=heavy"], ["vehicle.mass_kg"]),
        (["--set", "model.kind=warp"], ["model.kind"]),
        (["--set", "model.root=sideways"], ["model.root"]),
        (["--set", "vehicle.mass_kg"], ["--set"]),
        (["--set", "vehicle.mas_kg=1"], ["--set", "vehicle.mas_kg", "vehicle.mass_kg"]),
        (["--params", "/nonexistent/predictor.yaml"], ["--params", "/nonexistent/predictor.yaml"]),
        (["--set", "vehicle.aero_table=/nonexistent/aero.csv"], ["vehicle.aero_table"]),
        (["--csv", "/nonexistent/dir/fall.csv"], ["--csv"]),
    ],
)
def test_bad_values_exit_2_naming_the_flag(
    capsys: pytest.CaptureFixture[str], args: list[str], names: list[str]
) -> None:
    _usage_error(capsys, args, *names)


@pytest.mark.parametrize(
    ("text", "names"),
    [
        ("predictor:\n  ros__parameters:\n    vehicle: [1, 2\n", ["--params", "YAML"]),
        ("predictor:\n  ros__parameters:\n    vehicle:\n      mass_kg: -3\n", ["mass_kg"]),
        ("predictor:\n  ros__parameters:\n    vehicle:\n      mas_kg: 3\n", ["vehicle.mas_kg"]),
        ("other_node:\n  ros__parameters:\n    ground_altitude_m: 1.0\n", ["predictor"]),
        ("- 1\n- 2\n", ["--params", "mapping"]),
        ("predictor:\n  ros__parameters: [1, 2]\n", ["--params"]),
    ],
)
def test_malformed_params_file_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, text: str, names: list[str]
) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(text, encoding="utf-8")
    _usage_error(capsys, ["--params", str(path)], *names)


def test_params_file_not_utf8_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "params.yaml"
    path.write_bytes(b"\xff\xfe\x00predictor")
    _usage_error(capsys, ["--params", str(path)], "--params")


@pytest.mark.parametrize(
    "table",
    [
        "",  # empty file
        "angle,lift\n0,1\n",  # wrong columns
        "alpha_deg,cl,cd,cm\n0,0,1\n90,0,1,0\n",  # a short row
        "alpha_deg,cl,cd,cm\n0,0,1,0\n90,0,1,0\n",  # does not cover the circle
    ],
)
def test_bad_aero_table_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, table: str
) -> None:
    path = tmp_path / "aero.csv"
    path.write_text(table, encoding="utf-8")
    _usage_error(capsys, ["--set", f"vehicle.aero_table={path}"], "vehicle.aero_table")


def test_aero_table_file_is_used(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # A table of the analytic coefficients every 5 deg, closed at 360 deg, gives nearly
    # the analytic forecast: the splines miss most at the kinks of |sin alpha| (0, 180
    # deg), which moves this impact by a few mm; 0.5 m says the table was read and used.
    rows = ["alpha_deg,cl,cd,cm"]
    cl_alpha, cm_alpha, cd0, k = 0.0955, -1.5 / 50.5 * 0.0955, 0.05, 1.24
    for alpha_deg in range(0, 361, 5):
        a = math.radians(alpha_deg)
        cl = 0.5 * cl_alpha * math.sin(2 * a)
        s = abs(math.sin(a))
        cd = cd0 + k * cl * cl + 2 * math.pi * s / (4 + math.pi * s)
        rows.append(f"{alpha_deg},{cl!r},{cd!r},{0.5 * cm_alpha * math.sin(2 * a)!r}")
    path = tmp_path / "aero.csv"
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    analytic = run_json(capsys)
    tabulated = run_json(capsys, "--set", f"vehicle.aero_table={path}")
    assert tabulated["mode"] == analytic["mode"]
    assert tabulated["impact_x_m"] == pytest.approx(analytic["impact_x_m"], abs=0.5)
    assert tabulated["impact_x_m"] != analytic["impact_x_m"]


def test_json_safe_replaces_non_finite_numbers() -> None:
    value = {"a": math.nan, "b": [math.inf, 1.0, -math.inf], "c": "x", "d": None, "e": True}
    assert json_safe(value) == {"a": None, "b": [None, 1.0, None], "c": "x", "d": None, "e": True}
    json.dumps(json_safe(value), allow_nan=False)


def test_failed_integration_exits_1_and_says_why(capsys: pytest.CaptureFixture[str]) -> None:
    # The literal route at alpha0 = 0 meets C_M = 0 in eq. 10 at once: a failure of the
    # paper's equations, reported as such, not a usage error.
    args = ["--model", "free_fall", "--root", "plus", "--alpha0-deg", "0"]
    assert main(["--json", *args]) == 1
    forecast = json.loads(capsys.readouterr().out)
    assert forecast["status"] == "failed"
    assert forecast["impact"] is False
    assert "eq. 10" in forecast["reason"]
    assert main(args) == 1
    assert "forecast failed" in capsys.readouterr().out
