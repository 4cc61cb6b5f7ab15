"""``tumble-sweep``: rows equal single ``tumble-forecast`` runs, the CSV and markdown tables,
the plot, and one-line errors for a bad key or value.

Most cases call ``main()`` in-process; two run the module as a process (``python -m``, and
what it imports).
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from tumble_ros.cli import forecast as forecast_cli
from tumble_ros.cli.sweep import column_groups, main
from tumble_ros.report.sweep_tables import CSV_FIELDS, MARKDOWN_FIELDS, ColumnGroup

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _environment() -> dict[str, str]:
    # The session's one copy of the package (test/package_copy.py: never a stale install).
    return dict(os.environ)


def single_forecast(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, Any]:
    """``tumble-forecast --json ARGS`` in-process: its one JSON object."""
    assert forecast_cli.main(["--json", *args]) == 0
    result = json.loads(capsys.readouterr().out)
    assert isinstance(result, dict)
    return result


def group_flags(group: ColumnGroup) -> list[str]:
    return ["--model", group.model] + (["--root", group.root] if group.root else [])


def read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="", encoding="utf-8") as stream:
        reader = csv.DictReader(stream)
        rows = list(reader)
        return list(reader.fieldnames or ()), rows


def sweep_csv(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, *args: str
) -> tuple[list[str], list[dict[str, str]], str]:
    """Run a sweep with --csv: (CSV header, CSV rows, markdown on stdout)."""
    path = tmp_path / "sweep.csv"
    assert main([*args, "--csv", str(path)]) == 0
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    header, rows = read_csv(path)
    return header, rows, captured.out


def assert_usage_error(code: int, stderr: str, stdout: str, *names: str) -> None:
    assert code == 2
    assert "Traceback" not in stderr
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("tumble-sweep: error: ")
    for name in names:
        assert name in lines[0], lines[0]
    assert stdout == ""


# -- rows equal single forecasts ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "values", "base", "flag_for"),
    [
        # a parameter key, swept around the second base configuration
        (
            "vehicle.mass_kg",
            ("390000", "1.5e6"),
            ["--alpha0-deg", "5"],
            lambda v: ["--set", f"vehicle.mass_kg={v}"],
        ),
        # an initial-state key, with a parameter changed in the base
        (
            "alpha0-deg",
            ("5", "85"),
            ["--set", "vehicle.cd0=0.1"],
            lambda v: ["--alpha0-deg", v],
        ),
    ],
    ids=["parameter", "initial-state"],
)
def test_rows_equal_single_tumble_forecast_runs(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    key: str,
    values: tuple[str, ...],
    base: list[str],
    flag_for: Any,
) -> None:
    groups = (ColumnGroup("exact"), ColumnGroup("free_fall", "minus"))
    header, rows, _ = sweep_csv(
        capsys,
        tmp_path,
        "--param",
        key,
        "--values",
        ",".join(values),
        "--model",
        "exact",
        "--model",
        "free_fall",
        "--root",
        "minus",
        *base,
    )
    assert header[0] == key
    assert [float(row[key]) for row in rows] == [float(v) for v in values]
    for value, row in zip(values, rows, strict=True):
        for group in groups:
            single = single_forecast(capsys, *base, *group_flags(group), *flag_for(value))
            assert single["impact"], (value, group)
            # exactly: the CSV writes the shortest repr of each float, as json does
            assert float(row[f"{group.label}.impact_x_m"]) == single["impact_x_m"]
            assert float(row[f"{group.label}.fall_time_s"]) == single["fall_time_s"]
            assert row[f"{group.label}.mode"] == single["mode"]
            assert row[f"{group.label}.status"] == single["status"] == "impact"


def test_json_cells_are_tumble_forecast_json_objects(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--param", "gamma0-deg", "--values", "45", "--model", "free_fall"]) == 0
    markdown = capsys.readouterr().out
    assert main(["--param", "gamma0-deg", "--values", "45", "--model", "free_fall", "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and out != markdown
    sweep = json.loads(out)
    assert sweep["key"] == "gamma0-deg"
    assert sweep["groups"] == [
        {"label": "free_fall/physical", "model": "free_fall", "root": "physical"}
    ]
    (row,) = sweep["rows"]
    assert row["value"] == 45.0
    single = single_forecast(capsys, "--model", "free_fall", "--gamma0-deg", "45")
    assert row["forecasts"]["free_fall/physical"] == single  # every field, steps included


# -- tables ---------------------------------------------------------------------------------


def test_csv_has_the_expected_columns_and_one_row_per_value(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    header, rows, markdown = sweep_csv(
        capsys, tmp_path, "--param", "vehicle.cd0", "--values", "0.05,0.5,2"
    )
    groups = ("exact", "free_fall/physical")  # the default groups
    assert header == ["vehicle.cd0"] + [f"{g}.{f}" for g in groups for f in CSV_FIELDS]
    assert [row["vehicle.cd0"] for row in rows] == ["0.05", "0.5", "2.0"]
    for row in rows:
        for group in groups:
            assert row[f"{group}.status"] == "impact"
            assert row[f"{group}.mode"] in {"RM", "OM"}
            assert row[f"{group}.reason"] == ""
            low, high = float(row[f"{group}.alpha_min_deg"]), float(row[f"{group}.alpha_max_deg"])
            assert low == pytest.approx(85.0, abs=1e-9)  # the release angle (base state)
            assert high > low
            for field in ("apex_z_m", "impact_x_m", "fall_time_s"):
                assert float(row[f"{group}.{field}"]) > 0.0
    # more drag, shorter range: the ordering the parameter must produce in either model
    for group in groups:
        ranges = [float(row[f"{group}.impact_x_m"]) for row in rows]
        assert ranges == sorted(ranges, reverse=True)
    # the markdown on stdout: header, rule, one line per value, every group's columns
    lines = markdown.splitlines()
    assert len(lines) == 2 + len(rows)
    cells = [cell.strip() for cell in lines[0].strip("|").split("|")]
    assert cells == ["vehicle.cd0"] + [f"{g} {f}" for g in groups for f in MARKDOWN_FIELDS]
    assert set(lines[1]) <= {"|", "-", ":", " "}


def test_failed_and_no_impact_cells_say_why(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    # alpha0 = 0 is a zero of C_M: the literal route's eq. 10 is 0/0 at release
    header, rows, markdown = sweep_csv(
        capsys,
        tmp_path,
        "--param",
        "alpha0-deg",
        "--values",
        "0,5",
        "--model",
        "free_fall",
        "--root",
        "plus",
        "--root",
        "physical",
    )
    assert header[1].startswith("free_fall/plus.")
    failed, landed = rows
    assert failed["free_fall/plus.status"] == "failed"
    assert "0/0" in failed["free_fall/plus.reason"]
    assert failed["free_fall/plus.impact_x_m"] == failed["free_fall/plus.fall_time_s"] == ""
    assert failed["free_fall/physical.status"] == "impact"  # the regular route has no 0/0
    assert landed["free_fall/plus.status"] == "impact"
    first_row = markdown.splitlines()[2]
    assert "failed at t = 0.00 s" in first_row and "0/0" in first_row

    assert main(["--param", "z0-m", "--values", "2000", "--set", "model.max_fall_time_s=5"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[2].count("no impact within 5 s") == 2  # both default groups


@pytest.mark.parametrize(
    ("models", "roots", "labels"),
    [
        (None, None, ["exact", "free_fall/physical"]),
        (["free_fall"], ["plus", "minus"], ["free_fall/plus", "free_fall/minus"]),
        (None, ["plus"], ["exact", "free_fall/plus"]),
        (["exact", "exact"], ["plus", "minus"], ["exact"]),
        (
            ["exact", "free_fall"],
            ["physical", "plus", "minus", "plus"],
            ["exact", "free_fall/physical", "free_fall/plus", "free_fall/minus"],
        ),
    ],
)
def test_column_groups_are_the_model_root_combinations(
    models: list[str] | None, roots: list[str] | None, labels: list[str]
) -> None:
    assert [g.label for g in column_groups(models, roots)] == labels


def test_negative_values_follow_values_directly(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--param", "alphadot0-deg-s", "--values", "-5,5", "--model", "exact"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split("|")[1].strip() for line in lines[2:]] == ["-5", "5"]


def test_swept_base_flags_and_idle_roots_warn_on_stderr_only(
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = ["--param", "alpha0-deg", "--values", "5", "--alpha0-deg", "10", "--model", "exact"]
    assert main([*args, "--root", "plus"]) == 0
    captured = capsys.readouterr()
    warnings = captured.err.splitlines()
    assert len(warnings) == 2 and all(w.startswith("tumble-sweep: warning: ") for w in warnings)
    assert "--alpha0-deg is replaced" in warnings[0] and "--root" in warnings[1]
    assert captured.out.splitlines()[2].split("|")[1].strip() == "5"  # the swept value won
    assert main(["--param", "vehicle.cd0", "--values", "0.1", "--set", "vehicle.cd0=0.2"]) == 0
    assert "--set vehicle.cd0=... is replaced" in capsys.readouterr().err


# -- plot -----------------------------------------------------------------------------------


def test_plot_writes_a_png(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    plot = tmp_path / "sweep.png"
    args = ["--param", "vehicle.mass_kg", "--values", "1e4,1e5,780000", "--plot", str(plot)]
    assert main([*args, "--model", "free_fall", "--root", "plus", "--root", "minus"]) == 0
    assert capsys.readouterr().out.count("\n") == 2 + 3
    data = plot.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert len(data) > 20_000  # two panels with curves, text and a legend, not an empty canvas


def test_plot_to_a_missing_directory_exits_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = main(["--param", "z0-m", "--values", "1000", "--plot", str(tmp_path / "no" / "x.png")])
    captured = capsys.readouterr()
    assert_usage_error(code, captured.err, captured.out, "--plot", "does not exist")


# -- errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--param", "vehicle.mas_kg", "--values", "1"], ["--param", "vehicle.mas_kg", "mass_kg"]),
        (["--param", "alpha0", "--values", "1"], ["--param", "'alpha0'"]),
        (["--param", "ensemble.size", "--values", "1"], ["--param", "ensemble.size"]),
        (["--param", "model.kind", "--values", "1"], ["--param", "model.kind", "--model"]),
        (["--param", "vehicle.cd0", "--values", "0.1,abc"], ["--values", "value 2", "'abc'"]),
        (["--param", "vehicle.cd0", "--values", "nan"], ["--values", "'nan'", "finite"]),
        (["--param", "alpha0-deg", "--values", "inf"], ["--values", "'inf'", "finite"]),
        (["--param", "vehicle.cd0", "--values", "0.1,,2"], ["--values", "value 2", "empty"]),
        (["--param", "vehicle.mass_kg", "--values", "1e5,-1"], ["vehicle.mass_kg", "> 0"]),
        (["--param", "vehicle.k_induced", "--values", "200"], ["vehicle.k_induced", "'200'"]),
        (["--param", "gamma0-deg", "--values", "30,95"], ["gamma0-deg", "'95'", "<= 90"]),
        (["--param", "speed-m-s", "--values", "-1"], ["speed-m-s", "'-1'", ">= 0"]),
        (["--param", "z0-m", "--values", "100,-10"], ["z0-m", "value 2", "below the ground"]),
        (["--param", "z0-m"], ["--values"]),
        (["--values", "1"], ["--param"]),
        (["--param", "z0-m", "--values", "1", "--root", "sideways"], ["--root", "sideways"]),
        (["--param", "z0-m", "--values", "1", "--set", "vehicle.cd0=-1"], ["vehicle.cd0"]),
    ],
)
def test_bad_key_or_values_exit_2_with_one_line(
    capsys: pytest.CaptureFixture[str], args: list[str], names: list[str]
) -> None:
    code = main(args)
    captured = capsys.readouterr()
    assert_usage_error(code, captured.err, captured.out, *names)


# -- the command as a process ---------------------------------------------------------------


def test_module_runs_and_bad_values_exit_2_with_one_line() -> None:
    command = [sys.executable, "-m", "tumble_ros.cli.sweep", "--param", "vehicle.cd0"]
    ok = subprocess.run(
        [*command, "--values", "0.05", "--model", "exact"],
        capture_output=True,
        text=True,
        env=_environment(),
        timeout=300,
        check=False,
    )
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.count("\n") == 3 and ok.stdout.startswith("| vehicle.cd0 |")
    bad = subprocess.run(
        [*command, "--values", "0.05,nan"],
        capture_output=True,
        text=True,
        env=_environment(),
        timeout=300,
        check=False,
    )
    assert_usage_error(bad.returncode, bad.stderr, bad.stdout, "--values", "'nan'")


IMPORT_PROBE = textwrap.dedent(
    """
    import json, sys
    import tumble_ros.cli.sweep as sweep

    assert sweep.main(["--param", "z0-m", "--values", "1000", "--model", "exact"]) == 0
    names = sorted(sys.modules)
    print(json.dumps({
        "ros": [n for n in names if n.startswith("rclpy") or n.endswith("_msgs")],
        "matplotlib": any(n.split(".")[0] == "matplotlib" for n in names),
    }))
    """
)


def test_sweep_without_plot_loads_no_ros_and_no_matplotlib() -> None:
    result = subprocess.run(
        [sys.executable, "-c", IMPORT_PROBE],
        capture_output=True,
        text=True,
        env=_environment(),
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report == {"ros": [], "matplotlib": False}
