"""The smoothing kernels' grouping, whitening and sums (tumble_ros.forecast.biweight_kernels)."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import MultiPolygon, Polygon, box
from shapely.geometry.polygon import orient

from tumble_ros.forecast import biweight_kernels
from tumble_ros.forecast.area_features import ring_edges
from tumble_ros.forecast.biweight_kernels import (
    SmoothingKernels,
    class_groups,
    edge_arrays,
    kernel_mass,
    kernel_sums,
)
from tumble_ros.forecast.robust_scatter import class_scatters, robust_scatter


def test_class_groups_are_a_stable_sort_by_class_and_a_sort_by_class_then_x() -> None:
    rng = np.random.default_rng(3)
    classes = rng.integers(0, 5, 2000)
    classes[classes == 3] = 4  # class 3 empty
    x = rng.normal(0.0, 1e3, 2000)
    by_class, by_class_x, class_first = class_groups(classes, x, 6)
    np.testing.assert_array_equal(by_class, np.argsort(classes, kind="stable"))
    np.testing.assert_array_equal(by_class_x, np.lexsort((x, classes)))
    np.testing.assert_array_equal(class_first, np.searchsorted(np.sort(classes), np.arange(7)))
    keep = rng.random(2000) < 0.7
    kept = np.flatnonzero(keep)
    by_class, by_class_x, class_first = class_groups(classes, x, 6, keep)
    np.testing.assert_array_equal(by_class, kept[np.argsort(classes[kept], kind="stable")])
    np.testing.assert_array_equal(by_class_x, kept[np.lexsort((x[kept], classes[kept]))])
    np.testing.assert_array_equal(
        class_first, np.searchsorted(np.sort(classes[kept]), np.arange(7))
    )


def test_the_whitening_is_the_inverse_cholesky_factor_over_the_bandwidth() -> None:
    covariance = np.array([[[4e6, 1.5e6], [1.5e6, 2.25e6]], [[1.0, 0.0], [0.0, 9.0]]])
    kernels = SmoothingKernels(covariance, np.array([0.7, 1.3]))
    for k in range(2):
        lower = np.linalg.cholesky(covariance[k])
        np.testing.assert_allclose(
            kernels.whitening[k].reshape(2, 2),
            np.linalg.inv(lower) / kernels.bandwidth[k],
            rtol=1e-13,
            atol=1e-18,
        )
    with pytest.raises(np.linalg.LinAlgError):
        _ = SmoothingKernels(np.array([[[1.0, 2.0], [2.0, 1.0]]]), np.ones(1)).whitening


def test_kernel_sums_are_the_weighted_masses_whatever_the_threads(monkeypatch) -> None:
    # Two classes of kernels over three areas (one with a hole): each area's sum is the
    # weighted sum of kernel_mass, member by member, and the same bits with 1 or 2 threads.
    rng = np.random.default_rng(5)
    areas = np.array(
        [
            orient(Polygon([(0, 0), (4, 0), (4, 3), (0, 3)], [[(1, 1), (1, 2), (2, 2), (2, 1)]])),
            orient(box(-3.0, -2.0, -0.5, 1.0)),
            orient(Polygon([(5, -1), (8, -1), (6.5, 2.5)])),
        ],
        dtype=object,
    )
    covariance = np.array([[[1.0, 0.3], [0.3, 0.5]], [[0.2, 0.0], [0.0, 0.8]]])
    bandwidth = np.array([1.1, 0.9])
    kernels = SmoothingKernels(covariance, bandwidth)
    classes = np.repeat([0, 1], [60, 40])
    points = rng.uniform([-4.0, -3.0], [9.0, 4.0], (100, 2))
    weights = rng.uniform(0.5, 2.0, 100)
    weights[7] = 0.0
    _, order, class_first = class_groups(classes, points[:, 0], 2)
    start, end, first_edge = edge_arrays(areas)
    arguments = (
        np.ascontiguousarray(points[order, 0]),
        np.ascontiguousarray(points[order, 1]),
        weights[order],
        class_first,
        kernels.whitening,
        np.ascontiguousarray(kernels.support_axes_m),
        start,
        end,
        first_edge,
        np.ascontiguousarray(np.array([a.bounds for a in areas])),
    )
    one = kernel_sums(*arguments, threads=1)
    monkeypatch.setattr(biweight_kernels, "_THREADED_COST", 0.0)  # threads however small
    monkeypatch.setattr(biweight_kernels, "_MAX_THREADS", 3)
    for threads in (2, 3):
        np.testing.assert_array_equal(kernel_sums(*arguments, threads=threads), one)
    expected = [
        sum(
            weights[m] * kernel_mass(area, points[m], covariance[classes[m]], bandwidth[classes[m]])
            for m in range(100)
        )
        for area in areas
    ]
    np.testing.assert_allclose(one, expected, rtol=1e-12)
    assert np.all(one > 0.0)


def test_a_multipolygon_holds_the_mass_of_its_polygons() -> None:
    # each part's edges count (shapely.get_rings alone gives none for a MultiPolygon)
    near = orient(Polygon([(-0.5, -2.0), (2.0, -2.0), (2.0, 2.0), (-0.5, 2.0)]))
    far = orient(box(-3.0, -0.2, -0.6, 0.3))
    both = MultiPolygon([near, far])
    covariance = np.array([[1.0, 0.2], [0.2, 0.6]])
    centre = [0.1, 0.05]
    parts = kernel_mass(near, centre, covariance, 1.2) + kernel_mass(far, centre, covariance, 1.2)
    assert 0.1 < parts < 0.99
    assert kernel_mass(both, centre, covariance, 1.2) == pytest.approx(parts, rel=1e-12)
    start, _, area_index = ring_edges(np.array([near, both], dtype=object))
    assert start.shape[0] == 4 + 8 and np.count_nonzero(area_index == 1) == 8


@pytest.mark.parametrize("counts", [[21, 8, 7, 49, 44, 638, 868, 8365], [0, 2, 0], [5, 30], [0, 0]])
def test_class_scatters_are_robust_scatter_class_by_class(counts) -> None:
    # a class with fewer than 20 members takes the scatter of all (the same bits as one call)
    rng = np.random.default_rng(len(counts))
    first = np.concatenate([[0], np.cumsum(counts)])
    points = rng.normal(0.0, 1e3, (first[-1], 2)) * [2.0, 1.0]
    got = class_scatters(points, first, 20)
    for k, count in enumerate(counts):
        rows = points[first[k] : first[k + 1]] if count >= 20 else points
        np.testing.assert_array_equal(got[k], robust_scatter(rows)[1])
