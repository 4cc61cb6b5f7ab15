"""The Dormand-Prince 5(4) stages on the 3-D model's 12-component state (tuples).

One step of the pair (Dormand & Prince 1980; the tableau of ``dormand_prince.py``) with the
right-hand side of ``tumbling.py`` inlined into each stage, its embedded error estimate and the
scaled RMS norm of it; ``integrator_3d.py`` drives the steps. The stages' linear combinations
have one function per number of terms: multiplying by the tableau's zeros would cost as much as
the nonzero terms (IEEE arithmetic cannot drop them), and the tuples stay in registers.
"""

from __future__ import annotations

import math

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
    E1,
    E3,
    E4,
    E5,
    E6,
    E7,
)
from .layout import REASON_NON_FINITE, REASON_NONE, T_ATOL_0, T_RTOL
from .tumbling import tumbling_rhs

#: The place (h, dh/dt, up) of a failed stage: never used.
_NOWHERE = (0.0, 0.0, 0.0, 0.0, 1.0)


@njit(cache=True, nogil=True, inline="always")
def rhs(y, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind) -> tuple:
    """(reason code, dy/dt, place); non-finite derivatives are a failure."""
    code, f, place = tumbling_rhs(y, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind)
    # one test for all twelve: a sum is non-finite when a term is (or the sum overflows, far
    # beyond any state the model can carry)
    total = f[0] + f[1] + f[2] + f[3] + f[4] + f[5] + f[6] + f[7] + f[8] + f[9] + f[10] + f[11]
    if code == REASON_NONE and not math.isfinite(total):
        code = REASON_NON_FINITE
    return code, f, place


@njit(cache=True, nogil=True)
def step1(y, h, k1, a1) -> tuple:
    """y + h a1 k1 on 12-tuples."""
    return (
        y[0] + h * (a1 * k1[0]),
        y[1] + h * (a1 * k1[1]),
        y[2] + h * (a1 * k1[2]),
        y[3] + h * (a1 * k1[3]),
        y[4] + h * (a1 * k1[4]),
        y[5] + h * (a1 * k1[5]),
        y[6] + h * (a1 * k1[6]),
        y[7] + h * (a1 * k1[7]),
        y[8] + h * (a1 * k1[8]),
        y[9] + h * (a1 * k1[9]),
        y[10] + h * (a1 * k1[10]),
        y[11] + h * (a1 * k1[11]),
    )


@njit(cache=True, nogil=True)
def _step2(y, h, k1, a1, k2, a2) -> tuple:
    """y + h (a1 k1 + a2 k2) on 12-tuples."""
    return (
        y[0] + h * (a1 * k1[0] + a2 * k2[0]),
        y[1] + h * (a1 * k1[1] + a2 * k2[1]),
        y[2] + h * (a1 * k1[2] + a2 * k2[2]),
        y[3] + h * (a1 * k1[3] + a2 * k2[3]),
        y[4] + h * (a1 * k1[4] + a2 * k2[4]),
        y[5] + h * (a1 * k1[5] + a2 * k2[5]),
        y[6] + h * (a1 * k1[6] + a2 * k2[6]),
        y[7] + h * (a1 * k1[7] + a2 * k2[7]),
        y[8] + h * (a1 * k1[8] + a2 * k2[8]),
        y[9] + h * (a1 * k1[9] + a2 * k2[9]),
        y[10] + h * (a1 * k1[10] + a2 * k2[10]),
        y[11] + h * (a1 * k1[11] + a2 * k2[11]),
    )


@njit(cache=True, nogil=True)
def _step3(y, h, k1, a1, k2, a2, k3, a3) -> tuple:
    """y + h (a1 k1 + ... + a3 k3) on 12-tuples."""
    return (
        y[0] + h * (a1 * k1[0] + a2 * k2[0] + a3 * k3[0]),
        y[1] + h * (a1 * k1[1] + a2 * k2[1] + a3 * k3[1]),
        y[2] + h * (a1 * k1[2] + a2 * k2[2] + a3 * k3[2]),
        y[3] + h * (a1 * k1[3] + a2 * k2[3] + a3 * k3[3]),
        y[4] + h * (a1 * k1[4] + a2 * k2[4] + a3 * k3[4]),
        y[5] + h * (a1 * k1[5] + a2 * k2[5] + a3 * k3[5]),
        y[6] + h * (a1 * k1[6] + a2 * k2[6] + a3 * k3[6]),
        y[7] + h * (a1 * k1[7] + a2 * k2[7] + a3 * k3[7]),
        y[8] + h * (a1 * k1[8] + a2 * k2[8] + a3 * k3[8]),
        y[9] + h * (a1 * k1[9] + a2 * k2[9] + a3 * k3[9]),
        y[10] + h * (a1 * k1[10] + a2 * k2[10] + a3 * k3[10]),
        y[11] + h * (a1 * k1[11] + a2 * k2[11] + a3 * k3[11]),
    )


@njit(cache=True, nogil=True)
def _step4(y, h, k1, a1, k2, a2, k3, a3, k4, a4) -> tuple:
    """y + h (a1 k1 + ... + a4 k4) on 12-tuples."""
    return (
        y[0] + h * (a1 * k1[0] + a2 * k2[0] + a3 * k3[0] + a4 * k4[0]),
        y[1] + h * (a1 * k1[1] + a2 * k2[1] + a3 * k3[1] + a4 * k4[1]),
        y[2] + h * (a1 * k1[2] + a2 * k2[2] + a3 * k3[2] + a4 * k4[2]),
        y[3] + h * (a1 * k1[3] + a2 * k2[3] + a3 * k3[3] + a4 * k4[3]),
        y[4] + h * (a1 * k1[4] + a2 * k2[4] + a3 * k3[4] + a4 * k4[4]),
        y[5] + h * (a1 * k1[5] + a2 * k2[5] + a3 * k3[5] + a4 * k4[5]),
        y[6] + h * (a1 * k1[6] + a2 * k2[6] + a3 * k3[6] + a4 * k4[6]),
        y[7] + h * (a1 * k1[7] + a2 * k2[7] + a3 * k3[7] + a4 * k4[7]),
        y[8] + h * (a1 * k1[8] + a2 * k2[8] + a3 * k3[8] + a4 * k4[8]),
        y[9] + h * (a1 * k1[9] + a2 * k2[9] + a3 * k3[9] + a4 * k4[9]),
        y[10] + h * (a1 * k1[10] + a2 * k2[10] + a3 * k3[10] + a4 * k4[10]),
        y[11] + h * (a1 * k1[11] + a2 * k2[11] + a3 * k3[11] + a4 * k4[11]),
    )


@njit(cache=True, nogil=True)
def _step5(y, h, k1, a1, k2, a2, k3, a3, k4, a4, k5, a5) -> tuple:
    """y + h (a1 k1 + ... + a5 k5) on 12-tuples."""
    return (
        y[0] + h * (a1 * k1[0] + a2 * k2[0] + a3 * k3[0] + a4 * k4[0] + a5 * k5[0]),
        y[1] + h * (a1 * k1[1] + a2 * k2[1] + a3 * k3[1] + a4 * k4[1] + a5 * k5[1]),
        y[2] + h * (a1 * k1[2] + a2 * k2[2] + a3 * k3[2] + a4 * k4[2] + a5 * k5[2]),
        y[3] + h * (a1 * k1[3] + a2 * k2[3] + a3 * k3[3] + a4 * k4[3] + a5 * k5[3]),
        y[4] + h * (a1 * k1[4] + a2 * k2[4] + a3 * k3[4] + a4 * k4[4] + a5 * k5[4]),
        y[5] + h * (a1 * k1[5] + a2 * k2[5] + a3 * k3[5] + a4 * k4[5] + a5 * k5[5]),
        y[6] + h * (a1 * k1[6] + a2 * k2[6] + a3 * k3[6] + a4 * k4[6] + a5 * k5[6]),
        y[7] + h * (a1 * k1[7] + a2 * k2[7] + a3 * k3[7] + a4 * k4[7] + a5 * k5[7]),
        y[8] + h * (a1 * k1[8] + a2 * k2[8] + a3 * k3[8] + a4 * k4[8] + a5 * k5[8]),
        y[9] + h * (a1 * k1[9] + a2 * k2[9] + a3 * k3[9] + a4 * k4[9] + a5 * k5[9]),
        y[10] + h * (a1 * k1[10] + a2 * k2[10] + a3 * k3[10] + a4 * k4[10] + a5 * k5[10]),
        y[11] + h * (a1 * k1[11] + a2 * k2[11] + a3 * k3[11] + a4 * k4[11] + a5 * k5[11]),
    )


@njit(cache=True, nogil=True)
def _sum6(h, k1, a1, k2, a2, k3, a3, k4, a4, k5, a5, k6, a6) -> tuple:
    """h (a1 k1 + ... + a6 k6) on 12-tuples (the error estimate)."""
    return (
        h * (a1 * k1[0] + a2 * k2[0] + a3 * k3[0] + a4 * k4[0] + a5 * k5[0] + a6 * k6[0]),
        h * (a1 * k1[1] + a2 * k2[1] + a3 * k3[1] + a4 * k4[1] + a5 * k5[1] + a6 * k6[1]),
        h * (a1 * k1[2] + a2 * k2[2] + a3 * k3[2] + a4 * k4[2] + a5 * k5[2] + a6 * k6[2]),
        h * (a1 * k1[3] + a2 * k2[3] + a3 * k3[3] + a4 * k4[3] + a5 * k5[3] + a6 * k6[3]),
        h * (a1 * k1[4] + a2 * k2[4] + a3 * k3[4] + a4 * k4[4] + a5 * k5[4] + a6 * k6[4]),
        h * (a1 * k1[5] + a2 * k2[5] + a3 * k3[5] + a4 * k4[5] + a5 * k5[5] + a6 * k6[5]),
        h * (a1 * k1[6] + a2 * k2[6] + a3 * k3[6] + a4 * k4[6] + a5 * k5[6] + a6 * k6[6]),
        h * (a1 * k1[7] + a2 * k2[7] + a3 * k3[7] + a4 * k4[7] + a5 * k5[7] + a6 * k6[7]),
        h * (a1 * k1[8] + a2 * k2[8] + a3 * k3[8] + a4 * k4[8] + a5 * k5[8] + a6 * k6[8]),
        h * (a1 * k1[9] + a2 * k2[9] + a3 * k3[9] + a4 * k4[9] + a5 * k5[9] + a6 * k6[9]),
        h * (a1 * k1[10] + a2 * k2[10] + a3 * k3[10] + a4 * k4[10] + a5 * k5[10] + a6 * k6[10]),
        h * (a1 * k1[11] + a2 * k2[11] + a3 * k3[11] + a4 * k4[11] + a5 * k5[11] + a6 * k6[11]),
    )


@njit(cache=True, nogil=True)
def dp_step(y, h, k1, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind) -> tuple:
    """One Dormand-Prince step from y with k1 = f(y) (the model is autonomous).

    Returns (reason code, y_new (5th order), f(y_new) (FSAL), error estimate, the place of
    y_new (h, dh/dt, up; see ``tumbling_rhs``)).
    """
    code, k2, _ = rhs(step1(y, h, k1, A21), c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind)
    if code != REASON_NONE:
        return code, y, k1, k1, _NOWHERE
    code, k3, _ = rhs(
        _step2(y, h, k1, A31, k2, A32), c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind
    )
    if code != REASON_NONE:
        return code, y, k1, k1, _NOWHERE
    code, k4, _ = rhs(
        _step3(y, h, k1, A41, k2, A42, k3, A43),
        c,
        p,
        s,
        wake,
        breaks,
        coef,
        wind_h,
        wind_t,
        has_wind,
    )
    if code != REASON_NONE:
        return code, y, k1, k1, _NOWHERE
    code, k5, _ = rhs(
        _step4(y, h, k1, A51, k2, A52, k3, A53, k4, A54),
        c,
        p,
        s,
        wake,
        breaks,
        coef,
        wind_h,
        wind_t,
        has_wind,
    )
    if code != REASON_NONE:
        return code, y, k1, k1, _NOWHERE
    code, k6, _ = rhs(
        _step5(y, h, k1, A61, k2, A62, k3, A63, k4, A64, k5, A65),
        c,
        p,
        s,
        wake,
        breaks,
        coef,
        wind_h,
        wind_t,
        has_wind,
    )
    if code != REASON_NONE:
        return code, y, k1, k1, _NOWHERE
    y_new = _step5(y, h, k1, B1, k3, B3, k4, B4, k5, B5, k6, B6)
    code, k7, place = rhs(y_new, c, p, s, wake, breaks, coef, wind_h, wind_t, has_wind)
    error = _sum6(h, k1, E1, k3, E3, k4, E4, k5, E5, k6, E6, k7, E7)
    return code, y_new, k7, error, place


@njit(cache=True, nogil=True)
def error_norm(y, y_new, error, s, components) -> float:
    """Scaled RMS norm of the embedded 4th-order error estimate of the first ``components``."""
    rtol = s[T_RTOL]
    total = 0.0
    for i in range(components):
        scale = s[T_ATOL_0 + i] + rtol * max(abs(y[i]), abs(y_new[i]))
        ratio = error[i] / scale
        total += ratio * ratio
    return math.sqrt(total / components)
