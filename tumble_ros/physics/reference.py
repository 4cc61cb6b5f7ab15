"""Member-by-member integration with ``scipy.integrate.solve_ivp``.

The independent check of the batch kernels (tight-tolerance DOP853) and the baseline
the benchmarks compare against (RK45 at its default tolerances, the paper's ODE45
route). It integrates the very same right-hand sides as the kernels (planar:
``model_rhs``; 3-D: ``tumbling_rhs_array``), so it tests the integrators, the event location
and the bookkeeping, not the equations (those are checked against closed forms and
independent models).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from . import layout
from .fall import FallModel
from .fall_3d import kernel_inputs
from .fronts import model_rhs
from .fronts_3d import state_height, tumbling_rhs_array
from .integrator import GroundImpact
from .integrator_3d import HeightCrossing
from .release import Release


@dataclass(frozen=True)
class ReferenceImpact:
    """Impact of one member found by solve_ivp."""

    impacted: bool
    impact_x_m: float
    fall_time_s: float
    evaluations: int


def reference_impact(
    model: FallModel,
    initial_conditions: np.ndarray,
    params: np.ndarray | None = None,
    method: str = "DOP853",
    rtol: float | None = 1e-10,
    atol: float | None = None,
) -> ReferenceImpact:
    """Integrate one member with solve_ivp until ground impact.

    Parameters
    ----------
    initial_conditions : (6,) as :meth:`InitialState.as_array`.
    params : (N_PARAMS,) member parameters; the nominal body when None.
    rtol, atol : solve_ivp tolerances; None keeps solve_ivp's defaults (1e-3, 1e-6).
    """
    p = model.parameter_row() if params is None else np.asarray(params, dtype=float)
    y0 = model.initial_vectors(np.asarray(initial_conditions, float)[None, :], p[None, :])[0]
    settings = model.settings.as_array()
    wake, breaks, coef = model._aero_args
    model_code = model.settings.model_code
    root = model.settings.root_code
    dy = np.empty(layout.N_STATE)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        model_rhs(model_code, root, t, y, p, settings, wake, breaks, coef, dy)
        return dy.copy()

    options: dict = {}
    if rtol is not None:
        options["rtol"] = rtol
        # absolute tolerances far below the state's resolution that matters (m, m/s, rad)
        options["atol"] = atol if atol is not None else rtol * 1e-2
    event = GroundImpact(model.settings.ground_z_m)
    solution = solve_ivp(
        rhs,
        (0.0, model.settings.max_fall_time_s),
        y0,
        method=method,
        events=event,
        **options,
    )
    if solution.t_events[0].size:
        return ReferenceImpact(
            True,
            float(solution.y_events[0][0][0]),
            float(solution.t_events[0][0]),
            int(solution.nfev),
        )
    return ReferenceImpact(False, float("nan"), float("nan"), int(solution.nfev))


@dataclass(frozen=True)
class ReferenceRelease:
    """Impact of one 3-D member found by solve_ivp (world ENU of the origin)."""

    impacted: bool
    impact_enu_m: np.ndarray  # (3,), NaN without an impact
    fall_time_s: float
    evaluations: int


def reference_release(
    model: FallModel,
    release: Release,
    params: np.ndarray | None = None,
    method: str = "DOP853",
    rtol: float = 1e-10,
    atol: float | None = None,
) -> ReferenceRelease:
    """Integrate one member of a 3-D release with solve_ivp until ground impact.

    The same right-hand side as the 3-D kernel (``fronts_3d.tumbling_rhs_array``), in its
    frame, with the event on the ellipsoidal height (``HeightCrossing``). ``atol`` defaults
    to ``rtol`` times 1e-2 of each component's unit (m, m/s, 1, rad/s).
    """
    model.check_3d()
    if release.size != 1:
        raise ValueError(f"reference_release takes one member, got {release.size}")
    inputs = kernel_inputs(model, release, params)
    y0 = inputs.y0[0]
    constants = inputs.constants[0]
    p = inputs.params[0]
    settings = model._settings_array_3d
    wake, breaks, coef = model._aero_args
    heights, table, has_wind = model._wind_args
    dy = np.empty(layout.N_STATE_3D)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        tumbling_rhs_array(
            y, constants, p, settings, wake, breaks, coef, heights, table, has_wind, dy
        )
        return dy.copy()

    event = HeightCrossing(
        model.settings.ground_altitude_m, lambda y: state_height(y, constants, settings)
    )
    solution = solve_ivp(
        rhs,
        (0.0, model.settings.max_fall_time_s),
        y0,
        method=method,
        events=event,
        rtol=rtol,
        atol=atol if atol is not None else rtol * 1e-2,
    )
    if solution.t_events[0].size:
        end = solution.y_events[0][0][:3] + constants[layout.C_ORIGIN : layout.C_ORIGIN + 3]
        return ReferenceRelease(
            True,
            model.frame.enu_points(end),
            float(solution.t_events[0][0]),
            int(solution.nfev),
        )
    return ReferenceRelease(False, np.full(3, np.nan), float("nan"), int(solution.nfev))
