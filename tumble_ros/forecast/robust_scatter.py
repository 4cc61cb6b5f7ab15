"""Robust centre and covariance of a 2-D impact cloud, which a few gross outliers do not move.

Two estimators, for two uses:

- `robust_location_scatter`, a deterministic reweighted minimum covariance determinant (MCD)
  estimate: the footprint's density score (`tumble_ros.forecast.density_score`) whitens the
  training impacts with it, and its threshold depends on it;
- `robust_scatter`, a median/MAD start refined by two hard-rejection steps at the 97.5 %
  chi-square distance (compiled): the shape and size of the casualty expectation's smoothing
  kernels (`tumble_ros.forecast.biweight_kernels`), a smoothing scale for which a cheaper
  estimate does.

Both scale a trimmed covariance to be consistent at the normal (Croux & Haesbroeck 1999,
`consistency_factor`). The small 2x2 helpers (mean and covariance, Mahalanobis distances, the
smaller eigenvalue) are shared with the density score. No ROS imports.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from tumble_ros.forecast.planar_state import FloatArray

RANK_RTOL = 1e-12
"""A 2x2 covariance whose smaller eigenvalue is below this times its trace is singular."""

#: The scatter of `robust_scatter` is never taken below this, m (1 sigma): a cloud with no
#: spread gets a kernel of a few metres, and the estimate is the plain mean over the members.
MIN_SCATTER_M = 1.0

_MAD_TO_SIGMA = 1.4826
_REWEIGHT_QUANTILE = 0.975
# The MCD search: C-steps on a subsample of about this many points, a few from each start, then
# from the best until the determinant stops shrinking (it takes a few).
_MCD_SAMPLE = 1500
_C_STEPS_PER_START = 2
_C_STEPS_TO_CONVERGE = 20


def chi2_2_ppf(q: float) -> float:
    """Quantile of the chi-square distribution with 2 degrees of freedom."""
    return -2.0 * math.log1p(-q)


def _chi2_4_cdf(x: float) -> float:
    """Distribution function of the chi-square distribution with 4 degrees of freedom."""
    return 1.0 - math.exp(-0.5 * x) * (1.0 + 0.5 * x)


def consistency_factor(fraction: float) -> float:
    """Scale that makes the covariance of the inner ``fraction`` of a bivariate normal sample
    (by Mahalanobis distance) consistent for the full covariance (Croux & Haesbroeck 1999)."""
    return fraction / _chi2_4_cdf(chi2_2_ppf(fraction))


def mean_cov(points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean and sample covariance (n - 1) of (n, 2) points; a product, faster than np.cov."""
    mean = points.mean(axis=0)
    centred = points - mean
    return mean, (centred.T @ centred) / max(points.shape[0] - 1, 1)


def mahalanobis_sq(points: FloatArray, centre: FloatArray, cov: FloatArray) -> FloatArray:
    """Squared Mahalanobis distances of (n, 2) points; the 2x2 inverse written out for speed."""
    east = points[:, 0] - centre[0]
    north = points[:, 1] - centre[1]
    (a, b), (_, c) = np.linalg.inv(cov)
    return a * east * east + 2.0 * b * east * north + c * north * north


def smaller_eigenvalue(cov: FloatArray) -> float:
    """The smaller eigenvalue of a symmetric 2x2 matrix (NaN if it has a NaN)."""
    (a, b), (_, c) = cov
    return float(0.5 * (a + c) - math.hypot(0.5 * (a - c), b))


def _is_positive_definite(cov: FloatArray, scale: float) -> bool:
    """Whether a 2x2 covariance's smaller eigenvalue exceeds ``RANK_RTOL * scale``."""
    smaller = smaller_eigenvalue(cov)
    return math.isfinite(smaller) and smaller > RANK_RTOL * scale


def _concentrate(
    points: FloatArray, subset: NDArray[np.intp], half: int, steps: int, scale: float
) -> tuple[FloatArray, FloatArray, float]:
    """C-steps (Rousseeuw & Van Driessen 1999): the mean and covariance of a subset, then the
    ``half`` points nearest in their Mahalanobis distance, and so on; the determinant never
    grows, and the steps stop when it stops shrinking. Returns centre, covariance, determinant
    (inf if a subset is degenerate)."""
    centre, cov = mean_cov(points[subset])
    determinant = float(np.linalg.det(cov))
    for _ in range(steps):
        if not _is_positive_definite(cov, scale):
            return centre, cov, math.inf
        subset = np.argpartition(mahalanobis_sq(points, centre, cov), half - 1)[:half]
        centre, cov = mean_cov(points[subset])
        previous, determinant = determinant, float(np.linalg.det(cov))
        if determinant >= previous * (1.0 - 1e-9):
            break
    return centre, cov, determinant if _is_positive_definite(cov, scale) else math.inf


def robust_location_scatter(points_enu: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Robust centre and covariance of a 2-D point cloud (a deterministic reweighted MCD).

    The minimum covariance determinant estimate (MCD, h = ``(n + 3) // 2`` points) found as in
    FAST-MCD (Rousseeuw & Van Driessen 1999) from deterministic starts (after DetMCD, Hubert,
    Rousseeuw & Verdonck 2012): the half of the points nearest (per-axis MAD scale) to the
    coordinate-wise median, and the two halves nearest the quartiles along the classical
    principal axis, so that a cloud of two clusters is not stuck between them. Two C-steps from
    each start on a subsample of about 1500 points, C-steps from the best to convergence, one on
    all the points; then the covariance is scaled to be consistent at the normal (Croux &
    Haesbroeck 1999) and reweighted once: mean and covariance of the points within the 97.5 %
    chi-square distance, scaled again.

    Parameters
    ----------
    points_enu : array_like, shape (n, 2)
        Finite points, m; n >= 3 and not all on one line.

    Returns
    -------
    centre : numpy.ndarray, shape (2,)
        m.
    cov : numpy.ndarray, shape (2, 2)
        m^2, positive definite. When every candidate half is degenerate (more than half the
        points on one line or at one place) it is the classical covariance of all the points.

    Raises
    ------
    ValueError
        If the points are fewer than 3, not finite, or on one line.
    """
    points = np.asarray(points_enu, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {points.shape}")
    count = points.shape[0]
    if count < 3 or not np.all(np.isfinite(points)):
        raise ValueError("robust_location_scatter needs at least 3 finite points")
    classical_centre, classical_cov = mean_cov(points)
    scale = float(np.trace(classical_cov))
    if not _is_positive_definite(classical_cov, scale):
        raise ValueError("the points lie on one line: no 2-D scatter")

    # A strided subsample: spread over the whole cloud even if the rows are sorted.
    sample = points[:: max(1, count // _MCD_SAMPLE)]
    sample_half = min(sample.shape[0], (sample.shape[0] + 3) // 2)
    median = np.median(sample, axis=0)
    mad = _MAD_TO_SIGMA * np.median(np.abs(sample - median), axis=0)
    spread = np.where(mad > 0.0, mad, np.sqrt(np.diag(classical_cov)))
    # Starts: the half nearest the median (MAD-scaled), and the halves whose projections on the
    # classical principal axis are nearest its quartiles: between two clusters the median sits
    # in the gap, while each quartile's half is mostly one cluster.
    scaled = (sample - median) / spread
    _, axes = np.linalg.eigh(classical_cov)
    along = (sample - median) @ axes[:, -1]
    starts = [np.einsum("ij,ij->i", scaled, scaled)]
    starts += [np.abs(along - quartile) for quartile in np.quantile(along, [0.25, 0.75])]
    best: tuple[FloatArray, FloatArray, float] | None = None
    for nearness in starts:
        start = np.argpartition(nearness, sample_half - 1)[:sample_half]
        candidate = _concentrate(sample, start, sample_half, _C_STEPS_PER_START, scale)
        if best is None or candidate[2] < best[2]:
            best = candidate
    assert best is not None
    centre, cov, determinant = best
    if not math.isfinite(determinant):
        return classical_centre, classical_cov
    centre, cov, determinant = _concentrate(
        sample,
        np.argpartition(mahalanobis_sq(sample, centre, cov), sample_half - 1)[:sample_half],
        sample_half,
        _C_STEPS_TO_CONVERGE,
        scale,
    )
    if not math.isfinite(determinant):
        return classical_centre, classical_cov
    half = min(count, (count + 3) // 2)
    subset = np.argpartition(mahalanobis_sq(points, centre, cov), half - 1)[:half]
    centre, cov = mean_cov(points[subset])
    if not _is_positive_definite(cov, scale):
        return classical_centre, classical_cov
    cov = cov * consistency_factor(half / count)

    inliers = mahalanobis_sq(points, centre, cov) <= chi2_2_ppf(_REWEIGHT_QUANTILE)
    if np.count_nonzero(inliers) >= 3:
        reweighted_centre, reweighted = mean_cov(points[inliers])
        reweighted = reweighted * consistency_factor(_REWEIGHT_QUANTILE)
        if _is_positive_definite(reweighted, scale):
            return reweighted_centre, reweighted
    return centre, cov


# `robust_scatter`: the rejection's chi-square(2) quantile and its consistency factor.
_REJECTION_QUANTILE = 0.975
_REJECTION_STEPS = 2
_REJECTION_CUTOFF = chi2_2_ppf(_REJECTION_QUANTILE)
_REJECTION_CONSISTENCY = consistency_factor(_REJECTION_QUANTILE)
# The scatter sets a smoothing scale, not a result: at most this many points (an even stride
# through members drawn independently) estimate it to about 3 %.
_SCATTER_SAMPLE = 1000


@njit(cache=True, nogil=True)
def _rejection_scatter(x: np.ndarray, y: np.ndarray, cutoff: float, consistency: float) -> tuple:
    """Centre and covariance (cx, cy, sxx, sxy, syy) of finite points (n >= 3): median and MAD,
    then hard-rejection steps; see `robust_scatter`."""
    n = x.size
    cx = np.median(x)
    cy = np.median(y)
    sx = np.median(np.abs(x - cx)) * _MAD_TO_SIGMA
    sy = np.median(np.abs(y - cy)) * _MAD_TO_SIGMA
    floor = MIN_SCATTER_M * MIN_SCATTER_M
    sxx = sx * sx + floor
    syy = sy * sy + floor
    sxy = 0.0
    for _ in range(_REJECTION_STEPS):
        determinant = sxx * syy - sxy * sxy
        a = syy / determinant
        b = -sxy / determinant
        c = sxx / determinant
        count = 0
        mx = 0.0
        my = 0.0
        for i in range(n):
            dx = x[i] - cx
            dy = y[i] - cy
            if a * dx * dx + 2.0 * b * dx * dy + c * dy * dy <= cutoff:
                count += 1
                mx += x[i]
                my += y[i]
        if count < 3:
            break
        mx /= count
        my /= count
        qxx = 0.0
        qxy = 0.0
        qyy = 0.0
        for i in range(n):
            dx = x[i] - cx
            dy = y[i] - cy
            if a * dx * dx + 2.0 * b * dx * dy + c * dy * dy <= cutoff:
                ex = x[i] - mx
                ey = y[i] - my
                qxx += ex * ex
                qxy += ex * ey
                qyy += ey * ey
        scale = consistency / (count - 1)
        cx = mx
        cy = my
        sxx = qxx * scale + floor
        sxy = qxy * scale
        syy = qyy * scale + floor
    return cx, cy, sxx, sxy, syy


def robust_scatter(points_xy: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Robust centre and covariance of a 2-D cloud, for the kernel's shape and size.

    Start: the coordinate-wise median and the scaled MAD per axis (of at most 1000 points, an
    even stride through the cloud). Then, twice, the mean and covariance of the points within
    the 97.5 % chi-square Mahalanobis distance, scaled by q / F_chi2_4(c_q) to be consistent at
    the normal (Croux & Haesbroeck 1999). A floor of `MIN_SCATTER_M` squared is added to the
    diagonal.

    Parameters
    ----------
    points_xy : array_like, shape (n, 2)
        Finite points, m (with fewer than 3 the centre is their median, or 0 for none, and the
        covariance the floor).

    Returns
    -------
    centre : numpy.ndarray, shape (2,)
        m.
    cov : numpy.ndarray, shape (2, 2)
        m^2, positive definite.
    """
    points = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    if points.shape[0] > _SCATTER_SAMPLE:
        points = points[:: -(-points.shape[0] // _SCATTER_SAMPLE)]
    floor = MIN_SCATTER_M**2 * np.eye(2)
    if points.shape[0] == 0:
        return np.zeros(2), floor
    if points.shape[0] < 3:
        return np.median(points, axis=0), floor
    cx, cy, sxx, sxy, syy = _rejection_scatter(
        np.ascontiguousarray(points[:, 0]),
        np.ascontiguousarray(points[:, 1]),
        _REJECTION_CUTOFF,
        _REJECTION_CONSISTENCY,
    )
    return np.array([cx, cy]), np.array([[sxx, sxy], [sxy, syy]])


@njit(cache=True, nogil=True)
def _sample_scatter(x: np.ndarray, y: np.ndarray) -> tuple:
    """`robust_scatter`'s covariance (sxx, sxy, syy) of finite points, compiled."""
    n = x.size
    floor = MIN_SCATTER_M * MIN_SCATTER_M
    if n < 3:
        return floor, 0.0, floor
    step = -(-n // _SCATTER_SAMPLE) if n > _SCATTER_SAMPLE else 1
    _, _, sxx, sxy, syy = _rejection_scatter(
        np.ascontiguousarray(x[::step]),
        np.ascontiguousarray(y[::step]),
        _REJECTION_CUTOFF,
        _REJECTION_CONSISTENCY,
    )
    return sxx, sxy, syy


@njit(cache=True, nogil=True)
def _class_scatters(
    x: np.ndarray, y: np.ndarray, class_first: np.ndarray, min_members: int
) -> np.ndarray:
    classes = class_first.size - 1
    out = np.empty((classes, 2, 2))
    pooled = False
    pxx = pxy = pyy = 0.0
    for k in range(classes):
        first = class_first[k]
        last = class_first[k + 1]
        if last - first >= min_members:
            sxx, sxy, syy = _sample_scatter(x[first:last], y[first:last])
        else:
            if not pooled:
                pxx, pxy, pyy = _sample_scatter(x, y)
                pooled = True
            sxx, sxy, syy = pxx, pxy, pyy
        out[k, 0, 0] = sxx
        out[k, 0, 1] = sxy
        out[k, 1, 0] = sxy
        out[k, 1, 1] = syy
    return out


def class_scatters(
    points_by_class: ArrayLike, class_first: ArrayLike, min_members: int
) -> FloatArray:
    """`robust_scatter`'s covariance of each class of points grouped by class (class k being
    rows class_first[k] to class_first[k + 1]), or of all the points for a class with fewer
    than ``min_members`` (at least 3); shape (K, 2, 2), m^2. One compiled call for all classes.
    """
    points = np.asarray(points_by_class, dtype=np.float64).reshape(-1, 2)
    return np.asarray(
        _class_scatters(
            np.ascontiguousarray(points[:, 0]),
            np.ascontiguousarray(points[:, 1]),
            np.asarray(class_first, dtype=np.int64),
            max(int(min_members), 3),
        )
    )
