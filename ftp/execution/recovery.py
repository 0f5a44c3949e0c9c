"""The run a controller switches to when a joint locks: :class:`Recovery`.

:func:`recover` runs the eq. (8) executor exactly as ``ftp verify`` does for
one (joint, instant): the same executor in a batch of the nominal run and the
failed run (so that, until the joint locks, the failed run is the nominal run
copied bit for bit), and the same check of the run
(:func:`~ftp.execution.events.first_event`: tracking within the tolerance,
joint limits, collisions, singular value above the planner's margin). Its
postures are therefore ``ftp verify``'s for that failure, bit for bit.

The executor holds each tick's velocity over the period that follows it, so
the velocities are the forward differences of the postures,
:math:`\\dot\\theta_k = (\\theta_{k+1} - \\theta_k) / (t_{k+1} - t_k)`
(and 0 at the last tick, where the run stops); the locked joint's are exactly
0 from the failure on. Velocities are piecewise constant, so there are no
accelerations to give (they are impulses at the ticks).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import FtpError, ShapeError
from ..model.robot import Robot
from ..path import CartesianPath
from ..settings import ControllerSettings, PlannerSettings
from .control import Executor, Failure, JointReference, resolve_joint
from .events import Event, first_event
from .resolution import DampedLeastSquares

if TYPE_CHECKING:
    from ..planner.problem import PlanningProblem

__all__ = ["Recovery", "held_velocities", "recover", "recover_planned"]


def held_velocities(times: np.ndarray, postures: np.ndarray) -> np.ndarray:
    """The velocities (T, n) [rad/s] an executor held: forward differences, 0 at the end.

    Args:
        times: Control instants (T,) [s].
        postures: Postures (T, n) [rad] at them.
    """
    velocities = np.zeros_like(postures)
    if len(times) > 1:
        velocities[:-1] = np.diff(postures, axis=0) / np.diff(times)[:, None]
    return velocities


@dataclass(frozen=True)
class Recovery:
    """One run of the executor with one joint locking (``ftp verify``'s run for it).

    Attributes:
        joint: The locked joint's URDF name.
        joint_index: Its index from 0 (model order).
        failure_time: When it locks, :math:`t^*` [s].
        joint_names: The joints' URDF names (n,).
        times: Control instants (T,) [s].
        postures: Joint angles (T, n) [rad].
        velocities: Velocities held from each tick (T, n) [rad/s] (see the
            module's docstring).
        position_error: End-effector position error (T,) [m].
        locked: Whether the joint is locked at each tick (T,).
        rate_hz: Control rate [Hz].
        tolerance: Position tolerance [m].
        event: The run's first offending event, or ``None``.
        velocity_limit: The joints' velocity limits (n,) [rad/s] the run was
            checked against (``inf``: no limit for that joint).
    """

    joint: str
    joint_index: int
    failure_time: float
    joint_names: list[str]
    times: np.ndarray
    postures: np.ndarray
    velocities: np.ndarray
    position_error: np.ndarray
    locked: np.ndarray
    rate_hz: float
    tolerance: float
    event: Event | None
    velocity_limit: np.ndarray

    @property
    def completes(self) -> bool:
        """Whether the run completes the task (no offending event: ``ftp verify``'s check)."""
        return self.event is None

    @property
    def max_position_error(self) -> float:
        """Largest position error of the run [m]."""
        return float(self.position_error.max())

    @property
    def outcome(self) -> str:
        """One line for people: who locks when, and whether the run completes (or its first event).

        E.g. ``"joint2 locks at t = 4 s: completes (max position error 1.32e-05 m)"``
        or ``"joint2 locks at
        t = 4 s: tracking at t = 4.2 s (position error 0.0012 m > 0.001 m)"``.
        """
        head = f"{self.joint} locks at t = {self.failure_time:g} s"
        if self.event is None:
            return f"{head}: completes (max position error {self.max_position_error:.2e} m)"
        event = self.event
        return f"{head}: {event.kind} at t = {event.time:g} s ({event.detail})"


def recover(
    robot: Robot,
    path: CartesianPath,
    times: np.ndarray,
    trajectory: np.ndarray,
    joint: int | str,
    failure_time: float,
    settings: PlannerSettings,
    controller: ControllerSettings,
) -> Recovery:
    """The executor's run with ``joint`` locking at ``failure_time``.

    Args:
        robot: The arm.
        path: The Cartesian path.
        times: Step times (P,) [s].
        trajectory: Planned postures (P, n) [rad].
        joint: The failing joint: index from 0 or URDF name.
        failure_time: :math:`t^*` [s], within the path.
        settings: The planner's settings (damping, singularity margin).
        controller: The executor's settings (rate, gains, tolerance).

    Raises:
        FtpError: If the joint is unknown or the instant outside the path.
        ShapeError: If the trajectory is not (P, n).
    """
    names = list(robot.joint_names)
    index = resolve_joint(joint, names)
    trajectory = np.asarray(trajectory, dtype=float)
    if trajectory.shape != (len(times), robot.n):
        raise ShapeError("trajectory", f"({len(times)}, {robot.n})", trajectory.shape)
    duration = path.duration
    if not 0.0 <= failure_time <= duration:
        raise FtpError(
            f"failure time {failure_time!r} s is outside the path (valid: 0 to {duration:g} s)"
        )
    law = DampedLeastSquares.from_settings(settings, controller)
    executor = Executor(robot, path, law, controller.rate_hz)
    # as verify_trajectory does: the nominal run first, the failed run copied from it until t*
    failure = Failure(index, float(failure_time))
    run = executor.run(JointReference(times, trajectory), [None, failure])
    postures = run.postures[1]
    return Recovery(
        joint=names[index],
        joint_index=index,
        failure_time=float(failure_time),
        joint_names=names,
        times=run.times,
        postures=postures,
        velocities=held_velocities(run.times, postures),
        position_error=run.position_error[1],
        locked=run.locked[1, :, index],
        rate_hz=controller.rate_hz,
        tolerance=controller.position_tolerance,
        event=first_event(run, 1, controller.position_tolerance, settings.sigma_min, robot),
        velocity_limit=robot.velocity_limit.copy(),
    )


def recover_planned(
    problem: PlanningProblem,
    times: np.ndarray,
    trajectory: np.ndarray,
    joint: int | str,
    failure_time: float,
    controller: ControllerSettings | None = None,
) -> Recovery:
    """:func:`recover` with a problem's arm, path and settings (``plan.recovery``'s one place).

    :meth:`ftp.Plan.recovery` and :meth:`ftp.results.SavedPlan.recovery` call
    it with their problem, step times and trajectory.

    Args:
        problem: The task as planned and its robot.
        times: Step times (P,) [s].
        trajectory: Planned postures (P, n) [rad].
        joint: The failing joint: index from 0 or URDF name.
        failure_time: :math:`t^*` [s], within the path.
        controller: The executor's settings; the task's by default.

    Raises:
        FtpError: If the joint is unknown or the instant outside the path.
        ShapeError: If the trajectory is not (P, n).
    """
    task = problem.task
    return recover(
        problem.robot,
        task.path,
        times,
        trajectory,
        joint,
        failure_time,
        task.settings,
        controller or task.controller,
    )
