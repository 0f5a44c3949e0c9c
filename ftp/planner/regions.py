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

from ..preimage import Preimage, project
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


def find_regions(step: int, sets: StepSets) -> list[Region]:
    """Group the acceptable samples of one step into regions, numbered in order.

    The connected sets are the preimage's own
    (:meth:`~ftp.preimage.Preimage.regions`): runs along a polyline, connected
    vertex sets on a mesh.
    """
    parts = sets.preimage.regions(sets.acceptable)
    return [Region(step, i, *part) for i, part in enumerate(parts)]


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
    preimage_next: Preimage,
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
    dist, landing = preimage_next.snap(moved)
    target_region = labels_next[landing]
    good = ok & (dist < 2.0 * problem.spacing) & (target_region >= 0)
    links: dict[tuple[int, int], int] = {}
    for i, j in zip(owner[good], target_region[good]):
        links[(int(i), int(j))] = links.get((int(i), int(j)), 0) + 1
    return links
