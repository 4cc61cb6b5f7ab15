"""Throughput and accuracy of the batch integrators against scipy, in one run.

1. For N = 1, 100, 1000, 10000 members of a mixed set (masses log-uniform 1 t to 1000 t,
   C_D0 from 0.025 to 2, alpha0 around the circle, alphadot0 within +-2 deg/s, the rest of
   the first base configuration), the planar models (a flat Earth in still air):

   - trajectories per second of the batch kernel (best of a few repetitions);
   - the same members integrated one by one with ``solve_ivp`` RK45 at its default
     tolerances (the paper's ODE45 route), on one core and on every core (one process per
     core, ``scipy_baseline.py``), and the ratios of the rates: the batch kernel uses every
     core, so the second ratio compares like with like;
   - the worst impact-point difference of each against DOP853 at rtol 1e-10.

2. The same mixed set released eastwards on the round, rotating Earth (the 3-D tumbling
   body, ``model.earth: round``): trajectories per second, the ratio to the flat model's on
   the same members, and the worst distance to DOP853 at rtol 1e-10 of the same model; then
   the ratio again on one thread by CPU time, which a loaded machine moves least.

3. A high-altitude set: releases from 20 to 150 km at 0.5 to 3 km/s (flight-path angle 0 to
   45 deg, any azimuth and attitude), of the set's debris classes (``HIGH_SET_FRACTIONS``:
   mass fractions 1, 0.3 and 0.05 of the vehicle, geometrically similar pieces, the classes the
   ensemble had when the set's targets were set): the solve time of 10,000 members on the
   round Earth and on the flat one, and every member's distance to DOP853 at rtol 1e-10 of
   the round model against max(0.5 m, 1e-5 of its range).

Start-up (imports and the cached compilation) is measured in a fresh interpreter. The load
average is printed first: the machine may be shared, and only ratios within one run compare.

    python bench/bench_core.py            # full run (tens of minutes: every reference)
    python bench/bench_core.py --quick    # references on subsets only
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time

import numpy as np
from scipy_baseline import ScipyPool

from tumble_ros.parameters import default_parameters
from tumble_ros.physics import BASE_CONFIGURATION, FallModel, layout
from tumble_ros.physics.reference import reference_impact
from tumble_ros.physics.release import releases_from_planar

SIZES = (1, 100, 1000, 10000)
HIGH_ALTITUDE_MEMBERS = 10000

STARTUP_SNIPPET = """
import time
t0 = time.perf_counter()
import numpy as np
from tumble_ros.parameters import default_parameters
from tumble_ros.physics import BASE_CONFIGURATION, FallModel
from tumble_ros.physics.release import release_from_planar, releases_from_planar
states = np.tile(BASE_CONFIGURATION.as_array(), (4, 1))
for kind in ("exact", "free_fall"):
    model = FallModel.from_parameters(dict(default_parameters(), **{"model.kind": kind}))
    model.forecast(BASE_CONFIGURATION)
    model.integrate_members(states)
    if model.uses_3d:
        model.forecast_release(release_from_planar(BASE_CONFIGURATION, 90.0, model))
        model.integrate_releases(releases_from_planar(model, states, 90.0))
print(time.perf_counter() - t0)
"""


def mixed_members(model: FallModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Initial conditions and parameters of n members of the mixed set."""
    rng = np.random.default_rng(seed)
    states = np.tile(BASE_CONFIGURATION.as_array(), (n, 1))
    states[:, 0] = rng.uniform(-math.pi, math.pi, n)
    states[:, 1] = np.radians(rng.uniform(-2.0, 2.0, n))
    params = np.repeat(model.parameter_row()[None, :], n, axis=0)
    mass = np.exp(rng.uniform(math.log(1e3), math.log(1e6), n))
    params[:, layout.P_MASS] = mass
    params[:, layout.P_INERTIA] = mass * model.body.radius_of_gyration_m**2
    params[:, layout.P_CD0] = rng.uniform(0.025, 2.0, n)
    return states, params


#: The high-altitude set's debris classes: mass fractions of the vehicle and their weights (the
#: fragment classes the ensemble had when the set's targets were set; the ensemble now draws
#: the pieces of ensemble.debris_catalogue).
HIGH_SET_FRACTIONS = (1.0, 0.3, 0.05)
HIGH_SET_WEIGHTS = (0.5, 0.3, 0.2)


def high_altitude_members(
    model: FallModel, n: int, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Planar initial conditions (n, 6), azimuths (deg) and parameters of the high set.

    Each member is one piece of the set's debris classes (`HIGH_SET_FRACTIONS`), drawn with
    their weights: mass fraction f, length and radius of gyration ~ f^(1/3), area ~ f^(2/3)
    (geometric similarity).
    """
    rng = np.random.default_rng(seed)
    states = np.zeros((n, 6))
    states[:, 0] = rng.uniform(-math.pi, math.pi, n)
    states[:, 1] = np.radians(rng.uniform(-2.0, 2.0, n))
    states[:, 2] = rng.uniform(500.0, 3000.0, n)
    states[:, 3] = np.radians(rng.uniform(0.0, 45.0, n))
    states[:, 5] = rng.uniform(20e3, 150e3, n)
    azimuth = rng.uniform(0.0, 360.0, n)
    fractions = np.asarray(HIGH_SET_FRACTIONS)
    weights = np.asarray(HIGH_SET_WEIGHTS)
    f = fractions[rng.choice(fractions.size, size=n, p=weights / weights.sum())]
    params = np.repeat(model.parameter_row()[None, :], n, axis=0)
    params[:, layout.P_MASS] *= f
    params[:, layout.P_LENGTH] *= np.cbrt(f)
    params[:, layout.P_AREA] *= np.cbrt(f) ** 2
    params[:, layout.P_INERTIA] *= f * np.cbrt(f) ** 2
    return states, azimuth, params


def startup_seconds() -> float:
    """Imports plus (cached) compilation, in a fresh interpreter; the second of two runs."""
    for _ in range(2):  # the first run may have to fill the cache
        result = subprocess.run(
            [sys.executable, "-c", STARTUP_SNIPPET], capture_output=True, text=True, check=True
        )
    return float(result.stdout.strip().splitlines()[-1])


def best_time(run, repetitions: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repetitions):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return min(times)


def best_cpu_time(run, repetitions: int) -> float:  # type: ignore[no-untyped-def]
    """The least CPU time of the process over the repetitions, s: on a loaded machine it moves
    less than the wall time (a thread that waits for a core costs no CPU time)."""
    times = []
    for _ in range(repetitions):
        started = time.process_time()
        run()
        times.append(time.process_time() - started)
    return min(times)


def planar_section(args: argparse.Namespace) -> None:
    header = (
        f"{'model':<10} {'N':>6} {'batch traj/s':>13} {'rk45 traj/s':>12} {'ratio':>7} "
        f"{'rk45 x' + str(os.cpu_count()) + ' traj/s':>15} {'ratio':>7} "
        f"{'worst |dX| m':>13} {'rk45 |dX| m':>12} {'ms (N)':>9}"
    )
    for kind in ("exact", "free_fall"):
        model = FallModel.from_parameters(
            dict(default_parameters(), **{"model.kind": kind, "model.earth": "flat"})
        )
        warm_states, warm_params = mixed_members(model, 8, 0)
        model.integrate_members(warm_states, warm_params)  # compile outside the timing
        reference_impact(model, warm_states[0], warm_params[0], method="RK45", rtol=None)
        print(header)
        with ScipyPool(model) as pool:
            for n in SIZES:
                states, params = mixed_members(model, n, args.seed + n)
                result = model.integrate_members(states, params)
                seconds = best_time(
                    lambda m=model, s=states, p=params: m.integrate_members(s, p),
                    3 if n >= 1000 else 7,
                )
                n_ref = n if not args.quick else min(n, 200)
                started = time.perf_counter()
                rk45 = [
                    reference_impact(model, states[i], params[i], method="RK45", rtol=None)
                    for i in range(n_ref)
                ]
                rk45_seconds = (time.perf_counter() - started) / n_ref
                x_pool, _, pool_seconds = pool.planar(states[:n_ref], params[:n_ref])
                x_ref, _, _ = pool.planar(
                    states[:n_ref], params[:n_ref], method="DOP853", rtol=1e-10
                )
                worst = float(np.max(np.abs(result.out[:n_ref, layout.O_X] - x_ref)))
                worst_rk45 = float(np.max(np.abs(np.array([r.impact_x_m for r in rk45]) - x_ref)))
                assert np.allclose(x_pool, [r.impact_x_m for r in rk45], rtol=1e-12)
                failed = int(np.count_nonzero(~result.impacted))
                rate = n / seconds
                pool_rate = n_ref / pool_seconds
                print(
                    f"{kind:<10} {n:>6} {rate:>13.0f} {1.0 / rk45_seconds:>12.0f} "
                    f"{rate * rk45_seconds:>6.1f}x {pool_rate:>15.0f} {rate / pool_rate:>6.1f}x "
                    f"{worst:>13.4f} {worst_rk45:>12.3f} {seconds * 1e3:>9.2f}"
                    + (f"  ({failed} without impact)" if failed else "")
                )
        print()
    print(
        "targets: worst |dX| <= 0.5 m for every member; exact model >= 40x at N = 1000 and "
        ">= 80x at N = 10000 (one core of scipy); N = 1 <= 5 ms; start-up < 2 s"
    )
    print()


def round_section(args: argparse.Namespace) -> None:
    params_all = default_parameters()
    flat = FallModel.from_parameters(dict(params_all, **{"model.earth": "flat"}))
    round_model = FallModel.from_parameters(dict(params_all, **{"model.earth": "round"}))
    warm_states, warm_params = mixed_members(flat, 8, 0)
    flat.integrate_members(warm_states, warm_params)
    round_model.integrate_releases(
        releases_from_planar(round_model, warm_states, 90.0, warm_params), warm_params
    )
    print("round Earth, exact model, the mixed set released eastwards (3-D tumbling body)")
    print(
        f"{'N':>6} {'round traj/s':>13} {'flat traj/s':>12} {'round/flat':>11} "
        f"{'steps round':>12} {'steps flat':>11} {'worst |d| m':>12} {'ms (N)':>9} "
        f"{'cpu round/flat':>15}"
    )
    with ScipyPool(round_model) as pool:
        for n in SIZES:
            states, params = mixed_members(flat, n, args.seed + n)
            release = releases_from_planar(round_model, states, 90.0, params)
            result = round_model.integrate_releases(release, params)
            planar = flat.integrate_members(states, params)
            round_seconds = flat_seconds = math.inf
            for _ in range(5 if n >= 1000 else 9):  # interleaved: the same load for both
                round_seconds = min(
                    round_seconds,
                    best_time(lambda r=release, p=params: round_model.integrate_releases(r, p), 1),
                )
                flat_seconds = min(
                    flat_seconds,
                    best_time(lambda s=states, p=params: flat.integrate_members(s, p), 1),
                )
            # the same on one thread, by CPU time: the ratio that a loaded machine moves least
            round_cpu = flat_cpu = math.inf
            for _ in range(3 if n >= 1000 else 9):
                round_cpu = min(
                    round_cpu,
                    best_cpu_time(
                        lambda r=release, p=params: round_model.integrate_releases(
                            r, p, parallel=False
                        ),
                        1,
                    ),
                )
                flat_cpu = min(
                    flat_cpu,
                    best_cpu_time(
                        lambda s=states, p=params: flat.integrate_members(s, p, parallel=False), 1
                    ),
                )
            n_ref = n if not args.quick else min(n, 200)
            reference, _, _ = pool.releases(release[:n_ref], params[:n_ref], rtol=1e-10)
            worst = float(np.max(np.linalg.norm(result.impact_enu_m[:n_ref] - reference, axis=1)))
            print(
                f"{n:>6} {n / round_seconds:>13.0f} {n / flat_seconds:>12.0f} "
                f"{flat_seconds / round_seconds:>10.2f}x "
                f"{result.out[:, layout.Q_STEPS].mean():>12.1f} "
                f"{planar.out[:, layout.O_STEPS].mean():>11.1f} {worst:>12.4f} "
                f"{round_seconds * 1e3:>9.2f} {flat_cpu / round_cpu:>14.2f}x"
            )
    print("targets: round/flat >= 0.75x; worst |d| <= 0.5 m")
    print()


def high_altitude_section(args: argparse.Namespace) -> None:
    params_all = default_parameters()
    flat = FallModel.from_parameters(dict(params_all, **{"model.earth": "flat"}))
    round_model = FallModel.from_parameters(dict(params_all, **{"model.earth": "round"}))
    n = HIGH_ALTITUDE_MEMBERS
    states, azimuth, params = high_altitude_members(flat, n, args.seed)
    release = releases_from_planar(round_model, states, azimuth, params)
    round_model.integrate_releases(release[:8], params[:8])
    flat.integrate_members(states[:8], params[:8])
    result = round_model.integrate_releases(release, params)
    planar = flat.integrate_members(states, params)
    round_seconds = flat_seconds = math.inf
    for _ in range(5):  # interleaved: the same load for both
        round_seconds = min(
            round_seconds, best_time(lambda: round_model.integrate_releases(release, params), 1)
        )
        flat_seconds = min(
            flat_seconds, best_time(lambda: flat.integrate_members(states, params), 1)
        )
    n_ref = n if not args.quick else 500
    with ScipyPool(round_model) as pool:
        reference, _, ref_seconds = pool.releases(release[:n_ref], params[:n_ref], rtol=1e-10)
    ground_range = np.linalg.norm(reference[:, :2] - release.position_enu_m[:n_ref, :2], axis=1)
    miss = np.linalg.norm(result.impact_enu_m[:n_ref] - reference, axis=1)
    allowed = np.maximum(0.5, 1e-5 * ground_range)
    worst = int(np.argmax(miss / allowed))
    print(
        f"high-altitude set: {n} members, 20-150 km, 0.5-3 km/s, debris classes "
        f"{list(HIGH_SET_FRACTIONS)}"
    )
    print(
        f"  solve time round {round_seconds:.3f} s, flat {flat_seconds:.3f} s "
        f"(round/flat {round_seconds / flat_seconds:.2f}); mean steps round "
        f"{result.out[:, layout.Q_STEPS].mean():.1f}, flat {planar.out[:, layout.O_STEPS].mean():.1f}; "
        f"{int(np.count_nonzero(~result.impacted))} without impact"
    )
    print(
        f"  against DOP853 rtol 1e-10 ({n_ref} members, {ref_seconds:.0f} s on "
        f"{os.cpu_count()} processes): worst miss / max(0.5 m, 1e-5 range) = "
        f"{miss[worst] / allowed[worst]:.3f} ({miss[worst]:.3f} m at {ground_range[worst] / 1e3:.0f} km), "
        f"{int(np.count_nonzero(miss > allowed))} members over, median miss {np.median(miss):.4f} m"
    )
    print("  targets: round <= 0.6 s on the development machine (flat about 0.35 s); none over")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="references on subsets only")
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument(
        "--only", choices=("planar", "round", "high"), help="run one section (all by default)"
    )
    args = parser.parse_args()

    load = os.getloadavg()
    print(
        f"{os.cpu_count()} cores, load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} "
        "(a shared machine slows every figure; the ratios within this run are what compare)"
    )
    print(f"start-up (imports + cached compilation, fresh interpreter): {startup_seconds():.2f} s")
    print()
    if args.only in (None, "planar"):
        planar_section(args)
    if args.only in (None, "round"):
        round_section(args)
    if args.only in (None, "high"):
        high_altitude_section(args)


if __name__ == "__main__":
    main()
