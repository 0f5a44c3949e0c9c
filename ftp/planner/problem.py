"""A planning problem: the robot, the sampled path and the settings, built once.

One :class:`PlanningProblem` is built per command (the robot file is read
once) and passed on: the planner solves it, the executor, the verification,
the baselines, the figures and the viewer take it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..exceptions import FtpError
from ..path import CartesianPath
from ..preimage import KinematicMap
from ..resolution import DampedLeastSquares
from ..robot import Robot
from ..settings import ControllerSettings, PlannerSettings
from ..task import Task

__all__ = ["PlanningProblem"]


@dataclass
class PlanningProblem:
    """Everything the planner needs, with the path already sampled.

    Attributes:
        task: The task it was built from, with ``settings`` filled in.
        robot: The loaded robot (limits, obstacles, task space applied).
        kmap: Batched forward map used on the hot paths.
        times: Planner instants ``t_k`` (P,) [s].
        targets: Path points ``p_k`` (P, d) [m].
        settings: Planner settings.
        resolution: The redundancy-resolution law assumed after a failure
            (the executor runs the same object).
    """

    task: Task
    robot: Robot
    kmap: KinematicMap
    times: np.ndarray
    targets: np.ndarray
    settings: PlannerSettings
    resolution: DampedLeastSquares

    @classmethod
    def from_task(
        cls,
        task: Task,
        settings: PlannerSettings | None = None,
        robot: Robot | None = None,
    ) -> PlanningProblem:
        """Load the robot and sample the path.

        Args:
            task: The task.
            settings: Overrides the task's ``[planner]`` settings.
            robot: The task's robot, already built (``task.build_robot()``);
                built here when ``None``.

        Raises:
            FtpError: If the robot cannot be loaded, or the redundancy is not 1
                or 2 (the degrees this planner handles).
        """
        settings = settings or task.settings
        task = replace(task, settings=settings)
        robot = task.build_robot() if robot is None else robot
        if robot.r not in (1, 2):
            raise FtpError(
                f"{task.file or task.name}: the planner handles redundancy r = 1 or 2; "
                f"this task has n = {robot.n}, m = {robot.m}, r = {robot.r} "
                "(valid: tasks with n - m = 1 or 2)"
            )
        times = task.times()
        resolution = DampedLeastSquares.from_settings(settings, task.controller)
        return cls(
            task=task,
            robot=robot,
            kmap=KinematicMap(robot.chain, robot.space),
            times=times,
            targets=np.asarray(task.path.position(times)),
            settings=settings,
            resolution=resolution,
        )

    @property
    def path(self) -> CartesianPath:
        """The Cartesian path :math:`p(t)`."""
        return self.task.path

    @property
    def controller(self) -> ControllerSettings:
        """Settings of the eq. (8) executor."""
        return self.task.controller

    @property
    def steps(self) -> int:
        """Number of path samples ``P``."""
        return len(self.times)

    @property
    def spacing(self) -> float:
        """Preimage sample spacing [rad]."""
        return float(np.deg2rad(self.settings.spacing_deg))
