"""``tumble-flightgen``: a synthetic ascent of the default vehicle, written as a rosbag2 bag.

The ascent (vertical rise, pitch kick, gravity turn; :mod:`tumble_ros.forecast.ascent`) of the
vehicle of the package's parameters (the packaged defaults, ``--params FILE``, ``--set
KEY=VALUE``) is flown over the round, rotating WGS-84 Earth from a pad below the origin
(``origin.*``), or with ``--earth flat`` over a flat, non-rotating Earth with constant gravity,
sampled at ``--rate-hz`` from lift-off to ``--duration`` and written with the ``rosbags``
library to the new bag directory OUT (``mcap`` storage, or ``--storage sqlite3``; metadata
version 9 as Jazzy's ``ros2 bag`` writes, or ``--metadata-version 8``):

- ``/vehicle/pose`` (geometry_msgs/msg/PoseStamped): centre of mass in the world frame (exact
  ENU of the origin, so far downrange z is below the height: a round-Earth flight stays on the
  tangent plane's side of the Earth's curvature), attitude with body +x along the nose;
- ``/vehicle/twist`` (geometry_msgs/msg/TwistStamped): the Earth-relative velocity and angular
  velocity, both in the world frame's axes;
- ``/flight_termination`` (std_msgs/msg/Empty), logged at ``--terminate-at`` (after the state
  sample of the same instant), and ``/flight_termination/stamped`` (std_msgs/msg/Header, stamp =
  that instant); ``--no-termination`` leaves both out.

``--state`` chooses how the state is written, as the predictor's ``state.source`` takes it:
``pose_twist`` (the default, the two topics above), ``odometry`` (``/vehicle/odom``,
nav_msgs/msg/Odometry: pose in the world frame, twist in ``body_frame`` as REP-105 has it) or
``gnss`` (``/vehicle/fix``, sensor_msgs/msg/NavSatFix; ``/vehicle/fix_velocity``,
geometry_msgs/msg/TwistWithCovarianceStamped, ENU at the vehicle; ``/vehicle/imu``,
sensor_msgs/msg/Imu, attitude relative to the ENU axes at the vehicle and body rates; all three
at each sample's stamp, the WGS-84 fix exact from the parameters ``origin.*``; frame ids
``body_frame``). The state is the same; Odometry and GNSS also carry a covariance, that of a
tracking radar at the site (:func:`~tumble_ros.cli.flight_bag.tracking_covariance`), which
grows with range. The messages and the bag are :mod:`tumble_ros.cli.flight_bag`'s.

Header frames are the parameter ``world_frame`` (``map``; the GNSS topics' ``body_frame``).
Every topic records the offered QoS reliable, volatile, keep last 10. Log times equal header
stamps and count from ``--start-time`` (seconds since the epoch, read exactly to the
nanosecond), never from the wall clock, and nothing is random: the same arguments give the same
bytes (mcap and sqlite3 alike) with the same ``rosbags`` version (the mcap header names it) on
the same platform.

The bundled demo flight ``tumble_ros/data/flights/demo_ascent`` (an ascent over the round
Earth that leaves the sensible atmosphere: terminated at 135 s, 108 km up at 3.1 km/s) is, byte
for byte::

    tumble-flightgen OUT/demo_ascent --rate-hz 10 --duration 140 --terminate-at 135

for any new directory OUT; the bag directory must be called ``demo_ascent``, since the storage
file is named after it and the metadata lists that name.

Exit status: 0 written; 2 for a bad flag, value, parameter or output path (one line on stderr);
1 for an internal error. No ROS imports.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

from tumble_ros.bag.io import (
    NANOSECONDS_PER_SECOND,
)
from tumble_ros.cli.bag_common import add_bag_format_arguments, run_main
from tumble_ros.cli.common import EXIT_OK, ArgumentParser, UsageError, finite_float, one_line
from tumble_ros.cli.flight_bag import DEFAULT_STATE, STATE_TOPICS, write_flight
from tumble_ros.forecast.ascent import (
    EARTH_MODELS,
    AscentError,
    AscentProfile,
    simulate_ascent,
)
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.parameters import (
    ParameterError,
    ParameterValue,
    default_parameters,
    parse_assignment,
    read_parameter_file,
)

PROG = "tumble-flightgen"

#: The arguments after OUT that made the bundled demo flight (see the module docstring).
DEMO_ASCENT_ARGS = ("--rate-hz", "10", "--duration", "140", "--terminate-at", "135")
DEMO_ASCENT_NAME = "demo_ascent"

DEFAULT_START_TIME = "1700000000.0"
DEFAULT_RATE_HZ = 50.0
DEFAULT_DURATION_S = 60.0
DEFAULT_TERMINATE_AT_S = 40.0
#: Longest flight the tool writes, s (the ascent model has no staging beyond it).
MAX_DURATION_S = 600.0
MAX_RATE_HZ = 1000.0


def _start_time_ns(text: str) -> int:
    """Seconds since the epoch (decimal text) to integer nanoseconds, exactly."""
    try:
        value = Decimal(text)
    except InvalidOperation:
        raise UsageError(f"--start-time: expected seconds since the epoch (got {text!r})") from None
    if not value.is_finite() or value < 0 or value >= 2**31:
        raise UsageError(f"--start-time: must be in [0, 2^31) s (got {text})")
    nanoseconds = value * NANOSECONDS_PER_SECOND
    if nanoseconds != nanoseconds.to_integral_value():
        raise UsageError(f"--start-time: finer than a nanosecond (got {text})")
    return int(nanoseconds)


def build_parser() -> ArgumentParser:
    """The command line of ``tumble-flightgen``."""
    parser = ArgumentParser(
        prog=PROG,
        description=(
            "Write a synthetic ascent (vertical rise, pitch kick, gravity turn) of the default "
            "vehicle, with a flight termination, as a rosbag2 bag."
        ),
        epilog="Exit status: 0 written, 2 bad flag, value, parameter or output path.",
    )
    parser.add_argument("out", metavar="OUT", help="new bag directory to write")
    output = parser.add_argument_group("bag")
    add_bag_format_arguments(output)
    output.add_argument(
        "--rate-hz",
        type=finite_float(0.0, MAX_RATE_HZ, exclusive_minimum=True, unit="Hz"),
        default=DEFAULT_RATE_HZ,
        help="pose and twist rate (default: %(default)g)",
    )
    output.add_argument(
        "--duration",
        type=finite_float(0.0, MAX_DURATION_S, exclusive_minimum=True, unit="s"),
        default=DEFAULT_DURATION_S,
        metavar="S",
        help="time of the last sample after lift-off (default: %(default)g)",
    )
    output.add_argument(
        "--terminate-at",
        type=finite_float(0.0, unit="s"),
        default=DEFAULT_TERMINATE_AT_S,
        metavar="S",
        help="flight termination, s after lift-off, within the duration (default: %(default)g)",
    )
    output.add_argument(
        "--no-termination", action="store_true", help="record no flight termination"
    )
    output.add_argument(
        "--start-time",
        default=DEFAULT_START_TIME,
        metavar="EPOCH_S",
        help="lift-off time, s since the epoch: all stamps follow from it (default: %(default)s)",
    )
    output.add_argument(
        "--frame-id", help="world frame of the headers (default: parameter world_frame)"
    )
    output.add_argument(
        "--state",
        choices=tuple(STATE_TOPICS),
        default=DEFAULT_STATE,
        help="how the state is written: pose and twist, Odometry, or GNSS fix + fix velocity + "
        "IMU, as the predictor's state.source (default: %(default)s)",
    )

    vehicle = parser.add_argument_group("vehicle (the predictor's parameters)")
    vehicle.add_argument("--params", metavar="FILE", help="ROS 2 parameter file (predictor layout)")
    vehicle.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        dest="assignments",
        help="override one parameter, e.g. vehicle.mass_kg=750000 (repeatable)",
    )

    defaults = AscentProfile(liftoff_mass_kg=1.0, reference_area_m2=1.0)
    ascent = parser.add_argument_group("ascent")
    ascent.add_argument(
        "--earth",
        choices=EARTH_MODELS,
        default=defaults.earth,
        help="round: the rotating WGS-84 Earth; flat: flat, non-rotating, constant gravity "
        "(default: %(default)s)",
    )
    ascent.add_argument(
        "--azimuth-deg",
        type=finite_float(unit="deg"),
        default=defaults.azimuth_deg,
        help="launch azimuth from north, clockwise (default: %(default)g = east)",
    )
    ascent.add_argument(
        "--thrust-to-weight",
        type=finite_float(1.0, exclusive_minimum=True),
        default=defaults.thrust_to_weight,
        help="lift-off thrust over weight (default: %(default)g)",
    )
    ascent.add_argument(
        "--isp-s",
        type=finite_float(0.0, exclusive_minimum=True, unit="s"),
        default=defaults.specific_impulse_s,
        help="effective specific impulse (default: %(default)g)",
    )
    ascent.add_argument(
        "--burn-time",
        type=finite_float(0.0, unit="s"),
        default=defaults.burn_time_s,
        metavar="S",
        help="burnout after lift-off (default: %(default)g)",
    )
    ascent.add_argument(
        "--pitch-kick-at",
        type=finite_float(0.0, unit="s"),
        default=defaults.pitch_kick_start_s,
        metavar="S",
        help="start of the pitch kick (default: %(default)g)",
    )
    ascent.add_argument(
        "--pitch-kick-duration",
        type=finite_float(0.0, exclusive_minimum=True, unit="s"),
        default=defaults.pitch_kick_duration_s,
        metavar="S",
        help="length of the pitch kick (default: %(default)g)",
    )
    ascent.add_argument(
        "--pitch-kick-deg",
        type=finite_float(0.0, 89.0, unit="deg"),
        default=defaults.pitch_kick_deg,
        help="tilt from the vertical at the end of the kick (default: %(default)g)",
    )
    ascent.add_argument(
        "--drag-coefficient",
        type=finite_float(0.0),
        default=defaults.drag_coefficient,
        help="axial drag coefficient (default: %(default)g)",
    )
    ascent.add_argument("--no-drag", action="store_true", help="fly without drag")
    return parser


def _parameters(args: Any) -> dict[str, ParameterValue]:
    try:
        values = default_parameters()
        if args.params:
            values.update(read_parameter_file(args.params))
        for assignment in args.assignments:
            name, value = parse_assignment(assignment)
            values[name] = value
    except (ParameterError, OSError) as exc:
        raise UsageError(one_line(exc)) from None
    return values


def _profile(args: Any, parameters: dict[str, ParameterValue]) -> AscentProfile:
    try:
        return AscentProfile.from_parameters(
            parameters,
            thrust_to_weight=args.thrust_to_weight,
            specific_impulse_s=args.isp_s,
            burn_time_s=args.burn_time,
            drag_coefficient=args.drag_coefficient,
            drag=not args.no_drag,
            pitch_kick_start_s=args.pitch_kick_at,
            pitch_kick_duration_s=args.pitch_kick_duration,
            pitch_kick_deg=args.pitch_kick_deg,
            azimuth_deg=args.azimuth_deg,
            earth=args.earth,
        )
    except AscentError as exc:
        raise UsageError(one_line(exc)) from None


def run(argv: Sequence[str] | None) -> int:
    """Parse ``argv``, fly the ascent and write the bag."""
    args = build_parser().parse_args(argv)
    start_ns = _start_time_ns(args.start_time)
    terminate_at = None if args.no_termination else args.terminate_at
    if terminate_at is not None and terminate_at > args.duration:
        raise UsageError(
            f"--terminate-at: {terminate_at:g} s is after the end of the flight "
            f"(--duration {args.duration:g} s)"
        )
    parameters = _parameters(args)
    frame_id = args.frame_id if args.frame_id is not None else str(parameters["world_frame"])
    profile = _profile(args, parameters)
    try:
        trajectory = simulate_ascent(profile, args.duration, args.rate_hz)
    except AscentError as exc:
        raise UsageError(one_line(exc)) from None
    out = Path(args.out)
    count = write_flight(
        out,
        trajectory,
        start_ns=start_ns,
        rate_hz=args.rate_hz,
        terminate_at_s=terminate_at,
        frame_id=frame_id,
        storage=args.storage,
        metadata_version=args.metadata_version,
        state=args.state,
        body_frame=str(parameters["body_frame"]),
        origin=GeodeticOrigin.from_parameters(parameters),
    )
    summary = f"{PROG}: wrote {out} ({args.storage}): {count} messages over {args.duration:g} s"
    if args.state != DEFAULT_STATE:
        summary += f" (state as {args.state})"
    if terminate_at is not None:
        k = min(round(terminate_at * args.rate_hz), trajectory.time_s.size - 1)
        summary += (
            f"; termination at {terminate_at:g} s, near {trajectory.height_m[k]:.0f} m above the "
            f"ellipsoid, {trajectory.speed_m_s[k]:.0f} m/s"
        )
    print(summary)
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Console script entry point; returns the exit status (see the module docstring)."""
    return run_main(PROG, run, argv)


if __name__ == "__main__":
    sys.exit(main())
