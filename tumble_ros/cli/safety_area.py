"""``tumble-safety-area``: the safety area around a launch trajectory, the paper's question.

For each termination time along the ascent in TRAJECTORY (a rosbag2 bag with vehicle/pose and
vehicle/twist, or a CSV table ``t, x, y, z, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz``), every
``--every`` seconds, the debris ensemble footprint is forecast with the node's physics and
dispersions (parameters: the packaged defaults, ``--params FILE``, ``--set KEY=VALUE``); the safety
area is their union (:mod:`tumble_ros.study.safety_area`). Written into ``--out``:

- ``safety_area.geojson``: the area, the ascent, the IIP track, every footprint (termination
  time, area, fall modes, IIP) and impact points (at most ``--max-points``), RFC 7946 WGS-84;
- ``safety_area.png``: map of the ground track, the area and the footprints coloured by
  termination time (needs matplotlib; ``--no-plot`` to skip);
- ``summary.md``: the summary table, also printed: area, azimuth, the downrange, uprange and
  cross-range extents and the termination time that drives each;
- ``footprints.csv``: one row per termination time;

and with ``--map FILE.html`` one self-contained HTML map of the study that works offline.

The batches run on a local Dask cluster of ``--workers`` processes by default, on an existing one
with ``--scheduler ADDRESS``, or here with ``--no-dask``: the results are the same bit for bit.
Each finished batch is saved under ``--checkpoint`` (default ``OUT/checkpoint``); a study run again
resumes from them (``--fresh`` starts over).

Exit status: 0 done; 2 for a bad flag, value, parameter or trajectory (one line on stderr naming
it: a gap, a NaN row, unsorted times, an unknown file type, an empty trajectory); 130 when
interrupted (the batches done are kept); 1 for an internal error. No ROS imports.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from tumble_ros.cli.bag_common import run_main
from tumble_ros.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    ArgumentParser,
    UsageError,
    ensemble_size,
    finite_float,
    one_line,
    parameters_from_flags,
    positive_int,
    whole_number,
)
from tumble_ros.cli.map_output import add_map_arguments, check_map_flags, write_map
from tumble_ros.parameters import ParameterValue, number

PROG = "tumble-safety-area"
DEFAULT_OUT = "results/safety_area"
DEFAULT_EVERY_S = 0.5
DEFAULT_BATCH_SIZE = 8
DEFAULT_MAX_POINTS = 20000


def build_parser() -> ArgumentParser:
    """The command line of ``tumble-safety-area``."""
    parser = ArgumentParser(
        prog=PROG,
        description=(
            "The safety area around a launch trajectory: the union of the debris footprints of "
            "every termination time along the ascent (the predictor node's physics)."
        ),
        epilog=(
            "Exit status: 0 done, 2 bad flag, value, parameter or trajectory, 130 interrupted "
            "(finished batches are kept; run again to resume)."
        ),
    )
    parser.add_argument(
        "trajectory",
        metavar="TRAJECTORY",
        help="rosbag2 bag (directory, .mcap or .db3) with vehicle/pose and vehicle/twist (or "
        "vehicle/odom, or vehicle/fix, vehicle/fix_velocity and vehicle/imu), or a "
        "CSV with the header t, x, y, z, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz (ENU, SI units, "
        "world-frame angular velocity)",
    )
    study = parser.add_argument_group("study")
    study.add_argument(
        "--every",
        type=finite_float(0.0, exclusive_minimum=True, unit="s"),
        default=DEFAULT_EVERY_S,
        metavar="S",
        help="spacing of the termination times (default: %(default)g)",
    )
    study.add_argument(
        "--start",
        type=finite_float(0.0, unit="s"),
        default=0.0,
        metavar="S",
        help="first termination time, s after the first sample (default: 0)",
    )
    study.add_argument(
        "--end",
        type=finite_float(0.0, unit="s"),
        metavar="S",
        help="last termination time, s after the first sample (default: the last sample)",
    )
    study.add_argument(
        "--ensemble",
        type=_ensemble_size,
        metavar="N",
        help="members per termination time (default: the parameter ensemble.size)",
    )
    study.add_argument(
        "--params",
        metavar="FILE",
        help="ROS 2 parameter file (predictor: ros__parameters: layout)",
    )
    study.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        dest="assignments",
        help="override one parameter by its dotted name (repeatable)",
    )
    study.add_argument(
        "--limits",
        metavar="FILE",
        help="GeoJSON of keep-out areas and corridors (limits.geojson): each area's status "
        "against the safety area, in the table, the GeoJSON and the map",
    )
    study.add_argument("--pose-topic", default="vehicle/pose", help="(default: %(default)s)")
    study.add_argument("--twist-topic", default="vehicle/twist", help="(default: %(default)s)")
    study.add_argument(
        "--state",
        choices=("auto", "pose_twist", "odometry", "gnss"),
        default="auto",
        help="the bag's state topics: pose and twist, vehicle/odom, or vehicle/fix + "
        "fix_velocity + imu; auto: by the topics present (default: %(default)s)",
    )

    compute = parser.add_argument_group("computation")
    where = compute.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=positive_int,
        metavar="N",
        help="processes of the local Dask cluster, 1 thread each (default: the cores)",
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="use the Dask scheduler at ADDRESS (tcp://...)"
    )
    where.add_argument("--no-dask", action="store_true", help="run the batches in this process")
    compute.add_argument(
        "--batch-size",
        type=positive_int,
        default=DEFAULT_BATCH_SIZE,
        metavar="K",
        help="termination times per batch (default: %(default)s)",
    )
    compute.add_argument(
        "--checkpoint",
        metavar="DIR",
        help="where finished batches are saved (default: OUT/checkpoint)",
    )
    resume = compute.add_mutually_exclusive_group()
    resume.add_argument(
        "--resume",
        dest="resume",
        action="store_true",
        default=True,
        help="reuse the batches of the same study already saved (the default)",
    )
    resume.add_argument(
        "--fresh",
        dest="resume",
        action="store_false",
        help="delete this study's saved batches and compute everything",
    )
    compute.add_argument("--quiet", action="store_true", help="no progress bar")

    output = parser.add_argument_group("output")
    output.add_argument(
        "--out", default=DEFAULT_OUT, metavar="DIR", help="output directory (default: %(default)s)"
    )
    output.add_argument(
        "--max-points",
        type=_count,
        default=DEFAULT_MAX_POINTS,
        metavar="N",
        help="impact points kept in the GeoJSON, in all (default: %(default)s)",
    )
    output.add_argument("--no-plot", action="store_true", help="do not draw safety_area.png")
    add_map_arguments(
        output,
        "the safety area, each termination time's footprint, the IIP track, the ascent's ground "
        "track and the impact points kept in the GeoJSON",
    )
    return parser


def _count(text: str) -> int:
    value = whole_number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (got {value})")
    return value


def _ensemble_size(text: str) -> int:
    """``--ensemble``: within the range of ensemble.size; a negative size is refused as a count."""
    _count(text)  # "must be >= 0 (got -3)" rather than the range
    return ensemble_size(text)


def _check_physics(params: dict[str, ParameterValue]) -> list[str]:
    """Build the model and dispersions once here, so a bad value fails before any batch."""
    from tumble_ros.forecast.dispersions import Dispersions
    from tumble_ros.forecast.release_fall import check_world_model
    from tumble_ros.physics import FallModel

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            check_world_model(FallModel.from_parameters(params))
            Dispersions.from_parameters(params)
        except (ValueError, OSError) as exc:
            raise UsageError(one_line(exc)) from None
    return [one_line(w.message) for w in caught]


class Progress:
    """Batches done: a tqdm bar when tqdm is installed, else a line on stderr."""

    def __init__(self, quiet: bool, stream: TextIO = sys.stderr) -> None:
        self.quiet = quiet
        self.stream = stream
        self.done = 0
        self.total = 0
        self._bar: Any = None
        self._shown = -1

    def __call__(self, done: int, total: int) -> None:
        self.done, self.total = done, total
        if self.quiet or total == 0:
            return
        if self._bar is None and self._shown < 0:
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self._bar = tqdm(total=total, unit="batch", desc=PROG, file=self.stream)
        if self._bar is not None:
            self._bar.update(done - self._bar.n)
            return
        # Without tqdm: every batch on a terminal, every tenth of the study in a log.
        step = 1 if self.stream.isatty() else max(1, math.ceil(total / 10))
        if done == total or done - max(self._shown, 0) >= step or self._shown < 0:
            end = "\r" if self.stream.isatty() and done < total else "\n"
            print(f"{PROG}: batches {done}/{total}", end=end, file=self.stream, flush=True)
            self._shown = done

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _dask_client(stack: contextlib.ExitStack, args: argparse.Namespace) -> Any:
    """Enter a Dask client (local cluster or ``--scheduler``) that ``stack`` closes."""
    from tumble_ros.study.safety_area import dask_client

    try:
        return stack.enter_context(dask_client(args.workers, args.scheduler))
    except ModuleNotFoundError as exc:
        raise UsageError(
            f"Dask needs {exc.name} (pip install 'dask[distributed]'), or use --no-dask"
        ) from None
    except OSError as exc:  # distributed's connection timeouts are OSErrors too
        where = f"the scheduler at {args.scheduler}" if args.scheduler else "a local cluster"
        raise UsageError(f"cannot start or reach {where}: {one_line(exc)}") from None


def _prepare_out(path: Path, flag: str) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{flag}: cannot create {path}: {exc.strerror or exc}") from None
    if not path.is_dir():
        raise UsageError(f"{flag}: {path} is not a directory")
    return path


def _write(path: Path, text: str) -> None:
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None


def _write_map(
    args: argparse.Namespace,
    document: dict[str, Any],
    summary: Any,
    limits: Any = None,
    statuses: Sequence[dict[str, Any]] = (),
) -> Path:
    """``--map``: the offline HTML map of the study, drawn from its GeoJSON, with the limit
    areas coloured by their state against the safety area."""
    from dataclasses import replace

    from tumble_ros.cli.forecast_maps import limits_document
    from tumble_ros.report.map_page import safety_area_content

    title = (
        f"Safety area of {Path(args.trajectory).name}: {summary.area_m2 / 1e6:.1f} km\u00b2, "
        f"{summary.times} termination times"
    )
    content = safety_area_content(document, title=title)
    if limits is not None:
        content = replace(
            content,
            limits=limits_document(limits),
            limit_states={
                str(s["name"]): "violation" if s["violated"] else "clear" for s in statuses
            },
        )
    return write_map(args.map, content, args.tiles)


def _limits_of_the_area(
    params: dict[str, ParameterValue], result: Any, model: Any, origin: Any
) -> tuple[Any, list[dict[str, Any]]]:
    """The limits (None without any) and each area's status against the safety area."""
    from tumble_ros.cli.forecast_maps import ground_keywords
    from tumble_ros.forecast.area_features import AreaFileError
    from tumble_ros.forecast.limits import evaluate_limits, limits_from_parameters

    try:
        limits = limits_from_parameters(params)
    except AreaFileError as exc:
        raise UsageError(one_line(exc)) from None
    statuses = evaluate_limits(
        limits, origin, footprint_enu=result.safety_area, **ground_keywords(model)
    )
    return limits, [status.as_dict() for status in statuses]


def _describe_limits(statuses: Sequence[dict[str, Any]]) -> str:
    lines = ["", "| limit | kind | violated | margin (m) |", "| --- | --- | --- | ---: |"]
    for entry in statuses:
        margin = entry["margin_m"]
        where = "" if margin is None else f"{margin:.0f}"
        lines.append(
            f"| {entry['name']} | {entry['kind']} | {'yes' if entry['violated'] else 'no'} | "
            f"{where} |"
        )
    return "\n".join(lines)


def run(argv: Sequence[str] | None) -> int:
    """Parse, read the trajectory, run the study, write the outputs."""
    args = build_parser().parse_args(argv)
    params = parameters_from_flags(args.params, args.assignments)
    if args.limits is not None:
        params["limits.geojson"] = args.limits
    check_map_flags(args.map, args.tiles)
    for note in _check_physics(params):
        print(f"{PROG}: warning: {note}", file=sys.stderr)

    from tumble_ros.forecast.geodesy import GeodeticOrigin
    from tumble_ros.forecast.geojson import to_json, validate_rfc7946
    from tumble_ros.study import safety_area as sa
    from tumble_ros.study.trajectory_io import TrajectoryError, read_trajectory

    try:
        trajectory = read_trajectory(
            args.trajectory,
            state=args.state,
            pose_topic=args.pose_topic,
            twist_topic=args.twist_topic,
            world_frame=str(params["world_frame"]),
            body_frame=str(params["body_frame"]),
            origin=GeodeticOrigin.from_parameters(params),
        )
    except TrajectoryError as exc:
        raise UsageError(one_line(exc)) from None
    if trajectory.dropped:
        print(
            f"{PROG}: warning: {trajectory.dropped} pose(s) had no twist near their stamp and "
            "were left out",
            file=sys.stderr,
        )
    size = args.ensemble if args.ensemble is not None else int(number(params, "ensemble.size"))
    try:
        study = sa.SafetyAreaStudy(trajectory, params, args.every, size, args.start, args.end)
    except sa.StudyError as exc:
        raise UsageError(one_line(exc)) from None

    out = _prepare_out(Path(args.out), "--out")
    checkpoint = _prepare_out(
        Path(args.checkpoint) if args.checkpoint else out / "checkpoint", "--checkpoint"
    )
    progress = Progress(args.quiet)
    try:
        with contextlib.ExitStack() as stack:
            client = None if args.no_dask else _dask_client(stack, args)
            result = sa.run_study(
                study,
                batch_size=args.batch_size,
                client=client,
                checkpoint_dir=checkpoint,
                resume=args.resume,
                progress=progress,
            )
    except KeyboardInterrupt:
        progress.close()
        print(
            f"{PROG}: interrupted after {progress.done} of {progress.total} batches; they are "
            f"saved in {checkpoint}: run the same command again to resume",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    progress.close()

    summary = sa.summarize(result)
    origin = GeodeticOrigin.from_parameters(params)
    from tumble_ros.physics import FallModel

    model = FallModel.from_parameters(params)
    settings = model.settings
    limits, statuses = _limits_of_the_area(params, result, model, origin)
    options = sa.GeoJsonOptions(
        origin=origin,
        ground_up_m=settings.ground_z_m,
        ground_height_m=settings.ground_altitude_m if settings.earth == "round" else None,
        max_points=args.max_points,
        extra={
            "model": str(params["model.kind"]),
            "earth": settings.earth,
            "containment": number(params, "footprint.containment"),
            "trajectory": str(args.trajectory),
        },
    )
    document = sa.safety_area_geojson(result, summary, options)
    if limits is not None:
        document["features"][0]["properties"]["limits"] = statuses
    validate_rfc7946(document)
    table = sa.summary_markdown(summary, result)
    if limits is not None:
        table += _describe_limits(statuses)
    written = [out / "safety_area.geojson", out / "summary.md", out / "footprints.csv"]
    _write(written[0], to_json(document))
    _write(written[1], f"# Safety area of {args.trajectory}\n\n{table}\n")
    _write(written[2], sa.footprint_table_csv(result, summary))
    if args.map is not None:
        written.append(_write_map(args, document, summary, limits, statuses))
    if not args.no_plot:
        try:
            from tumble_ros.report.safety_area_plots import plot_safety_area

            written.append(plot_safety_area(result, summary, out / "safety_area.png"))
        except ModuleNotFoundError as exc:
            print(
                f"{PROG}: warning: no plot: needs {exc.name} (pip install matplotlib)",
                file=sys.stderr,
            )
        except OSError as exc:
            raise UsageError(f"cannot write the plot: {exc.strerror or exc}") from None
    print(table)
    print(f"{PROG}: wrote {', '.join(str(path) for path in written)}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Console script entry point; returns the exit status (see the module docstring)."""
    return run_main(PROG, run, argv)


if __name__ == "__main__":
    sys.exit(main())
