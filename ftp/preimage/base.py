"""The interface every preimage implements, and its named results.

A preimage :math:`\\Sigma(p) = \\{\\theta \\in T^n \\mid f(\\theta) = p\\}` is kept as
samples (postures) with a topology: closed or open polylines for r = 1
(:class:`~ftp.preimage.PreimagePolyline`), triangle meshes for r = 2
(:class:`~ftp.preimage.PreimageMesh`). The planner only talks to
:class:`Preimage`: the sweep reads membership values at landing postures
(:meth:`Preimage.landing_value`), regions are the connected acceptable sets
(:meth:`Preimage.regions`), links count where least-norm motions land
(:meth:`Preimage.snap`), and :meth:`ftp.planner.Plan.check` asks whether a
posture is in A (:meth:`Preimage.in_set`).

All distances are Euclidean in joint space with angle differences taken on the
torus, in [rad].
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..angles import TWO_PI, wrap

__all__ = [
    "GraphPreimage",
    "Preimage",
    "Location",
    "Nearest",
    "Landing",
    "RegionSamples",
    "stack_plan_arrays",
    "torus_box",
]


def torus_box(angles: np.ndarray) -> np.ndarray:
    """Angles mapped into the periodic box [0, 2 pi) of the k-d tree."""
    out = np.mod(angles, TWO_PI)
    out[out >= TWO_PI] = 0.0  # mod can round up to exactly 2 pi
    return out


class Location(NamedTuple):
    """Closest point of a preimage to each of K postures.

    The point is :math:`\\theta_a + s\\,(\\theta_b - \\theta_a)` (difference
    wrapped) on the segment between samples ``a`` and ``b``.

    Attributes:
        a: Index of the segment's first sample (K,).
        b: Index of its second sample (K,); equal to ``a`` when the nearest
            sample has no neighbour.
        s: Fraction in [0, 1] from ``a`` to ``b`` (K,) [-].
        distance: Distance of each posture to that point (K,) [rad].
    """

    a: np.ndarray
    b: np.ndarray
    s: np.ndarray
    distance: np.ndarray


class Nearest(NamedTuple):
    """Nearest sample(s) of a preimage on the torus.

    Attributes:
        distance: Distances [rad], (K,) or (K, k).
        sample: Sample indices, same shape (not ``index``, which would
            shadow ``tuple.index``).
    """

    distance: np.ndarray
    sample: np.ndarray


class Landing(NamedTuple):
    """A per-sample value read at landing postures.

    Attributes:
        value: Interpolated value at each posture (K,).
        landed: Whether the posture counts as landed on the preimage (K,).
    """

    value: np.ndarray
    landed: np.ndarray


class RegionSamples(NamedTuple):
    """One connected set of acceptable samples (a region, before numbering).

    Attributes:
        component: Preimage component it lies on.
        samples: Sample indices (in order along the component on a polyline).
        whole_loop: Whether it is an entire closed component (no boundary).
        boundary_distance: Each sample's graph distance [rad] to the nearest
            sample outside the acceptable set, or ``None`` where it follows
            from the order of the samples (polylines).
    """

    component: int
    samples: np.ndarray
    whole_loop: bool
    boundary_distance: np.ndarray | None


class Preimage(ABC):
    """Samples of :math:`\\Sigma(p)` with their topology.

    Subclasses are dataclasses holding ``postures`` (N, n) [rad], wrapped into
    :math:`[-\\pi, \\pi)`.

    Attributes:
        postures: Samples (N, n) [rad].
        plan_array_counts: For arrays of :meth:`plan_arrays` whose rows are
            not samples (triangles), the name of the array of cumulative row
            counts per step that :func:`stack_plan_arrays` adds.
    """

    postures: np.ndarray
    plan_array_counts: ClassVar[dict[str, str]] = {}

    @property
    def size(self) -> int:
        """Number of samples N."""
        return len(self.postures)

    @property
    @abstractmethod
    def n_components(self) -> int:
        """Number of connected components."""

    @property
    @abstractmethod
    def component_of(self) -> np.ndarray:
        """Component index of every sample (N,)."""

    @property
    @abstractmethod
    def parameter(self) -> np.ndarray | None:
        """Preimage parameter alpha of each sample (N,) [rad], or ``None``.

        Only a one-dimensional preimage has one (the arc-length fraction along
        its component in :math:`[0, 2\\pi)`): the (t, alpha) figures need it.
        """

    @property
    @abstractmethod
    def needs_smoothing(self) -> bool:
        """Whether a trajectory picked from the samples is to be smoothed on it.

        Trajectories picked from a mesh's vertices step in the sliced joint;
        on a polyline they are already smooth.
        """

    @cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(torus_box(self.postures), boxsize=TWO_PI)

    def nearest(self, q_batch: np.ndarray, k: int = 1) -> Nearest:
        """The ``k`` nearest samples on the torus of each posture.

        Args:
            q_batch: Postures (K, n) [rad].
            k: Number of neighbours.

        Returns:
            Distances [rad] and indices, (K,) for ``k = 1``, else (K, k).
        """
        boxed = torus_box(np.atleast_2d(np.asarray(q_batch, dtype=float)))
        dist, idx = self._tree.query(boxed, k=k)
        return Nearest(np.asarray(dist), np.asarray(idx))

    @abstractmethod
    def locate(self, q_batch: np.ndarray) -> Location:
        """Closest point of the preimage to each posture (K, n) [rad].

        The point is searched on the segments (polyline segments, mesh edges)
        at the nearest sample.
        """

    @abstractmethod
    def landing_value(
        self, values: np.ndarray, ends: np.ndarray, joint: int, spacing: float
    ) -> Landing:
        """A per-sample value (N,) interpolated at landing postures.

        Args:
            values: Membership value of each sample (N,).
            ends: Landing postures (K, n) [rad] of alternate trajectories.
            joint: The locked joint (its angle must be kept by the lookup).
            spacing: Sample spacing [rad].
        """

    @abstractmethod
    def snap(self, q_batch: np.ndarray) -> Nearest:
        """The sample each posture (K, n) counts in, and its distance [rad] to the preimage."""

    @abstractmethod
    def regions(self, acceptable: np.ndarray) -> list[RegionSamples]:
        """Maximal connected sets of acceptable samples (acceptable: (N,) bool)."""

    @abstractmethod
    def in_set(self, q_batch: np.ndarray, member: np.ndarray, spacing: float) -> np.ndarray:
        """Whether each posture (K, n) lies on the preimage inside a set of samples.

        Args:
            q_batch: Postures (K, n) [rad].
            member: Membership of each sample in the set (N,) bool.
            spacing: Sample spacing [rad].

        Returns:
            (K,) bool.
        """

    @abstractmethod
    def plan_arrays(self, offset: int) -> dict[str, np.ndarray]:
        """The arrays this preimage adds to ``plan.npz``, for one step.

        Args:
            offset: Row of this step's first sample in the stacked postures of
                all steps (indices into the samples are shifted by it).
        """


class GraphPreimage(Preimage):
    """A preimage whose samples are joined by a graph of edges (a mesh, a sampled manifold).

    Subclasses give :attr:`graph_edges`; the weighted graph, its connected
    components and their count follow from them here.
    """

    @property
    @abstractmethod
    def graph_edges(self) -> np.ndarray:
        """Unique undirected edges (E, 2) between samples (int)."""

    @cached_property
    def graph(self) -> csr_matrix:
        """Symmetric adjacency (N, N), edge weights the joint-space lengths [rad].

        The weight of edge (a, b) is
        :math:`\\max(\\|\\mathrm{wrap}(\\theta_a - \\theta_b)\\|, 10^{-9})`
        (positive, so that a zero-length edge still joins its ends).
        """
        e = self.graph_edges
        w = np.linalg.norm(wrap(self.postures[e[:, 0]] - self.postures[e[:, 1]]), axis=1)
        w = np.maximum(w, 1e-9)
        rows = np.concatenate([e[:, 0], e[:, 1]])
        cols = np.concatenate([e[:, 1], e[:, 0]])
        return coo_matrix((np.concatenate([w, w]), (rows, cols)), (self.size, self.size)).tocsr()

    @cached_property
    def component_of(self) -> np.ndarray:
        """Connected component of each sample in the graph (N,)."""
        if self.size == 0:
            return np.zeros(0, dtype=int)
        _, labels = connected_components(self.graph, directed=False)
        return np.asarray(labels)

    @property
    def n_components(self) -> int:
        """Number of connected components of the graph."""
        return int(self.component_of.max()) + 1 if self.size else 0


def stack_plan_arrays(
    preimages: Sequence[Preimage], step_offsets: np.ndarray
) -> dict[str, np.ndarray]:
    """The :meth:`Preimage.plan_arrays` of every step, stacked along axis 0.

    For an array named in ``plan_array_counts`` (say ``triangles``), the
    cumulative row counts ``[0, T_0, T_0 + T_1, ...]`` are added under the
    name given there (``triangle_offsets``).

    Args:
        preimages: One preimage per step, all of the same kind.
        step_offsets: Row of each step's first sample (P + 1,).
    """
    if not preimages:
        return {}
    per_step = [pre.plan_arrays(off) for pre, off in zip(preimages, step_offsets[:-1])]
    counts = type(preimages[0]).plan_array_counts
    out: dict[str, np.ndarray] = {}
    for key in per_step[0]:
        parts = [arrays[key] for arrays in per_step]
        out[key] = np.concatenate(parts)
        if key in counts:
            out[counts[key]] = np.concatenate([[0], np.cumsum([len(p) for p in parts])])
    return out
