"""Safety-area study throughput on a local Dask cluster of 1 and 2 workers, and the speed-up.

The study: a 60 s ascent of the default vehicle (the flight generator's ascent model, sampled at
10 Hz and written as a trajectory CSV), a termination every 0.5 s (121 times) and 1000 members
each: 121,000 member trajectories, with the default dispersions and footprint settings. For each
worker count: the time to start the cluster and load the physics in its workers (not counted),
then the study's wall time and member trajectories per second; then the speed-up of 2 workers
over 1. The same study in this process (numba's own threads, no Dask) is the reference, and every
run's safety area must equal it bit for bit.

    python bench/bench_safety_area.py [--members 1000] [--every 0.5] [--duration 60]
                                      [--batch-size 4] [--workers 1 2] [--no-in-process]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
# The source tree first, as the tests do. The physics is imported inside the functions only: a
# Dask worker process re-imports this script, and numba must load there after the worker's
# NUMBA_NUM_THREADS=1 is set.
sys.path.insert(0, str(REPO_ROOT))


def write_ascent_csv(directory: Path, duration_s: float, rate_hz: float = 10.0) -> Path:
    """The default vehicle's ascent (tumble_ros.forecast.ascent) as a trajectory CSV."""
    from tumble_ros.forecast.ascent import AscentProfile, simulate_ascent
    from tumble_ros.parameters import default_parameters
    from tumble_ros.study.trajectory_io import write_csv_trajectory

    ascent = simulate_ascent(
        AscentProfile.from_parameters(default_parameters()), duration_s, rate_hz
    )
    return write_csv_trajectory(
        directory / "ascent.csv",
        ascent.time_s,
        ascent.position_m,
        ascent.velocity_m_s,
        ascent.orientation_xyzw,
        ascent.angular_velocity_rad_s,
    )


def _warm_up() -> int:
    """Load the physics and its compiled kernels in a worker (a 2-member forecast)."""
    import numpy as np

    from tumble_ros.forecast.dispersions import Dispersions
    from tumble_ros.forecast.live_footprint import FootprintSettings, ensemble_footprint
    from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
    from tumble_ros.parameters import default_parameters
    from tumble_ros.physics import FallModel
    from tumble_ros.study.batch import _limit_numba_threads

    _limit_numba_threads(1)
    params = default_parameters()
    state = VehicleState(
        0.0,
        np.array([0.0, 0.0, 2000.0]),
        np.array([30.0, 0.0, 150.0]),
        quaternion_from_heading_pitch(0.0, 1.4),
        np.zeros(3),
    )
    debris = ensemble_footprint(
        FallModel.from_parameters(params),
        state,
        Dispersions.from_parameters(params),
        8,
        0,
        FootprintSettings.from_parameters(params),
    )
    return debris.impacts.size


def _run(study: Any, batch_size: int, client: Any, repeats: int = 1) -> tuple[float, Any]:
    """The best wall time of ``repeats`` runs (the machine may be shared), and a result."""
    from tumble_ros.study.safety_area import run_study

    best, result = float("inf"), None
    for _ in range(repeats):
        started = time.perf_counter()
        run = run_study(study, batch_size=batch_size, client=client)
        wall = time.perf_counter() - started
        if wall < best:
            best, result = wall, run
    return best, result


def _busy_s(result: Any) -> float:
    """Time spent forecasting and drawing footprints (summed over the times), s."""
    return sum(footprint.solve_time_s for footprint in result.footprints)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=1000)
    parser.add_argument("--every", type=float, default=0.5)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--batch-size", type=int, default=4)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--no-in-process", action="store_true")
    args = parser.parse_args()

    from tumble_ros.parameters import default_parameters
    from tumble_ros.study.safety_area import SafetyAreaStudy, dask_client
    from tumble_ros.study.trajectory_io import read_trajectory

    with tempfile.TemporaryDirectory() as scratch:
        trajectory = read_trajectory(write_ascent_csv(Path(scratch), args.duration))
    study = SafetyAreaStudy(trajectory, default_parameters(), args.every, args.members)
    total = len(study.terminations) * args.members
    print(
        f"study: {len(study.terminations)} termination times x {args.members} members = "
        f"{total} trajectories, batches of {args.batch_size}"
    )
    print(f"{'run':<22} {'setup s':>8} {'wall s':>8} {'traj/s':>10} {'busy':>6} {'area km^2':>11}")

    reference_area = None
    if not args.no_in_process:
        _run(SafetyAreaStudy(trajectory, default_parameters(), args.every, 2), 64, None)
        wall, result = _run(study, args.batch_size, None, args.repeats)
        reference_area = result.area_m2
        print(
            f"{'in process (no Dask)':<22} {'':>8} {wall:8.2f} {total / wall:10.0f} "
            f"{_busy_s(result) / wall:6.0%} {result.area_m2 / 1e6:11.3f}"
        )

    walls: dict[int, float] = {}
    for workers in args.workers:
        started = time.perf_counter()
        with dask_client(workers=workers) as client:
            client.run(_warm_up)
            setup = time.perf_counter() - started
            wall, result = _run(study, args.batch_size, client, args.repeats)
        walls[workers] = wall
        label = f"Dask, {workers} worker{'s' if workers > 1 else ''}"
        # busy: the workers' share of the wall time spent forecasting
        print(
            f"{label:<22} {setup:8.2f} {wall:8.2f} {total / wall:10.0f} "
            f"{_busy_s(result) / (workers * wall):6.0%} {result.area_m2 / 1e6:11.3f}"
        )
        if reference_area is None:
            reference_area = result.area_m2
        elif result.area_m2 != reference_area:
            raise SystemExit(f"{label}: area {result.area_m2!r} differs from {reference_area!r}")
    if 1 in walls:
        for workers, wall in walls.items():
            if workers != 1:
                print(f"speed-up of {workers} workers over 1: {walls[1] / wall:.2f}x")


if __name__ == "__main__":
    main()
