"""Part 2b: the connectivity graph of regions and its search (paper Fig. 9), and why it fails.

When no region sequence spans the path, :func:`diagnose` and
:func:`closest_intersection` say why, in the records of
:mod:`ftp.planner.verdict`.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import NamedTuple

import networkx as nx
import numpy as np

from .problem import PlanningProblem
from .regions import Region, link_regions, region_labels
from .sweep import StepSets
from .verdict import NONE_EXISTS, Blocking, Closest

__all__ = [
    "RegionGraph",
    "build_graph",
    "region_graph",
    "search",
    "closest_intersection",
    "diagnose",
]

START, GOAL = "start", "goal"


def build_graph(regions: list[list[Region]], links: list[dict[tuple[int, int], int]]) -> nx.DiGraph:
    """Directed graph with a node ``(k, i)`` per region and an edge per link.

    Edge weights favour large regions: entering region ``v`` costs
    ``1 / size(v)``, so the search prefers sequences with room to move.
    """
    graph = nx.DiGraph()
    for step_regions in regions:
        for r in step_regions:
            graph.add_node(
                (r.step, r.index),
                step=r.step,
                size=r.size,
                component=r.component,
                whole_loop=r.whole_loop,
            )
    for k, step_links in enumerate(links):
        for (i, j), count in step_links.items():
            size = regions[k + 1][j].size
            graph.add_edge((k, i), (k + 1, j), count=count, weight=1.0 / size)
    return graph


class RegionGraph(NamedTuple):
    """Result of :func:`region_graph`.

    Attributes:
        labels: Region index of every sample, per step (-1 outside any region).
        graph: The regions' connectivity graph (nodes ``(k, i)``).
    """

    labels: list[np.ndarray]
    graph: nx.DiGraph


def region_graph(
    problem: PlanningProblem, sets: list[StepSets], regions: list[list[Region]]
) -> RegionGraph:
    """Link the regions of every step to those of the next, and build their graph.

    The regions may be those of A (Part 2) or any other partition of the
    samples (the best effort's regions of equal tolerated joints).
    """
    labels = [region_labels(s.preimage.size, r) for s, r in zip(sets, regions, strict=True)]
    links = [
        link_regions(
            problem, k, regions[k], sets[k + 1].preimage, labels[k + 1], sets[k].preimage.postures
        )
        for k in range(problem.steps - 1)
    ]
    return RegionGraph(labels, build_graph(regions, links))


def search(
    graph: nx.DiGraph, last_step: int, starts: Collection[tuple[int, int]] | None = None
) -> list[tuple[int, int]] | None:
    """Region sequence from the first step to the last, or ``None``.

    Args:
        graph: The region graph (:func:`build_graph`).
        last_step: The last step ``P - 1``.
        starts: The step-0 regions a sequence may begin in (the start
            posture's, :mod:`ftp.planner.start`); every one when ``None``.
    """
    g = graph.copy()
    g.add_node(START)
    g.add_node(GOAL)
    for node, data in graph.nodes(data=True):
        if data["step"] == 0 and (starts is None or node in starts):
            g.add_edge(START, node, weight=1.0 / data["size"])
        if data["step"] == last_step:
            g.add_edge(node, GOAL, weight=0.0)
    try:
        path = nx.shortest_path(g, START, GOAL, weight="weight")
    except nx.NetworkXNoPath:
        return None
    return [node for node in path if node not in (START, GOAL)]


def _ranges(steps: list[int], times: np.ndarray) -> str:
    if not steps:
        return "none"
    out, start, prev = [], steps[0], steps[0]
    for s in [*steps[1:], None]:
        if s is not None and s == prev + 1:
            prev = s
            continue
        out.append(
            f"{start}-{prev} (t = {times[start]:.2f}-{times[prev]:.2f} s)"
            if prev != start
            else f"{start} (t = {times[start]:.2f} s)"
        )
        if s is not None:
            start = prev = s
    return ", ".join(out)


def _pinch(
    reach: int,
    acceptable_counts: np.ndarray,
    exclusive_counts: np.ndarray,
    joint_names: list[str],
    times: np.ndarray,
) -> tuple[str, list[str]]:
    """Where region sequences stop: how narrow A is there and whose failure narrows it."""
    lo, hi = max(reach - 2, 0), min(reach + 3, len(times))
    window = slice(lo, hi)
    narrowest = int(acceptable_counts[window].min())
    excluded = exclusive_counts[:, window].sum(axis=1)
    worst = int(np.argmax(excluded))
    if excluded[worst] == 0:
        text = (
            f"  Around steps {lo}-{hi - 1} (t = {times[lo]:.2f}-{times[hi - 1]:.2f} s) A is at "
            f"most {narrowest} sample(s) wide, and no single failure explains the neck (every "
            "posture excluded there is intolerant to two failures or more)."
        )
        return text, []
    text = (
        f"  Around steps {lo}-{hi - 1} (t = {times[lo]:.2f}-{times[hi - 1]:.2f} s) A is at "
        f"most {narrowest} sample(s) wide; the failure that removes most postures there is "
        f"{joint_names[worst]}'s ({int(excluded[worst])} samples there are tolerant to every "
        "other failure but not to it). A narrow neck can be a sampling artefact: a finer "
        "preimage spacing (spacing_deg, --spacing) tells a real gap from a sampled one."
    )
    return text, [joint_names[worst]]


def diagnose(
    graph: nx.DiGraph,
    acceptable_counts: np.ndarray,
    tolerant_counts: np.ndarray,
    joint_names: list[str],
    times: np.ndarray,
    exclusive_counts: np.ndarray,
) -> Blocking:
    """Explain a failed search: which joints and which steps empty A.

    Args:
        graph: The region graph.
        acceptable_counts: Acceptable samples per step (P,).
        tolerant_counts: Tolerant samples per joint and step (n, P).
        joint_names: Joint names in model order.
        times: Step times [s].
        exclusive_counts: Per joint and step (n, P), the samples tolerant to
            every failure but that joint's; used to name the joint to blame
            when A is never empty but its regions do not connect.

    Returns:
        The verdict's reason, steps and joints (:func:`closest_intersection`
        and :func:`~ftp.planner.causes.explain` add the closest miss and the
        causes).
    """
    empty = [int(k) for k in np.flatnonzero(acceptable_counts == 0)]
    joints_empty = {
        name: [int(k) for k in np.flatnonzero(tolerant_counts[j] == 0)]
        for j, name in enumerate(joint_names)
    }
    reach = -1
    starts = [v for v, d in graph.nodes(data=True) if d["step"] == 0]
    if starts:
        seen = set()
        for s in starts:
            seen |= nx.descendants(graph, s) | {s}
        reach = max(graph.nodes[v]["step"] for v in seen)
    blocking = [name for name, steps in joints_empty.items() if steps]
    lines = [NONE_EXISTS]
    if empty:
        lines.append(f"The acceptable set A is empty at steps {_ranges(empty, times)}.")
        for name in blocking:
            lines.append(
                f"  {name}: no posture is tolerant to its failure at steps "
                f"{_ranges(joints_empty[name], times)}."
            )
        if not blocking:
            worst = int(np.argmin(tolerant_counts[:, empty].sum(axis=1)))
            blocking = [joint_names[worst]]
            lines.append(
                "  every F_j is non-empty there but they do not intersect; "
                f"the most restrictive is {joint_names[worst]}."
            )
    else:
        lines.append(
            "A is non-empty at every step, but its regions do not connect: "
            f"from the start, region sequences reach step {reach} "
            f"(t = {times[max(reach, 0)]:.2f} s) and no further."
        )
        if reach >= 0:
            text, blocking = _pinch(reach, acceptable_counts, exclusive_counts, joint_names, times)
            lines.append(text)
    return Blocking(
        empty_steps=empty,
        joints_empty=joints_empty,
        blocking_joints=blocking,
        furthest_step=reach,
        reason="\n".join(lines),
        times=tuple(float(t) for t in times),
    )


def closest_intersection(
    tolerant: list[np.ndarray], blocking: Blocking, joint_names: list[str]
) -> Closest:
    r"""How near :math:`A = \cap_j F_j` came to connecting, at the blocking steps.

    At each examined step k, with :math:`c(\theta) = |\{j : \theta \in F_j\}|`,
    the best posture tolerates :math:`\max_\theta c(\theta)` failures, and for
    each joint b the leave-one-out intersection
    :math:`I_b = \cap_{j \ne b} F_j` has share :math:`|I_b| / N_k`. The worst
    step minimises :math:`(\max_\theta c, \max_b |I_b| / N_k)`; there the
    blocking joint is :math:`\arg\max_b |I_b|`.

    Args:
        tolerant: :math:`F_j` membership (n, N_k) of every step.
        blocking: The diagnosis (empty steps and furthest step reached).
        joint_names: Joint names in model order.
    """
    if blocking.empty_steps:
        steps = list(blocking.empty_steps)
    else:
        reach = max(blocking.furthest_step, 0)
        steps = list(range(max(reach - 2, 0), min(reach + 3, len(tolerant))))
    best: tuple[int, float, int, int, float] | None = None
    largest = 0
    for k in steps:
        member = np.asarray(tolerant[k], dtype=bool)
        n, size = member.shape
        count = member.sum(axis=0)
        largest = max(largest, int((count == n).sum()))
        # |I_b|: samples in every F_j but possibly F_b, i.e. count >= n - 1 and
        # (count == n or the one missing joint is b)
        leave_one_out = np.array(
            [int(((count == n) | ((count == n - 1) & ~member[b])).sum()) for b in range(n)]
        )
        b = int(np.argmax(leave_one_out))
        key = (
            int(count.max(initial=0)),
            float(leave_one_out[b] / max(size, 1)),
            k,
            b,
            float(member[b].sum() / max(size, 1)),
        )
        if best is None or key[:2] < best[:2]:
            best = key
    assert best is not None, "no step to examine"
    tolerated, share, k, b, share_b = best
    return Closest(
        steps=steps,
        largest_acceptable=largest,
        step=int(k),
        tolerated=int(tolerated),
        joints=len(joint_names),
        blocking_joint=joint_names[int(b)],
        share_without=float(share),
        share_blocking=float(share_b),
    )
