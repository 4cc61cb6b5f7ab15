"""The safety-area study: union, determinism across batching and Dask, checkpoint, outputs, CLI."""

from __future__ import annotations

import importlib.util
import json
import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely

from tumble_ros.cli.safety_area import main
from tumble_ros.forecast.ascent import AscentProfile, simulate_ascent
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.geojson import to_json, validate_rfc7946
from tumble_ros.parameters import default_parameters
from tumble_ros.study.safety_area import (
    CheckpointStore,
    GeoJsonOptions,
    SafetyAreaResult,
    SafetyAreaStudy,
    StudyError,
    along_across,
    ascent_azimuth,
    dask_client,
    run_study,
    safety_area_geojson,
    summarize,
    summary_markdown,
    termination_seed,
)
from tumble_ros.study.trajectory_io import Trajectory, read_trajectory, write_csv_trajectory

MEMBERS = 64
EVERY_S = 2.0
AZIMUTH_DEG = 60.0


@pytest.fixture(scope="module")
def trajectory_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Twelve seconds of the default vehicle's ascent at 10 Hz, pitching over at azimuth 60 deg."""
    # flat: a ground track exactly along the azimuth (the rotating Earth's Coriolis drift
    # turns it by a few hundredths of a degree)
    profile = AscentProfile.from_parameters(
        default_parameters(),
        pitch_kick_start_s=1.0,
        pitch_kick_deg=8.0,
        azimuth_deg=AZIMUTH_DEG,
        earth="flat",
    )
    ascent = simulate_ascent(profile, duration_s=12.0, rate_hz=10.0)
    return write_csv_trajectory(
        tmp_path_factory.mktemp("trajectory") / "ascent.csv",
        ascent.time_s,
        ascent.position_m,
        ascent.velocity_m_s,
        ascent.orientation_xyzw,
        ascent.angular_velocity_rad_s,
    )


@pytest.fixture(scope="module")
def trajectory(trajectory_csv: Path) -> Trajectory:
    return read_trajectory(trajectory_csv)


def _study(trajectory: Trajectory, **changes: Any) -> SafetyAreaStudy:
    parameters = default_parameters()
    # The intact vehicle: the study's own properties (union, edges, batching) want footprints
    # that grow with the ascent; 64 pieces of the breakup catalogue (fragments with up to
    # 100 m/s of breakup velocity) scatter more than the ascent moves in 12 s.
    parameters["ensemble.debris_catalogue"] = ""
    parameters.update(changes.pop("parameters", {}))
    return SafetyAreaStudy(
        trajectory,
        parameters,
        changes.pop("every_s", EVERY_S),
        changes.pop("ensemble_size", MEMBERS),
        **changes,
    )


@pytest.fixture(scope="module")
def reference(trajectory: Trajectory) -> SafetyAreaResult:
    """The study run in this process, in batches of 3 (7 termination times: 3 batches)."""
    return run_study(_study(trajectory), batch_size=3)


def assert_same_result(a: SafetyAreaResult, b: SafetyAreaResult) -> None:
    """Bit for bit: the per-time footprints (WKB), the impacts and the union's area."""
    assert [f.index for f in a.footprints] == [f.index for f in b.footprints]
    for x, y in zip(a.footprints, b.footprints, strict=True):
        assert (x.polygon is None) == (y.polygon is None)
        if x.polygon is not None:
            assert shapely.to_wkb(x.polygon) == shapely.to_wkb(y.polygon), x.t_s
        np.testing.assert_array_equal(x.impact_enu_m, y.impact_enu_m)
        np.testing.assert_array_equal(x.mode, y.mode)
        assert x.area_m2 == y.area_m2
    assert a.area_m2 == b.area_m2
    assert a.safety_area is not None and b.safety_area is not None
    assert a.safety_area.equals_exact(b.safety_area, tolerance=0.0)


# --------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------


def test_termination_grid_and_window(trajectory: Trajectory) -> None:
    study = _study(trajectory)
    assert [t.t_s for t in study.terminations] == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]
    assert [t.index for t in study.terminations] == list(range(7))
    # the grid stays put in a window: the times keep their index and seed
    window = _study(trajectory, start_s=3.0, end_s=9.5)
    assert [t.index for t in window.terminations] == [2, 3, 4]
    assert [t.seed for t in window.terminations] == [t.seed for t in study.terminations[2:5]]
    assert window.study_hash == study.study_hash
    with pytest.raises(StudyError, match="no termination time"):
        _study(trajectory, start_s=12.5)
    with pytest.raises(StudyError, match="every_s"):
        _study(trajectory, every_s=0.0)


def test_seeds_depend_on_base_seed_and_time_index_only() -> None:
    assert termination_seed(0, 5) == termination_seed(0, 5)
    seeds = {termination_seed(0, k) for k in range(100)}
    assert len(seeds) == 100
    assert termination_seed(1, 5) != termination_seed(0, 5)


def test_study_hash_tracks_what_the_footprints_depend_on(trajectory: Trajectory) -> None:
    base = _study(trajectory).study_hash
    assert _study(trajectory).study_hash == base
    assert _study(trajectory, every_s=1.0).study_hash != base
    assert _study(trajectory, ensemble_size=65).study_hash != base
    assert _study(trajectory, parameters={"ensemble.seed": 1}).study_hash != base
    assert _study(trajectory, parameters={"vehicle.cd0": 0.06}).study_hash != base
    # the size comes from ensemble_size, not from the parameter
    assert _study(trajectory, parameters={"ensemble.size": 1000}).study_hash == base


def test_union_covers_every_footprint(reference: SafetyAreaResult) -> None:
    area = reference.safety_area
    assert area is not None and area.is_valid
    polygons = [f.polygon for f in reference.footprints if f.polygon is not None]
    assert len(polygons) == len(reference.footprints)
    for footprint in reference.footprints:
        # GEOS nodes the union in floating point: an edge of it may pass 1e-12 m inside a
        # footprint's vertex, so "covers" holds to a micrometre, not exactly.
        assert area.buffer(1e-6).covers(footprint.polygon), footprint.t_s
    assert reference.area_m2 >= max(f.area_m2 for f in reference.footprints)
    assert reference.area_m2 <= sum(f.area_m2 for f in reference.footprints)
    assert reference.computed_batches == 3 and reference.reused_times == 0


def test_batch_size_does_not_change_the_result(trajectory, reference) -> None:
    for batch_size in (1, 7):
        assert_same_result(run_study(_study(trajectory), batch_size=batch_size), reference)


def test_summary_extents_match_the_area_bounds(reference: SafetyAreaResult) -> None:
    summary = summarize(reference)
    assert summary.azimuth_deg == pytest.approx(AZIMUTH_DEG, abs=1e-9)
    _, downrange = ascent_azimuth(reference.study.trajectory)
    assert reference.safety_area is not None
    along, across = along_across(shapely.get_coordinates(reference.safety_area), downrange)
    # the union's vertices are the footprints' (and crossings inside their hull): 1 mm
    assert summary.edge("downrange").distance_m == pytest.approx(along.max(), abs=1e-3)
    assert summary.edge("uprange").distance_m == pytest.approx(-along.min(), abs=1e-3)
    assert summary.edge("cross-range left").distance_m == pytest.approx(across.max(), abs=1e-3)
    assert summary.edge("cross-range right").distance_m == pytest.approx(-across.min(), abs=1e-3)
    assert summary.max_cross_range_m == pytest.approx(max(-across.min(), across.max()), abs=1e-3)
    # in the area's own rotated frame the bounds are the extents
    rotated = shapely.affinity.rotate(
        reference.safety_area,
        -math.atan2(downrange[1], downrange[0]),
        origin=(0, 0),
        use_radians=True,
    )
    min_x, min_y, max_x, max_y = rotated.bounds
    assert (max_x, -min_x) == pytest.approx(
        (summary.edge("downrange").distance_m, summary.edge("uprange").distance_m), abs=1e-3
    )
    assert (max_y, -min_y) == pytest.approx(
        (
            summary.edge("cross-range left").distance_m,
            summary.edge("cross-range right").distance_m,
        ),
        abs=1e-3,
    )
    # each edge is driven by the footprint that reaches it
    by_index = {f.index: f for f in reference.footprints}
    for edge in summary.edges:
        polygon = by_index[edge.index].polygon
        assert polygon is not None
        assert shapely.Point(edge.point_en_m).distance(polygon) < 1e-6
    assert summary.edge("downrange").t_s == reference.footprints[-1].t_s  # the highest, fastest
    assert summary.area_m2 == reference.area_m2
    table = summary_markdown(summary, reference)
    assert f"{summary.area_m2 / 1e6:.3f} km^2" in table
    assert f"t = {summary.edge('downrange').t_s:g} s" in table


def test_geojson_validates_and_holds_every_layer(reference: SafetyAreaResult) -> None:
    summary = summarize(reference)
    options = GeoJsonOptions(GeodeticOrigin(5.2394, -52.7685, 0.0), max_points=100)
    document = safety_area_geojson(reference, summary, options)
    validate_rfc7946(document)
    json.loads(to_json(document))  # no NaN anywhere
    kinds = [feature["properties"]["kind"] for feature in document["features"]]
    assert kinds[:3] == ["safety_area", "ascent", "iip_track"]
    assert kinds.count("footprint") == len(reference.footprints)
    area = document["features"][0]
    assert area["geometry"]["type"] in ("Polygon", "MultiPolygon")
    assert area["properties"]["area_m2"] == pytest.approx(reference.area_m2, abs=1e-3)
    assert area["properties"]["edges"]["downrange"]["t_s"] == summary.edge("downrange").t_s
    footprints = [f for f in document["features"] if f["properties"]["kind"] == "footprint"]
    for feature, footprint in zip(footprints, reference.footprints, strict=True):
        properties = feature["properties"]
        assert properties["t_s"] == footprint.t_s
        assert properties["area_m2"] == pytest.approx(footprint.area_m2, abs=1e-3)
        assert sum(properties["fall_modes"].values()) == int(np.count_nonzero(footprint.impacted))
        assert properties["iip"] is None or len(properties["iip"]) == 2
    points = [f for f in document["features"] if f["properties"]["kind"] == "impact_points"]
    assert sum(f["properties"]["count"] for f in points) == 100
    everything = safety_area_geojson(reference, summary, GeoJsonOptions(options.origin, 0.0, 10**6))
    landed = sum(int(np.count_nonzero(f.impacted)) for f in reference.footprints)
    assert (
        sum(
            f["properties"]["count"]
            for f in everything["features"]
            if f["properties"]["kind"] == "impact_points"
        )
        == landed
    )


# --------------------------------------------------------------------------------------------
# Checkpoint and resume
# --------------------------------------------------------------------------------------------


class InterruptError(Exception):
    pass


def _interrupt_after(batches: int):
    def on_batch(done: int) -> None:
        if done >= batches:
            raise InterruptError

    return on_batch


def test_resume_after_an_interruption_skips_the_finished_batches(
    tmp_path: Path, trajectory, reference
) -> None:
    study = _study(trajectory)
    with pytest.raises(InterruptError):
        run_study(study, batch_size=3, checkpoint_dir=tmp_path, on_batch=_interrupt_after(2))
    store = CheckpointStore(tmp_path, study.study_hash)
    assert len(store.files()) == 2
    resumed = run_study(study, batch_size=3, checkpoint_dir=tmp_path)
    assert resumed.computed_batches == 1
    assert resumed.reused_times == 6
    assert_same_result(resumed, reference)
    # a third run computes nothing, and --fresh everything
    again = run_study(study, batch_size=3, checkpoint_dir=tmp_path)
    assert (again.computed_batches, again.reused_times) == (0, 7)
    assert_same_result(again, reference)
    fresh = run_study(study, batch_size=3, checkpoint_dir=tmp_path, resume=False)
    assert (fresh.computed_batches, fresh.reused_times) == (3, 0)


def test_resume_with_another_batch_size_reuses_the_times_done(
    tmp_path: Path, trajectory, reference
) -> None:
    study = _study(trajectory)
    with pytest.raises(InterruptError):
        run_study(study, batch_size=2, checkpoint_dir=tmp_path, on_batch=_interrupt_after(2))
    resumed = run_study(study, batch_size=5, checkpoint_dir=tmp_path)
    assert resumed.reused_times == 4 and resumed.computed_batches == 1
    assert_same_result(resumed, reference)


def test_changed_study_or_damaged_file_is_not_reused(tmp_path: Path, trajectory) -> None:
    study = _study(trajectory, end_s=4.0)
    run_study(study, batch_size=3, checkpoint_dir=tmp_path)
    changed = run_study(
        _study(trajectory, end_s=4.0, parameters={"ensemble.seed": 7}),
        batch_size=3,
        checkpoint_dir=tmp_path,
    )
    assert (changed.computed_batches, changed.reused_times) == (1, 0)
    store = CheckpointStore(tmp_path, study.study_hash)
    (only,) = store.files()
    only.write_bytes(only.read_bytes()[:100])  # truncated, as by a crash of the disk
    rerun = run_study(study, batch_size=3, checkpoint_dir=tmp_path)
    assert rerun.computed_batches == 1 and rerun.reused_times == 0


def test_checkpoint_files_hold_arrays_only(tmp_path: Path, trajectory) -> None:
    study = _study(trajectory, end_s=2.0)
    run_study(study, batch_size=8, checkpoint_dir=tmp_path)
    (path,) = CheckpointStore(tmp_path, study.study_hash).files()
    with np.load(path, allow_pickle=False) as archive:
        assert archive["impact_enu_m"].shape == (2, MEMBERS, 3)
        assert str(archive["study_hash"]) == study.study_hash
        offsets = archive["wkb_offsets"]
        polygon = shapely.from_wkb(archive["wkb"][offsets[0] : offsets[1]].tobytes())
        assert polygon.area == archive["area_m2"][0]
    assert json.loads((path.parent / "study.json").read_text())["study_hash"] == study.study_hash


# --------------------------------------------------------------------------------------------
# Dask
# --------------------------------------------------------------------------------------------


def _require_distributed() -> None:
    # In CI a missing Dask is a failure; elsewhere the pure tests still run without it.
    if os.environ.get("CI", "").lower() not in {"1", "true", "yes"}:
        if importlib.util.find_spec("distributed") is None:
            pytest.skip("dask.distributed is not installed")


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    """A local cluster of 2 worker processes, closed at the end whatever happened."""
    _require_distributed()
    with dask_client(workers=2) as dask:
        yield dask


@pytest.mark.slow
def test_dask_gives_the_same_result_as_in_process(client, trajectory, reference) -> None:
    assert len(client.scheduler_info()["workers"]) == 2
    for batch_size in (1, 3):
        on_dask = run_study(_study(trajectory), batch_size=batch_size, client=client)
        assert on_dask.computed_batches == math.ceil(7 / batch_size)
        assert_same_result(on_dask, reference)


@pytest.mark.slow
def test_dask_resumes_after_a_lost_batch(client, tmp_path: Path, trajectory, reference) -> None:
    study = _study(trajectory)
    first = run_study(study, batch_size=2, client=client, checkpoint_dir=tmp_path)
    assert first.computed_batches == 4
    store = CheckpointStore(tmp_path, study.study_hash)
    files = store.files()
    assert len(files) == 4
    files[1].unlink()
    resumed = run_study(study, batch_size=2, client=client, checkpoint_dir=tmp_path)
    assert (resumed.computed_batches, resumed.reused_times) == (1, 5)
    assert_same_result(resumed, reference)


@pytest.mark.slow
def test_dask_workers_run_numba_on_one_thread(client) -> None:
    def threads() -> tuple[str | None, int]:
        import numba

        from tumble_ros.study.batch import _limit_numba_threads

        _limit_numba_threads(1)
        return os.environ.get("NUMBA_NUM_THREADS"), numba.get_num_threads()

    assert set(client.run(threads).values()) == {("1", 1)}


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


def test_cli_writes_the_outputs(tmp_path: Path, trajectory_csv: Path, capsys) -> None:
    out = tmp_path / "out"
    status = main(
        [
            str(trajectory_csv),
            "--every",
            "4",
            "--ensemble",
            "32",
            "--no-dask",
            "--quiet",
            "--max-points",
            "50",
            "--out",
            str(out),
        ]
    )
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert "| safety area |" in captured.out
    for name in ("safety_area.geojson", "summary.md", "footprints.csv"):
        assert (out / name).is_file()
    if importlib.util.find_spec("matplotlib") is not None:
        assert (out / "safety_area.png").stat().st_size > 0
    document = json.loads((out / "safety_area.geojson").read_text())
    validate_rfc7946(document)
    assert len((out / "footprints.csv").read_text().splitlines()) == 1 + 4  # t = 0, 4, 8, 12
    assert list((out / "checkpoint").glob("*/batch_*.npz"))
    # run again: everything from the checkpoint, same area
    assert main([str(trajectory_csv), "--every", "4", "--ensemble", "32", "--no-dask",
                 "--quiet", "--no-plot", "--out", str(out)]) == 0  # fmt: skip
    assert "4 times from the checkpoint" in capsys.readouterr().out
    assert (
        json.loads((out / "safety_area.geojson").read_text())["features"][0]
        == (document["features"][0])
    )


def test_cli_checks_the_limits_against_the_safety_area(
    tmp_path: Path, trajectory_csv, capsys
) -> None:
    """--limits: each area's status against the union, in the table and the GeoJSON; the
    synthetic corridor holds the first 12 s of the ascent's area, the town is clear of it."""
    out = tmp_path / "limits"
    argv = [str(trajectory_csv), "--every", "6", "--ensemble", "16", "--no-dask", "--quiet"]
    argv += ["--no-plot", "--out", str(out), "--limits", "synthetic_limits.geojson"]
    argv += ["--set", "ensemble.debris_catalogue="]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| synthetic_town | keep_out | no |" in printed
    area = json.loads((out / "safety_area.geojson").read_text())["features"][0]["properties"]
    entries = {entry["name"]: entry for entry in area["limits"]}
    assert entries["synthetic_flight_corridor"]["footprint_intersects"] is True
    assert not entries["synthetic_town"]["violated"] and entries["synthetic_town"]["margin_m"] > 0
    assert area["earth"] == "round"


def _refusal(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tumble-safety-area: error: ")
    return err


def test_cli_refuses_bad_trajectories_on_one_line(tmp_path: Path, trajectory_csv, capsys) -> None:
    lines = trajectory_csv.read_text().splitlines()
    gap = tmp_path / "gap.csv"
    gap.write_text("\n".join(lines[:30] + lines[40:]) + "\n")
    assert "gap of 1.1 s before line 31 (data row 30)" in _refusal(capsys, [str(gap), "--no-dask"])
    nan = tmp_path / "nan.csv"
    cells = lines[5].split(",")
    cells[3] = "nan"
    nan.write_text("\n".join([*lines[:5], ",".join(cells), *lines[6:]]) + "\n")
    assert "line 6 (data row 5) has a value that is not a finite number (z = nan)" in _refusal(
        capsys, [str(nan), "--no-dask"]
    )
    unsorted = tmp_path / "unsorted.csv"
    unsorted.write_text("\n".join([lines[0], lines[1], lines[3], lines[2], *lines[4:]]) + "\n")
    assert "not increasing at line 4 (data row 3)" in _refusal(capsys, [str(unsorted), "--no-dask"])
    empty = tmp_path / "empty.csv"
    empty.write_text(lines[0] + "\n")
    assert "empty trajectory" in _refusal(capsys, [str(empty), "--no-dask"])
    other = tmp_path / "ascent.json"
    other.write_text("{}")
    assert "unknown trajectory file type '.json'" in _refusal(capsys, [str(other), "--no-dask"])


def test_cli_refuses_bad_flags_on_one_line(tmp_path: Path, trajectory_csv, capsys) -> None:
    path = str(trajectory_csv)
    assert "--every" in _refusal(capsys, [path, "--every", "0"])
    assert "--set" in _refusal(capsys, [path, "--set", "vehicle.mas_kg=1"])
    assert "not allowed with" in _refusal(capsys, [path, "--no-dask", "--workers", "2"])
    assert "no termination time" in _refusal(capsys, [path, "--no-dask", "--start", "20"])


@pytest.mark.slow
def test_cli_on_an_existing_scheduler_matches_no_dask(
    client, tmp_path: Path, trajectory_csv: Path, capsys
) -> None:
    common = [str(trajectory_csv), "--every", "3", "--ensemble", "32", "--quiet", "--no-plot"]
    assert main([*common, "--no-dask", "--out", str(tmp_path / "here")]) == 0
    address = client.scheduler.address
    assert (
        main(
            [*common, "--scheduler", address, "--batch-size", "2", "--out", str(tmp_path / "dask")]
        )
        == 0
    )
    capsys.readouterr()
    here = json.loads((tmp_path / "here" / "safety_area.geojson").read_text())
    there = json.loads((tmp_path / "dask" / "safety_area.geojson").read_text())
    assert here["features"] == there["features"]


def test_cli_interrupted_keeps_the_batches_and_says_so(
    tmp_path: Path, trajectory_csv: Path, capsys, monkeypatch
) -> None:
    import tumble_ros.study.safety_area as study_module

    real_run_study = study_module.run_study

    def interrupted(*args: Any, **kwargs: Any) -> SafetyAreaResult:
        def stop(done: int) -> None:
            if done == 2:
                raise KeyboardInterrupt

        return real_run_study(*args, **kwargs, on_batch=stop)

    monkeypatch.setattr(study_module, "run_study", interrupted)
    out = tmp_path / "out"
    argv = [str(trajectory_csv), "--every", "2", "--ensemble", "16", "--no-dask", "--batch-size",
            "2", "--out", str(out)]  # fmt: skip
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "interrupted after 2 of 4 batches" in err and "run the same command again" in err
    assert len(list((out / "checkpoint").glob("*/batch_*.npz"))) == 2
    monkeypatch.setattr(study_module, "run_study", real_run_study)
    assert main([*argv, "--quiet", "--no-plot"]) == 0
    assert "2 batches computed" in capsys.readouterr().out


def test_progress_without_tqdm_prints_lines(monkeypatch) -> None:
    import io
    import sys

    from tumble_ros.cli.safety_area import Progress

    monkeypatch.setitem(sys.modules, "tqdm", None)
    stream = io.StringIO()
    progress = Progress(quiet=False, stream=stream)
    for done in range(21):
        progress(done, 20)
    progress.close()
    lines = stream.getvalue().splitlines()
    assert lines[0].endswith("batches 0/20") and lines[-1].endswith("batches 20/20")
    assert len(lines) == 11  # every tenth of the study in a log
    quiet = io.StringIO()
    Progress(quiet=True, stream=quiet)(1, 2)
    assert quiet.getvalue() == ""
