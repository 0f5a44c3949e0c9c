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
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from .. import kernels
from ..angles import TWO_PI, wrap
from .base import Landing, Location, Nearest, Preimage, RegionSamples, torus_box
from .polyline import PreimagePolyline, segment_point
from .tracing import (
    ErrorJacobian,
    KinematicMap,
    Newton,
    Projection,
    continue_preimage,
    find_preimage,
)

__all__ = [
    "FixedJointMap",
    "PreimageMesh",
    "SlicedMesh",
    "slice_values",
    "find_preimage_mesh",
    "level_segment",
    "LevelPoint",
]


@dataclass(frozen=True)
class FixedJointMap:
    """The forward map of an arm with one joint held at a value (n - 1 joints)."""

    kmap: KinematicMap
    joint: int
    value: float

    @property
    def n(self) -> int:
        """Number of free joints."""
        return self.kmap.n - 1

    def full(self, q_batch: np.ndarray) -> np.ndarray:
        """Full postures (N, n) from reduced ones (N, n - 1)."""
        q_batch = np.atleast_2d(q_batch)
        return np.insert(q_batch, self.joint, self.value, axis=1)

    def error_and_jacobian(
        self, q_batch: np.ndarray, target: np.ndarray, jacobian: bool = True
    ) -> ErrorJacobian:
        """Task error (N, m) and the Jacobian of the free joints (N, m, n - 1)."""
        err, jac = self.kmap.error_and_jacobian(self.full(q_batch), target, jacobian)
        return ErrorJacobian(err, np.delete(jac, self.joint, axis=2) if jacobian else jac)

    def newton_steps(self, q_batch: np.ndarray, target: np.ndarray, step: bool = True) -> Newton:
        """Residuals and Newton steps of the free joints (N, n - 1)."""
        full = self.kmap.newton_steps(self.full(q_batch), target, step, fixed=self.joint)
        return Newton(full.residual, np.delete(full.step, self.joint, axis=1))

    def project_each(
        self, q_batch: np.ndarray, target: np.ndarray, iterations: int, max_step: float, tol: float
    ) -> Projection | None:
        """Each posture of the free joints projected on its own (the arm's, joint held)."""
        full = self.kmap.project_each(
            self.full(q_batch), target, iterations, max_step, tol, fixed=self.joint
        )
        if full is None:
            return None
        return Projection(np.delete(full.postures, self.joint, axis=1), full.converged)


def slice_values(spacing: float) -> np.ndarray:
    """Slice values around the circle, about ``spacing`` [rad] apart."""
    count = max(int(np.ceil(TWO_PI / spacing)), 8)
    return -np.pi + (np.arange(count) + 0.5) * TWO_PI / count


@dataclass
class PreimageMesh(Preimage):
    """A triangulated :math:`\\Sigma(p)` for r = 2.

    Attributes:
        postures: Vertices (N, n) [rad], each on :math:`f(\\theta) = p`.
        triangles: Vertex indices (T, 3).
        loop_edges: Edges (E, 2) along the slices' loops, and bridge edges
            where loops split or merge between slices (see :func:`_stitch`).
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

    @cached_property
    def graph(self) -> csr_matrix:
        """Symmetric adjacency (N, N), edge weights the joint-space lengths [rad]."""
        e = self.edges
        w = np.linalg.norm(wrap(self.postures[e[:, 0]] - self.postures[e[:, 1]]), axis=1)
        w = np.maximum(w, 1e-9)
        rows = np.concatenate([e[:, 0], e[:, 1]])
        cols = np.concatenate([e[:, 1], e[:, 0]])
        return coo_matrix((np.concatenate([w, w]), (rows, cols)), (self.size, self.size)).tocsr()

    @cached_property
    def component_of(self) -> np.ndarray:
        """Connected component of each vertex (N,)."""
        if self.size == 0:
            return np.zeros(0, dtype=int)
        _, labels = connected_components(self.graph, directed=False)
        return np.asarray(labels)

    @property
    def n_components(self) -> int:
        """Number of connected components."""
        return int(self.component_of.max()) + 1 if self.size else 0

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
        split or merge (see :func:`_stitch`): there the surface is only known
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
        (:func:`slice_values`), so a landing on the triangulated surface is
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


def _loop_edges(start: int, count: int, closed: bool) -> np.ndarray:
    idx = np.arange(count) + start
    if count < 2:
        return np.zeros((0, 2), dtype=int)
    nxt = np.roll(idx, -1) if closed else idx[1:]
    cur = idx if closed else idx[:-1]
    return np.column_stack([cur, nxt])


def _ladder(a: np.ndarray, b: np.ndarray, qa: np.ndarray, qb: np.ndarray) -> list[list[int]]:
    """Triangles between two closed loops (vertex ids ``a``, ``b``; postures ``qa``, ``qb``)."""
    start = int(np.argmin(np.linalg.norm(wrap(qb - qa[0]), axis=1)))
    forward = np.linalg.norm(wrap(qb[(start + 1) % len(b)] - qa[1 % len(a)]))
    backward = np.linalg.norm(wrap(qb[(start - 1) % len(b)] - qa[1 % len(a)]))
    order = np.arange(len(b))
    order = (start + order) % len(b) if forward <= backward else (start - order) % len(b)
    b, qb = b[order], qb[order]
    m, p = len(a), len(b)
    advance = kernels.ladder_kernel(
        np.ascontiguousarray(qa, dtype=np.float64), np.ascontiguousarray(qb, dtype=np.float64)
    )
    i = np.cumsum(advance) - advance  # steps taken on each loop before each triangle
    j = np.arange(m + p) - i
    third = np.where(advance, a[(i + 1) % m], b[(j + 1) % p])
    return np.column_stack([a[i % m], b[j % p], third]).tolist()


def _bridges(
    ids: np.ndarray, other: np.ndarray, postures: np.ndarray, threshold: float
) -> np.ndarray:
    """Edges from each vertex of ``ids`` to its nearest vertex of ``other`` within reach."""
    tree = cKDTree(torus_box(postures[other]), boxsize=TWO_PI)
    dist, idx = tree.query(torus_box(postures[ids]))
    near = dist < threshold
    return np.column_stack([ids[near], other[idx[near]]])


def _stitch(
    first: list[tuple[np.ndarray, bool]],
    second: list[tuple[np.ndarray, bool]],
    postures: np.ndarray,
    threshold: float,
) -> tuple[list[list[int]], list[np.ndarray]]:
    """Triangles between the loops of two consecutive slices (one-to-one matches).

    Loops left without a partner (a split or merge between the slices) are
    joined to the other slice by bridge edges instead, wherever they come
    within ``threshold``: the graph stays connected across the saddle.
    """
    if not first or not second:
        return [], []
    ids2 = np.concatenate([ids for ids, _ in second])
    owner2 = np.concatenate([np.full(len(ids), c) for c, (ids, _) in enumerate(second)])
    tree = cKDTree(torus_box(postures[ids2]), boxsize=TWO_PI)
    matches: dict[int, tuple[float, int]] = {}
    for c, (ids, closed) in enumerate(first):
        dist, idx = tree.query(torus_box(postures[ids]))
        partner = int(np.bincount(owner2[idx]).argmax())
        median = float(np.median(dist))
        if closed and second[partner][1] and median < threshold:
            if partner not in matches or median < matches[partner][0]:
                matches[partner] = (median, c)
    triangles: list[list[int]] = []
    for partner, (_, c) in matches.items():
        a, b = first[c][0], second[partner][0]
        if len(a) >= 3 and len(b) >= 3:
            triangles += _ladder(a, b, postures[a], postures[b])
    bridges = []
    ids1 = np.concatenate([ids for ids, _ in first])
    matched1 = {c for _, c in matches.values()}
    for c, (ids, _) in enumerate(first):
        if c not in matched1:
            bridges.append(_bridges(ids, ids2, postures, threshold))
    for c, (ids, _) in enumerate(second):
        if c not in matches:
            bridges.append(_bridges(ids, ids1, postures, threshold))
    return triangles, bridges


def _slice(
    fixed: FixedJointMap,
    target: np.ndarray,
    spacing: float,
    rng: np.random.Generator,
    seeds: int,
    trace_step: float,
    priors: list[PreimagePolyline | None],
) -> PreimagePolyline | None:
    """One slice, continued from the first prior that carries over, else searched afresh.

    The priors are the same slice at the previous path point and the
    neighbouring slice at this point; two random probes per slice (with tens
    of slices, plenty to notice a new component) guard each continuation.
    """
    for prior in priors:
        if prior is not None and prior.size:
            pre = continue_preimage(prior, fixed, target, spacing, rng, probes=2)
            if pre is not None:
                return pre
    reference = next((p for p in priors if p is not None and p.size), None)
    if reference is None and priors[0] is None and priors[1] is None and len(priors) > 2:
        seeds = max(seeds // 8, 4)  # empty here and next door before: a quick look only
    return find_preimage(fixed, target, spacing, rng, seeds, trace_step, reference=reference)


class SlicedMesh(NamedTuple):
    """Result of :func:`find_preimage_mesh`.

    Attributes:
        mesh: The triangulated :math:`\\Sigma(p)`.
        slices: The slice at each value of :func:`slice_values` (the preimage
            of the arm with the slice joint held there), ``None`` where no
            posture has that value; passed back as ``previous`` at the next
            path point.
    """

    mesh: PreimageMesh
    slices: list[PreimagePolyline | None]


def find_preimage_mesh(
    kmap: KinematicMap,
    target: np.ndarray,
    spacing: float,
    rng: np.random.Generator,
    seeds: int,
    trace_step: float,
    previous: list[PreimagePolyline | None] | None = None,
    slice_joint: int = 0,
) -> SlicedMesh:
    """:math:`\\Sigma(p)` as a mesh, and its slices (to continue at the next point).

    Args:
        kmap: The arm's forward map (r = 2).
        target: The path point p.
        spacing: Vertex spacing along the loops and between slices [rad].
        rng: Random generator (seeds of fresh searches).
        seeds: Random seeds per fresh slice search.
        trace_step: Tangent-continuation step [rad].
        previous: The slices at the previous path point, or ``None``.
        slice_joint: The joint held fixed in each slice.

    Returns:
        The :class:`SlicedMesh` ``(mesh, slices)``.
    """
    values = slice_values(spacing)
    slices: list[PreimagePolyline | None] = []
    for s, value in enumerate(values):
        fixed = FixedJointMap(kmap, slice_joint, float(value))
        priors: list[PreimagePolyline | None] = [
            previous[s] if previous is not None else None,
            slices[-1] if slices else None,
        ]
        if previous is not None:
            priors.append(None)  # marks a later path point: empty slices get a quick look
        slices.append(_slice(fixed, target, spacing, rng, seeds, trace_step, priors))
    return SlicedMesh(_assemble(kmap, slices, values, slice_joint, spacing), slices)


def _assemble(
    kmap: KinematicMap,
    slices: list[PreimagePolyline | None],
    values: np.ndarray,
    slice_joint: int,
    spacing: float,
) -> PreimageMesh:
    """Vertices, loop edges and stitched triangles of all slices."""
    postures, loops_per_slice, edges = [], [], []
    offset = 0
    for s, pre in enumerate(slices):
        loops: list[tuple[np.ndarray, bool]] = []
        if pre is not None and pre.size:
            full = np.insert(pre.postures, slice_joint, values[s], axis=1)
            postures.append(full)
            for c in range(pre.n_components):
                lo, hi = int(pre.offsets[c]), int(pre.offsets[c + 1])
                loops.append((np.arange(lo, hi) + offset, bool(pre.closed[c])))
                edges.append(_loop_edges(lo + offset, hi - lo, bool(pre.closed[c])))
            offset += pre.size
        loops_per_slice.append(loops)
    n = kmap.n
    all_postures = np.vstack(postures) if postures else np.zeros((0, n))
    gap = float(values[1] - values[0]) if len(values) > 1 else spacing
    threshold = 2.5 * max(gap, spacing)
    triangles: list[list[int]] = []
    for s in range(len(slices)):
        nxt = (s + 1) % len(slices)
        tris, bridges = _stitch(loops_per_slice[s], loops_per_slice[nxt], all_postures, threshold)
        triangles += tris
        edges += bridges
    return PreimageMesh(
        postures=all_postures,
        triangles=np.array(triangles, dtype=int).reshape(-1, 3),
        loop_edges=np.vstack(edges) if edges else np.zeros((0, 2), dtype=int),
        slice_joint=slice_joint,
    )
