"""World ENU to WGS-84 and back (tumble_ros.forecast.geodesy)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tumble_ros.forecast.geodesy import (
    GeodeticOrigin,
    enu_covariance_to_navsat,
    enu_to_geodetic,
    geodetic_to_enu,
)

# WGS-84
SEMI_MAJOR_AXIS_M = 6378137.0
FLATTENING = 1.0 / 298.257223563
ECCENTRICITY_SQUARED = FLATTENING * (2.0 - FLATTENING)

KOUROU = GeodeticOrigin(latitude_deg=5.2390, longitude_deg=-52.7683, altitude_m=12.0)


@pytest.mark.parametrize(
    "origin",
    [
        KOUROU,
        GeodeticOrigin(0.0, 0.0, 0.0),
        GeodeticOrigin(67.89, 21.10, 330.0),  # high latitude
        GeodeticOrigin(-33.9, 179.9, 50.0),  # next to the antimeridian
    ],
)
def test_round_trip_within_a_millimetre_up_to_300_km(origin: GeodeticOrigin) -> None:
    # 1 mm: far below the metres a footprint resolves; the ECEF round trip through pymap3d's
    # geodetic solution is good to well below that at these distances.
    rng = np.random.default_rng(7)
    count = 500
    bearing = rng.uniform(0.0, 2 * math.pi, count)
    distance = rng.uniform(0.0, 300_000.0, count)
    east = distance * np.cos(bearing)
    north = distance * np.sin(bearing)
    up = rng.uniform(-8_000.0, 150_000.0, count)
    latitude, longitude, altitude = enu_to_geodetic(east, north, up, origin)
    assert latitude.shape == longitude.shape == altitude.shape == (count,)
    assert np.all(np.abs(longitude) <= 180.0)
    east2, north2, up2 = geodetic_to_enu(latitude, longitude, altitude, origin)
    error = np.sqrt((east2 - east) ** 2 + (north2 - north) ** 2 + (up2 - up) ** 2)
    assert float(np.max(error)) < 1e-3


def test_origin_maps_to_itself() -> None:
    # Exact up to the ECEF round trip of a point ~6.4e6 m from the centre: 1e-9 deg is ~0.1 mm.
    latitude, longitude, altitude = enu_to_geodetic(0.0, 0.0, 0.0, KOUROU)
    assert float(latitude) == pytest.approx(KOUROU.latitude_deg, abs=1e-9)
    assert float(longitude) == pytest.approx(KOUROU.longitude_deg, abs=1e-9)
    assert float(altitude) == pytest.approx(KOUROU.altitude_m, abs=1e-6)
    east, north, up = geodetic_to_enu(
        KOUROU.latitude_deg, KOUROU.longitude_deg, KOUROU.altitude_m, KOUROU
    )
    for coordinate in (east, north, up):
        assert float(coordinate) == pytest.approx(0.0, abs=1e-6)


def test_1000_m_north_at_the_equator_moves_latitude_by_meridian_arc() -> None:
    # On the equator the meridian radius of curvature is M = a (1 - e^2) = 6335439.327 m, so 1000 m
    # north is a latitude change of 1000 / M rad. A point on the tangent plane is not on the
    # ellipsoid, and M varies with latitude; both corrections are of order (d/M)^2 ~ 2.5e-8
    # relative, so a relative tolerance of 1e-6 is 40 times the neglected terms and still 1e4 times
    # tighter than confusing M with the equatorial radius a (0.7 % off).
    meridian_radius_m = SEMI_MAJOR_AXIS_M * (1.0 - ECCENTRICITY_SQUARED)
    assert meridian_radius_m == pytest.approx(6335439.327, abs=1e-3)
    origin = GeodeticOrigin(0.0, 10.0, 0.0)
    latitude, longitude, altitude = enu_to_geodetic(0.0, 1000.0, 0.0, origin)
    assert math.radians(float(latitude)) == pytest.approx(1000.0 / meridian_radius_m, rel=1e-6)
    assert float(longitude) == pytest.approx(10.0, abs=1e-12)
    # The tangent plane rises above the ellipsoid by about d^2 / (2 M) = 0.079 m.
    assert float(altitude) == pytest.approx(1000.0**2 / (2 * meridian_radius_m), rel=1e-2)


def test_1000_m_east_at_the_equator_moves_longitude_by_equatorial_arc() -> None:
    # Along the equator the radius of curvature is a; same (d/a)^2 argument for the tolerance.
    latitude, longitude, _ = enu_to_geodetic(1000.0, 0.0, 0.0, GeodeticOrigin(0.0, 0.0, 0.0))
    assert math.radians(float(longitude)) == pytest.approx(1000.0 / SEMI_MAJOR_AXIS_M, rel=1e-6)
    assert float(latitude) == pytest.approx(0.0, abs=1e-12)


def test_inputs_broadcast() -> None:
    latitude, longitude, altitude = enu_to_geodetic(np.zeros((2, 3)), 0.0, [0.0, 1.0, 2.0], KOUROU)
    assert latitude.shape == longitude.shape == altitude.shape == (2, 3)
    np.testing.assert_allclose(
        altitude[0], KOUROU.altitude_m + np.array([0.0, 1.0, 2.0]), atol=1e-6
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"latitude_deg": 90.5, "longitude_deg": 0.0, "altitude_m": 0.0}, "latitude_deg"),
        ({"latitude_deg": -91.0, "longitude_deg": 0.0, "altitude_m": 0.0}, "latitude_deg"),
        ({"latitude_deg": 0.0, "longitude_deg": 180.1, "altitude_m": 0.0}, "longitude_deg"),
        ({"latitude_deg": 0.0, "longitude_deg": -200.0, "altitude_m": 0.0}, "longitude_deg"),
        ({"latitude_deg": math.nan, "longitude_deg": 0.0, "altitude_m": 0.0}, "latitude_deg"),
        ({"latitude_deg": 0.0, "longitude_deg": 0.0, "altitude_m": math.inf}, "altitude_m"),
        ({"latitude_deg": "north", "longitude_deg": 0.0, "altitude_m": 0.0}, "latitude_deg"),
    ],
)
def test_origin_validation(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GeodeticOrigin(**kwargs)  # type: ignore[arg-type]


def test_origin_limits_are_accepted() -> None:
    GeodeticOrigin(90.0, 180.0, -100.0)
    GeodeticOrigin(-90.0, -180.0, 0.0)


def test_non_finite_positions_are_refused() -> None:
    with pytest.raises(ValueError, match="north_m"):
        enu_to_geodetic(0.0, [1.0, math.nan], 0.0, KOUROU)
    with pytest.raises(ValueError, match="altitude_m"):
        geodetic_to_enu(5.0, -52.0, math.inf, KOUROU)


def test_covariance_is_row_major_enu() -> None:
    cov = np.array([[4.0, 1.0, 0.5], [1.0, 9.0, -2.0], [0.5, -2.0, 16.0]])
    flat = enu_covariance_to_navsat(cov)
    assert flat == [4.0, 1.0, 0.5, 1.0, 9.0, -2.0, 0.5, -2.0, 16.0]
    assert all(isinstance(value, float) for value in flat)


def test_covariance_refuses_bad_matrices() -> None:
    with pytest.raises(ValueError, match="shape"):
        enu_covariance_to_navsat(np.eye(2))
    with pytest.raises(ValueError, match="finite"):
        enu_covariance_to_navsat(np.diag([1.0, math.nan, 1.0]))
    with pytest.raises(ValueError, match="symmetric"):
        enu_covariance_to_navsat([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="negative variance"):
        enu_covariance_to_navsat(np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="both"):
        enu_covariance_to_navsat(np.eye(3), origin=KOUROU)


def test_covariance_round_off_asymmetry_is_symmetrised() -> None:
    cov = np.array([[4.0, 1.0 + 1e-13, 0.0], [1.0, 9.0, 0.0], [0.0, 0.0, 1.0]])
    flat = enu_covariance_to_navsat(cov)
    assert flat[1] == flat[3]


def test_covariance_rotated_to_local_enu_at_the_fix() -> None:
    # 300 km east of an equatorial origin the local axes are turned by 300/6378 rad about north:
    # the world east variance splits between local east and up. Rotation preserves the trace.
    origin = GeodeticOrigin(0.0, 0.0, 0.0)
    cov = np.diag([100.0, 25.0, 1.0])
    flat = np.array(enu_covariance_to_navsat(cov, origin=origin, at_enu_m=[300_000.0, 0.0, 0.0]))
    local = flat.reshape(3, 3)
    _, longitude, _ = enu_to_geodetic(300_000.0, 0.0, 0.0, origin)
    turn = math.radians(float(longitude))
    expected_east = 100.0 * math.cos(turn) ** 2 + 1.0 * math.sin(turn) ** 2
    # A rotation of an O(100) m^2 matrix: round-off ~1e-13 m^2; 1e-9 m^2 leaves ample margin.
    assert local[0, 0] == pytest.approx(expected_east, abs=1e-9)
    assert local[1, 1] == pytest.approx(25.0, abs=1e-9)
    assert np.trace(local) == pytest.approx(126.0, abs=1e-9)
    # At the origin the rotation is the identity.
    np.testing.assert_allclose(
        enu_covariance_to_navsat(cov, origin=KOUROU, at_enu_m=[0.0, 0.0, 0.0]),
        cov.reshape(9),
        atol=1e-9,
    )
