"""Time to violation and the alarm state, from the IIP's recent track and the limits.

The IIP's track is extrapolated from its latest position with:

- its velocity over the last second (``velocity_window_s``): the least-squares line through the
  samples of that second;
- its acceleration (curvature of the track, and along-track speed-up), when the samples show one:
  a least-squares parabola through the samples of the last ``acceleration_window_s`` (at least 4,
  so its residuals estimate the scatter), kept only when the acceleration differs from zero beyond
  the 99 % chi-square bound of its own standard error. Why: under thrust the IIP speeds up fast
  (the default ascent's IIP goes from about 11 to 17 km/s between 95 s and 105 s of flight), and
  a straight line at the last second's speed then reaches a limit seconds late. When thrust stops
  the IIP stops too, and the parabola, fitted to the speeding-up samples, reaches it early. The
  time to violation is the earlier of the two crossings, so it is never later than either model's;
  the significance test keeps a parabola fitted to noise from raising false warnings.

For each area the time to violation is 0 when the area is violated now (by the footprint, the
nominal impact or the IIP), else the first time the extrapolated IIP meets the edge of a keep-out
area or of a corridor (it starts outside the one and inside the other), found exactly for each
edge as the roots of a quadratic; None when that does not happen within ``horizon_s``, or when the
track has fewer than two samples in its last second.

The overall state is ``violation`` when any area is violated, else ``warning`` when any time to
violation is below ``warning_s``, else ``clear``. No ROS imports.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from shapely.geometry import MultiPolygon, Polygon

from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.limits import (
    CLEAR,
    VIOLATION,
    WARNING,
    AreaState,
    LimitSet,
    LimitsInPlane,
    LimitStatus,
    check_limits,
    combine_statuses,
    forecast_in_plane,
    limits_in_plane,
)

DEFAULT_HORIZON_S = 60.0
DEFAULT_WARNING_S = 10.0
VELOCITY_WINDOW_S = 1.0
ACCELERATION_WINDOW_S = 3.0
#: The scatter assumed for the IIP's positions is never below this, m: a track that fits its
#: parabola to round-off shows no acceleration that the next sample could not undo.
POSITION_NOISE_FLOOR_M = 1.0
# 99 % quantile of the chi-square distribution with 2 degrees of freedom: -2 ln(0.01).
_ACCELERATION_CHI2 = -2.0 * math.log(0.01)
# Samples at the edge of a window count in it (stamps are floats).
_WINDOW_SLACK_S = 1e-6
# An edge is met when the crossing's position along it is within this of [0, 1].
_EDGE_SLACK = 1e-12


@dataclass(frozen=True)
class AlarmSettings:
    """How far ahead and how soon.

    Attributes
    ----------
    horizon_s : float
        Extrapolate at most this far, s (``limits.horizon_s``).
    warning_s : float
        A time to violation below this is a warning, s (``limits.warning_s``).
    velocity_window_s, acceleration_window_s : float
        The track fits' windows, s.
    """

    horizon_s: float = DEFAULT_HORIZON_S
    warning_s: float = DEFAULT_WARNING_S
    velocity_window_s: float = VELOCITY_WINDOW_S
    acceleration_window_s: float = ACCELERATION_WINDOW_S

    def __post_init__(self) -> None:
        for name in ("horizon_s", "velocity_window_s", "acceleration_window_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"alarm {name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.warning_s) and self.warning_s >= 0.0):
            raise ValueError(f"alarm warning_s must be finite and >= 0, got {self.warning_s!r}")

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> AlarmSettings:
        """From ``limits.horizon_s`` and ``limits.warning_s``."""
        return cls(
            horizon_s=float(params["limits.horizon_s"]),
            warning_s=float(params["limits.warning_s"]),
        )


class IipTrack:
    """The IIP's recent samples: stamp and world (ENU) position, oldest first.

    Parameters
    ----------
    keep_s : float
        Samples older than this before the newest are dropped, s.
    max_samples : int
        At most this many are kept.
    """

    def __init__(self, keep_s: float = ACCELERATION_WINDOW_S + 1.0, max_samples: int = 1000):
        if not (math.isfinite(keep_s) and keep_s > 0.0):
            raise ValueError(f"keep_s must be finite and > 0, got {keep_s!r}")
        self.keep_s = float(keep_s)
        self._samples: deque[tuple[float, np.ndarray]] = deque(maxlen=max_samples)

    def __len__(self) -> int:
        return len(self._samples)

    def add(self, stamp_s: float, iip_enu_m: ArrayLike) -> bool:
        """Add a sample; False (and nothing kept) if it is not finite or older than the newest.

        A sample with the newest's stamp replaces it.
        """
        point = np.asarray(iip_enu_m, dtype=np.float64).reshape(3).copy()
        stamp = float(stamp_s)
        if not (math.isfinite(stamp) and np.all(np.isfinite(point))):
            return False
        if self._samples:
            newest = self._samples[-1][0]
            if stamp < newest:
                return False
            if stamp == newest:
                self._samples.pop()
        self._samples.append((stamp, point))
        while self._samples and self._samples[0][0] < stamp - self.keep_s:
            self._samples.popleft()
        return True

    def clear(self) -> None:
        self._samples.clear()

    @property
    def stamps_s(self) -> np.ndarray:
        return np.array([stamp for stamp, _ in self._samples], dtype=np.float64)

    @property
    def points_enu_m(self) -> np.ndarray:
        if not self._samples:
            return np.zeros((0, 3))
        return np.array([point for _, point in self._samples])


@dataclass(frozen=True)
class TrackFit:
    """The extrapolations of a track, in a plane (m, s).

    Attributes
    ----------
    stamp_s : float
        Stamp of the newest sample, from which time runs.
    position_xy : numpy.ndarray, shape (2,)
        The newest sample's position.
    velocity_xy : numpy.ndarray, shape (2,)
        Least-squares velocity over the velocity window, m/s.
    quadratic : tuple of two numpy.ndarray, shape (2,), or None
        Velocity and acceleration of the significant parabola (m/s, m/s^2), or None.
    """

    stamp_s: float
    position_xy: np.ndarray
    velocity_xy: np.ndarray
    quadratic: tuple[np.ndarray, np.ndarray] | None


def fit_track(
    stamps_s: ArrayLike,
    points_xy: ArrayLike,
    velocity_window_s: float = VELOCITY_WINDOW_S,
    acceleration_window_s: float = ACCELERATION_WINDOW_S,
) -> TrackFit | None:
    """Fit the velocity and (when significant) the acceleration of a track.

    Parameters
    ----------
    stamps_s : array_like, shape (n,)
        Increasing stamps, s.
    points_xy : array_like, shape (n, 2)
        Positions in a plane, m.
    velocity_window_s, acceleration_window_s : float
        The fits' windows before the newest stamp, s.

    Returns
    -------
    TrackFit or None
        None with fewer than two samples (at distinct stamps) in the velocity window.
    """
    stamps = np.asarray(stamps_s, dtype=np.float64)
    points = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    if stamps.size == 0:
        return None
    lag = stamps - stamps[-1]
    in_velocity = lag >= -velocity_window_s - _WINDOW_SLACK_S
    if np.count_nonzero(in_velocity) < 2 or np.ptp(lag[in_velocity]) <= 0.0:
        return None
    design = np.column_stack([np.ones(np.count_nonzero(in_velocity)), lag[in_velocity]])
    line, *_ = np.linalg.lstsq(design, points[in_velocity], rcond=None)
    quadratic: tuple[np.ndarray, np.ndarray] | None = None
    in_acceleration = lag >= -acceleration_window_s - _WINDOW_SLACK_S
    count = int(np.count_nonzero(in_acceleration))
    if count >= 4:
        tau = lag[in_acceleration]
        design = np.column_stack([np.ones(count), tau, 0.5 * tau * tau])
        normal = design.T @ design
        if np.linalg.cond(normal) < 1e12:
            parabola, *_ = np.linalg.lstsq(design, points[in_acceleration], rcond=None)
            residual = points[in_acceleration] - design @ parabola
            variance = max(
                float(np.sum(residual * residual)) / (2.0 * (count - 3)),
                POSITION_NOISE_FLOOR_M**2,
            )
            acceleration = parabola[2]
            acceleration_variance = variance * float(np.linalg.inv(normal)[2, 2])
            if float(acceleration @ acceleration) > _ACCELERATION_CHI2 * acceleration_variance:
                quadratic = (parabola[1].copy(), acceleration.copy())
    return TrackFit(
        stamp_s=float(stamps[-1]),
        position_xy=points[-1].copy(),
        velocity_xy=line[1].copy(),
        quadratic=quadratic,
    )


def _first_crossings(
    start: np.ndarray,
    end: np.ndarray,
    area_index: np.ndarray,
    count: int,
    position: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    horizon_s: float,
) -> np.ndarray:
    """Per area, the first t in [0, horizon] at which p + v t + a t^2 / 2 meets an edge (inf if
    none). For an edge from A along d, cross(p(t) - A, d) = 0 is a quadratic in t."""
    d = end - start
    rel = position - start
    c0 = rel[:, 0] * d[:, 1] - rel[:, 1] * d[:, 0]
    c1 = velocity[0] * d[:, 1] - velocity[1] * d[:, 0]
    c2 = 0.5 * (acceleration[0] * d[:, 1] - acceleration[1] * d[:, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        discriminant = c1 * c1 - 4.0 * c2 * c0
        root = np.sqrt(np.where(discriminant >= 0.0, discriminant, np.nan))
        # the stable pair of roots: q / c2 and c0 / q, q = -(c1 + sign(c1) sqrt(disc)) / 2
        q = -0.5 * (c1 + np.where(c1 >= 0.0, root, -root))
        roots = np.column_stack(
            [
                np.where(c2 != 0.0, q / c2, np.inf),
                # for c2 = 0 this is the linear root -c0 / c1
                np.where(q != 0.0, c0 / q, np.inf),
            ]
        )
        length2 = np.sum(d * d, axis=1)
        best = np.full(start.shape[0], np.inf)
        for k in range(roots.shape[1]):
            t = roots[:, k]
            at = (
                position[None, :]
                + velocity[None, :] * t[:, None]
                + 0.5 * acceleration[None, :] * (t * t)[:, None]
            )
            along = np.sum((at - start) * d, axis=1) / length2
            ok = (
                np.isfinite(t)
                & (t >= 0.0)
                & (t <= horizon_s)
                & (along >= -_EDGE_SLACK)
                & (along <= 1.0 + _EDGE_SLACK)
            )
            best = np.where(ok & (t < best), t, best)
    first = np.full(count, np.inf)
    np.minimum.at(first, area_index, best)
    return first


def crossing_times(limits: LimitsInPlane, fit: TrackFit, horizon_s: float) -> np.ndarray:
    """Per area, when the extrapolated IIP first meets the area's edge, s (inf: not within
    ``horizon_s``); the earlier of the straight and the (significant) parabolic extrapolation."""
    count = len(limits.names)
    if count == 0:
        return np.zeros(0)
    start, end, area_index = limits.edge_start, limits.edge_end, limits.edge_area
    zero = np.zeros(2)
    first = _first_crossings(
        start, end, area_index, count, fit.position_xy, fit.velocity_xy, zero, horizon_s
    )
    if fit.quadratic is not None:
        velocity, acceleration = fit.quadratic
        first = np.minimum(
            first,
            _first_crossings(
                start, end, area_index, count, fit.position_xy, velocity, acceleration, horizon_s
            ),
        )
    return first


def overall_state(
    statuses: Sequence[LimitStatus], times_s: Sequence[float | None], warning_s: float
) -> AreaState:
    """``violation``, ``warning`` or ``clear`` over all areas (module docstring)."""
    if any(status.violated for status in statuses):
        return VIOLATION
    if any(time is not None and time < warning_s for time in times_s):
        return WARNING
    return CLEAR


@dataclass(frozen=True)
class AlarmResult:
    """The alarm at one instant.

    Attributes
    ----------
    stamp_s : float or None
        The instant, s (the IIP's newest stamp by default).
    state : str
        ``clear``, ``warning`` or ``violation``.
    statuses : tuple of LimitStatus
        Each area's status, in the limits file's order.
    times_to_violation_s : tuple of float or None
        Each area's time to violation, s.
    """

    stamp_s: float | None
    state: AreaState
    statuses: tuple[LimitStatus, ...]
    times_to_violation_s: tuple[float | None, ...]

    def message(self) -> dict[str, Any]:
        """The ``debris/alarm`` JSON: ``state``, ``stamp_s`` and the per-area ``limits``."""
        return {
            "state": self.state,
            "stamp_s": self.stamp_s,
            "limits": [
                {
                    **status.as_dict(),
                    "time_to_violation_s": None if time is None else round(time, 3),
                }
                for status, time in zip(self.statuses, self.times_to_violation_s, strict=True)
            ],
        }


def times_to_violation(
    limits: LimitsInPlane,
    statuses: Sequence[LimitStatus],
    fit: TrackFit | None,
    horizon_s: float,
) -> list[float | None]:
    """Per area: 0 when violated now, else the crossing time of the extrapolated IIP, else None."""
    crossings = None if fit is None else crossing_times(limits, fit, horizon_s)
    times: list[float | None] = []
    for j, status in enumerate(statuses):
        if status.violated:
            times.append(0.0)
        elif crossings is not None and math.isfinite(crossings[j]):
            times.append(float(crossings[j]))
        else:
            times.append(None)
    return times


def evaluate_alarm(
    limits: LimitSet,
    origin: GeodeticOrigin,
    track: IipTrack,
    settings: AlarmSettings,
    *,
    stamp_s: float | None = None,
    nominal_enu_m: ArrayLike | None = None,
    footprint_enu: Polygon | MultiPolygon | None = None,
    ground_up_m: float = 0.0,
    ground_height_m: float | None = None,
) -> AlarmResult:
    """The alarm for the IIP's newest sample, with the latest nominal impact and footprint.

    Parameters
    ----------
    limits : LimitSet
        The areas.
    origin : GeodeticOrigin
        Geodetic position of the world frame's origin.
    track : IipTrack
        The IIP's recent samples (world ENU); the newest is the current IIP.
    settings : AlarmSettings
        Horizon and warning time.
    stamp_s : float, optional
        The alarm's instant (default: the newest sample's stamp).
    nominal_enu_m : array_like, shape (3,), optional
        The latest nominal impact point, world ENU m.
    footprint_enu : shapely.Polygon or shapely.MultiPolygon, optional
        The latest footprint, world ENU east/north m (at z = ``ground_up_m``).
    ground_up_m : float
        World z of the ground plane, m (flat Earth).
    ground_height_m : float, optional
        The round Earth: the ground's height above the ellipsoid, m
        (`~tumble_ros.forecast.limits.forecast_in_plane`).
    """
    stamps = track.stamps_s
    points = track.points_enu_m
    iip = points[-1] if points.shape[0] else None
    if stamp_s is None and stamps.size:
        stamp_s = float(stamps[-1])
    forecast = forecast_in_plane(
        origin,
        nominal_enu_m=nominal_enu_m,
        iip_enu_m=iip,
        footprint_enu=footprint_enu,
        ground_up_m=ground_up_m,
        ground_height_m=ground_height_m,
    )
    projected = limits_in_plane(limits, forecast.plane)
    statuses = check_limits(
        projected,
        nominal_xy=forecast.nominal_xy,
        iip_xy=forecast.iip_xy,
        footprint=forecast.footprint,
    )
    fit = None
    if points.shape[0] >= 2:
        fit = fit_track(
            stamps,
            forecast.plane.from_world(points, origin),
            settings.velocity_window_s,
            settings.acceleration_window_s,
        )
    times = times_to_violation(projected, statuses, fit, settings.horizon_s)
    return AlarmResult(
        stamp_s=stamp_s,
        state=overall_state(statuses, times, settings.warning_s),
        statuses=tuple(statuses),
        times_to_violation_s=tuple(times),
    )


def combine_alarm(alarm: AlarmResult, held: Sequence[LimitStatus], warning_s: float) -> AlarmResult:
    """The alarm of the IIP's track together with statuses evaluated elsewhere.

    ``alarm`` is `evaluate_alarm` of the track alone (its IIP); ``held`` the same areas'
    statuses against the latest footprint and nominal impact (`evaluate_limits` at the
    footprint's refresh). Each area's status is their `combine_statuses`; its time to violation
    is 0 when the combined status is violated, else the track's crossing time; the state follows
    (`overall_state`).
    """
    statuses = combine_statuses(alarm.statuses, held)
    times = [
        0.0 if status.violated else time
        for status, time in zip(statuses, alarm.times_to_violation_s, strict=True)
    ]
    return AlarmResult(
        stamp_s=alarm.stamp_s,
        state=overall_state(statuses, times, warning_s),
        statuses=tuple(statuses),
        times_to_violation_s=tuple(times),
    )
