"""The rolling footprint: the union of the per-state footprints of the last seconds of a clock.

No ROS imports: the caller's clock (the node's ROS clock, simulated or not) is told by
`RollingFootprint.advance`.
"""

from __future__ import annotations

import bisect
import math

import shapely
from shapely.geometry import MultiPolygon, Polygon


def _finite_seconds(value: float, name: str) -> float:
    """``value`` as a float, s; ValueError naming ``name`` unless it is finite."""
    seconds = float(value)
    if not math.isfinite(seconds):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return seconds


class RollingFootprint:
    """Union of the per-state footprints of the last ``window_s`` seconds of a clock.

    States are kept sorted by stamp, so a stamp that arrives a little out of order takes its
    place; the window reaches back from the newest stamp seen, so a late state older than the
    window is dropped at once. A state with the stamp of one already held replaces it. At most
    ``max_states`` states are held (the oldest go first), which bounds memory whatever the rate.

    Time follows the caller's clock (the node's ROS clock, simulated or not), told by
    `advance` at every tick: the states older than ``now - window_s`` are dropped even when no
    state is added, and a jump of the clock backwards by more than the window (a simulation
    reset, a replay that loops) empties the union, which would otherwise hold states from
    before the jump and drop every new one as too old.

    Parameters
    ----------
    window_s : float
        How far back the union reaches, s, > 0. May be changed at run time (``window_s = ...``).
    max_states : int
        Cap on the states held, >= 1.

    Raises
    ------
    ValueError
        If ``window_s`` is not positive and finite, or ``max_states`` < 1.
    """

    def __init__(self, window_s: float, max_states: int = 1024) -> None:
        if int(max_states) < 1:
            raise ValueError(f"max_states must be >= 1, got {max_states!r}")
        self._max_states = int(max_states)
        self._stamps: list[float] = []
        self._polygons: list[Polygon | MultiPolygon] = []
        self._newest_s = -math.inf
        self._clock_s: float | None = None
        self._union: Polygon | MultiPolygon | None = None
        self._union_valid = True
        self._window_s = 0.0
        self.window_s = window_s

    @property
    def window_s(self) -> float:
        """How far back the union reaches, s."""
        return self._window_s

    @window_s.setter
    def window_s(self, value: float) -> None:
        window = float(value)
        if not (math.isfinite(window) and window > 0.0):
            raise ValueError(f"window_s must be finite and > 0, got {value!r}")
        self._window_s = window
        self._drop_before(self._newest_s - window)

    @property
    def newest_stamp_s(self) -> float | None:
        """The newest stamp added since the last reset, s (None before the first)."""
        return None if self._newest_s == -math.inf else self._newest_s

    @property
    def clock_s(self) -> float | None:
        """The clock's last reading given to `advance`, s (None before the first)."""
        return self._clock_s

    def __len__(self) -> int:
        return len(self._stamps)

    def add(self, stamp_s: float, polygon: Polygon | MultiPolygon | None) -> None:
        """Add one state's footprint (None or an empty polygon is ignored).

        Parameters
        ----------
        stamp_s : float
            The state's stamp, s.
        polygon : shapely.Polygon or shapely.MultiPolygon or None
            Its footprint, ENU m.

        Raises
        ------
        ValueError
            If the stamp is not finite.
        TypeError
            If the footprint is not a (Multi)Polygon.
        """
        stamp = _finite_seconds(stamp_s, "stamp_s")
        if polygon is None:
            return
        if not isinstance(polygon, Polygon | MultiPolygon):
            raise TypeError(f"footprint must be a Polygon or MultiPolygon, got {polygon!r}")
        if polygon.is_empty:
            return
        self._newest_s = max(self._newest_s, stamp)
        position = bisect.bisect_left(self._stamps, stamp)
        if position < len(self._stamps) and self._stamps[position] == stamp:
            self._polygons[position] = polygon
        else:
            self._stamps.insert(position, stamp)
            self._polygons.insert(position, polygon)
        self._union_valid = False
        self._drop_before(self._newest_s - self._window_s)
        excess = len(self._stamps) - self._max_states
        if excess > 0:
            del self._stamps[:excess], self._polygons[:excess]

    def advance(self, now_s: float) -> bool:
        """Move to the clock's reading ``now_s``: reset after a backward jump, then `prune`.

        Parameters
        ----------
        now_s : float
            The clock, s, on the stamps' time base.

        Returns
        -------
        bool
            True if the clock went back by more than ``window_s`` since the last reading and the
            union was emptied (for the caller to log).

        Raises
        ------
        ValueError
            If ``now_s`` is not finite.
        """
        now = _finite_seconds(now_s, "now_s")
        reset = self._clock_s is not None and now < self._clock_s - self._window_s
        if reset:
            self.clear()
        self._clock_s = now
        self.prune(now)
        return reset

    def prune(self, now_s: float) -> None:
        """Forget the states stamped before ``now_s - window_s``.

        Parameters
        ----------
        now_s : float
            The current time, s, on the stamps' clock.

        Raises
        ------
        ValueError
            If ``now_s`` is not finite.
        """
        now = _finite_seconds(now_s, "now_s")
        self._drop_before(now - self._window_s)

    def clear(self) -> None:
        """Forget every state and the newest stamp (the clock's reading is kept)."""
        self._stamps.clear()
        self._polygons.clear()
        self._newest_s = -math.inf
        self._union, self._union_valid = None, True

    def _drop_before(self, cutoff_s: float) -> None:
        stale = bisect.bisect_left(self._stamps, cutoff_s)
        if stale:
            del self._stamps[:stale], self._polygons[:stale]
            self._union_valid = False

    def union(self) -> Polygon | MultiPolygon | None:
        """The union of the footprints held, ENU m (None when none is held); cached."""
        if not self._union_valid:
            self._union = None
            if self._polygons:
                merged = shapely.union_all(self._polygons)
                if isinstance(merged, Polygon | MultiPolygon) and not merged.is_empty:
                    self._union = merged
                else:  # polygons always unite into polygons; keep the polygonal parts
                    parts = [
                        part
                        for part in shapely.get_parts(merged)
                        if isinstance(part, Polygon) and not part.is_empty
                    ]
                    self._union = MultiPolygon(parts) if parts else None
            self._union_valid = True
        return self._union
