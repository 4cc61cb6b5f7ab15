"""Ascent of a launch vehicle, for recorded-flight rehearsals: vertical rise, pitch kick, gravity turn.

A point mass with thrust along its body axis, flying the textbook gravity-turn ascent in the
vertical plane of a fixed launch azimuth:

- thrust ``F`` is constant (``thrust_to_weight`` times the lift-off weight) until burnout, and the
  mass falls at ``F / (Isp g0)``, so the thrust-to-weight ratio rises as propellant burns;
- the body rises vertically, then at ``pitch_kick_start_s`` tilts by ``pitch_kick_deg`` towards
  the azimuth over ``pitch_kick_duration_s`` (a smoothstep in time, so the pitch rate is continuous);
- the body then holds that attitude until gravity has turned the velocity down to it, and from
  then on the attitude follows the velocity: the gravity turn. In one expression, the body's
  elevation above the local horizontal is ``min(programme(t), flight-path angle)`` (on the
  round Earth from the start of the kick: before it the Coriolis drift tilts the velocity off
  the vertical, either way, and the body stays vertical);
- drag (optional) acts against the Earth-relative velocity (still air), with USSA76 density at
  the height above the ellipsoid.

Two Earths (``earth``):

**round** (default): the rotating WGS-84 Earth of :mod:`tumble_ros.physics.earth`, integrated
in the Earth-fixed frame (ECEF) from the pad at the world origin's latitude and longitude, in a
guidance plane fixed in the Earth (:mod:`tumble_ros.forecast.ascent_round`).

**flat**: a flat, non-rotating Earth with constant gravity, in the vertical plane of the
azimuth (:mod:`tumble_ros.forecast.ascent_flat`). This is the generator of the package's first
bundled demo flight, kept bit for bit.

The profile, the pitch programme and the sampled trajectory are
:mod:`tumble_ros.forecast.ascent_model`'s.

Both are integrated with fixed-step RK4, so the same arguments give the same numbers bit for bit
on one platform. On the round Earth the engine burns or not for a whole step (decided at the
step's middle), so that a burnout on a step boundary is exact; the flat model switches it at
each stage, as it always has.

The default engine and guidance make the package's default vehicle (Ariane 5-like, 780 t) fly a
plausible ascent: thrust-to-weight 1.55 at lift-off rising to about 2.1 at 40 s, when it is near
5.4 km, 310 m/s and 72 deg flight-path angle, and out of the sensible atmosphere (above 100 km,
faster than 2 km/s) about 135 s after lift-off, after the 130 s burn: a rehearsal trajectory,
not the reconstruction of a real flight.

No ROS imports.
"""

from __future__ import annotations

import math

from tumble_ros.forecast.ascent_flat import simulate_flat
from tumble_ros.forecast.ascent_model import (
    EARTH_MODELS,
    STANDARD_GRAVITY_M_S2,
    AscentError,
    AscentProfile,
    AscentTrajectory,
    pitch_programme,
)
from tumble_ros.forecast.ascent_round import simulate_round


def simulate_ascent(
    profile: AscentProfile, duration_s: float, rate_hz: float, max_step_s: float = 0.01
) -> AscentTrajectory:
    """Fly the ascent and sample it at ``rate_hz`` from lift-off to ``duration_s`` inclusive.

    Parameters
    ----------
    profile : AscentProfile
        Vehicle, guidance and Earth model.
    duration_s : float
        Time of the last sample, s (> 0). Samples are at k / rate_hz, k = 0 .. round(duration *
        rate).
    rate_hz : float
        Sampling rate, Hz (> 0).
    max_step_s : float
        Largest RK4 step, s; each sampling interval is split into equal steps no longer than this.

    Returns
    -------
    AscentTrajectory

    Raises
    ------
    AscentError
        For a non-positive or non-finite duration, rate or step, or a vehicle that falls back to
        the pad height.
    """
    for name, value in (
        ("duration_s", duration_s),
        ("rate_hz", rate_hz),
        ("max_step_s", max_step_s),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise AscentError(f"{name} must be finite and > 0 (got {value})")
    count = round(duration_s * rate_hz) + 1
    interval_s = 1.0 / rate_hz
    substeps = max(1, math.ceil(interval_s / max_step_s - 1e-9))
    step_s = interval_s / substeps
    if profile.earth == "flat":
        return simulate_flat(profile, count, interval_s, substeps, step_s)
    return simulate_round(profile, count, interval_s, substeps, step_s)


# The profile, the trajectory and the error are ascent_model's; importable from here with the
# function that flies them.
__all__ = [
    "EARTH_MODELS",
    "STANDARD_GRAVITY_M_S2",
    "AscentError",
    "AscentProfile",
    "AscentTrajectory",
    "pitch_programme",
    "simulate_ascent",
]
