"""The footprint worker process: the rolling footprint computed apart from the node.

The rolling footprint (:mod:`tumble_ros.node.footprint_worker`: the ensemble around the state
of a tick, its containment polygon, the union over the window, the GeoJSON) is the node's
heaviest computation: with ``footprint.ensemble_size`` in the thousands it keeps a processor busy
for a large part of every period, and most of it is Python (sampling, polygons, the union, the
GeoJSON) that would hold the node's interpreter lock. It runs in a process of its own, so that
the termination path never waits for it, neither for the lock nor behind it.

The node starts it with the ``spawn`` method of :mod:`multiprocessing`: a fresh interpreter,
never a ``fork`` of the node's process, whose DDS threads and their locks a forked child would
inherit in whatever state they were. It runs in the background (`lower_priority`: Linux's
``SCHED_IDLE`` policy, and the largest nice value), so that a thread of the node that wakes
takes a processor from it at once, but never starves (`StarvationGuard`, run by the node's
client); its parallel kernels use one processor fewer than the machine has (`worker_threads`);
it imports no ROS. It holds the rolling union; :func:`serve` answers requests on a
pipe, one at a time:

- a configuration (:class:`~tumble_ros.node.footprint_worker.FootprintConfig`: plain picklable
  data, the model with its loaded tables, the ensemble, the footprint settings, the origin),
  sent when it changes. The first one is also the worker's warm-up: one small refresh of the
  paper's first base configuration, answered with its result, which the node publishes through
  its real output path while ``configure`` runs (the lifecycle publishers drop it), so that
  every stage has had its first pass;
- a refresh (:class:`RefreshRequest`: the state at the tick, its look-ahead, the tick's stamp,
  the configuration's version, the alarm's latest times to violation), answered with a
  :class:`LiveUpdate`: what the node publishes, and small (the outline, the drag-aware IIP, the
  rolling footprint's polygon, the decisions, the GeoJSON text), not the ensemble.

The node's side (the ticks, the answers, restarts) is :mod:`tumble_ros.node.live_worker`.
"""

from __future__ import annotations

import math
import os
import time
import traceback
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from pathlib import Path

import numba
import numpy as np
from shapely.geometry import MultiPolygon, Polygon

from tumble_ros.forecast.live_footprint import FootprintTracker
from tumble_ros.forecast.planar_state import (
    FloatArray,
    StateError,
    VehicleState,
    quaternion_from_heading_pitch,
)
from tumble_ros.forecast.state_history import StateAtInstant
from tumble_ros.node.footprint_worker import (
    MIN_WINDOW_S,
    FootprintConfig,
    FootprintUpdate,
    compute_update,
)
from tumble_ros.node.live_decisions import RefreshDecisions
from tumble_ros.physics.fall import BASE_CONFIGURATION

#: How much nicer than the node the worker process runs: the most there is (besides its
#: ``SCHED_IDLE`` policy, `lower_priority`), so that its ensembles lose a contended processor to
#: the node's threads (docs/node.md).
WORKER_NICENESS = 19
#: A refresh that got less than this share of a processor over `STARVATION_WINDOW_S` is starved
#: (`StarvationGuard`).
STARVED_SHARE = 0.2
STARVATION_WINDOW_S = 1.0
#: Members of the worker's warm-up refresh: enough to load the batch kernel and run every stage.
WARM_UP_MEMBERS = 16


# --------------------------------------------------------------------------------------------
# What crosses the pipe
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LiveUpdate:
    """One refresh as the node publishes it (plain data).

    Attributes
    ----------
    seq : int
        The refresh's number, from 1.
    stamp_s : float
        The state's instant, s (ROS clock): the stamp of every message of the refresh.
    tick_stamp_s : float
        The tick it was computed for, s (ROS clock).
    iip_drag_enu_m : numpy.ndarray, shape (3,), or None
        The drag-aware IIP: the nominal body's impact point (member 0), world frame, m.
    iip_drag_fall_time_s : float or None
        Its fall time, s.
    outline_enu_m : numpy.ndarray, shape (n, 2)
        One ring around the rolling footprint, m (`footprint_outline`).
    footprint_enu : shapely.Polygon or shapely.MultiPolygon or None
        The rolling footprint itself, world ENU east/north m.
    ground_altitude_m : float
        World z of the ground, m.
    geojson : str
        The FeatureCollection (RFC 7946), compact JSON.
    refresh_time_s : float
        Wall time of the computation in the worker, s.
    states_in_window : int
        States whose footprints the rolling union holds.
    ensemble_size : int
        Members of the refresh's ensemble.
    config_version : int
        The configuration it was made with.
    decisions : RefreshDecisions
        The vacuum IIP of the state, the limits, the risk and the footprint's claim.
    reset : bool
        Whether the tick's clock had gone back by more than the window, emptying the union.
    """

    seq: int
    stamp_s: float
    tick_stamp_s: float
    iip_drag_enu_m: FloatArray | None
    iip_drag_fall_time_s: float | None
    outline_enu_m: FloatArray
    footprint_enu: Polygon | MultiPolygon | None
    ground_altitude_m: float
    geojson: str
    refresh_time_s: float
    states_in_window: int
    ensemble_size: int
    config_version: int
    decisions: RefreshDecisions
    reset: bool = False

    @classmethod
    def of(cls, update: FootprintUpdate, config_version: int) -> LiveUpdate:
        return cls(
            seq=update.seq,
            stamp_s=update.stamp_s,
            tick_stamp_s=update.started_stamp_s,
            iip_drag_enu_m=update.iip_drag_enu_m,
            iip_drag_fall_time_s=update.iip_drag_fall_time_s,
            outline_enu_m=update.outline_enu_m,
            footprint_enu=update.refresh.rolling,
            ground_altitude_m=update.ground_altitude_m,
            geojson=update.geojson,
            refresh_time_s=update.refresh_time_s,
            states_in_window=update.refresh.states_in_window,
            ensemble_size=update.refresh.current.impacts.size,
            config_version=config_version,
            decisions=update.decisions,
            reset=update.reset,
        )


@dataclass(frozen=True)
class RefreshRequest:
    """A tick: the state to compute (and its look-ahead), the configuration's version, the
    alarm's latest times to violation by area (s), and the test-only fault."""

    seq: int
    config_version: int
    lookup: StateAtInstant
    tick_stamp_s: float
    inject_fault: bool = False
    lead: VehicleState | None = None
    times_to_violation: tuple[tuple[str, float | None], ...] = ()


# --------------------------------------------------------------------------------------------
# The worker process
# --------------------------------------------------------------------------------------------


def warm_up_state() -> StateAtInstant:
    """The paper's first base configuration as a state at t = 0 (the warm-up's)."""
    base = BASE_CONFIGURATION
    theta = base.alpha0_rad + base.gamma0_rad
    velocity = base.speed_m_s * np.array(
        [math.cos(base.gamma0_rad), 0.0, math.sin(base.gamma0_rad)]
    )
    state = VehicleState(
        stamp_s=0.0,
        position_m=np.array([0.0, 0.0, base.z0_m]),
        velocity_m_s=velocity,
        orientation_xyzw=quaternion_from_heading_pitch(0.0, theta),
        angular_velocity_rad_s=np.zeros(3),
    )
    return StateAtInstant(state, 0.0, "sample", (0.0,), (0.0,), False, 0.0)


class _Engine:
    """The worker's state: the configuration and the rolling union."""

    def __init__(self) -> None:
        self.version = 0
        self.config: FootprintConfig | None = None
        self._tracker: FootprintTracker | None = None
        self._union_key: str | None = None
        self._previous_axis: FloatArray | None = None

    def configure(self, version: int, config: FootprintConfig) -> None:
        self.version, self.config = version, config

    def _tracker_for(self, config: FootprintConfig) -> FootprintTracker:
        if self._tracker is None or config.union_key != self._union_key:
            # Anything a held footprint depends on changed: never mix two definitions.
            self._tracker = FootprintTracker(max(config.settings.window_s, MIN_WINDOW_S))
            self._union_key = config.union_key
        return self._tracker

    def warm_up(self) -> LiveUpdate:
        """One small refresh of the base configuration, on a union of its own."""
        assert self.config is not None
        config = replace(
            self.config, settings=replace(self.config.settings, ensemble_size=WARM_UP_MEMBERS)
        )
        lookup = warm_up_state()
        update = compute_update(config, FootprintTracker(1.0), lookup, 0, 0.0, lambda: 0.0)
        return LiveUpdate.of(update, self.version)

    def refresh(self, request: RefreshRequest) -> LiveUpdate:
        config = self.config
        if config is None:
            raise RuntimeError("refresh before any configuration")
        if request.inject_fault:
            from tumble_ros.node.guard import InjectedFaultError

            raise InjectedFaultError("injected fault at footprint_process (debug.inject_fault)")
        began = time.monotonic()
        update = compute_update(
            config,
            self._tracker_for(config),
            request.lookup,
            request.seq,
            request.tick_stamp_s,
            # The worker has no ROS clock: the computation's end is the tick plus its wall time.
            lambda: request.tick_stamp_s + (time.monotonic() - began),
            self._previous_axis,
            lead=request.lead,
            times=dict(request.times_to_violation),
        )
        nominal = update.refresh.current.members.nominal
        if update.reset:
            self._previous_axis = None  # a new run (the clock went back): not its axis
        if nominal.plane_source in ("velocity", "body_axis"):
            self._previous_axis = np.array(nominal.plane_axis)
        return LiveUpdate.of(update, self.version)


def lower_priority(niceness: int) -> str:
    """Run this process (and the threads it starts) in the background: Linux's ``SCHED_IDLE``
    policy where it has one, at ``niceness`` in any case.

    A thread of the node that wakes preempts a ``SCHED_IDLE`` task at once; a task that is only
    niced keeps the processor to the end of its time slice first (EEVDF's run to parity: a few
    milliseconds, at every wake-up of the termination path). Returns what was done.
    """
    done = []
    if niceness > 0 and hasattr(os, "nice"):
        try:
            os.nice(niceness)
            done.append(f"nice {niceness}")
        except OSError:  # not permitted here: the node's priority
            pass
    if hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_IDLE"):
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
            done.append("SCHED_IDLE")
        except OSError:
            pass
    return ", ".join(done) or "the node's priority"


def set_background(pid: int, background: bool) -> bool:
    """Put every thread of process ``pid`` under ``SCHED_IDLE`` (``background``) or back under
    the normal policy (its nice value stays); False where that cannot be done."""
    if not (hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_IDLE")):
        return False
    policy = os.SCHED_IDLE if background else os.SCHED_OTHER
    try:
        tasks = [int(task.name) for task in Path(f"/proc/{pid}/task").iterdir()]
    except OSError:
        return False
    done = False
    for task in tasks:
        try:
            os.sched_setscheduler(task, policy, os.sched_param(0))
            done = True
        except OSError:  # gone meanwhile, or not permitted
            pass
    return done


def process_cpu_s(pid: int) -> float:
    """Processor time process ``pid`` has used so far (all its threads), s; 0 when unknown."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def process_runnable(pid: int) -> bool:
    """Whether a thread of process ``pid`` is running or waiting for a processor (state ``R``
    in ``/proc/<pid>/task/*/stat``); False when unknown."""
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except OSError:
        return False
    for task in tasks:
        try:
            state = (task / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state == "R":
            return True
    return False


class HangWatch:
    """Tells a hung worker from a slow or a starved one.

    A refresh is hung when the worker has made no progress for `stalled_s`: in that time it
    used no processor time and was never seen runnable (blocked, not waiting for a processor);
    or when it used more than `runaway_cpu_s` of processor time on the one refresh (a loop
    that does not end). A worker that waits its turn for a processor taken by other work
    (runnable, as a ``SCHED_IDLE`` worker on a saturated machine is) is not hung, however long
    it waits: killing it would only throw its work away. The caller polls `hung` while a
    refresh is in the making.

    Parameters
    ----------
    pid : int
        The worker process.
    stalled_s : float
        How long without progress is a hang, s.
    runaway_cpu_s : float
        Processor time one refresh may use before it is taken for a runaway, s.
    """

    def __init__(self, pid: int, stalled_s: float, runaway_cpu_s: float) -> None:
        self.pid = pid
        self.stalled_s = stalled_s
        self.runaway_cpu_s = runaway_cpu_s
        self._started_cpu: float | None = None
        self._last_cpu = 0.0
        self._progress_at = 0.0

    def start(self) -> None:
        """A refresh was handed to the worker."""
        cpu = process_cpu_s(self.pid)
        self._started_cpu = self._last_cpu = cpu
        self._progress_at = time.monotonic()

    def stop(self) -> None:
        """The refresh was answered (or given up)."""
        self._started_cpu = None

    def hung(self) -> bool:
        """Whether the refresh in progress is hung (False when none is)."""
        if self._started_cpu is None:
            return False
        now, cpu = time.monotonic(), process_cpu_s(self.pid)
        if cpu - self._started_cpu > self.runaway_cpu_s:
            return True
        if cpu > self._last_cpu or process_runnable(self.pid):
            self._last_cpu, self._progress_at = cpu, now
            return False
        return now - self._progress_at > self.stalled_s


class StarvationGuard:
    """Keeps a worker that runs in the background from starving while it computes.

    Under ``SCHED_IDLE`` the worker gets only the processors' idle time: none on a machine busy
    with other work. When a refresh has been in the making for longer than its patience (the
    caller's: several periods) and got less than `STARVED_SHARE` of a processor over the last
    `STARVATION_WINDOW_S`, the worker's threads go back to the normal policy (at nice 19: a small
    share, but a share) until the refresh is answered. A refresh that is merely slow, or late
    only for a moment, is left in the background.

    Parameters
    ----------
    pid : int
        The worker process.
    """

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.promoted = False
        self._mark: tuple[float, float] | None = None

    def check(self, busy_s: float | None, patience_s: float = 0.0) -> bool:
        """Look at the worker: ``busy_s``, how long the refresh in progress has been in the
        making, s (None: none in progress); True when it was just given the normal policy."""
        busy = busy_s is not None
        if not busy:
            if self.promoted:
                set_background(self.pid, True)
                self.promoted = False
            self._mark = None
            return False
        now, cpu = time.monotonic(), process_cpu_s(self.pid)
        if self._mark is None:
            self._mark = (now, cpu)
            return False
        began, used = self._mark
        if now - began < STARVATION_WINDOW_S:
            return False
        self._mark = (now, cpu)
        if self.promoted or (cpu - used) / (now - began) >= STARVED_SHARE:
            return False
        if busy_s is not None and busy_s < patience_s:
            return False
        self.promoted = set_background(self.pid, False)
        return self.promoted


def worker_threads() -> int:
    """Threads of the worker's parallel kernels: one processor fewer than numba's pool, at least
    one, so that the worker never takes every processor from the node (docs/node.md)."""
    return max(1, int(numba.config.NUMBA_NUM_THREADS) - 1)  # type: ignore[attr-defined]


def serve(connection: Connection, niceness: int) -> None:
    """The worker process: answer the node's requests until told to stop or the pipe closes.

    Requests: ``("config", version, FootprintConfig)`` (the first is answered with
    ``("ready", pid, warm-up LiveUpdate, seconds)``), ``("refresh", RefreshRequest)``
    (answered with ``("update", LiveUpdate)``, ``("skipped", seq, reason)`` or
    ``("failed", seq, text, traceback)``), ``("stop",)``.
    """
    numba.set_num_threads(worker_threads())
    lower_priority(niceness)
    engine = _Engine()
    ready = False
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):  # the node is gone
            return
        kind = message[0]
        if kind == "stop":
            return
        if kind == "config":
            engine.configure(message[1], message[2])
            if not ready:
                began = time.perf_counter()
                warm = engine.warm_up()
                connection.send(("ready", os.getpid(), warm, time.perf_counter() - began))
                ready = True
            continue
        request: RefreshRequest = message[1]
        try:
            connection.send(("update", engine.refresh(request)))
        except StateError as exc:
            connection.send(("skipped", request.seq, f"unusable vehicle state: {exc}"))
        except Exception as exc:  # the worker outlives any one refresh; the node records it
            connection.send(
                ("failed", request.seq, f"{type(exc).__name__}: {exc}", traceback.format_exc())
            )
