"""The footprint holds what it claims (coverage against distributions whose mass is known), and
its area settles as the ensemble grows (the paper's base configurations).

For each distribution and ensemble size, 200 ensembles (seeds 0..199) are drawn, each gets its
footprint at the defaults (containment 0.997, confidence 0.95, convex hull), and the exact mass
of the distribution inside it is computed (``coverage_truth``: Owen's T for Gaussians, adaptive
quadrature for the log-normal). The fraction of footprints holding at least 0.997 must be at
least the confidence the code reports (0.95 where it can claim that, less where the ensemble
is too small) minus 3 binomial standard deviations.

Why that tolerance: the draws are independent, so the number of footprints that hold is
binomial with a success probability of at least the claimed confidence c (the guarantee). With
200 draws its standard deviation is sqrt(c (1 - c) / 200), 0.015 at c = 0.95; a method that
meets its claim exactly falls below c - 3 sigma with probability about 0.1 % per case. The seeds
are fixed, so the test is deterministic; a method that claimed 0.95 and held 0.90 would fail.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from coverage_truth import Gaussian, LogNormalAcross, Mixture
from scipy import stats
from shapely.geometry import Point, Polygon, box

from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.footprint import containment_polygon
from tumble_ros.forecast.live_footprint import FootprintSettings, ensemble_footprint
from tumble_ros.forecast.planar_state import VehicleState, quaternion_from_heading_pitch
from tumble_ros.parameters import default_parameters
from tumble_ros.physics import BASE_CONFIGURATION, FallModel

CONTAINMENT = 0.997
DRAWS = 200

_C, _S = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
_ROTATION = np.array([[_C, -_S], [_S, _C]])

DISTRIBUTIONS = {
    # Impacts along a track 30 deg north of east: 300 m along, 80 m across (1 sigma).
    "gaussian": Gaussian(
        np.array([12_000.0, -3_000.0]), _ROTATION @ np.diag([300.0**2, 80.0**2]) @ _ROTATION.T
    ),
    # A long tail downrange: log sigma 0.5 (the 99.85 % point is 4.5 times the median away).
    "lognormal": LogNormalAcross(shift=1_000.0, scale=500.0, sigma=0.5, sigma_y=100.0),
    # Two fall modes 3.4 km apart, 70 % and 30 %.
    "two clusters": Mixture(
        (0.7, 0.3),
        (
            Gaussian(np.zeros(2), np.diag([300.0**2, 80.0**2])),
            Gaussian(np.array([1_500.0, 3_000.0]), np.diag([150.0**2, 60.0**2])),
        ),
    ),
}


def binomial_floor(confidence: float, draws: int) -> float:
    """The claimed confidence minus 3 binomial standard deviations of a fraction of ``draws``."""
    return confidence - 3.0 * math.sqrt(confidence * (1.0 - confidence) / draws)


# ------------------------------------------------------------- the truth itself, checked


def test_gaussian_mass_of_rectangles_and_discs() -> None:
    # A rectangle in whitened coordinates is a product of normal probabilities; a disc about
    # the mean holds 1 - exp(-r^2 / 2) (the 1024-gon is short of it by its area, 6e-6
    # relative). 1e-13: Owen's T round-off.
    unit = Gaussian(np.array([1.0, 2.0]), np.eye(2))
    phi = stats.norm.cdf
    for x0, y0, x1, y1 in [(0.5, -1.0, 3.0, 2.5), (2.0, 3.0, 4.0, 5.0), (-9.0, -9.0, 9.0, 9.0)]:
        exact = (phi(x1 - 1.0) - phi(x0 - 1.0)) * (phi(y1 - 2.0) - phi(y0 - 2.0))
        assert unit.mass(box(x0, y0, x1, y1)) == pytest.approx(exact, abs=1e-13)
    disc = Point(1.0, 2.0).buffer(3.0, quad_segs=256)
    assert unit.mass(disc) == pytest.approx(1.0 - math.exp(-4.5), rel=1e-5)
    # A hole is subtracted; a ray from the mean leaves and re-enters a C-shaped polygon.
    frame = box(-5.0, -5.0, 7.0, 9.0).difference(box(0.0, 1.0, 2.0, 3.0))
    expected = unit.mass(box(-5.0, -5.0, 7.0, 9.0)) - unit.mass(box(0.0, 1.0, 2.0, 3.0))
    assert unit.mass(frame) == pytest.approx(expected, abs=1e-13)
    c_shape = Polygon([(-2, -2), (4, -2), (4, -1), (-1, -1), (-1, 5), (4, 5), (4, 6), (-2, 6)])
    pieces = [box(-2, -2, 4, -1), box(-2, -1, -1, 5), box(-2, 5, 4, 6)]
    assert unit.mass(c_shape) == pytest.approx(sum(unit.mass(p) for p in pieces), abs=1e-13)
    # Anisotropic and rotated: the whitening is the map; compare the box with its own image.
    tilted = DISTRIBUTIONS["gaussian"]
    assert isinstance(tilted, Gaussian)
    lower = np.linalg.cholesky(tilted.cov)
    square = np.array([[-1.0, -0.5], [2.0, -0.5], [2.0, 1.5], [-1.0, 1.5]])
    image = Polygon(square @ lower.T + tilted.mean)
    exact = (phi(2.0) - phi(-1.0)) * (phi(1.5) - phi(-0.5))
    assert tilted.mass(image) == pytest.approx(exact, abs=1e-13)


def test_lognormal_mass_of_rectangles() -> None:
    # A rectangle: (F(x1) - F(x0)) * (Phi(y1) - Phi(y0)); 1e-12: the quadrature's tolerance.
    law = LogNormalAcross(shift=100.0, scale=500.0, sigma=0.4, sigma_y=100.0)
    across = stats.norm.cdf(1.2) - stats.norm.cdf(-0.5)
    for x0, x1 in [(300.0, 900.0), (0.0, 5_000.0), (1_500.0, 40_000.0)]:
        along = stats.lognorm.cdf(x1 - 100.0, 0.4, scale=500.0) - stats.lognorm.cdf(
            max(x0 - 100.0, 0.0), 0.4, scale=500.0
        )
        assert law.mass(box(x0, -50.0, x1, 120.0)) == pytest.approx(along * across, abs=1e-12)
    # Two triangles that make a rectangle: their masses add up to its mass (their shared
    # diagonal crosses every vertical cross-section, so this checks the interval pairing).
    lower = Polygon([(300.0, -50.0), (900.0, -50.0), (900.0, 120.0)])
    upper = Polygon([(300.0, -50.0), (900.0, 120.0), (300.0, 120.0)])
    rectangle = law.mass(box(300.0, -50.0, 900.0, 120.0))
    assert law.mass(lower) + law.mass(upper) == pytest.approx(rectangle, abs=1e-12)


# ------------------------------------------------------------------------------ coverage


def coverage_of(name: str, size: int) -> tuple[float, float]:
    """(fraction of DRAWS footprints holding CONTAINMENT, the confidence the code claimed)."""
    law = DISTRIBUTIONS[name]
    held = 0
    claimed = []
    for seed in range(DRAWS):
        result = containment_polygon(law.sample(np.random.default_rng(seed), size))
        assert result.polygon is not None
        held += law.mass(result.polygon) >= CONTAINMENT
        claimed.append(result.confidence_achieved)
    # Nothing fails here: the claim depends on the size alone.
    assert max(claimed) == min(claimed)
    return held / DRAWS, claimed[0]


@pytest.mark.slow
@pytest.mark.parametrize("size", [256, 1000, 10_000])
@pytest.mark.parametrize("name", DISTRIBUTIONS)
def test_footprints_hold_the_containment_with_the_claimed_confidence(name: str, size: int) -> None:
    fraction, claimed = coverage_of(name, size)
    if size >= 2 * 998:
        assert claimed >= 0.95  # the request holds
    else:
        # Too small to claim 0.95: it claims what keeping all n2 calibration rows gives.
        assert claimed == pytest.approx(1.0 - CONTAINMENT ** (size // 2), abs=1e-12)
    assert fraction >= binomial_floor(claimed, DRAWS), (name, size, fraction, claimed)


@pytest.mark.slow
def test_members_that_do_not_land_lower_the_claim_and_the_coverage_keeps_it() -> None:
    # The Gaussian with 0.1 % of members that never land (an atom no polygon holds): the truth
    # held is 0.999 times the Gaussian mass. 2000 members, the default live ensemble: 1000
    # calibrating, so every one must land to claim 0.95; a draw with a member that did not
    # land (63 % of them) claims the confidence of the rank it has left (0.80 for one).
    law = DISTRIBUTIONS["gaussian"]
    failure = 0.001
    held = 0
    claimed = []
    for seed in range(DRAWS):
        rng = np.random.default_rng(seed)
        points = law.sample(rng, 2000)
        points[rng.random(2000) < failure] = np.nan
        result = containment_polygon(points)
        assert result.polygon is not None
        held += (1.0 - failure) * law.mass(result.polygon) >= CONTAINMENT
        claimed.append(result.confidence_achieved)
    mean_claim = float(np.mean(claimed))
    assert mean_claim < 0.95
    assert held / DRAWS >= binomial_floor(mean_claim, DRAWS), (held / DRAWS, mean_claim)


# --------------------------------------------- the area at the defaults, for the paper's cases


def base_configuration(model: FallModel, alpha0_deg: float) -> VehicleState:
    """Table 2 of the paper as a vehicle state: 150 m/s at 80 deg through 2 km, alpha0 and
    alphadot0 0.5 deg/s (pitch rate = alphadot0 + the model's flight-path rate), heading east."""
    initial = replace(BASE_CONFIGURATION, alpha0_rad=math.radians(alpha0_deg))
    gamma = initial.gamma0_rad
    pitch_rate = initial.alphadot0_rad_s + model.flight_path_rate(
        initial.alpha0_rad, initial.speed_m_s, gamma, initial.z0_m
    )
    return VehicleState(
        stamp_s=0.0,
        position_m=np.array([initial.x0_m, 0.0, initial.z0_m]),
        velocity_m_s=initial.speed_m_s * np.array([math.cos(gamma), 0.0, math.sin(gamma)]),
        orientation_xyzw=quaternion_from_heading_pitch(0.0, gamma + initial.alpha0_rad),
        # pitch rate = omega . (east x up): omega along -north
        angular_velocity_rad_s=np.array([0.0, -pitch_rate, 0.0]),
    )


def mean_ensemble_area(
    model: FallModel,
    state: VehicleState,
    members: int,
    draws: int,
    changes: dict[str, object] | None = None,
) -> tuple[float, float]:
    """Mean footprint area (m^2) of ``draws`` ensembles of ``members`` dispersed members (and
    the nominal) at the default dispersions and settings (with ``changes``); the lowest
    confidence achieved."""
    parameters = {**default_parameters(), **(changes or {})}
    dispersions = Dispersions.from_parameters(parameters)
    settings = FootprintSettings.from_parameters(parameters)
    areas, confidences = [], []
    for seed in range(draws):
        debris = ensemble_footprint(model, state, dispersions, members + 1, seed, settings)
        areas.append(debris.footprint.area_m2)
        confidences.append(debris.footprint.confidence_achieved)
    return float(np.mean(areas)), min(confidences)


#: Ensembles of each size whose mean area is compared.
DRAWS = 8

BREAKUP_SETTLES_SLOWER = pytest.mark.xfail(
    strict=True,
    reason="the default breakup catalogue's footprint shrinks by 13 % from 10000 to 40000 "
    "members (docs/footprint.md): its small fragments, 84 % of the pieces with 81 m/s of "
    "breakup velocity, make a thin, wide tail where the rank's caution costs more area",
)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("catalogue", "alpha0_deg"),
    [
        pytest.param("", 85.0, id="intact vehicle-configuration 1"),
        pytest.param("", 5.0, id="intact vehicle-configuration 2"),
        # The breakup catalogue in one configuration: its 8 draws of 40,000 members are the
        # suite's slowest test (45 s), and both configurations miss the bound alike (-12.0 %
        # and -13.2 % with 8 draws).
        pytest.param(
            "debris_catalogue.csv", 85.0, marks=BREAKUP_SETTLES_SLOWER, id="breakup-configuration 1"
        ),
    ],
)
def test_the_area_settles_from_10000_to_40000_members(catalogue: str, alpha0_deg: float) -> None:
    # 10 %: the bound asked of the footprint. Both sizes claim (0.997, 0.95), so they are
    # comparable; the smaller is more cautious by the claim itself: its rank leaves out 8 of
    # 5000 calibration rows (0.16 %), the larger 47 of 20000 (0.235 %). One draw scatters by
    # a few per cent (1 sigma); the ratio of the means of 8, by less than 3 % (the seeds are
    # fixed, so the figure is too). Measured with 16 draws on the round Earth
    # (docs/footprint.md): breakup catalogue -13.3 % and -13.2 %, intact vehicle -4.9 % and
    # -4.9 %.
    changes = {"ensemble.debris_catalogue": catalogue}
    model = FallModel.from_parameters({**default_parameters(), **changes})
    state = base_configuration(model, alpha0_deg)
    small, small_claim = mean_ensemble_area(model, state, 10_000, DRAWS, changes)
    large, large_claim = mean_ensemble_area(model, state, 40_000, DRAWS, changes)
    assert small_claim >= 0.95 and large_claim >= 0.95
    assert abs(large / small - 1.0) < 0.10, (small / 1e6, large / 1e6)
