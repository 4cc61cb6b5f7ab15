"""The array types every layer of tumble_ros annotates with (one definition, imported everywhere)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: A numpy array of float64, of any shape (the docstrings give the shape and the unit).
FloatArray = NDArray[np.float64]

__all__ = ["FloatArray"]
