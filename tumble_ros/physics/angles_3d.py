"""The angles the 3-D kernel reports, observed at every accepted step of a member.

- the air-relative angle of attack, continuous and signed: the plane of ``v_rel`` and ``b`` is
  oriented by the normal ``n = +-(v^ x b^)/|v^ x b^|`` whose sign keeps ``n . n_prev >= 0``,
  starting from the release plane normal (``n_prev`` is updated unless ``|v^ x b^|`` is tiny);
  alpha = atan2(sign |v^ x b^|, v^ . b^), unwrapped across steps;
- the pitch attitude, continuous: atan2(b^ . up, b^ . e_h), with ``e_h`` the unit horizontal
  part of the Earth-relative velocity (the previous one below 0.5 m/s), unwrapped.

On a flat Earth with still air and the body in a vertical plane both are exactly the planar
model's alpha and theta (modulo a whole turn at release). The unwrapping across steps is the
caller's (``integrator_3d.integrate_release``, ``fronts_3d.observe_path``).
"""

from __future__ import annotations

import math

from numba import njit

from .layout import C_NORMAL
from .tumbling import frame_height_and_up, frame_wind

#: Below this |v^ x b^| the plane of v_rel and b is not updated (its direction is noise).
_MIN_PLANE_SINE = 1e-8
#: Below this horizontal Earth-relative speed the attitude keeps its previous heading, m/s.
_MIN_HORIZONTAL_SPEED_M_S = 0.5


@njit(cache=True, nogil=True)
def _observe(y, place, c, s, wind_h, wind_t, has_wind, n_prev, e_prev) -> tuple:
    """The reported angles of a state at its place (module docstring), before unwrapping.

    Returns (has_airspeed, alpha in (-pi, pi], oriented plane normal, attitude in (-pi, pi],
    horizontal heading e_h, signed sin(alpha)); without airspeed alpha is meaningless and the
    caller keeps its previous value.
    """
    height, climb, ux, uy, uz = place
    vx = y[3]
    vy = y[4]
    vz = y[5]
    # atan2 takes unnormalised sides: b need not be normalised for either angle
    bx = y[6]
    by = y[7]
    bz = y[8]
    # attitude against the horizontal part of the Earth-relative velocity
    hx = vx - climb * ux
    hy = vy - climb * uy
    hz = vz - climb * uz
    horizontal_sq = hx * hx + hy * hy + hz * hz
    if horizontal_sq >= _MIN_HORIZONTAL_SPEED_M_S * _MIN_HORIZONTAL_SPEED_M_S:
        inv_horizontal = 1.0 / math.sqrt(horizontal_sq)
        e_h = (hx * inv_horizontal, hy * inv_horizontal, hz * inv_horizontal)
    else:
        e_h = e_prev
    attitude = math.atan2(bx * ux + by * uy + bz * uz, bx * e_h[0] + by * e_h[1] + bz * e_h[2])
    # air-relative angle of attack, signed by the oriented plane of v_rel and b
    rx = vx
    ry = vy
    rz = vz
    if has_wind:
        wind_x, wind_y, wind_z = frame_wind(
            c[0] + y[0], c[1] + y[1], uz, height, c, s, wind_h, wind_t
        )
        rx -= wind_x
        ry -= wind_y
        rz -= wind_z
    scale_sq = (rx * rx + ry * ry + rz * rz) * (bx * bx + by * by + bz * bz)
    if scale_sq == 0.0:
        return False, 0.0, n_prev, attitude, e_h, 0.0
    sx = ry * bz - rz * by  # |v_rel| |b| (v^ x b^)
    sy = rz * bx - rx * bz
    sz = rx * by - ry * bx
    cross = math.sqrt(sx * sx + sy * sy + sz * sz)
    sign = 1.0 if sx * n_prev[0] + sy * n_prev[1] + sz * n_prev[2] >= 0.0 else -1.0
    normal = n_prev
    sin_a = cross / math.sqrt(scale_sq)
    if sin_a > _MIN_PLANE_SINE:
        k = sign / cross
        normal = (k * sx, k * sy, k * sz)
    cos_side = rx * bx + ry * by + rz * bz
    return True, math.atan2(sign * cross, cos_side), normal, attitude, e_h, sign * sin_a


@njit(cache=True, nogil=True)
def _release_heading(y, c, s) -> tuple:
    """The release plane's horizontal axis e = up x n: the attitude's first heading."""
    height, ux, uy, uz = frame_height_and_up(c[0] + y[0], c[1] + y[1], c[2] + y[2], s)
    nx = c[C_NORMAL]
    ny = c[C_NORMAL + 1]
    nz = c[C_NORMAL + 2]
    ex = uy * nz - uz * ny
    ey = uz * nx - ux * nz
    ez = ux * ny - uy * nx
    norm = math.sqrt(ex * ex + ey * ey + ez * ez)
    if norm == 0.0:  # a horizontal-axis normal along up: any horizontal heading
        return (1.0, 0.0, 0.0) if abs(ux) < 0.9 else (0.0, 1.0, 0.0)
    return ex / norm, ey / norm, ez / norm


__all__: list[str] = []
