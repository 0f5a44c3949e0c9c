"""A start posture: where the arm is when the path begins, and which region of A it is in.

``[task] start`` gives the arm's posture :math:`\\theta_s` at :math:`t_0`. The
planner then only searches region sequences that begin in the region
:math:`R_i^{t_0}` of A holding :math:`\\theta_s`: the arm reaches the
trajectory's first posture from :math:`\\theta_s` by a self-motion along
:math:`\\Sigma(p_0)` that never leaves A (a region is a connected set of A on
the preimage).

The start posture must lie on the path's first point, within the executor's
position tolerance: :math:`\\lVert f(\\theta_s) - p_0 \\rVert \\le` ``[controller]
position_tolerance``. A posture elsewhere would need an approach motion from
it to the path, which the planner neither plans nor certifies; accepting it
would promise something of a motion nobody checked. The refusal names the
least-norm motion's end on :math:`\\Sigma(p_0)` (the posture Newton steps
:math:`\\theta \\leftarrow \\theta + J^+ (p_0 - f(\\theta))` reach from
:math:`\\theta_s`, the motion the planner links regions with) and the region
it lands in, so that the user may start there.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import networkx as nx
import numpy as np

from ..angles import wrap
from ..exceptions import TaskFileError
from ..preimage import project
from .graph import search
from .problem import START_FIELD, Margins, PlanningProblem, degrees_text
from .regions import Region, region_labels
from .sweep import StepSets

__all__ = [
    "StartRegion",
    "StartSearch",
    "locate_start",
    "region_text",
    "search_from_start",
    "start_summary",
]


class StartRegion(NamedTuple):
    """Where the start posture lies at step 0.

    Attributes:
        posture: The start posture on :math:`\\Sigma(p_0)` (n,) [rad] (the
            task's, projected onto the first point within the tolerance).
        sample: The step-0 preimage sample it counts in.
        region: The index of its region of A at step 0, or -1 (none).
    """

    posture: np.ndarray
    sample: int
    region: int


def start_summary(given: np.ndarray | None, start: StartRegion | None) -> dict[str, Any] | None:
    """``summary.json``'s ``start``: the posture given [deg] and its region of A at step 0.

    ``region`` is ``None`` where the start posture was not located (A empty
    at step 0, or no sweep: a structural verdict). ``None`` without a start
    posture.
    """
    if given is None:
        return None
    return {
        "posture_deg": [round(float(a), 6) for a in np.rad2deg(given)],
        "region": None if start is None else int(start.region),
    }


def region_text(sets: StepSets, regions: list[Region]) -> str:
    """The regions of A at one step, each with its size and its middle posture."""
    if not regions:
        return "there is none"
    parts = []
    for r in regions:
        middle = sets.preimage.postures[r.samples[r.size // 2]]
        parts.append(f"region {r.index} ({r.size} samples, e.g. {degrees_text(middle)})")
    return "; ".join(parts)


def locate_start(
    problem: PlanningProblem, sets: StepSets, regions: list[Region]
) -> StartRegion | None:
    """The region of A at step 0 holding the task's start posture.

    The posture (within the position tolerance of :math:`p_0`, see
    :func:`check_start`) is projected onto :math:`\\Sigma(p_0)` and counts in
    the sample it snaps to (:meth:`~ftp.preimage.Preimage.snap`, within two
    spacings, the rule links land by).

    Returns:
        ``None`` without a start posture, or when A is empty at step 0 (no
        trajectory exists from any start: the verdict says why); else where
        it lies, ``region`` -1 when in no region and the problem has margins
        (a certification repair round, whose stricter A may leave it out:
        the round then finds none).

    Raises:
        TaskFileError: Field ``task.start``, when the start posture is in no
            region of A at step 0 (without margins): which failures it does
            not tolerate, and the regions there are.
    """
    start = problem.task.start
    if start is None or not regions:
        return None
    moved, ok = project(problem.kmap, start[None], problem.targets[0])
    posture = moved[0] if ok[0] else wrap(np.asarray(start))
    distance, sample = sets.preimage.snap(posture[None])
    index = int(sample[0])
    labels = region_labels(sets.preimage.size, regions)
    region = int(labels[index]) if distance[0] < 2.0 * problem.spacing else -1
    if region >= 0 or problem.margins != Margins():
        return StartRegion(posture, index, region)
    names = problem.robot.joint_names
    if distance[0] >= 2.0 * problem.spacing:
        why = f"it is {distance[0]:.3g} rad from the sampled preimage of the first point"
    elif not sets.passable[index]:
        why = "the arm may not pass it even without a failure (limits, collision or singularity)"
    else:
        intolerant = [names[j] for j in np.flatnonzero(~sets.tolerant[:, index])]
        why = "it does not tolerate the failure of " + ", ".join(intolerant)
    reason = (
        f"in no tolerant region at step 0: {why}; the regions of A at step 0: "
        f"{region_text(sets, regions)}"
    )
    raise TaskFileError(problem.task.file or problem.task.name, START_FIELD, reason)


class StartSearch(NamedTuple):
    """Result of :func:`search_from_start`.

    Attributes:
        start: Where the start posture lies at step 0, or ``None`` (no start
            posture, or A empty at step 0).
        sequence: The region sequence found, or ``None``.
    """

    start: StartRegion | None
    sequence: list[tuple[int, int]] | None


def search_from_start(
    problem: PlanningProblem, graph: nx.DiGraph, sets: StepSets, regions: list[Region]
) -> StartSearch:
    """The region sequence spanning the path from the start posture's region (any without one).

    Args:
        problem: The problem (its task's ``start``).
        graph: The region graph.
        sets: The sets of step 0.
        regions: The regions of A at step 0.

    Raises:
        TaskFileError: Field ``task.start`` (without margins), when the start
            posture is in no region of A at step 0 (:func:`locate_start`), or
            when no sequence spans the path from its region while one does
            from another: how far its sequences reach and the regions that
            do span it. (When none spans the path from any region, the
            plan's verdict says why, whatever the start.)
    """
    last = problem.steps - 1
    start = locate_start(problem, sets, regions)
    if start is None:
        return StartSearch(None, search(graph, last))
    if start.region < 0:
        return StartSearch(start, None)
    node = (0, start.region)
    sequence = search(graph, last, [node])
    if sequence is not None or problem.margins != Margins():
        return StartSearch(start, sequence)
    spanning = [r for r in regions if search(graph, last, [(0, r.index)]) is not None]
    if not spanning:
        return StartSearch(start, None)
    reach = max(graph.nodes[v]["step"] for v in nx.descendants(graph, node) | {node})
    reason = (
        f"no region sequence spans the path from the start posture's region {start.region} "
        f"at step 0 (at spacing_deg = {problem.settings.spacing_deg:g}): its sequences reach "
        f"step {reach} (t = {problem.times[reach]:.2f} s); the regions of step 0 that "
        f"span the path: {region_text(sets, spanning)}"
    )
    raise TaskFileError(problem.task.file or problem.task.name, START_FIELD, reason)
