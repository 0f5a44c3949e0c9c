"""Joint angles on the torus: one wrapping convention for the whole package.

Revolute joints live on the circle, so postures live on the torus
:math:`T^n`; ``ftp`` keeps angles in :math:`[-\\pi, \\pi)` and takes
differences of angles wrapped into the same interval.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TWO_PI", "wrap"]

TWO_PI = 2.0 * np.pi


def wrap(angles: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] into :math:`[-\\pi, \\pi)`: :math:`((x + \\pi) \\bmod 2\\pi) - \\pi`."""
    return (np.asarray(angles) + np.pi) % TWO_PI - np.pi
