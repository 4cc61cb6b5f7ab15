"""The recorded trajectory of a planar fall, and its continuous extension (also the 3-D one's)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def hermite_resample(
    t_s: np.ndarray, state: np.ndarray, derivative: np.ndarray, max_interval_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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

    Returns
    -------
    (fine_t, state, derivative)
        The sample times, s, and the spline's states and derivatives there.
    """
    from scipy.interpolate import CubicHermiteSpline

    pieces = [t_s[:1]]
    for t0, t1 in zip(t_s[:-1], t_s[1:], strict=True):
        count = max(1, int(math.ceil((t1 - t0) / max_interval_s)))
        pieces.append(np.linspace(t0, t1, count + 1)[1:])
    fine_t = np.concatenate(pieces)
    keep = np.concatenate([[True], np.diff(t_s) > 0.0])  # a zero-length polish step
    spline = CubicHermiteSpline(t_s[keep], state[keep], derivative[keep], axis=0)
    return fine_t, spline(fine_t), spline.derivative()(fine_t)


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
