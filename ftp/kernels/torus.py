"""Angles on the joint torus: wrapping and distance, compiled helpers."""

from __future__ import annotations

import math

import numpy as np

from .jit import inline

__all__ = ["wrap", "torus_distance"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi


@inline
def wrap(angle: float) -> float:  # pragma: no cover - compiled
    """:math:`((x + \\pi) \\bmod 2\\pi) - \\pi`, float ``%`` as numpy computes it."""
    return (angle + _PI) % _TWO_PI - _PI


@inline
def torus_distance(x: np.ndarray, y: np.ndarray) -> float:  # pragma: no cover - compiled
    """:math:`\\lVert \\mathrm{wrap}(x - y) \\rVert` of two postures."""
    acc = 0.0
    for k in range(x.shape[0]):
        d = wrap(x[k] - y[k])
        acc += d * d
    return math.sqrt(acc)
