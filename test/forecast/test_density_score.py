"""The density score's compiled smoothing against scipy.ndimage.gaussian_filter."""

import numpy as np
import pytest
from scipy import ndimage

from tumble_ros.forecast.density_score import gaussian_kernel, smoothed_counts


@pytest.mark.parametrize(
    ("shape", "points", "sigma"),
    [((193, 173), 500, 2.0), ((120, 90), 3000, 8.0), ((40, 7), 30, 5.66), ((5, 5), 3, 0.7)],
)
def test_smoothed_counts_is_scipys_gaussian_filter(shape, points, sigma):
    # The same sampled kernel and zero padding, summed in another order: equal to round-off
    # (1e-13 of the peak, far above a few ulps of the sums of at most a few thousand terms).
    rng = np.random.default_rng(points)
    rows = rng.integers(0, shape[0], points)
    columns = rng.integers(0, shape[1], points)
    counts = np.zeros(shape)
    np.add.at(counts, (rows, columns), 1.0)
    expected = ndimage.gaussian_filter(counts, sigma, mode="constant", truncate=4.0)
    got = smoothed_counts(rows, columns, sigma, shape)
    assert np.max(np.abs(got - expected)) <= 1e-13 * expected.max()


def test_smoothed_counts_keeps_the_mass_away_from_the_edges():
    # One point in the middle of a grid wider than the kernel: the normalised kernel's sum, 1.
    got = smoothed_counts(np.array([50]), np.array([50]), 3.0, (101, 101))
    assert got.sum() == pytest.approx(1.0, rel=1e-12)
    assert got[50, 50] == pytest.approx(gaussian_kernel(3.0).max() ** 2, rel=1e-12)


def test_smoothed_counts_of_no_points_is_zero():
    got = smoothed_counts(np.empty(0, np.intp), np.empty(0, np.intp), 2.0, (4, 6))
    assert got.shape == (4, 6) and not got.any()
