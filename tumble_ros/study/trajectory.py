"""A sampled launch trajectory (`Trajectory`), and the checks every source of one passes.

A trajectory is an ascent in the ENU world frame, SI units, one row per sample with times
increasing, relative to the first sample (``time_s[0] == 0``); ``start_stamp_s`` is the first
sample's time on the source's clock. Its sources (:mod:`tumble_ros.study.trajectory_csv`,
:mod:`tumble_ros.study.trajectory_bag`) build it with `trajectory_from_rows`, which refuses
times that do not increase, a gap (a step longer than ``GAP_FACTOR`` times the median step) and
fewer than two samples; `check_values` and `check_quaternion` refuse a sample with a value that
is not a finite number or a zero quaternion. Every refusal is a `TrajectoryError` naming the
source and the sample.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tumble_ros.forecast.planar_state import FloatArray, VehicleState, interpolate_states
from tumble_ros.forecast.vehicle_state import MIN_QUATERNION_NORM

GAP_FACTOR = 5.0
"""A time step longer than this many median steps is a gap in the recording."""

_GAP_RTOL = 1e-9


class TrajectoryError(ValueError):
    """A trajectory file that cannot be used; the message is one line naming the file and row."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A sampled ascent in the ENU world frame (one row per sample, times increasing).

    Attributes
    ----------
    time_s : numpy.ndarray, shape (N,)
        Time since the first sample, s (``time_s[0] == 0``).
    position_m, velocity_m_s : numpy.ndarray, shape (N, 3)
        Centre of mass and its velocity, m and m/s.
    orientation_xyzw : numpy.ndarray, shape (N, 4)
        Attitude quaternions (x, y, z, w), body +x along the nose; normalised.
    angular_velocity_rad_s : numpy.ndarray, shape (N, 3)
        Angular velocity in the world frame, rad/s.
    start_stamp_s : float
        Time of the first sample on the source's clock, s (CSV ``t``; bag header stamp).
    source : str
        Where it was read from.
    labels : tuple of str
        Each sample's place in the source (``line 7`` or ``/vehicle/pose message 12``).
    dropped : int
        Poses of a bag left without a twist near enough in stamp (0 for a CSV).
    """

    time_s: FloatArray
    position_m: FloatArray
    velocity_m_s: FloatArray
    orientation_xyzw: FloatArray
    angular_velocity_rad_s: FloatArray
    start_stamp_s: float = 0.0
    source: str = ""
    labels: tuple[str, ...] = ()
    dropped: int = 0

    def __len__(self) -> int:
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        """Time from the first sample to the last, s."""
        return float(self.time_s[-1] - self.time_s[0])

    def state(self, index: int) -> VehicleState:
        """The sample ``index`` as a vehicle state (stamped with its time since the first)."""
        return VehicleState(
            stamp_s=float(self.time_s[index]),
            position_m=self.position_m[index],
            velocity_m_s=self.velocity_m_s[index],
            orientation_xyzw=self.orientation_xyzw[index],
            angular_velocity_rad_s=self.angular_velocity_rad_s[index],
        )

    def state_at(self, t_s: float) -> VehicleState:
        """The state at ``t_s`` (s since the first sample, within the samples).

        Linear in position, velocity and angular velocity, slerp in attitude
        (`interpolate_states`); a sample's own time gives that sample.

        Raises
        ------
        ValueError
            If ``t_s`` lies outside the samples.
        """
        t = float(t_s)
        if not self.time_s[0] <= t <= self.time_s[-1]:
            raise ValueError(
                f"t = {t:g} s is outside the trajectory [{self.time_s[0]:g}, {self.time_s[-1]:g}]"
            )
        later = int(np.searchsorted(self.time_s, t, side="left"))
        if self.time_s[later] == t:
            return self.state(later)
        return interpolate_states(self.state(later - 1), self.state(later), t)

    def content_hash(self) -> str:
        """SHA-256 (hex) of the samples: equal for equal content, whatever file held it."""
        digest = hashlib.sha256()
        digest.update(np.float64(self.start_stamp_s).tobytes())
        for array in (
            self.time_s,
            self.position_m,
            self.velocity_m_s,
            self.orientation_xyzw,
            self.angular_velocity_rad_s,
        ):
            digest.update(np.ascontiguousarray(array, dtype="<f8").tobytes())
        return digest.hexdigest()


def _check_times(times_s: FloatArray, labels: Sequence[str], where: str) -> None:
    """Refuse times that do not increase, or a step longer than GAP_FACTOR median steps."""
    if times_s.size < 2:
        raise TrajectoryError(
            f"{where}: {'empty trajectory' if times_s.size == 0 else 'only one sample'} "
            "(a study needs at least two samples)"
        )
    steps = np.diff(times_s)
    backwards = np.flatnonzero(steps <= 0.0)
    if backwards.size:
        i = int(backwards[0]) + 1
        raise TrajectoryError(
            f"{where}: times are not increasing at {labels[i]}: t = {times_s[i]:.9g} s "
            f"after t = {times_s[i - 1]:.9g} s at {labels[i - 1]}"
        )
    median = float(np.median(steps))
    # Round-off in the times must not turn a step of exactly GAP_FACTOR medians into a gap.
    gaps = np.flatnonzero(steps > GAP_FACTOR * median * (1.0 + _GAP_RTOL))
    if gaps.size:
        i = int(gaps[0]) + 1
        raise TrajectoryError(
            f"{where}: gap of {steps[i - 1]:.6g} s before {labels[i]} (t = {times_s[i]:.9g} s; "
            f"the median step is {median:.6g} s, a gap is over {GAP_FACTOR:g} times that)"
        )


def trajectory_from_rows(
    where: str,
    times: FloatArray,
    rows: FloatArray,
    labels: list[str],
    start_stamp_s: float,
    dropped: int = 0,
) -> Trajectory:
    """Check the times and build the trajectory from (N, 13) rows (position .. angular rate)."""
    _check_times(times, labels, where)
    quaternions = rows[:, 6:10]
    quaternions = quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)

    def frozen(array: FloatArray) -> FloatArray:
        copy = np.ascontiguousarray(array, dtype=np.float64)
        copy.setflags(write=False)
        return copy

    return Trajectory(
        time_s=frozen(times - times[0]),
        position_m=frozen(rows[:, 0:3]),
        velocity_m_s=frozen(rows[:, 3:6]),
        orientation_xyzw=frozen(quaternions),
        angular_velocity_rad_s=frozen(rows[:, 10:13]),
        start_stamp_s=start_stamp_s,
        source=where,
        labels=tuple(labels),
        dropped=dropped,
    )


def check_values(values: FloatArray, names: Sequence[str], where: str, label: str) -> None:
    """Refuse a sample with a value that is not finite, or a zero quaternion."""
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise TrajectoryError(
            f"{where}: {label} has a value that is not a finite number "
            f"({', '.join(f'{names[i]} = {values[i]}' for i in bad.tolist())})"
        )


def check_quaternion(quaternion: FloatArray, where: str, label: str) -> None:
    """Refuse a zero attitude quaternion (it has no direction to normalise to)."""
    if float(np.linalg.norm(quaternion)) <= MIN_QUATERNION_NORM:
        raise TrajectoryError(f"{where}: {label} has a zero attitude quaternion")
