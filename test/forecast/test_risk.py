"""Conditional casualty expectation (tumble_ros.forecast.risk)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from shapely.geometry import Polygon, box
from shapely.geometry.polygon import orient

from tumble_ros.forecast.catalogue import (
    CATALOGUE_HEADER,
    parse_catalogue,
    read_catalogue,
    sample_piece_classes,
)
from tumble_ros.forecast.risk import (
    DEFAULT_LIMIT,
    PopulationError,
    casualty_expectation,
    expected_casualties_in_plane,
    kernel_mass,
    load_population,
    population_from_geojson,
    risk_from_parameters,
    robust_scatter,
    smoothing_kernels,
)

SINGLE = parse_catalogue(
    ",".join(CATALOGUE_HEADER) + "\npiece,100,10,0.5,1,1,1,20\n", "single class"
)


def _cloud(size: int, seed: int, catalogue=SINGLE, centre=(40e3, 0.0)):
    """Impacts of two classes with different spreads around ``centre`` (world ENU, z = 0)."""
    rng = np.random.default_rng(seed)
    classes = sample_piece_classes(catalogue, size, rng)
    scale = np.where(classes[:, None] % 2 == 0, [4e3, 2e3], [8e3, 5e3])
    xy = np.asarray(centre) + rng.normal(0.0, 1.0, (size, 2)) * scale
    return np.column_stack([xy, np.zeros(size)]), classes


def _population(enu_areas, *specs):
    """A PopulationSet from (name, ring_enu_m, population[, sheltered]) tuples."""
    features = []
    for spec in specs:
        name, ring, people = spec[:3]
        properties = {"name": name, "population": people}
        if len(spec) > 3:
            properties["sheltered_fraction"] = spec[3]
        features.append(enu_areas.feature(ring, properties))
    return population_from_geojson(enu_areas.collection(*features), "test population")


def _kernel_mass(polygon: Polygon, x: float, y: float) -> float:
    """The unit biweight's mass inside ``polygon`` about (x, y), from the closed form."""
    return kernel_mass(orient(polygon, 1.0), [x, y], np.eye(2), 1.0)


def _brute_force_mass(polygon: Polygon, x: float, y: float, cells: int = 1600) -> float:
    grid = (np.arange(cells) + 0.5) / cells * 2.0 - 1.0
    gx, gy = np.meshgrid(grid, grid)
    r2 = gx * gx + gy * gy
    kernel = np.where(r2 < 1.0, 3.0 / math.pi * (1.0 - r2) ** 2, 0.0) * (2.0 / cells) ** 2
    import shapely

    inside = shapely.contains_xy(polygon, gx.ravel() + x, gy.ravel() + y).reshape(gx.shape)
    return float(np.sum(kernel * inside))


@pytest.mark.parametrize("where", [(0.0, 0.0), (0.45, 0.8), (-0.9, 0.1), (0.05, -0.35), (3.0, 3.0)])
def test_the_kernel_mass_in_a_polygon_is_exact(where) -> None:
    # A concave polygon with a hole, against a 1600^2 midpoint grid (its error is ~1e-4).
    shell = [(-0.3, -0.4), (0.6, -0.4), (0.6, 0.9), (0.2, 0.9), (0.2, 0.2), (-0.3, 0.2)]
    hole = [(0.3, -0.2), (0.3, 0.0), (0.5, 0.0), (0.5, -0.2)]
    polygon = Polygon(shell, [hole])
    assert _kernel_mass(polygon, *where) == pytest.approx(
        _brute_force_mass(polygon, *where), abs=5e-4
    )
    # far from every edge: the winding number alone
    assert _kernel_mass(box(-5, -5, 5, 5), 0.0, 0.0) == pytest.approx(1.0, abs=1e-12)


def test_uniform_population_over_the_spread_gives_density_times_casualty_area(
    enu_areas, kourou
) -> None:
    catalogue = read_catalogue("debris_catalogue.csv")
    impacts, classes = _cloud(5000, 1, catalogue)
    density = 1e-4  # people per m^2 (100 per km^2)
    side = 200e3
    population = _population(
        enu_areas, ("all", enu_areas.square(40e3, 0.0, side / 2), density * side**2)
    )
    result = casualty_expectation(population, kourou, impacts, classes, catalogue)
    # Every kernel lies inside the polygon and each class's mean is weighted by its count, so
    # Ec = D x the total casualty area; 1 % for the polygon's area in the plane and on the
    # ground (the issue asks for 5 %).
    assert result.ec == pytest.approx(density * catalogue.casualty_area_m2_total, rel=0.01)
    assert result.casualty_area_m2_total == catalogue.casualty_area_m2_total


def test_ec_doubles_with_the_population_and_scales_with_shelter(enu_areas, kourou) -> None:
    impacts, classes = _cloud(2000, 2)
    ring = enu_areas.square(45e3, 2e3, 3e3)
    one = casualty_expectation(
        _population(enu_areas, ("town", ring, 1000.0)), kourou, impacts, classes, SINGLE
    )
    two = casualty_expectation(
        _population(enu_areas, ("town", ring, 2000.0)), kourou, impacts, classes, SINGLE
    )
    sheltered = casualty_expectation(
        _population(enu_areas, ("town", ring, 1000.0, 0.75)), kourou, impacts, classes, SINGLE
    )
    assert one.ec > 0.0
    assert two.ec == pytest.approx(2.0 * one.ec, rel=1e-12)
    assert sheltered.ec == pytest.approx(0.25 * one.ec, rel=1e-12)


def test_a_population_far_from_every_impact_contributes_nothing(enu_areas, kourou) -> None:
    impacts, classes = _cloud(10000, 3)
    reach = np.max(np.abs(impacts[:, :2] - [40e3, 0.0]))
    # a town 100 km beyond the farthest impact
    ring = enu_areas.square(40e3 + reach + 100e3, 0.0, 5e3)
    result = casualty_expectation(
        _population(enu_areas, ("far", ring, 1e6)), kourou, impacts, classes, SINGLE
    )
    assert result.ec < 1e-12
    assert result.ec == 0.0  # compact support: exactly nothing


def test_a_small_square_inside_the_spread_converges(enu_areas, kourou) -> None:
    # A 1 km square 1.2 sigma off the cloud's centre: the mean of a few ensembles of 1000 and of
    # 10000 members agree within the 20 % (one draw of 1000 scatters by about 7 %).
    population = _population(enu_areas, ("hamlet", enu_areas.square(45e3, 2e3, 500.0), 500.0))

    def mean_ec(size: int, seeds: range) -> float:
        values = []
        for seed in seeds:
            impacts, classes = _cloud(size, seed)
            values.append(casualty_expectation(population, kourou, impacts, classes, SINGLE).ec)
        assert min(values) > 0.0
        return float(np.mean(values))

    small = mean_ec(1000, range(10, 14))
    large = mean_ec(10000, range(20, 22))
    assert small == pytest.approx(large, rel=0.2)


def test_members_that_did_not_land_count_as_zero(enu_areas, kourou) -> None:
    impacts, classes = _cloud(1000, 4)
    population = _population(enu_areas, ("town", enu_areas.square(40e3, 0.0, 4e3), 5000.0))
    landed = casualty_expectation(population, kourou, impacts, classes, SINGLE)
    lost = np.full_like(impacts, np.nan)
    with_lost = casualty_expectation(
        population, kourou, np.vstack([impacts, lost]), np.concatenate([classes, classes]), SINGLE
    )
    # half the members landed where the others did: half the expectation
    assert with_lost.ec == pytest.approx(0.5 * landed.ec, rel=1e-9)
    nothing = casualty_expectation(population, kourou, lost, classes, SINGLE)
    assert nothing.ec == 0.0


def test_a_class_no_member_was_drawn_from_still_counts(enu_areas, kourou) -> None:
    catalogue = parse_catalogue(
        ",".join(CATALOGUE_HEADER) + "\ncommon,1000,1,0.01,1,1,1,50\nrare,1,5000,30,1,1,1,10\n",
        "rare",
    )
    impacts, _ = _cloud(500, 5)
    classes = np.zeros(500, dtype=np.int64)  # the rare class was not drawn
    density = 2e-5
    population = _population(
        enu_areas, ("all", enu_areas.square(40e3, 0.0, 100e3), density * 200e3**2)
    )
    result = casualty_expectation(population, kourou, impacts, classes, catalogue)
    assert result.ec == pytest.approx(density * catalogue.casualty_area_m2_total, rel=0.01)


def test_result_dict_and_limit(enu_areas, kourou) -> None:
    impacts, classes = _cloud(1000, 6)
    population = _population(
        enu_areas,
        ("near", enu_areas.square(40e3, 0.0, 3e3), 20000.0),
        ("far", enu_areas.square(-300e3, 0.0, 3e3), 20000.0),
    )
    result = casualty_expectation(population, kourou, impacts, classes, SINGLE, limit=1e-6)
    entry = result.as_dict()
    assert list(entry) == ["ec", "casualty_area_m2_total", "by_area", "limit", "exceeds"]
    assert [a["name"] for a in entry["by_area"]] == ["near", "far"]
    assert entry["by_area"][1]["ec"] == 0.0
    assert entry["ec"] == pytest.approx(sum(a["ec"] for a in entry["by_area"]))
    assert entry["limit"] == 1e-6 and entry["exceeds"] is (result.ec > 1e-6)
    assert json.loads(json.dumps(entry, allow_nan=False)) == entry
    assert (
        casualty_expectation(population, kourou, impacts, classes, SINGLE).limit
        == DEFAULT_LIMIT
        == 1e-2
    )


def test_kernels_follow_each_class_and_the_scatter_is_robust() -> None:
    rng = np.random.default_rng(8)
    points = rng.normal(0.0, 1.0, (4000, 2)) * [300.0, 100.0]
    centre, cov = robust_scatter(np.vstack([points, rng.uniform(1e5, 2e5, (200, 2))]))
    # 5 % of the points far away leave the scatter within 5 % of the core's
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), [300.0, 100.0], rtol=0.05)
    np.testing.assert_allclose(centre, [0.0, 0.0], atol=15.0)
    classes = np.repeat([0, 1, 2], [2000, 1990, 10])
    points[2000:3990] *= 10.0
    kernels = smoothing_kernels(points[:4000], classes, 3)
    # class 1 spreads 10 times wider; class 2 (10 members) takes the pooled scatter
    assert kernels.support_axes_m[1, 0] > 5.0 * kernels.support_axes_m[0, 0]
    assert kernels.bandwidth[2] > kernels.bandwidth[0]


def test_shipped_population_is_synthetic_and_a_real_ensemble_gives_a_finite_ec(kourou) -> None:
    population = load_population("synthetic_population.geojson")
    assert all(area.population >= 0.0 for area in population.areas)
    from tumble_ros.forecast.ascent import AscentProfile, simulate_ascent
    from tumble_ros.forecast.dispersions import Dispersions
    from tumble_ros.forecast.planar_state import VehicleState
    from tumble_ros.forecast.world_fall import forecast_ensemble
    from tumble_ros.parameters import default_parameters
    from tumble_ros.physics import FallModel

    params = default_parameters()
    ascent = simulate_ascent(AscentProfile.from_parameters(params), 45.0, 1.0)
    state = VehicleState(
        45.0,
        ascent.position_m[45],
        ascent.velocity_m_s[45],
        ascent.orientation_xyzw[45],
        ascent.angular_velocity_rad_s[45],
    )
    model = FallModel.from_parameters(params)
    _, impacts = forecast_ensemble(model, state, Dispersions.from_parameters(params), 1000, 0)
    catalogue = read_catalogue("debris_catalogue.csv")
    classes = sample_piece_classes(catalogue, impacts.size - 1, np.random.default_rng(0))
    result = casualty_expectation(population, kourou, impacts.impact_enu_m[1:], classes, catalogue)
    assert math.isfinite(result.ec) and result.ec >= 0.0
    assert [name for name, _ in result.by_area] == [area.name for area in population.areas]
    # the town is 15 km north-west of the pad, out of reach of a fall from 45 s of flight
    assert dict(result.by_area)["synthetic_town"] == 0.0


def test_expected_casualties_in_plane_checks_its_inputs() -> None:
    areas = np.array([orient(box(0, 0, 1, 1), 1.0)], dtype=object)
    with pytest.raises(ValueError, match="piece_class has 1 entries for 2 impacts"):
        expected_casualties_in_plane(areas, [1.0], np.zeros((2, 2)), [0], SINGLE)
    with pytest.raises(ValueError, match="outside the catalogue"):
        expected_casualties_in_plane(areas, [1.0], np.zeros((1, 2)), [3], SINGLE)


@pytest.mark.parametrize(
    ("properties", "expected"),
    [
        ({"population": -5}, r"feature 0 \('t'\): population must be >= 0 \(got -5\)"),
        ({"population": float("nan")}, r"feature 0 \('t'\): population must be a finite number"),
        ({"population": "many"}, r"population must be a finite number \(got 'many'\)"),
        ({"population": True}, r"population must be a finite number"),
        ({}, r"feature 0 \('t'\): needs a 'population' property"),
        ({"population": 5, "sheltered_fraction": 1.5}, r"sheltered_fraction must be in \[0, 1\]"),
    ],
)
def test_bad_population_gives_one_line_naming_the_feature(enu_areas, properties, expected) -> None:
    feature = enu_areas.feature(enu_areas.square(0.0, 0.0, 1e3), {"name": "t", **properties})
    with pytest.raises(PopulationError, match=expected) as error:
        population_from_geojson(enu_areas.collection(feature), "people.geojson")
    assert "\n" not in str(error.value) and str(error.value).startswith("people.geojson")


def test_a_self_intersecting_population_polygon_is_repaired_and_noted(enu_areas, tmp_path) -> None:
    bow_tie = [(0.0, 0.0), (2e3, 2e3), (2e3, 0.0), (0.0, 2e3)]
    feature = enu_areas.feature(bow_tie, {"name": "tie", "population": 10})
    population = population_from_geojson(enu_areas.collection(feature), "people.geojson")
    (note,) = population.notes
    assert "feature 0 ('tie')" in note and "repaired with make_valid" in note and "\n" not in note
    assert population.areas[0].geometry_lonlat.is_valid
    path = tmp_path / "bad.geojson"
    path.write_text("not json", encoding="utf-8")
    with pytest.raises(PopulationError, match=r"bad.geojson is not valid JSON"):
        load_population(path)
    with pytest.raises(PopulationError, match="expected a GeoJSON FeatureCollection"):
        population_from_geojson([], "people.geojson")


def test_risk_from_the_parameters_and_pickling(kourou) -> None:
    import pickle

    from tumble_ros.parameters import default_parameters

    params = default_parameters()
    assert risk_from_parameters(params) == (None, 1e-2)
    population, limit = risk_from_parameters(
        {**params, "risk.population_geojson": "synthetic_population.geojson", "risk.limit": 1e-3}
    )
    assert population is not None and len(population) == 5 and limit == 1e-3
    with pytest.raises(
        PopulationError, match=r"^risk.population_geojson: population file: no file"
    ):
        risk_from_parameters({**params, "risk.population_geojson": "nowhere.geojson"})
    impacts, classes = _cloud(500, 9, centre=(10e3, -6e3))
    copy = pickle.loads(pickle.dumps(population))
    first = casualty_expectation(population, kourou, impacts, classes, SINGLE)
    assert first.ec > 0.0
    assert casualty_expectation(copy, kourou, impacts, classes, SINGLE) == first
