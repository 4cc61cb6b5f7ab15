"""``tumble-demo``: the whole product end to end on a recorded flight.

Starts the ``predictor`` node (resolved as ``ros2 run tumble_ros predictor`` does, with the
shipped parameters, the synthetic limits and population of the package data, and
``use_sim_time``), records its outputs with ``tumble-record``, replays a flight bag with
``tumble-replay --clock`` at ``--rate`` times real time (default `DEFAULT_RATE`; the bundled
``demo_ascent`` by default: a 140 s round-Earth ascent terminated at 135 s, 108 km up), waits
for the termination's forecast, stops everything, and writes to ``--out``:

- ``demo_outputs/``: the recorded output bag;
- ``forecast.geojson``: the latest footprint, IIP and impact points (RFC 7946);
- ``forecast.png``: ascent track, rolling footprints over time, nominal fall, impact points,
  the alarm state and Ec;
- ``forecast.html``: the offline map page (the vacuum and drag-aware IIP tracks, the footprint,
  the impact points, the limits coloured by state, the population);
- ``summary.txt``: termination time, impact point, fall time, fall mode, footprint area, alarm
  state, Ec.

The replay publishes ``/clock`` with the bag's time and the node runs on it, so the forecast is
the same at any rate: the stamps, the footprint's refresh instants and the IIP's throttle are
the flight's. DDS stays on this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) on a
domain of its own unless ``ROS_DOMAIN_ID`` is set.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from tumble_ros.bag.io import BagError, demo_flight_path

PROG = "tumble-demo"
#: The replay's rate: the 140 s demo flight in 28 s.
DEFAULT_RATE = 5.0
#: The limits and population the demo's node is given (shipped files of the package data).
DEFAULT_LIMITS = "synthetic_limits.geojson"
DEFAULT_POPULATION = "synthetic_population.geojson"
OUTPUT_TOPICS = (
    "/debris/nominal_impact",
    "/debris/impact_points",
    "/debris/path",
    "/debris/forecast",
    "/debris/iip",
    "/debris/iip_drag",
    "/debris/footprint",
    "/debris/footprint_geojson",
    "/debris/impact_fix",
    "/debris/markers",
    "/debris/alarm",
    "/debris/risk",
    "/diagnostics",
    "/vehicle/pose",  # the replayed ascent, on the same clock as the outputs
)


class DemoError(Exception):
    """Something the demo cannot go on without; the message says what."""


def _log(message: str) -> None:
    print(f"[{PROG}] {message}", flush=True)


def demo_environment() -> dict[str, str]:
    """This process's environment with DDS kept local and the package's discovery profile."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    profile = resources.files("tumble_ros").joinpath("data/fastdds_localhost.xml")
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(profile))
    env.setdefault("NUMBA_THREADING_LAYER", "omp")
    return env


def predictor_command() -> list[str]:
    """The node's executable and shipped parameter file, the way ``ros2 run`` finds them."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix

        prefix = Path(get_package_prefix("tumble_ros"))
        executable = prefix / "lib" / "tumble_ros" / "predictor"
        params = prefix / "share" / "tumble_ros" / "config" / "predictor.yaml"
        if executable.is_file() and params.is_file():
            return [str(executable), "--ros-args", "--params-file", str(params)]
    except (ImportError, PackageNotFoundError, ValueError, KeyError):
        pass
    found = shutil.which("predictor")
    if found is None:
        raise DemoError("no predictor executable: build with colcon (source scripts/setup_env.sh)")
    params_file = resources.files("tumble_ros").joinpath("data/predictor.yaml")
    return [found, "--ros-args", "--params-file", str(params_file)]


def _stop(process: subprocess.Popen[Any] | None, name: str, timeout: float = 15.0) -> None:
    if process is None or process.poll() is not None:
        return
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        _log(f"{name} did not stop on SIGINT; killing it")
        process.kill()
        process.wait(timeout=5.0)


def _wait_for_forecast(env: dict[str, str], timeout_s: float) -> dict[str, Any]:
    """Subscribe to the audit trail and return the first record that forecast a fall."""
    # rclpy reads the DDS environment when it initialises: set it first
    os.environ.update(
        {
            k: env[k]
            for k in (
                "ROS_AUTOMATIC_DISCOVERY_RANGE",
                "ROS_DOMAIN_ID",
                "RMW_IMPLEMENTATION",
                "FASTRTPS_DEFAULT_PROFILES_FILE",
            )
        }
    )
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    records: list[dict[str, Any]] = []
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("tumble_demo_watch", context=context)
    try:
        qos = QoSProfile(
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )

        def on_record(msg: String) -> None:
            records.append(json.loads(msg.data))

        node.create_subscription(String, "debris/forecast", on_record, qos)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.2)
            forecasts = [r for r in records if r.get("status") in ("ok", "no_impact")]
            # the stamped termination is the flight's own instant (deterministic in replay)
            stamped = [r for r in forecasts if r.get("source") == "stamped"]
            if stamped:
                return stamped[-1]
            if forecasts and time.monotonic() > deadline - timeout_s + 5.0:
                return forecasts[-1]
        raise DemoError(f"no forecast within {timeout_s:.0f} s (records seen: {len(records)})")
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def _wait_until_active(node: subprocess.Popen[Any], log: Path, timeout_s: float) -> None:
    """Until the node says it is active (``ready:``): it takes state and terminations from its
    start, but forecasts them only once configured and active."""
    deadline = time.monotonic() + timeout_s
    while "ready:" not in log.read_text(errors="replace"):
        if node.poll() is not None or time.monotonic() > deadline:
            raise DemoError(f"the predictor node did not become active (see {log})")
        time.sleep(0.1)


def demo_parameters(
    limits: str, population: str, footprint_members: int | None = None
) -> dict[str, Any]:
    """The node's parameters in the demo: the shipped ones, with ``limits`` and
    ``population`` as ``limits.geojson`` and ``risk.population_geojson``, and
    ``footprint_members`` (None: the shipped value) as ``footprint.ensemble_size``.

    Raises
    ------
    DemoError
        If either file cannot be used (the message names the parameter).
    """
    from tumble_ros.forecast.limits import limits_from_parameters
    from tumble_ros.forecast.risk import risk_from_parameters
    from tumble_ros.parameters import default_parameters

    params = dict(default_parameters())
    params["limits.geojson"] = limits
    params["risk.population_geojson"] = population
    if footprint_members is not None:
        params["footprint.ensemble_size"] = int(footprint_members)
    try:  # refused here in one line rather than by the node in its log
        limits_from_parameters(params)
        risk_from_parameters(params)
    except ValueError as exc:  # LimitsError, PopulationError
        raise DemoError(str(exc)) from None
    return params


def _node_overrides(params: dict[str, Any], audit: Path) -> list[str]:
    """The node's ``-p`` arguments: sim time, the demo's files and footprint size, its own
    audit file."""
    overrides = {
        "use_sim_time": "true",
        "footprint.ensemble_size": str(params["footprint.ensemble_size"]),
        "limits.geojson": f"'{params['limits.geojson']}'",
        "risk.population_geojson": f"'{params['risk.population_geojson']}'",
        "audit.path": str(audit),
    }
    return [arg for name, value in overrides.items() for arg in ("-p", f"{name}:={value}")]


def run_pipeline(
    bag: Path, out: Path, rate: float, timeout_s: float, params: dict[str, Any]
) -> dict[str, Any]:
    """Node, recorder and replay as separate processes; returns the forecast record."""
    env = demo_environment()
    out.mkdir(parents=True, exist_ok=True)
    recorded = out / "demo_outputs"
    if recorded.exists():
        shutil.rmtree(recorded)
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    python = sys.executable
    node = recorder = None
    try:
        _log(f"starting the predictor node (ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']})")
        node = subprocess.Popen(
            # the demo's records in a file of its own, beside its logs
            [*predictor_command(), *_node_overrides(params, logs / "audit.jsonl")],
            env=env,
            stdout=open(logs / "predictor.log", "w"),
            stderr=subprocess.STDOUT,
        )
        _log("recording the outputs to " + str(recorded))
        recorder = subprocess.Popen(
            [python, "-m", "tumble_ros.cli.record", str(recorded), *OUTPUT_TOPICS, "--quiet"],
            env=env,
            stdout=open(logs / "record.log", "w"),
            stderr=subprocess.STDOUT,
        )
        # the recorder subscribes meanwhile: it has the flight from its first sample
        _wait_until_active(node, logs / "predictor.log", timeout_s=120.0)
        _log(f"replaying {bag} at {rate:g}x real time, on the bag's clock")
        replay = subprocess.run(
            [
                python,
                "-m",
                "tumble_ros.cli.replay",
                str(bag),
                "--clock",
                "--rate",
                str(rate),
                "--wait-for-subscribers",
                "60",
            ],
            env=env,
            stdout=open(logs / "replay.log", "w"),
            stderr=subprocess.STDOUT,
            timeout=timeout_s,
        )
        if replay.returncode != 0:
            raise DemoError(f"tumble-replay failed (see {logs / 'replay.log'})")
        if node.poll() is not None:
            raise DemoError(f"the predictor node stopped (see {logs / 'predictor.log'})")
        record = _wait_for_forecast(env, timeout_s=30.0)
        time.sleep(1.5)  # let the recorder take the latched outputs of the forecast
        return record
    finally:
        _stop(recorder, "tumble-record")
        _stop(node, "predictor")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--bag", type=Path, default=None, help="flight bag (default: bundled)")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output directory")
    parser.add_argument(
        "--rate",
        type=float,
        default=DEFAULT_RATE,
        help="replay rate factor, on the bag's clock (default: %(default)g)",
    )
    parser.add_argument("--timeout", type=float, default=150.0, help="replay time limit, s")
    parser.add_argument(
        "--limits",
        default=DEFAULT_LIMITS,
        metavar="FILE",
        help="limits.geojson of the node (a bare name: a shipped file; '': none; default: "
        "%(default)s)",
    )
    parser.add_argument(
        "--population",
        default=DEFAULT_POPULATION,
        metavar="FILE",
        help="risk.population_geojson of the node (default: %(default)s)",
    )
    parser.add_argument(
        "--footprint-members",
        type=int,
        default=None,
        metavar="N",
        help="footprint.ensemble_size of the node (default: the shipped value); fewer members "
        "keep the rolling footprint closer to the replay on a busy machine",
    )
    args = parser.parse_args(argv)
    if args.footprint_members is not None and args.footprint_members < 1:
        parser.error(f"--footprint-members: must be >= 1 (got {args.footprint_members})")
    if not args.rate > 0.0:
        parser.error(f"--rate: must be > 0 (got {args.rate:g})")
    bag = args.bag or demo_flight_path()
    started = time.monotonic()
    try:
        params = demo_parameters(args.limits, args.population, args.footprint_members)
        record = run_pipeline(bag, args.out, args.rate, args.timeout, params)
        from tumble_ros.report.demo_report import write_demo_report

        summary = write_demo_report(bag, args.out / "demo_outputs", args.out, record, params)
    except (DemoError, BagError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except subprocess.TimeoutExpired:
        print(f"{PROG}: error: the replay took longer than {args.timeout:g} s", file=sys.stderr)
        return 2
    print(summary)
    _log(f"done in {time.monotonic() - started:.0f} s; results in {args.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
