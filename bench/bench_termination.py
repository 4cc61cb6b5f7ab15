"""The forecast layer's share of a termination's latency, in one run: no ROS, no messages.

For the default vehicle climbing through 2 km (and a state high in the ascent: 60 km at
1.5 km/s), on the round and the flat Earth: the time of the nominal forecast
(``forecast_termination``, the fall path recorded, as the node does) and of the ensemble added
to it (``with_ensemble`` at ``ensemble.size``, default 256: the impact points), median and p95
over repeated terminations of a moving state, with the default breakup catalogue and with the
intact vehicle. The node adds its message building and DDS to these (``bench_node.py``).

    python bench/bench_termination.py [--terminations 30]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
from tumble_ros.forecast.termination import forecast_termination
from tumble_ros.forecast.termination_ensemble import EnsembleSpec, with_ensemble
from tumble_ros.parameters import default_parameters
from tumble_ros.physics import FallModel

STATES = {
    "2 km, 150 m/s": (2000.0, 150.0, 80.0),
    "60 km, 1.5 km/s": (60e3, 1500.0, 25.0),
}


def state(stamp_s: float, height_m: float, speed_m_s: float, gamma_deg: float) -> VehicleState:
    gamma = math.radians(gamma_deg)
    velocity = speed_m_s * np.array([math.cos(gamma), 0.0, math.sin(gamma)])
    return VehicleState(
        stamp_s=stamp_s,
        position_m=np.array([0.0, 0.0, height_m]) + velocity * stamp_s,
        velocity_m_s=velocity,
        orientation_xyzw=quaternion_from_heading_pitch(0.0, gamma + math.radians(5.0)),
        angular_velocity_rad_s=np.zeros(3),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--terminations", type=int, default=30)
    args = parser.parse_args()
    print(
        f"{'earth':<6} {'catalogue':<10} {'state':<16} {'N':>4} {'nominal p50':>11} "
        f"{'p95 ms':>7} {'ensemble p50':>12} {'p95 ms':>7} {'total p95':>9}"
    )
    for earth in ("round", "flat"):
        for catalogue, label in (("debris_catalogue.csv", "breakup"), ("", "intact")):
            params = {
                **default_parameters(),
                "model.earth": earth,
                "ensemble.debris_catalogue": catalogue,
            }
            model = FallModel.from_parameters(params)
            spec = EnsembleSpec.from_parameters(params)
            for name, (height, speed, gamma) in STATES.items():
                warm = forecast_termination(state(0.0, height, speed, gamma), model)
                with_ensemble(warm, model, spec)  # compile and first-touch outside the timing
                nominal, ensemble, total = [], [], []
                for k in range(args.terminations):
                    started = time.perf_counter()
                    result = forecast_termination(state(0.1 * k, height, speed, gamma), model)
                    assert result.path is not None  # built as the node builds it
                    nominal_done = time.perf_counter()
                    with_ensemble(result, model, spec)
                    finished = time.perf_counter()
                    nominal.append(nominal_done - started)
                    ensemble.append(finished - nominal_done)
                    total.append(finished - started)
                ms = [np.array(series) * 1e3 for series in (nominal, ensemble, total)]
                print(
                    f"{earth:<6} {label:<10} {name:<16} {spec.size:>4} {np.median(ms[0]):>11.1f} "
                    f"{np.percentile(ms[0], 95):>7.1f} {np.median(ms[1]):>12.1f} "
                    f"{np.percentile(ms[1], 95):>7.1f} {np.percentile(ms[2], 95):>9.1f}"
                )
    print(
        "targets (the node, DDS included): the nominal impact p95 <= 15 ms, the impact points "
        "p95 <= 100 ms"
    )


if __name__ == "__main__":
    main()
