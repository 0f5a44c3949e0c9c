"""The records of a "none" verdict: why no fault-tolerant trajectory exists.

Each record is immutable and built once with all its parts; a later stage
that adds a part (the closest miss, the causes, a re-check, the missing best
effort) makes a new one with :func:`dataclasses.replace`. The text the user
reads (:attr:`Blocking.message`, on stderr and in ``summary.json``) is
rendered from the fields when asked. The logic that fills them lives apart:
:func:`ftp.planner.structure.structural_losses`,
:func:`ftp.planner.graph.diagnose`,
:func:`ftp.planner.graph.closest_intersection` and
:func:`ftp.planner.causes.explain`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "HINT_SHARE",
    "NONE_EXISTS",
    "NONE_FOUND",
    "NO_BEST_EFFORT",
    "NOT_RECHECKED",
    "Blocking",
    "Closest",
    "Recheck",
    "StepCauses",
    "StructuralLoss",
    "causes_text",
    "structural_message",
]

#: The first words of a "none" verdict from the sweep (re-checked, or a proof).
NONE_EXISTS = "no fault-tolerant trajectory exists for this task."
#: ... and of one that was not re-checked at a refined resolution: no claim that none exists.
NONE_FOUND = "no fault-tolerant trajectory found at this resolution."
#: The line a verdict not re-checked ends with.
NOT_RECHECKED = (
    "Not re-checked at a refined resolution (refine off, --no-refine), so none is said to be "
    "found, not to exist: the re-check halves spacing_deg, doubles substeps and correctors, "
    "and may still find one."
)
#: Share of the samples above which a cause earns a suggestion.
HINT_SHARE = 0.2
#: The last line of the message when not even a failure-free trajectory spans the path.
NO_BEST_EFFORT = (
    "No best-effort trajectory either: no sequence of postures within the limits, "
    "collision free and away from singularities links the path's steps."
)


@dataclass(frozen=True)
class StructuralLoss:
    """A joint whose failure leaves the arm unable to move in some task directions anywhere.

    Attributes:
        joint: The joint's name.
        directions: Task directions lost at every posture (``m`` minus the
            largest rank of the reduced Jacobian seen).
        postures: Random postures examined.
        largest_sigma_min: The largest smallest-singular-value of the reduced
            Jacobian over those postures.
        space: The task space's name.
    """

    joint: str
    directions: int
    postures: int
    largest_sigma_min: float
    space: str

    def text(self) -> str:
        """One sentence for the user."""
        plural = "s" if self.directions > 1 else ""
        return (
            f"locking {self.joint} leaves this arm unable to move in {self.directions} task "
            f"direction{plural} anywhere (sigma_min <= {self.largest_sigma_min:.1e} at every one "
            f"of {self.postures} random postures): no path can tolerate {_article(self.joint)} "
            f"{self.joint} failure "
            f"in space {self.space}"
        )


def _article(word: str) -> str:
    return "an" if word[:1].lower() in "aeiou" else "a"


def structural_message(losses: Sequence[StructuralLoss]) -> str:
    """The lines ``ftp info`` and ``ftp plan`` print: one per structurally intolerable joint."""
    return "\n".join(loss.text() for loss in losses)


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

    def text(self, times: Sequence[float] | np.ndarray) -> str:
        """One sentence: how little A missed by.

        Args:
            times: Step times [s].
        """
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
        alternate_velocity: In S, but the alternate trajectory's chord over
            the step needs some joint faster than its velocity limit.
        velocity_by_joint: Per joint name, the alternate trajectories whose
            chord is over that joint's velocity limit.
        landed_intolerant: Landed within the velocity limits, but where the
            next step is not tolerant to the failure (the cause lies further
            along the path).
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
    alternate_velocity: int = 0
    velocity_by_joint: dict[str, int] = field(default_factory=dict)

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
    velocity_by_joint: dict[str, int] = field(default_factory=dict)

    def add(self, c: StepCauses) -> None:
        self.steps.append(c.step)
        for key in _LABELS:
            self.counts[key] = self.counts.get(key, 0) + int(getattr(c, key))
        for name, value in c.limits_by_joint.items():
            self.limits_by_joint[name] = self.limits_by_joint.get(name, 0) + value
        for name, value in c.obstacles.items():
            self.obstacles[name] = self.obstacles.get(name, 0) + value
        for name, value in c.velocity_by_joint.items():
            self.velocity_by_joint[name] = self.velocity_by_joint.get(name, 0) + value


_LABELS = {
    "samples": "",
    "limits": "joint limits",
    "self_collision": "self-collision",
    "singular": "singularity floor",
    "alternate_limits": "alternate left the limits",
    "alternate_singular": "alternate below the floor",
    "not_landed": "alternate did not land",
    "alternate_velocity": "velocity limit",
    "landed_intolerant": "landed outside F_j at the next step",
}


def _ranked(counts: Mapping[str, int]) -> list[tuple[str, int]]:
    """``counts``' items, the largest first (ties in their order)."""
    return sorted(counts.items(), key=lambda item: -item[1])


def _share(count: int, total: int) -> str:
    return f"{100 * count / max(total, 1):.1f}%"


def _steps_text(steps: list[int]) -> str:
    return ", ".join(str(k) for k in steps)


def causes_text(
    causes: Sequence[StepCauses], sigma_min: float, remedies: Mapping[str, str] | None = None
) -> str:
    """The lines of the blocking message: per joint, the shares and what could help.

    Args:
        causes: :func:`~ftp.planner.causes.explain`'s counts.
        sigma_min: The ``sigma_min`` setting, for the suggestion to lower it.
        remedies: Per obstacle name, what takes it off the arm
            (:meth:`~ftp.model.obstacles.Obstacle.remedy`); ``"move or
            shrink obstacle 'name'"`` for an obstacle not in it.
    """
    totals: dict[str, _Total] = {}
    for c in causes:
        totals.setdefault(c.joint, _Total()).add(c)
    lines = []
    for joint, total in totals.items():
        samples = total.counts["samples"]
        parts: list[str] = []
        for key, label in _LABELS.items():
            if key == "samples":
                continue
            if key == "alternate_velocity":
                parts.extend(
                    f"velocity limit of joint {name} {_share(count, samples)}"
                    for name, count in _ranked(total.velocity_by_joint)
                )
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
        hints = _hints(total, samples, sigma_min, remedies or {})
        if hints:
            lines.append("    Could help: " + "; ".join(hints) + ".")
    return "\n".join(lines)


def _hints(total: _Total, samples: int, sigma_min: float, remedies: Mapping[str, str]) -> list[str]:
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
        remedies.get(name, f"move or shrink obstacle {name!r}")
        for name, count in sorted(total.obstacles.items(), key=lambda item: -item[1])
        if big(count)
    )
    if big(c["self_collision"]):
        hints.append("check the self-collision pairs (ftp info; an SRDF's disable_collisions)")
    if big(c["singular"]) or big(c["alternate_singular"]):
        hints.append(f"lower sigma_min (now {sigma_min:g}) or avoid this region of the path")
    if big(c["alternate_limits"]):
        hints.append("widen the limits the alternate trajectories run into")
    slow = [name for name, count in _ranked(total.velocity_by_joint) if big(count)]
    if slow:
        hints.append("a longer duration, or a higher velocity limit of joint " + ", ".join(slow))
    if big(c["not_landed"]):
        hints.append("a finer spacing (spacing_deg) or more substeps and correctors")
    if big(c["landed_intolerant"]):
        hints.append("look further along the path: the failure is survived here but not later")
    return hints


def _settings_text(settings: dict[str, float]) -> str:
    return ", ".join(f"{name} = {value:g}" for name, value in settings.items())


@dataclass(frozen=True)
class Recheck:
    """A "none" verdict re-checked at a refined resolution, which found none either.

    Attributes:
        tried: The refined accuracy settings (name -> value).
        first: When the reasons of the message are the refined attempt's (a
            best effort was asked for, from the finer sets): the first
            attempt's accuracy settings; ``None`` when they are the first
            attempt's own.
        closest: The refined attempt's closest miss, shown beside the first
            attempt's reasons, or ``None``.
        times: Step times of the refined attempt [s], for ``closest``.
    """

    tried: dict[str, float]
    first: dict[str, float] | None = None
    closest: Closest | None = None
    times: tuple[float, ...] = field(default=(), repr=False, compare=False)

    def text(self) -> str:
        """The lines the re-check adds to the message."""
        said = f"Re-checked at a refined resolution ({_settings_text(self.tried)}): also none"
        if self.first is not None:
            return (
                f"{said}; the reasons above are the refined attempt's (the first, at "
                f"{_settings_text(self.first)}, found none either)."
            )
        lines = [said + "."]
        if self.closest is not None:
            lines.append("  Refined: " + self.closest.text(self.times))
        return "\n".join(lines)


@dataclass(frozen=True)
class Blocking:
    """Why no fault-tolerant trajectory exists.

    Attributes:
        empty_steps: Steps where A is empty.
        joints_empty: For each joint name, the steps where F_j alone is empty.
        blocking_joints: The joints to blame.
        furthest_step: Last step a region sequence from the start reaches.
        reason: The diagnosis's own paragraph: no trajectory, and which sets
            are empty or where the regions stop connecting (or which joints
            no posture can tolerate, :meth:`structural`).
        closest: How near the tolerant sets came to intersecting at the
            blocking steps (:func:`~ftp.planner.graph.closest_intersection`),
            or ``None``.
        causes: Per blocking joint and step, the preimage samples lost to
            each cause (:func:`ftp.planner.causes.explain`).
        sigma_min: The ``sigma_min`` setting, for the causes' suggestions.
        remedies: Per obstacle name, what takes it off the arm, for the
            causes' suggestions (a half-space is moved, not shrunk).
        recheck: The re-check at a refined resolution, or ``None``.
        no_best_effort: Whether a best effort was asked for and not even a
            failure-free trajectory spans the path.
        not_rechecked: Whether a verdict of the sweep was left without its
            re-check at a refined resolution (``solve(..., refine=False)``,
            ``ftp plan --no-refine``): the message then says none was *found
            at this resolution* (:data:`NONE_FOUND`), not that none exists.
            Never set on a structural verdict (a proof needs no re-check).
        times: Step times [s], for ``closest``.
    """

    empty_steps: list[int] = field(default_factory=list)
    joints_empty: dict[str, list[int]] = field(default_factory=dict)
    blocking_joints: list[str] = field(default_factory=list)
    furthest_step: int = -1
    reason: str = ""
    closest: Closest | None = None
    causes: tuple[StepCauses, ...] = ()
    sigma_min: float = 0.0
    remedies: dict[str, str] = field(default_factory=dict)
    recheck: Recheck | None = None
    no_best_effort: bool = False
    not_rechecked: bool = False
    times: tuple[float, ...] = field(default=(), repr=False, compare=False)

    @classmethod
    def structural(cls, losses: Sequence[StructuralLoss]) -> Blocking:
        """Why no path tolerates the joints of ``losses`` (a proof over all postures)."""
        reason = "no fault-tolerant trajectory exists for this task: " + structural_message(losses)
        return cls(blocking_joints=[loss.joint for loss in losses], reason=reason)

    @property
    def message(self) -> str:
        """One paragraph for the user.

        The reason, then the closest miss, the causes and what could help,
        the re-check (or that there was none) and the missing best effort,
        each where there is one.
        """
        reason = self.reason
        if self.not_rechecked and reason.startswith(NONE_EXISTS):
            reason = NONE_FOUND + reason[len(NONE_EXISTS) :]
        lines = [reason]
        if self.closest is not None:
            lines.append("  " + self.closest.text(self.times))
        if self.causes:
            lines.append(causes_text(self.causes, self.sigma_min, self.remedies))
        if self.recheck is not None:
            lines.append(self.recheck.text())
        elif self.not_rechecked:
            lines.append(NOT_RECHECKED)
        if self.no_best_effort:
            lines.append(NO_BEST_EFFORT)
        return "\n".join(lines)
