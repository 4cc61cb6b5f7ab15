"""Areas in the plane: their edges and the distance between rings (tumble_ros.forecast.area_features)."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Point, Polygon, box

from tumble_ros.forecast.area_features import GroundAreas, first_edges, ring_distances, ring_edges
from tumble_ros.forecast.local_plane import LocalPlane


def _edges(geometries):
    start, end, area = ring_edges(np.asarray(geometries, dtype=object))
    first = first_edges(area, len(geometries))
    return np.ascontiguousarray(start), np.ascontiguousarray(end), first


def _counter_clockwise(area: Polygon | MultiPolygon) -> Polygon | MultiPolygon:
    """The area with its exteriors counter-clockwise, part by part (shapely 2.0's ``orient``
    takes a Polygon only)."""
    if isinstance(area, Polygon):
        return shapely.geometry.polygon.orient(area)
    return MultiPolygon([shapely.geometry.polygon.orient(part) for part in area.geoms])


def test_the_edges_in_a_plane_are_those_of_the_projected_areas() -> None:
    # a polygon with a hole, a MultiPolygon and an area cut at the antimeridian
    holed = Polygon(
        [(-52.9, 5.0), (-52.2, 5.0), (-52.2, 5.6), (-52.9, 5.6)],
        [[(-52.7, 5.2), (-52.7, 5.4), (-52.5, 5.4), (-52.5, 5.2)]],
    )
    several = MultiPolygon([box(-51.0, 4.0, -50.8, 4.3), box(-50.5, 4.0, -50.2, 4.1)])
    for areas, plane in (
        ([holed, several], LocalPlane(5.2, -52.0)),
        (
            [
                box(179.5, -17.5, 179.8, -17.2),
                MultiPolygon([box(179.8, -17.1, 180.0, -16.9), box(-180.0, -17.1, -179.8, -16.9)]),
            ],
            LocalPlane(-17.0, 179.9),
        ),
    ):
        ground = GroundAreas([_counter_clockwise(a) for a in areas])
        geometries, start, end, area = ground.projected_with_edges(plane)
        expected = ring_edges(geometries)
        np.testing.assert_array_equal(start, expected[0])
        np.testing.assert_array_equal(end, expected[1])
        np.testing.assert_array_equal(area, expected[2])
        assert np.count_nonzero(area == 1) >= 8
    assert isinstance(geometries[1], Polygon)  # the two halves merged in the plane


def test_ring_distances_are_shapely_s_distances_between_boundaries() -> None:
    rng = np.random.default_rng(11)
    areas = []
    for _ in range(60):
        corners = int(rng.integers(3, 30))
        angle = np.sort(rng.uniform(0.0, 2.0 * np.pi, corners))
        radius = rng.uniform(0.5, 3.0, corners)
        centre = rng.uniform(-15.0, 15.0, 2)
        ring = centre + np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
        areas.append(Polygon(ring))
    areas.append(box(-1.0, -1.0, 1.0, 1.0))  # touches the footprint's hole
    areas.append(Polygon([(2.0, 0.0), (9.0, 0.5), (9.0, 1.0)]))  # crosses its shell
    areas = [a if a.is_valid else a.convex_hull for a in areas]
    footprint = Polygon(
        [(-3.0, -2.0), (5.0, -2.5), (6.0, 3.0), (-2.0, 4.0)], [[(-1, 1), (0, 1), (0, 2), (-1, 2)]]
    )
    start, end, first = _edges(areas)
    for geometry in (footprint, Point(0.3, -0.2)):
        if isinstance(geometry, Point):
            fp_start = fp_end = np.array([[geometry.x, geometry.y]])
        else:
            fp_start, fp_end, _ = ring_edges(np.array([geometry], dtype=object))
        got = ring_distances(fp_start, fp_end, start, end, first, np.arange(len(areas)))
        want = shapely.distance(
            geometry.boundary if geometry.geom_type != "Point" else geometry,
            shapely.boundary(np.array(areas, dtype=object)),
        )
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        if isinstance(geometry, Polygon):
            # the square touching the hole and the triangle crossing the shell
            np.testing.assert_array_equal(got[-2:], [0.0, 0.0])
    assert np.all(got > 0.0)
