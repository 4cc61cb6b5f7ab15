"""The array fronts of the planar kernel: the entry points Python calls with numpy arrays.

The compiled kernel (``integrator.integrate_member``) takes tuples; these fronts turn a
member's rows (initial state, parameters, settings) into them, with the derived constants
appended to the parameters, and run one member (recording its steps), a batch in parallel over
cores or on the calling thread, or the right-hand side alone (for ``solve_ivp``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .integrator import _rhs, integrate_member
from .layout import N_RECORD, N_STATE, P_AREA, P_INERTIA, P_LENGTH, P_MASS


@njit(cache=True, nogil=True)
def model_rhs(model, root, t, y, p, settings, wake, breaks, coef, dy) -> int:
    """Array front of the right-hand sides, for solve_ivp: writes dy, returns the code."""
    code, f = _rhs(
        model,
        root,
        t,
        (y[0], y[1], y[2], y[3], y[4], y[5]),
        _params_tuple(p),
        _settings_tuple(settings),
        wake,
        breaks,
        coef,
    )
    for i in range(N_STATE):
        dy[i] = f[i]
    return code


# IEEE division (inf/nan) instead of ZeroDivisionError: a member with a zero mass or
# inertia, or a first step of zero length, then fails on its own as non-finite or as a step
# size underflow instead of aborting the whole batch (docs/robustness.md).
@njit(cache=True, nogil=True, error_model="numpy")
def _params_tuple(p) -> tuple:
    """A member's parameter row as a tuple, with the derived constants appended."""
    return (
        p[0],
        p[1],
        p[2],
        p[3],
        p[4],
        p[5],
        p[6],
        p[7],
        p[8],
        p[9],
        p[10],
        p[11],
        0.5 * p[P_AREA] / p[P_MASS],
        0.5 * p[P_AREA] * p[P_LENGTH] / p[P_INERTIA],
    )


@njit(cache=True, nogil=True)
def _settings_tuple(s) -> tuple:
    return (s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11], s[12], s[13])


@njit(cache=True, nogil=True)
def integrate_one(y0, params, settings, model, root, wake, breaks, coef, out, record, rec):
    """Array front of :func:`integrate_member`: y0 (6,), params (N_PARAMS,), settings."""
    y = (y0[0], y0[1], y0[2], y0[3], y0[4], y0[5])
    return integrate_member(
        y,
        _params_tuple(params),
        _settings_tuple(settings),
        model,
        root,
        wake,
        breaks,
        coef,
        out,
        record,
        rec,
    )


@njit(cache=True, nogil=True)
def _integrate_row(m, y0, params, settings, model, root, wake, breaks, coef, out, status, reason):
    no_record = np.empty((0, N_RECORD))
    y = (y0[m, 0], y0[m, 1], y0[m, 2], y0[m, 3], y0[m, 4], y0[m, 5])
    s, r, _ = integrate_member(
        y,
        _params_tuple(params[m]),
        settings,
        model,
        root,
        wake,
        breaks,
        coef,
        out[m],
        False,
        no_record,
    )
    status[m] = s
    reason[m] = r


@njit(cache=True, nogil=True, parallel=True)
def integrate_batch(
    y0, params, settings, model, root, wake, breaks, coef, out, status, reason
) -> None:
    """Integrate every member of a batch (rows of y0 and params) in parallel."""
    s = _settings_tuple(settings)
    for m in prange(y0.shape[0]):
        _integrate_row(m, y0, params, s, model, root, wake, breaks, coef, out, status, reason)


@njit(cache=True, nogil=True)
def integrate_batch_serial(
    y0, params, settings, model, root, wake, breaks, coef, out, status, reason
) -> None:
    """The same as :func:`integrate_batch` on the calling thread only (small batches)."""
    s = _settings_tuple(settings)
    for m in range(y0.shape[0]):
        _integrate_row(m, y0, params, s, model, root, wake, breaks, coef, out, status, reason)


__all__ = [
    "integrate_batch",
    "integrate_batch_serial",
    "integrate_one",
    "model_rhs",
]
