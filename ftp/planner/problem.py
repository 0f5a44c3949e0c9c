"""A planning problem: the robot, the sampled path and the settings, built once.

One :class:`PlanningProblem` is built per command (the robot file is read
once) and passed on: the planner solves it, the executor, the verification,
the baselines, the figures and the viewer take it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..exceptions import FtpError, TaskFileError
from ..execution.resolution import DampedLeastSquares
from ..model.robot import Robot
from ..model.task_space import redundancy_hint
from ..path import CartesianPath
from ..preimage import KinematicMap, project
from ..settings import ControllerSettings, PlannerSettings
from ..task import Task
from .budget import Budget, check_budget, estimate

__all__ = [
    "unreached_none_reason",
    "START_FIELD",
    "Margins",
    "PlanningProblem",
    "check_failure_rates",
    "check_redundancy",
    "check_start",
    "degrees_text",
]

#: The task-file field of the start posture (:mod:`ftp.planner.start`), named by its refusals.
START_FIELD = "task.start"
#: Newton steps of the least-norm motion from a start posture onto the first point.
APPROACH_ITERATIONS = 50


def check_redundancy(task: Task, robot: Robot) -> None:
    """Refuse a task whose redundancy its method does not plan, naming the spaces that would do.

    The exact method plans r = 1 or 2, the sampled method any r >= 1
    (``[planner] method``; auto picks sampled from r = 2).

    Raises:
        TaskFileError: Field ``task.space``, with the task spaces that give
            this arm r = 1 or 2.
    """
    if robot.r in (1, 2) or (robot.r >= 1 and task.settings.method_for(robot.r) == "sampled"):
        return
    raise TaskFileError(
        task.file or task.name,
        "task.space",
        f'the exact method ([planner] method = "exact") handles redundancy r = 1 or 2 '
        f"and the sampled method any r >= 1; this task has n = {robot.n}, "
        f"m = {robot.m}, r = {robot.r} (space {robot.space.name}); "
        f"{redundancy_hint(robot.n, exact=True)}",
    )


def check_failure_rates(task: Task, robot: Robot) -> None:
    """Refuse ``[failures] rate`` unless it gives one rate per joint of the robot.

    Raises:
        TaskFileError: Field ``failures.rate``, with the joints' names.
    """
    rates = task.failure_rates
    if rates is None or len(rates) == robot.n:
        return
    raise TaskFileError(
        task.file or task.name,
        "failures.rate",
        f"needs one rate per joint, {robot.n} ({', '.join(robot.joint_names)}), got {len(rates)}",
    )


def degrees_text(q: np.ndarray, decimals: int = 2) -> str:
    """A posture [rad] for a message, in degrees to ``decimals`` places."""
    return "[" + ", ".join(f"{a:.{decimals}f}" for a in np.rad2deg(q)) + "] deg"


def check_start(
    task: Task,
    robot: Robot,
    kmap: KinematicMap | None = None,
    first_point: np.ndarray | None = None,
) -> None:
    """Refuse ``[task] start`` of the wrong length, outside the limits or off the first point.

    The start posture :math:`\\theta_s` must satisfy
    :math:`\\lVert f(\\theta_s) - p_0 \\rVert \\le` ``[controller]
    position_tolerance`` (why: :mod:`ftp.planner.start`); where it does not,
    the message gives the end of the least-norm motion onto :math:`p_0`
    (Newton steps :math:`\\theta \\leftarrow \\theta + J^+ (p_0 - f(\\theta))`
    from :math:`\\theta_s`), a posture the user may start at instead.

    Args:
        task: The task (its ``start``, [rad]).
        robot: The task's robot.
        kmap: The robot's forward map, made here when ``None``.
        first_point: The path's first point :math:`p_0`, the task's when
            ``None``.

    Raises:
        TaskFileError: Field ``task.start``: the count of angles, the joints
            outside their limits (with the limits), or the tip's distance to
            the path's first point.
    """
    start = task.start
    if start is None:
        return
    file = task.file or task.name
    names = robot.joint_names
    if len(start) != robot.n:
        reason = (
            f"needs one angle per joint [deg], {robot.n} ({', '.join(names)}), got {len(start)}"
        )
        raise TaskFileError(file, START_FIELD, reason)
    outside = [
        f"{names[j]} at {np.rad2deg(start[j]):.2f} deg "
        f"(limits {np.rad2deg(robot.lower[j]):.2f} to {np.rad2deg(robot.upper[j]):.2f} deg)"
        for j in range(robot.n)
        if not robot.lower[j] <= start[j] <= robot.upper[j]
    ]
    if outside:
        raise TaskFileError(file, START_FIELD, "outside the joint limits: " + "; ".join(outside))
    kmap = KinematicMap(robot.chain, robot.space) if kmap is None else kmap
    if first_point is None:
        first_point = np.asarray(task.path.position(task.times()[:1]))[0]
    error, _ = kmap.error_and_jacobian(start[None], first_point, jacobian=False)
    distance = float(np.linalg.norm(error))
    tolerance = task.controller.position_tolerance
    if distance <= tolerance:
        return
    reason = (
        f"not on the path's first point: the tip is {distance:.4g} m from it "
        f"(tolerance {tolerance:g} m, [controller] position_tolerance); the planner does not "
        "plan the approach to the path"
    )
    moved, ok = project(kmap, start[None], first_point, iterations=APPROACH_ITERATIONS)
    if ok[0] and robot.within_limits(moved)[0]:
        reason += (
            f"; the least-norm motion onto the first point ends at {degrees_text(moved[0], 4)}"
        )
    raise TaskFileError(file, START_FIELD, reason)


@dataclass(frozen=True)
class Margins:
    """How much stricter than the verification the planner's set S is.

    The failure injection judges a trajectory by the task's own floors; a
    plan made with stricter ones keeps a safety distance from them between
    the planner's samples (certification re-plans with margins when a failure
    was not tolerated). The resolution law is not changed by margins: the
    planner and the executor still run one and the same law.

    Attributes:
        sigma_factor: S requires :math:`\\sigma_{min}` of every reduced arm
            at least ``sigma_factor`` times the ``sigma_min`` setting (>= 1).
        limit_rad: S requires every joint this far inside its limits [rad]
            (>= 0).
    """

    sigma_factor: float = 1.0
    limit_rad: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.sigma_factor) and self.sigma_factor >= 1.0):
            raise FtpError(f"margins.sigma_factor must be at least 1, got {self.sigma_factor}")
        if not (np.isfinite(self.limit_rad) and self.limit_rad >= 0.0):
            raise FtpError(f"margins.limit_rad must be non-negative, got {self.limit_rad}")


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
        margins: How much stricter than the verification S is (none by
            default).
        budget: The most memory and work the problem may take; checked on
            construction by :meth:`from_task` (and :meth:`refined`).
    """

    task: Task
    robot: Robot
    kmap: KinematicMap
    times: np.ndarray
    targets: np.ndarray
    settings: PlannerSettings
    resolution: DampedLeastSquares
    margins: Margins = Margins()
    budget: Budget = Budget()

    @classmethod
    def from_task(
        cls,
        task: Task,
        settings: PlannerSettings | None = None,
        robot: Robot | None = None,
        budget: Budget | None = None,
    ) -> PlanningProblem:
        """Load the robot, check the problem's size against its budget, sample the path.

        Args:
            task: The task.
            settings: Overrides the task's ``[planner]`` settings.
            robot: The task's robot, already built (``task.build_robot()``);
                built here when ``None``.
            budget: The most memory and work planning and certifying may take
                (:class:`~ftp.planner.budget.Budget`; 4 GB by default).

        Raises:
            FtpError: If the robot cannot be loaded, or the redundancy is not 1
                or 2 (the degrees this planner handles; a
                :class:`~ftp.exceptions.TaskFileError` naming ``task.space``).
            BudgetExceeded: If the estimated size is over the budget (before
                the path is sampled).
            TaskFileError: Field ``task.start``, if the start posture does not
                fit the robot or the path's first point (:func:`check_start`).
        """
        budget = budget or Budget()
        settings = settings or task.settings
        task = replace(task, settings=settings)
        robot = task.build_robot() if robot is None else robot
        check_redundancy(task, robot)
        check_failure_rates(task, robot)
        size = estimate(robot.n, robot.m, task.steps, task.duration, settings, task.controller)
        check_budget(task.file or task.name, size, budget)
        times = task.times()
        resolution = DampedLeastSquares.from_settings(settings, task.controller)
        kmap = KinematicMap(robot.chain, robot.space)
        targets = np.asarray(task.path.position(times))
        check_start(task, robot, kmap, targets[0])
        return cls(
            task=task,
            robot=robot,
            kmap=kmap,
            times=times,
            targets=targets,
            settings=settings,
            resolution=resolution,
            budget=budget,
        )

    def refined(
        self, settings: PlannerSettings | None = None, margins: Margins | None = None
    ) -> PlanningProblem:
        """The same task, robot and budget with other settings and margins (nothing is loaded).

        Args:
            settings: Planner settings (the current ones when ``None``).
            margins: Margins of S (the current ones when ``None``).
        """
        problem = PlanningProblem.from_task(
            self.task, settings or self.settings, self.robot, self.budget
        )
        return replace(problem, margins=self.margins if margins is None else margins)

    @property
    def failure_rates(self) -> np.ndarray:
        """Each joint's failure rate (n,), normalised to sum to one (equal by default)."""
        n = self.robot.n
        rates = np.ones(n) if self.task.failure_rates is None else np.array(self.task.failure_rates)
        return np.asarray(rates / rates.sum())

    @property
    def sigma_floor(self) -> float:
        """The floor on :math:`\\sigma_{min}` of a reduced arm in S [m/rad]."""
        return self.settings.sigma_min * self.margins.sigma_factor

    @property
    def joints_beyond_the_window(self) -> tuple[str, ...]:
        r"""Joints whose limits the planner's angles reach only in part.

        The planner works on angles wrapped into :math:`[-\pi, \pi)` and checks
        the limits on them, so a joint's range :math:`[l, u]` is searched
        whole when it lies inside :math:`[-\pi, \pi]` or covers it; a range
        past :math:`\pm\pi` that does not cover the turn (the Kinova's
        joint 2: 47 to 313 deg) is searched only on its part inside, and a
        "none" of the exact method is then no proof (:func:`unreached_none_reason`).
        """
        lower, upper = self.robot.lower, self.robot.upper
        inside = (lower >= -np.pi) & (upper <= np.pi)
        covers = (lower <= -np.pi) & (upper >= np.pi)
        return tuple(
            name for name, ok in zip(self.robot.joint_names, inside | covers, strict=True) if not ok
        )

    def in_limits(self, q_batch: np.ndarray) -> np.ndarray:
        """Whether each posture (N, n) lies within the limits less the margin -> (N,)."""
        return self.robot.within_limits(q_batch, tol=-self.margins.limit_rad)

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


def unreached_none_reason(reason: str, joints: tuple[str, ...]) -> str:
    """A "none" diagnosis reworded when joints' ranges are searched in part: none found.

    See :attr:`PlanningProblem.joints_beyond_the_window`.
    """
    return reason.replace(
        "no fault-tolerant trajectory exists for this task.",
        "no fault-tolerant trajectory found for this task (not a proof that none exists: the"
        f" limits of {', '.join(joints)} reach past +-180 deg without covering the turn, and"
        " the planner searches angles in [-180, 180) deg only).",
        1,
    )
