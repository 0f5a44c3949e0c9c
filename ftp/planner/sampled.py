"""The sampled method: preimages as postures, tolerant sets by simulation (any r).

The exact method traces every preimage (polylines, meshes) at a spacing h,
:math:`(1/h)^r` samples per step, so it stops at r = 2. The sampled method
keeps N postures per step, whatever r:

1. *Preimages* (:func:`sample_preimages`). At step 0, random postures within
   the limits are projected onto :math:`f(\\theta) = p_0` and N of them,
   within the limits and collision free, are spread by farthest-point
   selection. Each later step continues the previous step's samples by
   least-norm projection onto :math:`p_{k+1}` (strands: the same motion the
   region links test, so consecutive samples of a strand are linked) and adds
   fresh random restarts, spread by farthest point among what is kept
   (:data:`FRESH_SHARE` of N at least), so components that appear on the way
   are found. A neighbour graph on each step's samples gives the topology
   (:func:`~ftp.preimage.sampled.neighbour_edges`).
2. *Tolerant sets by simulation* (:func:`sweep_sampled`). From every sample
   and for every joint j, the post-failure law (joint j locked, the reduced
   arm's damped least squares, :func:`~ftp.planner.sweep.trace_alternate`)
   runs step by step to the end of the path; the sample is in :math:`F_j`
   when it is in S and at every later step the run is within the limits,
   above the singularity floor, landed on the path point and in S for j
   (collisions included). That is the alternate trajectory failure injection
   runs from the same posture, so membership is measured, not interpolated.
   The cost is :math:`n N P^2 / 2` alternate steps, linear in N and free of r.
3. A, regions, the region graph, the search and the trajectory as for the
   exact method (:mod:`ftp.planner.regions`, :mod:`ftp.planner.graph`,
   :mod:`ftp.planner.trajectory`); the trajectory stays on samples.

A sampled search that finds no trajectory is not a proof: the verdict is
"none found with N postures per step" (:func:`sampled_none_reason`), and the
summary records ``complete = false``.
"""

from __future__ import annotations

import numpy as np

from ..angles import wrap
from ..exceptions import UnreachablePath
from ..preimage import Preimage, project
from ..preimage.sampled import PreimageSampled, farthest_points, neighbour_edges
from ..progress import Progress
from ..settings import PlannerSettings
from .problem import PlanningProblem
from .sweep import StepCallback, StepSets, SweepResult, feasible, trace_alternate

__all__ = [
    "FRESH_SHARE",
    "CANDIDATES_PER_SAMPLE",
    "is_sampled",
    "sample_count",
    "sample_preimages",
    "sweep_sampled",
    "sampled_none_reason",
]

#: Share of each later step's N reserved for fresh random restarts.
FRESH_SHARE = 0.25
#: Random restarts projected per sample wanted (step 0; half of it later).
CANDIDATES_PER_SAMPLE = 4
#: Samples nearer each other than this are one [rad].
DUPLICATE_RAD = 1e-3


def is_sampled(problem: PlanningProblem) -> bool:
    """Whether ``problem`` is planned by the sampled method (``[planner] method``)."""
    return problem.settings.method_for(problem.robot.r) == "sampled"


def sample_count(settings: PlannerSettings) -> int:
    """N, postures per step: the ``samples`` setting.

    A refinement doubles it (:func:`~ftp.planner.plan.refined_settings`), a
    certification repair multiplies it by 1.5.
    """
    return settings.samples


def _random_postures(problem: PlanningProblem, count: int, rng: np.random.Generator) -> np.ndarray:
    """Postures uniform within the limits (a joint's range capped to one turn) (count, n)."""
    robot = problem.robot
    lower = np.maximum(np.asarray(robot.lower, dtype=float), -np.pi)
    upper = np.minimum(np.asarray(robot.upper, dtype=float), np.pi)
    return np.asarray(lower + rng.random((count, robot.n)) * (upper - lower))


def _usable(problem: PlanningProblem, postures: np.ndarray, converged: np.ndarray) -> np.ndarray:
    """Converged, within the limits (less the margin) and collision free (N,)."""
    if len(postures) == 0:
        return np.zeros(0, dtype=bool)
    ok = converged & problem.in_limits(postures)
    rows = np.flatnonzero(ok)
    if len(rows):
        ok[rows] &= ~problem.robot.world.collisions(postures[rows])
    return np.asarray(ok)


def _fresh(problem: PlanningProblem, k: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """Random restarts projected onto :math:`f(\\theta) = p_k`, usable ones only (M, n)."""
    starts = _random_postures(problem, count, rng)
    moved, converged = project(problem.kmap, starts, problem.targets[k], iterations=30)
    return moved[_usable(problem, moved, converged)]


def _dedupe(postures: np.ndarray) -> np.ndarray:
    """Indices of postures with no earlier one within ``DUPLICATE_RAD``."""
    return farthest_points(postures, len(postures), min_spacing=DUPLICATE_RAD)


def sample_preimages(problem: PlanningProblem, progress: Progress | None = None) -> list[Preimage]:
    """N samples of :math:`\\Sigma(p_k)` per step with their neighbour graphs (any r).

    Deterministic for a given ``seed`` setting.

    Raises:
        UnreachablePath: At the first point where no usable posture is found.
    """
    settings = problem.settings
    rng = np.random.default_rng(settings.seed)
    count = sample_count(settings)
    fresh_count = max(1, int(round(FRESH_SHARE * count)))
    result: list[Preimage] = []
    previous: np.ndarray | None = None
    for k, target in enumerate(problem.targets):
        kept = np.zeros((0, problem.robot.n))
        if previous is not None and len(previous):
            moved, converged = project(problem.kmap, previous, target, iterations=6)
            moved = moved[_usable(problem, moved, converged)]
            moved = moved[np.sort(_dedupe(moved))]
            if len(moved) > count - fresh_count:
                moved = moved[np.sort(farthest_points(moved, count - fresh_count))]
            kept = moved
        wanted = count - len(kept)
        draws = CANDIDATES_PER_SAMPLE * (count if previous is None else max(wanted, fresh_count))
        fresh = _fresh(problem, k, draws, rng)
        picks = farthest_points(fresh, wanted, kept if len(kept) else None, DUPLICATE_RAD)
        postures = wrap(np.vstack([kept, fresh[picks]]))
        if len(postures) == 0:
            raise UnreachablePath(problem.task.file, problem.times[k], target)
        edges = neighbour_edges(problem.kmap, postures, target)
        result.append(PreimageSampled(postures, edges))
        previous = postures
        if progress:
            progress("preimages", k + 1, problem.steps)
    return result


def sweep_sampled(
    problem: PlanningProblem,
    preimages: list[Preimage],
    progress: Progress | None = None,
    on_step: StepCallback | None = None,
) -> SweepResult:
    """:math:`F_j` membership of every sample by simulating the post-failure law to the end.

    Runs forward in time: at step k every run still alive (started at an
    earlier step, its joint locked) and every new run (each sample of step k
    in S for joint j, with j locked) takes the alternate trajectory to
    :math:`p_{k+1}` (:func:`~ftp.planner.sweep.trace_alternate`: limits and
    the singularity floor at every sub-step and corrector step, landing to
    ``LANDING_TOLERANCE``); a run whose landing is not in S for its joint
    (limits, collisions, the reduced arm's floor) dies. A sample is in
    :math:`F_j` when its run for j is alive at the last step; at the last
    step :math:`F_j` = S (paper eq. 3).

    Args:
        problem: The planning problem.
        preimages: The samples of every step (:func:`sample_preimages`).
        progress: Called as ``progress("tolerant sets", done, total)``.
        on_step: Called as ``on_step(k, sets_k)`` once all steps are known,
            from the last step back (as the exact sweep streams them).

    Returns:
        The :class:`~ftp.planner.sweep.SweepResult`; ``alternate_steps``
        counts (run, path step) pairs traced.
    """
    n = problem.robot.n
    steps = problem.steps
    feas = [feasible(problem, pre.postures, problem.targets[k]) for k, pre in enumerate(preimages)]
    tolerance = [np.zeros((n, pre.size)) for pre in preimages]
    tolerance[-1] = feas[-1].in_s.astype(float)
    # the runs alive: posture, locked joint, start step and start sample
    q = np.zeros((0, n))
    joint = np.zeros(0, dtype=int)
    origin_step = np.zeros(0, dtype=int)
    origin_sample = np.zeros(0, dtype=int)
    evaluated = 0
    for k in range(steps - 1):
        start_j, start_s = np.nonzero(feas[k].in_s)
        q = np.vstack([q, preimages[k].postures[start_s]])
        joint = np.concatenate([joint, start_j])
        origin_step = np.concatenate([origin_step, np.full(len(start_s), k)])
        origin_sample = np.concatenate([origin_sample, start_s])
        if len(q):
            locked = np.zeros((len(q), n), dtype=bool)
            locked[np.arange(len(q)), joint] = True
            ends, ok = trace_alternate(problem, q, locked, k)
            evaluated += len(q)
            rows = np.flatnonzero(ok)
            in_s = feasible(problem, ends[rows], problem.targets[k + 1]).in_s
            ok[rows] = in_s[joint[rows], np.arange(len(rows))]
            q, joint = ends[ok], joint[ok]
            origin_step, origin_sample = origin_step[ok], origin_sample[ok]
        if progress:
            progress("tolerant sets", k + 1, steps)
    for k in range(steps - 1):
        mine = origin_step == k
        tolerance[k][joint[mine], origin_sample[mine]] = 1.0
    sets = [
        StepSets(pre, f.in_s, tol, f.passable) for pre, f, tol in zip(preimages, feas, tolerance)
    ]
    if on_step is not None:
        for k in range(steps - 1, -1, -1):
            on_step(k, sets[k])
    return SweepResult(sets, evaluated)


def sampled_none_reason(reason: str, settings: PlannerSettings) -> str:
    """A "none" diagnosis reworded for the sampled method: none found, not none exists."""
    count = sample_count(settings)
    return reason.replace(
        "no fault-tolerant trajectory exists for this task.",
        f"no fault-tolerant trajectory found with {count} postures per step "
        "(the sampled method: not a proof that none exists).",
        1,
    )
