"""Per-state (containment, confidence) footprints and their rolling union
(tumble_ros.forecast.footprint); the coverage itself is tested in test_footprint_coverage.py."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import shapely
from scipy import stats
from shapely.geometry import MultiPolygon, Point, Polygon, box

from tumble_ros.forecast.footprint import (
    MIN_RADIUS_M,
    RollingFootprint,
    calibration_members_needed,
    containment_polygon,
    members_needed,
    rank_confidence,
    robust_location_scatter,
    threshold_rank,
)

Cloud = Callable[[np.random.Generator, int], np.ndarray]


def gaussian_cloud(rng: np.random.Generator, n: int) -> np.ndarray:
    """Impacts elongated along a track 30 deg north of east: 300 m along, 80 m across (1 sigma)."""
    along_across = rng.normal(size=(n, 2)) * [300.0, 80.0]
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    return along_across @ np.array([[c, s], [-s, c]]) + [12_000.0, -3_000.0]


def bimodal_cloud(rng: np.random.Generator, n: int) -> np.ndarray:
    """Two fall modes: 78 % in a main cluster, 22 % in a tighter one 1.5 km further downrange."""
    main = int(0.78 * n)
    first = rng.normal(size=(main, 2)) * [300.0, 80.0]
    second = rng.normal(size=(n - main, 2)) * [150.0, 60.0] + [1_500.0, 200.0]
    return np.vstack([first, second])


def skewed_cloud(rng: np.random.Generator, n: int) -> np.ndarray:
    """A log-normal downrange spread (log sigma 0.4, a long tail downrange), normal across."""
    return np.column_stack([500.0 * rng.lognormal(0.0, 0.4, n), 100.0 * rng.normal(size=n)])


CLOUDS = {"gaussian": gaussian_cloud, "bimodal": bimodal_cloud, "skewed": skewed_cloud}


def held(polygon: Polygon, points: np.ndarray) -> int:
    """Points the polygon covers (its boundary counts as inside)."""
    return int(np.count_nonzero(shapely.covers(polygon, shapely.points(points[:, :2]))))


def calibration(points: np.ndarray) -> np.ndarray:
    """The calibration rows: the odd ones (the even ones train the score)."""
    return points[1::2]


@pytest.mark.parametrize("cloud", CLOUDS.values(), ids=CLOUDS.keys())
@pytest.mark.parametrize("containment", [0.9, 0.997])
@pytest.mark.parametrize("hull", ["convex", "concave"])
def test_polygon_holds_the_calibration_rows_of_its_rank(
    cloud: Cloud, containment: float, hull: str
) -> None:
    # Exact: the region is {score <= the k-th lowest calibration score}, so it holds at least k
    # of the calibration rows, and the hull holds the region; no tolerance.
    points = cloud(np.random.default_rng(11), 2000)
    result = containment_polygon(points, containment, hull=hull)  # type: ignore[arg-type]
    assert isinstance(result.polygon, Polygon) and result.polygon.is_valid
    assert (result.members_total, result.members_not_landed) == (2000, 0)
    assert (result.training_count, result.calibration_count) == (1000, 1000)
    assert result.threshold_rank == threshold_rank(1000, containment, 0.95)
    assert held(result.polygon, calibration(points)) >= result.threshold_rank
    assert result.area_m2 == pytest.approx(result.polygon.area)
    assert result.confidence_achieved >= 0.95 and result.warnings == ()


def test_the_rank_is_the_smallest_that_gives_the_confidence() -> None:
    # Closed forms: the region of rank k holds at least p with probability
    # P(Binomial(n2, p) <= k - 1); rank n2 gives 1 - p**n2 (Wilks). The code's binomial is
    # scipy.special.bdtr, the reference scipy.stats.binom (another incomplete beta function):
    # 1e-10 covers the two's round-off at 40000 rows.
    cases = [(1000, 0.997, 0.95), (500, 0.9, 0.95), (5000, 0.997, 0.95), (40, 0.5, 0.9)]
    cases += [
        (n2, p, c)
        for n2 in (7, 998, 1997, 20000, 40000)
        for p in (0.9, 0.997)
        for c in (0.6, 0.95, 0.99)
    ]
    for n2, p, c in cases:
        k = threshold_rank(n2, p, c)
        assert rank_confidence(n2, k, p) == pytest.approx(stats.binom.cdf(k - 1, n2, p), abs=1e-10)
        if k < n2 or rank_confidence(n2, k, p) >= c:
            assert rank_confidence(n2, k, p) >= c > rank_confidence(n2, k - 1, p)
        else:  # too few rows for the claim: all kept
            assert k == n2 and stats.binom.cdf(n2 - 1, n2, p) < c
    assert rank_confidence(1000, 1000, 0.997) == pytest.approx(1.0 - 0.997**1000, abs=1e-12)
    # Too few rows: every one kept, and what that claims.
    assert threshold_rank(500, 0.997, 0.95) == 500
    assert rank_confidence(500, 500, 0.997) == pytest.approx(1.0 - 0.997**500, abs=1e-12)
    # Containment 1: no finite ensemble has any confidence.
    assert threshold_rank(300, 1.0, 0.95) == 300 and rank_confidence(300, 300, 1.0) == 0.0
    assert threshold_rank(0, 0.9, 0.95) == 0 and rank_confidence(0, 0, 0.9) == 0.0


def test_members_needed_follow_the_small_sample_rule() -> None:
    # n2 >= ln(1 - c) / ln(p): 997.09 for (0.997, 0.95), so 998 rows kept all, twice for the split.
    assert calibration_members_needed(0.997, 0.95) == 998
    assert members_needed(0.997, 0.95) == 1996
    assert calibration_members_needed(0.9, 0.9) == math.ceil(math.log(0.1) / math.log(0.9))
    for p, c in [(0.997, 0.95), (0.99, 0.99), (0.9, 0.5)]:
        n2 = calibration_members_needed(p, c)
        assert 1.0 - p**n2 >= c > 1.0 - p ** (n2 - 1)
    with pytest.raises(ValueError):
        calibration_members_needed(1.0, 0.95)


def test_a_small_ensemble_says_what_it_can_claim() -> None:
    # 256 rows: 128 calibrate, all kept; 1 - 0.997**128 = 0.319 (1e-12: round-off).
    points = gaussian_cloud(np.random.default_rng(3), 256)
    result = containment_polygon(points)
    assert result.threshold_rank == 128
    assert result.confidence_achieved == pytest.approx(1.0 - 0.997**128, abs=1e-12)
    (warning,) = result.warnings
    assert "256 members" in warning and "0.319" in warning and "1996" in warning
    assert held(result.polygon, calibration(points)) == 128  # type: ignore[arg-type]


CONTAINMENTS = [0.5, 0.8, 0.9, 0.95, 0.99, 0.997, 0.999, 1.0]


@pytest.mark.parametrize("cloud", CLOUDS.values(), ids=CLOUDS.keys())
def test_a_higher_containment_never_gives_a_smaller_polygon(cloud: Cloud) -> None:
    # Same split, same score, a threshold rank that never falls: the regions nest, and so do
    # their convex hulls. 1e-6 m: the hull's vertices are the same floats, the predicate exact
    # up to GEOS's round-off.
    points = cloud(np.random.default_rng(21), 3000)
    results = [containment_polygon(points, p) for p in CONTAINMENTS]
    ranks = [r.threshold_rank for r in results]
    assert ranks == sorted(ranks)
    for smaller, larger in itertools.pairwise(results):
        assert larger.polygon is not None and smaller.polygon is not None
        assert larger.polygon.buffer(1e-6).covers(smaller.polygon)
        assert larger.area_m2 >= smaller.area_m2
    # The concave hull is not monotone in its points, but it holds its region, which is.
    concave = [containment_polygon(points, p, hull="concave") for p in CONTAINMENTS]
    assert [r.threshold_rank for r in concave] == ranks
    for result in concave:
        assert result.polygon is not None and result.polygon.is_valid
        assert held(result.polygon, calibration(points)) >= result.threshold_rank


@pytest.mark.parametrize("hull", ["convex", "concave"])
def test_containment_one_holds_every_landed_member(hull: str) -> None:
    points = gaussian_cloud(np.random.default_rng(2), 1000)
    points[::97] = np.nan
    result = containment_polygon(points, 1.0, hull=hull)  # type: ignore[arg-type]
    assert result.polygon is not None and result.polygon.is_valid
    landed = points[np.all(np.isfinite(points), axis=1)]
    assert held(result.polygon, landed) == landed.shape[0]  # training and calibration
    assert result.confidence_achieved == 0.0
    assert any("containment 1" in warning for warning in result.warnings)
    if hull == "convex":
        # At least the hull of every landed point (it is united with the region).
        assert result.polygon.covers(shapely.convex_hull(shapely.multipoints(landed)))


def mean_area(cloud: Cloud, n: int, draws: int, **options: Any) -> float:
    """Mean footprint area over draws with seeds 0 .. draws - 1, m^2."""
    areas = [
        containment_polygon(cloud(np.random.default_rng(seed), n), **options).area_m2
        for seed in range(draws)
    ]
    return float(np.mean(areas))


@pytest.mark.slow
@pytest.mark.parametrize("cloud", CLOUDS.values(), ids=CLOUDS.keys())
def test_area_settles_from_10000_to_40000_points(cloud: Cloud) -> None:
    # 10 %: the bound the footprint is held to. Both sizes claim (0.997, 0.95); the smaller is
    # more cautious by the claim itself (its rank leaves out 8 of 5000 calibration rows, 0.16 %,
    # against 47 of 20000, 0.24 %), which alone is 5 % of a Gaussian's 99.7 % area. One draw
    # scatters by 2-3 % (1 sigma), the mean of 6 by about 1 %. Measured: -3.5 % (Gaussian),
    # -3.3 % (bimodal), -7.3 % (skewed: its long tail pays the most for the caution, as the
    # 0.16 % level lies further out in it).
    small = mean_area(cloud, 10_000, draws=6)
    large = mean_area(cloud, 40_000, draws=6)
    assert abs(large / small - 1.0) < 0.10


def test_margin_adds_the_buffer_area() -> None:
    # Steiner: buffering a convex polygon by m adds perimeter * m + pi m^2. shapely draws the
    # arcs with 8 segments per quarter, short of the circle by 0.64 % of pi m^2; 1 % of the added
    # area covers that.
    points = gaussian_cloud(np.random.default_rng(5), 3000)
    bare = containment_polygon(points)
    margin = 250.0
    grown = containment_polygon(points, margin_m=margin)
    assert bare.polygon is not None and grown.polygon is not None
    expected = bare.polygon.length * margin + math.pi * margin**2
    assert grown.area_m2 - bare.area_m2 == pytest.approx(expected, rel=0.01)
    assert grown.polygon.covers(bare.polygon)
    # 1e-6 m: the buffer of the same polygon, only round-off apart.
    assert shapely.hausdorff_distance(grown.polygon.exterior, bare.polygon.exterior) == (
        pytest.approx(margin, abs=1e-6)
    )


@pytest.mark.parametrize("cloud", CLOUDS.values(), ids=CLOUDS.keys())
@pytest.mark.parametrize("ratio", [0.1, 0.3, 1.0])
def test_concave_hull_is_never_larger_than_the_convex_one(cloud: Cloud, ratio: float) -> None:
    # Exact up to round-off (1e-9 relative): the concave hull and the region it is united with
    # both lie in the region's convex hull.
    points = cloud(np.random.default_rng(8), 3000)
    convex = containment_polygon(points)
    concave = containment_polygon(points, hull="concave", concave_ratio=ratio)
    assert concave.polygon is not None and concave.polygon.is_valid
    assert concave.area_m2 <= convex.area_m2 * (1.0 + 1e-9)
    assert held(concave.polygon, calibration(points)) >= concave.threshold_rank


def test_concave_hull_follows_a_gap_between_two_clusters() -> None:
    # Two far-apart clusters: the convex hull spans the empty strip between them, a concave
    # hull with a low ratio does not (it is at most 60 % of the convex area here).
    rng = np.random.default_rng(4)
    points = np.vstack(
        [rng.normal(size=(1500, 2)) * 100.0, rng.normal(size=(1500, 2)) * 100.0 + [0.0, 3000.0]]
    )
    convex = containment_polygon(points)
    concave = containment_polygon(points, hull="concave", concave_ratio=0.05)
    assert concave.area_m2 < 0.6 * convex.area_m2


def test_no_points_give_no_polygon() -> None:
    for empty in (np.empty((0, 2)), np.empty(0), np.full((4, 2), np.nan)):
        result = containment_polygon(empty)
        assert result.polygon is None
        assert (result.area_m2, result.confidence_achieved, result.threshold_rank) == (0.0, 0.0, 0)
    nothing_landed = containment_polygon(np.full((4, 2), np.nan))
    assert (nothing_landed.members_total, nothing_landed.members_not_landed) == (4, 4)


@pytest.mark.parametrize("margin", [0.0, 5.0])
def test_one_point_gives_a_small_disc(margin: float) -> None:
    # The buffer's 32-gon is 0.64 % short of the circle's area: 1 % tolerance.
    radius = max(margin, MIN_RADIUS_M)
    for points in ([[100.0, 200.0]], np.repeat([[100.0, 200.0]], 50, axis=0)):
        result = containment_polygon(points, margin_m=margin)
        assert isinstance(result.polygon, Polygon) and result.polygon.is_valid
        assert result.area_m2 == pytest.approx(math.pi * radius**2, rel=0.01)
        assert result.polygon.covers(Point(100.0, 200.0))
        assert result.members_total == len(points)


def test_collinear_points_give_a_thin_ellipse_along_their_line() -> None:
    # Points on a 300 m segment: the training half has no 2-D scatter, so the score is the
    # distance in its scatter widened by MIN_RADIUS_M (1 m) across. Every calibration point lies
    # on the line, within 2 (whitened) of the mean: the ellipse is under 5 m wide (4 m, plus
    # the circumscribed polygon's 0.1 %) and holds them all (rank 20 of 20); it reaches to the
    # outermost one, a few m past the segment's ends (10 % bounds that).
    t = np.linspace(0.0, 1.0, 40)
    points = np.column_stack([50.0 + 180.0 * t, -20.0 + 240.0 * t])
    result = containment_polygon(points)
    assert isinstance(result.polygon, Polygon) and result.polygon.is_valid
    assert result.threshold_rank == 20
    assert held(result.polygon, calibration(points)) == 20
    rectangle = np.asarray(result.polygon.minimum_rotated_rectangle.exterior.coords)
    sides = np.hypot(*np.diff(rectangle[:3], axis=0).T)
    assert min(sides) < 5.0 and max(sides) < 330.0


def test_failed_members_are_counted_and_never_contained() -> None:
    points = gaussian_cloud(np.random.default_rng(6), 6000)
    with_failures = points.copy()
    with_failures[::10] = np.nan  # 600 rows, all even: training rows
    with_failures[5, 1] = np.inf  # one calibration row
    result = containment_polygon(with_failures)
    assert (result.members_total, result.members_not_landed) == (6000, 601)
    assert result.training_count == 3000 - 600 and result.calibration_count == 3000
    # A row that did not land is a calibration row the region misses (it scores +inf): the rank
    # of 3000 rows (2997) may miss 3, so one such row keeps the request.
    assert result.threshold_rank == threshold_rank(3000, 0.997, 0.95) == 2997
    assert result.confidence_achieved >= 0.95 and result.warnings == ()
    assert held(result.polygon, calibration(with_failures)) >= 2997  # type: ignore[arg-type]
    # More failures than the rank may miss: the rank stops at the last landed row, the
    # confidence falls to that rank's, and the warning says why.
    many = points.copy()
    many[1:200:2] = np.nan  # 100 calibration rows
    crippled = containment_polygon(many)
    assert crippled.threshold_rank == 2900
    assert crippled.confidence_achieved == pytest.approx(rank_confidence(3000, 2900, 0.997))
    assert crippled.confidence_achieved < 1e-6
    (warning,) = crippled.warnings
    assert "100 of the 6000 not landed" in warning


def test_three_column_points_use_east_and_north() -> None:
    points = gaussian_cloud(np.random.default_rng(1), 800)
    with_up = np.column_stack([points, np.full(800, 35.0)])
    flat = containment_polygon(points).polygon
    assert flat is not None
    assert flat.equals(containment_polygon(with_up).polygon)


def test_a_far_outlier_beyond_the_rank_does_not_widen_the_footprint() -> None:
    # 2 members 100 km away among 5002 (one training, one calibration row). The training one
    # lies outside the grid (which spans the nearest 99 %) and adds no density; the calibration
    # one has the highest score, and the rank (2498 of 2501) leaves it out. The rest is the
    # clean cloud's footprint but for one rank of the calibration rows in the tail: 5 % (3 %
    # measured).
    rng = np.random.default_rng(9)
    clean = gaussian_cloud(rng, 5000)
    outliers = rng.normal(size=(2, 2)) * 50.0 + [112_000.0, -3_000.0]
    clean_result = containment_polygon(clean)
    dirty_result = containment_polygon(np.vstack([outliers, clean]))
    assert dirty_result.polygon is not None
    assert held(dirty_result.polygon, outliers) == 0
    assert dirty_result.area_m2 == pytest.approx(clean_result.area_m2, rel=0.05)


def test_robust_centre_and_scatter_ignore_a_far_fifth() -> None:
    # 20 % of the points far away (the estimate breaks down at 50 %): the centre stays within
    # 0.05 sigma and the variances within 10 % of the clean ones' (sampling at n = 4000 is ~3 %).
    rng = np.random.default_rng(3)
    clean = rng.normal(size=(4000, 2)) * [300.0, 80.0]
    dirty = clean.copy()
    dirty[:800] = rng.normal(size=(800, 2)) * 30.0 + [20_000.0, 5_000.0]
    centre, cov = robust_location_scatter(dirty)
    assert np.all(np.abs(centre) < 0.05 * np.array([300.0, 80.0]) + 10.0)
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), [300.0, 80.0], rtol=0.10)


@pytest.mark.parametrize(
    "options",
    [
        {"containment": 0.0},
        {"containment": 1.5},
        {"containment": math.nan},
        {"confidence": 0.0},
        {"confidence": 1.0},
        {"confidence": math.nan},
        {"margin_m": -1.0},
        {"margin_m": math.inf},
        {"hull": "star"},
        {"concave_ratio": 1.5},
    ],
)
def test_bad_parameters_are_refused(options: dict) -> None:
    with pytest.raises(ValueError):
        containment_polygon(np.zeros((3, 2)) + np.eye(3, 2), **options)


def test_bad_shapes_are_refused() -> None:
    for shape in ((10, 4), (10,), (2, 5, 2)):
        with pytest.raises(ValueError, match="shape"):
            containment_polygon(np.ones(shape))


# ---------------------------------------------------------------- rolling footprint


def square(x: float, y: float, half: float = 50.0) -> Polygon:
    return box(x - half, y - half, x + half, y + half)


def test_union_covers_every_footprint_of_the_window() -> None:
    rolling = RollingFootprint(window_s=10.0)
    rng = np.random.default_rng(12)
    footprints = []
    for step in range(20):  # 2 Hz for 10 s: every state is in the window
        points = gaussian_cloud(rng, 1000) + [40.0 * step, 10.0 * step]
        footprint = containment_polygon(points, margin_m=20.0).polygon
        assert footprint is not None
        rolling.add(0.5 * step, footprint)
        footprints.append(footprint)
    union = rolling.union()
    assert union is not None and union.is_valid
    assert len(rolling) == 20
    # 1 micrometre: the overlay may move a crossing point by round-off.
    grown = union.buffer(1e-6)
    assert all(grown.covers(footprint) for footprint in footprints)


def test_old_states_are_forgotten() -> None:
    rolling = RollingFootprint(window_s=10.0)
    far_away = square(50_000.0, 50_000.0)
    rolling.add(0.0, far_away)
    for stamp in np.arange(1.0, 16.0):
        rolling.add(float(stamp), square(0.0, 10.0 * stamp))
    rolling.prune(15.0)
    union = rolling.union()
    assert union is not None
    assert not union.intersects(far_away)
    assert len(rolling) == 11  # stamps 5 .. 15 s: the window is closed at its old end


def test_prune_without_new_states_empties_the_window() -> None:
    rolling = RollingFootprint(window_s=2.0)
    rolling.add(100.0, square(0.0, 0.0))
    rolling.prune(101.0)
    assert len(rolling) == 1
    rolling.prune(102.5)
    assert len(rolling) == 0 and rolling.union() is None
    assert rolling.newest_stamp_s == 100.0


def test_out_of_order_stamps_take_their_place() -> None:
    rolling = RollingFootprint(window_s=5.0)
    rolling.add(10.0, square(0.0, 0.0))
    rolling.add(9.0, square(1000.0, 0.0))  # late but within the window: kept
    rolling.add(4.0, square(2000.0, 0.0))  # older than newest - window: dropped at once
    assert len(rolling) == 2
    union = rolling.union()
    assert union is not None
    assert union.covers(square(1000.0, 0.0)) and not union.intersects(square(2000.0, 0.0))
    rolling.add(14.5, square(0.0, 0.0))  # the late 9 s state now ages out before the 10 s one
    assert len(rolling) == 2


def test_a_repeated_stamp_replaces_its_state() -> None:
    rolling = RollingFootprint(window_s=5.0)
    rolling.add(1.0, square(0.0, 0.0))
    rolling.add(1.0, square(500.0, 0.0))
    assert len(rolling) == 1
    union = rolling.union()
    assert union is not None and union.equals(square(500.0, 0.0))


def test_window_change_at_run_time() -> None:
    rolling = RollingFootprint(window_s=10.0)
    for stamp in range(11):
        rolling.add(float(stamp), square(100.0 * stamp, 0.0))
    assert len(rolling) == 11
    rolling.window_s = 3.0  # shrinking drops at once what is now too old
    assert len(rolling) == 4 and rolling.window_s == 3.0
    rolling.window_s = 20.0  # growing keeps what comes next for longer
    for stamp in range(11, 25):
        rolling.add(float(stamp), square(100.0 * stamp, 0.0))
    assert len(rolling) == 18  # stamps 7 .. 24 s
    with pytest.raises(ValueError):
        rolling.window_s = 0.0


def test_memory_is_bounded() -> None:
    rolling = RollingFootprint(window_s=1e9, max_states=16)
    for stamp in range(100):
        rolling.add(float(stamp), square(0.0, 200.0 * stamp))
    assert len(rolling) == 16  # stamps 84 .. 99 s
    union = rolling.union()
    assert union is not None and not union.intersects(square(0.0, 200.0 * 83))


def test_disjoint_footprints_unite_into_a_multipolygon() -> None:
    rolling = RollingFootprint(window_s=10.0)
    rolling.add(0.0, square(0.0, 0.0))
    rolling.add(1.0, square(1000.0, 0.0))
    union = rolling.union()
    assert isinstance(union, MultiPolygon) and len(union.geoms) == 2
    assert union.area == pytest.approx(2 * 100.0**2)


def test_rolling_inputs_are_checked() -> None:
    rolling = RollingFootprint(window_s=10.0)
    rolling.add(0.0, None)  # a state without a footprint
    rolling.add(0.0, Polygon())
    assert len(rolling) == 0 and rolling.union() is None
    with pytest.raises(ValueError):
        rolling.add(math.nan, square(0.0, 0.0))
    with pytest.raises(TypeError):
        rolling.add(0.0, Point(0.0, 0.0))  # type: ignore[arg-type]
    for window in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError):
            RollingFootprint(window)


def test_the_clock_prunes_the_window_without_new_states() -> None:
    rolling = RollingFootprint(window_s=2.0)
    assert rolling.advance(100.0) is False
    rolling.add(100.0, square(0.0, 0.0))
    rolling.add(101.0, square(500.0, 0.0))
    assert rolling.advance(102.5) is False  # the 100 s state is now older than the window
    assert len(rolling) == 1 and rolling.clock_s == 102.5
    assert rolling.advance(103.5) is False
    assert len(rolling) == 0 and rolling.union() is None


def test_a_backward_jump_beyond_the_window_resets_the_union() -> None:
    rolling = RollingFootprint(window_s=5.0)
    for stamp in (100.0, 101.0, 102.0):
        rolling.advance(stamp)
        rolling.add(stamp, square(100.0 * stamp, 0.0))
    # A jump back by less than the window: a late clock, nothing forgotten.
    assert rolling.advance(98.0) is False and len(rolling) == 3
    # Back by more than the window (a replay that loops): emptied, and said so.
    assert rolling.advance(10.0) is True
    assert len(rolling) == 0 and rolling.union() is None and rolling.newest_stamp_s is None
    # The states after the jump are held again (before the reset they were older than the
    # window behind the newest stamp, and were dropped at once).
    rolling.add(10.0, square(0.0, 0.0))
    rolling.add(11.0, square(0.0, 500.0))
    assert len(rolling) == 2
    union = rolling.union()
    assert union is not None and union.covers(square(0.0, 500.0))
    with pytest.raises(ValueError):
        rolling.advance(math.nan)


def test_the_outline_cells_are_scipys_binary_erosion() -> None:
    # score_region erodes the region's cells itself (scipy.ndimage is slow to import); the
    # reference is ndimage's default erosion, which treats outside the grid as empty.
    from scipy import ndimage

    from tumble_ros.forecast.score_region import _eroded

    rng = np.random.default_rng(7)
    for _ in range(300):
        shape = tuple(rng.integers(1, 25, size=2))
        cells = rng.random(shape) < rng.uniform(0.2, 0.95)
        np.testing.assert_array_equal(_eroded(cells), ndimage.binary_erosion(cells))
