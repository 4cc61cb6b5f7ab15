"""The compiled batch integrator against scipy's DOP853 at tight tolerance, member by member.

Both integrate the same right-hand sides (``fronts.model_rhs``), so this checks the
kernel's stepping, error control, impact location and per-member bookkeeping over a spread
of bodies and initial states, not the equations (those have closed-form tests elsewhere).

Tolerances (the issue's acceptance figures): 0.5 m in impact X and 0.01 s in fall time,
with the kernel at the production rtol (1e-7, config/predictor.yaml) and the reference at
rtol 1e-10 (its own error is ~1e-6 m: see test_impact_event). The kernel's global error
at rtol 1e-7 over falls of 14-114 s is of the order of centimetres (observed max 0.08 m,
8e-4 s), so the figures leave about an order of magnitude for harder members.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tumble_ros.parameters import default_parameters
from tumble_ros.physics import layout
from tumble_ros.physics.fall import FallModel
from tumble_ros.physics.reference import reference_impact

MEMBERS = 40
SEED = 20240611
X_TOLERANCE_M = 0.5
T_TOLERANCE_S = 0.01


@pytest.fixture(scope="module")
def nominal() -> FallModel:
    return FallModel.from_parameters(default_parameters())


@pytest.fixture(scope="module")
def spread(nominal: FallModel) -> tuple[np.ndarray, np.ndarray]:
    """(initial conditions (N, 6), parameters (N, N_PARAMS)) of a fixed random spread."""
    rng = np.random.default_rng(SEED)
    mass = np.exp(rng.uniform(math.log(1e3), math.log(1e6), MEMBERS))  # 1 t .. 1000 t
    alpha0 = rng.uniform(0.0, 2.0 * math.pi, MEMBERS)
    alphadot0 = np.radians(rng.uniform(-2.0, 2.0, MEMBERS))
    speed = rng.uniform(50.0, 300.0, MEMBERS)
    gamma0 = np.radians(rng.uniform(20.0, 89.0, MEMBERS))
    z0 = rng.uniform(500.0, 3000.0, MEMBERS)
    cd0 = rng.uniform(0.0, 2.0, MEMBERS)
    ics = np.column_stack([alpha0, alphadot0, speed, gamma0, np.zeros(MEMBERS), z0])
    params = np.repeat(nominal.parameter_row()[None, :], MEMBERS, axis=0)
    params[:, layout.P_MASS] = mass
    # I = m r^2 (eq. 12a) with the nominal radius of gyration: the inertia follows the mass
    params[:, layout.P_INERTIA] = mass * nominal.body.radius_of_gyration_m**2
    params[:, layout.P_CD0] = cd0
    return ics, params


@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_batch_agrees_with_dop853_reference(
    nominal: FallModel, spread: tuple[np.ndarray, np.ndarray], kind: str
) -> None:
    model = nominal.with_settings(kind=kind, root="physical")
    ics, params = spread
    result = model.integrate_members(ics, params)
    assert np.all(result.status == layout.STATUS_IMPACT), result.reason
    # the spread exercises both fall modes
    assert set(result.mode) == {"RM", "OM"}
    x_errors = []
    t_errors = []
    for i in range(MEMBERS):
        ref = reference_impact(model, ics[i], params[i], method="DOP853", rtol=1e-10)
        assert ref.impacted
        x_errors.append(result.out[i, layout.O_X] - ref.impact_x_m)
        t_errors.append(result.out[i, layout.O_TIME] - ref.fall_time_s)
    worst_x = np.max(np.abs(x_errors))
    worst_t = np.max(np.abs(t_errors))
    assert worst_x < X_TOLERANCE_M, (worst_x, int(np.argmax(np.abs(x_errors))))
    assert worst_t < T_TOLERANCE_S, (worst_t, int(np.argmax(np.abs(t_errors))))


@pytest.mark.parametrize("kind", ["exact", "free_fall"])
def test_parallel_and_serial_paths_are_identical(
    nominal: FallModel, spread: tuple[np.ndarray, np.ndarray], kind: str
) -> None:
    """Members are independent: threads must not change a single bit."""
    model = nominal.with_settings(kind=kind, root="physical")
    ics, params = spread
    parallel = model.integrate_members(ics, params, parallel=True)
    serial = model.integrate_members(ics, params, parallel=False)
    np.testing.assert_array_equal(parallel.out, serial.out)
    np.testing.assert_array_equal(parallel.status, serial.status)
    np.testing.assert_array_equal(parallel.reason, serial.reason)
    np.testing.assert_array_equal(parallel.mode, serial.mode)
    # and one member alone gives the same as inside the batch
    alone = model.integrate_members(ics[7:8], params[7:8])
    np.testing.assert_array_equal(alone.out[0], parallel.out[7])
