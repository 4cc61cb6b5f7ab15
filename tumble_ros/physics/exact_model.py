"""The exact fourth-order planar rigid-body model (paper eqs. 1a-1c, gravity included).

No free-fall approximation: the airspeed U and flight-path angle gamma of eqs. 1a-1b
are carried as the Cartesian velocity (dX/dt, dZ/dt), which stays regular when the
speed passes through zero at the apex of a steep fall. With the pitch attitude
theta = gamma + alpha (docs/model.md, section 1; the paper's text calls alpha - gamma
the pitch angle, at odds with its own eq. 1c), the pitching-moment equation 1c
reads I theta'' = M.

State y = (X, Z, dX/dt, dZ/dt, theta, theta'). States, member parameters and
settings are passed as tuples (see ``layout``): the compiled kernel keeps them in
registers.
"""

from __future__ import annotations

import math

from numba import njit

from .aerodynamics import aero_coefficients
from .atmosphere import density_at
from .layout import (
    P_AREA,
    P_CD0,
    P_CD_FACTOR,
    P_CL_ALPHA,
    P_CL_FACTOR,
    P_CM_ALPHA,
    P_CM_FACTOR,
    P_DENSITY_FACTOR,
    P_HALF_AREA_LENGTH_PER_INERTIA,
    P_HALF_AREA_PER_MASS,
    P_K_INDUCED,
    P_MASS,
    REASON_NONE,
    S_CONSTANT_DENSITY,
    S_GRAVITY,
    S_ORIGIN_ALTITUDE,
)


@njit(cache=True, nogil=True)
def air_density(z_m, p, settings) -> float:
    """Density seen by a member at world height z: USSA76 (or constant) times its factor."""
    rho = settings[S_CONSTANT_DENSITY]
    if rho < 0.0:
        rho = density_at(settings[S_ORIGIN_ALTITUDE] + z_m)
    return rho * p[P_DENSITY_FACTOR]


@njit(cache=True, nogil=True)
def member_coefficients(sin_a, cos_a, p, wake_mode, breaks, coef) -> tuple:
    """A member's (C_L, C_D, C_M, dC_M/dalpha), its dispersion factors applied."""
    cl, cd, cm, dcm = aero_coefficients(
        sin_a,
        cos_a,
        p[P_CL_ALPHA],
        p[P_CM_ALPHA],
        p[P_CD0],
        p[P_K_INDUCED],
        wake_mode,
        breaks,
        coef,
    )
    return cl * p[P_CL_FACTOR], cd * p[P_CD_FACTOR], cm * p[P_CM_FACTOR], dcm * p[P_CM_FACTOR]


@njit(cache=True, nogil=True)
def exact_rhs(t, y, p, settings, wake_mode, breaks, coef) -> tuple:
    """Derivatives of the exact model: (reason code, dy/dt tuple); p is the kernel's tuple.

    m dU/dt = -D - m g sin(gamma)            (eq. 1a)
    m U dgamma/dt = L - m g cos(gamma)       (eq. 1b)
    I d2(theta)/dt2 = M,  theta = gamma + alpha   (eq. 1c)

    written with drag along -(u, w)/U and lift along (-w, u)/U, so that
    d(u, w)/dt = (rho S U / 2m) (-C_D u - C_L w, -C_D w + C_L u) - (0, g).
    """
    u = y[2]
    w = y[3]
    speed = math.sqrt(u * u + w * w)
    # alpha = theta - gamma from the attitude and the velocity direction, no atan2
    sin_t = math.sin(y[4])
    cos_t = math.cos(y[4])
    if speed > 0.0:
        inv_speed = 1.0 / speed
        sin_a = (sin_t * u - cos_t * w) * inv_speed
        cos_a = (cos_t * u + sin_t * w) * inv_speed
    else:  # no airspeed, no aerodynamic force: any alpha will do
        sin_a = 0.0
        cos_a = 1.0
    cl, cd, cm, _ = member_coefficients(sin_a, cos_a, p, wake_mode, breaks, coef)
    rho = air_density(y[1], p, settings)
    k = rho * p[P_HALF_AREA_PER_MASS] * speed
    return REASON_NONE, (
        u,
        w,
        k * (-cd * u - cl * w),
        k * (-cd * w + cl * u) - settings[S_GRAVITY],
        y[5],
        rho * speed * speed * p[P_HALF_AREA_LENGTH_PER_INERTIA] * cm,
    )


# IEEE division: a zero mass or inertia gives inf/nan (the member fails as non-finite),
# not ZeroDivisionError inside the compiled batch (see integrator.py).
@njit(cache=True, nogil=True, error_model="numpy")
def exact_initial_flight_path_rate(alpha0, speed, gamma0, z0, p, settings, wake_mode, breaks, coef):
    """gamma'(0) = (L/m - g cos gamma)/U of eq. 1b, rad/s (0 when U = 0)."""
    if speed <= 0.0:
        return 0.0
    cl, _, _, _ = member_coefficients(
        math.sin(alpha0), math.cos(alpha0), p, wake_mode, breaks, coef
    )
    rho = air_density(z0, p, settings)
    lift_per_mass = 0.5 * rho * speed * speed * p[P_AREA] * cl / p[P_MASS]
    return (lift_per_mass - settings[S_GRAVITY] * math.cos(gamma0)) / speed
