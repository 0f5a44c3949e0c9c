r"""Polyline location, compiled: nearest sample, closest segment point, landing value.

The kernels of :meth:`ftp.preimage.PreimagePolyline.locate` and
:meth:`~ftp.preimage.PreimagePolyline.landing_value`, one posture at a time.

The nearest sample on the torus comes from a k-d tree built here
(:func:`build_tree`): each node keeps the bounding box of its samples'
wrapped angles, and the search (:func:`nearest_sample`) skips a node whose
box is no nearer on the torus than the best sample found, the distance to a
box being :math:`\sqrt{\sum_k g_k^2}` with :math:`g_k` the circular gap
from the posture's angle to the box's interval (0 inside it). It is exact:
the nearest sample scipy's periodic ``cKDTree`` finds, up to ties.
``tests/test_kernels.py`` checks it against that tree and the location and
landing against the numpy code they replace.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import inline, jit
from .torus import wrap

__all__ = ["LEAF_SIZE", "build_tree", "nearest_sample", "locate_kernel"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi


#: Samples per leaf of :func:`build_tree`.
LEAF_SIZE = 8


@jit
def build_tree(
    points: np.ndarray,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]:  # pragma: no cover - compiled
    """A k-d tree of postures (N, n) on the torus (angles wrapped first).

    Each node splits its samples at the median of its bounding box's widest
    coordinate, down to :data:`LEAF_SIZE` samples.

    Returns:
        ``(order (N,), points (N, n), lo (M, n), hi (M, n), start (M,),
        stop (M,), child (M,))``: the sample indices in tree order and their
        wrapped angles, each node's bounding box, its samples
        ``order[start:stop]``, and its first child (the second is
        ``child + 1``; -1 at a leaf). Node 0 is the root.
    """
    size, n = points.shape
    wrapped = np.empty((size, n))
    for p in range(size):
        for k in range(n):
            wrapped[p, k] = wrap(points[p, k])
    order = np.arange(size)
    capacity = 2 * size + 1  # a binary tree with at most size leaves
    lo = np.empty((capacity, n))
    hi = np.empty((capacity, n))
    start = np.zeros(capacity, dtype=np.int64)
    stop = np.zeros(capacity, dtype=np.int64)
    child = np.full(capacity, -1, dtype=np.int64)
    start[0], stop[0] = 0, size
    nodes = 1
    node = 0
    while node < nodes:  # breadth first: the nodes to split follow the ones made
        a, b = start[node], stop[node]
        for k in range(n):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        for i in range(a, b):
            for k in range(n):
                x = wrapped[order[i], k]
                lo[node, k] = min(lo[node, k], x)
                hi[node, k] = max(hi[node, k], x)
        if b - a > LEAF_SIZE:
            dim = 0
            for k in range(1, n):
                if hi[node, k] - lo[node, k] > hi[node, dim] - lo[node, dim]:
                    dim = k
            part = order[a:b].copy()
            ranked = np.argsort(wrapped[part, dim], kind="mergesort")
            for i in range(b - a):
                order[a + i] = part[ranked[i]]
            mid = (a + b) // 2
            child[node] = nodes
            start[nodes], stop[nodes] = a, mid
            start[nodes + 1], stop[nodes + 1] = mid, b
            nodes += 2
        node += 1
    tree_points = np.empty((size, n))
    for i in range(size):
        for k in range(n):
            tree_points[i, k] = wrapped[order[i], k]
    return (order, tree_points, lo[:nodes].copy(), hi[:nodes].copy(),
            start[:nodes].copy(), stop[:nodes].copy(), child[:nodes].copy())  # fmt: skip


@inline
def _box_gap2(
    x: np.ndarray, lo: np.ndarray, hi: np.ndarray, node: int
) -> float:  # pragma: no cover - compiled
    """Squared torus distance from the wrapped posture ``x`` to a node's bounding box."""
    acc = 0.0
    for k in range(x.shape[0]):
        # x, lo, hi in [-pi, pi): the gaps up to lo and down to hi
        if x[k] < lo[node, k]:
            gap = min(lo[node, k] - x[k], x[k] - hi[node, k] + _TWO_PI)
            acc += gap * gap
        elif x[k] > hi[node, k]:
            gap = min(x[k] - hi[node, k], lo[node, k] - x[k] + _TWO_PI)
            acc += gap * gap
    return acc


@inline
def _short(d: float) -> float:  # pragma: no cover - compiled
    """A difference of two angles in [-pi, pi) taken into [-pi, pi) (:func:`wrap`, to rounding)."""
    if d >= _PI:
        return d - _TWO_PI
    if d < -_PI:
        return d + _TWO_PI
    return d


@inline
def nearest_sample(
    q: np.ndarray, tree: tuple[np.ndarray, ...], x: np.ndarray, stack: np.ndarray, bound: np.ndarray
) -> int:  # pragma: no cover - compiled
    """Index of the sample nearest ``q`` on the torus (the first found on a tie).

    ``tree`` is :func:`build_tree`'s; ``x`` (n,), ``stack`` and ``bound``
    (as many as the tree's nodes) are scratch. Depth first, the nearer
    child first; a node is skipped when the torus distance to its box is no
    smaller than the best distance found.
    """
    order, points, lo, hi, first, last, child = tree
    n = q.shape[0]
    for k in range(n):
        x[k] = wrap(q[k])
    best = -1
    best2 = np.inf
    top = 0
    stack[0] = 0
    bound[0] = 0.0
    while top >= 0:
        node = stack[top]
        gap2 = bound[top]
        top -= 1
        if gap2 >= best2:
            continue
        kid = child[node]
        if kid < 0:
            for i in range(first[node], last[node]):
                acc = 0.0
                for k in range(n):
                    d = _short(x[k] - points[i, k])
                    acc += d * d
                if acc < best2:
                    best2 = acc
                    best = i
            continue
        near2 = _box_gap2(x, lo, hi, kid)
        far2 = _box_gap2(x, lo, hi, kid + 1)
        near, far = kid, kid + 1
        if far2 < near2:
            near, far, near2, far2 = far, near, far2, near2
        if far2 < best2:
            top += 1
            stack[top] = far
            bound[top] = far2
        if near2 < best2:
            top += 1
            stack[top] = near
            bound[top] = near2
    # no finite distance (a NaN posture, which a k-d tree refuses): the
    # first sample, at a NaN distance that lands nowhere
    return order[best] if best >= 0 else order[0]


@inline
def _segment(
    q: np.ndarray, postures: np.ndarray, i: int, j: int, d: np.ndarray, v: np.ndarray
) -> tuple[float, float]:  # pragma: no cover - compiled
    """``(s, distance)`` of :func:`ftp.preimage.polyline.segment_point` for segment ``i -> j``."""
    n = q.shape[0]
    vv = 0.0
    dv = 0.0
    for k in range(n):
        d[k] = wrap(q[k] - postures[i, k])
        v[k] = wrap(postures[j, k] - postures[i, k])
        vv += v[k] * v[k]
        dv += d[k] * v[k]
    s = min(max(dv / (vv if vv > 0.0 else 1.0), 0.0), 1.0)
    acc = 0.0
    for k in range(n):
        e = d[k] - s * v[k]
        acc += e * e
    return s, math.sqrt(acc)


@jit
def locate_kernel(
    start: int,
    stop: int,
    q: np.ndarray,
    postures: np.ndarray,
    order: np.ndarray,
    tree_points: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    first: np.ndarray,
    last: np.ndarray,
    child: np.ndarray,
    next_index: np.ndarray,
    prev_index: np.ndarray,
    values: np.ndarray,
    joint: int,
    spacing: float,
    out_a: np.ndarray,
    out_b: np.ndarray,
    out_s: np.ndarray,
    out_distance: np.ndarray,
    out_value: np.ndarray,
    out_landed: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:meth:`~ftp.preimage.PreimagePolyline.locate` of rows ``start:stop`` of ``q``.

    ``order`` ... ``child`` are :func:`build_tree`'s arrays. The nearest
    sample ``i`` (:func:`nearest_sample`), then the closer of
    the segments ``(i, next)`` and ``(i, prev)`` (the former on a tie; an
    open end gives ``b = a``, ``s = 0``). With ``joint >= 0`` also the
    landing (:meth:`~ftp.preimage.PreimagePolyline.landing_value`):
    ``out_value`` :math:`(1 - s) v_a + s v_b` of ``values``, ``out_landed``
    whether the distance is below two ``spacing`` and the located point
    keeps the angle of ``joint`` to a quarter spacing.
    """
    n = q.shape[1]
    d = np.empty(n)
    v = np.empty(n)
    x = np.empty(n)
    stack = np.empty(lo.shape[0] + 1, dtype=np.int64)
    bound = np.empty(lo.shape[0] + 1)
    tree = (order, tree_points, lo, hi, first, last, child)
    for p in range(start, stop):
        row = q[p]
        i = nearest_sample(row, tree, x, stack, bound)
        a, b, s, dist = i, i, 0.0, np.inf
        for side in range(2):
            other = next_index[i] if side == 0 else prev_index[i]
            j = other if other >= 0 else i
            s_side, d_side = _segment(row, postures, i, j, d, v)
            if other < 0:
                s_side = 0.0
            if side == 0 or d_side < dist:
                b, s, dist = j, s_side, d_side
        out_a[p] = a
        out_b[p] = b
        out_s[p] = s
        out_distance[p] = dist
        if joint >= 0:
            qa = postures[a, joint]
            located = qa + s * wrap(postures[b, joint] - qa)
            keeps = abs(wrap(located - row[joint])) < 0.25 * spacing
            out_value[p] = (1.0 - s) * values[a] + s * values[b]
            out_landed[p] = dist < 2.0 * spacing and keeps
