"""Casualty expectation if the flight were terminated now (14 CFR 450.101).

Each piece's casualty area is the basic one, A_c = (sqrt(0.36 m^2) + sqrt(A_piece))^2
(``tumble_ros.forecast.catalogue.casualty_area_m2``), and

    Ec = sum over classes k of count_k x E_k[A_c x rho(impact)],

with rho the exposed people per unit area (the population file,
`tumble_ros.forecast.population`), smoothed with the impact cloud's own scatter by a biweight
kernel per member (`tumble_ros.forecast.biweight_kernels`). The expectation for class k is the
mean over the ensemble's members of that class (members that did not land count, with 0), the
members being pieces drawn in proportion to the counts; a class no member was drawn from takes
the mean over all members. Weighting each class's mean by its count, rather than averaging all
members alike, takes out the noise of how many members each class happened to get.

What Ec means
-------------
This is a conditional expected casualty: the expected number of casualties given that the
flight is terminated now, in this state. It is not the collective risk of 14 CFR
450.101(a)(1), which sums such consequences over the failure probabilities of the whole flight.
The default limit, 1e-2, is the conditional expected casualty criterion of 14 CFR 450.101(c)
(high consequence event protection). No ROS imports.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike

from tumble_ros.forecast.area_features import first_edges
from tumble_ros.forecast.biweight_kernels import (
    KERNEL_THREADS,
    SmoothingKernels,
    class_groups,
    edge_arrays,
    grouped_kernels,
    kernel_mass,
    kernel_sums,
    smoothing_kernels,
)
from tumble_ros.forecast.catalogue import DebrisCatalogue
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.local_plane import LocalPlane, world_ground_ecef
from tumble_ros.forecast.planar_state import FloatArray
from tumble_ros.forecast.population import (
    PopulationArea,
    PopulationError,
    PopulationSet,
    load_population,
    population_from_geojson,
)
from tumble_ros.forecast.robust_scatter import robust_scatter

__all__ = [
    "DEFAULT_LIMIT",
    "PopulationArea",
    "PopulationError",
    "PopulationSet",
    "RiskResult",
    "SmoothingKernels",
    "casualty_expectation",
    "expected_casualties_in_plane",
    "kernel_mass",
    "load_population",
    "member_weights",
    "population_from_geojson",
    "risk_from_parameters",
    "robust_scatter",
    "smoothing_kernels",
]

#: Conditional expected casualties above which ``exceeds`` is set: 14 CFR 450.101(c).
DEFAULT_LIMIT = 1e-2


def member_weights(piece_class: ArrayLike, catalogue: DebrisCatalogue) -> FloatArray:
    """Each member's weight in Ec: count_k A_c,k / n_k, plus the undrawn classes' share.

    With n_k the members drawn from class k (landed or not) and N all members, a member of class
    k weighs count_k A_c,k / n_k + U / N, where U is the sum of count A_c over the classes no
    member was drawn from; Ec is then the sum over members of weight x smoothed density, m^2.
    """
    classes = np.asarray(piece_class, dtype=np.int64)
    members = classes.size
    if members == 0:
        return np.zeros(0)
    drawn = np.bincount(classes, minlength=len(catalogue.classes))
    per_class = catalogue.counts * np.array([c.casualty_area_m2 for c in catalogue.classes])
    undrawn = float(per_class[drawn == 0].sum())
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(drawn > 0, per_class / np.maximum(drawn, 1), 0.0)
    return share[classes] + undrawn / members


def expected_casualties_in_plane(
    areas_xy: np.ndarray,
    exposed: ArrayLike,
    impacts_xy: ArrayLike,
    piece_class: ArrayLike,
    catalogue: DebrisCatalogue,
    kernels: SmoothingKernels | None = None,
    edges: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> FloatArray:
    """Ec of each population area, for impacts and areas in one plane.

    Parameters
    ----------
    areas_xy : numpy.ndarray of shapely.Polygon or shapely.MultiPolygon, shape (J,)
        The areas in the plane, oriented (exteriors counter-clockwise), m.
    exposed : array_like, shape (J,)
        Exposed people in each.
    impacts_xy : array_like, shape (N, 2)
        The dispersed members' impact points, m; NaN rows did not land (and count as 0).
    piece_class : array_like, shape (N,)
        Each member's class in ``catalogue``.
    catalogue : DebrisCatalogue
        The pieces of the breakup.
    kernels : SmoothingKernels, optional
        Default: `smoothing_kernels` of these impacts.
    edges : tuple of numpy.ndarray, optional
        The areas' edges, (start, end, area index) as `tumble_ros.forecast.area_features.ring_edges`
        gives them (default: theirs).

    Returns
    -------
    numpy.ndarray, shape (J,)
        Conditional expected casualties per area.
    """
    areas_xy = np.asarray(areas_xy, dtype=object)
    points = np.asarray(impacts_xy, dtype=np.float64).reshape(-1, 2)
    classes = np.asarray(piece_class, dtype=np.int64).reshape(-1)
    if classes.shape[0] != points.shape[0]:
        raise ValueError(
            f"piece_class has {classes.shape[0]} entries for {points.shape[0]} impacts"
        )
    exposed_people = np.asarray(exposed, dtype=np.float64).reshape(-1)
    if areas_xy.size == 0 or points.shape[0] == 0:
        return np.zeros(areas_xy.size)
    if classes.min() < 0 or classes.max() >= len(catalogue.classes):
        raise ValueError("piece_class holds an index outside the catalogue")
    area_m2 = shapely.area(areas_xy)
    density = np.where(area_m2 > 0.0, exposed_people / np.where(area_m2 > 0.0, area_m2, 1.0), 0.0)
    if edges is None:
        start, end, first_edge = edge_arrays(areas_xy)
    else:
        start, end = np.ascontiguousarray(edges[0]), np.ascontiguousarray(edges[1])
        first_edge = first_edges(edges[2], areas_xy.size)
    weights = member_weights(classes, catalogue)
    x = np.ascontiguousarray(points[:, 0])
    landed = np.isfinite(x) & np.isfinite(points[:, 1])
    if not np.any(landed):
        return np.zeros(areas_xy.size)
    # the landed members by class (file order, and x order within a class)
    by_class, by_class_x, class_first = class_groups(classes, x, len(catalogue.classes), landed)
    if kernels is None:
        kernels = grouped_kernels(points[by_class], class_first)
    # members of weight 0 add nothing
    sums = kernel_sums(
        x[by_class_x],
        np.ascontiguousarray(points[by_class_x, 1]),
        weights[by_class_x],
        class_first,
        kernels.whitening,
        np.ascontiguousarray(kernels.support_axes_m),
        start,
        end,
        first_edge,
        np.ascontiguousarray(shapely.bounds(areas_xy)),
        threads=KERNEL_THREADS,
    )
    return np.asarray(density * sums, dtype=np.float64)


@dataclass(frozen=True)
class RiskResult:
    """The conditional casualty expectation of one forecast (JSON-ready through `as_dict`).

    Attributes
    ----------
    ec : float
        Conditional expected casualties, summed over the areas.
    casualty_area_m2_total : float
        Sum over the pieces of their basic casualty areas, m^2.
    by_area : tuple of (str, float)
        Each population area's name and Ec, in file order.
    limit : float
        The criterion Ec is held against.
    """

    ec: float
    casualty_area_m2_total: float
    by_area: tuple[tuple[str, float], ...]
    limit: float

    @property
    def exceeds(self) -> bool:
        return self.ec > self.limit

    def as_dict(self) -> dict[str, Any]:
        """The ``risk`` object of the command line's JSON and of ``debris/risk``."""
        return {
            "ec": self.ec,
            "casualty_area_m2_total": self.casualty_area_m2_total,
            "by_area": [{"name": name, "ec": ec} for name, ec in self.by_area],
            "limit": self.limit,
            "exceeds": self.exceeds,
        }


def casualty_expectation(
    population: PopulationSet,
    origin: GeodeticOrigin,
    impact_enu_m: ArrayLike,
    piece_class: ArrayLike,
    catalogue: DebrisCatalogue,
    limit: float = DEFAULT_LIMIT,
) -> RiskResult:
    """Conditional expected casualties if the flight were terminated now.

    Parameters
    ----------
    population : PopulationSet
        The people.
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.
    impact_enu_m : array_like, shape (N, 3)
        Impact points of the ensemble's dispersed members (members 1..N of the ensemble, not the
        nominal member 0), world ENU m; NaN rows for members that did not land.
    piece_class : array_like, shape (N,)
        Each member's class index in ``catalogue`` (``catalogue.sample_piece_classes``).
    catalogue : DebrisCatalogue
        The pieces of the breakup.
    limit : float
        ``risk.limit``.

    Returns
    -------
    RiskResult
    """
    points = np.asarray(impact_enu_m, dtype=np.float64).reshape(-1, 3)
    # the geodetic feet; a member that did not land (a row not finite) is a NaN row
    ground = world_ground_ecef(points, origin)
    landed = np.isfinite(ground[:, 0])
    by_area: tuple[tuple[str, float], ...]
    if len(population) == 0 or not np.any(landed):
        by_area = tuple((area.name, 0.0) for area in population.areas)
    else:
        feet = np.flatnonzero(landed)
        # the plane's centre need only be near the cloud: the median of an even stride of it
        plane = LocalPlane.about_ecef(np.median(ground[feet[:: -(-feet.size // 1000)]], axis=0))
        impacts_xy = plane.project_ecef(ground)
        areas_xy, start, end, edge_area = population.ground.projected_with_edges(plane)
        per_area = expected_casualties_in_plane(
            areas_xy,
            population.exposed,
            impacts_xy,
            piece_class,
            catalogue,
            edges=(start, end, edge_area),
        )
        by_area = tuple(
            (area.name, float(ec)) for area, ec in zip(population.areas, per_area, strict=True)
        )
    return RiskResult(
        ec=float(sum(ec for _, ec in by_area)),
        casualty_area_m2_total=catalogue.casualty_area_m2_total,
        by_area=by_area,
        limit=float(limit),
    )


def risk_from_parameters(params: Mapping[str, Any]) -> tuple[PopulationSet | None, float]:
    """The population ``risk.population_geojson`` names (None for "") and ``risk.limit``."""
    value = str(params["risk.population_geojson"])
    limit = float(params["risk.limit"])
    if value == "":
        return None, limit
    try:
        return load_population(value), limit
    except PopulationError as exc:
        raise PopulationError(f"risk.population_geojson: {exc}") from None
