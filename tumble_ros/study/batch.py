"""One batch of termination times: their ensemble footprints, as a record of plain arrays.

`compute_batch` runs in a worker (this process, or a Dask worker): for each termination time it
forecasts the debris ensemble and draws its containment polygon exactly as the node does for the
live footprint (`ensemble_footprint`: the same physics, dispersions and ``footprint.*``
settings). Its record is what a checkpoint file holds (:mod:`tumble_ros.study.checkpoints`);
`footprints_from_record` reads the per-time footprints back from one.

The record of a batch of K times of N members (arrays only, no pickles): ``time_index`` (K,)
int64, ``t_s`` (K,), ``position_m`` / ``velocity_m_s`` (K, 3) of the termination state,
``area_m2`` (K,), ``iip_enu_m`` (K, 3) (NaN without one), ``wkb`` (uint8, every footprint's WKB
one after the other) with ``wkb_offsets`` (K + 1,) int64 (an empty slice for no footprint),
``impact_enu_m`` (K, N, 3) (NaN rows for members without an impact), ``impacted`` / ``failed``
(K, N) bool, ``mode`` (K, N) ``<U8`` ("RM" / "OM"), ``solve_time_s`` (K,), ``study_hash`` and
``format`` (`CHECKPOINT_FORMAT`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.live_footprint import FootprintSettings, ensemble_footprint
from tumble_ros.forecast.planar_state import FloatArray
from tumble_ros.forecast.world_fall import mode_counts
from tumble_ros.parameters import ParameterValue
from tumble_ros.physics import FallModel
from tumble_ros.study.spec import CHECKPOINT_FORMAT, Termination

_MODEL_CACHE_SIZE = 4

_MODELS: dict[str, FallModel] = {}


def _model(parameters: Mapping[str, ParameterValue], key: str) -> FallModel:
    """The fall model of a parameter set, built once per process and study."""
    model = _MODELS.get(key)
    if model is None:
        if len(_MODELS) >= _MODEL_CACHE_SIZE:
            _MODELS.clear()
        model = _MODELS[key] = FallModel.from_parameters(parameters)
    return model


def _limit_numba_threads(threads: int) -> None:
    """Run numba's parallel kernels of this thread on at most ``threads`` threads."""
    import numba

    loaded = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    # numba sized its pool from NUMBA_NUM_THREADS when it loaded. A Dask worker's environment is
    # set after its main module is imported, which may already have loaded numba; should the
    # variable differ now, numba's next compilation would try to resize the running pool, which
    # it refuses. So the variable is put back to the pool's size, and the threads limited here.
    os.environ["NUMBA_NUM_THREADS"] = str(loaded)
    numba.set_num_threads(max(1, min(threads, loaded)))


def compute_batch(
    parameters: Mapping[str, ParameterValue],
    ensemble_size: int,
    terminations: Sequence[Termination],
    study_hash: str,
    numba_threads: int | None = None,
) -> dict[str, np.ndarray]:
    """Forecast the ensemble footprint of each termination time; the batch's record.

    Parameters
    ----------
    parameters : mapping
        The study's parameter set.
    ensemble_size : int
        Members per time.
    terminations : sequence of Termination
        The batch.
    study_hash : str
        `SafetyAreaStudy.study_hash` (stored in the record; keys the model cache).
    numba_threads : int, optional
        Threads for numba's parallel kernels in this call (a Dask worker: 1, so that processes
        do not oversubscribe the cores); None leaves numba's setting alone.

    Returns
    -------
    dict of str to numpy.ndarray
        The arrays of the module docstring's record layout.
    """
    if numba_threads is not None:
        _limit_numba_threads(int(numba_threads))
    model = _model(parameters, study_hash)
    dispersions = Dispersions.from_parameters(parameters)
    settings = FootprintSettings.from_parameters(parameters)
    count, size = len(terminations), int(ensemble_size)
    record: dict[str, np.ndarray] = {
        "time_index": np.array([term.index for term in terminations], dtype=np.int64),
        "t_s": np.array([term.t_s for term in terminations], dtype=np.float64),
        "position_m": np.array([term.state.position_m for term in terminations]).reshape(-1, 3),
        "velocity_m_s": np.array([term.state.velocity_m_s for term in terminations]).reshape(-1, 3),
        "area_m2": np.zeros(count),
        "iip_enu_m": np.full((count, 3), np.nan),
        "impact_enu_m": np.empty((count, size, 3)),
        "impacted": np.empty((count, size), dtype=bool),
        "failed": np.empty((count, size), dtype=bool),
        "mode": np.empty((count, size), dtype="<U8"),
        "solve_time_s": np.zeros(count),
    }
    blobs: list[bytes] = []
    for i, term in enumerate(terminations):
        debris = ensemble_footprint(
            model, term.state, dispersions, size, term.seed, settings, term.previous_axis
        )
        polygon = debris.footprint.polygon
        blobs.append(b"" if polygon is None else shapely.to_wkb(polygon))
        record["area_m2"][i] = debris.footprint.area_m2
        if debris.iip_enu_m is not None:
            record["iip_enu_m"][i] = debris.iip_enu_m
        impacts = debris.impacts
        record["impact_enu_m"][i] = impacts.impact_enu_m
        record["impacted"][i] = impacts.impacted
        record["failed"][i] = impacts.failed
        record["mode"][i] = impacts.mode
        record["solve_time_s"][i] = debris.ensemble_time_s + debris.hull_time_s
    record["wkb"] = np.frombuffer(b"".join(blobs), dtype=np.uint8).copy()
    record["wkb_offsets"] = np.cumsum([0, *map(len, blobs)]).astype(np.int64)
    record["study_hash"] = np.array(study_hash)
    record["format"] = np.array(CHECKPOINT_FORMAT)
    return record


@dataclass(frozen=True, eq=False)
class TerminationFootprint:
    """The debris footprint of one termination time.

    Attributes
    ----------
    index : int
        Grid index k.
    t_s : float
        Termination time, s after the trajectory's first sample.
    position_m, velocity_m_s : numpy.ndarray, shape (3,)
        The vehicle's state then, ENU m and m/s.
    polygon : shapely.Polygon or None
        The footprint, ENU east/north m (None when no member landed).
    area_m2 : float
        Its area, m^2.
    iip_enu_m : numpy.ndarray, shape (3,), or None
        The nominal body's impact point, ENU m.
    impact_enu_m : numpy.ndarray, shape (N, 3)
        Every member's impact point (NaN rows without one).
    impacted, failed : numpy.ndarray of bool, shape (N,)
    mode : numpy.ndarray of str, shape (N,)
        Fall mode of each member ("RM" / "OM").
    solve_time_s : float
        Wall time of its ensemble and hull, s.
    """

    index: int
    t_s: float
    position_m: FloatArray
    velocity_m_s: FloatArray
    polygon: Polygon | None
    area_m2: float
    iip_enu_m: FloatArray | None
    impact_enu_m: FloatArray
    impacted: NDArray[np.bool_]
    failed: NDArray[np.bool_]
    mode: NDArray[np.str_]
    solve_time_s: float

    @property
    def size(self) -> int:
        return int(self.impacted.size)

    def mode_counts(self) -> dict[str, int]:
        """Members per fall mode, among those that landed."""
        return mode_counts(self.mode, self.impacted)


def footprints_from_record(record: Mapping[str, np.ndarray]) -> list[TerminationFootprint]:
    """The per-time footprints of a batch record (`compute_batch`, or a checkpoint file)."""
    offsets = record["wkb_offsets"]
    blob = np.asarray(record["wkb"], dtype=np.uint8).tobytes()
    footprints = []
    for i, index in enumerate(record["time_index"].tolist()):
        wkb = blob[int(offsets[i]) : int(offsets[i + 1])]
        polygon = shapely.from_wkb(wkb) if wkb else None
        iip = np.array(record["iip_enu_m"][i])
        footprints.append(
            TerminationFootprint(
                index=int(index),
                t_s=float(record["t_s"][i]),
                position_m=np.array(record["position_m"][i]),
                velocity_m_s=np.array(record["velocity_m_s"][i]),
                polygon=polygon,
                area_m2=float(record["area_m2"][i]),
                iip_enu_m=iip if np.all(np.isfinite(iip)) else None,
                impact_enu_m=np.array(record["impact_enu_m"][i]),
                impacted=np.array(record["impacted"][i], dtype=bool),
                failed=np.array(record["failed"][i], dtype=bool),
                mode=np.array(record["mode"][i]),
                solve_time_s=float(record["solve_time_s"][i]),
            )
        )
    return footprints
