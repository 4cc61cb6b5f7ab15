"""GNSS fixes, fix velocities and IMU samples, in any order, to the state history's samples.

``sensor_msgs/NavSatFix`` fixes give the position, in the world frame exactly (WGS-84 to ECEF to
the ENU of the origin), with their covariance rotated from the ENU axes at the fix into the
world axes; a fix with ``status < STATUS_FIX`` is noted and not used.
``geometry_msgs/TwistWithCovarianceStamped`` (the receiver's ``fix_velocity``) gives the
velocity in the ENU axes at the fix, rotated the same way. A ``sensor_msgs/Imu`` gives the
attitude and the body rates: its orientation is that of the body relative to the local ENU axes
at the vehicle (an IMU's local level, REP-145), rotated into the world axes; its angular
velocity is in the IMU frame, taken as the body frame. The antenna and the IMU are taken to be
at the centre of mass (no lever arm).

The IMU and the fixes are sampled at the stamp of each fix and of each velocity: a pose is a
fix with the IMU's attitude at its stamp, a twist a velocity with the IMU's rates (and, to put
them in the world frame, its attitude) at its stamp. Between two IMU samples the attitude is
interpolated along the shorter arc and the rates linearly; the ENU axes of a velocity are those
at the vehicle's position at its stamp, interpolated between the fixes around it. Streams may
arrive in any order: a fix or a velocity waits until the samples it needs arrive on both sides
of its stamp (or at it), and is given up (noted) once every stream is ``max_age_s`` past it,
then taking the nearest sample within ``max_age_s`` if there is one.

The readings are :mod:`tumble_ros.forecast.gnss_readings`'s; a bad covariance is noted and the
sample carries none, with the reason. No ROS here; stamps are float seconds.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, TypeVar

import numpy as np
from scipy.spatial.transform import Rotation

from tumble_ros.forecast.covariance import (
    imu_orientation_known,
    local_enu_to_world,
    rotate_covariance,
    translation_block,
)
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.gnss_readings import (
    EnuVelocityReading,
    ImuReading,
    NavSatReading,
    fix_position,
    world_to_geodetic,
)
from tumble_ros.forecast.planar_state import (
    QUATERNION_NORM_TOLERANCE,
    FloatArray,
    StateError,
    quaternion_norm_error,
)
from tumble_ros.forecast.state_history import (
    DEFAULT_MAX_SAMPLES,
    DEFAULT_WINDOW_S,
    RESTART_AFTER,
    StreamLimits,
)
from tumble_ros.forecast.state_samples import PoseSample, TwistSample
from tumble_ros.forecast.state_sources import (
    FIX_TOPIC,
    FIX_VELOCITY_TOPIC,
    IMU_TOPIC,
    STATUS_FIX,
    Converted,
    covariance_or_note,
    rotation_of,
)


@dataclass(frozen=True, eq=False)
class _Imu:
    stamp_s: float
    rotation: Rotation  # body to local ENU
    rates_rad_s: FloatArray  # body frame


@dataclass(frozen=True, eq=False)
class _Fix:
    stamp_s: float
    position_m: FloatArray
    local_to_world: FloatArray
    covariance_m2: FloatArray | None
    covariance_note: str | None


@dataclass(frozen=True, eq=False)
class _Velocity:
    stamp_s: float
    velocity_enu_m_s: FloatArray
    covariance_m2_s2: FloatArray | None  # ENU at the vehicle
    covariance_note: str | None


_Stamped = TypeVar("_Stamped", _Imu, _Fix, _Velocity)
Resolution = Literal["found", "wait", "none"]


def _stamp_of(item: _Imu | _Fix | _Velocity) -> float:
    return item.stamp_s


def _insert(held: deque[_Stamped], item: _Stamped) -> None:
    """Into a deque sorted by stamp; an item with a stamp held replaces it."""
    index = bisect.bisect_left(held, item.stamp_s, key=_stamp_of)
    if index < len(held) and held[index].stamp_s == item.stamp_s:
        held[index] = item
    elif index == len(held):
        held.append(item)
    else:
        held.insert(index, item)


class GnssStateConverter(StreamLimits):
    """Fixes, fix velocities and IMU samples, in any order, to pose and twist samples.

    See the module docstring for the rules. Not thread-safe (the caller serialises access).

    Parameters
    ----------
    origin : GeodeticOrigin
        The world frame's origin.
    max_age_s : float
        ``state.max_age_s``: the farthest an IMU sample or a fix may be from the stamp it is
        used at, s, and how long a fix or velocity waits for them.
    window_s : float, optional
        How far behind the newest sample samples are kept, s.
    max_samples : int, optional
        Most samples kept per stream.

    Raises
    ------
    ValueError
        If a limit is not positive.
    """

    def __init__(
        self,
        origin: GeodeticOrigin,
        max_age_s: float,
        window_s: float = DEFAULT_WINDOW_S,
        max_samples: int = DEFAULT_MAX_SAMPLES,
    ) -> None:
        super().__init__(max_age_s, window_s, max_samples)
        self.origin = origin
        self._imu: deque[_Imu] = deque(maxlen=int(max_samples))
        self._fixes: deque[_Fix] = deque(maxlen=int(max_samples))
        self._waiting_fixes: deque[_Fix] = deque(maxlen=int(max_samples))
        self._waiting_velocities: deque[_Velocity] = deque(maxlen=int(max_samples))
        self._newest_s: float | None = None
        self._held: list[tuple[Callable[[], None], float]] = []
        self.fixes_not_used = 0
        self.imu_refused = 0
        self.given_up = 0
        self.clock_resets = 0

    @property
    def waiting(self) -> int:
        """Fixes and velocities waiting for the samples around their stamp."""
        return len(self._waiting_fixes) + len(self._waiting_velocities)

    def clear(self) -> None:
        """Forget every sample held or waiting (the counters stay)."""
        self._imu.clear()
        self._fixes.clear()
        self._waiting_fixes.clear()
        self._waiting_velocities.clear()
        self._newest_s = None
        self._held.clear()

    # -- input -------------------------------------------------------------------------
    def add_fix(self, reading: NavSatReading, name: str = FIX_TOPIC) -> Converted:
        """A NavSatFix: used (waits for the IMU at its stamp) unless ``status < STATUS_FIX``.

        Raises
        ------
        StateError
            If its position is not finite or out of range (see :func:`fix_position`).
        """
        if int(reading.status) < STATUS_FIX:
            self.fixes_not_used += 1
            return Converted(
                notes=(f"{name}: status {int(reading.status)} is below STATUS_FIX: not used",)
            )
        fix = fix_position(reading, self.origin, name)
        item = _Fix(
            reading.stamp_s,
            fix.position_m,
            fix.local_to_world,
            fix.covariance_m2,
            fix.covariance_note,
        )

        def add() -> None:
            _insert(self._fixes, item)
            _insert(self._waiting_fixes, item)

        return Converted(notes=fix.notes) + self._accept(reading.stamp_s, add, name)

    def add_fix_velocity(
        self, reading: EnuVelocityReading, name: str = FIX_VELOCITY_TOPIC
    ) -> Converted:
        """A velocity in the ENU axes at the vehicle: waits for the IMU and a fix at its stamp."""
        check = translation_block(reading.covariance, f"{name} twist covariance")
        covariance, why, notes = covariance_or_note(check)
        item = _Velocity(reading.stamp_s, reading.velocity_enu_m_s, covariance, why)

        def add() -> None:
            _insert(self._waiting_velocities, item)

        return Converted(notes=notes) + self._accept(reading.stamp_s, add, name)

    def add_imu(self, reading: ImuReading, name: str = IMU_TOPIC) -> Converted:
        """An IMU sample: kept when its orientation and rates are known, else refused (noted).

        Raises
        ------
        StateError
            If its quaternion or rates are not finite, or the quaternion is zero.
        """
        orientation = imu_orientation_known(
            reading.orientation_covariance, f"{name} orientation_covariance"
        )
        if orientation.no_estimate or orientation.status == "bad":
            self.imu_refused += 1
            return Converted(notes=(f"{name}: orientation refused: {orientation.reason}",))
        if reading.angular_velocity_covariance[0] == -1.0:
            self.imu_refused += 1
            return Converted(
                notes=(f"{name}: angular_velocity_covariance element 0 is -1 (no rates): refused",)
            )
        quaternion, rates = reading.orientation_xyzw, reading.angular_velocity_rad_s
        if not (np.all(np.isfinite(quaternion)) and np.all(np.isfinite(rates))):
            raise StateError(
                f"orientation or angular_velocity not finite: {quaternion.tolist()}, "
                f"{rates.tolist()}"
            )
        if float(np.linalg.norm(quaternion)) <= 1e-12:
            raise StateError(f"orientation is a zero quaternion: {quaternion.tolist()}")
        notes: tuple[str, ...] = ()
        if float(quaternion_norm_error(quaternion)) > QUATERNION_NORM_TOLERANCE:
            notes = (f"{name} orientation is not a unit quaternion: normalised",)
        item = _Imu(reading.stamp_s, rotation_of(quaternion), rates)

        def add() -> None:
            _insert(self._imu, item)

        return Converted(notes=notes) + self._accept(reading.stamp_s, add, name)

    def flush(self) -> Converted:
        """Resolve everything still waiting with the samples held (the end of a recording)."""
        return self._resolve(final_before=math.inf)

    # -- internals ---------------------------------------------------------------------
    def _accept(self, stamp_s: float, add: Callable[[], None], name: str) -> Converted:
        """Add a sample unless its stamp is far from the rest (held back; a clock jump)."""
        newest = self._newest_s
        if newest is not None and abs(stamp_s - newest) > self.window_s:
            return self._hold_back(stamp_s, add, name, newest)
        self._held.clear()
        add()
        self._newest_s = stamp_s if newest is None else max(newest, stamp_s)
        self._trim()
        return self._resolve(final_before=self._final_before())

    def _final_before(self) -> float:
        """Fixes and velocities stamped before this are resolved with what is held, s.

        Every stream is then ``max_age_s`` past them; and never later than half the window
        behind the newest sample, before the samples around them are trimmed away.
        """
        assert self._newest_s is not None
        return self._newest_s - min(self._max_age_s, 0.5 * self.window_s)

    def _hold_back(
        self, stamp_s: float, add: Callable[[], None], name: str, newest_s: float
    ) -> Converted:
        """As the state history does: a far stamp is held back until another agrees with it."""
        if self._held and abs(stamp_s - self._held[-1][1]) > self.window_s:
            self._held.clear()
        self._held.append((add, stamp_s))
        if len(self._held) < RESTART_AFTER:
            return Converted(
                notes=(
                    f"{name}: stamp {stamp_s:.9g} s is {abs(stamp_s - newest_s):.3f} s from the "
                    f"newest GNSS/IMU sample (beyond the {self.window_s:g} s history): held "
                    "back, unless the next sample agrees (a clock jump)",
                )
            )
        held, self._held = self._held, []
        self.clear()
        self.clock_resets += 1
        for earlier, stamp in held:
            earlier()
            self._newest_s = stamp if self._newest_s is None else max(self._newest_s, stamp)
        note = Converted(
            notes=(f"{name}: the clock jumped: GNSS/IMU samples restarted from {stamp_s:.9g} s",)
        )
        return note + self._resolve(final_before=self._final_before())

    def _trim(self) -> None:
        assert self._newest_s is not None
        oldest = self._newest_s - self.window_s
        for held in (self._imu, self._fixes):
            while held and held[0].stamp_s < oldest:
                held.popleft()

    def _neighbours(
        self, held: deque[_Stamped], stamp_s: float
    ) -> tuple[_Stamped | None, _Stamped | None, _Stamped | None, bool]:
        """(sample at the stamp, nearest before and after within max_age_s, settled).

        Settled: a sample at or after the stamp is held, so nothing arriving in stamp order
        can change the answer.
        """
        index = bisect.bisect_left(held, stamp_s, key=_stamp_of)
        if index < len(held) and held[index].stamp_s == stamp_s:
            return held[index], None, None, True
        limit = self._max_age_s
        before = held[index - 1] if index > 0 else None
        after = held[index] if index < len(held) else None
        if before is not None and stamp_s - before.stamp_s > limit:
            before = None
        if after is not None and after.stamp_s - stamp_s > limit:
            after = None
        return None, before, after, index < len(held)

    def _imu_at(self, stamp_s: float, final: bool) -> tuple[Resolution, Rotation, FloatArray]:
        """The IMU's attitude (body to local ENU) and body rates at an instant."""
        exact, before, after, settled = self._neighbours(self._imu, stamp_s)
        if exact is not None:
            return "found", exact.rotation, exact.rates_rad_s
        if not (settled or final):
            return "wait", Rotation.identity(), np.zeros(3)
        if before is not None and after is not None:
            fraction = (stamp_s - before.stamp_s) / (after.stamp_s - before.stamp_s)
            # shortest-arc slerp: the relative rotation's vector is at most pi long
            step = (before.rotation.inv() * after.rotation).as_rotvec()
            rotation = before.rotation * Rotation.from_rotvec(fraction * step)
            rates = before.rates_rad_s + fraction * (after.rates_rad_s - before.rates_rad_s)
            return "found", rotation, np.asarray(rates)
        nearest = before if before is not None else after
        if nearest is None:
            return "none", Rotation.identity(), np.zeros(3)
        return "found", nearest.rotation, nearest.rates_rad_s

    def _axes_at(
        self, stamp_s: float, velocity_enu_m_s: FloatArray, final: bool
    ) -> tuple[Resolution, FloatArray]:
        """Rotation from the ENU axes at the vehicle's position at an instant to the world's."""
        exact, before, after, settled = self._neighbours(self._fixes, stamp_s)
        if exact is not None:
            return "found", exact.local_to_world
        if not (settled or final):
            return "wait", np.eye(3)
        if before is not None and after is not None:
            fraction = (stamp_s - before.stamp_s) / (after.stamp_s - before.stamp_s)
            position = before.position_m + fraction * (after.position_m - before.position_m)
        else:
            nearest = before if before is not None else after
            if nearest is None:
                return "none", np.eye(3)
            # Moved on with the velocity itself, put in world axes with the fix's (the axes
            # turn by 1.6e-4 rad per km: a second-order error in the position).
            velocity = nearest.local_to_world @ velocity_enu_m_s
            position = nearest.position_m + (stamp_s - nearest.stamp_s) * velocity
        latitude, longitude, _ = world_to_geodetic(position, self.origin)
        return "found", local_enu_to_world(latitude, longitude, self.origin)

    def _resolve(self, final_before: float) -> Converted:
        """Turn the fixes and velocities whose samples have arrived into poses and twists."""
        poses: list[PoseSample] = []
        twists: list[TwistSample] = []
        notes: list[str] = []
        for fix in list(self._waiting_fixes):
            final = fix.stamp_s < final_before
            status, attitude, _ = self._imu_at(fix.stamp_s, final)
            if status == "wait":
                continue
            self._waiting_fixes.remove(fix)
            if status == "none":
                self.given_up += 1
                notes.append(self._given_up("fix", fix.stamp_s, "no IMU sample"))
                continue
            world_attitude = Rotation.from_matrix(fix.local_to_world) * attitude
            poses.append(
                PoseSample(
                    fix.stamp_s,
                    fix.position_m,
                    world_attitude.as_quat(),
                    fix.covariance_m2,
                    fix.covariance_note,
                )
            )
        for velocity in list(self._waiting_velocities):
            final = velocity.stamp_s < final_before
            imu_status, attitude, rates = self._imu_at(velocity.stamp_s, final)
            axes_status, local_to_world = self._axes_at(
                velocity.stamp_s, velocity.velocity_enu_m_s, final
            )
            if "wait" in (imu_status, axes_status):
                continue
            self._waiting_velocities.remove(velocity)
            if "none" in (imu_status, axes_status):
                self.given_up += 1
                missing = "no IMU sample" if imu_status == "none" else "no fix"
                notes.append(self._given_up("fix velocity", velocity.stamp_s, missing))
                continue
            body_to_world = local_to_world @ attitude.as_matrix()
            covariance = velocity.covariance_m2_s2
            twists.append(
                TwistSample(
                    velocity.stamp_s,
                    local_to_world @ velocity.velocity_enu_m_s,
                    body_to_world @ rates,
                    False,
                    None if covariance is None else rotate_covariance(covariance, local_to_world),
                    velocity.covariance_note,
                )
            )
        return Converted(tuple(poses), tuple(twists), tuple(notes))

    def _given_up(self, what: str, stamp_s: float, missing: str) -> str:
        return (
            f"{what} at {stamp_s:.9g} s: {missing} within state.max_age_s = "
            f"{self._max_age_s:g} s of it: not used"
        )
