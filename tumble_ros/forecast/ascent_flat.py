"""The ascent over a flat, non-rotating Earth with constant gravity.

In the vertical plane of the azimuth ``e``, with ``s`` the downrange distance, ``h`` the height,
``gamma`` the flight-path angle and ``theta`` the body's elevation::

    s'' = (F cos theta - D cos gamma) / m,   h'' = (F sin theta - D sin gamma) / m - g,
    m' = -F / (Isp g0),                      D = rho(h) V^2 C_D A / 2,

and the world state follows from ``e``: position ``s e + (pad height + h) up``, body +x along
``cos theta e + sin theta up``, angular velocity ``theta' (e x up)`` (the pitch-rate convention
of README's "From a 3-D state to the planar fall"). This is the generator of the package's first
bundled demo flight, kept bit for bit.

No ROS imports.
"""

from __future__ import annotations

import math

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
from tumble_ros.physics.atmosphere import density


def _dynamics(
    t_s: float, state: tuple[float, float, float, float, float], profile: AscentProfile
) -> tuple[tuple[float, float, float, float, float], float, float, float]:
    """Planar equations of motion (module docstring).

    ``state`` is (s, h, s', h', m). Returns the derivative, the body elevation theta, its rate
    and the flight-path angle gamma.
    """
    _, height, v_s, v_h, mass = state
    speed = math.hypot(v_s, v_h)
    gamma = math.atan2(v_h, v_s) if speed >= MIN_SPEED_M_S else 0.5 * math.pi
    programme, programme_rate = pitch_programme(t_s, profile)
    burning = t_s < profile.burn_time_s
    thrust = profile.thrust_n if burning else 0.0
    mass_rate = -profile.mass_flow_kg_s if burning else 0.0
    drag = 0.0
    if profile.drag and speed > 0.0:
        rho = float(density(profile.site_altitude_m + profile.pad_height_m + height))
        drag = 0.5 * rho * speed * speed * profile.drag_coefficient * profile.reference_area_m2
    follows_velocity = gamma < programme
    theta = gamma if follows_velocity else programme
    a_s = (thrust * math.cos(theta) - drag * math.cos(gamma)) / mass
    a_h = (thrust * math.sin(theta) - drag * math.sin(gamma)) / mass - profile.gravity_m_s2
    if follows_velocity:
        # gamma' = (acceleration normal to the velocity) / V
        theta_rate = (a_h * math.cos(gamma) - a_s * math.sin(gamma)) / speed
    else:
        theta_rate = programme_rate
    return (v_s, v_h, a_s, a_h, mass_rate), theta, theta_rate, gamma


def simulate_flat(
    profile: AscentProfile, count: int, interval_s: float, substeps: int, step_s: float
) -> AscentTrajectory:
    e_east, e_north = profile.downrange_unit
    times = np.empty(count)
    rows = np.empty((count, 9))  # s, h, s', h', m, theta, theta', gamma, burning
    state = (0.0, 0.0, 0.0, 0.0, profile.liftoff_mass_kg)
    for k in range(count):
        t_s = k * interval_s
        if k > 0:
            t_prev = (k - 1) * interval_s
            for j in range(substeps):
                state = rk4_step(_dynamics, t_prev + j * step_s, state, step_s, profile)
            if state[1] < 0.0:
                raise AscentError(f"the vehicle fell below its pad height at t = {t_s:.2f} s")
        _, theta, theta_rate, gamma = _dynamics(t_s, state, profile)
        times[k] = t_s
        rows[k] = (*state, theta, theta_rate, gamma, t_s < profile.burn_time_s)

    downrange, height, v_downrange, v_up = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
    position = np.column_stack(
        [downrange * e_east, downrange * e_north, profile.pad_height_m + height]
    )
    velocity = np.column_stack([v_downrange * e_east, v_downrange * e_north, v_up])
    # omega = theta' (e x up)
    orientation, angular_velocity = azimuth_plane_attitude(
        profile.downrange_unit, rows[:, 5], rows[:, 6]
    )
    return AscentTrajectory(
        time_s=times,
        position_m=position,
        velocity_m_s=velocity,
        orientation_xyzw=orientation,
        angular_velocity_rad_s=angular_velocity,
        mass_kg=rows[:, 4].copy(),
        pitch_rad=rows[:, 5].copy(),
        flight_path_angle_rad=rows[:, 7].copy(),
        thrusting=rows[:, 8].astype(bool),
        height_m=profile.site_altitude_m + position[:, 2],
    )


__all__ = ["simulate_flat"]
