"""Why F_j is empty: the preimage samples lost to each cause, at the blocking steps.

The sweep (:mod:`ftp.planner.sweep`) keeps one verdict per sample and
failure: tolerant or not. When no fault-tolerant trajectory exists, the
blocking steps are re-examined after the fact, with the causes kept apart:
per joint ``j`` and step ``k``, how many samples of :math:`\\Sigma(p_k)` lie
outside the joint limits, touch each obstacle (by name), touch the arm
itself, are below the singularity floor for the arm with ``j`` locked, and,
of those in S, whose alternate trajectory left the limits, came too near a
singularity, did not land, or landed outside :math:`F_j` of the next step.
Causes overlap (a sample can be outside the limits and in an obstacle), so
the shares need not add up. The main sweep is not slowed down: only the
examined steps (at most :data:`MAX_STEPS` per joint) are evaluated again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..execution.resolution import smallest_singular_values
from .graph import Blocking
from .problem import PlanningProblem
from .sweep import StepSets, trace_alternate_causes

__all__ = ["MAX_STEPS", "StepCauses", "explain", "causes_text"]

#: Most steps examined per joint (evenly spread over its blocking steps).
MAX_STEPS = 8


@dataclass(frozen=True)
class StepCauses:
    """The samples of one step not tolerant to one joint's failure, by cause.

    Attributes:
        joint: The failed joint's name.
        step: The path step.
        samples: Preimage samples at the step.
        tolerant: Of them, tolerant to the failure (in :math:`F_j`).
        limits: Outside the joint limits (less the planner's margin).
        limits_by_joint: Per joint name, samples outside that joint's limits.
        obstacles: Per obstacle name, samples touching it (within the clearance).
        self_collision: Samples where the arm touches itself.
        singular: Samples where the arm with ``joint`` locked is below the
            singularity floor.
        alternate_limits: In S, but the alternate trajectory left the limits.
        alternate_singular: In S, but the alternate trajectory came below
            the singularity floor.
        not_landed: In S, the alternate trajectory held, but it did not land
            on the next step's preimage.
        landed_intolerant: Landed, but where the next step is not tolerant to
            the failure (the cause lies further along the path).
    """

    joint: str
    step: int
    samples: int
    tolerant: int
    limits: int
    limits_by_joint: dict[str, int]
    obstacles: dict[str, int]
    self_collision: int
    singular: int
    alternate_limits: int = 0
    alternate_singular: int = 0
    not_landed: int = 0
    landed_intolerant: int = 0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return dict(self.__dict__)


@dataclass
class _Total:
    """Sums of :class:`StepCauses` over one joint's examined steps."""

    steps: list[int] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    limits_by_joint: dict[str, int] = field(default_factory=dict)
    obstacles: dict[str, int] = field(default_factory=dict)

    def add(self, c: StepCauses) -> None:
        self.steps.append(c.step)
        for key in _LABELS:
            self.counts[key] = self.counts.get(key, 0) + int(getattr(c, key))
        for name, value in c.limits_by_joint.items():
            self.limits_by_joint[name] = self.limits_by_joint.get(name, 0) + value
        for name, value in c.obstacles.items():
            self.obstacles[name] = self.obstacles.get(name, 0) + value


_LABELS = {
    "samples": "",
    "limits": "joint limits",
    "self_collision": "self-collision",
    "singular": "singularity floor",
    "alternate_limits": "alternate left the limits",
    "alternate_singular": "alternate below the floor",
    "not_landed": "alternate did not land",
    "landed_intolerant": "landed outside F_j at the next step",
}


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
        One :class:`StepCauses` per examined joint and step.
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
                counts = {
                    "alternate_limits": int((~ends.in_limits).sum()),
                    "alternate_singular": int((~ends.above_floor).sum()),
                    "not_landed": int((held & ~arrived).sum()),
                    "landed_intolerant": int((arrived & (value < 0.5)).sum()),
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
                    **counts,
                )
            )
    return out


def _share(count: int, total: int) -> str:
    return f"{100 * count / max(total, 1):.1f}%"


def _steps_text(steps: list[int]) -> str:
    return ", ".join(str(k) for k in steps)


def causes_text(causes: list[StepCauses], sigma_min: float) -> str:
    """The lines of the blocking message: per joint, the shares and what could help.

    Args:
        causes: :func:`explain`'s counts.
        sigma_min: The ``sigma_min`` setting, for the suggestion to lower it.
    """
    totals: dict[str, _Total] = {}
    for c in causes:
        totals.setdefault(c.joint, _Total()).add(c)
    lines = []
    for joint, total in totals.items():
        samples = total.counts["samples"]
        parts = []
        for key, label in _LABELS.items():
            if key == "samples":
                continue
            parts.append(f"{label} {_share(total.counts[key], samples)}")
            if key == "limits" and total.limits_by_joint:
                worst = max(total.limits_by_joint, key=lambda n: total.limits_by_joint[n])
                parts[-1] += f" (most: {worst})"
            if key == "self_collision":
                parts.extend(
                    f"obstacle {name!r} {_share(count, samples)}"
                    for name, count in total.obstacles.items()
                )
        lines.append(
            f"  Why {joint}'s failure is not tolerated at steps {_steps_text(total.steps)} "
            f"({samples} preimage samples): " + ", ".join(parts) + "."
        )
        hints = _hints(total, samples, sigma_min)
        if hints:
            lines.append("    Could help: " + "; ".join(hints) + ".")
    return "\n".join(lines)


#: Share of the samples above which a cause earns a suggestion.
HINT_SHARE = 0.2


def _hints(total: _Total, samples: int, sigma_min: float) -> list[str]:
    """What could help, for each cause that takes at least :data:`HINT_SHARE`."""

    def big(count: int) -> bool:
        return count >= HINT_SHARE * max(samples, 1)

    c = total.counts
    hints = []
    if big(c["limits"]) and total.limits_by_joint:
        ranked = sorted(total.limits_by_joint, key=lambda n: -total.limits_by_joint[n])
        named = [n for n in ranked if big(total.limits_by_joint[n])] or ranked[:1]
        hints.append("widen the limits of " + ", ".join(named))
    hints.extend(
        f"move or shrink obstacle {name!r}"
        for name, count in sorted(total.obstacles.items(), key=lambda item: -item[1])
        if big(count)
    )
    if big(c["self_collision"]):
        hints.append("check the self-collision pairs (ftp info; an SRDF's disable_collisions)")
    if big(c["singular"]) or big(c["alternate_singular"]):
        hints.append(f"lower sigma_min (now {sigma_min:g}) or avoid this region of the path")
    if big(c["alternate_limits"]):
        hints.append("widen the limits the alternate trajectories run into")
    if big(c["not_landed"]):
        hints.append("a finer spacing (spacing_deg) or more substeps and correctors")
    if big(c["landed_intolerant"]):
        hints.append("look further along the path: the failure is survived here but not later")
    return hints
