"""What varies between the members of a debris ensemble, from the ``ensemble.*`` parameters.

The categories of 14 CFR 450.121(c) for debris impact dispersion, each with its parameter:

- the pre-breakup state: position and velocity errors, from the tracker's covariance when the
  state carries a usable one (`tumble_ros.forecast.covariance.select_state_covariance`), else
  Gaussian per axis with ``ensemble.position_sigma_m`` and ``ensemble.velocity_sigma_m_s``;
- the pieces of the breakup: ``ensemble.debris_catalogue`` (docs/risk.md), each dispersed member
  one piece drawn in proportion to the class counts, with the class's mass, reference area,
  aerodynamic factors and breakup velocity (isotropic, Gaussian per axis with the class's
  ``delta_v_sigma_m_s``);
- the attitude at breakup: the body axis turned in its plane of fall by an angle uniform in
  +-``ensemble.alpha0_spread_deg``, and a Gaussian pitch-rate error ``ensemble.rate_sigma_deg_s``;
- log-normal factors on the mass within a class, on C_D, C_L, C_M and the air density
  (``ensemble.*_sigma``);
- the wind: each member's two standard normals scale the profile's sigma columns (the profile
  and ``ensemble.wind_sigma_m_s`` belong to the fall model: ``FallModel.wind``).

No ROS here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from tumble_ros.forecast.catalogue import DebrisCatalogue, catalogue_from_parameters
from tumble_ros.parameters import RETIRED_PARAMETERS, ParameterError


@dataclass(frozen=True)
class Dispersions:
    """What varies between members (module docstring); SI units, angles in deg.

    Attributes
    ----------
    position_sigma_m, velocity_sigma_m_s : float
        1-sigma state error per world axis, m and m/s, where the state carries no usable
        covariance.
    alpha0_spread_deg : float
        Half-width of the uniform turn of the body axis in the plane of fall, deg.
    rate_sigma_deg_s : float
        1-sigma pitch-rate error about the plane's normal, deg/s.
    mass_sigma, drag_sigma, lift_sigma, moment_sigma, density_sigma : float
        Log-normal sigmas of the factors on a piece's mass, C_D, C_L, C_M and the air density.
    catalogue : DebrisCatalogue or None
        The pieces of the breakup; None is the intact vehicle of the fall model's body (one
        piece, the vehicle's own mass and area, no breakup velocity).
    """

    position_sigma_m: float = 0.0
    velocity_sigma_m_s: float = 0.0
    alpha0_spread_deg: float = 0.0
    rate_sigma_deg_s: float = 0.0
    mass_sigma: float = 0.0
    drag_sigma: float = 0.0
    lift_sigma: float = 0.0
    moment_sigma: float = 0.0
    density_sigma: float = 0.0
    catalogue: DebrisCatalogue | None = None

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> Dispersions:
        """From the ``ensemble.*`` parameters, the catalogue read and checked.

        Raises
        ------
        ParameterError
            If the set holds a retired parameter (``ensemble.fragment_*``,
            ``ensemble.delta_v_sigma_m_s``): the message says what replaced it.
        CatalogueError
            If ``ensemble.debris_catalogue`` cannot be used (the message names it).
        """
        for name in RETIRED_PARAMETERS:
            if name in params:
                raise ParameterError(RETIRED_PARAMETERS[name])
        return cls(
            position_sigma_m=float(params["ensemble.position_sigma_m"]),
            velocity_sigma_m_s=float(params["ensemble.velocity_sigma_m_s"]),
            alpha0_spread_deg=float(params["ensemble.alpha0_spread_deg"]),
            rate_sigma_deg_s=float(params["ensemble.rate_sigma_deg_s"]),
            mass_sigma=float(params["ensemble.mass_sigma"]),
            drag_sigma=float(params["ensemble.drag_sigma"]),
            lift_sigma=float(params["ensemble.lift_sigma"]),
            moment_sigma=float(params["ensemble.moment_sigma"]),
            density_sigma=float(params["ensemble.density_sigma"]),
            catalogue=catalogue_from_parameters(params),
        )
