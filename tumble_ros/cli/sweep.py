"""``tumble-sweep``: how one parameter or initial condition changes the nominal forecast.

``tumble-sweep --param KEY --values V1,V2,...`` forecasts the fall once per value and per
column group, and prints a markdown table with one row per value. KEY is a parameter's
dotted name (``vehicle.mass_kg``, ``vehicle.cd0``, ...) or an initial-state flag of
``tumble-forecast`` without its dashes (``alpha0-deg``, ``alphadot0-deg-s``, ``speed-m-s``,
``gamma0-deg``, ``x0-m``, ``z0-m``). A column group is a model and, for the free-fall
model, a root: ``--model`` and ``--root`` are repeatable and every combination is a group
(``--model exact`` has no root). Default: ``--model exact --model free_fall --root
physical``.

Every other flag is ``tumble-forecast``'s, with its meaning and validation: ``--params``,
``--set``, ``--wake`` and ``--wind`` give the parameters, the initial-state flags (with
``--azimuth-deg``) the base state, ``--limits`` the limit areas. Each cell is the fall in the
configured earth (the round Earth's 3-D fall by default) and exactly what
``tumble-forecast --json`` reports for the same flags with ``--model``/``--root`` of the group
and the swept value in place of the base one. The forecast's ensemble, GeoJSON, map and
population are not the sweep's: those flags are refused.

Per group the table shows the fall mode, the period (blank when the fall is too short to
show one), the range of the continuous angle of attack, the apex height, and the impact
point and fall time, or why there is none. ``--csv FILE`` writes the same table as CSV (raw
numbers, with status and reason), ``--json`` prints it as one JSON object instead of the
markdown, ``--plot FILE.png`` draws impact point and alpha range against the value. The
tables are :mod:`tumble_ros.report.sweep_tables`, the figure :mod:`tumble_ros.report.sweep_plots`.

Exit status: 0 when the table was made (a forecast that failed is a row of the table, with
its reason, not an error of the command), 2 for a bad flag, key, value, parameter or file
(one line on stderr naming it), 1 for an internal error.

Imports no ROS module, and matplotlib only when ``--plot`` is given.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from tumble_ros.cli import forecast as forecast_cli
from tumble_ros.cli.common import (
    EXIT_OK,
    ArgumentParser,
    UsageError,
    check_output_path,
    refusing_plot_errors,
    refusing_unwritable,
    run_main,
)
from tumble_ros.cli.forecast import build_model, initial_state, json_safe, resolve_parameters
from tumble_ros.cli.forecast_maps import ground_keywords
from tumble_ros.cli.forecast_outputs import forecast_document
from tumble_ros.forecast.area_features import AreaFileError
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.limits import evaluate_limits, limits_from_parameters
from tumble_ros.forecast.release_fall import fall_from_planar, planar_release_state, vacuum_iip_of
from tumble_ros.parameters import PARAMETERS, ParameterError, ParameterValue
from tumble_ros.physics.fall import FallForecast, InitialState
from tumble_ros.report.sweep_tables import (
    CSV_FIELDS,
    ColumnGroup,
    Sweep,
    format_markdown,
    format_value,
    write_csv,
)

PROG = "tumble-sweep"

#: Initial-state keys: ``tumble-forecast``'s flags without the leading dashes.
STATE_KEYS = ("alpha0-deg", "alphadot0-deg-s", "speed-m-s", "gamma0-deg", "x0-m", "z0-m")

#: Parameters a nominal forecast reads besides ``vehicle.*`` (ModelSettings.from_parameters);
#: the ensemble, footprint and node parameters would give identical rows.
_MODEL_PARAMETERS = (
    "ground_altitude_m",
    "origin.altitude_m",
    "model.gravity_m_s2",
    "model.max_fall_time_s",
    "model.rtol",
    "model.max_step_s",
)

#: Parameters that can be swept: numeric ones that change a nominal forecast.
SWEEPABLE_PARAMETERS = tuple(
    name
    for name, spec in PARAMETERS.items()
    if spec.type in (float, int) and (name.startswith("vehicle.") or name in _MODEL_PARAMETERS)
)

#: Default column groups, as ``--model exact --model free_fall --root physical``.
DEFAULT_MODELS = ("exact", "free_fall")
DEFAULT_ROOTS = ("physical",)


@dataclass(frozen=True)
class SweepKey:
    """What is swept: a parameter (dotted name) or an initial-state flag (``z0-m``)."""

    name: str

    @property
    def is_state(self) -> bool:
        return self.name in STATE_KEYS

    @property
    def flag(self) -> str:
        """The ``tumble-forecast`` flag that sets it: ``--z0-m`` or ``--set``."""
        return f"--{self.name}" if self.is_state else "--set"

    @property
    def dest(self) -> str:
        """The attribute of the parsed flags that holds an initial-state value."""
        return self.name.replace("-", "_")


@dataclass(frozen=True)
class SweepRequest:
    """A validated command line: what to sweep, over which values, for which groups."""

    key: SweepKey
    values: tuple[float, ...]
    groups: tuple[ColumnGroup, ...]
    base: argparse.Namespace  # tumble-forecast's flags: --params, --set, --wake, base state
    csv: str | None = None
    plot: str | None = None
    json: bool = False
    warnings: tuple[str, ...] = ()  # about the command line, for stderr


# -- command line ---------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``tumble-sweep``: ``tumble-forecast``'s flags plus the sweep's.

    The parameter and initial-state flags are ``tumble-forecast``'s own actions (same
    names, defaults, ranges and messages); ``--model``, ``--root``, ``--csv``, ``--plot``
    and ``--json`` are replaced by the sweep's.
    """
    parser = ArgumentParser(  # errors become UsageError: one line, exit 2
        prog=PROG,
        parents=[forecast_cli.build_parser()],
        conflict_handler="resolve",  # the sweep's --model/--root/--csv/--plot/--json win
        add_help=False,  # -h comes with the parent
        allow_abbrev=False,
        description=(
            "Forecast the fall once per value of one parameter or initial condition, for "
            "each model/root group, and print a markdown table with one row per value. "
            "The base state and parameters are tumble-forecast's flags."
        ),
        epilog=(
            "KEY: a parameter's dotted name (vehicle.mass_kg, vehicle.cd0, vehicle.k_induced, "
            "vehicle.cp_offset_m, model.rtol, ...) or an initial-state flag without dashes ("
            + ", ".join(STATE_KEYS)
            + "). "
            "Values starting with '-' are fine after --values (--values -5,0,5). "
            "Each cell equals tumble-forecast --json with the same flags, the group's "
            "--model/--root and the swept value. Exit status: 0 table made (failed "
            "forecasts are rows, with their reason), 2 bad flag, key, value, parameter or "
            "file."
        ),
    )
    sweep = parser.add_argument_group("sweep")
    sweep.add_argument(
        "--param",
        required=True,
        metavar="KEY",
        help="what to sweep: vehicle.mass_kg, model.rtol, ..., or alpha0-deg, z0-m, ...",
    )
    sweep.add_argument(
        "--values",
        required=True,
        metavar="V1,V2,...",
        help="comma-separated values, in KEY's units (deg, m, m/s, kg, ...)",
    )
    groups = parser.add_argument_group(
        "column groups (default: --model exact --model free_fall --root physical)"
    )
    groups.add_argument(
        "--model",
        action="append",
        choices=PARAMETERS["model.kind"].choices,
        help="fall model of a column group (repeatable); overrides model.kind",
    )
    groups.add_argument(
        "--root",
        action="append",
        choices=PARAMETERS["model.root"].choices,
        help="free_fall only: physical, or the paper's plus/minus root of eq. 27 "
        "(repeatable); one group per free_fall root",
    )
    output = parser.add_argument_group("sweep output (the markdown table goes to stdout)")
    output.add_argument(
        "--csv", metavar="FILE", help="also write the table as CSV (" + ", ".join(CSV_FIELDS) + ")"
    )
    output.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw impact point and alpha range against the value (needs matplotlib)",
    )
    output.add_argument(
        "--json",
        action="store_true",
        help="print the sweep as one JSON object instead of the markdown table",
    )
    return parser


def _join_values_flag(argv: Sequence[str]) -> list[str]:
    """``--values -5,0,5`` as ``--values=-5,0,5``: argparse would take ``-5,0,5`` for a flag."""
    joined: list[str] = []
    items = list(argv)
    index = 0
    while index < len(items):
        item = items[index]
        if item == "--values" and index + 1 < len(items) and items[index + 1].startswith("-"):
            following = items[index + 1]
            if following != "--" and not following.startswith("--"):
                joined.append(f"--values={following}")
                index += 2
                continue
        joined.append(item)
        index += 1
    return joined


def sweep_key(name: str) -> SweepKey:
    """Check a ``--param`` KEY; unknown or unsweepable keys raise UsageError naming them."""
    name = name.strip()
    if name in STATE_KEYS or name in SWEEPABLE_PARAMETERS:
        return SweepKey(name)
    if name in PARAMETERS:
        spec = PARAMETERS[name]
        why = (
            "is not a numeric parameter"
            if spec.type not in (float, int)
            else "does not change a nominal forecast"
        )
        hint = " (use --model/--root for the model)" if name.startswith("model.") else ""
        raise UsageError(f"--param: {name} {why}{hint}")
    known = [*STATE_KEYS, *SWEEPABLE_PARAMETERS]
    close = difflib.get_close_matches(name.lstrip("-"), known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise UsageError(f"--param: unknown key {name!r}{hint}")


def _state_value_check(key: SweepKey) -> Callable[[str], float]:
    """The value check of ``tumble-forecast``'s own flag for an initial-state key."""
    parser = forecast_cli.build_parser()

    def check(text: str) -> float:
        # "--flag=text": a value such as "-inf" must not be taken for a flag
        namespace = parser.parse_args([f"{key.flag}={text}"])
        return float(getattr(namespace, key.dest))

    return check


def parse_values(key: SweepKey, text: str) -> tuple[float, ...]:
    """The values of ``--values``: finite numbers within KEY's range, in the given order.

    Raises
    ------
    UsageError
        Naming the first value that is empty, not a number, not finite or out of range.
    """
    state_check = _state_value_check(key) if key.is_state else None
    values: list[float] = []
    for position, raw in enumerate(text.split(","), start=1):
        item = raw.strip()
        where = f"--values: value {position} ({item!r})" if item else f"--values: value {position}"
        if not item:
            raise UsageError(f"{where} is empty (expected V1,V2,... for {key.name})")
        try:
            value = float(item)
        except ValueError:
            raise UsageError(f"{where} is not a number") from None
        if not math.isfinite(value):
            raise UsageError(f"{where} is not a finite number")
        try:
            if state_check is not None:
                value = state_check(item)
            else:
                validated = PARAMETERS[key.name].validate(value)
                assert isinstance(validated, float | int)
                value = float(validated)
        except (UsageError, ParameterError) as exc:
            reason = str(exc)
            for prefix in (f"{key.flag}: ", f"{key.name}: "):
                reason = reason.removeprefix(prefix)
            raise UsageError(f"{where} is out of range for {key.name}: {reason}") from None
        values.append(value)
    return tuple(values)


def column_groups(
    models: Sequence[str] | None, roots: Sequence[str] | None
) -> tuple[ColumnGroup, ...]:
    """Every (model, root) combination, in flag order, without repeats.

    The exact model has no root, so it is one group whatever the roots; each free-fall
    model gets one group per root.
    """
    groups: list[ColumnGroup] = []
    for model in models or DEFAULT_MODELS:
        for root in (None,) if model == "exact" else (roots or DEFAULT_ROOTS):
            group = ColumnGroup(model, root)
            if group not in groups:
                groups.append(group)
    return tuple(groups)


def _overridden_base(
    key: SweepKey, arguments: Sequence[str], args: argparse.Namespace
) -> list[str]:
    """Warnings for base flags that the swept values replace, and roots that do nothing."""
    notes: list[str] = []
    if key.is_state and any(a == key.flag or a.startswith(key.flag + "=") for a in arguments):
        notes.append(f"{key.flag} is replaced by the swept values of --param {key.name}")
    if not key.is_state and any(a.partition("=")[0].strip() == key.name for a in args.assignments):
        notes.append(f"--set {key.name}=... is replaced by the swept values of --param {key.name}")
    if args.root and args.model and all(model == "exact" for model in args.model):
        notes.append("--root has no effect on the exact model")
    return notes


#: ``tumble-forecast``'s flags that have no meaning for a sweep of nominal forecasts.
_FORECAST_ONLY = ("ensemble", "geojson", "map", "tiles", "population")


def parse_arguments(argv: Sequence[str] | None) -> SweepRequest:
    """Parse and validate the command line (raises UsageError, or SystemExit for --help)."""
    arguments = _join_values_flag(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(arguments)
    for name in _FORECAST_ONLY:
        if getattr(args, name, None) is not None:
            raise UsageError(
                f"--{name}: tumble-sweep forecasts the nominal fall only (use tumble-forecast)"
            )
    key = sweep_key(args.param)
    values = parse_values(key, args.values)
    groups = column_groups(args.model, args.root)
    for flag in ("--csv", "--plot"):
        check_output_path(flag, getattr(args, flag.lstrip("-")))
    base = argparse.Namespace(**vars(args))
    for name in ("param", "values", "csv", "plot", "json"):
        delattr(base, name)
    request = SweepRequest(
        key=key,
        values=values,
        groups=groups,
        base=base,
        csv=args.csv,
        plot=args.plot,
        json=args.json,
        warnings=tuple(_overridden_base(key, arguments, args)),
    )
    _check_heights(request)  # before any forecast: a bad value costs no time
    return request


# -- the sweep ------------------------------------------------------------------------------


def forecast_arguments(base: argparse.Namespace, group: ColumnGroup) -> argparse.Namespace:
    """``tumble-forecast``'s flags for one group: the base with the group's --model/--root."""
    arguments = argparse.Namespace(**vars(base))
    arguments.model = group.model
    arguments.root = group.root  # None for exact: model.root stays, and the exact model ignores it
    arguments.assignments = list(base.assignments)
    return arguments


def _run_inputs(
    request: SweepRequest, value: float, group: ColumnGroup
) -> tuple[dict[str, ParameterValue], InitialState]:
    """The parameters and initial state of one cell: the base with the swept value in place."""
    arguments = forecast_arguments(request.base, group)
    if request.key.is_state:
        setattr(arguments, request.key.dest, value)
    params = resolve_parameters(arguments)
    if not request.key.is_state:
        params[request.key.name] = PARAMETERS[request.key.name].validate(value)
    return params, initial_state(arguments)


def _check_heights(request: SweepRequest) -> None:
    """Every release must be at or above the ground, as tumble-forecast requires."""
    for position, value in enumerate(request.values, start=1):
        params, state = _run_inputs(request, value, request.groups[0])
        ground = float(params["ground_altitude_m"])  # type: ignore[arg-type]
        origin_height = float(params["origin.altitude_m"])  # type: ignore[arg-type]
        if origin_height + state.z0_m < ground:
            swept = request.key.name in ("z0-m", "ground_altitude_m", "origin.altitude_m")
            where = (
                f"--values: value {position} ({format_value(value)}) of {request.key.name}"
                if swept
                else "--z0-m"
            )
            raise UsageError(
                f"{where}: initial height {state.z0_m:g} m above the origin "
                f"(origin.altitude_m = {origin_height:g} m) is below the ground "
                f"(ground_altitude_m = {ground:g} m)"
            )


def run_sweep(request: SweepRequest, warn: Callable[[str], None] | None = None) -> Sweep:
    """Forecast every (value, group) cell of a sweep, as ``tumble-forecast`` would.

    Parameters
    ----------
    request : SweepRequest
        What to sweep (see :func:`parse_arguments`).
    warn : callable, optional
        Receives each distinct warning raised while building the models (once each).

    Returns
    -------
    Sweep
        The forecasts, with their recorded trajectories (the period needs them).
    """
    seen: set[str] = set()
    rows: list[tuple[FallForecast, ...]] = []
    documents: list[tuple[dict[str, Any], ...]] = []
    azimuth = float(request.base.azimuth_deg)
    for value in request.values:
        row: list[FallForecast] = []
        cells: list[dict[str, Any]] = []
        for group in request.groups:
            params, state = _run_inputs(request, value, group)
            model, notes = build_model(params)
            for note in notes:
                if warn is not None and note not in seen:
                    warn(note)
                seen.add(note)
            world = fall_from_planar(model, state, azimuth)  # recorded: the period needs it
            release = planar_release_state(model, state, azimuth)
            iip = vacuum_iip_of(model, release.position_m, release.velocity_m_s)
            try:
                limits = limits_from_parameters(params)
            except AreaFileError as exc:
                raise UsageError(str(exc)) from None
            statuses = evaluate_limits(
                limits,
                GeodeticOrigin.from_parameters(params),
                nominal_enu_m=world.impact_enu_m,
                iip_enu_m=iip.impact_enu_m,
                **ground_keywords(model),
            )
            row.append(world.forecast)
            cells.append(forecast_document(world, iip, [s.as_dict() for s in statuses]))
        rows.append(tuple(row))
        documents.append(tuple(cells))
    return Sweep(request.key.name, request.values, request.groups, tuple(rows), tuple(documents))


def sweep_json(sweep: Sweep) -> dict[str, Any]:
    """The sweep as one JSON object: each cell is ``tumble-forecast --json``'s object."""
    documents = sweep.documents or tuple(
        tuple(forecast.to_json_dict() for forecast in row) for row in sweep.forecasts
    )
    return json_safe(
        {
            "key": sweep.key,
            "groups": [{"label": g.label, "model": g.model, "root": g.root} for g in sweep.groups],
            "rows": [
                {
                    "value": value,
                    "forecasts": {g.label: cell for g, cell in zip(sweep.groups, row, strict=True)},
                }
                for value, row in zip(sweep.values, documents, strict=True)
            ],
        }
    )


# -- the command ----------------------------------------------------------------------------


def _warn(message: str) -> None:
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def _write_outputs(request: SweepRequest, sweep: Sweep) -> None:
    if request.csv is not None:
        with refusing_unwritable("--csv", request.csv):
            write_csv(sweep, request.csv)
    if request.plot is not None:
        with refusing_plot_errors(request.plot):
            from tumble_ros.report.sweep_plots import plot_sweep

            plot_sweep(
                sweep.key,
                sweep.values,
                {group.label: sweep.series(group) for group in sweep.groups},
                request.plot,
            )


def run(argv: Sequence[str] | None) -> int:
    """Parse, sweep, report; raises UsageError for anything the user must fix."""
    request = parse_arguments(argv)
    for note in request.warnings:
        _warn(note)
    sweep = run_sweep(request, warn=_warn)
    _write_outputs(request, sweep)
    if request.json:
        print(json.dumps(sweep_json(sweep), allow_nan=False))
    else:
        print(format_markdown(sweep))
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Console script entry point; returns the exit status (see the module docstring)."""
    return run_main(PROG, run, argv, broken_pipe_ok=True)


if __name__ == "__main__":
    sys.exit(main())
