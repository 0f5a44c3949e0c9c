"""The one planning pipeline: a task and options in, a problem, a plan and its files out.

Every front door runs the same stages: ``ftp plan``, ``ftp batch``, a sweep's
points and :func:`ftp.plan`::

    task --(options)--> PlanningProblem --structural check--> Outcome --> files
          build_problem                      run                  plan_files / save

1. :func:`build_problem`: the task with the options applied (steps, spacing),
   its arm placed in the task's world (the arm built from its source, or
   given: a sweep builds it once per worker), the budget checked.
2. :func:`run`: the structural check, once
   (:func:`~ftp.planner.structure.check_structure`: a proof over all postures).
   When it finds a joint whose failure no path can tolerate, the outcome is
   that verdict at once, with no sweep (unless a best effort is asked for,
   which sweeps all the same). Otherwise the planner
   (:func:`~ftp.planner.solve`) and, unless switched off, certification by
   failure injection (:func:`~ftp.certification.certify`), which is what
   lets a plan be called fault tolerant: the planner's trajectory is a
   candidate (``plan.found``) until it passes (``plan.fault_tolerant``).
3. The result files: :meth:`Outcome.files` (name -> bytes, for a worker that
   writes nothing itself), or :func:`ftp.results.save_plan`, which writes
   them atomically.

Like pink's ``solve_ik``, the pipeline only combines: each stage is its
module's own function, and callers keep their own reporting.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from .certification import certify
from .exceptions import InvalidSetting, TaskFileError
from .execution.velocity import shortest_duration
from .model.arm import Arm
from .planner import Budget, Plan, PlanningProblem, PlanObserver, solve
from .planner.structure import Structure, check_structure
from .progress import Progress
from .results import plan_files
from .settings import PlannerSettings
from .task import Task

__all__ = [
    "Outcome",
    "PlanOptions",
    "build_problem",
    "plan",
    "plan_task",
    "run",
    "with_shortest_duration",
    "SHORTEST_ATTEMPTS",
]


@dataclass(frozen=True)
class PlanOptions:
    """How to plan a task: what overrides its file, and which stages run.

    Attributes:
        steps: Path samples ``P`` instead of the task's ``steps`` (>= 3), or
            ``None``.
        spacing_deg: Preimage sample spacing [deg] instead of the task's
            ``[planner] spacing_deg`` (> 0), or ``None``.
        certify: Inject every single-joint failure and repair
            (:func:`~ftp.certification.certify`); without it the plan is not
            certified, a candidate at most (for speed studies).
        best_effort: When no candidate is found, plan the one tolerating
            the largest share of failures.
        budget: The most memory and work the problem may take (4 GB by
            default).
        refine: Re-check a "none" verdict at a refined resolution (spacing
            halved, sub-steps and corrector cap doubled); without it the
            verdict says none was found at this resolution, not that none
            exists (``ftp plan --no-refine``).

    Raises:
        InvalidSetting: If ``steps`` is below 3 or ``spacing_deg`` is not
            positive.
    """

    steps: int | None = None
    spacing_deg: float | None = None
    certify: bool = True
    best_effort: bool = False
    budget: Budget | None = None
    refine: bool = True

    def __post_init__(self) -> None:
        if self.steps is not None and self.steps < 3:
            raise InvalidSetting("steps", self.steps, "must be at least 3")
        if self.spacing_deg is not None and not (
            np.isfinite(self.spacing_deg) and self.spacing_deg > 0
        ):
            raise InvalidSetting("spacing_deg", self.spacing_deg, "must be positive [deg]")


class Outcome(NamedTuple):
    """What the pipeline made of a task.

    Attributes:
        problem: The built problem.
        structure: The structural check (done once, before planning).
        plan: The plan (``plan.verdict``): certified (``plan.fault_tolerant``),
            a candidate not certified (``plan.found``, not
            ``plan.fault_tolerant``), a best effort, or "none" with its
            reasons (``plan.blocking``).
        elapsed_s: Time planning and certifying took [s] (not building, not
            the structural check).
    """

    problem: PlanningProblem
    structure: Structure
    plan: Plan
    elapsed_s: float

    def files(self, figures: bool = True) -> dict[str, bytes]:
        """The result files, name -> bytes, manifest last (:func:`ftp.results.plan_files`)."""
        return plan_files(self.plan, figures=figures)


def build_problem(
    task: Task, options: PlanOptions | None = None, arm: Arm | None = None
) -> PlanningProblem:
    """The task with the options applied, its arm placed in its world, its size checked.

    Args:
        task: The task.
        options: Overrides and stages (:class:`PlanOptions`).
        arm: The task's arm, already built (:meth:`ftp.task.Task.build_arm`);
            built from the task's ``[robot]`` table when ``None``.

    Raises:
        FtpError: If the robot cannot be loaded, the redundancy is not
            plannable, or the problem is over its budget.
    """
    options = options or PlanOptions()
    if options.steps is not None:
        task = replace(task, steps=options.steps)
    settings = task.settings
    if options.spacing_deg is not None:
        settings = settings.updated(spacing_deg=options.spacing_deg)
    robot = task.build_robot(arm=arm)
    return PlanningProblem.from_task(task, settings, robot=robot, budget=options.budget)


def run(
    problem: PlanningProblem,
    options: PlanOptions | None = None,
    structure: Structure | None = None,
    progress: Progress | None = None,
    viewer: PlanObserver | None = None,
) -> Outcome:
    """Planning and certification of a built problem, after its structural check.

    When the structural check finds a joint whose failure no path can
    tolerate, the plan says so at once, with no sweep (unless a best effort
    is asked for, which sweeps all the same).

    Args:
        problem: The built problem (:func:`build_problem`).
        options: Which stages run (:class:`PlanOptions`).
        structure: The structural check of ``problem.robot``, when the caller
            already did it (to stop before any file is written, say); done
            here when ``None``.
        progress: Called as ``progress(phase, done, total)``.
        viewer: Shown each swept step, then the plan, or ``None``.
    """
    options = options or PlanOptions()
    structure = check_structure(problem.robot) if structure is None else structure
    clock = time.perf_counter()
    if problem.task.duration_shortest:
        problem = with_shortest_duration(problem, options, structure, progress)
    if options.certify:
        result = certify(
            problem,
            progress,
            viewer,
            best_effort=options.best_effort,
            structure=structure,
            refine=options.refine,
        )
    else:
        result = solve(
            problem,
            progress,
            viewer,
            refine=options.refine,
            best_effort=options.best_effort,
            structure=structure,
        )
    return Outcome(problem, structure, result, time.perf_counter() - clock)


def plan_task(
    task: Task,
    options: PlanOptions | None = None,
    arm: Arm | None = None,
    progress: Progress | None = None,
    viewer: PlanObserver | None = None,
) -> Outcome:
    """:func:`build_problem`, then :func:`run`."""
    return run(build_problem(task, options, arm), options, None, progress, viewer)


def plan(
    task: Task,
    settings: PlannerSettings | None = None,
    progress: Progress | None = None,
    viewer: PlanObserver | None = None,
    certified: bool = True,
    best_effort: bool = False,
) -> Plan:
    """Plan a fault-tolerant trajectory for a task, and certify it.

    Builds the problem (the robot is loaded once), runs the structural
    check, then :func:`~ftp.certification.certify` (or only
    :func:`~ftp.solve` with ``certified=False``, for speed studies: the plan
    is then a candidate at most, ``found`` but never ``fault_tolerant``).

    Args:
        task: A task from :func:`ftp.load_task` or :func:`ftp.task.parse_task`.
        settings: Overrides the task's ``[planner]`` settings.
        progress: Called as ``progress(phase, done, total)``.
        viewer: A :class:`ftp.viz.viewer.Viewer` to stream the sweep and then
            the chosen trajectory to, or ``None``.
        certified: Run failure injection and repair rounds (default).
        best_effort: When no candidate is found, plan the one
            tolerating the largest share of failures, weighted by the task's
            ``[failures] rate`` (``plan.trajectory`` is then set,
            ``plan.found`` stays false, ``plan.best_effort`` gives
            the predicted share; :func:`ftp.verify` measures it).

    Returns:
        The :class:`~ftp.Plan`: ``plan.found`` says whether a candidate
        trajectory was found (``plan.blocking`` says why not),
        ``plan.certified`` whether it passed failure injection, and
        ``plan.fault_tolerant`` both.
    """
    if settings is not None:
        task = replace(task, settings=settings)
    options = PlanOptions(certify=certified, best_effort=best_effort)
    return plan_task(task, options, progress=progress, viewer=viewer).plan


def with_shortest_duration(
    problem: PlanningProblem,
    options: PlanOptions,
    structure: Structure,
    progress: Progress | None = None,
) -> PlanningProblem:
    """A ``duration = "shortest"`` task's problem with the shortest duration for its trajectory.

    Plans once without the velocity limits (then the planner's trajectory,
    a sequence of postures at the path's steps, does not depend on the
    duration; with them the post-failure runs' chords would be judged at the
    placeholder duration), then sets the duration to
    :math:`T^* = (P - 1) \\max_{k, j} |\\Delta\\theta_{k j}| / v_j`, or the
    acceleration limits' :math:`T_a` when it is longer
    (:func:`~ftp.execution.velocity.shortest_duration`), rounded up to the
    millisecond, in the task and in its saved document. The problem is then
    planned again at :math:`T^*`, with the limits, and certified as any
    other. The limits judge the post-failure runs' chords at :math:`T^*`
    too, so that plan may pick another trajectory than the first, or find
    none. A duration works when the planner (without its re-check) finds a
    trajectory there whose own shortest duration is not longer; otherwise
    the next one tried is that trajectory's shortest duration, or twice
    the duration when none was found, up to :data:`SHORTEST_ATTEMPTS`
    durations (so "shortest" is the first of :math:`T^*, \\dots` found to
    work, not the least duration for which a trajectory exists). When the
    first plan finds no fault-tolerant trajectory, the problem at
    :math:`T^*` is returned (without the limits none exists at any
    duration, and the limits only take postures away).

    Raises:
        TaskFileError: If no joint has a velocity or an acceleration limit,
            or no duration tried works (``task.duration``, naming them).
    """
    task, robot = problem.task, problem.robot
    if not (np.isfinite(robot.velocity_limit).any() or np.isfinite(robot.acceleration_limit).any()):
        raise TaskFileError(
            task.file,
            "task.duration",
            '"shortest" needs a velocity or an acceleration limit, and no joint has one '
            "(give [limits] velocity_deg_s or acceleration_deg_s2, or a number of seconds)",
        )
    unlimited = replace(problem, robot=robot.without_velocity_limits())
    first = solve(unlimited, progress, best_effort=options.best_effort, structure=structure)
    if first.trajectory is None:
        return problem
    shortest = shortest_duration(
        first.times, first.trajectory, robot.velocity_limit, robot.acceleration_limit
    )
    duration = _to_the_millisecond(shortest)
    at = _at_duration(problem, duration)
    if not first.found:
        return at
    tried = []
    for _ in range(SHORTEST_ATTEMPTS):  # the post-failure runs' chords may need longer
        tried.append(duration)
        attempt = solve(at, refine=False, structure=structure)
        if attempt.found and attempt.trajectory is not None:
            limits = (robot.velocity_limit, robot.acceleration_limit)
            needed = _to_the_millisecond(
                shortest_duration(attempt.times, attempt.trajectory, *limits)
            )
            if needed <= duration:  # its own trajectory keeps the limits at this duration
                return at
            duration = needed  # the trajectory found here needs longer: try its T*
        else:
            duration *= 2.0
        at = _at_duration(problem, duration)
    raise TaskFileError(
        task.file,
        "task.duration",
        '"shortest" found no trajectory that keeps the limits at '
        + ", ".join(f"{d:g}" for d in tried)
        + f" s (without the limits one exists); give a number of seconds, e.g. {duration:g}",
    )


#: Durations ``duration = "shortest"`` tries, from :math:`T^*` on, before it asks for one.
SHORTEST_ATTEMPTS = 6


def _to_the_millisecond(duration: float) -> float:
    """``duration`` [s] rounded up to the millisecond (at least 1 ms)."""
    return float(max(np.ceil(duration * 1000.0 - 1e-6) / 1000.0, 1e-3))


def _at_duration(problem: PlanningProblem, duration: float) -> PlanningProblem:
    """``problem`` at ``duration`` [s], in the task and its saved document."""
    task = problem.task
    document = None
    if task.document is not None:
        document = {
            **task.document,
            "task": {**task.document.get("task", {}), "duration": duration},
        }
    task = replace(
        task,
        path=replace(task.path, duration=duration),  # type: ignore[type-var]
        duration_shortest=False,
        document=document,
    )
    return PlanningProblem.from_task(task, problem.settings, problem.robot, problem.budget)
