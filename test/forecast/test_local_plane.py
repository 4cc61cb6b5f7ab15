"""The azimuthal equidistant plane against geographiclib's geodesics (tumble_ros.forecast.local_plane)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from geographiclib.geodesic import Geodesic

from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic
from tumble_ros.forecast.local_plane import LocalPlane, world_ground_ecef

WGS84 = Geodesic.WGS84
EARTH_RADIUS_M = 6371e3
CENTRES = [(5.2394, -52.7685), (45.0, 10.0), (69.29, 16.02), (-33.9, 151.2)]


def _destination(lat: float, lon: float, azimuth_deg: float, distance_m: float) -> tuple:
    line = WGS84.Direct(lat, lon, azimuth_deg, distance_m)
    return line["lon2"], line["lat2"]


@pytest.mark.parametrize("centre", CENTRES)
@pytest.mark.parametrize("distance_m", [1e3, 3e4, 1e5, 1e6])
def test_distance_and_azimuth_from_the_centre_are_the_geodesics(centre, distance_m) -> None:
    lat, lon = centre
    plane = LocalPlane(lat, lon)
    for azimuth in (0.0, 37.0, 90.0, 135.0, 222.0, 300.0):
        xy = plane.from_lonlat(*_destination(lat, lon, azimuth, distance_m))[0]
        # The arc of the normal section's osculating circle: its curvature changes along the
        # section by terms in e^2 s / R, which reach 1.5e-6 of the distance at 1000 km.
        assert math.hypot(*xy) == pytest.approx(distance_m, rel=1e-6 if distance_m <= 1e5 else 5e-6)
        bearing = math.degrees(math.atan2(xy[0], xy[1])) % 360.0
        assert math.remainder(bearing - azimuth, 360.0) == pytest.approx(0.0, abs=0.01)


@pytest.mark.parametrize("centre", CENTRES)
@pytest.mark.parametrize("reach_m", [1e5, 3e5, 1e6])
def test_distances_between_points_are_within_the_projection_bound(centre, reach_m) -> None:
    # Two points within reach_m of the centre: the plane stretches across the radius by at most
    # about reach^2 / (6 R^2) (4e-5 at 100 km); 1.3 times that bound allows for the ellipsoid.
    lat, lon = centre
    plane = LocalPlane(lat, lon)
    rng = np.random.default_rng(7)
    bound = 1.3 * (reach_m / EARTH_RADIUS_M) ** 2 / 6.0
    for _ in range(100):
        a = _destination(lat, lon, rng.uniform(0, 360), rng.uniform(0, reach_m))
        b = _destination(lat, lon, rng.uniform(0, 360), rng.uniform(0, reach_m))
        xy = plane.from_lonlat([a[0], b[0]], [a[1], b[1]])
        true = WGS84.Inverse(a[1], a[0], b[1], b[0])["s12"]
        assert math.hypot(*(xy[0] - xy[1])) == pytest.approx(true, rel=bound, abs=1e-6)


def test_a_world_point_maps_through_its_geodetic_foot() -> None:
    origin = GeodeticOrigin(5.2394, -52.7685, 12.0)
    plane = LocalPlane(5.6, -51.9)
    world = np.array([[0.0, 0.0, 0.0], [80e3, -20e3, -500.0], [150e3, 40e3, 1800.0]])
    latitude, longitude, _ = enu_to_geodetic(world[:, 0], world[:, 1], world[:, 2], origin)
    expected = plane.from_lonlat(longitude, latitude)
    # pymap3d (geodesy) and the compiled Earth model agree to well below a millimetre
    np.testing.assert_allclose(plane.from_world(world, origin), expected, atol=1e-3)


def test_the_centre_is_the_origin_and_nan_rows_stay_nan() -> None:
    origin = GeodeticOrigin(5.2394, -52.7685, 0.0)
    plane = LocalPlane.about_world_point([30e3, 5e3, 0.0], origin)
    xy = plane.from_world(np.array([[30e3, 5e3, 0.0], [np.nan, 0.0, 0.0]]), origin)
    np.testing.assert_allclose(xy[0], [0.0, 0.0], atol=1e-6)
    assert np.all(np.isnan(xy[1]))


def test_the_plane_pickles_and_refuses_bad_centres() -> None:
    plane = LocalPlane(10.0, 20.0)
    copy = pickle.loads(pickle.dumps(plane))
    np.testing.assert_array_equal(
        copy.from_lonlat([20.5], [10.5]), plane.from_lonlat([20.5], [10.5])
    )
    with pytest.raises(ValueError, match="latitude"):
        LocalPlane(91.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        LocalPlane(float("nan"), 0.0)


def test_a_world_row_that_is_not_finite_has_no_foot() -> None:
    origin = GeodeticOrigin(5.2394, -52.7685, 0.0)
    rows = np.array([[1e3, 2e3, 0.0], [np.inf, 0.0, 0.0], [0.0, 0.0, -np.inf], [0.0, np.nan, 1.0]])
    feet = world_ground_ecef(rows, origin)
    assert np.all(np.isfinite(feet[0]))
    assert np.all(np.isnan(feet[1:]))
    assert np.all(np.isnan(LocalPlane(5.0, -52.0).project_ecef(feet[1:])))
