"""Building a redundancy-two preimage: slices traced and stitched into a mesh.

Fixing one joint i at a value c (:class:`FixedJointMap`) leaves an arm of
redundancy one, whose preimage of p is a set of closed loops
(:class:`~ftp.preimage.PreimagePolyline`). Slices at S values of c around the
circle (:func:`slice_values`) are traced, each continued from its neighbour
or from the same slice at the previous path point, and the loops of
consecutive slices are stitched into triangle strips
(:func:`find_preimage_mesh`), the result a
:class:`~ftp.preimage.mesh.PreimageMesh`.

Where a slice's loops split or merge (the slicing crosses a critical value),
the loops that have no partner are not triangulated: they are joined to the
neighbouring slice by bridge edges wherever they come within reach, so the
graph (and the regions) stay connected across the saddle while the surface
has a seam there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from .. import kernels
from ..angles import TWO_PI, wrap
from .base import torus_box
from .mesh import PreimageMesh
from .polyline import PreimagePolyline
from .tracing import (
    ErrorJacobian,
    KinematicMap,
    Newton,
    Projection,
    continue_preimage,
    find_preimage,
)

__all__ = ["FixedJointMap", "SlicedMesh", "find_preimage_mesh", "slice_values"]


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

    def project_compiled(
        self, q_batch: np.ndarray, target: np.ndarray, iterations: int, max_step: float, tol: float
    ) -> Projection | None:
        """:func:`~ftp.preimage.tracing.project` of the free joints, compiled (the arm's)."""
        full = self.kmap.project_compiled(
            self.full(q_batch), target, iterations, max_step, tol, fixed=self.joint
        )
        if full is None:
            return None
        return Projection(np.delete(full.postures, self.joint, axis=1), full.converged)


def slice_values(spacing: float) -> np.ndarray:
    """Slice values around the circle, about ``spacing`` [rad] apart."""
    count = max(int(np.ceil(TWO_PI / spacing)), 8)
    return -np.pi + (np.arange(count) + 0.5) * TWO_PI / count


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
