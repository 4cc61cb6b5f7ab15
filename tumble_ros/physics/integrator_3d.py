"""Adaptive Dormand-Prince 5(4) integration of one member of the 3-D tumbling body (the kernel).

The same pair, controller and event strategy as the planar kernel (``integrator.py``; the pair
and the interpolant are ``dormand_prince.py``'s), on the 12-component state of ``tumbling.py``:
each member has its own parameters, release constants, step size and ground event, in compiled
code.

The ground impact is the downward crossing of the ellipsoidal height ``ground_altitude_m``
(``HeightCrossing``, the ``solve_ivp`` event protocol). ``dh/dt = v . up`` (the ellipsoid
normal) is exact, so the crossing is located on the step's cubic Hermite interpolant of ``h``
with those slopes, then polished by Newton iterations on true Runge-Kutta steps from the step's
start. The apex is the highest ``h``, located the same way.

The reported angles (angle of attack and pitch attitude) are observed at every accepted step
(``angles_3d._observe``) and unwrapped here. The array fronts that Python calls are
``fronts_3d``'s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .aerodynamics import WAKE_OFF
from .angles_3d import _observe, _release_heading
from .atmosphere import TOP_ALTITUDE_M, density_at
from .dormand_prince import (
    BETA,
    EXPONENT,
    IMPACT_POLISH_STEPS,
    IMPACT_TOLERANCE_M,
    MAX_FACTOR,
    MIN_FACTOR,
    SAFETY,
    _bisect_hermite,
    _hermite,
)
from .earth import EARTH_RATE_RAD_S
from .integrator import _wrap
from .layout import (
    C_NORMAL,
    GEOMETRY_ROUND,
    N_STATE_3D,
    P_CD_FACTOR,
    P_DENSITY_FACTOR,
    P_HALF_AREA_PER_MASS,
    Q_ALPHA_END,
    Q_ALPHA_MAX,
    Q_ALPHA_MIN,
    Q_ALPHA_START,
    Q_APEX_HEIGHT,
    Q_APEX_TIME,
    Q_ATTITUDE_END,
    Q_ATTITUDE_MAX,
    Q_ATTITUDE_MIN,
    Q_HEIGHT,
    Q_POSITION,
    Q_REJECTED,
    Q_STEPS,
    Q_TIME,
    Q_VELOCITY,
    REASON_BELOW_GROUND,
    REASON_MAX_STEPS,
    REASON_NON_FINITE,
    REASON_NONE,
    REASON_STEP_UNDERFLOW,
    STATUS_FAILED,
    STATUS_IMPACT,
    STATUS_NO_IMPACT,
    STATUS_RUNNING,
    T_ATOL_0,
    T_CONSTANT_DENSITY,
    T_GEOMETRY,
    T_GROUND_HEIGHT,
    T_MAX_STEP,
    T_MAX_STEPS,
    T_MAX_TIME,
    T_RTOL,
    W_ALPHA,
    W_ATTITUDE,
    W_DERIVATIVE,
    W_HEIGHT,
    W_STATE,
    W_TIME,
)
from .stages_3d import dp_step, error_norm, rhs, step1

#: How far past the top of the atmosphere a step that reaches it ends, m.
_TOP_MARGIN_M = 1.0
#: Largest turn of the body relative to the Earth in one step above the atmosphere, rad.
_MAX_VACUUM_TURN_RAD = 0.5
#: Velocity error of a kink inside a step per unit of min(x, 1 - x) J h^2 (x: where in the step,
#: J: the jump of the acceleration's rate): the Dormand-Prince weights give 0.09 near the start
#: and 0.13 near the end of a step for |t - x|; with a margin.
_KINK_ERROR = 0.13
#: log of the smallest previous error the PI controller remembers (1e-4, as in integrator.py).
_LOG_MIN_ERROR = math.log(1e-4)


class HeightCrossing:
    """Terminal event: ellipsoidal height minus the ground height, crossing zero downward.

    Same protocol as an event of ``scipy.integrate.solve_ivp`` (``terminal``, ``direction``);
    ``height`` maps a state vector to its ellipsoidal height (m).
    """

    terminal = True
    direction = -1.0

    def __init__(self, ground_height_m: float, height) -> None:  # type: ignore[no-untyped-def]
        self.ground_height_m = ground_height_m
        self.height = height

    def __call__(self, t: float, y: np.ndarray) -> float:
        return float(self.height(y) - self.ground_height_m)


@njit(cache=True, nogil=True)
def _torque_free(y, y_new, f_new, h, omega) -> tuple:
    """``y_new`` and ``f_new`` with the attitude of the exact torque-free rotation from ``y``.

    Without air there is no moment: the inertial angular velocity w is constant in inertial
    space and the axis turns about it at |w| (Rodrigues' rotation); in the Earth-fixed frame,
    which turns at omega about z, both are seen turned back by omega h. The translation does
    not depend on the attitude there, so only these six components change.
    """
    bx, by, bz, wx, wy, wz = y[6], y[7], y[8], y[9], y[10], y[11]
    rate = math.sqrt(wx * wx + wy * wy + wz * wz)
    if rate > 0.0:
        kx, ky, kz = wx / rate, wy / rate, wz / rate
        c = math.cos(rate * h)
        sn = math.sin(rate * h)
        along = (kx * bx + ky * by + kz * bz) * (1.0 - c)
        ax = bx * c + (ky * bz - kz * by) * sn + kx * along
        ay = by * c + (kz * bx - kx * bz) * sn + ky * along
        az = bz * c + (kx * by - ky * bx) * sn + kz * along
    else:
        ax, ay, az = bx, by, bz
    # seen from the frame turned by omega h about z
    c = math.cos(omega * h)
    sn = math.sin(omega * h)
    bx, by, bz = c * ax + sn * ay, c * ay - sn * ax, az
    wx, wy = c * wx + sn * wy, c * wy - sn * wx
    state = (
        y_new[0], y_new[1], y_new[2], y_new[3], y_new[4], y_new[5], bx, by, bz, wx, wy, wz,
    )  # fmt: skip
    ez = wz - omega  # the attitude's rates as in tumbling_rhs, with no moment
    rates = (
        f_new[0], f_new[1], f_new[2], f_new[3], f_new[4], f_new[5],
        wy * bz - ez * by, ez * bx - wx * bz, wx * by - wy * bx, omega * wy, -omega * wx, 0.0,
    )  # fmt: skip
    return state, rates


@njit(cache=True, nogil=True)
def _record(rec, n, t, y, alpha, attitude, height, f) -> int:
    if n >= rec.shape[0]:
        return n
    rec[n, W_TIME] = t
    for i in range(N_STATE_3D):
        rec[n, W_STATE + i] = y[i]
        rec[n, W_DERIVATIVE + i] = f[i]
    rec[n, W_ALPHA] = alpha
    rec[n, W_ATTITUDE] = attitude
    rec[n, W_HEIGHT] = height
    return n + 1


# IEEE division (inf/nan) instead of ZeroDivisionError: a bad member fails on its own as
# non-finite or as a step size underflow instead of aborting the batch (docs/robustness.md).
@njit(cache=True, nogil=True, error_model="numpy")
def integrate_release(
    y0, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind, out, record, rec
) -> tuple:
    """Integrate one member from t = 0 to ground impact or the maximum fall time.

    Parameters
    ----------
    y0 : 12-tuple, initial state (``layout.Y3_*``); c : N_RELEASE-tuple of release constants;
    p : the kernel's parameter tuple; s : N_SETTINGS_3D-tuple; breaks, coef : aero table
    splines or None; wind_h, wind_t : the wind profile's kernel arrays, has_wind : use them;
    out : (N_OUT_3D,) results, written in place; record : bool, store every accepted step in
    ``rec`` (n, N_RECORD_3D).

    Returns
    -------
    (status, reason, n_recorded)
    """
    ground = s[T_GROUND_HEIGHT]
    t_max = s[T_MAX_TIME]
    h_max = s[T_MAX_STEP]
    if h_max <= 0.0:
        h_max = t_max
    max_steps = int(s[T_MAX_STEPS])
    rtol = s[T_RTOL]

    y = y0
    t = 0.0
    n_rec = 0
    status = STATUS_RUNNING
    reason = REASON_NONE
    code, k1, place = rhs(y, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind)
    n_prev = (c[C_NORMAL], c[C_NORMAL + 1], c[C_NORMAL + 2])
    e_prev = _release_heading(y, c, s)
    moving, alpha_raw, n_prev, attitude_raw, e_prev, sine = _observe(
        y, place, c, s, wind_h, wind_t, has_wind, n_prev, e_prev
    )
    height = place[0]
    alpha = alpha_raw
    attitude = attitude_raw
    out[Q_ALPHA_START] = alpha
    out[Q_APEX_HEIGHT] = height
    out[Q_APEX_TIME] = 0.0
    out[Q_ALPHA_MIN] = alpha
    out[Q_ALPHA_MAX] = alpha
    out[Q_ATTITUDE_MIN] = attitude
    out[Q_ATTITUDE_MAX] = attitude
    if record:
        n_rec = _record(rec, n_rec, t, y, alpha, attitude, height, k1)
    if code != REASON_NONE:
        status = STATUS_FAILED
        reason = code
    elif height < ground:
        status = STATUS_FAILED
        reason = REASON_BELOW_GROUND

    # Initial step (Hairer, Norsett & Wanner II.4): from the scaled sizes of y and f.
    d0 = 0.0
    d1 = 0.0
    for i in range(N_STATE_3D):
        scale = s[T_ATOL_0 + i] + rtol * abs(y[i])
        d0 += (y[i] / scale) ** 2
        d1 += (k1[i] / scale) ** 2
    d0 = math.sqrt(d0 / N_STATE_3D)
    d1 = math.sqrt(d1 / N_STATE_3D)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h = min(h, h_max, t_max)
    if status == STATUS_RUNNING:
        y_probe = step1(y, h, k1, 1.0)
        code, f_probe, _ = rhs(y_probe, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind)
        if code == REASON_NONE:
            d2 = 0.0
            for i in range(N_STATE_3D):
                scale = s[T_ATOL_0 + i] + rtol * abs(y[i])
                d2 += ((f_probe[i] - k1[i]) / scale) ** 2
            d2 = math.sqrt(d2 / N_STATE_3D) / h
            big = max(d1, d2)
            h1 = max(1e-6, h * 1e-3) if big <= 1e-15 else (0.01 / big) ** 0.2
            h = min(100.0 * h, h1, h_max, t_max)

    log_err_old = _LOG_MIN_ERROR
    # steps end at the top of the atmosphere (USSA76: the density jumps there)
    top_of_air = s[T_CONSTANT_DENSITY] < 0.0
    no_air = p[P_DENSITY_FACTOR] == 0.0 or s[T_CONSTANT_DENSITY] == 0.0
    omega = EARTH_RATE_RAD_S if s[T_GEOMETRY] == GEOMETRY_ROUND else 0.0
    # C_D has a kink at sin(alpha) = 0 with the wake term (and may with a table)
    kinks = (
        p[P_DENSITY_FACTOR] != 0.0
        and s[T_CONSTANT_DENSITY] != 0.0
        and (wake != WAKE_OFF or breaks is not None)
    )
    landing = False  # this step was cut back to a discontinuity: no second look
    aimed = False  # this step was shortened to end on the next kink, as predicted
    h_resume = h
    alpha_before = alpha
    t_before = -1.0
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
        if (
            kinks
            and not landing
            and not aimed
            and t_before >= 0.0
            and (not top_of_air or place[0] < TOP_ALTITUDE_M)
        ):
            # aim the step at the next kink (alpha at a multiple of pi), predicted from the
            # rate of alpha over the last step, rather than find it inside the step afterwards
            rate = (alpha - alpha_before) / (t - t_before)
            turns = alpha / math.pi
            if rate > 0.0:
                ahead = (math.floor(turns) + 1.0 - turns) * math.pi / rate
            elif rate < 0.0:
                ahead = (turns - math.ceil(turns) + 1.0) * math.pi / -rate
            else:
                ahead = h
            # (not when it is just ahead: the last step ended on it, or nearly)
            if 0.01 * h < ahead < h:
                h_resume = h
                h = ahead
                aimed = True
        if h < 1e-12 * max(1.0, abs(t)) * 16.0:
            status = STATUS_FAILED
            reason = last_code if last_code != REASON_NONE else REASON_STEP_UNDERFLOW
            break
        # Above the atmosphere the attitude turns free of torque: it is advanced exactly
        # (_torque_free), and only the translation's error decides the step, but for the
        # reported angles to stay continuous (and their ranges sampled) the body turns at
        # most _MAX_VACUUM_TURN_RAD relative to the Earth per step.
        vacuum = no_air or (top_of_air and place[0] > TOP_ALTITUDE_M)
        if vacuum:
            turn_rate = math.sqrt(y[9] * y[9] + y[10] * y[10] + (y[11] - omega) ** 2)
            if turn_rate * h > _MAX_VACUUM_TURN_RAD:
                h = _MAX_VACUUM_TURN_RAD / turn_rate
        code, y_new, f_new, error, place_new = dp_step(
            y, h, k1, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind
        )
        if code != REASON_NONE:
            last_code = code
            h *= 0.25
            rejected += 1
            rejected_last = True
            continue
        err = error_norm(y, y_new, error, s, 6 if vacuum else N_STATE_3D)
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
        if vacuum:
            y_new, f_new = _torque_free(y, y_new, f_new, h, omega)
        seen = _observe(y_new, place_new, c, s, wind_h, wind_t, has_wind, n_prev, e_prev)
        if not landing:
            # End the step on a discontinuity rather than integrate across it, then go on with
            # the step size that reached it. The density jumps at the top of the modelled
            # atmosphere (end just past it, on the side the body is going to); C_D has a kink
            # where alpha crosses 0 or 180 deg (|sin alpha| in the wake term, eq. 23), which
            # the embedded error estimate underrates (end near it, by linear interpolation of
            # sin alpha, unless its own error estimate is within the tolerance).
            fraction = 1.0
            if top_of_air and (place[0] - TOP_ALTITUDE_M) * (place_new[0] - TOP_ALTITUDE_M) < 0.0:
                target = TOP_ALTITUDE_M + (_TOP_MARGIN_M if place_new[1] > 0.0 else -_TOP_MARGIN_M)
                fraction = _bisect_hermite(
                    place[0], place_new[0], place[1], place_new[1], h, target, False
                )
            elif (
                kinks
                and moving
                and seen[0]
                and sine * seen[5] < 0.0
                and (not top_of_air or min(place[0], place_new[0]) < TOP_ALTITUDE_M)
            ):
                fraction = sine / (sine - seen[5])
                # A kink at a fraction x of a step leaves a velocity error of about
                # _KINK_ERROR min(x, 1 - x) J h^2, J the jump of the drag's rate across it:
                # (rho S U^2 / 2m) times the jump of dC_D/dalpha, pi for the wake term, times
                # alpha'. Where that is within the step's velocity tolerance the step stands.
                rho = s[T_CONSTANT_DENSITY]
                if rho < 0.0:
                    rho = density_at(place_new[0])
                speed_sq = y_new[3] * y_new[3] + y_new[4] * y_new[4] + y_new[5] * y_new[5]
                jump = (
                    math.pi
                    * p[P_CD_FACTOR]
                    * rho
                    * p[P_DENSITY_FACTOR]
                    * p[P_HALF_AREA_PER_MASS]
                    * speed_sq
                    * abs(seen[5] - sine)
                    / h
                )
                miss = _KINK_ERROR * min(fraction, 1.0 - fraction) * jump * h * h
                # as the error norm would weigh it: one component's error in an RMS of twelve
                tolerance = s[T_ATOL_0 + 3] + s[T_RTOL] * math.sqrt(speed_sq)
                if miss < tolerance * math.sqrt(N_STATE_3D):
                    fraction = 1.0
            if fraction < 1.0:
                h_resume = h
                h = max(fraction * h, 1e-3 * h)
                landing = True
                rejected += 1
                continue
        last_code = REASON_NONE
        # PI step-size proposal, SAFETY err^-EXPONENT err_old^BETA, with one log and one exp
        if err > 0.0:
            log_err = math.log(err)
            factor = SAFETY * math.exp(BETA * log_err_old - EXPONENT * log_err)
            log_err_old = max(log_err, _LOG_MIN_ERROR)
        else:
            factor = MAX_FACTOR
            log_err_old = _LOG_MIN_ERROR
        factor = min(MAX_FACTOR, max(MIN_FACTOR, factor))
        if rejected_last:
            factor = min(1.0, factor)
        rejected_last = False
        steps += 1
        h_next = h_resume if (landing or aimed) else h * factor
        landing = False
        aimed = False
        alpha_before = alpha
        t_before = t

        height = place[0]
        climb = place[1]
        height_new = place_new[0]
        climb_new = place_new[1]
        # apex inside the step: dh/dt turns from positive to non-positive
        if climb > 0.0 and climb_new <= 0.0:
            theta = _bisect_hermite(height, height_new, climb, climb_new, h, 0.0, True)
            apex = _hermite(theta, height, height_new, climb, climb_new, h)
            if apex > out[Q_APEX_HEIGHT]:
                out[Q_APEX_HEIGHT] = apex
                out[Q_APEX_TIME] = t + theta * h

        if height_new < ground:
            # ground impact inside the step: interpolate, then polish on true RK steps
            theta = _bisect_hermite(height, height_new, climb, climb_new, h, ground, False)
            h_hit = theta * h
            y_hit = y_new
            f_hit = f_new
            place_hit = place_new
            for _ in range(IMPACT_POLISH_STEPS):
                code, y_try, f_try, _, place_try = dp_step(
                    y, h_hit, k1, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind
                )
                if code != REASON_NONE:
                    break
                if vacuum:
                    y_try, f_try = _torque_free(y, y_try, f_try, h_hit, omega)
                y_hit = y_try
                f_hit = f_try
                place_hit = place_try
                miss = place_try[0] - ground
                if abs(miss) < IMPACT_TOLERANCE_M or place_try[1] >= 0.0:
                    break
                h_hit = min(h, max(0.0, h_hit - miss / place_try[1]))
            t = t + h_hit
            y = y_hit
            k1 = f_hit
            place = place_hit
            status = STATUS_IMPACT
            seen = _observe(y, place, c, s, wind_h, wind_t, has_wind, n_prev, e_prev)
        else:
            t = t + h
            y = y_new
            k1 = f_new
            place = place_new
            if t >= t_max:
                status = STATUS_NO_IMPACT

        moving, alpha_raw, n_prev, attitude_raw, e_prev, sine = seen
        height = place[0]
        if moving:
            alpha += _wrap(alpha_raw - _wrap(alpha))
        attitude += _wrap(attitude_raw - _wrap(attitude))
        out[Q_ALPHA_MIN] = min(out[Q_ALPHA_MIN], alpha)
        out[Q_ALPHA_MAX] = max(out[Q_ALPHA_MAX], alpha)
        out[Q_ATTITUDE_MIN] = min(out[Q_ATTITUDE_MIN], attitude)
        out[Q_ATTITUDE_MAX] = max(out[Q_ATTITUDE_MAX], attitude)
        if height > out[Q_APEX_HEIGHT]:
            out[Q_APEX_HEIGHT] = height
            out[Q_APEX_TIME] = t
        if record:
            n_rec = _record(rec, n_rec, t, y, alpha, attitude, height, k1)
        h = min(h_next, h_max)

    out[Q_TIME] = t
    for i in range(3):
        out[Q_POSITION + i] = c[i] + y[i]
        out[Q_VELOCITY + i] = y[3 + i]
    out[Q_HEIGHT] = height
    out[Q_ALPHA_END] = alpha
    out[Q_ATTITUDE_END] = attitude
    out[Q_STEPS] = steps
    out[Q_REJECTED] = rejected
    return status, reason, n_rec


__all__ = ["HeightCrossing", "integrate_release"]
