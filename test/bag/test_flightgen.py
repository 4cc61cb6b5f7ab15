"""The synthetic ascent (tumble_ros.forecast.ascent) and tumble-flightgen's bags.

The round-Earth ascent is checked against an independent DOP853 integration of the same
guidance written again here with pymap3d; the flat one keeps today's generator (the bundled
demo flight regenerates from it byte for byte).
"""

from __future__ import annotations

import importlib.metadata
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from scipy.integrate import solve_ivp

from tumble_ros.bag import demo_flight_path, open_bag, stamp_to_ns
from tumble_ros.cli import flight_bag, flightgen
from tumble_ros.forecast.ascent import (
    AscentError,
    AscentProfile,
    pitch_programme,
    simulate_ascent,
)
from tumble_ros.forecast.covariance import local_enu_to_world
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.gnss_readings import geodetic_to_world
from tumble_ros.forecast.planar_state import body_axis, quaternion_to_matrix
from tumble_ros.parameters import default_parameters
from tumble_ros.physics.atmosphere import density

START_NS = 1_700_000_000 * 10**9
TOPICS = [
    "/vehicle/pose",
    "/vehicle/twist",
    "/flight_termination",
    "/flight_termination/stamped",
]


@pytest.fixture(scope="module")
def profile() -> AscentProfile:
    """The default vehicle over the default (round, rotating) Earth."""
    return AscentProfile.from_parameters(default_parameters())


@pytest.fixture(scope="module")
def ascent(profile: AscentProfile):
    return simulate_ascent(profile, 60.0, 50.0)


@pytest.fixture(scope="module")
def flat_profile() -> AscentProfile:
    return AscentProfile.from_parameters(default_parameters(), earth="flat")


@pytest.fixture(scope="module")
def flat_ascent(flat_profile: AscentProfile):
    return simulate_ascent(flat_profile, 60.0, 50.0)


def _records(path: Path) -> list[tuple[str, int, bytes]]:
    with open_bag(path) as bag:
        return [(m.topic, m.log_time_ns, m.data) for m in bag.messages()]


def _files(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


# --------------------------------------------------------------------------------------------
# The ascent
# --------------------------------------------------------------------------------------------


def test_profile_comes_from_the_default_vehicle(profile: AscentProfile) -> None:
    parameters = default_parameters()
    assert profile.liftoff_mass_kg == parameters["vehicle.mass_kg"]
    assert profile.reference_area_m2 == pytest.approx(math.pi * 2.7**2)
    # centre of mass half a vehicle length above the ground
    assert profile.pad_height_m == pytest.approx(50.5 / 2)


def test_flat_vertical_rise_before_the_pitch_kick(flat_ascent, flat_profile) -> None:
    ascent, profile = flat_ascent, flat_profile
    before = ascent.time_s <= profile.pitch_kick_start_s
    assert before.sum() > 100
    # exactly vertical: no horizontal velocity, body +x straight up (float round-off only)
    np.testing.assert_allclose(ascent.velocity_m_s[before, :2], 0.0, atol=1e-9)
    axes = body_axis(ascent.orientation_xyzw[before])
    np.testing.assert_allclose(axes, np.tile([0.0, 0.0, 1.0], (before.sum(), 1)), atol=1e-12)
    assert ascent.position_m[0, 2] == pytest.approx(profile.pad_height_m)
    assert np.all(np.diff(ascent.position_m[before, 2]) > 0.0)  # T/W > 1: it lifts off at once


@pytest.mark.parametrize("earth", ["flat", "round"])
def test_pitch_over_then_gravity_turn(earth: str, request: pytest.FixtureRequest) -> None:
    ascent = request.getfixturevalue("flat_ascent" if earth == "flat" else "ascent")
    profile = request.getfixturevalue("flat_profile" if earth == "flat" else "profile")
    kick_end = profile.pitch_kick_start_s + profile.pitch_kick_duration_s
    theta_deg = np.degrees(ascent.pitch_rad)
    gamma_deg = np.degrees(ascent.flight_path_angle_rad)
    at_kick_end = np.searchsorted(ascent.time_s, kick_end)
    assert theta_deg[at_kick_end] == pytest.approx(90.0 - profile.pitch_kick_deg, abs=1e-9)
    # The body leads the velocity during the kick (angle of attack >= 0, a few degrees at most)...
    assert np.all(gamma_deg >= theta_deg - 1e-9)
    assert np.max(gamma_deg - theta_deg) < profile.pitch_kick_deg
    # ... and follows it exactly once gravity has turned the velocity down to it.
    turning = ascent.time_s > 20.0
    np.testing.assert_allclose(theta_deg[turning], gamma_deg[turning], atol=1e-9)
    # gravity turn: the flight-path angle only goes down after the kick
    assert np.all(np.diff(gamma_deg[ascent.time_s > kick_end]) < 0.0)
    assert 40.0 < gamma_deg[-1] < 80.0
    # downrange is east (azimuth 90): x grows; on a flat Earth y stays exactly zero, on the
    # rotating one the Coriolis force drifts it south (north of the equator), by metres
    assert ascent.position_m[-1, 0] > 1000.0
    if earth == "flat":
        assert np.all(ascent.position_m[:, 1] == 0.0)
    else:
        assert -5.0 < ascent.position_m[-1, 1] < -0.1


def test_altitude_rises_while_thrusting_and_speed_is_plausible(ascent) -> None:
    assert ascent.thrusting.all()  # burnout (130 s) is after the 60 s flight
    assert np.all(np.diff(ascent.position_m[:, 2]) > 0.0)
    assert np.all(np.diff(ascent.speed_m_s[1:]) > 0.0)
    k40 = int(np.searchsorted(ascent.time_s, 40.0))
    # An Ariane 5-like ascent 40 s after lift-off: a few hundred m/s, a few km up.
    assert 300.0 <= ascent.speed_m_s[k40] <= 600.0
    assert 3000.0 < ascent.position_m[k40, 2] < 10000.0
    # thrust-to-weight rises as propellant burns: 1.55 at lift-off, about 2 at 40 s
    weight_ratio = ascent.mass_kg[0] / ascent.mass_kg[k40]
    assert 1.2 < weight_ratio < 1.5


def test_flat_attitude_and_angular_velocity_are_consistent(flat_ascent) -> None:
    ascent = flat_ascent
    norms = np.linalg.norm(ascent.orientation_xyzw, axis=1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-12)
    # body +x is (cos theta e + sin theta up) with e = east
    theta = ascent.pitch_rad
    expected = np.column_stack([np.cos(theta), np.zeros_like(theta), np.sin(theta)])
    np.testing.assert_allclose(body_axis(ascent.orientation_xyzw), expected, atol=1e-12)
    # omega = theta' (e x up) = (0, -theta', 0) for e = east; theta' against a central difference
    # of theta (second-order: error ~ dt^2 theta''' / 6, far below 1e-5 rad/s at 50 Hz)
    dt = ascent.time_s[1] - ascent.time_s[0]
    rate = (theta[2:] - theta[:-2]) / (2 * dt)
    smooth = ascent.time_s[1:-1] > 12.0  # away from the kick's switch to the gravity turn
    np.testing.assert_allclose(
        ascent.angular_velocity_rad_s[1:-1][smooth, 1], -rate[smooth], atol=1e-5
    )
    np.testing.assert_allclose(ascent.angular_velocity_rad_s[:, [0, 2]], 0.0, atol=1e-15)


@pytest.mark.parametrize("earth", ["flat", "round"])
def test_azimuth_sets_the_downrange_direction(earth: str) -> None:
    north = simulate_ascent(
        AscentProfile.from_parameters(default_parameters(), azimuth_deg=0.0, earth=earth),
        20.0,
        10.0,
    )
    assert north.position_m[-1, 1] > 10.0
    if earth == "flat":
        assert north.position_m[-1, 0] == 0.0
    else:  # the Coriolis drift of the rise: westward, about a metre by 20 s
        assert -3.0 < north.position_m[-1, 0] < -0.1
    yaw_axis = body_axis(north.orientation_xyzw[-1])
    assert yaw_axis[1] > 0.0 and abs(yaw_axis[0]) < 1e-12


# --------------------------------------------------------------------------------------------
# The ascent over the round, rotating Earth
# --------------------------------------------------------------------------------------------

MU = 3.986004418e14
J2 = 1.08262668e-3
A_EQUATOR = 6378137.0
OMEGA = np.array([0.0, 0.0, 7.292115e-5])


def _origin(profile: AscentProfile) -> tuple[float, float, float]:
    return profile.origin_latitude_deg, profile.origin_longitude_deg, profile.site_altitude_m


def test_round_vertical_rise_follows_the_local_vertical(ascent, profile: AscentProfile) -> None:
    before = ascent.time_s <= profile.pitch_kick_start_s
    # the body along the ellipsoid normal of the current point projected on the guidance
    # plane (normal n = e x up), nanoradians from the world up centimetres from the pad
    lat, lon, h0 = _origin(profile)
    e_east, e_north = profile.downrange_unit
    plane_normal = np.array([e_north, -e_east, 0.0])
    axes = body_axis(ascent.orientation_xyzw[before])
    for axis, position in zip(axes, ascent.position_m[before], strict=True):
        lat_k, lon_k, _ = pymap3d.enu2geodetic(*position, lat, lon, h0)
        local_up = np.array(
            pymap3d.uvw2enu(*pymap3d.enu2uvw(0.0, 0.0, 1.0, lat_k, lon_k), lat, lon)
        )
        projected = local_up - (local_up @ plane_normal) * plane_normal
        np.testing.assert_allclose(axis, projected / np.linalg.norm(projected), atol=1e-13)
    assert np.max(np.abs(axes[:, :2])) < 1e-8
    assert ascent.position_m[0, 2] == pytest.approx(profile.pad_height_m)
    assert np.all(np.diff(ascent.position_m[before, 2]) > 0.0)
    # The Coriolis force -2 Omega x v of a vertical rise points west: a westward drift of a
    # few centimetres per second by the kick, and next to nothing north at this low latitude.
    horizontal = ascent.velocity_m_s[before, :2]
    assert np.all(horizontal[1:, 0] < 0.0) and np.all(np.abs(horizontal) < 0.05)


@pytest.mark.parametrize("until_s", [135.0, 150.0])
def test_round_ascent_leaves_the_sensible_atmosphere(profile: AscentProfile, until_s) -> None:
    # The demo ascent: at least 100 km and 2 km/s within about 135-150 s of flight.
    trajectory = simulate_ascent(profile, until_s, 1.0)
    assert trajectory.height_m[-1] >= 100e3
    assert trajectory.speed_m_s[-1] >= 2000.0
    assert trajectory.thrusting[:130].all() and not trajectory.thrusting[131:].any()


def test_round_world_state_is_exact_enu(profile: AscentProfile) -> None:
    trajectory = simulate_ascent(profile, 140.0, 2.0)
    lat, lon, h0 = _origin(profile)
    heights = np.array([pymap3d.enu2geodetic(*p, lat, lon, h0)[2] for p in trajectory.position_m])
    np.testing.assert_allclose(heights, trajectory.height_m, rtol=0.0, atol=1e-6)
    # Over 90 km downrange the Earth curves away below the tangent plane: world z is lower
    # than the height by about d^2 / (2 R).
    downrange = np.hypot(trajectory.position_m[-1, 0], trajectory.position_m[-1, 1])
    drop = trajectory.height_m[-1] - trajectory.position_m[-1, 2]
    assert drop == pytest.approx(downrange**2 / (2 * 6.37e6), rel=0.02)


def _reference_round_ascent(profile: AscentProfile, end_s: float) -> tuple[np.ndarray, float]:
    """ECEF position at ``end_s`` and the switch time, by DOP853 (rtol 1e-11), independently.

    The guidance of the module docstring, written again with numpy and pymap3d: the programme
    until the flight-path angle comes down to the body's (an event), then along the velocity.
    """
    lat, lon, h0 = _origin(profile)
    east = np.array(pymap3d.enu2uvw(1.0, 0.0, 0.0, lat, lon))
    north = np.array(pymap3d.enu2uvw(0.0, 1.0, 0.0, lat, lon))
    up = np.array(pymap3d.enu2uvw(0.0, 0.0, 1.0, lat, lon))
    azimuth = math.radians(profile.azimuth_deg)
    normal = np.cross(math.sin(azimuth) * east + math.cos(azimuth) * north, up)
    pad = np.array(pymap3d.geodetic2ecef(lat, lon, h0)) + profile.pad_height_m * up
    thrust = profile.thrust_to_weight * profile.liftoff_mass_kg * profile.gravity_m_s2
    flow = thrust / (profile.specific_impulse_s * 9.80665)
    kick = math.radians(profile.pitch_kick_deg)

    def programme(t: float) -> float:
        u = min(max((t - profile.pitch_kick_start_s) / profile.pitch_kick_duration_s, 0.0), 1.0)
        return 0.5 * math.pi - kick * u * u * (3.0 - 2.0 * u)

    def plane_axes(r: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        lat_r, lon_r, height = pymap3d.ecef2geodetic(*r)
        local_up = np.array(pymap3d.enu2uvw(0.0, 0.0, 1.0, lat_r, lon_r))
        vertical = local_up - (local_up @ normal) * normal
        vertical /= np.linalg.norm(vertical)
        return float(height), vertical, np.cross(vertical, normal)

    def gamma_of(r: np.ndarray, v: np.ndarray) -> float:
        _, vertical, horizontal = plane_axes(r)
        return math.atan2(v @ vertical, v @ horizontal)

    def rhs(t: float, y: np.ndarray, follows: bool) -> np.ndarray:
        r, v, mass = y[:3], y[3:6], y[6]
        height, vertical, horizontal = plane_axes(r)
        speed = np.linalg.norm(v)
        theta = gamma_of(r, v) if follows else programme(t)
        burning = t < profile.burn_time_s
        axis = math.cos(theta) * horizontal + math.sin(theta) * vertical
        drag = 0.5 * density(height) * speed * profile.drag_coefficient * profile.reference_area_m2
        rn = np.linalg.norm(r)
        c = 1.5 * J2 * (A_EQUATOR / rn) ** 2
        s = (r[2] / rn) ** 2
        j2_factors = np.array([1 + c * (1 - 5 * s), 1 + c * (1 - 5 * s), 1 + c * (3 - 5 * s)])
        gravity = -MU / rn**3 * r * j2_factors
        acceleration = (
            (thrust * axis if burning else 0.0) / mass
            - drag * v / mass
            + gravity
            - np.cross(OMEGA, np.cross(OMEGA, r))
            - 2.0 * np.cross(OMEGA, v)
        )
        return np.concatenate([v, acceleration, [-flow if burning else 0.0]])

    def switch(t: float, y: np.ndarray, _follows: bool) -> float:
        return gamma_of(y[:3], y[3:6]) - programme(t)

    switch.terminal = True  # type: ignore[attr-defined]
    switch.direction = -1.0  # type: ignore[attr-defined]
    options = {"method": "DOP853", "rtol": 1e-11, "atol": 1e-9}
    y = np.concatenate([pad, np.zeros(3), [profile.liftoff_mass_kg]])
    kick_end = profile.pitch_kick_start_s + profile.pitch_kick_duration_s
    for start, stop in ((0.0, profile.pitch_kick_start_s), (profile.pitch_kick_start_s, kick_end)):
        y = solve_ivp(rhs, (start, stop), y, args=(False,), **options).y[:, -1]
    held = solve_ivp(rhs, (kick_end, end_s), y, args=(False,), events=switch, **options)
    switch_s = float(held.t_events[0][0])
    y = held.y_events[0][0]
    for start, stop in ((switch_s, profile.burn_time_s), (profile.burn_time_s, end_s)):
        y = solve_ivp(rhs, (start, stop), y, args=(True,), **options).y[:, -1]
    return y[:3], switch_s


@pytest.mark.slow
def test_round_ascent_matches_an_independent_integration(profile: AscentProfile) -> None:
    end_s = 140.0
    trajectory = simulate_ascent(profile, end_s, 10.0)
    reference, switch_s = _reference_round_ascent(profile, end_s)
    # the module switches to the gravity turn at the same instant (to its 0.1 s samples)
    following = np.abs(trajectory.pitch_rad - trajectory.flight_path_angle_rad) < 1e-12
    first = trajectory.time_s[following & (trajectory.time_s > 10.0)][0]
    assert switch_s < first <= switch_s + 0.1
    lat, lon, h0 = _origin(profile)
    expected = np.array(pymap3d.ecef2enu(*reference, lat, lon, h0))
    # RK4 at 10 ms over 140 s, burnout on a step boundary: the error left comes from the
    # guidance's kinks (the ends of the kick, the switch), a few millimetres over 150 km of
    # flight; 5 cm leaves room for round-off across platforms
    np.testing.assert_allclose(trajectory.position_m[-1], expected, rtol=0.0, atol=0.05)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        # a late, deep kick held for long at speed: the local vertical turns in the plane at up
        # to 1.7e-4 rad/s as the vehicle moves downrange, which the angular velocity must carry
        {"pitch_kick_start_s": 60.0, "pitch_kick_deg": 30.0, "azimuth_deg": 120.0},
    ],
    ids=["default", "long_hold"],
)
def test_round_attitude_and_angular_velocity_are_consistent(overrides: dict) -> None:
    profile = AscentProfile.from_parameters(default_parameters(), **overrides)
    trajectory = simulate_ascent(profile, 120.0, 50.0)
    norms = np.linalg.norm(trajectory.orientation_xyzw, axis=1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-12)
    # The body turns about the fixed plane normal n = e x up: the angular velocity is
    # phi' n, phi the body's pitch above the origin's horizon, against a central difference
    # (error ~ dt^2/6 times the third derivative of phi: below 1e-8 rad/s at 50 Hz away from
    # the guidance's kinks).
    e_east, e_north = profile.downrange_unit
    normal = np.array([e_north, -e_east, 0.0])
    axes = body_axis(trajectory.orientation_xyzw)
    assert np.max(np.abs(axes @ normal)) < 1e-12
    phi = np.unwrap(np.arctan2(axes[:, 2], axes[:, 0] * e_east + axes[:, 1] * e_north))
    dt = trajectory.time_s[1] - trajectory.time_s[0]
    rate = (phi[2:] - phi[:-2]) / (2 * dt)
    spin = trajectory.angular_velocity_rad_s @ normal
    np.testing.assert_allclose(
        trajectory.angular_velocity_rad_s, np.outer(spin, normal), rtol=0.0, atol=1e-15
    )
    kick_end = profile.pitch_kick_start_s + profile.pitch_kick_duration_s
    t = trajectory.time_s[1:-1]
    following = np.abs(trajectory.pitch_rad - trajectory.flight_path_angle_rad)[1:-1] < 1e-12
    turning = following & (t > kick_end)
    switch_s = t[turning][0] if turning.any() else math.inf
    smooth = (t > kick_end + 0.1) & (np.abs(t - switch_s) > 0.1) & (np.abs(t - 130.0) > 0.1)
    np.testing.assert_allclose(spin[1:-1][smooth], rate[smooth], rtol=0.0, atol=1e-8)


def test_round_ascent_is_reproducible(profile: AscentProfile) -> None:
    first = simulate_ascent(profile, 30.0, 20.0)
    second = simulate_ascent(profile, 30.0, 20.0)
    for name in ("position_m", "velocity_m_s", "orientation_xyzw", "angular_velocity_rad_s"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))


def test_unknown_earth_is_refused() -> None:
    with pytest.raises(AscentError, match="earth must be one of round, flat"):
        AscentProfile.from_parameters(default_parameters(), earth="oblate")


def test_pitch_programme_is_smooth(profile: AscentProfile) -> None:
    start = profile.pitch_kick_start_s
    end = start + profile.pitch_kick_duration_s
    assert pitch_programme(start, profile) == (0.5 * math.pi, 0.0)
    assert pitch_programme(end + 1.0, profile)[1] == 0.0
    middle, middle_rate = pitch_programme(0.5 * (start + end), profile)
    assert middle == pytest.approx(0.5 * math.pi - 0.5 * math.radians(profile.pitch_kick_deg))
    assert middle_rate < 0.0


@pytest.mark.parametrize(
    ("field", "value"),
    [("thrust_to_weight", 0.9), ("liftoff_mass_kg", -1.0), ("pitch_kick_deg", 95.0)],
)
def test_profile_refuses_impossible_values(field: str, value: float) -> None:
    with pytest.raises(AscentError, match=field):
        AscentProfile.from_parameters(default_parameters(), **{field: value})


def test_burning_more_than_the_mass_is_refused() -> None:
    with pytest.raises(AscentError, match="burn_time_s"):
        AscentProfile.from_parameters(default_parameters(), burn_time_s=1000.0)


# --------------------------------------------------------------------------------------------
# The bags
# --------------------------------------------------------------------------------------------


def test_both_storages_read_back_identically(tmp_path: Path) -> None:
    args = ["--rate-hz", "20", "--duration", "42", "--terminate-at", "40.01"]
    assert flightgen.main([str(tmp_path / "mcap"), *args]) == 0
    assert flightgen.main([str(tmp_path / "sqlite"), "--storage", "sqlite3", *args]) == 0
    mcap, sqlite = _records(tmp_path / "mcap"), _records(tmp_path / "sqlite")
    assert mcap == sqlite
    assert [topic for topic, _, _ in mcap].count("/vehicle/pose") == 841
    with open_bag(tmp_path / "mcap") as bag, open_bag(tmp_path / "sqlite") as other:
        assert bag.storage == "mcap" and other.storage == "sqlite3"
        assert list(bag.topics) == TOPICS == list(other.topics)
        assert bag.topics == other.topics
        assert bag.start_ns == START_NS
        assert bag.end_ns == START_NS + 42 * 10**9
        # every stamp equals its log time; the stamped termination carries the instant
        terminations = []
        for message in bag.messages():
            decoded = bag.deserialize(message)
            if message.topic == "/flight_termination":
                terminations.append(message.log_time_ns)
                continue
            header = decoded if message.topic.endswith("stamped") else decoded.header
            assert stamp_to_ns(header.stamp) == message.log_time_ns
            assert header.frame_id == "map"
        assert terminations == [START_NS + 40_010_000_000]


def test_termination_follows_the_state_of_its_instant(tmp_path: Path) -> None:
    assert flightgen.main([str(tmp_path / "f"), "--rate-hz", "10", "--duration", "41"]) == 0
    records = _records(tmp_path / "f")
    at_40 = [topic for topic, t, _ in records if t == START_NS + 40 * 10**9]
    assert at_40 == TOPICS  # pose and twist of 40 s first, then the termination pair


@pytest.mark.parametrize("earth", [None, "round", "flat"])
def test_messages_carry_the_trajectory(tmp_path: Path, earth: str | None) -> None:
    args = ["--rate-hz", "10", "--duration", "45"] + ([] if earth is None else ["--earth", earth])
    assert flightgen.main([str(tmp_path / "f"), *args]) == 0
    profile = AscentProfile.from_parameters(default_parameters(), earth=earth or "round")
    trajectory = simulate_ascent(profile, 45.0, 10.0)
    with open_bag(tmp_path / "f") as bag:
        poses = [bag.deserialize(m) for m in bag.messages(["/vehicle/pose"])]
        twists = [bag.deserialize(m) for m in bag.messages(["vehicle/twist"])]
    assert len(poses) == len(twists) == trajectory.time_s.size
    k = 400
    p, q = poses[k].pose.position, poses[k].pose.orientation
    v, w = twists[k].twist.linear, twists[k].twist.angular
    assert [p.x, p.y, p.z] == trajectory.position_m[k].tolist()
    assert [q.x, q.y, q.z, q.w] == trajectory.orientation_xyzw[k].tolist()
    assert [v.x, v.y, v.z] == trajectory.velocity_m_s[k].tolist()
    assert [w.x, w.y, w.z] == trajectory.angular_velocity_rad_s[k].tolist()


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_same_arguments_same_bytes(tmp_path: Path, storage: str) -> None:
    # Same directory name: the storage file is named after it, and the metadata lists that name.
    args = ["--storage", storage, "--rate-hz", "10", "--duration", "20", "--terminate-at", "15"]
    assert flightgen.main([str(tmp_path / "a" / "flight"), *args]) == 0
    assert flightgen.main([str(tmp_path / "b" / "flight"), *args]) == 0
    assert _files(tmp_path / "a" / "flight") == _files(tmp_path / "b" / "flight")


def test_metadata_version_8(tmp_path: Path) -> None:
    args = ["--metadata-version", "8", "--rate-hz", "5", "--duration", "41"]
    assert flightgen.main([str(tmp_path / "v8"), *args]) == 0
    with open_bag(tmp_path / "v8") as bag:
        assert bag.metadata_version == 8
        assert bag.topics["/vehicle/pose"].message_count == 206


def test_bundled_demo_flight_regenerates_byte_for_byte(tmp_path: Path) -> None:
    bundled = demo_flight_path()
    assert sorted(p.name for p in bundled.iterdir()) == ["demo_ascent.mcap", "metadata.yaml"]
    size = sum(p.stat().st_size for p in bundled.iterdir())
    assert size < 1_000_000  # it ships in the package: under 1 MB
    # the documented command, as a subprocess (the module is runnable)
    command = f"tumble-flightgen OUT/demo_ascent {' '.join(flightgen.DEMO_ASCENT_ARGS)}"
    assert command in (flightgen.__doc__ or "")
    out = tmp_path / flightgen.DEMO_ASCENT_NAME
    env = dict(os.environ)
    result = subprocess.run(
        [sys.executable, "-m", "tumble_ros.cli.flightgen", str(out), *flightgen.DEMO_ASCENT_ARGS],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    regenerated, expected = _files(out), _files(bundled)
    # The MCAP header names the library that wrote the file (rosbags-<version>); every other
    # byte is the same whichever supported rosbags writes it (the oldest-supported CI run).
    writer = re.search(rb"rosbags-[0-9][0-9.]*", expected["demo_ascent.mcap"][:64])
    assert writer is not None
    this_writer = f"rosbags-{importlib.metadata.version('rosbags')}".encode()
    regenerated["demo_ascent.mcap"] = regenerated["demo_ascent.mcap"].replace(
        this_writer, writer.group(), 1
    )
    assert regenerated == expected
    with open_bag(bundled) as bag:
        assert list(bag.topics) == TOPICS
        assert bag.topics["/flight_termination"].message_count == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--terminate-at", "70"], "--terminate-at: 70 s is after the end"),
        (["--rate-hz", "0"], "--rate-hz: must be > 0"),
        (["--start-time", "soon"], "--start-time: expected seconds"),
        (["--set", "vehicle.mass_kg=-5"], "vehicle.mass_kg"),
        (["--thrust-to-weight", "0.8"], "--thrust-to-weight: must be > 1"),
        (["--earth", "oblate"], "--earth: invalid choice: 'oblate'"),
    ],
)
def test_bad_arguments_are_refused_on_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    assert flightgen.main([str(tmp_path / "f"), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tumble-flightgen: error: ")
    assert message in err
    assert not (tmp_path / "f").exists()


def test_existing_output_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "keep").write_text("mine")
    assert flightgen.main([str(tmp_path / "f"), "--duration", "1", "--no-termination"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists already" in err
    assert (tmp_path / "f" / "keep").read_text() == "mine"


# --------------------------------------------------------------------------------------------
# --state odometry | gnss
# --------------------------------------------------------------------------------------------

STATE_ARGS = ["--rate-hz", "10", "--duration", "45"]


@pytest.fixture(scope="module")
def state_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same flight written with each --state."""
    root = tmp_path_factory.mktemp("states")
    bags = {}
    for state in ("pose_twist", "odometry", "gnss"):
        bags[state] = root / state
        assert flightgen.main([str(bags[state]), "--state", state, *STATE_ARGS]) == 0
    return bags


def test_pose_twist_is_the_default_byte_for_byte(state_bags: dict[str, Path], tmp_path) -> None:
    default = tmp_path / "pose_twist"
    assert flightgen.main([str(default), *STATE_ARGS]) == 0
    assert _files(default) == _files(state_bags["pose_twist"])


@pytest.mark.parametrize(
    ("state", "topics"),
    [
        ("odometry", ["/vehicle/odom"]),
        ("gnss", ["/vehicle/fix", "/vehicle/fix_velocity", "/vehicle/imu"]),
    ],
)
def test_each_state_writes_its_topics(state_bags: dict[str, Path], state: str, topics) -> None:
    with open_bag(state_bags[state]) as bag:
        assert list(bag.topics) == [*topics, "/flight_termination", "/flight_termination/stamped"]
        assert all(bag.topics[t].message_count == 451 for t in topics)
        for message in bag.messages(topics):
            decoded = bag.deserialize(message)
            assert stamp_to_ns(decoded.header.stamp) == message.log_time_ns
            expected_frame = "map" if state == "odometry" else "base_link"
            assert decoded.header.frame_id == expected_frame
    records = _records(state_bags[state])
    at_40 = [topic for topic, t, _ in records if t == START_NS + 40 * 10**9]
    assert at_40 == [*topics, "/flight_termination", "/flight_termination/stamped"]


def test_odometry_carries_the_trajectory_with_a_body_twist(
    state_bags: dict[str, Path], profile: AscentProfile
) -> None:
    trajectory = simulate_ascent(profile, 45.0, 10.0)
    with open_bag(state_bags["odometry"]) as bag:
        messages = [bag.deserialize(m) for m in bag.messages(["/vehicle/odom"])]
    k = 400
    odom = messages[k]
    assert odom.child_frame_id == "base_link"
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    assert [p.x, p.y, p.z] == trajectory.position_m[k].tolist()
    assert [q.x, q.y, q.z, q.w] == trajectory.orientation_xyzw[k].tolist()
    rotation = quaternion_to_matrix(trajectory.orientation_xyzw[k])
    v, w = odom.twist.twist.linear, odom.twist.twist.angular
    # world -> body -> world: two rotations, a few 1e-16 relative of 300 m/s
    np.testing.assert_allclose(rotation @ [v.x, v.y, v.z], trajectory.velocity_m_s[k], atol=1e-9)
    np.testing.assert_allclose(
        rotation @ [w.x, w.y, w.z], trajectory.angular_velocity_rad_s[k], atol=1e-15
    )
    position_cov, velocity_cov = flight_bag.tracking_covariance(trajectory.position_m[k])
    pose_cov = np.asarray(odom.pose.covariance).reshape(6, 6)
    np.testing.assert_array_equal(pose_cov[:3, :3], position_cov)
    twist_cov = np.asarray(odom.twist.covariance).reshape(6, 6)[:3, :3]
    np.testing.assert_allclose(rotation @ twist_cov @ rotation.T, velocity_cov, atol=1e-12)


def test_gnss_carries_the_trajectory_as_wgs84_and_local_axes(
    state_bags: dict[str, Path], profile: AscentProfile
) -> None:
    trajectory = simulate_ascent(profile, 45.0, 10.0)
    origin = GeodeticOrigin.from_parameters(default_parameters())
    with open_bag(state_bags["gnss"]) as bag:
        fixes = [bag.deserialize(m) for m in bag.messages(["/vehicle/fix"])]
        velocities = [bag.deserialize(m) for m in bag.messages(["/vehicle/fix_velocity"])]
        imus = [bag.deserialize(m) for m in bag.messages(["/vehicle/imu"])]
    k = 400
    fix, velocity, imu = fixes[k], velocities[k], imus[k]
    assert fix.status.status == 0 and fix.position_covariance_type == 3
    # the geodetic round trip: Bowring's latitude, far below a micrometre
    world = geodetic_to_world(fix.latitude, fix.longitude, fix.altitude, origin)
    np.testing.assert_allclose(world, trajectory.position_m[k], atol=1e-6)
    axes = local_enu_to_world(fix.latitude, fix.longitude, origin)
    v = velocity.twist.twist.linear
    np.testing.assert_allclose(axes @ [v.x, v.y, v.z], trajectory.velocity_m_s[k], atol=1e-9)
    q = imu.orientation
    attitude = axes @ quaternion_to_matrix([q.x, q.y, q.z, q.w])
    np.testing.assert_allclose(
        attitude, quaternion_to_matrix(trajectory.orientation_xyzw[k]), atol=1e-12
    )
    assert imu.orientation_covariance[0] > 0.0 and imu.linear_acceleration_covariance[0] == -1.0
    position_cov, _ = flight_bag.tracking_covariance(trajectory.position_m[k])
    local_cov = np.asarray(fix.position_covariance).reshape(3, 3)
    np.testing.assert_allclose(axes @ local_cov @ axes.T, position_cov, rtol=1e-12, atol=1e-12)


def test_tracking_covariance_grows_with_range() -> None:
    on_pad, _ = flight_bag.tracking_covariance([0.0, 0.0, 25.0])
    # at 25 m the angle term is 5 mm: the floor and the range noise
    np.testing.assert_allclose(np.linalg.eigvalsh(on_pad), [4.0, 4.0, 29.0], atol=1e-4)
    far = np.array([30e3, 0.0, 40e3])  # 50 km
    position_cov, velocity_cov = flight_bag.tracking_covariance(far)
    line_of_sight = far / 5e4
    # along the line of sight: floor^2 + range^2; across: floor^2 + (0.2 mrad * 50 km)^2
    assert line_of_sight @ position_cov @ line_of_sight == pytest.approx(4.0 + 25.0)
    np.testing.assert_allclose(np.linalg.eigvalsh(position_cov), [29.0, 104.0, 104.0])
    np.testing.assert_allclose(np.linalg.eigvalsh(velocity_cov), [0.05, 6.29, 6.29])


@pytest.mark.parametrize("state", ["odometry", "gnss"])
def test_state_bags_are_deterministic(tmp_path: Path, state: str) -> None:
    args = ["--state", state, "--rate-hz", "5", "--duration", "10", "--terminate-at", "8"]
    assert flightgen.main([str(tmp_path / "a" / "flight"), *args]) == 0
    assert flightgen.main([str(tmp_path / "b" / "flight"), *args]) == 0
    assert _files(tmp_path / "a" / "flight") == _files(tmp_path / "b" / "flight")


def test_an_unknown_state_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert flightgen.main([str(tmp_path / "f"), "--state", "radar"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--state" in err and "invalid choice" in err
