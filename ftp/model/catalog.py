"""The example-robot-data arms: which load as a serial chain, their tips and task spaces.

``ftp arms`` lists them. Each model's kinematic tree is read (from its URDF,
without meshes: milliseconds; through the package's loader when it builds the
model its own way) and judged by its shape:

- a floating base (a free-flyer root: humanoids, quadrupeds, drones) is not
  an arm;
- the chains from the base are followed while each joint has one child;
  a chain of two or more joints is an arm, whatever hangs off its last
  joint being its end effector (fingers, of at most
  :data:`MAX_END_EFFECTOR_JOINTS` joints each, locked when the arm is
  built), and so are its last joints when named as a gripper's or a
  finger's;
- a model with more than :data:`MAX_ARMS` such arms (a hand's fingers), or
  with a larger tree hanging off a moving joint (a humanoid's torso, a
  mobile manipulator's lift), is not an arm.

Baxter's two arms are two entries. For each arm: the joints from the base to
its last joint, the tip frames worth using (tool-like frames on the last
joint, then the last link), the task spaces that give a plannable
redundancy (:func:`~ftp.model.task_space.plannable_spaces`), and whether
the planner takes the chain today (:class:`~ftp.model.kinematics.SerialChain`:
revolute joints, and continuous ones as revolute joints without limits,
:mod:`ftp.model.continuous`) or why not. Results are cached per process.
"""

from __future__ import annotations

import functools
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import pinocchio as pin

from ..exceptions import FtpError, RobotError
from .continuous import revolute_model
from .example import example_robot_names, load_example, recipe_urdf
from .kinematics import SerialChain, joint_kind
from .native import captured_stderr
from .task_space import plannable_spaces

__all__ = [
    "MAX_ARMS",
    "MAX_END_EFFECTOR_JOINTS",
    "ArmCatalog",
    "ExampleArm",
    "example_arms",
    "model_arms",
]

#: Most arms one model may have (Baxter has two; a hand's four fingers are not arms).
MAX_ARMS = 2
#: Most joints of one branch hanging off an arm's last joint (a gripper's finger).
MAX_END_EFFECTOR_JOINTS = 3
#: Most tip frames listed per arm.
MAX_TIPS = 4

_FLOATING = {"JointModelFreeFlyer", "JointModelPlanar", "JointModelSpherical"}
_TOOL = re.compile(
    r"tool|tcp|eef|(^|_)ee(_|$)|end_?effector|endpoint|flange|gripper|(^|_)hand(_link)?$"
)
_GRIPPER = re.compile(r"gripper|finger", re.IGNORECASE)
_NOT_TOOL = re.compile(r"camera|accelerometer|range|sonar|imu|finger|sensor|visual")


@dataclass(frozen=True)
class ExampleArm:
    """One arm of an example-robot-data model.

    Attributes:
        model: The model's name (``[robot] model``).
        joints: Joints from the base to the arm's last joint (``n``).
        joint_names: Their names, base first.
        tips: Tip frames worth using (``[robot] tip``), best first.
        spaces: Task spaces that give r = 1 or 2, as ``(name, r)``.
        refused: Why the planner does not take the chain today, or ``None``.
    """

    model: str
    joints: int
    joint_names: tuple[str, ...]
    tips: tuple[str, ...]
    spaces: tuple[tuple[str, int], ...]
    refused: str | None = None

    @property
    def plannable(self) -> bool:
        """Whether the planner takes it and some task space gives r = 1 or 2."""
        return self.refused is None and bool(self.spaces)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "model": self.model,
            "joints": self.joints,
            "joint_names": list(self.joint_names),
            "tips": list(self.tips),
            "spaces": [{"space": name, "r": r} for name, r in self.spaces],
            "taken": self.refused is None,
            "refused": self.refused,
        }


@dataclass(frozen=True)
class ArmCatalog:
    """The arms among some example-robot-data models, and the models that are not arms.

    Attributes:
        arms: The arms, by model name (a model with two arms gives two).
        skipped: Per model that is not an arm (or does not load), why.
        elapsed_s: Wall time of the listing [s].
    """

    arms: tuple[ExampleArm, ...]
    skipped: dict[str, str] = field(default_factory=dict)
    elapsed_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form (``ftp arms --json``)."""
        return {
            "arms": [arm.as_dict() for arm in self.arms],
            "skipped": dict(self.skipped),
            "elapsed_s": round(self.elapsed_s, 3),
        }


def example_arms(names: Sequence[str] | None = None) -> ArmCatalog:
    """The arms among the example-robot-data models ``names`` (all when ``None``).

    Args:
        names: Model names, each one of :func:`~ftp.model.example.example_robot_names`.

    Raises:
        FtpError: If a name is not an example-robot-data model (the message
            lists the names).
    """
    clock = time.perf_counter()
    known = example_robot_names()
    wanted = known if names is None else list(names)
    unknown = [name for name in wanted if name not in known]
    if unknown:
        raise FtpError(
            f"unknown example-robot-data model {unknown[0]!r} (valid: {', '.join(known)})"
        )
    arms: list[ExampleArm] = []
    skipped: dict[str, str] = {}
    for name in wanted:
        found = model_arms(name)
        if isinstance(found, str):
            skipped[name] = found
        else:
            arms.extend(found)
    return ArmCatalog(tuple(arms), skipped, time.perf_counter() - clock)


@functools.cache
def model_arms(name: str) -> tuple[ExampleArm, ...] | str:
    """The arms of one example-robot-data model, or why it is not an arm (cached).

    Args:
        name: One of :func:`~ftp.model.example.example_robot_names`.
    """
    from example_robot_data import robots_loader

    loader = robots_loader.ROBOTS[name]
    if getattr(loader, "free_flyer", False):
        return "floating base"
    try:
        model = _kinematic_model(name, loader)
    except (RobotError, OSError, RuntimeError, ValueError) as exc:
        return f"does not load: {exc}"
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[int(model.parents[j])].append(j)
    if any(model.joints[j].shortname() in _FLOATING for j in children[0]):
        return "floating base"
    chains = [_chain_from(start, children) for start in children[0]]
    for chain in chains:
        for child in children[chain[-1]]:
            size = _subtree_size(child, children)
            if size > MAX_END_EFFECTOR_JOINTS:
                return (
                    f"branches: {size} joints hang off {model.names[chain[-1]]!r} "
                    "(a torso or a mobile base, not an arm)"
                )
    arms = [_without_gripper(chain, model) for chain in chains if len(chain) >= 2]
    if not arms:
        return "no chain of two joints from the base"
    if len(arms) > MAX_ARMS:
        return f"{len(arms)} chains from the base (a hand or legs, not an arm)"
    return tuple(_arm(name, model, chain) for chain in arms)


def _kinematic_model(name: str, loader: Any) -> pin.Model:
    """The model's kinematic tree: from its URDF without meshes, else from its loader."""
    recipe = recipe_urdf(loader)
    if recipe is not None:
        with captured_stderr():
            return pin.buildModelFromUrdf(recipe.urdf)
    return pin.Model(load_example(name).model)


def _chain_from(start: int, children: dict[int, list[int]]) -> list[int]:
    """The joints from ``start`` on while each has exactly one child."""
    chain = [start]
    while len(children[chain[-1]]) == 1:
        chain.append(children[chain[-1]][0])
    return chain


def _without_gripper(chain: list[int], model: pin.Model) -> list[int]:
    """The chain less its trailing gripper joints (named so, unlike its first), two at least."""
    if _GRIPPER.search(model.names[chain[0]]):  # a finger robot: every joint is named so
        return chain
    while len(chain) > 2 and _GRIPPER.search(model.names[chain[-1]]):
        chain = chain[:-1]
    return chain


def _subtree_size(joint: int, children: dict[int, list[int]]) -> int:
    """Joints in the subtree of ``joint``, itself included."""
    return 1 + sum(_subtree_size(child, children) for child in children[joint])


def _arm(name: str, model: pin.Model, chain: list[int]) -> ExampleArm:
    """One arm: its joints, tips, plannable spaces, and whether the planner takes it."""
    tips = _tips(model, chain[-1])
    return ExampleArm(
        model=name,
        joints=len(chain),
        joint_names=tuple(model.names[j] for j in chain),
        tips=tips,
        spaces=tuple(plannable_spaces(len(chain))),
        refused=_refusal(model, chain, tips[0]) if tips else "no frame on its last joint",
    )


def _depth(model: pin.Model, frame: int) -> int:
    """Frames between ``frame`` and the universe."""
    depth = 0
    while frame > 0:
        frame = int(model.frames[frame].parentFrame)
        depth += 1
    return depth


def _tips(model: pin.Model, last: int) -> tuple[str, ...]:
    """Tip frames worth using: tool-like frames on the last joint (deepest first), its link.

    A name that two frames share (a link named as its joint) cannot name a
    tip and is left out.
    """
    counts: dict[str, int] = {}
    for f in model.frames:
        counts[f.name] = counts.get(f.name, 0) + 1
    bodies = [
        i
        for i, f in enumerate(model.frames)
        if int(f.parentJoint) == last
        and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
        and counts[f.name] == 1
    ]
    link = [
        i
        for i in bodies
        if model.frames[int(model.frames[i].parentFrame)].type == pin.FrameType.JOINT
    ]
    tools = sorted(
        (
            i
            for i in bodies
            if _TOOL.search(model.frames[i].name) and not _NOT_TOOL.search(model.frames[i].name)
        ),
        key=lambda i: (-_depth(model, i), -i),  # deepest, then the last defined
    )
    names: list[str] = []
    for i in [*tools[: MAX_TIPS - 1], *link[:1]]:
        if model.frames[i].name not in names:
            names.append(model.frames[i].name)
    return tuple(names)


def _refusal(model: pin.Model, chain: list[int], tip: str) -> str | None:
    """Why :class:`SerialChain` refuses the arm reduced to ``chain``, or ``None``."""
    locked = [j for j in range(1, model.njoints) if j not in chain]
    reduced = pin.buildReducedModel(model, locked, pin.neutral(model)) if locked else model
    try:
        SerialChain(revolute_model(reduced).model, reduced.getFrameId(tip))
    except RobotError as exc:
        odd: dict[str, list[str]] = {}
        for j in chain:
            kind = joint_kind(model.joints[j].shortname())
            if kind != "revolute" and kind != "continuous":
                odd.setdefault(kind, []).append(model.names[j])
        if not odd:
            return str(exc)
        listed = "; ".join(f"{kind} joints {', '.join(names)}" for kind, names in odd.items())
        return f"{listed}: the planner takes revolute and continuous joints only"
    return None
