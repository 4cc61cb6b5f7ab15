"""What ``tumble-forecast`` writes: its JSON object, the trajectory CSV, the summary text.

The JSON object (`forecast_document`) is the fall's summary (`FallForecast.to_json_dict`: on a
flat Earth in still air exactly the planar model's) with the fall in the world (``earth``,
``impact_lat_deg``, ``impact_lon_deg``, ``impact_east_m``, ``impact_north_m``, ``impact_up_m``,
``downrange_m``), the vacuum IIP of the release state (``iip``), the status of each limit area
(``limits``) and the conditional casualty expectation (``risk``). ``tumble-sweep`` writes the
same object for each cell. The maps and the GeoJSON are :mod:`tumble_ros.cli.forecast_maps`.
Imports no ROS module.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from tumble_ros.forecast.release_fall import WorldFall, iip_json
from tumble_ros.physics.fall import FallForecast
from tumble_ros.physics.iip import VacuumImpact
from tumble_ros.physics.trajectory import Trajectory

#: Columns of ``--csv``, in order (every fall).
CSV_COLUMNS = ("t_s", "x_m", "z_m", "vx_m_s", "vz_m_s", "alpha_deg", "attitude_deg")
#: Columns ``--csv`` adds for a 3-D fall (the round Earth, or wind): world ENU of the origin.
CSV_3D_COLUMNS = (
    "east_m",
    "north_m",
    "up_m",
    "v_east_m_s",
    "v_north_m_s",
    "v_up_m_s",
    "axis_east",
    "axis_north",
    "axis_up",
)
_UP = np.array([0.0, 0.0, 1.0])


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN or inf)."""
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _float(value: Any) -> float | None:
    return None if value is None else float(value)


def forecast_document(
    world: WorldFall,
    iip: VacuumImpact,
    limits: Sequence[Mapping[str, Any]] = (),
    risk: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The JSON object of one fall (module docstring); ``ensemble`` is added by the caller.

    Parameters
    ----------
    world : WorldFall
        The fall (`tumble_ros.forecast.release_fall.fall_from_planar`).
    iip : VacuumImpact
        The release state's vacuum IIP.
    limits : sequence of mapping
        Each limit area's status (`LimitStatus.as_dict`); empty without limits.
    risk : mapping, optional
        `RiskResult.as_dict`, or None without a population.
    """
    document = world.forecast.to_json_dict()
    impact = world.impact_enu_m
    document.update(
        earth=world.earth,
        impact_lat_deg=world.impact_lat_deg,
        impact_lon_deg=world.impact_lon_deg,
        impact_east_m=None if impact is None else float(impact[0]),
        impact_north_m=None if impact is None else float(impact[1]),
        impact_up_m=None if impact is None else float(impact[2]),
        downrange_m=_float(world.downrange_m),
        iip=iip_json(iip),
        limits=[dict(entry) for entry in limits],
        risk=None if risk is None else dict(risk),
    )
    return dict(json_safe(document))


def _csv_number(value: float) -> str:
    return f"{value + 0.0:.12g}"  # + 0.0 turns -0.0 into 0.0


def write_trajectory_csv(world: WorldFall, path: str | Path) -> None:
    """The recorded fall, one row per integrator step, with a header.

    `CSV_COLUMNS` for every fall: time s, downrange X and height Z m (3-D: X0 plus the
    distance along the release's plane axis, and the height above the origin's), their rates
    m/s (3-D: the velocity along that axis and up), angles deg (alpha continuous, not
    wrapped). A 3-D fall adds `CSV_3D_COLUMNS`: its world ENU position, velocity and unit body
    axis. A forecast without a trajectory gives the header only.
    """
    three_d = world.uses_3d
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(CSV_COLUMNS + (CSV_3D_COLUMNS if three_d else ()))
        track = world.track(0.0)
        if track is None:
            return
        if three_d:
            columns: tuple[Any, ...] = (
                track.t_s,
                track.downrange_m,
                track.height_m,
                track.velocity_enu_m_s @ world.plane_axis,
                track.velocity_enu_m_s @ _UP,
                np.degrees(track.alpha_rad),
                np.degrees(track.attitude_rad),
                *track.position_enu_m.T,
                *track.velocity_enu_m_s.T,
                *track.body_axis_enu.T,
            )
        else:
            trajectory = world.forecast.trajectory
            assert trajectory is not None
            columns = (
                trajectory.t_s,
                trajectory.x_m,
                trajectory.z_m,
                trajectory.vx_m_s,
                trajectory.vz_m_s,
                [math.degrees(a) for a in trajectory.alpha_rad],
                [math.degrees(a) for a in trajectory.attitude_rad],
            )
        for row in zip(*columns, strict=True):
            writer.writerow([_csv_number(float(v)) for v in row])


def plotted_forecast(world: WorldFall) -> FallForecast:
    """The forecast with a trajectory the figures can draw: the planar one, or a 3-D fall's
    downrange, height, their rates and its angles (one row per step)."""
    if not world.uses_3d:
        return world.forecast
    track = world.track(0.0)
    if track is None:
        return world.forecast
    vx = track.velocity_enu_m_s @ world.plane_axis
    vz = track.velocity_enu_m_s @ _UP
    view = Trajectory(
        t_s=track.t_s,
        x_m=track.downrange_m,
        z_m=track.height_m,
        vx_m_s=vx,
        vz_m_s=vz,
        alpha_rad=track.alpha_rad,
        attitude_rad=track.attitude_rad,
        state=np.column_stack([track.downrange_m, track.height_m, vx, vz, track.attitude_rad]),
    )
    return replace(world.forecast, trajectory=view)


def describe_world(world: WorldFall, iip: VacuumImpact) -> str:
    """Lines for the readable summary: the earth, the impact in WGS-84 and the vacuum IIP."""
    lines = [f"{'Earth':<15}{world.earth}" + (" (3-D tumbling body)" if world.uses_3d else "")]
    if world.impact_lat_deg is not None and world.impact_lon_deg is not None:
        lines.append(
            f"{'Impact WGS-84':<15}{world.impact_lat_deg:.6f} deg, {world.impact_lon_deg:.6f} deg"
            f" (downrange {world.downrange_m:.1f} m from below the release)"
        )
    if iip.is_impact:
        lines.append(
            f"{'Vacuum IIP':<15}{iip.latitude_deg:.6f} deg, {iip.longitude_deg:.6f} deg after "
            f"{iip.flight_time_s:.1f} s"
        )
    else:
        lines.append(f"{'Vacuum IIP':<15}none ({iip.status})")
    return "\n".join(lines)


def describe_debris(debris: Mapping[str, Any]) -> str:
    """The ensemble's lines of the readable summary."""
    spread = debris["impact_spread"]
    modes = ", ".join(f"{k} {v}" for k, v in sorted(debris["fall_modes"].items()))
    return (
        f"Ensemble: {debris['size']} members ({debris['members_failed']} failed, "
        f"{debris['members_without_impact']} without impact); fall modes {modes or 'none'}\n"
        f"  impact spread: 1-sigma {spread['sigma_east_m']:.0f} m east, "
        f"{spread['sigma_north_m']:.0f} m north; farthest {spread['max_radius_m']:.0f} m\n"
        f"  footprint ({debris['containment']:g} containment, confidence "
        f"{debris['confidence_achieved']:.3g} of {debris['confidence']:g} asked): "
        f"{debris['footprint_area_m2'] / 1e6:.3f} km^2"
        + "".join(f"\n  warning: {warning}" for warning in debris["warnings"])
    )


def describe_decisions(limits: Sequence[Mapping[str, Any]], risk: Mapping[str, Any] | None) -> str:
    """Lines for the limits and the risk, or an empty string without them."""
    lines = []
    for entry in limits:
        margin = entry.get("margin_m")
        where = "n/a" if margin is None else f"{margin:.0f} m"
        state = "VIOLATED" if entry.get("violated") else "clear"
        lines.append(f"Limit {entry['name']} ({entry['kind']}): {state}, margin {where}")
    if risk is not None:
        flag = " (exceeds the limit)" if risk.get("exceeds") else ""
        lines.append(
            f"Risk: conditional Ec {risk['ec']:.3g} against {risk['limit']:g}{flag}; "
            f"casualty area {risk['casualty_area_m2_total']:.0f} m^2 in all pieces"
        )
    return "\n".join(lines)
