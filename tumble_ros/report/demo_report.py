"""The demo's results from its recorded bags: GeoJSON, figure, map page and text summary.

The alarm state and the casualty expectation Ec are the node's, at the termination: the record's
``alarm``, ``limits`` and ``risk`` (README, "Limits, alarms and casualty expectation").
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tumble_ros.bag.io import open_bag
from tumble_ros.forecast.area_features import read_area_file
from tumble_ros.forecast.geodesy import GeodeticOrigin, enu_to_geodetic
from tumble_ros.report.demo_map import latest_fall_path, latest_impact_points, write_demo_map
from tumble_ros.report.figures import save_figure


def _stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _read_outputs(outputs: Path) -> dict[str, list[Any]]:
    """Deserialized messages of the output bag by topic (without the leading slash)."""
    found: dict[str, list[Any]] = {}
    with open_bag(outputs) as bag:
        for message in bag.messages():
            found.setdefault(message.topic.lstrip("/"), []).append(bag.deserialize(message))
    return found


def _ascent(flight: Path) -> tuple[np.ndarray, float | None]:
    """The flight's poses (n, 3) m and the stamp of its first one, s: the flight's t = 0 on
    the node's clock, since the demo replays on the bag's own clock (``--clock``)."""
    with open_bag(flight) as bag:
        poses = [bag.deserialize(message) for message in bag.messages(["/vehicle/pose"])]
    points = [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in poses]
    start = min((_stamp_s(m.header.stamp) for m in poses), default=None)
    return np.array(points, dtype=float).reshape(-1, 3), start


def _area_document(value: str, what: str) -> dict[str, Any] | None:
    """The GeoJSON a file parameter names (a bare name: a shipped file); None for ``""``."""
    return None if value == "" else dict(read_area_file(value, what)[0])


def _at(stamp_s: Any, start_s: float | None) -> str:
    """`` at T s`` into the flight for a stamp, s; empty without one."""
    if stamp_s is None or start_s is None:
        return ""
    return f" at {float(stamp_s) - start_s:.1f} s"


def alarm_line(record: Mapping[str, Any], start_s: float | None = None) -> str:
    """The summary's alarm: the node's state at the termination (of the IIP at the alarm's
    stamp, ``start_s`` the flight's t = 0) and its areas (the violated ones, or the one with the
    least margin)."""
    alarm = record.get("alarm")
    if alarm is None:
        return "n/a (the record has no alarm: no limits.geojson?)"
    entries = list(record.get("limits") or [])
    violated = [str(e["name"]) for e in entries if e.get("violated")]
    text = f"{alarm['state']}{_at(alarm.get('stamp_s'), start_s)} ({len(entries)} areas"
    if violated:
        text += "; violated: " + ", ".join(violated)
    else:
        margins = [e for e in entries if e.get("margin_m") is not None]
        if margins:
            closest = min(margins, key=lambda e: float(e["margin_m"]))
            text += f"; least margin {float(closest['margin_m']) / 1e3:.1f} km, {closest['name']}"
    return text + ")"


def risk_line(record: Mapping[str, Any], start_s: float | None = None) -> str:
    """The summary's Ec: the node's conditional expected casualties (of the footprint refresh
    at the risk's stamp, ``start_s`` the flight's t = 0) against ``risk.limit``."""
    risk = record.get("risk")
    if risk is None:
        return "n/a (the record has no risk: no risk.population_geojson?)"
    verdict = "above" if risk.get("exceeds") else "below"
    return (
        f"{float(risk['ec']):.2e} if terminated{_at(risk.get('stamp_s'), start_s)} (limit "
        f"{float(risk['limit']):.0e}: {verdict}; casualty area "
        f"{float(risk['casualty_area_m2_total']):.0f} m^2)"
    )


def write_demo_report(
    flight: Path,
    outputs: Path,
    out: Path,
    record: dict[str, Any],
    params: Mapping[str, Any],
) -> str:
    """Write forecast.geojson, forecast.png, forecast.html and summary.txt into ``out``;
    return the summary. ``params`` are the node's parameters (origin, limits, population)."""
    messages = _read_outputs(outputs)
    footprints = [
        (
            _stamp_s(m.header.stamp),
            np.array([(p.x, p.y) for p in m.polygon.points], dtype=float).reshape(-1, 2),
        )
        for m in messages.get("debris/footprint", [])
    ]
    geojson = messages.get("debris/footprint_geojson", [])
    if geojson:
        (out / "forecast.geojson").write_text(geojson[-1].data, encoding="utf-8")
    impact_points = latest_impact_points(messages)[:, :2]
    fall = latest_fall_path(messages)
    area = None
    if geojson:
        for feature in json.loads(geojson[-1].data).get("features", []):
            if feature.get("properties", {}).get("kind") == "footprint":
                area = feature["properties"].get("area_m2")
    nominal = record.get("nominal_impact") or {}
    enu = [nominal.get("x_m"), nominal.get("y_m"), nominal.get("z_m")]
    track, start = _ascent(flight)
    stamp = record.get("termination_stamp_s")
    when = (
        f"{stamp - start:.2f} s into the flight (stamp {stamp:.3f} s)"
        if stamp is not None and start is not None
        else f"stamp {stamp} s"
    )
    lines = [
        f"termination time : {when}",
        f"impact point     : east {_fmt(enu[0])} m, north {_fmt(enu[1])} m "
        f"(lat {_fmt(nominal.get('latitude_deg'), 6)}, lon {_fmt(nominal.get('longitude_deg'), 6)})",
        f"fall time        : {_fmt(record.get('fall_time_s'), 2)} s",
        f"fall mode        : {record.get('fall_mode')}",
        f"footprint area   : {_fmt(None if area is None else area / 1e6, 3)} km^2 "
        f"(rolling, {len(footprints)} refreshes recorded)",
        f"model            : {record.get('model')}; ensemble {record.get('ensemble_size')} "
        f"members, seed {record.get('ensemble_seed')}",
        f"alarm state      : {alarm_line(record, start)}",
        f"Ec               : {risk_line(record, start)}",
        f"status           : {record.get('status')} (seq {record.get('seq')})",
    ]
    summary = "\n".join(lines)
    (out / "summary.txt").write_text(summary + "\n", encoding="utf-8")
    origin = GeodeticOrigin.from_parameters(params)
    iip_tracks = {
        label: np.array([(m.point.x, m.point.y) for m in messages.get(topic, [])]).reshape(-1, 2)
        for label, topic in (
            ("IIP (vacuum)", "debris/iip"),
            ("IIP (drag-aware)", "debris/iip_drag"),
        )
    }
    _plot(
        out / "forecast.png",
        _with_heights(track, origin),
        footprints,
        _with_heights(fall, origin),
        impact_points,
        iip_tracks,
        start,
        f"alarm {alarm_line(record, start)}; Ec {risk_line(record, start)}",
    )
    write_demo_map(
        out / "forecast.html",
        messages,
        record,
        origin,
        _area_document(str(params["limits.geojson"]), "limits.geojson"),
        _area_document(str(params["risk.population_geojson"]), "risk.population_geojson"),
        float(params["limits.warning_s"]),
    )
    return summary


def _with_heights(points_enu_m: np.ndarray, origin: GeodeticOrigin) -> np.ndarray:
    """World ENU points (n, 3) m with z replaced by the height above the ellipsoid, m: far
    downrange the ENU z of the round Earth lies below the height by the Earth's curvature."""
    points = np.array(points_enu_m, dtype=float).reshape(-1, 3)
    if points.shape[0]:
        points[:, 2] = enu_to_geodetic(points[:, 0], points[:, 1], points[:, 2], origin)[2]
    return points


def _fmt(value: Any, decimals: int = 1) -> str:
    return "n/a" if value is None else f"{float(value):.{decimals}f}"


def _plot(
    path: Path,
    track: np.ndarray,
    footprints: list[tuple[float, np.ndarray]],
    fall: np.ndarray,
    impact_points: np.ndarray,
    iip_tracks: Mapping[str, np.ndarray],
    start: float | None,
    decisions: str,
) -> None:
    """The figure, in km: the ground (east, north) and the profile (east, height above the
    ellipsoid); ``track`` and ``fall`` carry heights in z (`_with_heights`)."""
    from matplotlib import cm
    from matplotlib.figure import Figure

    km = 1e-3
    figure = Figure(figsize=(12.0, 6.0), layout="constrained")
    ground, profile = figure.subplots(1, 2, width_ratios=(3, 2))
    if footprints:
        t0 = start if start is not None else footprints[0][0]
        span = max(footprints[-1][0] - t0, 1e-9)
        for stamp, ring in footprints:
            if len(ring) >= 3:
                colour = cm.viridis((stamp - t0) / span)
                ground.plot(*(np.vstack([ring, ring[:1]]) * km).T, color=colour, linewidth=0.8)
        mappable = cm.ScalarMappable(cmap="viridis")
        mappable.set_clim(0.0, span)  # colours: flight time (from the first replayed state)
        figure.colorbar(mappable, ax=ground, label="flight time of the footprint's states (s)")
    if len(track):
        ground.plot(track[:, 0] * km, track[:, 1] * km, "k-", linewidth=1.5, label="ascent track")
        profile.plot(track[:, 0] * km, track[:, 2] * km, "k-", label="ascent")
    for (label, points), style in zip(iip_tracks.items(), ("m--", "c-"), strict=False):
        if len(points):
            ground.plot(*(points * km).T, style, linewidth=1.0, label=label)
    if len(impact_points):
        ground.scatter(*(impact_points[1:] * km).T, s=5, alpha=0.6, label="impact points")
        ground.plot(*(impact_points[0] * km), "rx", markersize=10, label="nominal impact")
    if len(fall):
        ground.plot(fall[:, 0] * km, fall[:, 1] * km, "r-", linewidth=1.0, label="nominal fall")
        profile.plot(fall[:, 0] * km, fall[:, 2] * km, "r-", label="nominal fall")
    ground.set_xlabel("east (km)")
    ground.set_ylabel("north (km)")
    ground.set_aspect("equal", adjustable="datalim")
    ground.grid(True, alpha=0.3)
    ground.legend(loc="best", fontsize="small")
    ground.set_title("rolling safety footprint and the forecast at termination")
    profile.set_xlabel("east (km)")
    profile.set_ylabel("height above the ellipsoid (km)")
    profile.grid(True, alpha=0.3)
    profile.legend(loc="best", fontsize="small")
    profile.set_title("ascent and nominal fall")
    figure.suptitle(decisions, fontsize="medium")
    save_figure(figure, path, dpi=110)
