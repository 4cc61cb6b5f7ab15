"""The footprint's region {score <= threshold} as geometry: grid cells, and an ellipse.

A threshold that is a density (negative score) keeps the grid cells of at least that density; a
threshold that is a Mahalanobis distance keeps every cell of positive density and adds the
ellipse of that distance, drawn as a polygon circumscribed about it. `ScoreRegion` gives the
points whose convex hull is the region's, the corners of its outline, and the region itself as
a (multi)polygon, all in ENU m. No ROS imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from tumble_ros.forecast.density_score import DensityScore
from tumble_ros.forecast.planar_state import FloatArray

# Cell corners are pushed out by this fraction of a cell, so that round-off in the map back to
# ENU never leaves a point of a cell outside by a hair.
_CORNER_PAD = 1e-6
# The ellipse of a Mahalanobis threshold is drawn as a polygon of this many sides about it.
_ELLIPSE_SIDES = 64


def _eroded(cells: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The cells whose four edge neighbours are all cells (outside the grid counts as none):
    a binary erosion by the plus-shaped element, as scipy.ndimage's default."""
    padded = np.pad(cells, 1, constant_values=False)
    return (
        padded[1:-1, 1:-1]
        & padded[:-2, 1:-1]
        & padded[2:, 1:-1]
        & padded[1:-1, :-2]
        & padded[1:-1, 2:]
    )


def _cell_corners(rows: NDArray[np.intp], columns: NDArray[np.intp], pad: float) -> FloatArray:
    """The four corners of grid cells (row, column), in cell units, each pushed out by ``pad``."""
    near, far = -pad, 1.0 + pad
    return np.concatenate(
        [np.column_stack([rows + di, columns + dj]) for di in (near, far) for dj in (near, far)]
    )


def _ellipse(score: DensityScore, radius: float) -> FloatArray:
    """Vertices (ENU, m) of a polygon circumscribed about the ellipse |w| = radius."""
    angles = 2.0 * math.pi * np.arange(_ELLIPSE_SIDES) / _ELLIPSE_SIDES
    outer = radius / math.cos(math.pi / _ELLIPSE_SIDES) * (1.0 + _CORNER_PAD)
    return score.to_enu(outer * np.column_stack([np.cos(angles), np.sin(angles)]))


@dataclass(frozen=True)
class ScoreRegion:
    """{score <= threshold}: grid cells, and an ellipse when the threshold is a distance."""

    score: DensityScore
    cells: NDArray[np.bool_]
    ellipse_radius: float | None

    @classmethod
    def at(cls, score: DensityScore, threshold: float) -> ScoreRegion:
        """The region of the points whose score is at most ``threshold``."""
        if threshold < 0.0:
            return cls(score, score.density >= -threshold, None)
        return cls(score, score.density > 0.0, threshold)

    def convex_vertices(self) -> FloatArray:
        """Points whose convex hull is the region's (ENU, m): the outer cells' corners of each
        grid row, and the ellipse's vertices."""
        parts = [np.empty((0, 2))]
        rows = np.flatnonzero(self.cells.any(axis=1))
        if rows.size:
            first = self.cells[rows].argmax(axis=1)
            last = self.cells.shape[1] - 1 - self.cells[rows, ::-1].argmax(axis=1)
            corners = _cell_corners(np.r_[rows, rows], np.r_[first, last], _CORNER_PAD)
            parts.append(self.score.cells_to_enu(corners))
        if self.ellipse_radius is not None:
            parts.append(_ellipse(self.score, self.ellipse_radius))
        return np.vstack(parts)

    def outline_vertices(self) -> FloatArray:
        """The corners of the region's boundary cells and the ellipse's vertices (ENU, m)."""
        parts = [np.empty((0, 2))]
        if self.cells.size:
            boundary = self.cells & ~_eroded(self.cells)
            rows, columns = np.nonzero(boundary)
            corners = np.unique(_cell_corners(rows, columns, 0.0), axis=0)
            parts.append(self.score.cells_to_enu(corners))
        if self.ellipse_radius is not None:
            parts.append(_ellipse(self.score, self.ellipse_radius))
        return np.vstack(parts)

    def polygon(self) -> BaseGeometry:
        """The region as a (multi)polygon: the cells, row by row in runs, and the ellipse.

        Each run is pushed out by ``_CORNER_PAD`` of a cell, so that runs of neighbouring rows,
        and a run and a hull through its corners, overlap rather than touch.
        """
        parts: list[BaseGeometry] = []
        padded = np.pad(self.cells, ((0, 0), (1, 1))).astype(np.int8)
        steps = np.diff(padded, axis=1)
        starts = np.nonzero(steps == 1)
        ends = np.nonzero(steps == -1)
        if starts[0].size:
            rows = starts[0].astype(np.float64)
            first = starts[1].astype(np.float64)
            last = ends[1].astype(np.float64)  # one past the run's last cell
            pad = _CORNER_PAD
            rings = np.stack(
                [
                    np.column_stack([rows - pad, first - pad]),
                    np.column_stack([rows + 1.0 + pad, first - pad]),
                    np.column_stack([rows + 1.0 + pad, last + pad]),
                    np.column_stack([rows - pad, last + pad]),
                ],
                axis=1,
            )
            enu = self.score.cells_to_enu(rings.reshape(-1, 2)).reshape(rings.shape)
            parts.extend(shapely.polygons(enu))
        if self.ellipse_radius is not None and self.ellipse_radius > 0.0:
            parts.append(Polygon(_ellipse(self.score, self.ellipse_radius)))
        return shapely.union_all(parts) if parts else Polygon()
