"""The debris ensemble added to a termination's nominal forecast.

:func:`with_ensemble` samples and integrates the dispersed ensemble around the same state as the
nominal (`tumble_ros.forecast.world_fall.forecast_ensemble`: the pieces of the breakup of the
debris catalogue, the state errors from the tracker's covariance when one is given) and adds its
impact points, their covariance, spread and fall modes to the nominal's forecast. It runs after
the nominal, so that the nominal impact point can go out before the ensemble is integrated.

:class:`EnsembleSpec` is what the ``ensemble.*`` parameters say about the termination's
ensemble: size, seed, dispersions (catalogue included) and how the state's covariance is chosen
(:meth:`EnsembleSpec.covariance_for`). No ROS here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tumble_ros.forecast.covariance import StateCovariance, select_state_covariance
from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.state_at_instant import StateAtInstant
from tumble_ros.forecast.termination import TerminationForecast
from tumble_ros.forecast.world_fall import EnsembleImpacts, forecast_ensemble
from tumble_ros.physics.fall import FallModel


@dataclass(frozen=True)
class EnsembleSpec:
    """The termination's debris ensemble of the ``ensemble.*`` parameters.

    Attributes
    ----------
    size : int
        Members, the nominal included (``ensemble.size``).
    seed : int
        ``ensemble.seed``.
    dispersions : Dispersions
        What varies between members, the debris catalogue included.
    state_covariance : {'auto', 'parameters', 'message'}
        ``ensemble.state_covariance``: how the state errors are chosen.
    """

    size: int
    seed: int
    dispersions: Dispersions
    state_covariance: str = "auto"

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> EnsembleSpec:
        """From the ``ensemble.*`` parameters.

        Raises
        ------
        ParameterError
            For a retired parameter in the set (`Dispersions.from_parameters`).
        CatalogueError
            If ``ensemble.debris_catalogue`` cannot be used.
        """
        return cls(
            size=int(params["ensemble.size"]),
            seed=int(params["ensemble.seed"]),
            dispersions=Dispersions.from_parameters(params),
            state_covariance=str(params.get("ensemble.state_covariance", "auto")),
        )

    def covariance_for(self, lookup: StateAtInstant | None) -> StateCovariance:
        """The covariance the ensemble samples the state at an instant from
        (`select_state_covariance` with ``ensemble.state_covariance``): the audit record's
        ``state_covariance`` is its ``record()``."""
        if lookup is None:
            return select_state_covariance(self.state_covariance, None, None)
        return select_state_covariance(
            self.state_covariance,
            lookup.position_covariance_m2,
            lookup.velocity_covariance_m2_s2,
            lookup.covariance_notes,
        )


def with_ensemble(
    result: TerminationForecast,
    model: FallModel,
    spec: EnsembleSpec,
    covariance: StateCovariance | None = None,
) -> TerminationForecast:
    """The nominal forecast with the dispersed ensemble around the same state added.

    The members are sampled and integrated by `forecast_ensemble` around the nominal's state,
    with the nominal's plane axis as the fallback for members too slow to have a plane of their
    own. Member 0, the undispersed intact vehicle, is the nominal itself (the same release and
    kernel: the tests hold the two together). ``impact_points_m`` becomes the nominal's impact
    point followed by those of the dispersed members that landed; the covariance, spread and
    fall modes are the ensemble's (`EnsembleImpacts`), over the nominal and those members.

    Parameters
    ----------
    result : TerminationForecast
        The nominal forecast (`forecast_termination`).
    model : FallModel
        The model it was made with.
    spec : EnsembleSpec
        Size, seed and dispersions of the ensemble.
    covariance : StateCovariance, optional
        The state's covariance to sample the state errors from (`EnsembleSpec.covariance_for`);
        None: the ``ensemble.*_sigma`` parameters.

    Returns
    -------
    TerminationForecast
        ``result`` with the ensemble's fields; ``result`` itself when the size is 1 or the
        nominal did not land (there is no "nominal first" to report then).
    """
    if spec.size <= 1 or result.impact_point_m is None:
        return result
    _, impacts = forecast_ensemble(
        model,
        result.vehicle_state,
        spec.dispersions,
        spec.size,
        spec.seed,
        np.asarray(result.planar.plane_axis),
        covariance,
    )
    return with_impacts(result, impacts)


def with_impacts(result: TerminationForecast, impacts: EnsembleImpacts) -> TerminationForecast:
    """``result`` with an integrated ensemble's impacts (member 0 the nominal; see
    `with_ensemble`)."""
    assert result.impact_point_m is not None
    landed = impacts.impacted.copy()
    landed[0] = False  # the nominal is reported from its own forecast, first
    points = np.vstack([result.impact_point_m[np.newaxis, :], impacts.impact_enu_m[landed]])
    covariance = impacts.covariance_enu() if points.shape[0] >= 2 else None
    failed = int(np.count_nonzero(impacts.failed[1:])) + result.members_failed
    without = int(np.count_nonzero(~impacts.impacted[1:])) + result.members_without_impact
    return replace(
        result,
        impact_points_m=points,
        impact_covariance_m2=covariance,
        ensemble_size=impacts.size,
        members_failed=failed,
        members_without_impact=without,
        impact_spread=impacts.spread_m(),
        fall_modes=impacts.mode_counts(),
        ensemble_solve_time_s=impacts.solve_time_s,
    )
