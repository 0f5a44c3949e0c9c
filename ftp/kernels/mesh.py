"""Preimage meshes, compiled: level cuts of triangles, group minima, ladders.

The kernels of :mod:`ftp.preimage.mesh`; ``tests/test_kernels.py`` and
``tests/test_mesh.py`` check them against the numpy code they replace.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import inline, jit
from .torus import torus_distance, wrap

__all__ = ["level_kernel", "group_argmin", "ladder_kernel"]


@inline
def _fraction(ga: float, gb: float) -> float:  # pragma: no cover - compiled
    """Where g crosses 0 from ``ga`` to ``gb``, in [0, 1] (0 when they are equal)."""
    span = gb - ga
    value = -ga / span if span > 0.0 else 0.0
    return min(max(value, 0.0), 1.0)


@jit
def level_kernel(
    start: int,
    stop: int,
    postures: np.ndarray,
    tri: np.ndarray,
    x: np.ndarray,
    joint: int,
    out_weights: np.ndarray,
    out_distance: np.ndarray,
    out_angle: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`ftp.preimage.mesh.level_segment` for rows ``start:stop``, one triangle each."""
    n = postures.shape[1]
    e1 = np.empty(n)
    e2 = np.empty(n)
    g = np.empty(3)
    corner_u = (0.0, 1.0, 0.0)
    corner_v = (0.0, 0.0, 1.0)
    for p in range(start, stop):
        a, b, c = tri[p, 0], tri[p, 1], tri[p, 2]
        for i in range(n):
            e1[i] = wrap(postures[b, i] - postures[a, i])
            e2[i] = wrap(postures[c, i] - postures[a, i])
        g0 = wrap(postures[a, joint] - x[p, joint])
        g[0] = g0
        g[1] = g0 + e1[joint]
        g[2] = g0 + e2[joint]
        level = min(max(0.0, min(g[0], g[1], g[2])), max(g[0], g[1], g[2]))
        for i in range(3):
            g[i] -= level
        # stable argsort of three values
        lo, mid, hi = 0, 1, 2
        if g[mid] < g[lo]:
            lo, mid = mid, lo
        if g[hi] < g[mid]:
            mid, hi = hi, mid
            if g[mid] < g[lo]:
                lo, mid = mid, lo
        gl, gm, gh = g[lo], g[mid], g[hi]
        clu, clv = corner_u[lo], corner_v[lo]
        cmu, cmv = corner_u[mid], corner_v[mid]
        chu, chv = corner_u[hi], corner_v[hi]
        f = _fraction(gl, gh)
        pu, pv = clu + f * (chu - clu), clv + f * (chv - clv)
        if gm >= 0.0:
            if gm > gl:
                f = _fraction(gl, gm)
                qu, qv = clu + f * (cmu - clu), clv + f * (cmv - clv)
            else:
                qu, qv = cmu, cmv
        else:
            f = _fraction(gm, gh)
            qu, qv = cmu + f * (chu - cmu), cmv + f * (chv - cmv)
        if gh <= gl:
            pu, pv, qu, qv = clu, clv, chu, chv
        # closest point of the segment PQ to x (segment_point, on the torus)
        dv = 0.0
        vv = 0.0
        for i in range(n):
            pi = pu * e1[i] + pv * e2[i]
            qi = qu * e1[i] + qv * e2[i]
            di = wrap(wrap(x[p, i] - postures[a, i]) - pi)
            vi = wrap(qi - pi)
            dv += di * vi
            vv += vi * vi
        s = min(max(dv / (vv if vv > 0.0 else 1.0), 0.0), 1.0)
        dist2 = 0.0
        for i in range(n):
            pi = pu * e1[i] + pv * e2[i]
            qi = qu * e1[i] + qv * e2[i]
            di = wrap(wrap(x[p, i] - postures[a, i]) - pi)
            vi = wrap(qi - pi)
            r = di - s * vi
            dist2 += r * r
        u = pu + s * (qu - pu)
        v = pv + s * (qv - pv)
        out_weights[p, 0] = 1.0 - (u + v)
        out_weights[p, 1] = u
        out_weights[p, 2] = v
        out_distance[p] = math.sqrt(dist2)
        out_angle[p] = abs(level)


@jit
def group_argmin(
    groups: np.ndarray, values: np.ndarray, count: int
) -> np.ndarray:  # pragma: no cover
    """Per group ``g < count``, the index of its smallest value (the first on ties), or -1.

    The head of each group in ``np.lexsort((values, groups))`` order.
    """
    best = np.full(count, -1, dtype=np.int64)
    for i in range(groups.shape[0]):
        g = groups[i]
        b = best[g]
        if b < 0 or values[i] < values[b]:
            best[g] = i
    return best


@jit
def ladder_kernel(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """The marching choices of :func:`ftp.preimage.mesh._ladder` between two loops.

    Walking both loops once, entry ``t`` is true when the t-th triangle
    advances on loop a (its new vertex is ``a[i + 1]``), false when on b: a
    advances while it is behind, or while its next vertex is no farther from
    b's current one than b's next is from a's current one.
    """
    m, p = qa.shape[0], qb.shape[0]
    out = np.empty(m + p, dtype=np.bool_)
    i = 0
    j = 0
    t = 0
    while i < m or j < p:
        if j >= p:
            advance = True
        elif i >= m:
            advance = False
        else:
            advance = torus_distance(qa[(i + 1) % m], qb[j % p]) <= torus_distance(
                qb[(j + 1) % p], qa[i % m]
            )
        out[t] = advance
        t += 1
        if advance:
            i += 1
        else:
            j += 1
    return out
