r"""When no fault-tolerant trajectory exists: the most tolerant one.

The backward sweep (Part 1) already says, for every posture
:math:`\theta \in \Sigma(p_k)`, which failures it tolerates: the joints
:math:`T_k(\theta) = \{j : \theta \in F_j^{t_k}\}`. :math:`F_j^{t_k}` does
not depend on what the arm does after :math:`t_k` without a failure (the
alternate trajectory starts at :math:`\theta` and follows the law to the
end), so a trajectory :math:`\theta_0, \dots, \theta_{P-1}` tolerates a
failure of joint j at :math:`t_k` exactly when :math:`j \in T_k(\theta_k)`.

With per-joint failure rates :math:`\lambda_j` (one joint fails; which one
in proportion to its rate) and the failure instant uniform in time, the
share of failures the trajectory tolerates is

.. math::

    s(\theta) = \sum_j \frac{\lambda_j}{\sum_i \lambda_i}
        \sum_k w_k \,[\,j \in T_k(\theta_k)\,],
    \qquad w_k = \frac{t_{k+1} - t_{k-1}}{2 (t_{P-1} - t_0)}

(trapezoid weights, :math:`t_{-1} = t_0`, :math:`t_P = t_{P-1}`; they sum to
one). As Part 2 does for :math:`A`, the postures of each step are grouped
into regions, here maximal connected sets of equal :math:`T_k` among the
postures the arm may pass through without a failure (within the limits,
collision free, the whole arm's :math:`\sigma_{min}` above the floor); regions of
consecutive steps are linked when the least-norm motion of one of a region's
postures lands in the other (:func:`~ftp.planner.regions.link_regions`).
The region sequence maximising :math:`\sum_k w_k \sum_{j \in T_k} \lambda_j`
is found by dynamic programming over the steps (ties: the sequence through
the largest regions), and the trajectory is picked inside it away from the
region boundaries (:func:`~ftp.planner.trajectory.select_trajectory`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import networkx as nx
import numpy as np

from .graph import region_graph
from .problem import PlanningProblem
from .regions import Region
from .sweep import StepSets
from .trajectory import select_trajectory, smooth_on_mesh

__all__ = [
    "BestEffort",
    "BestEffortPlan",
    "IntolerantWindow",
    "most_tolerant",
    "best_sequence",
    "signature_regions",
    "step_weights",
]


def step_weights(times: np.ndarray) -> np.ndarray:
    """Trapezoid weights (P,) of the step times, summing to one.

    :math:`w_k = (t_{k+1} - t_{k-1}) / (2 (t_{P-1} - t_0))` with the ends
    clamped: the share of a failure instant uniform in :math:`[t_0, t_{P-1}]`
    that step k stands for.
    """
    times = np.asarray(times, dtype=float)
    if len(times) == 1:
        return np.ones(1)
    gaps = np.diff(times)
    weights = np.zeros(len(times))
    weights[:-1] += gaps / 2
    weights[1:] += gaps / 2
    return weights / weights.sum()


@dataclass(frozen=True)
class IntolerantWindow:
    """A stretch of the trajectory where one joint's failure is not tolerated.

    Attributes:
        joint: The joint's name.
        first_step: First step of the stretch.
        last_step: Last step of the stretch.
        start_s: :math:`t` of the first step [s].
        end_s: :math:`t` of the last step [s].
    """

    joint: str
    first_step: int
    last_step: int
    start_s: float
    end_s: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "joint": self.joint,
            "steps": [self.first_step, self.last_step],
            "time_s": [round(self.start_s, 6), round(self.end_s, 6)],
        }


@dataclass(frozen=True)
class BestEffort:
    r"""Which failures a trajectory is predicted to tolerate, and the share.

    Attributes:
        joint_names: Joint names in model order (n,).
        times: Step times (P,) [s].
        tolerated: :math:`[\,j \in T_k(\theta_k)\,]` (n, P).
        rates: The failure rates :math:`\lambda_j` (n,), normalised to sum to one.
    """

    joint_names: list[str]
    times: np.ndarray
    tolerated: np.ndarray
    rates: np.ndarray

    @property
    def per_joint(self) -> np.ndarray:
        r"""Share of each joint's failure instants tolerated, :math:`\sum_k w_k [\cdot]` (n,)."""
        return np.asarray(self.tolerated @ step_weights(self.times))

    @property
    def predicted_tolerated(self) -> float:
        """Share of failures tolerated, weighted by the rates (the :math:`s` above)."""
        return float(self.rates @ self.per_joint)

    def windows(self) -> list[IntolerantWindow]:
        """Every maximal run of steps where a joint's failure is not tolerated, by joint."""
        out = []
        for j, name in enumerate(self.joint_names):
            bad = np.flatnonzero(~self.tolerated[j])
            if not bad.size:
                continue
            breaks = np.flatnonzero(np.diff(bad) > 1)
            for first, last in zip(
                np.r_[bad[0], bad[breaks + 1]], np.r_[bad[breaks], bad[-1]], strict=True
            ):
                out.append(
                    IntolerantWindow(
                        name,
                        int(first),
                        int(last),
                        float(self.times[first]),
                        float(self.times[last]),
                    )
                )
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready form (``summary.json``'s ``predicted_tolerated`` and windows)."""
        return {
            "predicted_tolerated": {
                "overall": round(self.predicted_tolerated, 6),
                "per_joint": {
                    name: round(float(share), 6)
                    for name, share in zip(self.joint_names, self.per_joint, strict=True)
                },
            },
            "failure_rates": {
                name: round(float(rate), 6)
                for name, rate in zip(self.joint_names, self.rates, strict=True)
            },
            "intolerant_windows": [w.as_dict() for w in self.windows()],
        }


class BestEffortPlan(NamedTuple):
    """Result of :func:`most_tolerant`.

    Attributes:
        trajectory: The most tolerant trajectory (P, n) [rad], unwrapped.
        prediction: What it is predicted to tolerate.
        regions: Regions of equal tolerated joints, per step.
        signatures: Each region's tolerated joints (bit j for joint j), per step.
        graph: Their links (nodes ``(k, i)``).
        sequence: The region sequence used.
    """

    trajectory: np.ndarray
    prediction: BestEffort
    regions: list[list[Region]]
    signatures: list[np.ndarray]
    graph: nx.DiGraph
    sequence: list[tuple[int, int]]


def signature_regions(step: int, sets: StepSets) -> tuple[list[Region], np.ndarray]:
    """Regions of equal tolerated joints among the postures the arm may pass through.

    A sample's signature is :math:`\\sum_{j \\in T_k} 2^j`; samples the arm
    may not pass through without a failure (:attr:`StepSets.passable`: outside
    the limits, in collision, the whole arm singular) are in no region.

    Returns:
        The regions, numbered in order, and each one's signature (R,).
    """
    bits = 1 << np.arange(sets.tolerant.shape[0], dtype=np.int64)
    signature = bits @ sets.tolerant.astype(np.int64)
    passable = sets.passable
    regions: list[Region] = []
    signatures: list[int] = []
    for value in np.unique(signature[passable]):
        for part in sets.preimage.regions(passable & (signature == value)):
            regions.append(Region(step, len(regions), *part))
            signatures.append(int(value))
    return regions, np.array(signatures, dtype=np.int64)


def best_sequence(
    graph: nx.DiGraph, scores: dict[tuple[int, int], float], steps: int
) -> list[tuple[int, int]] | None:
    """The region sequence from step 0 to step ``steps - 1`` of highest total score.

    Dynamic programming over the steps (the graph only links step k to
    k + 1). Among sequences of equal score (to 1e-12) the one whose regions
    are largest (least :math:`\\sum 1 / |R|`) wins, as in Part 2's search.

    Args:
        graph: Nodes ``(k, i)`` with a ``size`` attribute, edges k -> k + 1.
        scores: Each node's score.
        steps: P.

    Returns:
        One node per step, or ``None`` when no sequence spans the path.
    """
    best: dict[tuple[int, int], tuple[float, float]] = {}
    previous: dict[tuple[int, int], tuple[int, int] | None] = {}
    layers: list[list[tuple[int, int]]] = [[] for _ in range(steps)]
    for node, data in graph.nodes(data=True):
        layers[data["step"]].append(node)
    for node in layers[0]:
        best[node] = (scores[node], 1.0 / graph.nodes[node]["size"])
        previous[node] = None

    def key(value: tuple[float, float]) -> tuple[float, float]:
        return (round(value[0], 12), -value[1])

    for k in range(steps - 1):
        for node in sorted(layers[k]):
            if node not in best:
                continue
            score, room = best[node]
            for after in sorted(graph.successors(node)):
                value = (score + scores[after], room + 1.0 / graph.nodes[after]["size"])
                if after not in best or key(value) > key(best[after]):
                    best[after] = value
                    previous[after] = node
    ends = [node for node in layers[-1] if node in best]
    if not ends:
        return None
    last: tuple[int, int] | None = max(sorted(ends), key=lambda v: key(best[v]))
    sequence = []
    while last is not None:
        sequence.append(last)
        last = previous[last]
    return sequence[::-1]


def most_tolerant(
    problem: PlanningProblem, sets: list[StepSets], rates: np.ndarray | None = None
) -> BestEffortPlan | None:
    """The trajectory tolerating the largest rate-weighted share of failures.

    Args:
        problem: The planning problem (its failure rates by default).
        sets: The swept sets of every step.
        rates: Failure rates (n,) (normalised here), or ``None`` for the
            problem's.

    Returns:
        The :class:`BestEffortPlan`, or ``None`` when not even a trajectory
        without failures links the path's steps (then no posture sequence
        exists within the limits, collision free and away from singularities).
    """
    rates = problem.failure_rates if rates is None else np.asarray(rates, dtype=float)
    rates = rates / rates.sum()
    n = problem.robot.n
    weights = step_weights(problem.times)
    parts = [signature_regions(k, s) for k, s in enumerate(sets)]
    regions = [p[0] for p in parts]
    signatures = [p[1] for p in parts]
    labels, graph = region_graph(problem, sets, regions)
    bits = 1 << np.arange(n, dtype=np.int64)
    scores = {
        (k, i): float(weights[k] * (rates @ ((signature & bits) > 0)))
        for k, step_signatures in enumerate(signatures)
        for i, signature in enumerate(step_signatures)
    }
    sequence = best_sequence(graph, scores, problem.steps)
    if sequence is None:
        return None
    chosen = [regions[k][i] for k, i in sequence]
    trajectory = select_trajectory(
        chosen,
        sets,
        problem.spacing,
        float(np.deg2rad(problem.settings.margin_deg)),
        problem.settings.smoothness,
        problem.times,
        problem.robot.velocity_limit,
    )
    tolerated = np.array([(signatures[k][i] & bits) > 0 for k, i in sequence]).T
    if sets[0].preimage.needs_smoothing:
        keep = [labels[k] == i for k, i in sequence]
        trajectory = smooth_on_mesh(problem, trajectory, sets, keep, list(tolerated.T))
    prediction = BestEffort(list(problem.robot.joint_names), problem.times, tolerated, rates)
    return BestEffortPlan(trajectory, prediction, regions, signatures, graph, sequence)
