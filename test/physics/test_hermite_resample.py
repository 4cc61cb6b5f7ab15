"""The recorded fall's continuous extension (`trajectory.hermite_resample`).

A cubic Hermite spline reproduces a cubic exactly, so samples of a cubic and its derivative at
uneven knots (with a zero-length polish step among them) must give the cubic and its derivative
at every fine sample, to rounding (1e-9 of values of order 1e3). The fine times are those of
``np.linspace`` over each step, exactly.
"""

from __future__ import annotations

import math

import numpy as np

from tumble_ros.physics.trajectory import hermite_resample


def _cubic(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    coefficients = np.array([[3.0, -2.0, 0.5, 0.25], [-1.0, 4.0, -0.75, 0.125]])  # per column
    powers = np.stack([np.ones_like(t), t, t * t, t**3], axis=1)
    slopes = np.stack([np.zeros_like(t), np.ones_like(t), 2.0 * t, 3.0 * t * t], axis=1)
    return powers @ coefficients.T, slopes @ coefficients.T


def test_a_cubic_is_reproduced_at_linspace_times_of_each_step() -> None:
    rng = np.random.default_rng(3)
    knots = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 1.5, 30))])
    knots = np.insert(knots, 12, knots[12])  # a zero-length polish step
    values, slopes = _cubic(knots)
    fine_t, fine, fine_slopes = hermite_resample(knots, values, slopes, 0.07)

    expected_t = [knots[:1]]
    for t0, t1 in zip(knots[:-1], knots[1:], strict=True):
        count = max(1, math.ceil((t1 - t0) / 0.07))
        expected_t.append(np.linspace(t0, t1, count + 1)[1:])
    np.testing.assert_array_equal(fine_t, np.concatenate(expected_t))
    assert np.all(np.diff(fine_t) <= 0.07 + 1e-12)

    exact, exact_slopes = _cubic(fine_t)
    np.testing.assert_allclose(fine, exact, rtol=0, atol=1e-9)
    assert fine_slopes is not None
    np.testing.assert_allclose(fine_slopes, exact_slopes, rtol=0, atol=1e-9)

    _, alone, none = hermite_resample(knots, values, slopes, 0.07, with_derivative=False)
    assert none is None
    np.testing.assert_array_equal(alone, fine)
