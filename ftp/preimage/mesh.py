"""Preimages for redundancy two: triangulated 2-manifolds built from slices.

Fixing one joint i at a value c leaves an arm of redundancy one, whose
preimage of p is a set of closed loops (:class:`~ftp.preimage.PreimagePolyline`).
:math:`\\Sigma(p)` is the union over c of these slices. Slices at S values of c
around the circle are traced (each continued from its neighbour, or from the
same slice at the previous path point), and the loops of consecutive slices
are stitched into triangle strips. The result is a mesh whose vertices are
postures on :math:`f(\\theta) = p` and whose edges give the topology:
components are the connected components of the mesh graph, and a region of
acceptable postures is a connected set of acceptable vertices (the paper's
Figure 2 shows such a mesh).

Where a slice's loops split or merge (the slicing crosses a critical value),
the loops that have no partner are not triangulated: they are joined to the
neighbouring slice by bridge edges wherever they come within reach, so the
graph (and the regions) stay connected across the saddle while the surface
has a seam there.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from .. import kernels
from ..angles import wrap
from .base import GraphPreimage, Landing, Location, Nearest, RegionSamples
from .polyline import segment_point

__all__ = ["PreimageMesh", "level_segment", "LevelPoint"]


@dataclass
class PreimageMesh(GraphPreimage):
    """A triangulated :math:`\\Sigma(p)` for r = 2.

    Attributes:
        postures: Vertices (N, n) [rad], each on :math:`f(\\theta) = p`.
        triangles: Vertex indices (T, 3).
        loop_edges: Edges (E, 2) along the slices' loops, and bridge edges
            where loops split or merge between slices (see :mod:`ftp.preimage.slicing`).
        slice_joint: The joint held fixed in each slice.
    """

    postures: np.ndarray
    triangles: np.ndarray
    loop_edges: np.ndarray
    slice_joint: int

    plan_array_counts: ClassVar[dict[str, str]] = {"triangles": "triangle_offsets"}

    @property
    def parameter(self) -> None:
        """``None``: a surface has no single preimage parameter."""
        return None

    @property
    def needs_smoothing(self) -> bool:
        """``True``: picks from the vertices step in the sliced joint."""
        return True

    @cached_property
    def edges(self) -> np.ndarray:
        """Unique undirected edges (E, 2) of the mesh graph."""
        t = self.triangles
        tri_edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]).reshape(-1, 2)
        all_edges = np.concatenate([tri_edges, self.loop_edges.reshape(-1, 2)]).astype(int)
        all_edges = np.sort(all_edges, axis=1)
        return np.unique(all_edges, axis=0) if len(all_edges) else all_edges.reshape(0, 2)

    @property
    def graph_edges(self) -> np.ndarray:
        """The mesh's edges (:attr:`edges`): the triangles' and the loops'."""
        return self.edges

    def locate(self, q_batch: np.ndarray) -> Location:
        """Closest point on the mesh edges at the nearest vertex.

        Of the edges (triangle sides, loop and bridge edges) incident to the
        vertex ``a`` nearest to each posture, the one with the closest point
        is taken (the first in the graph's order on a tie); a vertex without
        edges gives ``b = a``, ``s = 0``. Like the polyline's, the search is
        local: it finds the closest point of the mesh's edges when that point
        is on an edge at the nearest vertex (a posture near an edge, less
        than half the edge from its nearer end); triangle interiors are not
        searched. The planner does not use it on meshes (it reads values by
        :meth:`landing_value` and lands samples by :meth:`snap`).

        Args:
            q_batch: Postures (K, n) [rad].

        Returns:
            The :class:`~ftp.preimage.Location`, each field (K,).
        """
        q_batch = np.atleast_2d(np.asarray(q_batch, dtype=float))
        a = np.atleast_1d(self.nearest(q_batch).sample)
        graph = self.graph
        counts = np.diff(graph.indptr)[a]
        rows = np.repeat(np.arange(len(a)), counts)
        first = np.repeat(graph.indptr[a] - np.cumsum(counts) + counts, counts)
        b_all = graph.indices[first + np.arange(len(rows))]
        s_all, d_all = segment_point(q_batch[rows], self.postures[a[rows]], self.postures[b_all])
        b = a.copy()
        s = np.zeros(len(a))
        dist = np.linalg.norm(wrap(q_batch - self.postures[a]), axis=1)
        if len(rows):
            order = np.lexsort((d_all, rows))  # by posture, then distance (stable)
            head = order[np.r_[True, rows[order][1:] != rows[order][:-1]]]
            b[rows[head]], s[rows[head]], dist[rows[head]] = b_all[head], s_all[head], d_all[head]
        return Location(a, b, s, dist)

    #: Landing radius in spacings: a landing farther than this from the part
    #: of the mesh that keeps the locked angle is not landed (see
    #: :meth:`landing_value`).
    LANDING_RADIUS: ClassVar[float] = 1.0

    #: Locked-angle tolerance in spacings, as on a polyline
    #: (:meth:`PreimagePolyline.landing_value`).
    LOCKED_ANGLE_TOL: ClassVar[float] = 0.25

    #: Nearest vertices whose elements (triangles, bare edges) are searched
    #: for the landing point.
    LANDING_NEIGHBOURS: ClassVar[int] = 3

    #: Nearest vertices checked for another component within the radius.
    LANDING_COMPONENT_CHECK: ClassVar[int] = 8

    @cached_property
    def elements(self) -> np.ndarray:
        """Triangles (T, 3), then the bare edges ``(a, b, b)``: those on no triangle.

        Bare edges are the loop and bridge edges of the seams where slices
        split or merge (see :mod:`ftp.preimage.slicing`): there the surface is only known
        along them.
        """
        t = self.triangles.astype(int).reshape(-1, 3)
        sides = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        e = self.edges
        if len(sides) and len(e):
            code = e[:, 0] * self.size + e[:, 1]
            bare = e[~np.isin(code, sides[:, 0] * self.size + sides[:, 1])]
        else:
            bare = e
        return np.concatenate([t, bare[:, [0, 1, 1]]]).astype(int)

    @cached_property
    def _vertex_elements(self) -> csr_matrix:
        """Incidence (N, M): which elements each vertex belongs to."""
        el = self.elements
        codes = np.unique(el.ravel().astype(np.int64) * len(el) + np.repeat(np.arange(len(el)), 3))
        vertex, element = np.divmod(codes, len(el))
        data = np.ones(len(codes), dtype=bool)
        return csr_matrix((data, (vertex, element)), shape=(self.size, len(el)))

    def landing_value(
        self, values: np.ndarray, ends: np.ndarray, joint: int, spacing: float
    ) -> Landing:
        """A membership value read where the mesh keeps a landing's locked angle.

        An alternate trajectory with joint :math:`j` locked at :math:`c`
        lands on the curve :math:`\\Sigma(p) \\cap \\{\\theta_j = c\\}`, so the
        value is read on the part of the mesh with that angle, as a polyline
        reads it at a located point that keeps the locked angle. Each element
        at the ``LANDING_NEIGHBOURS`` nearest vertices (a triangle, or a bare
        edge as :math:`(a, b, b)`) is cut at the angle :math:`c^*` it reaches
        nearest :math:`c` (:func:`level_segment`; :math:`c^* = c` when it
        spans :math:`c`), and the landing posture ``x`` projected onto the
        cut. Of the elements with :math:`|c^* - c| <` ``LOCKED_ANGLE_TOL``
        spacings, the one nearest ``x`` gives the value, the barycentric blend
        of its vertices' values,
        :math:`(1 - u - v)\\,v_0 + u\\,v_1 + v\\,v_2`: values are blended within
        one triangle (one component) only, never across components or from
        far vertices.

        It counts as landed when

        * the mesh near ``x`` reaches the locked angle (to the tolerance:
          a landing beside a part of the mesh with another locked angle is
          refused),
        * ``x`` is within ``LANDING_RADIUS`` spacings of that point, and
        * no vertex of another component is within the radius (nor is the
          nearest vertex in another one): there the mesh cannot tell which
          component the arm is on.

        The radius, one spacing ``h``: vertices are at most ``h`` apart along
        the loops and slices at most ``h`` apart in the slice joint
        (:func:`~ftp.preimage.slicing.slice_values`), so a landing on the triangulated surface is
        within the chord error :math:`O(\\kappa h^2)` of its triangle, and one
        in a seam (known only along its bare edges) within about half a slice
        gap, :math:`h / 2`, of them. Measured on ``tasks/rmms5_circle.toml``
        (h = 8 deg; 24 148 landings of alternate trajectories at 7 steps):
        median 0.05 h, 88 % within h / 2, 95 % within h; the tail beyond is
        smooth (3 % beyond 1.5 h, 2 % beyond 3 h, up to 5.7 h) and is where
        the mesh misses part of :math:`\\Sigma(p)`: 2.3 % of the landings have
        no vertex within h. On ``tasks/planar4r.toml`` (h = 6 deg; 64 373
        landings at 5 steps): median 0.01 h, 97 % within h / 2, 97.9 % within
        h, 0.6 % beyond 3 h. A landing farther than ``h`` is on a part of
        :math:`\\Sigma(p)` the mesh does not resolve and gets no value (the
        old reach of two spacings from the nearest vertex blended values
        there); two components closer than ``h`` are not told apart by the
        mesh either.

        Args:
            values: Value of each vertex (N,).
            ends: Landing postures (K, n) [rad].
            joint: The locked joint j.
            spacing: Vertex spacing h [rad].

        Returns:
            The :class:`~ftp.preimage.Landing` (value 0 where not landed).
        """
        ends = np.atleast_2d(np.asarray(ends, dtype=float))
        count = len(ends)
        value = np.zeros(count)
        landed = np.zeros(count, dtype=bool)
        if self.size == 0 or count == 0:
            return Landing(value, landed)
        radius = self.LANDING_RADIUS * spacing
        k = min(self.LANDING_COMPONENT_CHECK, self.size)
        near_dist, near_idx = self.nearest(ends, k=k)
        near_dist, near_idx = near_dist.reshape(count, k), near_idx.reshape(count, k)
        # (landing, element) pairs: the elements at the few nearest vertices
        incidence = self._vertex_elements
        rows_list, elems_list = [], []
        for col in range(min(self.LANDING_NEIGHBOURS, k)):
            vert = near_idx[:, col]
            per = np.diff(incidence.indptr)[vert]
            first = np.repeat(incidence.indptr[vert], per)
            within = np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per, per)
            rows_list.append(np.repeat(np.arange(count), per))
            elems_list.append(incidence.indices[first + within])
        rows, elems = np.concatenate(rows_list), np.concatenate(elems_list)
        if len(rows) == 0:
            return Landing(value, landed)
        tri = self.elements[elems]
        weights, dist, angle_error = level_segment(self.postures, tri, ends[rows], joint)
        dist = np.where(angle_error < self.LOCKED_ANGLE_TOL * spacing, dist, np.inf)
        head = kernels.group_argmin(rows, dist, count)  # each landing's nearest element
        head = head[head >= 0]
        who, best_dist, best_tri = rows[head], dist[head], tri[head]
        component = self.component_of[best_tri[:, 0]]
        others = self.component_of[near_idx[who]] != component[:, None]
        close = near_dist[who] < radius
        close[:, 0] = True  # the nearest vertex always counts
        landed[who] = (best_dist < radius) & ~np.any(others & close, axis=1)
        blend = np.einsum("ki,ki->k", weights[head], values[best_tri])
        value[who] = np.where(landed[who], blend, 0.0)
        return Landing(value, landed)

    def snap(self, q_batch: np.ndarray) -> Nearest:
        """The nearest vertex and its distance."""
        return self.nearest(q_batch)

    def regions(self, acceptable: np.ndarray) -> list[RegionSamples]:
        """Connected sets of acceptable vertices, with boundary distances.

        Connectivity is that of the mesh graph restricted to the acceptable
        vertices; each vertex's boundary distance is its graph distance to
        the nearest vertex outside A (:meth:`distance_to`).
        """
        inside = np.flatnonzero(acceptable)
        if len(inside) == 0:
            return []
        sub_graph = self.graph[inside][:, inside]
        count, labels = connected_components(sub_graph, directed=False)
        distance = self.distance_to(~acceptable)
        out = []
        for label in range(count):
            samples = inside[labels == label]
            component = int(self.component_of[samples[0]])
            whole = bool(np.all(acceptable[self.component_of == component]))
            out.append(RegionSamples(component, samples, whole, distance[samples]))
        return out

    def in_set(self, q_batch: np.ndarray, member: np.ndarray, spacing: float) -> np.ndarray:
        """Nearest vertex a member and within one spacing.

        A smoothed trajectory (:func:`ftp.planner.trajectory.smooth_on_mesh`)
        lies on the surface between vertices, not on them.
        """
        dist, idx = self.nearest(q_batch)
        return np.asarray((dist < spacing) & member[idx])

    def plan_arrays(self, offset: int) -> dict[str, np.ndarray]:
        """``triangles`` (T, 3), vertex indices shifted by ``offset``."""
        return {"triangles": self.triangles + offset}

    def distance_to(self, mask: np.ndarray) -> np.ndarray:
        """Graph distance [rad] of every vertex to the nearest vertex in ``mask``."""
        sources = np.flatnonzero(mask)
        if len(sources) == 0:
            return np.full(self.size, np.inf)
        return np.asarray(dijkstra(self.graph, directed=False, indices=sources, min_only=True))


class LevelPoint(NamedTuple):
    """Result of :func:`level_segment`, one row per triangle.

    Attributes:
        weights: Barycentric weights :math:`(1 - u - v, u, v)` of the point
            on the triangle's vertices (K, 3).
        distance: Distance of the posture to the point (K,) [rad].
        angle_error: :math:`|\\theta_j(\\text{point}) - x_j|` (K,) [rad]: 0 when
            the triangle reaches the posture's angle of the joint.
    """

    weights: np.ndarray
    distance: np.ndarray
    angle_error: np.ndarray


def level_segment(postures: np.ndarray, tri: np.ndarray, x: np.ndarray, joint: int) -> LevelPoint:
    """Closest point to ``x`` of each triangle's part nearest ``x``'s angle of ``joint``.

    For the triangle :math:`\\theta(u, v) = \\theta_0 + u e_1 + v e_2`
    (:math:`e_i = \\theta_i - \\theta_0` wrapped; :math:`u, v \\ge 0`,
    :math:`u + v \\le 1`) the angle of ``joint`` relative to :math:`c = x_j` is
    linear, :math:`g(u, v) = g_0 + u (g_1 - g_0) + v (g_2 - g_0)` with
    :math:`g_i = \\mathrm{wrap}(\\theta_{i,j} - c)`. The triangle is cut at the
    level :math:`g^* = \\mathrm{clip}(0, \\min_i g_i, \\max_i g_i)` it reaches
    nearest 0 (:math:`g^* = 0`, the locked angle itself, when the triangle
    spans it). With the vertices sorted by :math:`g - g^*` as
    :math:`l \\le m \\le h`, the level set is the segment :math:`PQ` with
    :math:`P` on side :math:`(l, h)` at :math:`t = -g_l / (g_h - g_l)` and
    :math:`Q` on side :math:`(l, m)` when :math:`g_m \\ge 0`, else on
    :math:`(m, h)` (marching triangles); a constant :math:`g` gives the side
    :math:`(l, h)`. ``x`` is projected onto :math:`PQ`
    (:func:`~ftp.preimage.polyline.segment_point`). A degenerate triangle
    ``(a, b, b)`` is the edge ``ab``. Compiled, one triangle at a time
    (:func:`ftp.kernels.level_kernel`); ``tests/test_mesh.py`` checks it
    against a numpy transcription of these formulas.

    Args:
        postures: Vertices (N, n) [rad].
        tri: Vertex indices of K triangles (K, 3).
        x: One posture per triangle (K, n) [rad].
        joint: The joint j whose angle is to be kept.

    Returns:
        The :class:`LevelPoint` ``(weights, distance, angle_error)``.
    """
    count = len(tri)
    weights, distance, angle = np.empty((count, 3)), np.empty(count), np.empty(count)
    kernels.run_rows(
        kernels.level_kernel,
        count,
        np.ascontiguousarray(postures, dtype=np.float64),
        np.ascontiguousarray(tri, dtype=np.int64),
        np.ascontiguousarray(x, dtype=np.float64),
        int(joint),
        weights,
        distance,
        angle,
    )
    return LevelPoint(weights, distance, angle)
