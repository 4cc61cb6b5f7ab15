"""Debris footprints: a ground area that holds a stated fraction of the impact distribution.

Per state, ``containment_polygon`` turns N impact points (ENU east/north, m), i.i.d. draws of
the debris impact distribution, into a polygon that holds at least the ``containment`` fraction
p of that distribution with at least the ``confidence`` c, whatever the distribution's shape
(a (p, c) tolerance region). ``RollingFootprint`` unites the per-state polygons of the last
``window_s`` seconds of the caller's clock. docs/footprint.md gives the argument in full.

Each step has its module: the robust scatter (`tumble_ros.forecast.robust_scatter`), the
density score (`tumble_ros.forecast.density_score`), the conformal rank and its confidence
(`tumble_ros.forecast.conformal`), the region as geometry (`tumble_ros.forecast.score_region`)
and the rolling union (`tumble_ros.forecast.rolling_footprint`); this module draws the polygon
and re-exports their public names.

The method: split conformal prediction on a kernel density score
------------------------------------------------------------------
1. The rows are split by position, independently of their values: even rows (0, 2, 4, ...)
   train, odd rows calibrate. Rows with a NaN or infinity (members that failed or did not
   land) stay in the sample: they can be in no polygon, so they are calibration members that
   are not contained.
2. On the landed training points: a robust centre and scatter (``robust_location_scatter``, a
   deterministic reweighted MCD), and a Gaussian kernel density estimate binned on a grid in
   the whitened coordinates (``scipy.ndimage.gaussian_filter``): Scott's kernel (``n**(-1/6)``
   in whitened units) as a pilot, then each point's kernel widened by Abramson's square-root
   law, so that the tail, where the threshold lies, is smooth. The grid spans the 99 % of the
   training points nearest the centre, widened, so that a few gross outliers do not coarsen
   it.
3. The score of a point (lower = more typical): minus the density of its grid cell where that
   is positive; where it is zero (outside the grid, or beyond the kernel's reach) the
   point's Mahalanobis distance from the robust centre, which is >= 0 and so ranks after
   every positive density; +inf for a row that did not land. Once the training half is known
   the score is a fixed function of the point, so the calibration rows' scores and a fresh
   draw's are exchangeable.
4. With n2 calibration rows, the region {score <= the k-th smallest calibration score} holds a
   fraction of the distribution distributed as Beta(k, n2 + 1 - k) (or larger, with ties), so
   it holds at least p with probability P(Binomial(n2, p) <= k - 1). k is the smallest rank at
   which that is >= c; if none is, k = n2 and the confidence achieved, 1 - p**n2, is reported
   (with a warning). If fewer than k calibration rows landed, the rank stops at the last
   landed one, with that rank's confidence. No finite ensemble gives containment 1 any
   confidence: there it is 0.
5. The region is a union of grid cells (every connected part is kept), plus, when the
   threshold is a Mahalanobis distance, the ellipse of that distance (drawn as a polygon
   circumscribed about it). Its hull: ``convex`` is the convex hull of the cells' corners (and
   the ellipse's vertices); ``concave`` is ``shapely.concave_hull`` of the region's outline
   united with the region itself. Both contain the region, so they hold at least as much.
   Then ``margin_m`` is added (a buffer).

For one ensemble a higher containment never lowers k, so never shrinks the region or its
convex hull. Containment 1 also takes in the hull of every landed point.

A distribution-free (p, c) claim needs at least ``ln(1 - c) / ln(p)`` calibration rows, every
one of them kept (998 for (0.997, 0.95)); the split doubles that (``members_needed``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from tumble_ros.forecast.conformal import (
    calibration_members_needed,
    claim_warnings,
    members_needed,
    rank_confidence,
    threshold_rank,
)
from tumble_ros.forecast.density_score import MIN_RADIUS_M, fit_density_score
from tumble_ros.forecast.planar_state import FloatArray
from tumble_ros.forecast.robust_scatter import robust_location_scatter
from tumble_ros.forecast.rolling_footprint import RollingFootprint
from tumble_ros.forecast.score_region import ScoreRegion

__all__ = [
    "MIN_RADIUS_M",
    "FootprintResult",
    "Hull",
    "RollingFootprint",
    "calibration_members_needed",
    "containment_polygon",
    "members_needed",
    "rank_confidence",
    "robust_location_scatter",
    "threshold_rank",
]

Hull = Literal["convex", "concave"]


@dataclass(frozen=True)
class FootprintResult:
    """One state's footprint and what it can claim.

    Attributes
    ----------
    polygon : shapely.Polygon or None
        The footprint in the ENU east/north plane, m; None without a landed member.
    area_m2 : float
        Area of the polygon, m^2 (0 without one).
    containment : float
        The fraction of the impact distribution it was built to hold, p.
    confidence_requested : float
        The confidence asked for, c.
    confidence_achieved : float
        The probability, over the draw of the ensemble, that a polygon built this way holds at
        least ``containment`` of the distribution (members that do not land are never held):
        >= ``confidence_requested`` when the ensemble can claim it, else the best this split
        can claim; 0 at containment 1 or without calibration members.
    members_total : int
        Rows given (N), landed or not.
    members_not_landed : int
        Rows with a NaN or infinity (failed members, no impact): counted, never contained.
    training_count : int
        Landed training rows (the even rows) the density score is fitted on.
    calibration_count : int
        Calibration rows (the odd rows), landed or not: n2.
    threshold_rank : int
        k: the region holds the k calibration rows of lowest score (0 without a threshold).
    warnings : tuple of str
        What the footprint cannot claim (a small ensemble, many members not landed,
        containment 1).
    """

    polygon: Polygon | None
    area_m2: float
    containment: float
    confidence_requested: float
    confidence_achieved: float
    members_total: int
    members_not_landed: int
    training_count: int
    calibration_count: int
    threshold_rank: int
    warnings: tuple[str, ...]


def _rows(points_enu: ArrayLike) -> FloatArray:
    """The east/north columns of the rows, as an (n, 2) float array (NaN rows kept)."""
    points = np.asarray(points_enu, dtype=np.float64)
    if points.size == 0:
        return np.empty((0, 2))
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"points_enu must have shape (n, 2) or (n, 3), got {points.shape}")
    return np.ascontiguousarray(points[:, :2])


def _check_parameters(
    containment: float, confidence: float, margin_m: float, hull: str, concave_ratio: float
) -> None:
    if not (math.isfinite(containment) and 0.0 < containment <= 1.0):
        raise ValueError(f"containment must be in (0, 1], got {containment!r}")
    if not (math.isfinite(confidence) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if not (math.isfinite(margin_m) and margin_m >= 0.0):
        raise ValueError(f"margin_m must be finite and >= 0, got {margin_m!r}")
    if hull not in ("convex", "concave"):
        raise ValueError(f"hull must be 'convex' or 'concave', got {hull!r}")
    if not (math.isfinite(concave_ratio) and 0.0 <= concave_ratio <= 1.0):
        raise ValueError(f"concave_ratio must be in [0, 1], got {concave_ratio!r}")


def containment_polygon(
    points_enu: ArrayLike,
    containment: float = 0.997,
    confidence: float = 0.95,
    *,
    margin_m: float = 0.0,
    hull: Hull = "convex",
    concave_ratio: float = 0.3,
) -> FootprintResult:
    """A polygon that holds at least ``containment`` of the impact distribution, with at least
    ``confidence`` (split conformal on a density score; see the module docstring).

    One landed point, or points on one line, give their (thin) ellipse grown to at least
    ``max(margin_m, MIN_RADIUS_M)``, so that a consumer always gets a polygon when anything
    landed. Without a calibration row that landed, the polygon is the hull of the landed points
    with confidence 0.

    Parameters
    ----------
    points_enu : array_like, shape (n, 2) or (n, 3)
        Impact points, ENU m (east, north[, up]; up is ignored): i.i.d. draws, so not the
        nominal member. A row with a NaN or infinity is a member that failed or did not land:
        it counts in the sample and is never contained. The split goes by row position.
    containment : float
        p, the fraction of the distribution to hold, in (0, 1].
    confidence : float
        c, the probability (over the ensemble's draw) that the polygon holds p, in (0, 1).
    margin_m : float
        Buffer added around the hull, m, >= 0.
    hull : {"convex", "concave"}
        The convex hull of the region, or ``shapely.concave_hull`` of its outline united with
        the region (so still holding all of it).
    concave_ratio : float
        ``shapely.concave_hull``'s ratio, in [0, 1]: 1 is the convex hull, lower hugs tighter.

    Returns
    -------
    FootprintResult

    Raises
    ------
    ValueError
        If the points are not (n, 2) or (n, 3), or a parameter is out of range.
    """
    _check_parameters(containment, confidence, margin_m, hull, concave_ratio)
    rows = _rows(points_enu)
    total = rows.shape[0]
    landed = np.all(np.isfinite(rows), axis=1)
    not_landed = int(total - np.count_nonzero(landed))
    training_rows, calibration_rows = rows[0::2], rows[1::2]
    training = training_rows[np.all(np.isfinite(training_rows), axis=1)]
    n2 = calibration_rows.shape[0]
    landed_points = rows[landed]

    def result(geometry: BaseGeometry | None, rank: int, achieved: float) -> FootprintResult:
        polygon = _finish(geometry, margin_m)
        warnings = claim_warnings(total, n2, not_landed, containment, confidence, achieved)
        return FootprintResult(
            polygon=polygon,
            area_m2=0.0 if polygon is None else float(polygon.area),
            containment=containment,
            confidence_requested=confidence,
            confidence_achieved=achieved,
            members_total=total,
            members_not_landed=not_landed,
            training_count=int(training.shape[0]),
            calibration_count=n2,
            threshold_rank=rank,
            warnings=warnings,
        )

    if landed_points.shape[0] == 0:
        return result(None, 0, 0.0)
    if training.shape[0] == 0 or not np.all(np.isfinite(calibration_rows), axis=1).any():
        # No score, or no calibration row to set its threshold: what landed, and no claim.
        return result(_hull(landed_points, hull, concave_ratio), 0, 0.0)

    score = fit_density_score(training)
    calibration_scores = np.sort(score.scores(calibration_rows))
    # The rank the claim asks for, lowered to the last landed calibration row: the rows that
    # did not land score +inf, and no polygon holds them.
    rank = min(
        threshold_rank(n2, containment, confidence),
        int(np.count_nonzero(np.isfinite(calibration_scores))),
    )
    region = ScoreRegion.at(score, float(calibration_scores[rank - 1]))
    extra = landed_points if containment >= 1.0 else np.empty((0, 2))
    if hull == "convex":
        geometry = _hull(np.vstack([region.convex_vertices(), extra]), "convex", 1.0)
    else:
        outline = _hull(np.vstack([region.outline_vertices(), extra]), "concave", concave_ratio)
        geometry = shapely.union_all([outline, region.polygon()])
    return result(geometry, rank, rank_confidence(n2, rank, containment))


def _hull(points: FloatArray, hull: Hull, concave_ratio: float) -> BaseGeometry:
    multipoint = shapely.multipoints(points)
    if hull == "concave":
        return shapely.concave_hull(multipoint, ratio=concave_ratio)
    return shapely.convex_hull(multipoint)


def _finish(geometry: BaseGeometry | None, margin_m: float) -> Polygon | None:
    """The hull grown by the margin, as one polygon (a point or segment: by the minimum
    radius too)."""
    if geometry is None:
        return None
    if isinstance(geometry, Polygon | MultiPolygon) and geometry.area > 0.0:
        polygon = geometry.buffer(margin_m) if margin_m > 0.0 else geometry
    else:
        polygon = geometry.buffer(max(margin_m, MIN_RADIUS_M))
    if not isinstance(polygon, Polygon):
        # Hulls and their buffers are single polygons; should GEOS split one (a concave hull
        # united with the region), stay whole: the convex hull holds every part.
        polygon = shapely.convex_hull(polygon)
    return polygon
