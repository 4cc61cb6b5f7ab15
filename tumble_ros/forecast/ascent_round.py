"""The ascent over the rotating WGS-84 Earth, integrated in the Earth-fixed frame (ECEF).

The rotating WGS-84 Earth of :mod:`tumble_ros.physics.earth`, integrated in
the Earth-fixed frame (ECEF) from the pad at the world origin's latitude and longitude::

    r'' = (F b - D v/|v|) / m + g(r) - Omega x (Omega x r) - 2 Omega x r',   m' = -F / (Isp g0),

with ``g`` the point-mass + J2 gravitation and ``v = r'`` the Earth-relative velocity. The
guidance plane is fixed in the Earth: its normal is ``n = e x up`` at the pad (``e`` the unit
vector of the azimuth). At the current point the plane's local vertical ``u_p`` is the
ellipsoid normal projected into the plane and its local horizontal is ``h = u_p x n``; the
flight-path angle is ``gamma = atan2(v . u_p, v . h)`` and the body axis is
``b = cos(theta) h + sin(theta) u_p``, so the body stays in the plane (the velocity leaves it a
little: the Coriolis drift). The world (ENU) state is exact ENU of the origin, as the node reads
poses: position ``R (r - r_origin)``, velocity ``R v``, and, since ``b`` turns about the fixed
``n``, the body attitude is the heading of ``e`` with the pitch ``phi`` of ``b`` above the
origin's horizon, and the Earth-relative angular velocity is ``phi' n``. ``phi'`` is the pitch
rate minus the rate at which the local vertical turns in the plane as the vehicle moves over the
curved Earth (zero on the pad).

The engine burns or not for a whole step (decided at the step's middle), so that a burnout on
a step boundary is exact. No ROS imports.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tumble_ros.forecast.ascent_model import (
    MIN_SPEED_M_S,
    AscentError,
    AscentProfile,
    AscentTrajectory,
    azimuth_plane_attitude,
    pitch_programme,
    rk4_step,
)
from tumble_ros.physics import earth as wgs84
from tumble_ros.physics.atmosphere import density_at


class _LaunchFrame:
    """The round Earth's fixed geometry of one ascent: pad, world axes, guidance plane (ECEF)."""

    def __init__(self, profile: AscentProfile) -> None:
        basis = wgs84.enu_basis(profile.origin_latitude_deg, profile.origin_longitude_deg)
        origin = wgs84.origin_ecef(
            profile.origin_latitude_deg, profile.origin_longitude_deg, profile.site_altitude_m
        )
        e_east, e_north = profile.downrange_unit
        #: Rows of the world frame: east, north, up at the origin (ECEF components).
        self.east = tuple(float(c) for c in basis[0])
        self.north = tuple(float(c) for c in basis[1])
        self.up = tuple(float(c) for c in basis[2])
        #: Centre of mass at lift-off, ECEF, m: ``pad_height_m`` up the origin's normal.
        self.pad = tuple(
            float(o + profile.pad_height_m * u) for o, u in zip(origin, basis[2], strict=True)
        )
        # n = e x up, e = sin(A) east + cos(A) north: in world axes (e_north, -e_east, 0)
        self.normal = tuple(float(e_north * basis[0][i] - e_east * basis[1][i]) for i in range(3))

    def to_world(self, vector: tuple[float, ...]) -> tuple[float, float, float]:
        """World (ENU) components of an ECEF vector."""
        x, y, z = vector[0], vector[1], vector[2]
        return (
            self.east[0] * x + self.east[1] * y + self.east[2] * z,
            self.north[0] * x + self.north[1] * y + self.north[2] * z,
            self.up[0] * x + self.up[1] * y + self.up[2] * z,
        )


_RoundState = tuple[float, float, float, float, float, float, float]


class _Guidance(NamedTuple):
    """The round-Earth guidance at one instant (ECEF vectors as components)."""

    theta: float  # body elevation above the local horizontal, rad
    gamma: float  # flight-path angle, rad
    follows_velocity: bool  # on the gravity turn (theta = gamma)
    height: float  # above the ellipsoid, m
    vertical: tuple[float, float, float]  # u_p, the plane's local vertical
    horizontal: tuple[float, float, float]  # h = u_p x n
    acceleration: tuple[float, float, float]  # Earth-relative, m/s^2
    programme_rate: float  # the programme's pitch rate, rad/s


def _round_dynamics(
    t_s: float,
    state: _RoundState,
    profile: AscentProfile,
    frame: _LaunchFrame,
    burning: bool | None = None,
) -> tuple[_RoundState, _Guidance]:
    """Equations of motion over the round Earth (module docstring).

    ``state`` is (r - pad (3), Earth-relative velocity (3), mass), ECEF, m, m/s, kg. ``burning``
    overrides ``t_s < burn_time_s`` (the integrator holds it over a step). Returns the
    derivative and the guidance at this instant.
    """
    dx, dy, dz, vx, vy, vz, mass = state
    x, y, z = frame.pad[0] + dx, frame.pad[1] + dy, frame.pad[2] + dz
    height, ux, uy, uz = wgs84.height_and_up(x, y, z)
    # the local vertical and horizontal of the guidance plane
    nx, ny, nz = frame.normal
    out_of_plane = ux * nx + uy * ny + uz * nz
    px, py, pz = ux - out_of_plane * nx, uy - out_of_plane * ny, uz - out_of_plane * nz
    norm = math.sqrt(px * px + py * py + pz * pz)
    px, py, pz = px / norm, py / norm, pz / norm
    hx, hy, hz = py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    along = vx * hx + vy * hy + vz * hz
    vertical = vx * px + vy * py + vz * pz
    gamma = math.atan2(vertical, along) if speed >= MIN_SPEED_M_S else 0.5 * math.pi
    programme, programme_rate = pitch_programme(t_s, profile)
    if burning is None:
        burning = t_s < profile.burn_time_s
    thrust = profile.thrust_n if burning else 0.0
    mass_rate = -profile.mass_flow_kg_s if burning else 0.0
    drag_per_speed = 0.0  # D / |v| / m
    if profile.drag and speed > 0.0:
        rho = density_at(height)
        drag = 0.5 * rho * speed * speed * profile.drag_coefficient * profile.reference_area_m2
        drag_per_speed = drag / (speed * mass)
    # Before the kick the body stays vertical, whatever the Coriolis drift does to gamma.
    follows_velocity = t_s > profile.pitch_kick_start_s and gamma < programme
    theta = gamma if follows_velocity else programme
    cos_theta, sin_theta = math.cos(theta), math.sin(theta)
    thrust_per_mass = thrust / mass
    gx, gy, gz = wgs84.gravitation(x, y, z)
    cx, cy, cz = wgs84.rotating_frame_acceleration(x, y, vx, vy)
    ax = thrust_per_mass * (cos_theta * hx + sin_theta * px) - drag_per_speed * vx + gx + cx
    ay = thrust_per_mass * (cos_theta * hy + sin_theta * py) - drag_per_speed * vy + gy + cy
    az = thrust_per_mass * (cos_theta * hz + sin_theta * pz) - drag_per_speed * vz + gz + cz
    guidance = _Guidance(
        theta,
        gamma,
        follows_velocity,
        height,
        (px, py, pz),
        (hx, hy, hz),
        (ax, ay, az),
        programme_rate,
    )
    return (vx, vy, vz, ax, ay, az, mass_rate), guidance


def _round_pitch_rate(state: _RoundState, guidance: _Guidance, frame: _LaunchFrame) -> float:
    """phi': the rate at which the body axis turns about the plane normal n, rad/s.

    Following the velocity, it is the turn rate of the velocity's projection on the plane,
    ((v.h)(a.u_p) - (v.u_p)(a.h)) / ((v.h)^2 + (v.u_p)^2). On the programme, it is the
    programme's rate minus kappa = h . (d up/dt) / |up projected on the plane|, the rate at
    which the plane's local vertical turns towards h, with d up/dt = (v . north)/(M + height)
    north + (v . east)/(N + height) east (M, N the meridian and prime-vertical radii of
    curvature of the ellipsoid).
    """
    dx, dy, dz, vx, vy, vz, _ = state
    px, py, pz = guidance.vertical
    hx, hy, hz = guidance.horizontal
    if guidance.follows_velocity:
        ax, ay, az = guidance.acceleration
        along = vx * hx + vy * hy + vz * hz
        vertical = vx * px + vy * py + vz * pz
        a_along = ax * hx + ay * hy + az * hz
        a_vertical = ax * px + ay * py + az * pz
        return (along * a_vertical - vertical * a_along) / (along * along + vertical * vertical)
    x, y, z = frame.pad[0] + dx, frame.pad[1] + dy, frame.pad[2] + dz
    _, ux, uy, uz = wgs84.height_and_up(x, y, z)
    ex, ey, ez, qx, qy, qz = wgs84.local_east_north(x, y, uz)
    w = 1.0 - wgs84.WGS84_E2 * uz * uz
    prime_vertical = wgs84.WGS84_A_M / math.sqrt(w)
    meridian = wgs84.WGS84_A_M * (1.0 - wgs84.WGS84_E2) / (w * math.sqrt(w))
    north_rate = (vx * qx + vy * qy + vz * qz) / (meridian + guidance.height)
    east_rate = (vx * ex + vy * ey + vz * ez) / (prime_vertical + guidance.height)
    up_rate_along_h = north_rate * (qx * hx + qy * hy + qz * hz) + east_rate * (
        ex * hx + ey * hy + ez * hz
    )
    nx, ny, nz = frame.normal
    out_of_plane = ux * nx + uy * ny + uz * nz
    projected = math.sqrt(max(0.0, 1.0 - out_of_plane * out_of_plane))
    return guidance.programme_rate - up_rate_along_h / projected


def simulate_round(
    profile: AscentProfile, count: int, interval_s: float, substeps: int, step_s: float
) -> AscentTrajectory:
    frame = _LaunchFrame(profile)
    e_east, e_north = profile.downrange_unit
    pad_height = profile.site_altitude_m + profile.pad_height_m
    times = np.empty(count)
    # world position (3), world velocity (3), m, theta, gamma, phi, phi', burning, height
    rows = np.empty((count, 13))
    state: _RoundState = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, profile.liftoff_mass_kg)
    for k in range(count):
        t_s = k * interval_s
        if k > 0:
            t_prev = (k - 1) * interval_s
            for j in range(substeps):
                t_step = t_prev + j * step_s
                # The engine burns or not for a whole step (decided at its middle), so that a
                # burnout on a step boundary is integrated exactly rather than losing one RK4
                # stage of thrust.
                burning = t_step + 0.5 * step_s < profile.burn_time_s
                state = rk4_step(_round_dynamics, t_step, state, step_s, profile, frame, burning)
        _, guidance = _round_dynamics(t_s, state, profile, frame)
        theta, gamma, height = guidance.theta, guidance.gamma, guidance.height
        if k > 0 and height < pad_height:
            raise AscentError(f"the vehicle fell below its pad height at t = {t_s:.2f} s")
        east, north, up = frame.to_world(state[:3])
        # the body axis in world axes, and its pitch above the origin's horizon along e
        cos_theta, sin_theta = math.cos(theta), math.sin(theta)
        body = tuple(
            cos_theta * h + sin_theta * u
            for h, u in zip(guidance.horizontal, guidance.vertical, strict=True)
        )
        b_east, b_north, b_up = frame.to_world(body)
        phi = math.atan2(b_up, b_east * e_east + b_north * e_north)
        times[k] = t_s
        rows[k] = (
            east,
            north,
            profile.pad_height_m + up,
            *frame.to_world(state[3:6]),
            state[6],
            theta,
            gamma,
            phi,
            _round_pitch_rate(state, guidance, frame),
            t_s < profile.burn_time_s,
            height,
        )
    # omega = phi' n, n = e x up
    orientation, angular_velocity = azimuth_plane_attitude(
        profile.downrange_unit, rows[:, 9], rows[:, 10]
    )
    return AscentTrajectory(
        time_s=times,
        position_m=rows[:, 0:3].copy(),
        velocity_m_s=rows[:, 3:6].copy(),
        orientation_xyzw=orientation,
        angular_velocity_rad_s=angular_velocity,
        mass_kg=rows[:, 6].copy(),
        pitch_rad=rows[:, 7].copy(),
        flight_path_angle_rad=rows[:, 8].copy(),
        thrusting=rows[:, 11].astype(bool),
        height_m=rows[:, 12].copy(),
    )


__all__ = ["simulate_round"]
