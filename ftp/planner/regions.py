"""Part 2a: disjoint regions of acceptable postures and their links in time.

A region :math:`R_i^{t_k}` is a maximal run of acceptable samples along one
component of :math:`\\Sigma(p_k)` (paper eq. 6); a whole loop when every sample
of the component is acceptable. Region :math:`R_i^{t_k}` is linked to
:math:`R_j^{t_{k+1}}` when the least-norm motion of one of its postures to
:math:`p_{k+1}` lands in :math:`R_j^{t_{k+1}}`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components

from ..preimage import AnyPreimage, PreimageMesh, project
from .problem import PlanningProblem
from .sweep import StepSets

__all__ = ["Region", "find_regions", "link_regions", "region_labels"]


@dataclass(frozen=True)
class Region:
    """One region of acceptable postures.

    Attributes:
        step: Path step ``k``.
        index: Region number within the step.
        component: Preimage component it lies on.
        samples: Sample indices, in order along the component.
        whole_loop: Whether it is an entire closed component (no boundary).
        boundary_distance: For mesh regions (r = 2), each sample's graph
            distance to the nearest vertex outside A [rad]; ``None`` on a
            polyline, where it follows from the order of the samples.
    """

    step: int
    index: int
    component: int
    samples: np.ndarray
    whole_loop: bool
    boundary_distance: np.ndarray | None = None

    @property
    def size(self) -> int:
        """Number of samples."""
        return len(self.samples)

    def margins(self, spacing: float, cap: float) -> np.ndarray:
        """Distance of each sample to the region's boundary [rad], capped."""
        if self.boundary_distance is not None:
            return np.minimum(self.boundary_distance, cap)
        if self.whole_loop:
            return np.full(self.size, cap)
        u = np.arange(self.size)
        return np.minimum(np.minimum(u + 1, self.size - u) * spacing, cap)


def _runs(mask: np.ndarray, closed: bool) -> list[tuple[np.ndarray, bool]]:
    """Maximal runs of True in a (circular when ``closed``) boolean array."""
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


def _mesh_regions(step: int, mesh: PreimageMesh, acceptable: np.ndarray) -> list[Region]:
    """Connected sets of acceptable vertices of a mesh, with boundary distances."""
    inside = np.flatnonzero(acceptable)
    if len(inside) == 0:
        return []
    sub_graph = mesh.graph[inside][:, inside]
    count, labels = connected_components(sub_graph, directed=False)
    distance = mesh.distance_to(~acceptable)
    regions = []
    for label in range(count):
        samples = inside[labels == label]
        component = int(mesh.component_of[samples[0]])
        whole = bool(np.all(acceptable[mesh.component_of == component]))
        regions.append(Region(step, label, component, samples, whole, distance[samples]))
    return regions


def find_regions(step: int, sets: StepSets) -> list[Region]:
    """Group the acceptable samples of one step into regions."""
    pre = sets.preimage
    acceptable = sets.acceptable
    if isinstance(pre, PreimageMesh):
        return _mesh_regions(step, pre, acceptable)
    regions: list[Region] = []
    for c in range(pre.n_components):
        lo, hi = pre.offsets[c], pre.offsets[c + 1]
        for local, whole in _runs(acceptable[lo:hi], bool(pre.closed[c])):
            regions.append(Region(step, len(regions), c, local + lo, whole))
    return regions


def region_labels(size: int, regions: list[Region]) -> np.ndarray:
    """Region index of every sample of a step (-1 outside A)."""
    labels = np.full(size, -1)
    for region in regions:
        labels[region.samples] = region.index
    return labels


def link_regions(
    problem: PlanningProblem,
    k: int,
    regions_k: list[Region],
    preimage_next: AnyPreimage,
    labels_next: np.ndarray,
    postures_k: np.ndarray,
) -> dict[tuple[int, int], int]:
    """Links from the regions of step ``k`` to those of step ``k + 1``.

    Returns:
        ``{(i, j): number of postures of R_i whose least-norm motion lands in R_j}``.
    """
    if not regions_k:
        return {}
    samples = np.concatenate([r.samples for r in regions_k])
    owner = np.concatenate([np.full(r.size, r.index) for r in regions_k])
    moved, ok = project(problem.kmap, postures_k[samples], problem.targets[k + 1], iterations=6)
    if isinstance(preimage_next, PreimageMesh):
        dist, landing = preimage_next.nearest(moved)
    else:
        a, b, s, dist = preimage_next.locate(moved)
        landing = np.where(s < 0.5, a, b)
    target_region = labels_next[landing]
    good = ok & (dist < 2.0 * problem.spacing) & (target_region >= 0)
    links: dict[tuple[int, int], int] = {}
    for i, j in zip(owner[good], target_region[good]):
        links[(int(i), int(j))] = links.get((int(i), int(j)), 0) + 1
    return links
