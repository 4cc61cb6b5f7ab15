"""Adaptive Dormand-Prince 5(4) integration of many falling bodies at once.

Each member of a batch has its own parameters, initial state, step size, step
controller and ground-impact event; members run independently in compiled code
(numba), spread over the machine's cores by the array fronts of ``fronts.py``. The same
kernel integrates one member and records its trajectory (the nominal forecast) or thousands
without recording (the debris ensemble).

The ground impact is a terminal event in the ``solve_ivp`` sense (:class:`GroundImpact`):
the crossing of the ground level downward. It is bracketed by an accepted step, located
on the step's cubic Hermite interpolant and then polished with Newton iterations on true
Runge-Kutta steps from the step's start, so the impact point carries the integrator's
accuracy rather than the interpolant's. The pair's tableau, the step-size controller and the
interpolant are ``dormand_prince.py``'s, shared with the 3-D kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dormand_prince import (
    A21,
    A31,
    A32,
    A41,
    A42,
    A43,
    A51,
    A52,
    A53,
    A54,
    A61,
    A62,
    A63,
    A64,
    A65,
    B1,
    B3,
    B4,
    B5,
    B6,
    BETA,
    C2,
    C3,
    C4,
    C5,
    E1,
    E3,
    E4,
    E5,
    E6,
    E7,
    EXPONENT,
    IMPACT_POLISH_STEPS,
    IMPACT_TOLERANCE_M,
    MAX_FACTOR,
    MIN_FACTOR,
    SAFETY,
    _bisect_hermite,
    _hermite,
)
from .exact_model import exact_rhs
from .free_fall_model import free_fall_rhs, literal_rhs
from .layout import (
    MODEL_EXACT,
    N_OUT,
    N_STATE,
    O_ALPHA_END,
    O_ALPHA_MAX,
    O_ALPHA_MIN,
    O_APEX_TIME,
    O_APEX_Z,
    O_ATTITUDE_END,
    O_ATTITUDE_MAX,
    O_ATTITUDE_MIN,
    O_REJECTED,
    O_STEPS,
    O_TIME,
    O_VX,
    O_VZ,
    O_X,
    O_Z,
    R_ALPHA,
    R_ATTITUDE,
    R_DERIVATIVE,
    R_STATE,
    R_TIME,
    REASON_BELOW_GROUND,
    REASON_MAX_STEPS,
    REASON_NON_FINITE,
    REASON_NONE,
    REASON_STEP_UNDERFLOW,
    ROOT_PHYSICAL,
    S_ATOL_0,
    S_GROUND_Z,
    S_MAX_STEP,
    S_MAX_STEPS,
    S_MAX_TIME,
    S_RTOL,
    STATUS_FAILED,
    STATUS_IMPACT,
    STATUS_NO_IMPACT,
    STATUS_RUNNING,
)


class GroundImpact:
    """Terminal event: height above the ground, crossing zero downward.

    Same protocol as an event of ``scipy.integrate.solve_ivp`` (``terminal``,
    ``direction``), so that the scipy reference and the kernel share one definition.
    """

    terminal = True
    direction = -1.0

    def __init__(self, ground_z_m: float) -> None:
        self.ground_z_m = ground_z_m

    def __call__(self, t: float, y: np.ndarray) -> float:
        return float(y[1] - self.ground_z_m)


@njit(cache=True, nogil=True)
def _rhs(model, root, t, y, p, settings, wake, breaks, coef) -> tuple:
    """(reason code, dy/dt) of the chosen model; non-finite derivatives are a failure."""
    if model == MODEL_EXACT:
        code, dy = exact_rhs(t, y, p, settings, wake, breaks, coef)
    elif root == ROOT_PHYSICAL:
        code, dy = free_fall_rhs(t, y, p, settings, wake, breaks, coef)
    else:
        code, dy = literal_rhs(t, y, p, settings, wake, breaks, coef, root)
    if code == REASON_NONE:
        for i in range(N_STATE):
            if not math.isfinite(dy[i]):
                code = REASON_NON_FINITE
    return code, dy


@njit(cache=True, nogil=True)
def _combine(y, h, k1, a1, k2, a2, k3, a3, k4, a4, k5, a5, k6, a6) -> tuple:
    """y + h (a1 k1 + ... + a6 k6) on 6-tuples."""
    return (
        y[0] + h * (a1 * k1[0] + a2 * k2[0] + a3 * k3[0] + a4 * k4[0] + a5 * k5[0] + a6 * k6[0]),
        y[1] + h * (a1 * k1[1] + a2 * k2[1] + a3 * k3[1] + a4 * k4[1] + a5 * k5[1] + a6 * k6[1]),
        y[2] + h * (a1 * k1[2] + a2 * k2[2] + a3 * k3[2] + a4 * k4[2] + a5 * k5[2] + a6 * k6[2]),
        y[3] + h * (a1 * k1[3] + a2 * k2[3] + a3 * k3[3] + a4 * k4[3] + a5 * k5[3] + a6 * k6[3]),
        y[4] + h * (a1 * k1[4] + a2 * k2[4] + a3 * k3[4] + a4 * k4[4] + a5 * k5[4] + a6 * k6[4]),
        y[5] + h * (a1 * k1[5] + a2 * k2[5] + a3 * k3[5] + a4 * k4[5] + a5 * k5[5] + a6 * k6[5]),
    )


@njit(cache=True, nogil=True)
def _dp_step(model, root, t, y, h, k1, p, settings, wake, breaks, coef) -> tuple:
    """One Dormand-Prince step from (t, y) with k1 = f(t, y).

    Returns (reason code, y_new (5th order), f(t + h, y_new) (FSAL), error estimate).
    """
    zero = 0.0
    code, k2 = _rhs(
        model,
        root,
        t + C2 * h,
        _combine(y, h, k1, A21, k1, zero, k1, zero, k1, zero, k1, zero, k1, zero),
        p,
        settings,
        wake,
        breaks,
        coef,
    )
    if code != REASON_NONE:
        return code, y, k1, k1
    code, k3 = _rhs(
        model,
        root,
        t + C3 * h,
        _combine(y, h, k1, A31, k2, A32, k1, zero, k1, zero, k1, zero, k1, zero),
        p,
        settings,
        wake,
        breaks,
        coef,
    )
    if code != REASON_NONE:
        return code, y, k1, k1
    code, k4 = _rhs(
        model,
        root,
        t + C4 * h,
        _combine(y, h, k1, A41, k2, A42, k3, A43, k1, zero, k1, zero, k1, zero),
        p,
        settings,
        wake,
        breaks,
        coef,
    )
    if code != REASON_NONE:
        return code, y, k1, k1
    code, k5 = _rhs(
        model,
        root,
        t + C5 * h,
        _combine(y, h, k1, A51, k2, A52, k3, A53, k4, A54, k1, zero, k1, zero),
        p,
        settings,
        wake,
        breaks,
        coef,
    )
    if code != REASON_NONE:
        return code, y, k1, k1
    code, k6 = _rhs(
        model,
        root,
        t + h,
        _combine(y, h, k1, A61, k2, A62, k3, A63, k4, A64, k5, A65, k1, zero),
        p,
        settings,
        wake,
        breaks,
        coef,
    )
    if code != REASON_NONE:
        return code, y, k1, k1
    y_new = _combine(y, h, k1, B1, k2, zero, k3, B3, k4, B4, k5, B5, k6, B6)
    code, k7 = _rhs(model, root, t + h, y_new, p, settings, wake, breaks, coef)
    error = _combine(
        (zero, zero, zero, zero, zero, zero), h, k1, E1, k3, E3, k4, E4, k5, E5, k6, E6, k7, E7
    )
    return code, y_new, k7, error


@njit(cache=True, nogil=True)
def _error_norm(y, y_new, error, settings) -> float:
    """Scaled RMS norm of the embedded 4th-order error estimate."""
    rtol = settings[S_RTOL]
    total = 0.0
    for i in range(N_STATE):
        scale = settings[S_ATOL_0 + i] + rtol * max(abs(y[i]), abs(y_new[i]))
        ratio = error[i] / scale
        total += ratio * ratio
    return math.sqrt(total / N_STATE)


@njit(cache=True, nogil=True)
def _observe(model, y, gamma_unwrapped) -> tuple:
    """(angle of attack, pitch attitude) of a state; continuous when gamma is unwrapped."""
    if model == MODEL_EXACT:
        return y[4] - gamma_unwrapped, y[4]
    return y[2], y[5] + y[2]


@njit(cache=True, nogil=True)
def _wrap(angle) -> float:
    return angle - 2.0 * math.pi * math.floor((angle + math.pi) / (2.0 * math.pi))


@njit(cache=True, nogil=True)
def _record(rec, n, t, y, alpha, attitude, f) -> int:
    if n >= rec.shape[0]:
        return n
    rec[n, R_TIME] = t
    for i in range(N_STATE):
        rec[n, R_STATE + i] = y[i]
    rec[n, R_ALPHA] = alpha
    rec[n, R_ATTITUDE] = attitude
    for i in range(N_STATE):
        rec[n, R_DERIVATIVE + i] = f[i]
    return n + 1


# IEEE division (inf/nan) instead of ZeroDivisionError: a member with a zero mass or
# inertia, or a first step of zero length, then fails on its own as non-finite or as a step
# size underflow instead of aborting the whole batch (docs/robustness.md).
@njit(cache=True, nogil=True, error_model="numpy")
def integrate_member(y0, p, settings, model, root, wake, breaks, coef, out, record, rec) -> tuple:
    """Integrate one member from t = 0 to ground impact or the maximum fall time.

    Parameters
    ----------
    y0 : 6-tuple, initial state of the model; p : N_PARAMS-tuple of body parameters;
    settings : N_SETTINGS-tuple; breaks, coef : aero table splines or None;
    out : (N_OUT,) results, written in place;
    record : bool, store every accepted step in ``rec`` (n, N_RECORD).

    Returns
    -------
    (status, reason, n_recorded)
    """
    ground = settings[S_GROUND_Z]
    t_max = settings[S_MAX_TIME]
    h_max = settings[S_MAX_STEP]
    if h_max <= 0.0:
        h_max = t_max
    max_steps = int(settings[S_MAX_STEPS])
    rtol = settings[S_RTOL]

    y = y0
    t = 0.0
    n_rec = 0
    status = STATUS_RUNNING
    reason = REASON_NONE
    code, k1 = _rhs(model, root, t, y, p, settings, wake, breaks, coef)
    if k1[0] != 0.0 or k1[1] != 0.0:
        gamma_unwrapped = math.atan2(k1[1], k1[0])
    else:  # released at rest: the velocity will point where the acceleration does
        gamma_unwrapped = math.atan2(k1[3], k1[2])
    alpha, attitude = _observe(model, y, gamma_unwrapped)
    out[O_APEX_Z] = y[1]
    out[O_APEX_TIME] = 0.0
    out[O_ALPHA_MIN] = alpha
    out[O_ALPHA_MAX] = alpha
    out[O_ATTITUDE_MIN] = attitude
    out[O_ATTITUDE_MAX] = attitude
    if record:
        n_rec = _record(rec, n_rec, t, y, alpha, attitude, k1)
    if code != REASON_NONE:
        status = STATUS_FAILED
        reason = code
    elif y[1] < ground:
        status = STATUS_FAILED
        reason = REASON_BELOW_GROUND

    # Initial step (Hairer, Norsett & Wanner II.4): from the scaled sizes of y and f.
    d0 = 0.0
    d1 = 0.0
    for i in range(N_STATE):
        scale = settings[S_ATOL_0 + i] + rtol * abs(y[i])
        d0 += (y[i] / scale) ** 2
        d1 += (k1[i] / scale) ** 2
    d0 = math.sqrt(d0 / N_STATE)
    d1 = math.sqrt(d1 / N_STATE)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h = min(h, h_max, t_max)
    if status == STATUS_RUNNING:
        zero = 0.0
        y_probe = _combine(y, h, k1, 1.0, k1, zero, k1, zero, k1, zero, k1, zero, k1, zero)
        code, f_probe = _rhs(model, root, h, y_probe, p, settings, wake, breaks, coef)
        if code == REASON_NONE:
            d2 = 0.0
            for i in range(N_STATE):
                scale = settings[S_ATOL_0 + i] + rtol * abs(y[i])
                d2 += ((f_probe[i] - k1[i]) / scale) ** 2
            d2 = math.sqrt(d2 / N_STATE) / h
            big = max(d1, d2)
            h1 = max(1e-6, h * 1e-3) if big <= 1e-15 else (0.01 / big) ** 0.2
            h = min(100.0 * h, h1, h_max, t_max)

    err_old = 1e-4
    steps = 0
    rejected = 0
    rejected_last = False
    last_code = REASON_NONE
    while status == STATUS_RUNNING:
        if steps + rejected >= max_steps:
            status = STATUS_FAILED
            reason = REASON_MAX_STEPS
            break
        if t + h > t_max:
            h = t_max - t
        if h < 1e-12 * max(1.0, abs(t)) * 16.0:
            status = STATUS_FAILED
            reason = last_code if last_code != REASON_NONE else REASON_STEP_UNDERFLOW
            break
        code, y_new, f_new, error = _dp_step(
            model, root, t, y, h, k1, p, settings, wake, breaks, coef
        )
        if code != REASON_NONE:
            # a stage left the model's domain: retry with a much smaller step
            last_code = code
            h *= 0.25
            rejected += 1
            rejected_last = True
            continue
        err = _error_norm(y, y_new, error, settings)
        if not math.isfinite(err):
            last_code = REASON_NON_FINITE
            h *= 0.25
            rejected += 1
            rejected_last = True
            continue
        if err > 1.0:
            h *= max(MIN_FACTOR, SAFETY * err ** (-EXPONENT))
            rejected += 1
            rejected_last = True
            continue
        last_code = REASON_NONE
        # accepted: PI step-size proposal for the next step
        factor = SAFETY * err ** (-EXPONENT) * err_old**BETA if err > 0.0 else MAX_FACTOR
        factor = min(MAX_FACTOR, max(MIN_FACTOR, factor))
        if rejected_last:
            factor = min(1.0, factor)
        err_old = max(err, 1e-4)
        rejected_last = False
        steps += 1

        # apex inside the step: dZ/dt turns from positive to non-positive
        if k1[1] > 0.0 and f_new[1] <= 0.0:
            theta = _bisect_hermite(y[1], y_new[1], k1[1], f_new[1], h, 0.0, True)
            z_apex = _hermite(theta, y[1], y_new[1], k1[1], f_new[1], h)
            if z_apex > out[O_APEX_Z]:
                out[O_APEX_Z] = z_apex
                out[O_APEX_TIME] = t + theta * h

        if y_new[1] < ground:
            # ground impact inside the step: interpolate, then polish on true RK steps
            theta = _bisect_hermite(y[1], y_new[1], k1[1], f_new[1], h, ground, False)
            h_hit = theta * h
            y_hit = y_new
            f_hit = f_new
            for _ in range(IMPACT_POLISH_STEPS):
                code, y_try, f_try, _ = _dp_step(
                    model, root, t, y, h_hit, k1, p, settings, wake, breaks, coef
                )
                if code != REASON_NONE:
                    break
                y_hit = y_try
                f_hit = f_try
                miss = y_try[1] - ground
                if abs(miss) < IMPACT_TOLERANCE_M or f_try[1] >= 0.0:
                    break
                h_hit = min(h, max(0.0, h_hit - miss / f_try[1]))
            t = t + h_hit
            y = y_hit
            k1 = f_hit
            status = STATUS_IMPACT
        else:
            t = t + h
            y = y_new
            k1 = f_new
            if t >= t_max:
                status = STATUS_NO_IMPACT

        if model == MODEL_EXACT and (k1[0] != 0.0 or k1[1] != 0.0):
            gamma = math.atan2(k1[1], k1[0])
            gamma_unwrapped += _wrap(gamma - _wrap(gamma_unwrapped))
        alpha, attitude = _observe(model, y, gamma_unwrapped)
        out[O_ALPHA_MIN] = min(out[O_ALPHA_MIN], alpha)
        out[O_ALPHA_MAX] = max(out[O_ALPHA_MAX], alpha)
        out[O_ATTITUDE_MIN] = min(out[O_ATTITUDE_MIN], attitude)
        out[O_ATTITUDE_MAX] = max(out[O_ATTITUDE_MAX], attitude)
        if y[1] > out[O_APEX_Z]:
            out[O_APEX_Z] = y[1]
            out[O_APEX_TIME] = t
        if record:
            n_rec = _record(rec, n_rec, t, y, alpha, attitude, k1)
        h = min(h * factor, h_max)

    out[O_TIME] = t
    out[O_X] = y[0]
    out[O_Z] = y[1]
    out[O_VX] = k1[0]
    out[O_VZ] = k1[1]
    out[O_ALPHA_END], out[O_ATTITUDE_END] = _observe(model, y, gamma_unwrapped)
    out[O_STEPS] = steps
    out[O_REJECTED] = rejected
    return status, reason, n_rec


__all__ = ["N_OUT", "GroundImpact", "integrate_member"]
