"""A task's robot: its ``[robot]`` table resolved to an arm, placed in the task's world.

:func:`task_arm` builds the arm a task file names (a URDF or xacro file, or
an example-robot-data model; or URDF text made elsewhere, :func:`robot_text`),
and :func:`load_robot` places it in the task's world (task space, limits,
obstacles, clearance) after the checks that need both: the arm is redundant
for the task space, and no link fixed to the base lies in an obstacle
(:func:`check_fixed_links`). Every error is a
:class:`~ftp.exceptions.TaskFileError` naming the task file and the field.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

from ..exceptions import FrameNotFound, FtpError, ShapeError, SrdfRefused, TaskFileError
from .arm import Arm
from .example import example_arm
from .expansion import expand_xacro
from .loaders import read_srdf, urdf_arm, urdf_string_arm, xacro_arm
from .places import read_robot_file, robot_place
from .robot import Robot
from .task_space import redundancy_hint

__all__ = ["RobotSource", "check_fixed_links", "load_robot", "robot_text", "task_arm"]


class RobotSource(Protocol):
    """Where a task's robot comes from (:class:`ftp.task.RobotSpec`).

    Attributes:
        source: ``"urdf"``, ``"xacro"`` or ``"model"``.
        location: Absolute file path, or the example-robot-data name.
        tip: Tip frame name.
        trusted: Load the robot file with full xacro and no path or size
            checks.
        package_dirs: Absolute package directories the robot file may use.
        srdf: Absolute path of the arm's SRDF (``[robot] srdf``), or ``None``.
        args: Values of a xacro file's ``<xacro:arg>`` directives, as
            ``(name, text)`` pairs.
    """

    @property
    def source(self) -> str:
        """``"urdf"``, ``"xacro"`` or ``"model"``."""
        ...

    @property
    def location(self) -> str:
        """Absolute file path, or the example-robot-data name."""
        ...

    @property
    def tip(self) -> str:
        """Tip frame name."""
        ...

    @property
    def trusted(self) -> bool:
        """Load the robot file with full xacro and no path or size checks."""
        ...

    @property
    def package_dirs(self) -> Sequence[str]:
        """Absolute package directories the robot file may use."""
        ...

    @property
    def srdf(self) -> str | None:
        """Absolute path of the arm's SRDF, or ``None``."""
        ...

    @property
    def args(self) -> Sequence[tuple[str, str]]:
        """Values of a xacro file's ``<xacro:arg>`` directives, as ``(name, text)`` pairs."""
        ...


def robot_text(spec: RobotSource) -> str | None:
    """A task's robot as URDF text (a xacro file expanded), or ``None`` for a model.

    What a worker process on another machine needs instead of the robot
    file (:func:`load_robot`'s ``urdf_text``); its meshes are still files.

    Raises:
        RobotError: If the file cannot be read or expanded (as when loading it).
    """
    if spec.source == "model":
        return None
    dirs, trusted = tuple(spec.package_dirs), spec.trusted
    path = Path(spec.location)
    if spec.source == "xacro":
        return expand_xacro(path, dict(spec.args) or None, dirs, trusted)
    if trusted:
        return path.read_text()
    return read_robot_file(path, robot_place(path, dirs), "URDF file")


def task_arm(spec: RobotSource, file: str | None = None, urdf_text: str | None = None) -> Arm:
    """Build a task's arm from its ``[robot]`` table.

    Args:
        spec: The task's ``[robot]`` table (source, location, tip, trust,
            package directories, SRDF, xacro arguments).
        file: The task file, for messages.
        urdf_text: The robot file as URDF text (:func:`robot_text`, made
            elsewhere), loaded instead of the file; relative mesh paths
            resolve against the robot file's folder and the package
            directories. Ignored for an example-robot-data model.

    Raises:
        TaskFileError: If the arm cannot be built (wraps the cause; the field
            is ``robot.tip``, ``robot.srdf`` or ``robot.<source>``).
    """
    dirs, trusted = tuple(spec.package_dirs), spec.trusted
    srdf = None
    if spec.srdf is not None:
        robot_file = None if spec.source == "model" else Path(spec.location)
        try:  # where the robot file's meshes may be: its folder tree, the package dirs
            srdf = read_srdf(spec.srdf, robot_place(robot_file, dirs).roots, trusted)
        except SrdfRefused as exc:
            raise TaskFileError(file, "robot.srdf", str(exc)) from None
    try:
        if urdf_text is not None and spec.source != "model":
            folders = (str(Path(spec.location).parent), *dirs)
            return urdf_string_arm(urdf_text, spec.tip, folders, trusted, srdf)
        if spec.source == "urdf":
            return urdf_arm(spec.location, spec.tip, dirs, trusted, srdf)
        if spec.source == "xacro":
            return xacro_arm(spec.location, spec.tip, dict(spec.args) or None, dirs, trusted, srdf)
        return example_arm(spec.location, spec.tip, srdf)
    except FrameNotFound as exc:
        raise TaskFileError(file, "robot.tip", f"unknown frame {exc.frame!r}", exc.frames) from None
    except FtpError as exc:
        raise TaskFileError(file, f"robot.{spec.source}", str(exc)) from None


def load_robot(
    spec: RobotSource,
    file: str | None = None,
    urdf_text: str | None = None,
    arm: Arm | None = None,
    **world: Any,
) -> Robot:
    """Place a task's arm in the task's world and check that it is redundant for the task space.

    Args:
        spec: The task's ``[robot]`` table (source, location, tip, trust,
            package directories).
        file: The task file, for messages.
        urdf_text: The robot file as URDF text (:func:`task_arm`); ignored
            when ``arm`` is given.
        arm: The arm, already built (:func:`task_arm`): a sweep builds it
            once and places it in each point's world; built here when ``None``.
        **world: Passed to :class:`~ftp.model.robot.Robot` (task space, tool
            orientation, limits, obstacles, clearance).

    Raises:
        TaskFileError: If the robot cannot be loaded (wraps the cause; the
            field is ``robot.tip``, ``limits.lower``/``limits.upper`` or
            ``robot.<source>``), has no more joints than task dimensions
            (``task.space``), or a link no joint moves lies in an obstacle or
            within its clearance (``obstacles[i]``, :func:`check_fixed_links`).
    """
    arm = task_arm(spec, file, urdf_text) if arm is None else arm
    try:
        robot = Robot(arm, **world)
    except ShapeError as exc:
        if exc.name.startswith("limits."):  # the field is named once, in brackets
            reason = f"must have shape {exc.expected} (one per joint), got {exc.got}"
            raise TaskFileError(file, exc.name, reason) from None
        raise TaskFileError(file, f"robot.{spec.source}", str(exc)) from None
    except FtpError as exc:
        raise TaskFileError(file, f"robot.{spec.source}", str(exc)) from None
    if robot.m >= robot.n:
        raise TaskFileError(
            file,
            "task.space",
            f"space {robot.space.name!r} has dimension {robot.m} but the arm has "
            f"only {robot.n} joints: it needs at least {robot.m + 1} for "
            f"redundancy; {redundancy_hint(robot.n)}",
        )
    check_fixed_links(robot, file)
    return robot


def check_fixed_links(robot: Robot, file: str | None = None) -> None:
    """Refuse a link no joint moves that lies in an obstacle or within its clearance.

    Such a link collides at every posture, so no trajectory exists; one
    posture decides it (:meth:`~ftp.model.collision.CollisionWorld.fixed_contacts`),
    in milliseconds, before any planning.

    Args:
        robot: The arm in the task's world.
        file: The task file, for messages.

    Raises:
        TaskFileError: Field ``obstacles[i]`` (the first offending obstacle),
            naming the link and the obstacle and what to move.
    """
    contacts = robot.world.fixed_contacts()
    if not contacts:
        return
    first = contacts[0]
    obstacle = robot.world.obstacles[first.obstacle]
    clearance = robot.world.clearance
    if first.inside:
        where = f"lies inside obstacle {obstacle.name!r}"
    else:
        where = f"lies within the clearance ({clearance:g} m) of obstacle {obstacle.name!r}"
    others = [
        f"link {c.link!r} and obstacle {robot.world.obstacles[c.obstacle].name!r}"
        for c in contacts[1:]
    ]
    also = f" (also: {'; '.join(others)})" if others else ""
    raise TaskFileError(
        file,
        f"obstacles[{first.obstacle}]",
        f"link {first.link!r} is fixed to the base and {where} at every posture: "
        f"{obstacle.remedy('the obstacle')}, or move the robot's base{also}",
    )
