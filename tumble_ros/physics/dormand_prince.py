"""The Dormand-Prince 5(4) pair that both kernels step with, and the location of a crossing.

The tableau (Dormand & Prince 1980), the constants of Hairer's DOPRI5 PI step-size controller,
and the cubic Hermite interpolant of a quantity over an accepted step from its values and
slopes at the step's ends, with the bisection that finds where it (or its slope) crosses a
target: the ground impact and the apex of the planar kernel (``integrator.py``) and of the 3-D
kernel (``integrator_3d.py``) are located on it before the impact is polished on true steps.
"""

from __future__ import annotations

from numba import njit

# Dormand-Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Norsett & Wanner, table 5.2).
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = (
    9017.0 / 3168.0,
    -355.0 / 33.0,
    46732.0 / 5247.0,
    49.0 / 176.0,
    -5103.0 / 18656.0,
)
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
E1, E3, E4, E5, E6, E7 = (
    71.0 / 57600.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
)

# Step-size control (Hairer's DOPRI5 PI controller).
SAFETY = 0.9
BETA = 0.04
EXPONENT = 0.2 - 0.75 * BETA
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
IMPACT_TOLERANCE_M = 1e-7  # |Z - ground| after the impact polish
#: Most Newton steps of the impact polish. It takes two or three; at a grazing crossing (a body
#: released on the ground at rest: the height falls as t^2) Newton gains one bit per step.
IMPACT_POLISH_STEPS = 40


@njit(cache=True, nogil=True)
def _hermite(theta, z0, z1, d0, d1, h) -> float:
    """Cubic Hermite interpolant on a step at fraction theta (value)."""
    t2 = theta * theta
    t3 = t2 * theta
    return (
        (2.0 * t3 - 3.0 * t2 + 1.0) * z0
        + (t3 - 2.0 * t2 + theta) * h * d0
        + (-2.0 * t3 + 3.0 * t2) * z1
        + (t3 - t2) * h * d1
    )


@njit(cache=True, nogil=True)
def _hermite_slope(theta, z0, z1, d0, d1, h) -> float:
    """d/dt of the cubic Hermite interpolant at fraction theta."""
    t2 = theta * theta
    return (
        (6.0 * t2 - 6.0 * theta) * z0 / h
        + (3.0 * t2 - 4.0 * theta + 1.0) * d0
        + (-6.0 * t2 + 6.0 * theta) * z1 / h
        + (3.0 * t2 - 2.0 * theta) * d1
    )


@njit(cache=True, nogil=True)
def _bisect_hermite(z0, z1, d0, d1, h, target, slope) -> float:
    """Fraction of the step where the interpolant (slope=False) or its derivative
    (slope=True) crosses ``target``, by bisection (the bracket is known)."""
    lo = 0.0
    hi = 1.0
    if slope:
        f_lo = _hermite_slope(0.0, z0, z1, d0, d1, h) - target
    else:
        f_lo = _hermite(0.0, z0, z1, d0, d1, h) - target
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if slope:
            f_mid = _hermite_slope(mid, z0, z1, d0, d1, h) - target
        else:
            f_mid = _hermite(mid, z0, z1, d0, d1, h) - target
        if (f_mid > 0.0) == (f_lo > 0.0):
            lo = mid
            f_lo = f_mid
        else:
            hi = mid
        if hi - lo < 1e-13:
            break
    return 0.5 * (lo + hi)


@njit(cache=True, nogil=True)
def hermite_samples(knots, state, derivative, times, values, slopes) -> None:
    """The cubic Hermite spline through (knots, state, derivative) at ``times``, in place.

    ``knots`` (n,) increasing; ``state`` and ``derivative`` (n, k); ``times`` (m,) within
    [knots[0], knots[-1]], non-decreasing; ``values`` (m, k) get the spline's values and, when
    ``slopes`` has m rows, ``slopes`` its time derivatives. A time on a knot takes the step that
    starts there (the last knot, the last step's end).
    """
    last = knots.size - 2
    j = 0
    with_slopes = slopes.shape[0] == times.size
    for i in range(times.size):
        t = times[i]
        while j < last and knots[j + 1] <= t:
            j += 1
        h = knots[j + 1] - knots[j]
        theta = (t - knots[j]) / h
        for c in range(state.shape[1]):
            z0 = state[j, c]
            z1 = state[j + 1, c]
            d0 = derivative[j, c]
            d1 = derivative[j + 1, c]
            values[i, c] = _hermite(theta, z0, z1, d0, d1, h)
            if with_slopes:
                slopes[i, c] = _hermite_slope(theta, z0, z1, d0, d1, h)


__all__ = [
    "IMPACT_POLISH_STEPS",
    "hermite_samples",
    "A21",
    "A31",
    "A32",
    "A41",
    "A42",
    "A43",
    "A51",
    "A52",
    "A53",
    "A54",
    "A61",
    "A62",
    "A63",
    "A64",
    "A65",
    "B1",
    "B3",
    "B4",
    "B5",
    "B6",
    "BETA",
    "C2",
    "C3",
    "C4",
    "C5",
    "E1",
    "E3",
    "E4",
    "E5",
    "E6",
    "E7",
    "EXPONENT",
    "IMPACT_TOLERANCE_M",
    "MAX_FACTOR",
    "MIN_FACTOR",
    "SAFETY",
]
