"""Why F_j is empty: the preimage samples lost to each cause, at the blocking steps.

The sweep (:mod:`ftp.planner.sweep`) keeps one verdict per sample and
failure: tolerant or not. When no fault-tolerant trajectory exists, the
blocking steps are re-examined after the fact, with the causes kept apart:
per joint ``j`` and step ``k``, how many samples of :math:`\\Sigma(p_k)` lie
outside the joint limits, touch each obstacle (by name), touch the arm
itself, are below the singularity floor for the arm with ``j`` locked, and,
of those in S, whose alternate trajectory left the limits, came too near a
singularity, did not land, needed a joint faster than its velocity limit (by
joint: the run's chord, :func:`~ftp.planner.sweep.alternate_within_velocity`),
or landed outside :math:`F_j` of the next step.
Causes overlap (a sample can be outside the limits and in an obstacle), so
the shares need not add up. The main sweep is not slowed down: only the
examined steps (at most :data:`MAX_STEPS` per joint) are evaluated again.
The counts are :class:`~ftp.planner.verdict.StepCauses` records; their lines
in the message (shares and what could help) are
:func:`~ftp.planner.verdict.causes_text`'s.
"""

from __future__ import annotations

import numpy as np

from ..execution.resolution import smallest_singular_values
from ..execution.velocity import run_chord_ratios
from .problem import PlanningProblem
from .sweep import StepSets, trace_alternate_causes
from .verdict import Blocking, StepCauses

__all__ = ["MAX_STEPS", "explain"]

#: Most steps examined per joint (evenly spread over its blocking steps).
MAX_STEPS = 8


def _examined(blocking: Blocking, joint_names: list[str]) -> dict[str, list[int]]:
    """Per joint, the blocking steps to examine (at most :data:`MAX_STEPS`)."""
    wanted = {name: steps for name, steps in blocking.joints_empty.items() if steps}
    if not wanted:
        steps = list(blocking.empty_steps)
        if not steps and blocking.closest is not None:
            steps = list(blocking.closest.steps)
        joints = list(blocking.blocking_joints)
        if blocking.closest is not None and blocking.closest.blocking_joint not in joints:
            joints.append(blocking.closest.blocking_joint)
        wanted = {name: steps for name in joints if name in joint_names and steps}
    out = {}
    for name, steps in wanted.items():
        if len(steps) > MAX_STEPS:
            picks = np.unique(np.linspace(0, len(steps) - 1, MAX_STEPS).round().astype(int))
            steps = [steps[i] for i in picks]
        out[name] = list(steps)
    return out


def explain(problem: PlanningProblem, sets: list[StepSets], blocking: Blocking) -> list[StepCauses]:
    """Count, per examined joint and step, the samples lost to each cause.

    Args:
        problem: The planning problem.
        sets: The swept sets of every step.
        blocking: The diagnosis (:func:`~ftp.planner.graph.diagnose`, with
            its closest miss), which names the joints and steps to examine.

    Returns:
        One :class:`~ftp.planner.verdict.StepCauses` per examined joint and step.
    """
    robot = problem.robot
    names = list(robot.joint_names)
    obstacle_names = [o.name for o in robot.world.obstacles]
    last = problem.steps - 1
    per_step: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
    out = []
    for name, steps in _examined(blocking, names).items():
        j = names.index(name)
        for k in steps:
            postures = sets[k].preimage.postures
            if k not in per_step:
                margin = problem.margins.limit_rad
                outside = (postures < robot.lower + margin) | (postures > robot.upper - margin)
                self_hits, obstacle_hits = robot.world.collision_causes(postures)
                _, jac = problem.kmap.error_and_jacobian(postures, problem.targets[k])
                per_step[k] = (outside, self_hits, obstacle_hits, jac)
            outside, self_hits, obstacle_hits, jac = per_step[k]
            sigma = smallest_singular_values(np.delete(jac, j, axis=2))
            in_s = sets[k].in_s[j]
            counts: dict[str, int] = {}
            velocity_by_joint: dict[str, int] = {}
            if k < last and in_s.any():
                start = postures[in_s]
                locked = np.zeros(start.shape, dtype=bool)
                locked[:, j] = True
                ends = trace_alternate_causes(problem, start, locked, k)
                held = ends.in_limits & ends.above_floor
                nxt = sets[k + 1]
                value, located = nxt.preimage.landing_value(
                    nxt.tolerance[j], ends.postures, j, problem.spacing
                )
                arrived = held & ends.landed & located
                interval = float(problem.times[k + 1] - problem.times[k])
                over = (
                    run_chord_ratios(start, ends.postures, interval, robot.velocity_limit, locked)
                    > 1.0
                )  # (K, n), as ends.within_velocity
                counts = {
                    "alternate_limits": int((~ends.in_limits).sum()),
                    "alternate_singular": int((~ends.above_floor).sum()),
                    "not_landed": int((held & ~arrived).sum()),
                    "alternate_velocity": int((~ends.within_velocity).sum()),
                    "landed_intolerant": int(
                        (arrived & ends.within_velocity & (value < 0.5)).sum()
                    ),
                }
                velocity_by_joint = {
                    n: int(over[:, i].sum()) for i, n in enumerate(names) if over[:, i].any()
                }
            out.append(
                StepCauses(
                    joint=name,
                    step=int(k),
                    samples=int(len(postures)),
                    tolerant=int(sets[k].tolerant[j].sum()),
                    limits=int(outside.any(axis=1).sum()),
                    limits_by_joint={
                        n: int(outside[:, i].sum())
                        for i, n in enumerate(names)
                        if outside[:, i].any()
                    },
                    obstacles={
                        n: int(obstacle_hits[i].sum()) for i, n in enumerate(obstacle_names)
                    },
                    self_collision=int(self_hits.sum()),
                    singular=int((sigma <= problem.sigma_floor).sum()),  # S needs sigma > floor
                    velocity_by_joint=velocity_by_joint,
                    **counts,
                )
            )
    return out
