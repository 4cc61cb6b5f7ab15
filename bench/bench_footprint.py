"""Time per footprint refresh against member-by-member scipy, in one run.

For N = 256, 1000, 2000 (the live default), 4000, 10000 members (exact model on the
configured earth, the round Earth by default, integrated at ``footprint.rtol``; default
dispersions: the pieces of the default debris catalogue; the default vehicle climbing through
2 km): time per refresh of the rolling footprint (sampling, integration, the (containment,
confidence) footprint and the union together; median and p95 over repeated refreshes of a
moving state, each with its own seed), members per second, and the same ensemble integrated
member by member with ``solve_ivp`` RK45 at its default tolerances (rtol 1e-3, the same 3-D
right-hand side) as the baseline: the ratio of the rates, and that ratio per core (the batch
kernel runs on numba's threads, the baseline on one). The sampling's, the integration's and
the footprint method's own times, the confidence achieved, the area and the mean steps per
member are printed beside, then the CPU time of a refresh (every thread's) and the ratio of
CPU time per member against the baseline's: on a loaded machine these move less than the wall
times.

Under each table, what integrating at ``footprint.rtol`` rather than ``model.rtol`` costs, on
the largest ensemble: the impacts' distances between the two (median, 99th percentile,
largest) and the symmetric difference of their footprints, beside that of the footprint of
another ensemble of the same size (the sampling error the tolerance is weighed against). The
same table for the intact vehicle (``ensemble.debris_catalogue: ""``, no breakup) follows.

    python bench/bench_footprint.py [--refreshes 20] [--baseline-members 300] [--set KEY=VALUE]
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np

from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.ensemble import EnsembleMembers, sample_members
from tumble_ros.forecast.footprint import containment_polygon
from tumble_ros.forecast.live_footprint import (
    FootprintSettings,
    FootprintTracker,
    footprint_model,
)
from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
from tumble_ros.forecast.world_fall import integrate_ensemble, planar_initial_conditions
from tumble_ros.parameters import ParameterValue, default_parameters, parse_assignment
from tumble_ros.physics import FallModel, layout
from tumble_ros.physics.reference import reference_impact, reference_release

SIZES = (256, 1000, 2000, 4000, 10000)


def climbing_state(stamp_s: float) -> VehicleState:
    """The default vehicle 150 m/s up at 80 deg, moving along its path with time."""
    gamma = math.radians(80.0)
    velocity = 150.0 * np.array([math.cos(gamma), 0.0, math.sin(gamma)])
    return VehicleState(
        stamp_s=stamp_s,
        position_m=np.array([0.0, 0.0, 2000.0]) + velocity * stamp_s,
        velocity_m_s=velocity,
        orientation_xyzw=quaternion_from_heading_pitch(0.0, gamma + math.radians(5.0)),
        angular_velocity_rad_s=np.zeros(3),
    )


def _baseline_rate(model: FallModel, members: EnsembleMembers) -> tuple[float, float]:
    """Members per second of solve_ivp RK45 (default tolerances) member by member, one core:
    per second of wall time and per second of the process's CPU time."""

    def one(i: int) -> None:
        if model.uses_3d:
            reference_release(
                model, members.release[i], members.params[i : i + 1], method="RK45", rtol=1e-3
            )
        else:
            states = planar_initial_conditions(model, members)
            reference_impact(model, states[i], members.params[i], method="RK45", rtol=None)

    one(0)  # compile and first-touch outside the timing
    started = time.perf_counter()
    cpu_started = time.process_time()
    for i in range(members.size):
        one(i)
    cpu = time.process_time() - cpu_started
    return members.size / (time.perf_counter() - started), members.size / cpu


def table(params: dict[str, ParameterValue], args: argparse.Namespace, label: str) -> None:
    model = FallModel.from_parameters(params)
    dispersions = Dispersions.from_parameters(params)
    settings = FootprintSettings.from_parameters(params)
    seed = int(params["ensemble.seed"])
    # warm-up: compile (cached) and first-touch outside the timing
    FootprintTracker(settings.window_s).refresh(
        model, climbing_state(0.0), dispersions, 64, seed, settings
    )
    members = sample_members(model, climbing_state(0.0), dispersions, args.baseline_members, seed)
    baseline_rate, baseline_cpu_rate = _baseline_rate(model, members)
    cores = int(numba.get_num_threads())
    print(
        f"{label}: {model.settings.earth} Earth, exact model at footprint.rtol "
        f"{footprint_model(model, settings).settings.rtol:g}; batch kernel on {cores} numba "
        "threads, scipy baseline on one"
    )
    print(
        f"{'N':>6} {'median ms':>10} {'p95 ms':>8} {'members/s':>10} {'scipy/s':>8} "
        f"{'ratio':>7} {'per core':>8} {'area km^2':>10} {'confidence':>10} "
        f"{'sample':>7} {'integrate':>9} {'footprint':>9} {'union':>6} {'steps':>7} "
        f"{'cpu ms':>8} {'cpu ratio':>9}"
    )
    for n in SIZES:
        tracker = FootprintTracker(settings.window_s)
        times = []
        cpu_times = []
        parts = []
        area = confidence = 0.0
        for k in range(args.refreshes):
            state = climbing_state(0.5 * k)
            started = time.perf_counter()
            sample_members(model, state, dispersions, n, seed)
            sampling = time.perf_counter() - started
            cpu_started = time.process_time()
            refresh = tracker.refresh(model, state, dispersions, n, seed, settings)
            cpu_times.append(time.process_time() - cpu_started)
            times.append(refresh.total_time_s)
            parts.append(
                (
                    sampling,
                    refresh.current.ensemble_time_s - sampling,
                    refresh.current.hull_time_s,
                    refresh.union_time_s,
                )
            )
            area = refresh.current.footprint.area_m2
            confidence = refresh.current.footprint.confidence_achieved
        steps = _mean_steps(footprint_model(model, settings), dispersions, n, seed)
        times_ms = np.array(times) * 1e3
        median = float(np.median(times_ms))
        parts_ms = np.median(np.array(parts), axis=0) * 1e3
        rate = n / (median / 1e3)
        ratio = rate / baseline_rate
        cpu = float(np.median(cpu_times))
        print(
            f"{n:>6} {median:>10.1f} {np.percentile(times_ms, 95):>8.1f} {rate:>10.0f} "
            f"{baseline_rate:>8.0f} {ratio:>6.1f}x {ratio / cores:>7.1f}x {area / 1e6:>10.2f} "
            f"{confidence:>10.3f} {parts_ms[0]:>7.1f} {parts_ms[1]:>9.1f} {parts_ms[2]:>9.1f} "
            f"{parts_ms[3]:>6.1f} {steps:>7.1f} {cpu * 1e3:>8.1f} "
            f"{n / cpu / baseline_cpu_rate:>8.1f}x"
        )
    _tolerance_cost(model, dispersions, settings, SIZES[-1], seed)
    print()


def _tolerance_cost(
    model: FallModel, dispersions: Dispersions, settings: FootprintSettings, n: int, seed: int
) -> None:
    """What footprint.rtol changes against model.rtol, on one ensemble of n members."""
    loose = footprint_model(model, settings)
    if loose is model:
        return
    members = sample_members(model, climbing_state(0.0), dispersions, n, seed)
    tight = integrate_ensemble(model, members).impact_enu_m
    rough = integrate_ensemble(loose, members).impact_enu_m
    moved = np.linalg.norm(rough - tight, axis=1)
    moved = moved[np.isfinite(moved)]

    def polygon(points: np.ndarray):  # type: ignore[no-untyped-def]
        return containment_polygon(
            points[1:, :2], settings.containment, settings.confidence, margin_m=settings.margin_m
        ).polygon

    exact, approximate = polygon(tight), polygon(rough)
    changed = exact.symmetric_difference(approximate).area / exact.area
    # the yardstick: how much the footprint moves between two ensembles of the same size
    other = sample_members(model, climbing_state(0.0), dispersions, n, seed + 1)
    resampled = polygon(integrate_ensemble(model, other).impact_enu_m)
    sampling = exact.symmetric_difference(resampled).area / exact.area
    print(
        f"footprint.rtol {loose.settings.rtol:g} against model.rtol {model.settings.rtol:g} "
        f"(N = {n}): impacts moved median {np.median(moved):.3f} m, p99 "
        f"{np.percentile(moved, 99):.2f} m, largest {moved.max():.1f} m; footprint area "
        f"{approximate.area / 1e6:.3f} against {exact.area / 1e6:.3f} km^2, symmetric "
        f"difference {100 * changed:.2f} % of it (another ensemble's footprint at model.rtol: "
        f"{100 * sampling:.2f} %)"
    )


def _mean_steps(model: FallModel, dispersions: Dispersions, n: int, seed: int) -> float:
    """Mean accepted steps per member of one ensemble (what the integration time scales with)."""
    members = sample_members(model, climbing_state(0.0), dispersions, n, seed)
    if model.uses_3d:
        return float(model.integrate_releases(members.release, members.params).steps.mean())
    result = model.integrate_members(planar_initial_conditions(model, members), members.params)
    return float(result.out[:, layout.O_STEPS].mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refreshes", type=int, default=20)
    parser.add_argument("--baseline-members", type=int, default=300)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    params = default_parameters()
    for assignment in args.set:
        name, value = parse_assignment(assignment)
        params[name] = value
    table(params, args, "default dispersions (the breakup catalogue)")
    table({**params, "ensemble.debris_catalogue": ""}, args, "the intact vehicle, no breakup")
    print(
        "targets (exact model, default dispersions, the footprint method included): "
        "N = 1000 <= 30 ms, N = 10000 <= 150 ms"
    )


if __name__ == "__main__":
    main()
