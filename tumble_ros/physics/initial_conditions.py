"""From planar initial conditions to each model's state vector (paper eqs. 51-56).

Initial conditions are rows of (alpha0, alphadot0, U0, gamma0, X0, Z0), with
alphadot0 = d(alpha)/dt at t = 0 in both models (docs/model.md, section 1).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .exact_model import exact_initial_flight_path_rate
from .free_fall_model import (
    free_fall_initial_flight_path_rate,
    literal_initial_alpha_acceleration,
)
from .layout import MODEL_EXACT, ROOT_PHYSICAL

# Columns of an initial-conditions row.
IC_ALPHA0 = 0
IC_ALPHADOT0 = 1
IC_SPEED = 2
IC_GAMMA0 = 3
IC_X0 = 4
IC_Z0 = 5


# IEEE division like the callees (a zero mass or inertia gives inf/nan, the member then fails
# as non-finite); also keeps numba's cache of these from holding a stale compiled callee.
@njit(cache=True, nogil=True, error_model="numpy")
def flight_path_rates(model, states, params, settings, wake, breaks, coef, out):
    """The model's own flight-path-angle rate at t = 0 for each member, rad/s.

    Exact model: gamma'(0) = (L/m - g cos gamma)/U (eq. 1b); free-fall model:
    delta'(0) = L/(m V) (eq. 9b): gravity is out of its equations of motion.
    """
    for m in range(states.shape[0]):
        s = states[m]
        if model == MODEL_EXACT:
            out[m] = exact_initial_flight_path_rate(
                s[IC_ALPHA0],
                s[IC_SPEED],
                s[IC_GAMMA0],
                s[IC_Z0],
                params[m],
                settings,
                wake,
                breaks,
                coef,
            )
        else:
            out[m] = free_fall_initial_flight_path_rate(
                s[IC_ALPHA0],
                s[IC_SPEED],
                s[IC_Z0],
                params[m],
                settings,
                wake,
                breaks,
                coef,
            )


# IEEE division like the callees (a zero mass or inertia gives inf/nan, the member then fails
# as non-finite); also keeps numba's cache of these from holding a stale compiled callee.
@njit(cache=True, nogil=True, error_model="numpy")
def model_state_vectors(model, root, states, params, settings, wake, breaks, coef, y0) -> None:
    """Write each member's initial state vector of the chosen model into y0 (N, 6).

    exact: (X0, Z0, U0 cos gamma0, U0 sin gamma0, theta0 = gamma0 + alpha0,
    theta'0 = alphadot0 + gamma'(0)); free fall, physical route:
    (X0, Z0, alpha0, alphadot0, V0 = U0, delta0 = gamma0) (eqs. 53-54); literal route:
    alpha''0 of eq. 29c in place of V0.
    """
    rates = np.empty(states.shape[0])
    if model == MODEL_EXACT:
        flight_path_rates(model, states, params, settings, wake, breaks, coef, rates)
    for m in range(states.shape[0]):
        s = states[m]
        y0[m, 0] = s[IC_X0]
        y0[m, 1] = s[IC_Z0]
        if model == MODEL_EXACT:
            y0[m, 2] = s[IC_SPEED] * math.cos(s[IC_GAMMA0])
            y0[m, 3] = s[IC_SPEED] * math.sin(s[IC_GAMMA0])
            y0[m, 4] = s[IC_GAMMA0] + s[IC_ALPHA0]
            y0[m, 5] = s[IC_ALPHADOT0] + rates[m]
        else:
            y0[m, 2] = s[IC_ALPHA0]
            y0[m, 3] = s[IC_ALPHADOT0]
            y0[m, 5] = s[IC_GAMMA0]
            if root == ROOT_PHYSICAL:
                y0[m, 4] = s[IC_SPEED]
            else:
                y0[m, 4] = literal_initial_alpha_acceleration(
                    s[IC_ALPHA0],
                    s[IC_SPEED],
                    s[IC_Z0],
                    params[m],
                    settings,
                    wake,
                    breaks,
                    coef,
                )
