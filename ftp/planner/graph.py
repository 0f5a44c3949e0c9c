"""Part 2b: the connectivity graph of regions and its search (paper Fig. 9)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

from .regions import Region

if TYPE_CHECKING:
    from .causes import StepCauses

__all__ = ["build_graph", "search", "Blocking", "Closest", "closest_intersection", "diagnose"]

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


def search(graph: nx.DiGraph, last_step: int) -> list[tuple[int, int]] | None:
    """Region sequence from the first step to the last, or ``None``."""
    g = graph.copy()
    g.add_node(START)
    g.add_node(GOAL)
    for node, data in graph.nodes(data=True):
        if data["step"] == 0:
            g.add_edge(START, node, weight=1.0 / data["size"])
        if data["step"] == last_step:
            g.add_edge(node, GOAL, weight=0.0)
    try:
        path = nx.shortest_path(g, START, GOAL, weight="weight")
    except nx.NetworkXNoPath:
        return None
    return [node for node in path if node not in (START, GOAL)]


@dataclass
class Blocking:
    """Why no fault-tolerant trajectory exists.

    Attributes:
        empty_steps: Steps where A is empty.
        joints_empty: For each joint name, the steps where F_j alone is empty.
        furthest_step: Last step a region sequence from the start reaches.
        message: One paragraph for the user.
        closest: How near the tolerant sets came to intersecting at the
            blocking steps (:func:`closest_intersection`), or ``None``.
        causes: Per blocking joint and step, the preimage samples lost to
            each cause (:func:`ftp.planner.causes.explain`).
    """

    empty_steps: list[int] = field(default_factory=list)
    joints_empty: dict[str, list[int]] = field(default_factory=dict)
    blocking_joints: list[str] = field(default_factory=list)
    furthest_step: int = -1
    message: str = ""
    closest: Closest | None = None
    causes: list[StepCauses] = field(default_factory=list)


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
    lines = ["no fault-tolerant trajectory exists for this task."]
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
    return Blocking(empty, joints_empty, blocking, reach, "\n".join(lines))


@dataclass(frozen=True)
class Closest:
    r"""The best intersection of the tolerant sets at the blocking steps.

    Attributes:
        steps: The steps examined: where A is empty or, when it is empty
            nowhere, the five steps around the furthest one reached.
        largest_acceptable: :math:`\max_k |A_k|` over those steps [samples].
        step: The worst of them: where the best posture tolerates the fewest
            failures (ties: the smallest leave-one-out share below).
        tolerated: :math:`\max_{\theta} |\{j : \theta \in F_j\}|` at ``step``,
            the most failures one posture there tolerates.
        joints: n, the number of failures there are.
        blocking_joint: The joint :math:`b` whose failure, left out, leaves the
            largest intersection :math:`\cap_{j \ne b} F_j` at ``step``.
        share_without: :math:`|\cap_{j \ne b} F_j| / |\Sigma(p_k)|` at ``step``.
        share_blocking: :math:`|F_b| / |\Sigma(p_k)|` at ``step``.
    """

    steps: list[int]
    largest_acceptable: int
    step: int
    tolerated: int
    joints: int
    blocking_joint: str
    share_without: float
    share_blocking: float

    def text(self, times: np.ndarray) -> str:
        """One sentence: how little A missed by."""
        return (
            f"Closest: at step {self.step} (t = {times[self.step]:.2f} s) the best posture "
            f"tolerates {self.tolerated} of {self.joints} failures; "
            f"{100 * self.share_without:.1f}% of the preimage tolerates every failure but "
            f"{self.blocking_joint}'s and {100 * self.share_blocking:.1f}% tolerates "
            f"{self.blocking_joint}'s, and the two do not meet (largest |A| over steps "
            f"{self.steps[0]}-{self.steps[-1]}: {self.largest_acceptable} sample(s))."
        )

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {
            "steps": list(self.steps),
            "largest_acceptable": self.largest_acceptable,
            "step": self.step,
            "tolerated": self.tolerated,
            "joints": self.joints,
            "blocking_joint": self.blocking_joint,
            "share_without": round(self.share_without, 4),
            "share_blocking": round(self.share_blocking, 4),
        }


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
