"""Angle wrapping, in one place. Angles are radians throughout navkit."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles [rad] to the half-open interval [-pi, pi). Any shape in, same shape out."""
    a = np.asarray(angle, dtype=float)
    wrapped: NDArray[np.float64] = (a + np.pi) % (2.0 * np.pi) - np.pi
    return wrapped
