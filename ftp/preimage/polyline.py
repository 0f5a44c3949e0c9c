"""Polyline representation of a one-dimensional preimage (r = 1).

The preimage :math:`\\Sigma(p) = \\{\\theta \\in T^n \\mid f(\\theta) = p\\}` of a
point for an arm with one degree of redundancy is a union of closed curves on
the torus. Each curve (component) is kept as a closed polyline of postures
sampled at (nearly) uniform joint-space arc length, so the topology (which
samples are neighbours, how many components there are) is explicit. Angles are
wrapped into :math:`[-\\pi, \\pi)` and differences are taken on the torus.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["Preimage", "wrap"]

TWO_PI = 2.0 * np.pi


def _box(angles: np.ndarray) -> np.ndarray:
    """Angles mapped into the periodic box [0, 2 pi) of the k-d tree."""
    out = np.mod(angles, TWO_PI)
    out[out >= TWO_PI] = 0.0  # mod can round up to exactly 2 pi
    return out


def wrap(angles: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] into :math:`[-\\pi, \\pi)`."""
    return (np.asarray(angles) + np.pi) % TWO_PI - np.pi


@dataclass
class Preimage:
    """Closed polylines approximating :math:`\\Sigma(p)`.

    Attributes:
        postures: Samples (N, n) [rad], components stored one after another.
        offsets: Component ``c`` is ``postures[offsets[c]:offsets[c + 1]]``.
        alpha: Preimage parameter of each sample in :math:`[0, 2\\pi)` [rad]:
            arc-length fraction along its component from sample 0.
        closed: Whether each component is a closed loop.
    """

    postures: np.ndarray
    offsets: np.ndarray
    alpha: np.ndarray
    closed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @classmethod
    def from_loops(cls, loops: list[np.ndarray], closed: list[bool] | None = None) -> Preimage:
        """Build from a list of component polylines, each (M_c, n)."""
        closed = [True] * len(loops) if closed is None else closed
        offsets = np.concatenate([[0], np.cumsum([len(lp) for lp in loops])]).astype(int)
        alphas = [_arc_alpha(lp, c) for lp, c in zip(loops, closed)]
        return cls(
            postures=wrap(np.vstack(loops)),
            offsets=offsets,
            alpha=np.concatenate(alphas),
            closed=np.asarray(closed, dtype=bool),
        )

    @property
    def size(self) -> int:
        """Number of samples."""
        return len(self.postures)

    @property
    def n_components(self) -> int:
        """Number of disjoint components."""
        return len(self.offsets) - 1

    def component(self, c: int) -> np.ndarray:
        """Samples of component ``c``."""
        return self.postures[self.offsets[c] : self.offsets[c + 1]]

    @cached_property
    def component_of(self) -> np.ndarray:
        """Component index of every sample (N,)."""
        return np.repeat(np.arange(self.n_components), np.diff(self.offsets))

    @cached_property
    def next_index(self) -> np.ndarray:
        """Index of the following sample along its component (-1 at an open end)."""
        idx = np.arange(self.size) + 1
        ends = self.offsets[1:] - 1
        idx[ends] = np.where(self.closed, self.offsets[:-1], -1)
        return idx

    @cached_property
    def prev_index(self) -> np.ndarray:
        """Index of the preceding sample along its component (-1 at an open end)."""
        idx = np.arange(self.size) - 1
        starts = self.offsets[:-1]
        idx[starts] = np.where(self.closed, self.offsets[1:] - 1, -1)
        return idx

    @cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(_box(self.postures), boxsize=TWO_PI)

    def nearest(self, q_batch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest sample on the torus: (distances [rad], indices)."""
        dist, idx = self._tree.query(_box(np.asarray(q_batch, dtype=float)))
        return dist, idx

    def locate(self, q_batch: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Closest point of the polyline to each posture.

        The closest point lies on one of the two segments around the nearest
        sample; it is returned as the segment's end samples ``a``, ``b`` and
        the fraction ``s`` in [0, 1] from ``a`` to ``b``.

        Args:
            q_batch: Postures (K, n) [rad].

        Returns:
            ``(a, b, s, distance)``, each (K,); distance in [rad].
        """
        _, i = self.nearest(q_batch)
        best = None
        for other in (self.next_index[i], self.prev_index[i]):
            valid = other >= 0
            j = np.where(valid, other, i)
            d = wrap(q_batch - self.postures[i])
            v = wrap(self.postures[j] - self.postures[i])
            vv = np.einsum("ki,ki->k", v, v)
            s = np.clip(np.einsum("ki,ki->k", d, v) / np.where(vv > 0, vv, 1.0), 0.0, 1.0)
            s = np.where(valid, s, 0.0)
            dist = np.linalg.norm(d - s[:, None] * v, axis=1)
            if best is None:
                best = (i.copy(), j, s, dist)
            else:
                take = dist < best[3]
                best = (
                    best[0],
                    np.where(take, j, best[1]),
                    np.where(take, s, best[2]),
                    np.where(take, dist, best[3]),
                )
        assert best is not None
        return best

    def segment_lengths(self) -> np.ndarray:
        """Length [rad] of the segment from each sample to the next (0 at ends)."""
        nxt = self.next_index
        valid = nxt >= 0
        lengths = np.zeros(self.size)
        lengths[valid] = np.linalg.norm(
            wrap(self.postures[nxt[valid]] - self.postures[valid]), axis=1
        )
        return lengths


def unwrap_loop(loop: np.ndarray) -> np.ndarray:
    """Make a polyline continuous in :math:`R^n` by accumulating wrapped steps."""
    steps = wrap(np.diff(loop, axis=0))
    return np.vstack([loop[:1], loop[:1] + np.cumsum(steps, axis=0)])


def _arc_alpha(loop: np.ndarray, closed: bool) -> np.ndarray:
    """Arc-length parameter in [0, 2 pi) of each vertex of a polyline."""
    if len(loop) == 1:
        return np.zeros(1)
    steps = np.linalg.norm(wrap(np.diff(loop, axis=0)), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    total = cum[-1] + (np.linalg.norm(wrap(loop[0] - loop[-1])) if closed else 0.0)
    return TWO_PI * cum / max(total, 1e-12)


def resample(loop: np.ndarray, closed: bool, spacing: float) -> np.ndarray:
    """Resample a polyline at uniform arc length, keeping its first vertex.

    Args:
        loop: Vertices (M, n) [rad].
        closed: Whether the last vertex connects back to the first.
        spacing: Target spacing [rad].

    Returns:
        New vertices (M', n), wrapped, with ``M' >= 8``.
    """
    pts = unwrap_loop(loop)
    if closed:
        pts = np.vstack([pts, pts[-1] + wrap(loop[0] - loop[-1])])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    count = max(8, int(np.ceil(total / spacing)))
    s_new = np.linspace(0.0, total, count, endpoint=not closed)
    out = np.empty((count, loop.shape[1]))
    for col in range(loop.shape[1]):
        out[:, col] = np.interp(s_new, cum, pts[:, col])
    return wrap(out)
