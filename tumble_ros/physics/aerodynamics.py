"""Aerodynamic coefficients over the full circle of angle of attack (paper section 3).

Analytic coefficients (eqs. 16-23) or a tabulated CL/CD/CM(alpha) from a CSV,
interpolated with a periodic cubic spline. The scalar functions here are the one
source of truth for each equation: the integrator kernel calls them per member,
and :func:`coefficients` evaluates them on arrays for plots and tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

#: Wake-term variants of eq. 23 (``model.wake``).
WAKE_ABS, WAKE_SIGNED, WAKE_OFF = 0, 1, 2
WAKE_MODES = {"abs": WAKE_ABS, "signed": WAKE_SIGNED, "off": WAKE_OFF}

TWO_PI = 2.0 * math.pi


# The coefficients take sin(alpha) and cos(alpha) rather than alpha: eq. 17 is written
# that way, and the exact model knows them from the velocity and attitude without any
# inverse trigonometry (the kernel's hottest path).


@njit(cache=True, nogil=True)
def lift_coefficient(sin_a: float, cos_a: float, cl_alpha: float) -> float:
    """C_L = C_L_alpha sin(alpha) cos(alpha) = (1/2) C_L_alpha sin(2 alpha)  (eq. 17)."""
    return cl_alpha * sin_a * cos_a


@njit(cache=True, nogil=True)
def pitching_moment_coefficient(sin_a: float, cos_a: float, cm_alpha: float) -> float:
    """C_M = (1/2) C_M_alpha sin(2 alpha)  (eq. 19), with C_M_alpha = (a/l) C_L_alpha (eq. 20)."""
    return cm_alpha * sin_a * cos_a


@njit(cache=True, nogil=True)
def pitching_moment_slope(sin_a: float, cos_a: float, cm_alpha: float) -> float:
    """dC_M/dalpha = C_M_alpha cos(2 alpha); times alpha' it is eq. 22's dC_M/dt."""
    return cm_alpha * (cos_a * cos_a - sin_a * sin_a)


@njit(cache=True, nogil=True)
def wake_drag_coefficient(sin_a: float, wake_mode: int) -> float:
    """Wake drag of a lamina, 2 pi s / (4 + pi s)  (eq. 23, third term).

    ``s`` is |sin alpha| (``WAKE_ABS``, the default: a lamina's wake does not depend
    on which face meets the flow), sin alpha as printed (``WAKE_SIGNED``, negative
    drag for sin alpha < 0), or the term is dropped (``WAKE_OFF``).
    """
    if wake_mode == WAKE_OFF:
        return 0.0
    s = abs(sin_a) if wake_mode == WAKE_ABS else sin_a
    return 2.0 * math.pi * s / (4.0 + math.pi * s)


@njit(cache=True, nogil=True)
def drag_coefficient(
    sin_a: float, cos_a: float, cd0: float, k_induced: float, cl_alpha: float, wake_mode: int
) -> float:
    """C_D = C_D0 + K C_L^2 + wake term  (eq. 23)."""
    cl = lift_coefficient(sin_a, cos_a, cl_alpha)
    return cd0 + k_induced * cl * cl + wake_drag_coefficient(sin_a, wake_mode)


@njit(cache=True, nogil=True)
def _spline_eval(breaks: np.ndarray, coef: np.ndarray, row: int, alpha: float) -> tuple:
    """Value and slope of the periodic spline ``row`` of an aero table at alpha (rad)."""
    a = alpha - TWO_PI * math.floor(alpha / TWO_PI)
    n = breaks.size - 1
    lo = 0
    hi = n
    while hi - lo > 1:  # bisection: tables are small and may be non-uniform
        mid = (lo + hi) // 2
        if breaks[mid] <= a:
            lo = mid
        else:
            hi = mid
    dx = a - breaks[lo]
    c3 = coef[row, 0, lo]
    c2 = coef[row, 1, lo]
    c1 = coef[row, 2, lo]
    c0 = coef[row, 3, lo]
    value = ((c3 * dx + c2) * dx + c1) * dx + c0
    slope = (3.0 * c3 * dx + 2.0 * c2) * dx + c1
    return value, slope


@njit(cache=True, nogil=True)
def aero_coefficients(
    sin_a: float,
    cos_a: float,
    cl_alpha: float,
    cm_alpha: float,
    cd0: float,
    k_induced: float,
    wake_mode: int,
    table_breaks,
    table_coef,
) -> tuple:
    """(C_L, C_D, C_M, dC_M/dalpha) at the angle of attack given by its sine and cosine.

    With ``table_breaks`` None (the compiled kernel specialises on it) the analytic
    coefficients; otherwise the periodic splines of an :class:`AeroTable`.
    """
    if table_breaks is not None:
        alpha = math.atan2(sin_a, cos_a)
        cl, _ = _spline_eval(table_breaks, table_coef, 0, alpha)
        cd, _ = _spline_eval(table_breaks, table_coef, 1, alpha)
        cm, dcm = _spline_eval(table_breaks, table_coef, 2, alpha)
        return cl, cd, cm, dcm
    return (
        lift_coefficient(sin_a, cos_a, cl_alpha),
        drag_coefficient(sin_a, cos_a, cd0, k_induced, cl_alpha, wake_mode),
        pitching_moment_coefficient(sin_a, cos_a, cm_alpha),
        pitching_moment_slope(sin_a, cos_a, cm_alpha),
    )


@dataclass(frozen=True)
class AeroTable:
    """Tabulated coefficients over alpha in [0, 2 pi), as periodic cubic splines.

    Attributes
    ----------
    alpha_rad : ndarray
        Table angles, rad, strictly increasing in [0, 2 pi).
    cl, cd, cm : ndarray
        The coefficients at those angles.
    breaks : ndarray
        Spline breakpoints (the table angles closed with alpha_0 + 2 pi), rad.
    coef : ndarray, shape (3, 4, n)
        Spline polynomial coefficients of CL, CD, CM (scipy's PPoly layout).
    """

    alpha_rad: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray
    breaks: np.ndarray
    coef: np.ndarray

    @classmethod
    def from_arrays(
        cls, alpha_deg: np.ndarray, cl: np.ndarray, cd: np.ndarray, cm: np.ndarray
    ) -> AeroTable:
        """Build the periodic splines; raises ValueError on an unusable table."""
        alpha_deg = np.asarray(alpha_deg, dtype=float)
        columns = [np.asarray(c, dtype=float) for c in (cl, cd, cm)]
        if alpha_deg.ndim != 1 or alpha_deg.size < 4:
            raise ValueError("aero table needs at least 4 rows")
        if not all(np.all(np.isfinite(c)) for c in (alpha_deg, *columns)):
            raise ValueError("aero table has non-finite values")
        if np.any(np.diff(alpha_deg) <= 0):
            raise ValueError("aero table alpha_deg must be strictly increasing")
        if alpha_deg[0] < 0.0 or alpha_deg[-1] > 360.0:
            raise ValueError("aero table alpha_deg must lie in [0, 360]")
        if math.isclose(alpha_deg[-1] - alpha_deg[0], 360.0):
            # a closing row at +360 deg repeats the first: it must agree and is dropped
            if not all(math.isclose(c[0], c[-1], rel_tol=1e-9, abs_tol=1e-12) for c in columns):
                raise ValueError("aero table rows at alpha and alpha + 360 deg differ")
            alpha_deg = alpha_deg[:-1]
            columns = [c[:-1] for c in columns]
        # full circle: the wrap-around gap (last row to 360) no wider than the widest spacing
        spacing = np.diff(alpha_deg).max() if alpha_deg.size > 1 else 360.0
        if 360.0 - alpha_deg[-1] > spacing * (1.0 + 1e-9):
            raise ValueError(
                f"aero table must cover the full circle (0-360 deg): it stops at "
                f"{alpha_deg[-1]:g} deg, {360.0 - alpha_deg[-1]:g} deg short of 360 with rows "
                f"at most {spacing:g} deg apart"
            )
        if alpha_deg[0] != 0.0:
            raise ValueError("aero table must start at alpha_deg = 0")
        alpha = np.radians(alpha_deg)
        breaks = np.append(alpha, alpha[0] + TWO_PI)
        # Imported here: only a table needs scipy.interpolate, and it is slow to import (the
        # node's start-up pays for it otherwise).
        from scipy.interpolate import CubicSpline

        coef = np.empty((3, 4, alpha.size))
        for row, values in enumerate(columns):
            spline = CubicSpline(breaks, np.append(values, values[0]), bc_type="periodic")
            coef[row] = spline.c
        return cls(alpha, columns[0], columns[1], columns[2], breaks, np.ascontiguousarray(coef))

    @classmethod
    def from_csv(cls, path: str | Path) -> AeroTable:
        """Read ``alpha_deg, cl, cd, cm`` (header row required) from a CSV file."""
        path = Path(path)
        try:
            data = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
        except OSError as exc:
            raise ValueError(f"cannot read aero table {path}: {exc}") from None
        except (ValueError, IndexError, UnicodeDecodeError) as exc:  # numpy's parser errors
            raise ValueError(f"aero table {path} is not a readable CSV ({exc})") from None
        if data.dtype.names is None or data.size == 0:
            raise ValueError(f"aero table {path} has no rows")
        names = {n.lower() for n in (data.dtype.names or ())}
        required = {"alpha_deg", "cl", "cd", "cm"}
        if not required <= names:
            raise ValueError(
                f"aero table {path} needs columns alpha_deg, cl, cd, cm (has {sorted(names)})"
            )
        data = np.atleast_1d(data)
        lookup = {n.lower(): n for n in (data.dtype.names or ())}
        try:
            return cls.from_arrays(*(data[lookup[k]] for k in ("alpha_deg", "cl", "cd", "cm")))
        except ValueError as exc:
            raise ValueError(f"aero table {path}: {exc}") from None


@njit(cache=True, nogil=True)
def _coefficients_many(
    alpha: np.ndarray,
    cl_alpha: float,
    cm_alpha: float,
    cd0: float,
    k_induced: float,
    wake_mode: int,
    breaks,
    coef,
    out: np.ndarray,
) -> None:
    for i in range(alpha.size):
        cl, cd, cm, dcm = aero_coefficients(
            math.sin(alpha[i]),
            math.cos(alpha[i]),
            cl_alpha,
            cm_alpha,
            cd0,
            k_induced,
            wake_mode,
            breaks,
            coef,
        )
        out[0, i] = cl
        out[1, i] = cd
        out[2, i] = cm
        out[3, i] = dcm


def coefficients(
    alpha_rad: np.ndarray,
    cl_alpha: float,
    cm_alpha: float,
    cd0: float,
    k_induced: float,
    wake: str = "abs",
    table: AeroTable | None = None,
) -> np.ndarray:
    """C_L, C_D, C_M and dC_M/dalpha on an array of angles (rad); shape (4, ...)."""
    alpha = np.asarray(alpha_rad, dtype=float)
    flat = np.ascontiguousarray(alpha.ravel())
    out = np.empty((4, flat.size))
    breaks = table.breaks if table is not None else None
    coef = table.coef if table is not None else None
    _coefficients_many(
        flat, cl_alpha, cm_alpha, cd0, k_induced, WAKE_MODES[wake], breaks, coef, out
    )
    return out.reshape((4, *alpha.shape))
