"""A flat Earth in still air is today's planar model, bit for bit.

``model.earth: flat`` (and ``auto`` with the free-fall model) without wind keeps the planar
kernels: FallModel must hand them exactly the settings they had before the round Earth came
(gravity, the ground in world z, the origin's height for the density, the limits and the
tolerances), so that its results equal the planar kernel driven directly with those settings,
here built by hand from ``layout``. Tolerance 1e-9 relative (the issue's figure); they are in
fact identical, since the same compiled code runs on the same numbers. Checked on the paper's
base configurations and on the benchmark's mixed set, for the exact model and the free-fall
model's three routes, and with a raised origin and ground (their difference is world z).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tumble_ros.parameters import default_parameters
from tumble_ros.physics import layout
from tumble_ros.physics.fall import _ABSOLUTE_SCALE, MAX_STEPS, FallModel, InitialState
from tumble_ros.physics.fronts import integrate_batch, integrate_one

ROUTES = [
    ("exact", "physical"),
    ("free_fall", "physical"),
    ("free_fall", "plus"),
    ("free_fall", "minus"),
]


def planar_settings(params: dict, kind: str, root: str) -> np.ndarray:
    """The planar kernel's settings as they were: ground and origin heights in world z terms."""
    model_code = layout.MODEL_EXACT if kind == "exact" else layout.MODEL_FREE_FALL
    root_code = {"physical": 0, "plus": 1, "minus": 2}[root] if kind == "free_fall" else 0
    s = np.zeros(layout.N_SETTINGS)
    s[layout.S_GRAVITY] = params["model.gravity_m_s2"]
    s[layout.S_GROUND_Z] = params["ground_altitude_m"] - params["origin.altitude_m"]
    s[layout.S_ORIGIN_ALTITUDE] = params["origin.altitude_m"]
    s[layout.S_MAX_TIME] = params["model.max_fall_time_s"]
    s[layout.S_RTOL] = params["model.rtol"]
    s[layout.S_MAX_STEP] = params["model.max_step_s"]
    s[layout.S_MAX_STEPS] = MAX_STEPS
    s[layout.S_CONSTANT_DENSITY] = -1.0
    s[layout.S_ATOL_0 :] = (
        np.asarray(_ABSOLUTE_SCALE[(model_code, root_code)]) * params["model.rtol"]
    )
    return s


def mixed_set(model: FallModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """bench/bench_core.py's mixed set: 1 t to 1000 t, C_D0 0.025 to 2, any alpha0."""
    rng = np.random.default_rng(seed)
    states = np.tile(InitialState(0.0, 0.0, 150.0, math.radians(80.0)).as_array(), (n, 1))
    states[:, 0] = rng.uniform(-math.pi, math.pi, n)
    states[:, 1] = np.radians(rng.uniform(-2.0, 2.0, n))
    params = np.repeat(model.parameter_row()[None, :], n, axis=0)
    mass = np.exp(rng.uniform(math.log(1e3), math.log(1e6), n))
    params[:, layout.P_MASS] = mass
    params[:, layout.P_INERTIA] = mass * model.body.radius_of_gyration_m**2
    params[:, layout.P_CD0] = rng.uniform(0.025, 2.0, n)
    return states, params


@pytest.mark.parametrize(("kind", "root"), ROUTES)
@pytest.mark.parametrize("heights", [(0.0, 0.0), (350.0, 120.0)], ids=["sea level", "raised"])
def test_flat_still_air_is_the_planar_kernel(kind: str, root: str, heights: tuple) -> None:
    origin, ground = heights
    params = dict(
        default_parameters(),
        **{
            "model.kind": kind,
            "model.root": root,
            "model.earth": "flat" if kind == "exact" else "auto",
            "origin.altitude_m": origin,
            "ground_altitude_m": ground,
        },
    )
    model = FallModel.from_parameters(params)
    assert model.settings.earth == "flat" and not model.uses_3d
    settings = planar_settings(params, kind, root)
    np.testing.assert_array_equal(model._settings_array, settings)
    model_code, root_code = model.settings.model_code, model.settings.root_code

    states, member_params = mixed_set(model, 200, 17)
    states[:, 5] += ground - origin  # 2 km above the ground in every case
    batch = model.integrate_members(states, member_params)
    y0 = model.initial_vectors(states, member_params)
    out = np.zeros((states.shape[0], layout.N_OUT))
    status = np.zeros(states.shape[0], dtype=np.int64)
    reason = np.zeros(states.shape[0], dtype=np.int64)
    integrate_batch(
        y0, member_params, settings, model_code, root_code, 0, None, None, out, status, reason
    )
    np.testing.assert_allclose(batch.out, out, rtol=1e-9, atol=0.0)
    np.testing.assert_array_equal(batch.status, status)

    for alpha0_deg in (85.0, 5.0):  # the base configurations (Table 2)
        state = InitialState(
            math.radians(alpha0_deg), math.radians(0.5), 150.0, math.radians(80.0), 0.0,
            2000.0 + ground - origin,
        )  # fmt: skip
        forecast = model.forecast(state, record=False)
        p = model.parameter_row()
        y = model.initial_vectors(state.as_array()[None, :], p[None, :])[0]
        one = np.zeros(layout.N_OUT)
        code, _, _ = integrate_one(
            y, p, settings, model_code, root_code, 0, None, None, one, False, np.empty((0, 15))
        )
        assert code == layout.STATUS_IMPACT
        assert forecast.impact_x_m == pytest.approx(one[layout.O_X], rel=1e-9)
        assert forecast.fall_time_s == pytest.approx(one[layout.O_TIME], rel=1e-9)
        assert math.radians(forecast.alpha_max_deg) == pytest.approx(
            one[layout.O_ALPHA_MAX], rel=1e-9
        )


def test_the_planar_api_does_not_depend_on_the_earth() -> None:
    """The planar entry points are the flat model whatever ``model.earth`` says; the round Earth
    is reached through the 3-D entry points (``uses_3d``)."""
    params = default_parameters()
    round_model = FallModel.from_parameters(params)
    flat_model = FallModel.from_parameters(dict(params, **{"model.earth": "flat"}))
    assert round_model.uses_3d and not flat_model.uses_3d
    states, member_params = mixed_set(flat_model, 50, 4)
    np.testing.assert_array_equal(
        round_model.integrate_members(states, member_params).out,
        flat_model.integrate_members(states, member_params).out,
    )
