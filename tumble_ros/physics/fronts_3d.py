"""The array fronts of the 3-D kernel: the entry points Python calls with numpy arrays.

The compiled kernel (``integrator_3d.integrate_release``) takes tuples; these fronts turn a
member's rows (state, release constants, parameters, settings) into them and run one member,
a batch in parallel over cores or on the calling thread, the right-hand side alone (for
``solve_ivp``), the ellipsoidal height of a state, the flight-path-angle rate at release and the
reported angles along a resampled path.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .angles_3d import _observe, _release_heading
from .fronts import _params_tuple
from .integrator import _wrap
from .integrator_3d import integrate_release
from .layout import C_NORMAL, N_RECORD_3D, N_STATE_3D
from .stages_3d import rhs
from .tumbling import frame_height_and_up, tumbling_rhs


@njit(cache=True, nogil=True)
def _state_tuple(y) -> tuple:
    return (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11])


@njit(cache=True, nogil=True)
def _release_tuple(c) -> tuple:
    return (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7])


@njit(cache=True, nogil=True)
def _settings_tuple(s) -> tuple:
    return (
        s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10],
        s[11], s[12], s[13], s[14], s[15], s[16], s[17], s[18], s[19], s[20],
    )  # fmt: skip


@njit(cache=True, nogil=True)
def integrate_one_3d(
    y0, c, params, settings, wake, breaks, coef, wind_h, wind_t, has_wind, out, record, rec
) -> tuple:
    """Array front of :func:`integrate_release`: y0 (12,), c (N_RELEASE,), params, settings."""
    return integrate_release(
        _state_tuple(y0),
        _release_tuple(c),
        _params_tuple(params),
        _settings_tuple(settings),
        wake,
        breaks,
        coef,
        wind_h,
        wind_t,
        has_wind,
        out,
        record,
        rec,
    )


@njit(cache=True, nogil=True)
def _integrate_row(
    m, y0, c, params, s, wake, breaks, coef, wind_h, wind_t, has_wind, out, status, reason, rec
) -> None:
    st, r, _ = integrate_release(
        _state_tuple(y0[m]),
        _release_tuple(c[m]),
        _params_tuple(params[m]),
        s,
        wake,
        breaks,
        coef,
        wind_h,
        wind_t,
        has_wind,
        out[m],
        False,
        rec,
    )
    status[m] = st
    reason[m] = r


@njit(cache=True, nogil=True, parallel=True)
def integrate_batch_3d(
    y0, c, params, settings, wake, breaks, coef, wind_h, wind_t, has_wind, out, status, reason
) -> None:
    """Integrate every member of a batch (rows of y0, c and params) in parallel."""
    s = _settings_tuple(settings)
    no_record = np.empty((0, N_RECORD_3D))  # one for all: not an allocation per member
    for m in prange(y0.shape[0]):
        _integrate_row(
            m,
            y0,
            c,
            params,
            s,
            wake,
            breaks,
            coef,
            wind_h,
            wind_t,
            has_wind,
            out,
            status,
            reason,
            no_record,
        )


@njit(cache=True, nogil=True)
def integrate_batch_3d_serial(
    y0, c, params, settings, wake, breaks, coef, wind_h, wind_t, has_wind, out, status, reason
) -> None:
    """The same as :func:`integrate_batch_3d` on the calling thread only (small batches)."""
    s = _settings_tuple(settings)
    no_record = np.empty((0, N_RECORD_3D))
    for m in range(y0.shape[0]):
        _integrate_row(
            m,
            y0,
            c,
            params,
            s,
            wake,
            breaks,
            coef,
            wind_h,
            wind_t,
            has_wind,
            out,
            status,
            reason,
            no_record,
        )


@njit(cache=True, nogil=True)
def tumbling_rhs_array(y, c, params, settings, wake, breaks, coef, wind_h, wind_t, has_wind, dy):
    """Array front of the right-hand side, for solve_ivp: writes dy, returns the code."""
    code, f, _ = rhs(
        _state_tuple(y),
        _release_tuple(c),
        _params_tuple(params),
        _settings_tuple(settings),
        wake,
        breaks,
        coef,
        wind_h,
        wind_t,
        has_wind,
    )
    for i in range(N_STATE_3D):
        dy[i] = f[i]
    return code


@njit(cache=True, nogil=True)
def state_height(y, c, settings) -> float:
    """Ellipsoidal height of a state vector (12,) of a member with release constants c, m."""
    s = _settings_tuple(settings)
    height, _, _, _ = frame_height_and_up(c[0] + y[0], c[1] + y[1], c[2] + y[2], s)
    return height


# IEEE division: a zero mass gives inf/nan here, and the member then fails on its own.
@njit(cache=True, nogil=True, error_model="numpy")
def path_rates(y0, c, params, settings, wake, breaks, coef, wind_h, wind_t, has_wind, out):
    """The Earth-relative flight-path-angle rate at t = 0 of each member, rad/s.

    gamma'(0) = ((v x dv/dt) . n) / U^2 with n the release plane normal and dv/dt from the
    full right-hand side at the release state (0 when the speed is 0).
    """
    s = _settings_tuple(settings)
    for m in range(y0.shape[0]):
        cm = _release_tuple(c[m])
        _, f, _ = tumbling_rhs(
            _state_tuple(y0[m]),
            cm,
            _params_tuple(params[m]),
            s,
            wake,
            breaks,
            coef,
            wind_h,
            wind_t,
            has_wind,
        )
        vx, vy, vz = y0[m, 3], y0[m, 4], y0[m, 5]
        speed_sq = vx * vx + vy * vy + vz * vz
        if speed_sq == 0.0:
            out[m] = 0.0
            continue
        ax, ay, az = f[3], f[4], f[5]
        nx, ny, nz = cm[C_NORMAL], cm[C_NORMAL + 1], cm[C_NORMAL + 2]
        out[m] = (
            (vy * az - vz * ay) * nx + (vz * ax - vx * az) * ny + (vx * ay - vy * ax) * nz
        ) / speed_sq


@njit(cache=True, nogil=True)
def observe_path(states, c, settings, wind_h, wind_t, has_wind, out) -> None:
    """The reported angles along states (n, 12) from the release: out (n, 2) = alpha, attitude.

    The same observation and unwrapping as the kernel's, for a resampled trajectory whose
    first row is the release state.
    """
    s = _settings_tuple(settings)
    cm = _release_tuple(c)
    n_prev = (cm[C_NORMAL], cm[C_NORMAL + 1], cm[C_NORMAL + 2])
    e_prev = _release_heading(_state_tuple(states[0]), cm, s)
    alpha = 0.0
    attitude = 0.0
    for k in range(states.shape[0]):
        y = _state_tuple(states[k])
        height, ux, uy, uz = frame_height_and_up(c[0] + y[0], c[1] + y[1], c[2] + y[2], s)
        place = (height, y[3] * ux + y[4] * uy + y[5] * uz, ux, uy, uz)
        moving, alpha_raw, n_prev, attitude_raw, e_prev, _ = _observe(
            y, place, cm, s, wind_h, wind_t, has_wind, n_prev, e_prev
        )
        if k == 0:
            alpha = alpha_raw
            attitude = attitude_raw
        else:
            if moving:
                alpha += _wrap(alpha_raw - _wrap(alpha))
            attitude += _wrap(attitude_raw - _wrap(attitude))
        out[k, 0] = alpha
        out[k, 1] = attitude


__all__ = [
    "integrate_batch_3d",
    "integrate_batch_3d_serial",
    "integrate_one_3d",
    "observe_path",
    "path_rates",
    "state_height",
    "tumbling_rhs_array",
]
