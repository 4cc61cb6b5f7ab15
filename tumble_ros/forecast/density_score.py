"""The footprint's conformal score: an adaptive kernel density of the training impacts.

Fitted on the landed training points (`fit_density_score`): a robust centre and scatter
(`tumble_ros.forecast.robust_scatter.robust_location_scatter`) whiten the points, and a
Gaussian kernel density estimate is binned on a grid in the whitened coordinates: Scott's
kernel (``n**(-1/6)`` in whitened units) as a pilot, then each point's kernel widened by
Abramson's square-root law, so that the tail, where the threshold lies, is smooth. The grid
spans the 99 % of the training points nearest the centre, widened, so that a few gross
outliers do not coarsen it. Each kernel is the separable sampled Gaussian of
``scipy.ndimage.gaussian_filter`` (zero beyond the grid), applied by a compiled filter that
visits only the cells the points' kernels reach (`smoothed_counts`).

The score of a point (lower = more typical, `DensityScore.scores`): minus the density of its
grid cell where that is positive; where it is zero (outside the grid, or beyond the kernel's
reach) the point's Mahalanobis distance from the robust centre, which is >= 0 and so ranks
after every positive density; +inf for a row that did not land. Once the training half is
known the score is a fixed function of the point. No ROS imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from tumble_ros.forecast.planar_state import FloatArray
from tumble_ros.forecast.robust_scatter import (
    RANK_RTOL,
    mean_cov,
    robust_location_scatter,
    smaller_eigenvalue,
)

MIN_RADIUS_M = 1.0
"""A single point or collinear points become their buffer by at least this radius, m; it is
also the scatter added to a degenerate training half (a point, a line) to make a score."""

# Points whose scatter across their main axis is below this (m, 1 sigma) count as collinear.
_MIN_SPREAD_M = 1e-3
# Scott's rule in 2-D: the kernel's standard deviation is n**(-1/6) times the data's.
_BANDWIDTH_EXPONENT = -1.0 / 6.0
# Grid cell, in bandwidths; at most this many cells along a side (beyond, the cells grow).
_CELLS_PER_BANDWIDTH = 2.0
_MAX_GRID_SIDE = 512
# The kernel is cut at this many bandwidths (scipy.ndimage's ``truncate``).
_KERNEL_TRUNCATE = 4.0
# Kernels are widened in steps of sqrt(2), at most this many (4 steps: 4 times Scott's).
_KERNEL_STEPS = 4
# The grid spans this fraction of the training points nearest the robust centre, widened by
# this fraction of its size on each side (and by the kernel's reach).
_CORE_FRACTION = 0.99
_WINDOW_WIDENING = 1.0


def gaussian_kernel(sigma_cells: float) -> FloatArray:
    """The sampled, normalised 1-D Gaussian of ``scipy.ndimage.gaussian_filter`` (its radius
    ``int(truncate * sigma + 0.5)`` cells, truncated at ``_KERNEL_TRUNCATE`` sigma)."""
    radius = int(_KERNEL_TRUNCATE * sigma_cells + 0.5)
    offsets = np.arange(-radius, radius + 1, dtype=np.float64)
    weights = np.exp(-0.5 / (sigma_cells * sigma_cells) * offsets * offsets)
    return np.asarray(weights / weights.sum(), np.float64)


@njit(cache=True, nogil=True)
def _smoothed_counts(rows, columns, kernel, counts, line, grid) -> None:  # type: ignore[no-untyped-def]
    """Adds to ``grid`` the counts of the cells (rows, columns) correlated with the separable
    ``kernel`` (odd length, symmetric; zero beyond the grid). ``counts`` and ``line`` are
    zeroed scratch grids of the same shape, left zeroed. The counts' cells scatter the kernel
    along their rows, then each touched row scatters it down the columns: the work is the
    cells the kernels reach, not the whole grid."""
    shape0, shape1 = grid.shape
    radius = (kernel.size - 1) // 2
    first = np.full(shape0, shape1, np.intp)
    last = np.full(shape0, -1, np.intp)
    for k in range(rows.size):
        i = rows[k]
        j = columns[k]
        counts[i, j] += 1.0
        first[i] = min(first[i], j)
        last[i] = max(last[i], j)
    for i in range(shape0):
        if last[i] < 0:
            continue
        for j in range(first[i], last[i] + 1):
            count = counts[i, j]
            if count == 0.0:
                continue
            counts[i, j] = 0.0
            for jj in range(max(0, j - radius), min(shape1 - 1, j + radius) + 1):
                line[i, jj] += count * kernel[jj - j + radius]
        first[i] = max(0, first[i] - radius)
        last[i] = min(shape1 - 1, last[i] + radius)
    # down the columns, a touched row at a time: each output row gains the row times one
    # weight, contiguous runs that the compiler vectorises
    for i in range(shape0):
        if last[i] < 0:
            continue
        for ii in range(max(0, i - radius), min(shape0 - 1, i + radius) + 1):
            weight = kernel[ii - i + radius]
            for jj in range(first[i], last[i] + 1):
                grid[ii, jj] += weight * line[i, jj]
        for jj in range(first[i], last[i] + 1):
            line[i, jj] = 0.0


def smoothed_counts(
    rows: NDArray[np.intp], columns: NDArray[np.intp], sigma_cells: float, shape: tuple[int, int]
) -> FloatArray:
    """The counts of points in the cells (rows, columns) of a grid of ``shape``, smoothed by
    a Gaussian of ``sigma_cells`` cells: ``scipy.ndimage.gaussian_filter(counts, sigma_cells,
    mode="constant", truncate=4)`` (the same kernel; the sums in another order)."""
    grid = np.zeros(shape)
    _smoothed_counts(
        np.ascontiguousarray(rows, dtype=np.intp),
        np.ascontiguousarray(columns, dtype=np.intp),
        gaussian_kernel(sigma_cells),
        np.zeros(shape),
        np.zeros(shape),
        grid,
    )
    return grid


@dataclass(frozen=True)
class DensityScore:
    """The conformal score, a fixed function of a point once the training half is known.

    In whitened coordinates w = L^-1 (x - centre) (L L^T the scatter): minus the kernel
    density of w's grid cell where that is positive, else |w| (>= 0). ``density`` may be empty
    (a degenerate training half: the score is |w| alone).
    """

    centre: FloatArray
    lower: FloatArray
    low: FloatArray
    cell: float
    density: FloatArray

    def whiten(self, points: FloatArray) -> FloatArray:
        """ENU points (n, 2), m, in the whitened coordinates w."""
        return np.asarray(np.linalg.solve(self.lower, (points - self.centre).T).T, np.float64)

    def to_enu(self, whitened: FloatArray) -> FloatArray:
        """Whitened points (n, 2) back in ENU, m."""
        return whitened @ self.lower.T + self.centre

    def cells_to_enu(self, corners: FloatArray) -> FloatArray:
        """Grid coordinates (in cells) to ENU, m."""
        return self.to_enu(self.low + corners * self.cell)

    def scores(self, points: FloatArray) -> FloatArray:
        """Scores of (n, 2) points; +inf for a row with a NaN or infinity."""
        finite = np.all(np.isfinite(points), axis=1)
        scores = np.full(points.shape[0], np.inf)
        if not finite.any():
            return scores
        whitened = self.whiten(points[finite])
        score = np.hypot(whitened[:, 0], whitened[:, 1])
        if self.density.size:
            index = np.floor((whitened - self.low) / self.cell).astype(np.intp)
            inside = np.all((index >= 0) & (index < self.density.shape), axis=1)
            density = np.zeros(score.size)
            density[inside] = self.density[index[inside, 0], index[inside, 1]]
            score = np.where(density > 0.0, -density, score)
        scores[finite] = score
        return scores


def _degenerate(points: FloatArray) -> bool:
    """Fewer than 3 points, or all on one line or at one place (to under ``_MIN_SPREAD_M``)."""
    if points.shape[0] < 3:
        return True
    _, cov = mean_cov(points)
    threshold = max(_MIN_SPREAD_M**2, RANK_RTOL * float(np.trace(cov)))
    return not smaller_eigenvalue(cov) > threshold


def fit_density_score(training: FloatArray) -> DensityScore:
    """The score of the landed training points (see the module docstring)."""
    if _degenerate(training):
        # No 2-D density: the distance from the mean, with the scatter widened by the minimum
        # radius so that a point or a line still has a definite (if thin) ellipse.
        centre, cov = mean_cov(training)
        lower = np.asarray(np.linalg.cholesky(cov + MIN_RADIUS_M**2 * np.eye(2)), np.float64)
        return DensityScore(centre, lower, np.zeros(2), 1.0, np.zeros((0, 0)))
    centre, cov = robust_location_scatter(training)
    lower = np.asarray(np.linalg.cholesky(cov), np.float64)
    whitened = np.linalg.solve(lower, (training - centre).T).T
    count = training.shape[0]
    bandwidth = count**_BANDWIDTH_EXPONENT
    widest = 2.0 ** (0.5 * _KERNEL_STEPS)

    # The grid spans the core, widened by its size and the widest kernel's reach: a few gross
    # outliers must not coarsen it. Training points outside it add no density.
    radius_sq = np.einsum("ij,ij->i", whitened, whitened)
    core_count = max(3, math.ceil(_CORE_FRACTION * count))
    core = whitened[np.argpartition(radius_sq, core_count - 1)[:core_count]]
    core_low, core_high = core.min(axis=0), core.max(axis=0)
    widening = _WINDOW_WIDENING * (core_high - core_low) + _KERNEL_TRUNCATE * widest * bandwidth
    low, high = core_low - widening, core_high + widening
    cell = max(bandwidth / _CELLS_PER_BANDWIDTH, float(np.max(high - low)) / _MAX_GRID_SIDE)
    shape = np.ceil((high - low) / cell).astype(np.intp)
    index = np.floor((whitened - low) / cell).astype(np.intp)
    inside = np.all((index >= 0) & (index < shape), axis=1)
    rows, columns = index[inside, 0], index[inside, 1]
    grid_shape = (int(shape[0]), int(shape[1]))

    def smoothed(keep: NDArray[np.bool_] | slice, kernel: float) -> FloatArray:
        return smoothed_counts(rows[keep], columns[keep], kernel / cell, grid_shape)

    # Abramson's square-root law on a fixed-kernel pilot: a point's kernel is widened by
    # (pilot density at it / the pilots' geometric mean) ** -1/2, rounded to a power of sqrt(2)
    # and at most `widest`, never narrowed. In the tail, where the (p, c) threshold lies, a
    # fixed Scott kernel leaves each outlying point its own island above the threshold, so
    # that the region reaches out to the farthest training points and shrinks only slowly with
    # N; kernels grown there merge the tail into one smooth level set.
    pilot = smoothed(slice(None), bandwidth)[rows, columns]
    logs = np.log(pilot)  # > 0: each point's own cell holds its kernel's peak
    steps = np.clip(np.rint(-(logs - logs.mean()) / math.log(2.0)), 0, _KERNEL_STEPS)
    density = np.zeros(grid_shape)
    for step in np.unique(steps):
        density += smoothed(steps == step, bandwidth * 2.0 ** (0.5 * step))
    return DensityScore(centre, lower, low, cell, density)
