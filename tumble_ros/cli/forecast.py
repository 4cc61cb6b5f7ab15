"""``tumble-forecast``: forecast the fall of one tumbling body from the command line.

The physics of the ``predictor`` node without ROS: parameters from the packaged
defaults, a ROS parameter file (``--params``) and ``--set KEY=VALUE``, all validated
by :mod:`tumble_ros.parameters`; planar initial conditions from flags that default to
the paper's first base configuration, released ``--x0-m`` along ``--azimuth-deg`` from the
origin (the WGS-84 geodesic on the round Earth), ``--z0-m`` above the origin's height, the
velocity Earth-relative in the local ENU frame there. The fall is the configured earth's
(:mod:`tumble_ros.forecast.release_fall`). Prints a readable summary, or with ``--json``
one JSON object (:mod:`tumble_ros.cli.forecast_outputs`); optionally writes the trajectory as
CSV, a plot, the ensemble's GeoJSON and an offline HTML map (:mod:`tumble_ros.cli.forecast_maps`).
``--limits`` and ``--population`` add the limit areas' status and, with ``--ensemble``, the
conditional casualty expectation.

Exit status: 0 when the fall was forecast (impact, or none within
``model.max_fall_time_s``), 1 when the integration failed (the output says why),
2 for a bad flag, value, parameter or file (one line on stderr naming it).

Imports no ROS module, and matplotlib only when ``--plot`` is given.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from tumble_ros.cli.common import (
    EXIT_OK,
    ArgumentParser,
    UsageError,
    check_output_path,
    ensemble_size,
    finite_float,
    one_line,
    parameters_from_flags,
    refusing_plot_errors,
    refusing_unwritable,
    run_main,
)
from tumble_ros.cli.forecast_maps import (
    ground_keywords,
    plot_debris,
    write_forecast_map,
    write_geojson,
)
from tumble_ros.cli.forecast_outputs import (
    CSV_3D_COLUMNS,
    CSV_COLUMNS,
    describe_debris,
    describe_decisions,
    describe_world,
    forecast_document,
    json_safe,
    plotted_forecast,
    write_trajectory_csv,
)
from tumble_ros.cli.map_output import add_map_arguments, check_map_flags
from tumble_ros.forecast.area_features import AreaFileError
from tumble_ros.forecast.catalogue import CatalogueError
from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.limits import LimitSet, evaluate_limits, limits_from_parameters
from tumble_ros.forecast.live_footprint import (
    EnsembleFootprint,
    FootprintSettings,
    ensemble_footprint,
)
from tumble_ros.forecast.release_fall import (
    WorldFall,
    check_world_model,
    fall_from_planar,
    planar_release_state,
    vacuum_iip_of,
)
from tumble_ros.forecast.risk import PopulationSet, casualty_expectation, risk_from_parameters
from tumble_ros.parameters import PARAMETERS, ParameterError, ParameterValue, number
from tumble_ros.physics.aerodynamics import AeroTable
from tumble_ros.physics.fall import BASE_CONFIGURATION, FallModel, InitialState
from tumble_ros.physics.iip import VacuumImpact
from tumble_ros.report.summary import format_summary

PROG = "tumble-forecast"
EXIT_FORECAST_FAILED = 1

#: Upper bound of the release speed, m/s: well above orbital speed, so a value beyond
#: it is a typo (or a unit mix-up), not a fall these models describe.
MAX_SPEED_M_S = 20000.0

__all__ = ["CSV_3D_COLUMNS", "CSV_COLUMNS", "build_parser", "json_safe", "main", "run"]


def _degrees(radians: float) -> float:
    """A default shown in --help: degrees without the float noise of the round trip."""
    return round(math.degrees(radians), 9)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``tumble-forecast``."""
    base = BASE_CONFIGURATION
    parser = ArgumentParser(
        prog=PROG,
        description=(
            "Forecast where a tumbling body released at the given planar state lands "
            "(the predictor node's physics, without ROS). Initial conditions default to "
            "the paper's first base configuration."
        ),
        epilog=(
            "Parameters: the packaged defaults, then --params, then each --set in order, "
            "then --model/--root/--wake. Exit status: 0 forecast made (impact or none "
            "within model.max_fall_time_s), 1 integration failed, 2 bad flag, value, "
            "parameter or file."
        ),
    )
    setup = parser.add_argument_group("parameters")
    setup.add_argument(
        "--params",
        metavar="FILE",
        help="ROS 2 parameter file (predictor: ros__parameters: layout); "
        "default: the packaged config/predictor.yaml",
    )
    setup.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        dest="assignments",
        help="override one parameter by its dotted name, e.g. vehicle.mass_kg=390000 (repeatable)",
    )
    setup.add_argument(
        "--model",
        choices=PARAMETERS["model.kind"].choices,
        help="fall model (model.kind): exact rigid body or the paper's free-fall model",
    )
    setup.add_argument(
        "--root",
        choices=PARAMETERS["model.root"].choices,
        help="free_fall model only (model.root): physical, or the paper's plus/minus root of eq. 27",
    )
    setup.add_argument(
        "--wind",
        metavar="FILE",
        help="wind profile CSV (altitude_m,east_m_s,north_m_s[,sigma_east_m_s,"
        "sigma_north_m_s]; wind.profile_csv): the 3-D model, on either earth",
    )
    setup.add_argument(
        "--wake",
        choices=PARAMETERS["model.wake"].choices,
        help="wake drag term of eq. 23 (model.wake)",
    )

    initial = parser.add_argument_group(
        "initial state (planar; defaults: first base configuration)"
    )
    initial.add_argument(
        "--alpha0-deg",
        type=finite_float(),
        default=_degrees(base.alpha0_rad),
        metavar="DEG",
        help="angle of attack, velocity to body axis (default: %(default)g)",
    )
    initial.add_argument(
        "--alphadot0-deg-s",
        type=finite_float(),
        default=_degrees(base.alphadot0_rad_s),
        metavar="DEG_S",
        help="d(alpha)/dt at release (default: %(default)g)",
    )
    initial.add_argument(
        "--speed-m-s",
        type=finite_float(0.0, MAX_SPEED_M_S, exclusive_maximum=True, unit="m/s"),
        default=base.speed_m_s,
        metavar="M_S",
        help="speed U0 (default: %(default)g)",
    )
    initial.add_argument(
        "--gamma0-deg",
        type=finite_float(-90.0, 90.0, unit="deg"),
        default=_degrees(base.gamma0_rad),
        metavar="DEG",
        help="flight-path angle, positive up, in [-90, 90] (default: %(default)g)",
    )
    initial.add_argument(
        "--x0-m",
        type=finite_float(),
        default=base.x0_m,
        metavar="M",
        help="downrange X0 along --azimuth-deg from the origin (round Earth: the WGS-84 "
        "geodesic) (default: %(default)g)",
    )
    initial.add_argument(
        "--z0-m",
        type=finite_float(),
        default=base.z0_m,
        metavar="M",
        help="height Z0 above the origin's (origin.altitude_m); the release must be at or "
        "above ground_altitude_m (default: %(default)g)",
    )
    initial.add_argument(
        "--azimuth-deg",
        type=finite_float(unit="deg"),
        default=90.0,
        metavar="DEG",
        help="azimuth of the plane of release, clockwise from true north; the velocity is "
        "east U cos(gamma0) sin(A), north U cos(gamma0) cos(A), up U sin(gamma0) in the "
        "local ENU frame at the release point (default: %(default)g, east)",
    )

    output = parser.add_argument_group("output")
    output.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object (and nothing else) instead of the summary",
    )
    output.add_argument(
        "--csv",
        metavar="FILE",
        help="write the recorded trajectory ("
        + ", ".join(CSV_COLUMNS)
        + "; a 3-D fall adds "
        + ", ".join(CSV_3D_COLUMNS)
        + ")",
    )
    output.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw the trajectory Z(X) and alpha/attitude against time (needs matplotlib); "
        "with --ensemble, a map of the impact points, the footprint and the nominal fall",
    )
    add_map_arguments(
        output,
        "the nominal fall's ground track and impact, the vacuum IIP, the limits coloured by "
        "their state and the population; with --ensemble, the footprint and the impact "
        "points too",
    )
    debris = parser.add_argument_group("debris ensemble, limits and risk (around the release)")
    debris.add_argument(
        "--ensemble",
        type=ensemble_size,
        metavar="N",
        help="also forecast N dispersed members (ensemble.* parameters; member 1 is the "
        "nominal) and their footprint (footprint.* parameters)",
    )
    debris.add_argument(
        "--geojson",
        metavar="FILE",
        help="with --ensemble: write the footprint, nominal impact and impact points as "
        "RFC 7946 GeoJSON (WGS-84 from origin.*)",
    )
    debris.add_argument(
        "--limits",
        metavar="FILE",
        help="GeoJSON of keep-out areas and corridors (limits.geojson): the JSON's limits "
        "list; without --ensemble only the nominal impact and the vacuum IIP count",
    )
    debris.add_argument(
        "--population",
        metavar="FILE",
        help="with --ensemble: GeoJSON of population polygons (risk.population_geojson): the "
        "JSON's risk, the conditional expected casualties of the ensemble's pieces",
    )
    return parser


def resolve_parameters(args: argparse.Namespace) -> dict[str, ParameterValue]:
    """Defaults, then ``--params``, then ``--set`` in order, then ``--model/--root/--wake``,
    ``--wind``, ``--limits`` and ``--population`` (each the parameter it names)."""
    params = parameters_from_flags(args.params, args.assignments)
    for flag, name in (
        ("model", "model.kind"),
        ("root", "model.root"),
        ("wake", "model.wake"),
        ("wind", "wind.profile_csv"),
        ("limits", "limits.geojson"),
        ("population", "risk.population_geojson"),
    ):
        value = getattr(args, flag, None)
        if value is not None:
            params[name] = value
    return params


def initial_state(args: argparse.Namespace) -> InitialState:
    """The planar release conditions from the flags (deg to rad)."""
    return InitialState(
        alpha0_rad=math.radians(args.alpha0_deg),
        alphadot0_rad_s=math.radians(args.alphadot0_deg_s),
        speed_m_s=args.speed_m_s,
        gamma0_rad=math.radians(args.gamma0_deg),
        x0_m=args.x0_m,
        z0_m=args.z0_m,
    )


def build_model(params: dict[str, ParameterValue]) -> tuple[FallModel, list[str]]:
    """The fall model of a validated parameter set, and any warnings raised while reading it.

    Raises
    ------
    UsageError
        For an aero table or wind profile that cannot be read, or a model the configured
        earth cannot run (`check_world_model`); the message names the parameter.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        table = str(params.get("vehicle.aero_table") or "")
        if table:
            try:
                AeroTable.from_csv(table)  # checked first, so that its errors name the parameter
            except ValueError as exc:
                raise UsageError(f"vehicle.aero_table: {exc}") from None
            except Exception as exc:  # numpy's reader has more ways to fail (an empty file)
                raise UsageError(
                    f"vehicle.aero_table: cannot read aero table {table} "
                    f"({type(exc).__name__}: {exc})"
                ) from None
        try:
            model = FallModel.from_parameters(params)
        except OSError as exc:  # the wind profile's file
            raise UsageError(f"wind.profile_csv: {one_line(exc)}") from None
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        try:
            check_world_model(model)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    return model, [one_line(w.message) for w in caught]


def write_outputs(args: argparse.Namespace, world: WorldFall) -> None:
    """``--csv`` and, without ``--ensemble``, ``--plot`` (the fall's figure)."""
    if args.csv is not None:
        with refusing_unwritable("--csv", args.csv):
            write_trajectory_csv(world, args.csv)
    if args.plot is not None and args.ensemble is None:
        with refusing_plot_errors(args.plot):
            from tumble_ros.report.plots import plot_fall

            plot_fall([(f"alpha0 {args.alpha0_deg:g} deg", plotted_forecast(world))], args.plot)


def _warn(message: str) -> None:
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def _decision_inputs(
    params: dict[str, ParameterValue], ensemble: int | None
) -> tuple[LimitSet | None, PopulationSet | None, float]:
    """The limits and the population (None where not given) and ``risk.limit``."""
    try:
        limits = limits_from_parameters(params)
        population, risk_limit = risk_from_parameters(params)
    except AreaFileError as exc:
        raise UsageError(one_line(exc)) from None
    if population is not None and ensemble is None:
        raise UsageError(
            "--population: needs --ensemble N (the casualty expectation is estimated from the "
            "ensemble's pieces)"
        )
    return limits, population, risk_limit


def run(argv: Sequence[str] | None) -> int:
    """Parse, forecast, report; raises UsageError for anything the user must fix."""
    args = build_parser().parse_args(argv)
    params = resolve_parameters(args)
    state = initial_state(args)
    ground = number(params, "ground_altitude_m")
    origin_height = number(params, "origin.altitude_m")
    if origin_height + state.z0_m < ground:
        raise UsageError(
            f"--z0-m: initial height {state.z0_m:g} m above the origin "
            f"(origin.altitude_m = {origin_height:g} m) is below the ground "
            f"(ground_altitude_m = {ground:g} m)"
        )
    for flag in ("--csv", "--plot", "--geojson"):
        check_output_path(flag, getattr(args, flag.lstrip("-")))
    if args.geojson is not None and args.ensemble is None:
        raise UsageError("--geojson: needs --ensemble N")
    check_map_flags(args.map, args.tiles)
    model, notes = build_model(params)
    for note in notes:
        _warn(note)
    if args.root is not None and params["model.kind"] != "free_fall":
        _warn(f"--root {args.root} has no effect on the {params['model.kind']} model")
    limits, population, risk_limit = _decision_inputs(params, args.ensemble)

    world = fall_from_planar(model, state, args.azimuth_deg)  # recorded: the period needs it
    release = planar_release_state(model, state, args.azimuth_deg)
    iip = vacuum_iip_of(model, release.position_m, release.velocity_m_s)
    debris = None
    if args.ensemble is not None:
        debris = _forecast_debris(params, model, release, args.ensemble)
    origin = GeodeticOrigin.from_parameters(params)
    ground_at = ground_keywords(model)
    statuses = [
        status.as_dict()
        for status in evaluate_limits(
            limits,
            origin,
            nominal_enu_m=world.impact_enu_m,
            iip_enu_m=iip.impact_enu_m,
            footprint_enu=None if debris is None else debris.footprint.polygon,
            **ground_at,
        )
    ]
    risk = None
    if population is not None and debris is not None:
        impacts = debris.impacts
        risk = casualty_expectation(
            population,
            origin,
            impacts.impact_enu_m[1:],
            impacts.piece_class[1:],
            debris.members.catalogue,
            risk_limit,
        ).as_dict()

    write_outputs(args, world)
    settings = FootprintSettings.from_parameters(params)
    if debris is not None:
        if args.geojson is not None:
            write_geojson(args.geojson, model, origin, debris, settings, iip)
        if args.plot is not None:
            plot_debris(args.plot, world, debris, settings)
    if args.map is not None:
        write_forecast_map(
            args.map,
            args.tiles,
            model,
            origin,
            world,
            iip,
            debris,
            limits,
            statuses,
            population,
            title=_map_title(debris, settings),
        )
    document = forecast_document(world, iip, statuses, risk)
    if debris is not None:
        document["ensemble"] = json_safe(_ensemble_json(debris, settings))
    if args.json:
        print(json.dumps(document, allow_nan=False))
    else:
        _print_summary(world, state, iip, document)
    return EXIT_FORECAST_FAILED if world.forecast.status == "failed" else EXIT_OK


def _print_summary(
    world: WorldFall, state: InitialState, iip: VacuumImpact, document: dict[str, Any]
) -> None:
    print(format_summary(world.forecast, state))
    print(describe_world(world, iip))
    decisions = describe_decisions(document["limits"], document["risk"])
    if decisions:
        print(decisions)
    if "ensemble" in document:
        print(describe_debris(document["ensemble"]))


def _map_title(debris: EnsembleFootprint | None, settings: FootprintSettings) -> str:
    if debris is None:
        return f"{PROG}: nominal fall"
    return f"{PROG}: {debris.impacts.size} members, footprint containment {settings.containment:g}"


def _forecast_debris(
    params: dict[str, ParameterValue], model: FallModel, release: Any, size: int
) -> EnsembleFootprint:
    """The ensemble around the release state, and its footprint."""
    try:
        dispersions = Dispersions.from_parameters(params)
    except (ParameterError, CatalogueError) as exc:
        raise UsageError(one_line(exc)) from None
    settings = FootprintSettings.from_parameters(params)
    return ensemble_footprint(
        model, release, dispersions, size, int(number(params, "ensemble.seed")), settings
    )


def _ensemble_json(debris: EnsembleFootprint, settings: FootprintSettings) -> dict[str, Any]:
    """The JSON's ``ensemble`` object."""
    impacts = debris.impacts
    footprint = debris.footprint
    return {
        "size": impacts.size,
        "members_failed": int(np.count_nonzero(impacts.failed)),
        "members_without_impact": int(np.count_nonzero(~impacts.impacted)),
        "impact_spread": impacts.spread_m(),
        "fall_modes": impacts.mode_counts(),
        "footprint_area_m2": footprint.area_m2,
        "containment": settings.containment,
        "confidence": settings.confidence,
        "confidence_achieved": footprint.confidence_achieved,
        "warnings": list(footprint.warnings),
        "debris_catalogue": debris.members.catalogue.source,
        "pieces": debris.members.catalogue.piece_count,
        "solve_time_s": debris.ensemble_time_s + debris.hull_time_s,
    }


def main(argv: list[str] | None = None) -> int:
    """Console script entry point; returns the exit status (see the module docstring)."""
    return run_main(PROG, run, argv, broken_pipe_ok=True)


if __name__ == "__main__":
    sys.exit(main())
