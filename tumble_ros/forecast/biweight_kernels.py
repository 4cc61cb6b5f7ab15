"""The casualty expectation's smoothing kernels and their exact mass inside polygons.

rho at an impact is smoothed with the impact cloud's own scatter: each landed member stands for
a biweight (quartic) kernel K(z) = 3/pi (1 - |z|^2)^2, |z| < 1, in the coordinates z = L^-1 (x -
x_m) / h that whiten its class's cloud (L L^T its robust covariance,
`tumble_ros.forecast.robust_scatter.robust_scatter`) and scale it by the bandwidth
h = 2.78 n^(-1/6): Scott's rule for n points in 2-D, carried from the Gaussian kernel to the
biweight by the ratio of their canonical bandwidths (R(K) / mu2(K)^2)^(1/6). The population a
member meets is then the kernel-weighted mean density, sum over polygons of D_j x (the kernel's
mass inside polygon j), so that a small populated polygon inside the spread gets the share of the
cloud around it, converging as the ensemble grows, and a polygon beyond every member's kernel
gets exactly nothing: the biweight has compact support. The biweight rather than the
Epanechnikov kernel because it falls to zero smoothly at its rim, so the estimate does not jump
when a member's kernel crosses a polygon's edge. The kernel mass inside a polygon is exact:
by the divergence theorem it is the polygon's winding number about the member plus, for each
edge within the kernel's support, a closed-form integral along the edge (`kernel_sums`,
compiled). A class with fewer than `MIN_CLASS_MEMBERS` landed members takes the scatter of all
landed members. No ROS imports.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numba import njit
from numpy.typing import ArrayLike, NDArray

from tumble_ros.forecast.area_features import first_edges, ring_edges
from tumble_ros.forecast.planar_state import FloatArray
from tumble_ros.forecast.robust_scatter import class_scatters

#: A class with fewer landed members than this takes the pooled scatter of all landed members.
MIN_CLASS_MEMBERS = 20

# `kernel_sums`'s threads: at most the processors this process may use, and at most 4; one
# below this much work (members in reach times edges, about 4 ns each), where handing a lane
# to a helper thread (some 50 us) would cost more than it saves.
_MAX_THREADS = max(1, min(4, len(os.sched_getaffinity(0))))
_THREADED_COST = 1e5
#: The threads `tumble_ros.forecast.risk` asks `kernel_sums` for.
KERNEL_THREADS = _MAX_THREADS
_HELPERS: tuple[int, ThreadPoolExecutor] | None = None

# Canonical bandwidths delta = (R(K) / mu2(K)^2)^(1/6) of the 2-D Gaussian (R = 1/(4 pi),
# mu2 = 1) and of the biweight of unit radius (R = 9/(5 pi), mu2 = 1/8); their ratio carries
# Scott's factor n^(-1/6) from the one to the other.
_BIWEIGHT_SCOTT_FACTOR = ((9.0 / (5.0 * math.pi)) * 64.0) ** (1.0 / 6.0) / (
    (1.0 / (4.0 * math.pi)) ** (1.0 / 6.0)
)


@njit(cache=True, nogil=True)
def _edge_term(
    ax: float, ay: float, dx: float, dy: float, inverse_length: float, length: float
) -> float:
    """The edge's share of the biweight's mass in a polygon, beyond the winding number.

    Unit kernel at the origin; the edge runs from A along d (length |d|) with the polygon on its
    left. Divergence theorem with F(y) = y Phi(|y|) / |y|^2, Phi(r) = (1 - (1 - r^2)^3) / (2 pi)
    inside the unit disk and 1 / (2 pi) outside: div F = K. Outside the disk F is the field of a
    unit point source, whose flux through the edges adds up to the winding number; inside it the
    difference is -(p / 2 pi) * integral of (1 - r^2)^3 / r^2 along the edge's chord, with p the
    origin's signed distance to the edge's line (r^2 = p^2 + tau^2, tau along the edge), which is
    -(1 / 2 pi) [sign(p) atan(tau / |p|) + p (-(3 - 3 p^2 + p^4) tau + (1 - 2 p^2 / 3) tau^3
    - tau^5 / 5)] between the chord's ends.
    """
    p = (ax * dy - ay * dx) * inverse_length  # A . outward normal (dy, -dx) / |d|
    if p >= 1.0 or p <= -1.0:
        return 0.0
    lo = (ax * dx + ay * dy) * inverse_length
    hi = lo + length
    half_chord = math.sqrt(1.0 - p * p)
    lo = max(lo, -half_chord)
    hi = min(hi, half_chord)
    if lo >= hi:
        return 0.0
    p2 = p * p
    # atan(hi / |p|) - atan(lo / |p|) in one call: the difference lies in (0, pi)
    angle = math.atan2((hi - lo) * abs(p), p2 + hi * lo)
    if p < 0.0:
        angle = -angle
    a1 = 3.0 - 3.0 * p2 + p2 * p2
    a3 = 1.0 - 2.0 * p2 / 3.0
    hi2 = hi * hi
    lo2 = lo * lo
    polynomial = hi * (-a1 + hi2 * (a3 - 0.2 * hi2)) - lo * (-a1 + lo2 * (a3 - 0.2 * lo2))
    return -(angle + p * polynomial) / (2.0 * math.pi)


@njit(cache=True, nogil=True)
def _class_windows(
    x: np.ndarray, class_first: np.ndarray, reach: np.ndarray, area_bounds: np.ndarray
) -> np.ndarray:
    """Per class k and area j, the members [first, last) of class k (sorted by x) within the
    kernel's reach of the area's bounding box along x, shape (K, J, 2)."""
    classes = class_first.size - 1
    areas = area_bounds.shape[0]
    window = np.empty((classes, areas, 2), dtype=np.int64)
    for k in range(classes):
        members = x[class_first[k] : class_first[k + 1]]
        for j in range(areas):
            window[k, j, 0] = class_first[k] + np.searchsorted(
                members, area_bounds[j, 0] - reach[k, 0]
            )
            window[k, j, 1] = class_first[k] + np.searchsorted(
                members, area_bounds[j, 2] + reach[k, 0]
            )
    return window


@njit(cache=True, nogil=True)
def _lanes(cost: np.ndarray, lanes: int) -> tuple[np.ndarray, np.ndarray]:
    """The areas dealt to ``lanes`` threads, the costliest first, each to the least loaded lane
    (longest processing time first). Returns the areas lane by lane and each lane's first."""
    order = np.argsort(-cost)
    load = np.zeros(lanes)
    lane_of = np.empty(cost.size, dtype=np.int64)
    for i in range(order.size):
        lane = np.argmin(load)
        lane_of[order[i]] = lane
        load[lane] += cost[order[i]]
    by_lane = np.argsort(lane_of, kind="mergesort")
    lane_first = np.searchsorted(lane_of[by_lane], np.arange(lanes + 1))
    return by_lane, lane_first


@njit(cache=True, nogil=True)
def _area_sum(
    j: int,
    x: np.ndarray,
    y: np.ndarray,
    weight: np.ndarray,
    window: np.ndarray,
    whitening: np.ndarray,
    reach: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    area_first_edge: np.ndarray,
    area_bounds: np.ndarray,
) -> float:
    """`kernel_sums` of one area, class by class."""
    e0 = area_first_edge[j]
    edges = area_first_edge[j + 1] - e0
    dwx = np.empty(edges)
    dwy = np.empty(edges)
    inverse_length = np.empty(edges)
    length = np.empty(edges)
    y_low = area_bounds[j, 1]
    y_high = area_bounds[j, 3]
    result = 0.0
    for k in range(window.shape[0]):
        first = window[k, j, 0]
        last = window[k, j, 1]
        if first >= last:
            continue
        w00 = whitening[k, 0]
        w01 = whitening[k, 1]
        w10 = whitening[k, 2]
        w11 = whitening[k, 3]
        rx = reach[k, 0]
        ry = reach[k, 1]
        for i in range(edges):  # the area's edges in this class's kernel coordinates
            ex = edge_end[e0 + i, 0] - edge_start[e0 + i, 0]
            ey = edge_end[e0 + i, 1] - edge_start[e0 + i, 1]
            dwx[i] = w00 * ex + w01 * ey
            dwy[i] = w10 * ex + w11 * ey
            length[i] = math.sqrt(dwx[i] * dwx[i] + dwy[i] * dwy[i])
            inverse_length[i] = 1.0 / length[i] if length[i] > 0.0 else 0.0
        total = 0.0
        for m in range(first, last):
            xm = x[m]
            ym = y[m]
            if weight[m] == 0.0 or ym + ry <= y_low or ym - ry >= y_high:
                continue
            inside = False
            mass = 0.0
            for i in range(edges):
                ax = edge_start[e0 + i, 0] - xm
                ay = edge_start[e0 + i, 1] - ym
                bx = edge_end[e0 + i, 0] - xm
                by = edge_end[e0 + i, 1] - ym
                if (ay > 0.0) != (by > 0.0) and 0.0 < ax - ay * (bx - ax) / (by - ay):
                    inside = not inside  # even-odd rule, ray towards +x
                if (
                    (ax >= rx and bx >= rx)
                    or (ax <= -rx and bx <= -rx)
                    or (ay >= ry and by >= ry)
                    or (ay <= -ry and by <= -ry)
                    or length[i] == 0.0
                ):
                    continue  # the edge's box misses the kernel's: no share
                mass += _edge_term(
                    w00 * ax + w01 * ay,
                    w10 * ax + w11 * ay,
                    dwx[i],
                    dwy[i],
                    inverse_length[i],
                    length[i],
                )
            if inside:
                mass += 1.0
            total += weight[m] * mass
        result += total
    return result


@njit(cache=True, nogil=True)
def _lane_sums(
    lane: int,
    by_lane: np.ndarray,
    lane_first: np.ndarray,
    sums: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    weight: np.ndarray,
    window: np.ndarray,
    whitening: np.ndarray,
    reach: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    area_first_edge: np.ndarray,
    area_bounds: np.ndarray,
) -> None:
    for i in range(lane_first[lane], lane_first[lane + 1]):
        j = by_lane[i]
        sums[j] = _area_sum(
            j,
            x,
            y,
            weight,
            window,
            whitening,
            reach,
            edge_start,
            edge_end,
            area_first_edge,
            area_bounds,
        )


def _helpers() -> ThreadPoolExecutor:
    """The threads that take the lanes beyond the first (made anew in a forked child, which
    has none of its parent's threads)."""
    global _HELPERS
    if _HELPERS is None or _HELPERS[0] != os.getpid():
        _HELPERS = (
            os.getpid(),
            ThreadPoolExecutor(max_workers=_MAX_THREADS - 1, thread_name_prefix="kernel_sums"),
        )
    return _HELPERS[1]


def kernel_sums(
    x: np.ndarray,
    y: np.ndarray,
    weight: np.ndarray,
    class_first: np.ndarray,
    whitening: np.ndarray,
    reach: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    area_first_edge: np.ndarray,
    area_bounds: np.ndarray,
    threads: int = 1,
) -> FloatArray:
    """Per area, the sum over members of weight x (the member's kernel mass inside the area).

    Members (all landed) are grouped by class (class k holds members class_first[k] to
    class_first[k + 1]) and sorted by x within a class: each area looks only at the members of a
    class within that class's kernel reach of its bounding box along x. ``whitening`` (K, 4) maps
    plane offsets to kernel coordinates, ``reach`` (K, 2) is the kernel's half-widths along x
    and y, m. With ``threads`` > 1 (at most `_MAX_THREADS`) and enough work the areas are
    shared among that many threads (`_lanes`, by their members in reach times their edges):
    the caller's and helpers, running the compiled sums without the GIL. Each area's sum is
    taken by one thread in a fixed order (class by class, member by member), so the sums do not
    depend on the number of threads.
    """
    areas = area_bounds.shape[0]
    sums = np.zeros(areas)
    if areas == 0:
        return sums
    window = _class_windows(x, class_first, reach, area_bounds)
    cost = (window[:, :, 1] - window[:, :, 0]).sum(axis=0) * (np.diff(area_first_edge) + 4.0)
    lanes = max(1, min(int(threads), areas, _MAX_THREADS))
    if float(cost.sum()) < _THREADED_COST:
        lanes = 1
    by_lane, lane_first = _lanes(cost, lanes)
    arguments = (
        by_lane,
        lane_first,
        sums,
        x,
        y,
        weight,
        window,
        whitening,
        reach,
        edge_start,
        edge_end,
        area_first_edge,
        area_bounds,
    )
    if lanes == 1:
        _lane_sums(0, *arguments)
        return sums
    # the compiled lanes release the GIL: the caller's thread takes the first, helpers the rest
    pending = [_helpers().submit(_lane_sums, lane, *arguments) for lane in range(1, lanes)]
    _lane_sums(0, *arguments)
    for lane in pending:
        lane.result()
    return sums


def edge_arrays(areas_xy: np.ndarray) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    start, end, area_index = ring_edges(areas_xy)
    return (
        np.ascontiguousarray(start),
        np.ascontiguousarray(end),
        first_edges(area_index, areas_xy.size),
    )


def kernel_mass(
    area_xy: Any, centre_xy: ArrayLike, covariance_m2: ArrayLike, bandwidth: float
) -> float:
    """Mass of one biweight kernel inside an area (both in one plane, m).

    The kernel is centred at ``centre_xy`` with support {x : (x - c)^T C^-1 (x - c) < h^2},
    C = ``covariance_m2`` and h = ``bandwidth``; the area must be oriented (exteriors
    counter-clockwise). The same computation as `expected_casualties_in_plane`'s, for one member.
    """
    centre = np.asarray(centre_xy, dtype=np.float64).reshape(2)
    kernels = SmoothingKernels(
        np.asarray(covariance_m2, dtype=np.float64).reshape(1, 2, 2), np.array([float(bandwidth)])
    )
    areas = np.array([area_xy], dtype=object)
    start, end, first_edge = edge_arrays(areas)
    return float(
        kernel_sums(
            centre[:1].copy(),
            centre[1:].copy(),
            np.ones(1),
            np.array([0, 1]),
            kernels.whitening,
            kernels.support_axes_m,
            start,
            end,
            first_edge,
            np.ascontiguousarray(shapely.bounds(areas)),
        )[0]
    )


@dataclass(frozen=True)
class SmoothingKernels:
    """The biweight kernel of each class: whitening and bandwidth (see the module docstring).

    Attributes
    ----------
    covariance_m2 : numpy.ndarray, shape (K, 2, 2)
        Robust covariance of each class's landed members (or of all, see `MIN_CLASS_MEMBERS`).
    bandwidth : numpy.ndarray, shape (K,)
        h, in units of the whitened scatter.
    """

    covariance_m2: FloatArray
    bandwidth: FloatArray

    @property
    def support_axes_m(self) -> FloatArray:
        """Half-widths of each class's kernel support along x and y, m, shape (K, 2)."""
        return (
            np.sqrt(np.stack([self.covariance_m2[:, 0, 0], self.covariance_m2[:, 1, 1]], 1))
            * (self.bandwidth[:, None])
        )

    @property
    def whitening(self) -> FloatArray:
        """Each class's map from plane offsets to kernel coordinates, flattened (K, 4)."""
        # L = [[a, 0], [b, c]] (Cholesky), L^-1 = [[1/a, 0], [-b / (a c), 1/c]]
        cov = self.covariance_m2
        with np.errstate(invalid="ignore", divide="ignore"):
            a = np.sqrt(cov[:, 0, 0])
            b = cov[:, 1, 0] / a
            c = np.sqrt(cov[:, 1, 1] - b * b)
            out = np.column_stack([1.0 / a, np.zeros_like(a), -b / (a * c), 1.0 / c])
        if not (np.all(np.isfinite(out)) and np.all(a > 0.0) and np.all(c > 0.0)):
            np.linalg.cholesky(cov)  # raises LinAlgError: not positive definite
            raise np.linalg.LinAlgError("covariance not positive definite")
        return np.asarray(out / self.bandwidth[:, None])


@njit(cache=True, nogil=True)
def _stable_by_class(
    order: np.ndarray, piece_class: np.ndarray, class_count: int, keep: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The members of ``order`` that ``keep`` says, regrouped by class in their order within a
    class (a counting sort), and where each class starts, shape (K + 1,)."""
    class_first = np.zeros(class_count + 1, dtype=np.int64)
    for i in range(piece_class.size):
        if keep[i]:
            class_first[piece_class[i] + 1] += 1
    for k in range(class_count):
        class_first[k + 1] += class_first[k]
    fill = class_first[:-1].copy()
    grouped = np.empty(class_first[-1], dtype=np.int64)
    for i in range(order.size):
        member = order[i]
        if keep[member]:
            k = piece_class[member]
            grouped[fill[k]] = member
            fill[k] += 1
    return grouped, class_first


def class_groups(
    piece_class: ArrayLike, x: ArrayLike, class_count: int, keep: ArrayLike | None = None
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Members grouped by class: the order by class (stable: file order within a class), the
    order by class then x (`kernel_sums`'s), and where each class starts in both, shape (K + 1,);
    only the members ``keep`` says (default: all).
    """
    classes = np.ascontiguousarray(piece_class, dtype=np.int64)
    kept = (
        np.ones(classes.size, dtype=np.bool_)
        if keep is None
        else np.ascontiguousarray(keep, dtype=np.bool_)
    )
    by_class, class_first = _stable_by_class(
        np.arange(classes.size, dtype=np.int64), classes, class_count, kept
    )
    by_class_x, _ = _stable_by_class(
        np.argsort(np.asarray(x, dtype=np.float64)).astype(np.int64), classes, class_count, kept
    )
    return by_class, by_class_x, class_first


def grouped_kernels(points_by_class: FloatArray, class_first: ArrayLike) -> SmoothingKernels:
    """`smoothing_kernels` of landed points already grouped by class (file order within a
    class), class k being rows class_first[k] to class_first[k + 1]."""
    first = np.asarray(class_first, dtype=np.int64)
    # a class with too few members takes the scatter of an even stride through all of them,
    # which samples every class
    covariance = class_scatters(points_by_class, first, MIN_CLASS_MEMBERS)
    bandwidth = _BIWEIGHT_SCOTT_FACTOR * np.maximum(np.diff(first), 1) ** (-1.0 / 6.0)
    return SmoothingKernels(covariance, bandwidth)


def smoothing_kernels(
    impacts_xy: ArrayLike, piece_class: ArrayLike, class_count: int
) -> SmoothingKernels:
    """Each class's kernel from the landed members' scatter (module docstring).

    Parameters
    ----------
    impacts_xy : array_like, shape (N, 2)
        Impact points in a plane, m; NaN rows did not land.
    piece_class : array_like, shape (N,)
        Each member's class index.
    class_count : int
        Number of classes.
    """
    points = np.asarray(impacts_xy, dtype=np.float64).reshape(-1, 2)
    classes = np.asarray(piece_class, dtype=np.int64)
    landed = np.isfinite(points[:, 0]) & np.isfinite(points[:, 1])
    by_class, class_first = _stable_by_class(
        np.arange(classes.size, dtype=np.int64), np.ascontiguousarray(classes), class_count, landed
    )
    return grouped_kernels(points[by_class], class_first)
