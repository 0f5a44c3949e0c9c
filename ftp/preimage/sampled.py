"""Sampled preimages for any redundancy: postures on the manifold and a neighbour graph.

For redundancy r the preimage :math:`\\Sigma(p)` is an r-manifold; tracing it
exhaustively at spacing h costs :math:`(1/h)^r` samples (the polylines and
meshes stop at r = 2). A :class:`PreimageSampled` keeps N postures on
:math:`f(\\theta) = p`, spread by farthest-point selection
(:func:`farthest_points`), and a neighbour graph on them
(:func:`neighbour_edges`): each sample is joined to its k nearest samples
within a radius when a short continuation along the manifold between them
succeeds (the chord's interior points projected back onto
:math:`f(\\theta) = p` stay close to the chord). The graph's components stand
for the preimage's components, its edges for motion inside a region.

The tolerant sets on these samples are not interpolated: the planner measures
each sample's membership by simulating the post-failure law from it
(:mod:`ftp.planner.sampled`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from ..angles import TWO_PI, wrap
from .base import GraphPreimage, Landing, Location, Nearest, RegionSamples, torus_box
from .tracing import ForwardMap, project

__all__ = [
    "PreimageSampled",
    "farthest_points",
    "neighbour_edges",
    "NEIGHBOURS",
    "RADIUS_FACTOR",
    "CHORD_TOLERANCE",
]

#: Nearest samples each sample is tested against for an edge.
NEIGHBOURS = 8
#: Edge radius in units of the median nearest-neighbour distance of the step.
RADIUS_FACTOR = 3.0
#: An edge is kept when every projected interior point of its chord is within
#: this fraction of the chord's length of the chord.
CHORD_TOLERANCE = 0.25


@dataclass
class PreimageSampled(GraphPreimage):
    """N postures on :math:`\\Sigma(p)` (any r) with a neighbour graph.

    Attributes:
        postures: Samples (N, n) [rad], wrapped, each on :math:`f(\\theta) = p`.
        edges: Undirected neighbour edges (E, 2), checked by continuation.
    """

    postures: np.ndarray
    edges: np.ndarray

    plan_array_counts: ClassVar[dict[str, str]] = {}

    @property
    def parameter(self) -> None:
        """``None``: a sampled manifold has no single preimage parameter."""
        return None

    @property
    def needs_smoothing(self) -> bool:
        """``False``: the trajectory is kept on samples whose membership was simulated."""
        return False

    @property
    def graph_edges(self) -> np.ndarray:
        """The neighbour edges (:attr:`edges`) as (E, 2) ints."""
        return self.edges.reshape(-1, 2).astype(int)

    def locate(self, q_batch: np.ndarray) -> Location:
        """The nearest sample (``b = a``, ``s = 0``) and its distance: samples carry no segments."""
        near = self.nearest(np.atleast_2d(q_batch))
        a = np.atleast_1d(near.sample)
        return Location(a, a.copy(), np.zeros(len(a)), np.atleast_1d(near.distance))

    def landing_value(
        self, values: np.ndarray, ends: np.ndarray, joint: int, spacing: float
    ) -> Landing:
        """The value of the nearest sample that keeps the locked angle, within one spacing.

        A landing counts when its nearest sample is within ``spacing`` and
        its angle of ``joint`` is within a quarter spacing of the landing's.
        The sampled planner does not read values this way (it simulates every
        sample's alternate trajectories to the end of the path); this is for
        the callers that look values up at postures.
        """
        ends = np.atleast_2d(np.asarray(ends, dtype=float))
        if self.size == 0 or len(ends) == 0:
            return Landing(np.zeros(len(ends)), np.zeros(len(ends), dtype=bool))
        dist, idx = self.nearest(ends)
        dist, idx = np.atleast_1d(dist), np.atleast_1d(idx)
        angle = np.abs(wrap(self.postures[idx, joint] - ends[:, joint]))
        landed = (dist < spacing) & (angle < 0.25 * spacing)
        return Landing(np.where(landed, values[idx], 0.0), landed)

    def snap(self, q_batch: np.ndarray) -> Nearest:
        """The nearest sample and its distance."""
        return self.nearest(q_batch)

    def regions(self, acceptable: np.ndarray) -> list[RegionSamples]:
        """Connected sets of acceptable samples in the neighbour graph, with boundary distances."""
        inside = np.flatnonzero(acceptable)
        if len(inside) == 0:
            return []
        count, labels = connected_components(self.graph[inside][:, inside], directed=False)
        sources = np.flatnonzero(~acceptable)
        if len(sources):
            distance = np.asarray(
                dijkstra(self.graph, directed=False, indices=sources, min_only=True)
            )
        else:
            distance = np.full(self.size, np.inf)
        out = []
        for label in range(count):
            samples = inside[labels == label]
            component = int(self.component_of[samples[0]])
            whole = bool(np.all(acceptable[self.component_of == component]))
            out.append(RegionSamples(component, samples, whole, distance[samples]))
        return out

    def in_set(self, q_batch: np.ndarray, member: np.ndarray, spacing: float) -> np.ndarray:
        """Nearest sample a member and within one spacing."""
        dist, idx = self.nearest(q_batch)
        return np.asarray((dist < spacing) & member[idx])

    def plan_arrays(self, offset: int) -> dict[str, np.ndarray]:
        """Nothing beyond the postures (the graph is rebuilt from them, not saved)."""
        return {}


def torus_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (A, B) between postures on the torus [rad]."""
    return np.asarray(np.linalg.norm(wrap(a[:, None, :] - b[None, :, :]), axis=2))


def farthest_points(
    candidates: np.ndarray, count: int, kept: np.ndarray | None = None, min_spacing: float = 0.0
) -> np.ndarray:
    """Indices of up to ``count`` candidates spread by farthest-point selection.

    Greedy: each pick is the candidate farthest (on the torus) from every
    posture picked so far and from ``kept``; picks stop at ``count`` or when
    the farthest is nearer than ``min_spacing``. With no ``kept``, the first
    candidate starts the selection (callers shuffle with their seeded
    generator), so the result is deterministic.

    Args:
        candidates: Postures (M, n) [rad].
        count: Most picks.
        kept: Postures (K, n) already chosen, or ``None``.
        min_spacing: Smallest distance of a pick to all others [rad].

    Returns:
        Indices into ``candidates``, in pick order.
    """
    if len(candidates) == 0 or count <= 0:
        return np.zeros(0, dtype=int)
    if kept is not None and len(kept):
        nearest = torus_distances(candidates, kept).min(axis=1)
        picks: list[int] = []
    else:
        picks = [0]
        nearest = np.linalg.norm(wrap(candidates - candidates[0]), axis=1)
    while len(picks) < count:
        best = int(np.argmax(nearest))
        if nearest[best] <= min_spacing:
            break
        picks.append(best)
        nearest = np.minimum(nearest, np.linalg.norm(wrap(candidates - candidates[best]), axis=1))
    return np.asarray(picks, dtype=int)


def neighbour_edges(
    kmap: ForwardMap,
    postures: np.ndarray,
    target: np.ndarray,
    neighbours: int = NEIGHBOURS,
    radius_factor: float = RADIUS_FACTOR,
) -> np.ndarray:
    """Neighbour edges (E, 2) of samples on :math:`f(\\theta) = p`, checked by continuation.

    Each sample is joined to its ``neighbours`` nearest samples within
    ``radius_factor`` times the median nearest-neighbour distance. An edge
    ``(a, b)`` is kept when the points of the chord at 1/4, 1/2 and 3/4
    (:math:`\\theta_a + s\\,\\mathrm{wrap}(\\theta_b - \\theta_a)`) project onto
    :math:`f(\\theta) = p` (least-norm Newton, :func:`~ftp.preimage.project`)
    each within ``CHORD_TOLERANCE`` of the chord's length of where they
    started: the manifold runs along the chord, so the samples are on one
    sheet of it (two components or two folds of one are not joined across).

    Args:
        kmap: The forward map.
        postures: Samples (N, n) [rad].
        target: The path point p.
        neighbours: Nearest samples tried per sample.
        radius_factor: Radius in median nearest-neighbour distances.
    """
    count = len(postures)
    if count < 2:
        return np.zeros((0, 2), dtype=int)
    tree = cKDTree(torus_box(postures), boxsize=TWO_PI)
    k = min(neighbours + 1, count)
    dist, idx = tree.query(torus_box(postures), k=k)
    radius = radius_factor * float(np.median(dist[:, 1]))
    a = np.repeat(np.arange(count), k - 1)
    b = idx[:, 1:].ravel()
    d = dist[:, 1:].ravel()
    keep = (d <= radius) & (b < count)
    pairs = np.unique(np.sort(np.stack([a[keep], b[keep]], axis=1), axis=1), axis=0)
    if len(pairs) == 0:
        return pairs.reshape(0, 2)
    chord = wrap(postures[pairs[:, 1]] - postures[pairs[:, 0]])
    length = np.linalg.norm(chord, axis=1)
    ok = np.ones(len(pairs), dtype=bool)
    for s in (0.25, 0.5, 0.75):
        start = postures[pairs[:, 0]] + s * chord
        moved, converged = project(kmap, start, target, iterations=8)
        off = np.linalg.norm(wrap(moved - start), axis=1)
        ok &= converged & (off <= CHORD_TOLERANCE * length)
    return np.asarray(pairs[ok], dtype=int)
