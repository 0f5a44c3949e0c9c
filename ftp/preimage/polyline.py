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
from typing import ClassVar, NamedTuple

import numpy as np

from .. import kernels
from ..angles import TWO_PI, wrap
from .base import Landing, Location, Nearest, Preimage, RegionSamples

__all__ = ["PreimagePolyline", "TorusTree", "segment_point"]

_EMPTY = np.empty(0)


class TorusTree(NamedTuple):
    """A polyline's samples in a k-d tree on the torus (:func:`ftp.kernels.build_tree`).

    Attributes:
        order: Sample indices in tree order (N,).
        points: Their wrapped angles in that order (N, n) [rad].
        lo: Lower corner of each node's bounding box (M, n) [rad].
        hi: Upper corner (M, n) [rad].
        start: A node's samples are ``order[start:stop]`` (M,).
        stop: See ``start`` (M,).
        child: A node's first child (the second is ``child + 1``; -1 at a leaf) (M,).
    """

    order: np.ndarray
    points: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    child: np.ndarray


def segment_point(
    q_batch: np.ndarray, start: np.ndarray, end: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of the segments ``start -> end`` to each posture, on the torus.

    With :math:`d = q - a` and :math:`v = b - a` (both wrapped), the fraction is
    :math:`s = \\mathrm{clip}(d \\cdot v / v \\cdot v, 0, 1)` (0 for a
    degenerate segment, :math:`v = 0`) and the distance
    :math:`\\lVert d - s v \\rVert`.

    Args:
        q_batch: Postures (K, n) [rad].
        start: Segment starts (K, n) [rad].
        end: Segment ends (K, n) [rad].

    Returns:
        ``(s (K,) in [0, 1], distance (K,) [rad])``.
    """
    d = wrap(q_batch - start)
    v = wrap(end - start)
    vv = np.einsum("ki,ki->k", v, v)
    s = np.clip(np.einsum("ki,ki->k", d, v) / np.where(vv > 0, vv, 1.0), 0.0, 1.0)
    return s, np.linalg.norm(d - s[:, None] * v, axis=1)


def _runs(mask: np.ndarray, closed: bool) -> list[tuple[np.ndarray, bool]]:
    """Maximal runs of True in a (circular when ``closed``) boolean array.

    Returns:
        ``(positions, whole)`` per run; ``whole`` when the run is the entire
        closed array (no boundary).
    """
    size = len(mask)
    if mask.all():
        return [(np.arange(size), closed)]
    if not mask.any():
        return []
    shift = int(np.flatnonzero(~mask)[0]) if closed else 0
    rolled = np.roll(mask, -shift)
    padded = np.concatenate([[False], rolled, [False]]).astype(int)
    edges = np.flatnonzero(np.diff(padded))
    return [((np.arange(a, b) + shift) % size, False) for a, b in zip(edges[::2], edges[1::2])]


@dataclass
class PreimagePolyline(Preimage):
    """Closed (or open) polylines approximating :math:`\\Sigma(p)` for r = 1.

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

    #: Tolerance [rad] of :meth:`in_set`: a posture of a trajectory picked
    #: from the samples lies on the polyline itself.
    ON_CURVE_TOL: ClassVar[float] = 1e-6
    #: Fraction of a segment within which :meth:`in_set` takes a posture to be
    #: at the segment's end sample.
    AT_SAMPLE: ClassVar[float] = 1e-6

    @classmethod
    def from_loops(
        cls, loops: list[np.ndarray], closed: list[bool] | None = None
    ) -> PreimagePolyline:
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
    def n_components(self) -> int:
        """Number of disjoint components."""
        return len(self.offsets) - 1

    @property
    def parameter(self) -> np.ndarray:
        """The preimage parameter alpha (N,) [rad]."""
        return self.alpha

    @property
    def needs_smoothing(self) -> bool:
        """``False``: a trajectory picked from the samples follows the curve."""
        return False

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
    def torus_tree(self) -> TorusTree:
        """The samples' k-d tree on the torus that :func:`ftp.kernels.locate_kernel` searches."""
        return TorusTree(*kernels.build_tree(np.ascontiguousarray(self.postures, dtype=np.float64)))

    def _locate(
        self,
        q_batch: np.ndarray,
        values: np.ndarray | None = None,
        joint: int = -1,
        spacing: float = 0.0,
    ) -> tuple[Location, Landing]:
        """:func:`ftp.kernels.locate_kernel` on a batch (with the landing when ``joint >= 0``).

        Each row is located on its own, so a batch split over threads
        (:func:`ftp.kernels.run_rows`) gives the same answer.
        """
        q = np.ascontiguousarray(np.atleast_2d(q_batch), dtype=np.float64)
        count = len(q)
        a = np.empty(count, dtype=np.int64)
        b = np.empty(count, dtype=np.int64)
        s, dist, value = np.empty(count), np.empty(count), np.empty(count)
        landed = np.empty(count, dtype=np.bool_)
        kernels.run_rows(  # rows apart, over threads for large batches
            kernels.locate_kernel,
            count,
            q,
            self._kernel_postures,
            *self.torus_tree,
            self._kernel_next,
            self._kernel_prev,
            _EMPTY if values is None else np.ascontiguousarray(values, dtype=np.float64),
            int(joint),
            float(spacing),
            a,
            b,
            s,
            dist,
            value,
            landed,
        )
        return Location(a, b, s, dist), Landing(value, landed)

    @cached_property
    def _kernel_postures(self) -> np.ndarray:
        return np.ascontiguousarray(self.postures, dtype=np.float64)

    @cached_property
    def _kernel_next(self) -> np.ndarray:
        return np.ascontiguousarray(self.next_index, dtype=np.int64)

    @cached_property
    def _kernel_prev(self) -> np.ndarray:
        return np.ascontiguousarray(self.prev_index, dtype=np.int64)

    def locate(self, q_batch: np.ndarray) -> Location:
        """Closest point of the polyline to each posture.

        The closest point lies on one of the two segments around the nearest
        sample ``i``: ``(i, next)`` or ``(i, prev)`` (the former on a tie); it
        is returned as the segment's end samples ``a = i``, ``b`` and the
        fraction ``s`` in [0, 1] from ``a`` to ``b``
        (:func:`segment_point`). At an open end with no segment, ``b = a``
        and ``s = 0``. Compiled (:func:`ftp.kernels.locate_kernel`, which
        finds the nearest sample in :attr:`torus_tree`).

        Args:
            q_batch: Postures (K, n) [rad].

        Returns:
            The :class:`~ftp.preimage.Location`, each field (K,).
        """
        return self._locate(q_batch)[0]

    def landing_value(
        self, values: np.ndarray, ends: np.ndarray, joint: int, spacing: float
    ) -> Landing:
        """Membership value at the landing postures of alternate trajectories.

        The landing point is located on its polyline segment ``(a, b)`` at
        fraction ``s`` (:meth:`locate`) and the value interpolated linearly
        there, :math:`(1 - s)\\,v_a + s\\,v_b`. It counts as landed only when
        it is within two spacings of the polyline and the located point keeps
        the locked angle (to a quarter spacing): a lookup that slid to a
        nearby part of the curve with another locked angle is rejected rather
        than trusted. Compiled with the location, in one call.
        """
        return self._locate(ends, values, joint, spacing)[1]

    def snap(self, q_batch: np.ndarray) -> Nearest:
        """The nearer end of the segment each posture is located on.

        The distance is to the segment (:meth:`locate`), not to that sample.
        """
        a, b, s, dist = self.locate(q_batch)
        return Nearest(dist, np.where(s < 0.5, a, b))

    def regions(self, acceptable: np.ndarray) -> list[RegionSamples]:
        """Maximal runs of acceptable samples along each component (paper eq. 6).

        A whole loop when every sample of a closed component is acceptable.
        """
        out: list[RegionSamples] = []
        for c in range(self.n_components):
            lo, hi = self.offsets[c], self.offsets[c + 1]
            for local, whole in _runs(acceptable[lo:hi], bool(self.closed[c])):
                out.append(RegionSamples(c, local + lo, whole, None))
        return out

    def in_set(self, q_batch: np.ndarray, member: np.ndarray, spacing: float) -> np.ndarray:
        """On the curve (within :attr:`ON_CURVE_TOL`) inside a run of members.

        A posture is in the set when it lies on a segment whose two ends are
        members, or on a member sample itself (``s`` within :attr:`AT_SAMPLE`
        of an end): the last sample of a run is in the set, the segment from
        it to a non-member is not. ``spacing`` is not used: the postures are
        expected on the curve.
        """
        a, b, s, dist = self.locate(q_batch)
        on_member = (member[a] & member[b]) | (member[a] & (s <= self.AT_SAMPLE))
        on_member |= member[b] & (s >= 1.0 - self.AT_SAMPLE)
        return np.asarray((dist <= self.ON_CURVE_TOL) & on_member)

    def plan_arrays(self, offset: int) -> dict[str, np.ndarray]:
        """``alpha``: the parameter of each sample (N,) [rad]."""
        return {"alpha": self.alpha}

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
