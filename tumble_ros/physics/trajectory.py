"""The recorded trajectory of a planar fall, and its continuous extension (also the 3-D one's)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dormand_prince import hermite_samples


def hermite_resample(
    t_s: np.ndarray,
    state: np.ndarray,
    derivative: np.ndarray,
    max_interval_s: float,
    with_derivative: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A recorded fall at its step times plus enough points between them that no two
    consecutive samples are more than ``max_interval_s`` apart, on the cubic Hermite spline of
    the states and their derivatives (the integrator's own interpolant).

    Parameters
    ----------
    t_s : numpy.ndarray, shape (n,)
        Step times, s, non-decreasing (a zero-length polish step is dropped).
    state, derivative : numpy.ndarray, shape (n, k)
        The model's state vectors at those times and their time derivatives.
    max_interval_s : float
        Largest interval between samples, s (> 0).
    with_derivative : bool, optional
        Also evaluate the spline's derivative (None in its place otherwise).

    Returns
    -------
    (fine_t, state, derivative)
        The sample times, s, and the spline's states and derivatives there.
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    # each step [t0, t1] in `count` equal parts, as np.linspace(t0, t1, count + 1)[1:]: the
    # same arithmetic (k * step + t0), and each step's last sample exactly t1
    spans = np.diff(t_s)
    counts = np.maximum(1, np.ceil(spans / max_interval_s)).astype(np.int64)
    step_of = np.repeat(np.arange(spans.size), counts)
    ends = np.cumsum(counts)
    k = np.arange(1, step_of.size + 1) - np.repeat(ends - counts, counts)
    inner = k * (spans / counts)[step_of] + t_s[:-1][step_of]
    inner[ends - 1] = t_s[1:]
    fine_t = np.concatenate([t_s[:1], inner])
    keep = np.concatenate([[True], spans > 0.0])  # a zero-length polish step
    width = state.shape[1]
    values = np.empty((fine_t.size, width))
    slopes = np.empty((fine_t.size if with_derivative else 0, width))
    hermite_samples(
        np.ascontiguousarray(t_s[keep]),
        np.ascontiguousarray(state[keep], dtype=np.float64),
        np.ascontiguousarray(derivative[keep], dtype=np.float64),
        fine_t,
        values,
        slopes,
    )
    return fine_t, values, slopes if with_derivative else None


@dataclass(frozen=True)
class Trajectory:
    """A recorded fall, one row per accepted step (planar, world z).

    ``derivative`` holds d(state)/dt at each row, so :meth:`resampled` can evaluate the
    integrator's cubic Hermite continuous extension between steps.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    z_m: np.ndarray
    vx_m_s: np.ndarray
    vz_m_s: np.ndarray
    alpha_rad: np.ndarray
    attitude_rad: np.ndarray
    state: np.ndarray  # the model's own state vectors, (n, 6)
    derivative: np.ndarray | None = None  # d(state)/dt, (n, 6)
    model: str = "exact"

    def resampled(self, max_interval_s: float) -> Trajectory:
        """The same fall at the step times plus enough points between them that no two
        consecutive samples are more than ``max_interval_s`` apart (cubic Hermite)."""
        if self.derivative is None or self.t_s.size < 2 or not max_interval_s > 0.0:
            return self
        fine_t, state, rate = hermite_resample(
            self.t_s, self.state, self.derivative, max_interval_s
        )
        assert rate is not None
        if self.model == "exact":
            gamma = np.unwrap(np.arctan2(state[:, 3], state[:, 2]))
            # anchor the unwrapped flight-path angle on the recorded alpha at release
            gamma += (state[0, 4] - self.alpha_rad[0]) - gamma[0]
            alpha = state[:, 4] - gamma
            attitude = state[:, 4]
        else:
            alpha = state[:, 2]
            attitude = state[:, 5] + state[:, 2]
        return Trajectory(
            t_s=fine_t,
            x_m=state[:, 0],
            z_m=state[:, 1],
            vx_m_s=rate[:, 0],
            vz_m_s=rate[:, 1],
            alpha_rad=alpha,
            attitude_rad=attitude,
            state=state,
            derivative=rate,
            model=self.model,
        )
