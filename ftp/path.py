"""Cartesian paths followed at constant speed: closed or open polylines, circles.

A path maps time ``t`` in ``[0, duration]`` [s] to task coordinates (the
position part, ``xy`` or ``xyz``) [m]. It is sampled at ``P`` instants
``t_k = k T / (P - 1)`` for the planner.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["CartesianPath", "PolylinePath", "CirclePath"]


class CartesianPath(ABC):
    """Base class: a curve traversed at constant speed in ``duration`` s."""

    duration: float  # [s]

    @abstractmethod
    def position(self, t: np.ndarray | float) -> np.ndarray:
        """Task coordinates at time(s) ``t`` [s] -> (..., d) [m]."""

    @property
    @abstractmethod
    def length(self) -> float:
        """Arc length [m]."""

    def times(self, steps: int) -> np.ndarray:
        """The ``steps`` planner instants ``t_k`` [s], both ends included."""
        return np.linspace(0.0, self.duration, steps)


@dataclass(frozen=True)
class PolylinePath(CartesianPath):
    """Polyline through ``points`` at constant speed.

    Attributes:
        points: Vertices (K, d) [m].
        duration: Traversal time [s].
        closed: Whether a last segment returns to the first point.
    """

    points: np.ndarray
    duration: float
    closed: bool = False

    @cached_property
    def _vertices(self) -> np.ndarray:
        pts = np.asarray(self.points, dtype=float)
        return np.vstack([pts, pts[:1]]) if self.closed else pts

    @cached_property
    def _cumulative(self) -> np.ndarray:
        seg = np.linalg.norm(np.diff(self._vertices, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length(self) -> float:
        """Arc length [m]."""
        return float(self._cumulative[-1])

    def _locate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        cum = self._cumulative
        s = np.clip(np.asarray(t, dtype=float) / self.duration, 0.0, 1.0) * cum[-1]
        idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2)
        return s, idx

    def position(self, t: np.ndarray | float) -> np.ndarray:
        """Task coordinates at time(s) ``t`` [s] -> (..., d) [m]."""
        verts, cum = self._vertices, self._cumulative
        s, idx = self._locate(t)
        seg_len = cum[idx + 1] - cum[idx]
        frac = np.where(seg_len > 0, (s - cum[idx]) / np.where(seg_len > 0, seg_len, 1), 0)
        return verts[idx] + frac[..., None] * (verts[idx + 1] - verts[idx])


@dataclass(frozen=True)
class CirclePath(CartesianPath):
    """Circle traversed ``turns`` times, counter-clockwise about ``normal``.

    Attributes:
        center: Centre (d,) [m].
        radius: Radius [m].
        normal: Unit normal (3,) of the circle's plane (``(0, 0, 1)`` for xy).
        start: A point whose projection on the circle is where it starts.
        duration: Traversal time of all turns [s].
        turns: Number of revolutions.
    """

    center: np.ndarray
    radius: float
    normal: np.ndarray
    start: np.ndarray
    duration: float
    turns: float = 1.0

    def _frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        d = len(self.center)
        c3 = np.zeros(3)
        c3[:d] = self.center
        s3 = np.zeros(3)
        s3[:d] = self.start
        n = np.asarray(self.normal, dtype=float)
        n = n / np.linalg.norm(n)
        u = s3 - c3
        u = u - (u @ n) * n
        u = u / np.linalg.norm(u)
        return c3, u, np.cross(n, u), d

    @property
    def length(self) -> float:
        """Arc length [m]."""
        return float(2 * np.pi * self.radius * self.turns)

    def position(self, t: np.ndarray | float) -> np.ndarray:
        """Task coordinates at time(s) ``t`` [s] -> (..., d) [m]."""
        c3, u, v, d = self._frame()
        phi = 2 * np.pi * self.turns * np.asarray(t, dtype=float) / self.duration
        pts = c3 + self.radius * (np.cos(phi)[..., None] * u + np.sin(phi)[..., None] * v)
        return pts[..., :d]
